"""The benchmark metrics of one played episode, from the signals its env says are scored.

An env publishes, through ``env.unwrapped.evaluation_hints()`` (the design interface, see
``docs/contributing.md``), which signals score an episode: an
:class:`~vibrogym.envs.contracts.EvaluationHints` naming the ``info`` keys of its
noise-free performance outputs (``output_keys``) and of its applied physical commands
(``command_key``), the command limits, the excitation end (s), the natural frequencies (Hz),
the output and command names and the settling floor. :func:`score_episode` turns a played
:class:`vibrogym.rollout.Episode` into the flat metrics row of
:func:`vibrogym.scoring.metrics.episode_metrics` with them; the runner, training and the
agents' checks all score through here. The hints are read by attribute only, so this
module imports nothing of ``vibrogym.envs``.
"""

from __future__ import annotations

import math

import numpy as np

from vibrogym.scoring.metrics import episode_metrics

__all__ = ["sample_time", "score_episode", "scored_signals"]


def scored_signals(ep, hints) -> tuple[np.ndarray, np.ndarray]:
    """Scored outputs (the ``info`` keys ``hints.output_keys``, stacked as columns) and the
    applied commands (``hints.command_key``) of a played episode, ``(T, p)`` and ``(T, m)``
    (``hints``: the env's :class:`~vibrogym.envs.contracts.EvaluationHints`)."""
    n = len(ep.rewards)
    y = np.column_stack(
        [np.asarray(ep.infos[k], dtype=float).reshape(n, -1) for k in hints.output_keys]
    )
    return y, np.asarray(ep.infos[hints.command_key], dtype=float).reshape(n, -1)


def score_episode(ep, env, open_loop_outputs=None, hints=None) -> dict[str, float]:
    """The benchmark metrics of one played episode (see :func:`vibrogym.evaluation.runner.run_job`).

    Scored signals come from the env core's ``evaluation_hints`` (noise-free outputs,
    physical commands, excitation end, natural frequencies); ``open_loop_outputs`` (same
    scenario and seed) adds the modal attenuations. ``env`` is the env that played it; it is
    read only for what ``ep`` and ``hints`` do not give (the sample time ``ep.dt``, the
    hints of its copy 0), so a copy of a vector env's episode
    (:meth:`~vibrogym.rollout.Episode.copy`) is scored with ``env=None`` and its own hints.
    """
    hints = env.unwrapped.evaluation_hints() if hints is None else hints
    y, u = scored_signals(ep, hints)
    modes = hints.mode_freqs_hz
    metrics = episode_metrics(
        y,
        u,
        ep.rewards,
        1.0 / sample_time(ep, env),
        excitation_end_s=hints.excitation_end_s,
        mode_freqs=None if modes is None else list(modes),
        open_loop_outputs=open_loop_outputs,
        action_limit=hints.command_limit,
        output_names=list(hints.output_names),
        action_names=list(hints.command_names),
        settling_floor=hints.settling_floor,
    )
    metrics["return"] = float(ep.episode_return)
    metrics["terminated"] = float(bool(ep.terminated))
    if ep.terminated:  # a physical failure (touchdown) never counts as settled
        for key in [k for k in metrics if k.startswith("settling_time_s")]:
            metrics[key] = math.inf
    for key, value in (ep.controller_info or {}).items():
        if np.ndim(value) == 0 and isinstance(value, (int, float, np.integer, np.floating)):
            metrics[f"info_{key}"] = float(value)
    return metrics


def sample_time(ep, env) -> float:
    """The sample time (s) of a played episode: its own ``ep.dt``, else its env's ``dt``."""
    return float(ep.dt) if ep.dt is not None else float(env.unwrapped.dt)
