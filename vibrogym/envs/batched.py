"""The batched core every vibrogym env is written as, and its per-copy noise streams.

Dynamics are written once, on arrays with a leading copy axis ``n`` (STYLE.md, habit 2):
a :class:`BatchedCore` steps all copies with array operations. The adapters in
:mod:`vibrogym.envs.adapters` turn one core into a ``gymnasium.Env`` (a batch of one) and a
native ``gymnasium.vector.VectorEnv``; they own seeding, autoreset, truncation, action
checks and the noise streams, so the single and the vector env give identical trajectories
for the same seeds.
"""

from __future__ import annotations

import abc

import numpy as np

from vibrogym.errors import ActionError

#: Standard normals are drawn per copy in blocks of this many steps (amortises the Python
#: call into the generator; part of the seeded stream definition, so changing it changes
#: trajectories and needs an env version bump).
NOISE_BLOCK_STEPS = 256

#: Actions with at most this many entries are range-checked on Python floats (faster than
#: numpy calls on a handful of numbers; see :func:`check_action`).
_SMALL_ACTION = 16


class NoiseStreams:
    """Per-copy streams of standard normal vectors, drawn in blocks from each copy's generator.

    Copy ``i`` consumes its own ``np.random.Generator`` only, so its noise sequence does not
    depend on how many copies run beside it (the same seed gives the same sequence in a
    single env and in copy ``i`` of a vector env).

    Fast path: copies that were (re)started together read their blocks at the same position,
    which is the usual case (a single env; a vector env with a fixed episode length). While
    that holds the position is one Python integer and :meth:`draw` returns a slice of the
    block buffer instead of gathering one row per copy; per-copy positions are used as soon
    as copies drift apart (a partial reset) and dropped again when they line up.
    """

    def __init__(self, num_envs: int, dim: int, block: int = NOISE_BLOCK_STEPS):
        self.dim = int(dim)
        self.block = int(block)
        self._rows = np.arange(num_envs)
        self._buf = np.zeros((num_envs, self.block, self.dim))
        self._view = self._buf.view()  # what draw() hands out: read-only
        self._view.flags.writeable = False
        self._pos = np.full(num_envs, self.block, dtype=np.intp)
        self._common = self.block  # the position shared by all copies, or -1 (use _pos)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs

    def assign(self, idx, rngs) -> None:
        """Give copies ``idx`` their generators (at reset); their next draw refills."""
        idx = np.atleast_1d(idx)
        for i, rng in zip(idx, rngs):
            self._rngs[int(i)] = rng
        if idx.size == self._rows.size and np.unique(idx).size == idx.size:
            self._common = self.block  # all copies restart together: shared position
        else:
            self._split()
            self._pos[idx] = self.block

    def _split(self) -> None:
        """Leave the shared-position fast path (copies are about to drift apart)."""
        if self._common >= 0:
            self._pos[:] = self._common
            self._common = -1

    def _refill(self, i: int) -> None:
        rng = self._rngs[i]
        if rng is None:
            raise RuntimeError("reset() must be called before step()")
        rng.standard_normal((self.block, self.dim), out=self._buf[i])

    def draw(self, frozen: np.ndarray | None = None) -> np.ndarray:
        """One ``(num_envs, dim)`` array of standard normals, advancing every copy's stream.

        Copies flagged in the boolean mask ``frozen`` (about to be reset) get zeros and
        neither advance nor refill, so a reset right after leaves their streams exactly
        where a single env's would be. The array is read-only and valid for this step
        (cores that need to modify it copy it first).
        """
        if self.dim == 0:
            return self._view[:, 0, :]
        if frozen is not None and not frozen.any():
            frozen = None
        if frozen is None and self._common >= 0:
            p = self._common
            if p >= self.block:
                for i in range(self._rows.size):  # once every `block` steps
                    self._refill(i)
                p = 0
            self._common = p + 1
            return self._view[:, p]
        self._split()
        exhausted = self._pos >= self.block
        if frozen is not None:
            exhausted &= ~frozen
        for i in np.flatnonzero(exhausted):  # runs once per copy every `block` steps
            self._refill(i)
            self._pos[i] = 0
        if frozen is None:
            out = self._buf[self._rows, self._pos]
            self._pos += 1
        else:
            live = ~frozen
            out = np.zeros((self._rows.size, self.dim))
            out[live] = self._buf[self._rows[live], self._pos[live]]
            self._pos[live] += 1
        if (self._pos == self._pos[0]).all():
            self._common = int(self._pos[0])  # lined up again: back to the fast path
        return out


