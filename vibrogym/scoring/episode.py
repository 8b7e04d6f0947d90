"""The benchmark metrics of one played episode, from the signals its env says are scored.

An env publishes, through ``env.unwrapped.evaluation_hints()`` (the design interface, see
``docs/contributing.md``), which signals score an episode: ``output_key`` (the ``info``
key(s) of its noise-free performance outputs; absent: the observations),
``command_key`` (the ``info`` key of its applied physical commands; absent: the
normalised actions), ``command_limit``, ``excitation_end_s`` (s), ``mode_freqs_hz`` (Hz),
``output_names`` / ``command_names`` and ``settling_floor``.
:func:`score_episode` turns a played :class:`vibrogym.rollout.Episode` into the flat
metrics row of :func:`vibrogym.scoring.metrics.episode_metrics` with them; the runner,
training and the agents' checks all score through here.
"""

from __future__ import annotations

import math

import numpy as np

from vibrogym.scoring.metrics import episode_metrics

__all__ = ["sample_time", "score_episode", "scored_signals"]


def scored_signals(ep, hints) -> tuple[np.ndarray, np.ndarray]:
    """``(outputs (T, p), commands (T, m))`` of a played episode: the scored outputs (one
    info key or a list of them, stacked as columns; the observations after each step when
    ``hints`` name none) and the commands (``hints["command_key"]``'s info, else the
    actions)."""
    n = len(ep.rewards)
    keys = hints.get("output_key")
    if keys is None:
        y = np.asarray(ep.observations[1:], dtype=float).reshape(n, -1)
    else:
        keys = [keys] if isinstance(keys, str) else list(keys)
        y = np.column_stack([np.asarray(ep.infos[k], dtype=float).reshape(n, -1) for k in keys])
    u = ep.infos[hints["command_key"]] if hints.get("command_key") else ep.actions
    return y, np.asarray(u, dtype=float).reshape(n, -1)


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
    modes = hints.get("mode_freqs_hz")
    metrics = episode_metrics(
        y, u, ep.rewards, 1.0 / sample_time(ep, env),
        excitation_end_s=float(hints.get("excitation_end_s", 0.0)),
        mode_freqs=None if modes is None else list(modes), open_loop_outputs=open_loop_outputs,
        action_limit=hints.get("command_limit", 1.0), output_names=hints.get("output_names"),
        action_names=hints.get("command_names"), settling_floor=hints.get("settling_floor", 0.0))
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
