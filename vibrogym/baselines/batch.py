"""Controllers on a batch of env copies: :func:`for_batch` and :class:`PerCopy`.

A batch-capable controller (``supports_batch = True``, see :mod:`vibrogym.baselines.base`)
plays the ``n`` copies of a native vector env with one array operation per step. Any other
controller plays them through :class:`PerCopy`: ``n`` independent copies of it, one per env
copy, each acting on its own observation (one adaptation per copy for the ALQG and LVQ
switching, one oracle per copy for the bounds). The MPC is batch-capable: its unconstrained
minimisers are one product over the batch, and only the copies whose minimiser leaves the
box solve their own QP (:mod:`vibrogym.baselines.mpc`).

A controller is designed on a single env (:func:`vibrogym.baselines.make`), and some keep
a reference to it: the bounds read its oracle, the speed-scheduled AMB designs its
tachometer. :func:`for_batch` hands such references over to the vector env by
``copy.deepcopy`` with the single env's objects mapped in the memo (as
:mod:`vibrogym.evaluation.design_cache` maps them between two single envs): a batch-capable
controller gets the vector env itself (its ``tachometer_rpm(i)`` and ``oracle_*(i)`` take
the copy index); copy ``i`` of a :class:`PerCopy` gets a :class:`CopyView`, the vector env
seen as its copy ``i``.
"""

from __future__ import annotations

import copy
import functools
from typing import Any

import numpy as np

from vibrogym.baselines.base import BaseController
from vibrogym.errors import ShapeError

#: Methods of a vector env that take the copy index ``i`` first (bound by :class:`CopyView`).
PER_COPY_METHODS = (
    "oracle_params",
    "oracle_model",
    "oracle_performance_model",
    "oracle_state",
    "oracle_noise",
    "oracle_disturbances",
    "tachometer_rpm",
)


class CopyView:
    """Copy ``i`` of a native vector env, seen as a single env by a controller.

    The :data:`PER_COPY_METHODS` are bound to ``i``; ``observation_space`` and
    ``action_space`` are the single ones; everything else (``dt``, ``action_scale``, the
    design interface) is the vector env's. It does not step: the vector env does.
    """

    def __init__(self, vector_env, i: int):
        self._vector_env, self._i = vector_env, int(i)
        self.observation_space = vector_env.single_observation_space
        self.action_space = vector_env.single_action_space

    @property
    def unwrapped(self):
        return self

    def __getattr__(self, name: str):
        if name.startswith("__") or name in ("_vector_env", "_i"):
            raise AttributeError(name)
        value = getattr(self._vector_env, name)
        if name in PER_COPY_METHODS:
            return functools.partial(value, self._i)
        return value

    def __deepcopy__(self, memo):
        return self  # a view: copies of a controller share the env it views


def env_layers(env) -> list:
    """The objects of ``env`` a controller may hold: each wrapper, the unwrapped env, its core."""
    layers: list[Any] = []
    e = env
    while e is not None and all(e is not other for other in layers):
        layers.append(e)
        e = getattr(e, "env", None)
    unwrapped = getattr(env, "unwrapped", env)
    if all(unwrapped is not other for other in layers):
        layers.append(unwrapped)
    core = getattr(unwrapped, "core", None)
    if core is not None:
        layers.append(core)
    return layers


def _memo(design_env, target) -> dict:
    """``deepcopy`` memo mapping ``design_env``'s wrappers and unwrapped env to ``target``
    (its core is left out: no controller holds a core, and a single env's core has no
    counterpart among one copy's objects)."""
    core = getattr(design_env.unwrapped, "core", None)
    return {id(layer): target for layer in env_layers(design_env) if layer is not core}


def for_batch(
    controller: BaseController, design_env, vector_env, *, float32_blocks: bool = False
) -> BaseController:
    """``controller`` (designed on ``design_env``, not yet played) as a batch controller
    for ``vector_env``: itself re-bound to the vector env when it is batch-capable, else a
    :class:`PerCopy` of one copy per env copy (see the module docstring).

    A controller whose batched form is not ``batch_exact`` (the agents: float32 networks,
    whose block forward rounds each row differently from a one-row forward, up to 1.2e-7
    in an action) takes that block forward with ``float32_blocks=True`` (one call per step
    for the batch, 10-19x faster per episode than one env at a time; results equal to
    rounding at float32 level, docs/performance.md), and otherwise plays as a
    :class:`PerCopy`, each copy's network computing exactly what it computes alone (the
    batch then differs from one env at a time by the env's float64 rounding only, at about
    the speed of one env at a time)."""
    exact = getattr(controller, "batch_exact", True) or float32_blocks
    if getattr(controller, "supports_batch", False) and exact:
        return copy.deepcopy(controller, _memo(design_env, vector_env.unwrapped))
    return PerCopy(
        [
            copy.deepcopy(controller, _memo(design_env, CopyView(vector_env, i)))
            for i in range(vector_env.num_envs)
        ]
    )


class PerCopy(BaseController):
    """``n`` single-env controllers playing the ``n`` copies of a batch, one each.

    Parameters
    ----------
    copies : the controllers, copy ``i`` acting on row ``i`` of the observations.
    """

    supports_batch = True

    def __init__(self, copies: list):
        if not copies:
            raise ShapeError("PerCopy needs at least one controller")
        super().__init__(copies[0].action_shape)
        self.copies = list(copies)
        self.name = copies[0].name
        self.num_copies = len(self.copies)

    def reset(self, seed=None, mask=None) -> None:
        """Reset every copy (``mask``: those where it is true) with its own seed: ``seed``
        is None, one seed for copy 0 (copy ``i`` gets ``seed + i``, as a vector env seeds
        its copies) or one per copy."""
        n = self.num_copies
        if seed is None or np.ndim(seed) == 0:
            seeds = [None if seed is None else int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ShapeError(f"seed has {len(seeds)} entries, expected {n} copies")
        idx = range(n) if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool))
        for i in idx:
            self.copies[i].reset(seeds[i])

    def act(self, observation) -> np.ndarray:
        obs = np.asarray(observation)
        if obs.shape[:1] != (self.num_copies,):
            raise ShapeError(
                f"observation has shape {obs.shape}, expected "
                f"({self.num_copies}, ...): one row per copy"
            )
        # the copies' own dtype (the env's action dtype for what ``baselines.make`` returns)
        return np.stack([np.asarray(c.act(o)) for c, o in zip(self.copies, obs)])

    def episode_info(self) -> dict[str, Any]:
        return {}

    def episode_infos(self) -> list[dict[str, Any]]:
        return [c.episode_info() for c in self.copies]