def check_action(action, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Validate a normalised action and saturate it like the amplifier.

    Returns the action clipped to [-1, 1] (float64, a new array) and a boolean array of the
    saturated entries. Raises :class:`~vibrogym.errors.ActionError` for a wrong shape or
    NaN/inf entries (never silently clipped).

    Fast path: an action already inside [-1, 1] (the usual case) is recognised by one range
    test, which NaN and inf fail, and skips the finiteness search and the clip; small
    actions are tested on Python floats, which is cheaper than numpy calls on a few numbers.
    """
    a = np.array(action, dtype=np.float64)
    if a.shape != shape:
        raise ActionError(f"action has shape {a.shape}, expected {shape}")
    if a.size <= _SMALL_ACTION:
        inside = all(-1.0 <= v <= 1.0 for v in a.ravel().tolist())
    else:
        inside = bool(np.minimum.reduce(a, axis=None) >= -1.0) and bool(np.maximum.reduce(a, axis=None) <= 1.0)
    if inside:
        return a, np.zeros(shape, dtype=bool)
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))
        raise ActionError(f"action contains NaN or inf at index {bad[0].tolist()}: {a.tolist()}"
                          if a.size <= 16 else
                          f"action contains NaN or inf at {len(bad)} entries, first at {bad[0].tolist()}")
    clipped = np.clip(a, -1.0, 1.0)
    return clipped, clipped != a


class BatchedCore(abc.ABC):
    """Physics and task of ``num_envs`` copies of one env, stepped by array operations.

    Subclasses set in ``__init__``: ``num_envs``, ``dt`` (control period, s),
    ``episode_steps``, ``single_observation_space`` (Box, float32),
    ``single_action_space`` (Box(-1, 1), float32), ``noise_dim`` (standard normals consumed
    per copy and step) and ``action_scale`` (physical units per unit action).
    """

    render_fps: int = 50

    num_envs: int
    dt: float
    episode_steps: int
    noise_dim: int
    action_scale: np.ndarray

    @abc.abstractmethod
    def reset_copies(self, idx: np.ndarray, rngs: list, options: dict | None) -> None:
        """(Re)start copies ``idx`` with the scenario ``options`` (None: the env default)."""

    @abc.abstractmethod
    def observe(self) -> np.ndarray:
        """Measured signals of all copies, ``(num_envs, obs_dim)`` float32."""

    @abc.abstractmethod
    def step(self, action: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance all copies one control period; return ``(reward[n], terminated[n])``.

        ``noise`` is a read-only view, valid for this call (copy it before modifying it).
        """

    @abc.abstractmethod
    def info(self) -> dict[str, np.ndarray]:
        """Per-copy diagnostics of the current step (arrays with leading axis ``n``)."""

    def info_copy(self, i: int) -> dict:
        """The diagnostics of copy ``i`` alone (what the single env reports each step).

        Values must not share memory with the core's state. The default indexes
        :meth:`info`; a core may override it to skip building the full batch of arrays on
        the single env's hot path (same keys, values and types).
        """
        return {k: v[i] for k, v in self.info().items()}

    @abc.abstractmethod
    def render_copy(self, i: int) -> np.ndarray:
        """An RGB frame ``(H, W, 3)`` uint8 of copy ``i``."""

    # -- design interface (what a classical controller may read; never the episode's truth)
    @abc.abstractmethod
    def design_model(self, **kwargs):
        """Continuous-time :class:`~vibrogym.plants.linear.LinearModel` for design (physical units)."""

    @abc.abstractmethod
    def cost_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Q, R)`` in physical units: ``reward = -reward_scale * (y'Qy + u'Ru)``."""

    def evaluation_hints(self) -> dict:
        """What the evaluation needs to score copy 0's episode (not shown to controllers):
        ``output_key`` / ``command_key`` (info keys of the noise-free outputs and the applied
        physical commands), ``command_limit`` ((m,) physical), ``output_names``,
        ``command_names``, ``excitation_end_s`` (s) and ``mode_freqs_hz`` (the true natural
        frequencies at the end of the episode, or None for a non-modal plant)."""
        return {}

    @abc.abstractmethod
    def design_noise(self) -> dict:
        """``{"disturbance_std": (q,), "sensor_std": (p,)}``: nominal noise levels for designs."""
