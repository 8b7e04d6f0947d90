"""Play a controller through episodes of an env: :func:`rollout`.

Works with a single ``gymnasium.Env`` (any wrappers) and with a native vibrogym vector env
(controllers with ``supports_batch = True`` act on the whole batch; every copy plays exactly
one episode and the arrays are padded after its end).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Episode:
    """Arrays of one episode (single env) or one episode per copy (vector env: leading axis
    ``n`` after time, i.e. shape ``(T, n, ...)``; ``lengths[i]`` valid steps of copy ``i``).

    ``observations`` has ``T + 1`` rows (the reset observation first); ``actions``,
    ``rewards`` and every ``infos[key]`` have ``T`` rows (step ``k`` maps observation ``k``
    to ``k + 1``). ``reset_info`` is the info of the reset. ``controller_info`` is the
    controller's ``episode_info()`` at the end of the episode (vector env: a list, copy
    ``i``'s entry taken at the step its episode ended, see :meth:`copy`).
    """

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    infos: dict[str, np.ndarray]
    terminated: np.ndarray
    truncated: np.ndarray
    lengths: np.ndarray
    reset_info: dict[str, Any] = field(default_factory=dict)
    controller_info: dict[str, Any] | list[Any] = field(default_factory=dict)
    dt: float | None = None

    @property
    def episode_return(self):
        return self.rewards.sum(axis=0)

    def copy(self, i: int) -> Episode:
        """Copy ``i`` of a vector env's episode as the episode of a single env: its
        ``lengths[i]`` steps, its own ``controller_info``."""
        if not isinstance(self.controller_info, list):
            raise TypeError(
                "Episode.copy(i) takes a copy of a vector env's episode; this is "
                "the episode of a single env"
            )
        n = int(self.lengths[i])
        return Episode(
            self.observations[: n + 1, i],
            self.actions[:n, i],
            self.rewards[:n, i],
            {k: v[:n, i] for k, v in self.infos.items()},
            np.asarray(self.terminated[i]),
            np.asarray(self.truncated[i]),
            np.asarray(n),
            _copy_entry(self.reset_info, i),
            self.controller_info[i],
            self.dt,
        )


def _copy_entry(info: dict, i: int) -> dict:
    """Copy ``i``'s values of a vector env's info dict (the ``_key`` masks left out)."""
    return {
        k: v[i]
        for k, v in info.items()
        if not k.startswith("_") and isinstance(v, np.ndarray) and v.ndim
    }


def _stack(infos: list[dict]) -> dict[str, np.ndarray]:
    keys = [k for k in infos[0] if not k.startswith("_") and not k.startswith("final")]
    out = {}
    for k in keys:
        try:
            out[k] = np.asarray([info[k] for info in infos])
        except (KeyError, ValueError):
            continue  # a key not present at every step (or ragged) is left out
    return out


def rollout(
    env,
    controller,
    seed: int | Sequence[int] | None = None,
    options: dict | Sequence[dict | None] | None = None,
    max_steps: int | None = None,
    on_copy_end=None,
) -> Episode:
    """Run ``controller`` through one episode of ``env`` and return its arrays.

    Parameters
    ----------
    env : a Gymnasium env or a native vibrogym ``VectorEnv``.
    controller : an object with ``reset(seed)``, ``act(obs)``, ``episode_info()``.
    seed, options : passed to ``env.reset`` (and ``seed`` to ``controller.reset``). For a
        vector env ``seed`` may also be one seed per copy, and ``options`` a list of one
        dict per copy (each copy's scenario): the copies with equal options are reset
        together, by masked resets (``reset_mask``) before the first step.
    max_steps : stop after this many steps even if the episode has not ended.
    on_copy_end : vector env only: ``on_copy_end(indices)`` is called right after the step
        in which those copies' episodes ended (before an autoreset restarts them), e.g. to
        read what the env knows about each finished episode.
    """
    from gymnasium.vector import VectorEnv  # here: ``import vibrogym`` imports no Gymnasium

    if isinstance(env, VectorEnv):
        return _rollout_vector(env, controller, seed, options, max_steps, on_copy_end)
    obs, reset_info = env.reset(seed=seed, options=options)
    controller.reset(seed)
    observations: list[Any] = [obs]
    actions: list[np.ndarray] = []
    rewards: list[Any] = []
    infos: list[dict] = []
    terminated = truncated = False
    while not (terminated or truncated) and (max_steps is None or len(actions) < max_steps):
        action = np.asarray(controller.act(obs))
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(reward)
        infos.append(info)
    return Episode(
        np.asarray(observations),
        np.asarray(actions),
        np.asarray(rewards, float),
        _stack(infos) if infos else {},
        np.asarray(terminated),
        np.asarray(truncated),
        np.asarray(len(actions)),
        reset_info,
        controller.episode_info(),
        getattr(env.unwrapped, "dt", None),
    )


def _rollout_vector(env, controller, seed, options, max_steps, on_copy_end) -> Episode:
    if not getattr(controller, "supports_batch", False):
        raise TypeError(
            f"controller {getattr(controller, 'name', controller)!r} acts on one "
            "observation at a time; use a single env or a batch-capable controller"
        )
    obs, reset_info = _reset_vector(env, seed, options)
    controller.reset(seed)
    n = env.num_envs
    alive = np.ones(n, dtype=bool)
    lengths = np.zeros(n, dtype=np.int64)
    term_all = np.zeros(n, dtype=bool)
    trunc_all = np.zeros(n, dtype=bool)
    observations: list[Any] = [obs]
    actions: list[np.ndarray] = []
    rewards: list[np.ndarray] = []
    infos: list[dict] = []
    copy_infos: list = [None] * n
    while alive.any() and (max_steps is None or len(actions) < max_steps):
        action = np.asarray(controller.act(obs))
        obs, reward, term, trunc, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(np.where(alive, reward, 0.0))
        infos.append(info)
        lengths += alive
        ended = (term | trunc) & alive
        term_all |= term & alive
        trunc_all |= trunc & alive
        alive &= ~(term | trunc)
        if ended.any():  # a copy's diagnostics as they were at the end of its episode
            _take_infos(controller, copy_infos, np.flatnonzero(ended))
            if on_copy_end is not None:
                on_copy_end(np.flatnonzero(ended))
    unfinished = [i for i in range(n) if copy_infos[i] is None]  # (max_steps)
    _take_infos(controller, copy_infos, unfinished)
    if on_copy_end is not None and unfinished:
        on_copy_end(np.asarray(unfinished))
    return Episode(
        np.asarray(observations),
        np.asarray(actions),
        np.asarray(rewards),
        _stack(infos) if infos else {},
        term_all,
        trunc_all,
        lengths,
        reset_info,
        copy_infos,
        getattr(env, "dt", None),
    )


def _reset_vector(env, seed, options):
    """``env.reset(seed=seed, options=options)``; ``options`` a list: one masked reset per
    distinct scenario (its copies), ``seed`` then one per copy or None."""
    if not isinstance(options, (list, tuple)):
        return env.reset(seed=seed, options=options)
    n = env.num_envs
    if len(options) != n:
        raise ValueError(f"options has {len(options)} entries, expected num_envs = {n}")
    if seed is not None and np.ndim(seed) == 0:
        seed = [int(seed) + i for i in range(n)]
    groups: dict[str, list[int]] = {}
    for i, opts in enumerate(options):
        groups.setdefault(repr(sorted((opts or {}).items())), []).append(i)
    for idx in groups.values():
        mask = np.zeros(n, dtype=bool)
        mask[idx] = True
        obs, reset_info = env.reset(
            seed=seed, options={**(options[idx[0]] or {}), "reset_mask": mask}
        )
    return obs, reset_info


def _take_infos(controller, copy_infos: list, idx) -> None:
    """Store the controller's ``episode_infos()`` entries of copies ``idx``."""
    if len(idx):
        every = controller.episode_infos()
        for i in idx:
            copy_infos[i] = every[i] if len(every) > 1 else dict(every[0])
