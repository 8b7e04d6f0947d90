"""The batched core every vibrogym env is written as, and its per-copy noise streams.

Dynamics are written once, on arrays with a leading copy axis ``n`` (STYLE.md, habit 2):
a :class:`BatchedCore` steps all copies with array operations. The adapters in
:mod:`vibrogym.envs.adapters` turn one core into a ``gymnasium.Env`` (a batch of one) and a
native ``gymnasium.vector.VectorEnv``; they own seeding, autoreset, truncation, action
checks and the noise streams, so the single and the vector env give identical trajectories
for the same seeds.

Optional hooks a core may implement (defaults keep the plain contract):
:meth:`BatchedCore.step_one` (a compiled single-copy step for the single env) and
:meth:`BatchedCore.noise_widths` (copies that consume fewer normals per step, e.g. none
without noise). The linear structural cores share :mod:`vibrogym.envs.stacked`, all cores
the event/excitation/observation bookkeeping of :mod:`vibrogym.envs.excitation`. The
adapters drive a core through the :class:`Core` protocol (the interface of
:class:`BatchedCore`, which the torch backends' device cores implement too).
"""

from __future__ import annotations

import abc
import inspect
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Protocol

import numpy as np

from vibrogym.envs import fast
from vibrogym.errors import ActionError

if TYPE_CHECKING:
    from vibrogym.envs.config import EnvConfig
    from vibrogym.envs.observation import ObservationMap

#: Standard normals are drawn per copy in blocks of this many steps (amortises the Python
#: call into the generator; part of the seeded stream definition, so changing it changes
#: trajectories and needs an env version bump). A copy's stream runs on across resets
#: without a new seed (:meth:`NoiseStreams.assign`).
NOISE_BLOCK_STEPS = 256

#: Actions with at most this many entries are range-checked on Python floats (faster than
#: numpy calls on a handful of numbers; see :func:`check_action`).
_SMALL_ACTION = 16


class NoiseStreams:
    """Per-copy streams of standard normal vectors, drawn in blocks from each copy's generator.

    Copy ``i`` consumes its own ``np.random.Generator`` only, so its noise sequence does not
    depend on how many copies run beside it (the same seed gives the same sequence in a
    single env and in copy ``i`` of a vector env).

    Widths: copy ``i`` draws only the first ``w_i`` entries of each noise vector (the core's
    :meth:`BatchedCore.noise_widths`, e.g. no random-force innovation without a random
    force, nothing at all without noise), in blocks of ``(block, w_i)`` normals; the other
    entries are zero. The arrays handed out have ``max_i w_i`` columns (trailing zero columns
    are left out), at most ``dim``.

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
        self._width = np.full(num_envs, self.dim, dtype=np.intp)
        self._pos = np.full(num_envs, self.block, dtype=np.intp)
        self._common = self.block  # the position shared by all copies, or -1 (use _pos)
        self._no_frozen = np.zeros(num_envs, dtype=bool)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._alloc(self.dim)

    def _alloc(self, width: int) -> None:
        """(Re)allocate the block buffers with ``width`` columns, keeping what they hold.

        ``_cbuf`` ``(n, block, width)`` is copy-major: each copy's block is one contiguous
        piece, drawn in place. Reading one step of it touches one cache line per copy, so
        for many copies a full refill (all copies at once, the usual case) is also
        transposed, as ``width``-wide records, into the step-major ``_sbuf`` ``(block, n,
        width)``, whose steps are contiguous ``(n, width)`` slices; per-copy refills (partial
        resets) mark it stale until the next full refill.
        """
        old = getattr(self, "_cbuf", None)
        n = self._rows.size
        self._cbuf = np.zeros((n, self.block, width))
        if old is not None:
            w = min(width, old.shape[2])
            self._cbuf[:, :, :w] = old[:, :, :w]
        self._sbuf = np.zeros((self.block, n, width)) if n >= _STEP_MAJOR_MIN and width else None
        self._s_ok = False
        self._make_views()

    def _make_views(self) -> None:
        width = self._cbuf.shape[2]
        self._records = np.dtype((np.void, 8 * width)) if width else None
        self._cview = self._cbuf.view()  # what draw() hands out: read-only
        self._cview.flags.writeable = False
        self._sview = None if self._sbuf is None else self._sbuf.view()
        if self._sview is not None:
            self._sview.flags.writeable = False

    def __getstate__(self):
        state = dict(self.__dict__)
        for key in ("_cview", "_sview", "_records"):
            del state[key]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._make_views()

    def assign(self, idx, rngs, widths=None) -> None:
        """Give copies ``idx`` their generators and noise widths (at reset).

        A copy that keeps its generator (a reset without a new seed) and its width goes on
        reading the block it holds: its stream runs on across episodes, as one stream per
        seeding, and nothing drawn is thrown away (copies that touch down after a few tens
        of steps would otherwise draw a whole block per episode). A copy with a new
        generator or a new width refills at its next draw.
        """
        idx = np.atleast_1d(idx)
        widths = (
            np.full(idx.size, self.dim, dtype=np.intp)
            if widths is None
            else np.minimum(widths, self.dim)
        )
        fresh = [
            i
            for i, rng, w in zip(idx.tolist(), rngs, widths.tolist())
            if rng is not self._rngs[i] or w != self._width[i]
        ]
        for i, rng in zip(idx.tolist(), rngs):
            self._rngs[i] = rng
        self._width[idx] = widths
        wmax = int(self._width.max())
        if wmax != self._cbuf.shape[2]:
            self._alloc(wmax)
        if not fresh:
            return
        if len(fresh) == self._rows.size and len(set(fresh)) == len(fresh):
            self._common = self.block  # all copies start new streams together: shared position
        else:
            self._split()
            self._pos[fresh] = self.block

    def _split(self) -> None:
        """Leave the shared-position fast path (copies are about to drift apart)."""
        if self._common >= 0:
            self._pos[:] = self._common
            self._common = -1

    def _refill(self, rows) -> None:
        """Draw the next block of each copy in ``rows`` (ints) into ``_cbuf``."""
        for i in rows:
            rng = self._rngs[i]
            if rng is None:
                raise RuntimeError("reset() must be called before step()")
            w, out = self._width[i], self._cbuf[i]
            if w == out.shape[1]:
                rng.standard_normal((self.block, w), out=out)
            elif w:
                out[:, :w] = rng.standard_normal((self.block, w))
                out[:, w:] = 0.0
            else:
                out[:] = 0.0

    def _transpose_all(self) -> None:
        """Copy the freshly refilled ``_cbuf`` into the step-major ``_sbuf``."""
        records, sbuf = self._records, self._sbuf
        if records is None or sbuf is None:
            raise RuntimeError("NoiseStreams: no step-major buffer to transpose into")
        cb = self._cbuf.view(records)[..., 0]  # (n, block) records of `width` normals
        sb = sbuf.view(records)[..., 0]
        for c in range(0, self._rows.size, _CHUNK):
            sb[:, c : c + _CHUNK] = cb[c : c + _CHUNK].T
        self._s_ok = True

    def draw(self, frozen: np.ndarray | None = None) -> np.ndarray:
        """One ``(num_envs, width)`` array of standard normals, advancing every copy's stream.

        Copies flagged in the boolean mask ``frozen`` (about to be reset) get zeros and
        neither advance nor refill, so a reset right after leaves their streams exactly
        where a single env's would be. The array is read-only and valid for this step
        (cores that need to modify it copy it first).
        """
        if self._records is None:
            return self._cview[:, 0]
        if frozen is not None and not frozen.any():
            frozen = None
        if frozen is None and self._common >= 0:
            p = self._common
            if p >= self.block:
                self._refill(range(self._rows.size))  # once every `block` steps
                if self._sbuf is not None:
                    self._transpose_all()
                p = 0
            self._common = p + 1
            sview = self._sview
            return sview[p] if self._s_ok and sview is not None else self._cview[:, p]
        self._split()
        exhausted = self._pos >= self.block
        if frozen is not None:
            exhausted &= ~frozen
        if exhausted.any():  # once per copy every `block` steps
            idx = np.flatnonzero(exhausted)
            self._refill(idx.tolist())
            self._pos[idx] = 0
            self._s_ok = False
        if fast.gather_noise is not None:  # one compiled pass (same numbers)
            out = np.empty((self._rows.size, self._cbuf.shape[2]))
            lined_up = fast.gather_noise(
                self._cbuf, self._pos, self._no_frozen if frozen is None else frozen, out
            )
        else:
            if frozen is None:
                out = self._cbuf[self._rows, self._pos]
                self._pos += 1
            else:  # (a frozen copy may sit at the end of its block: read a valid row, zero it)
                out = self._cbuf[self._rows, np.minimum(self._pos, self.block - 1)]
                out[frozen] = 0.0
                self._pos += ~frozen
            lined_up = bool((self._pos == self._pos[0]).all())
        if lined_up:
            self._common = int(self._pos[0])  # lined up again: back to the fast path
        return out


#: Copies per chunk of the transposing copy into the step-major buffer.
_CHUNK = 256
#: Vector envs with at least this many copies keep the step-major copy of the noise blocks.
_STEP_MAJOR_MIN = 64

_WITHIN_ONE = (1.0).__ge__  # |v| <= 1 as a C-level predicate (False for NaN)


def check_action(action, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Validate a normalised action and saturate it like the amplifier.

    Returns the action clipped to [-1, 1] (float64, a new array) and a boolean array of the
    saturated entries (a new array: users keep their infos). Raises
    :class:`~vibrogym.errors.ActionError` for a wrong shape, NaN/inf entries (never
    silently clipped) or anything but real numbers (strings, bools, complex numbers,
    dicts, ragged lists are refused, never converted).

    Fast path: an action already inside [-1, 1] (the usual case) is recognised by one range
    test, which NaN and inf fail, and skips the finiteness search and the clip; small
    actions are tested on Python floats (``abs(v) <= 1`` mapped in C), which is cheaper than
    numpy calls on a few numbers.
    """
    try:
        raw = np.asarray(action)
    except ValueError:  # ragged nested lists
        raise ActionError(f"action {action!r} is not a rectangular array of numbers") from None
    if raw.dtype.kind not in "iuf":  # strings, bools, complex, objects (dicts, None ...)
        raise ActionError(
            f"action must be real numbers (float or int), got {raw.dtype} values: {action!r}"[:300]
        )
    a = np.array(raw, dtype=np.float64)
    if a.shape != shape:
        raise ActionError(f"action has shape {a.shape}, expected {shape}")
    if a.size <= _SMALL_ACTION:
        inside = all(map(_WITHIN_ONE, map(abs, a.tolist() if a.ndim == 1 else a.ravel().tolist())))
    else:
        inside = bool(np.minimum.reduce(a, axis=None) >= -1.0) and bool(
            np.maximum.reduce(a, axis=None) <= 1.0
        )
    if inside:
        return a, np.zeros(shape, dtype=bool)
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))
        raise ActionError(
            f"action contains NaN or inf at index {bad[0].tolist()}: {a.tolist()}"
            if a.size <= 16
            else f"action contains NaN or inf at {len(bad)} entries, first at {bad[0].tolist()}"
        )
    clipped = np.clip(a, -1.0, 1.0)
    return clipped, clipped != a


class BatchedCore(abc.ABC):
    """Physics and task of ``num_envs`` copies of one env, stepped by array operations.

    Subclasses set in ``__init__`` the attributes annotated below and implement the
    abstract methods; the linear envs are all one subclass,
    :class:`~vibrogym.envs.spec_core.LinearSpecCore`, that reads a declared plant
    (:class:`~vibrogym.envs.linear_spec.LinearPlantSpec`).

    Attributes
    ----------
    num_envs : int
        Number of copies.
    dt : float
        Control period (s).
    episode_steps : int
        Control steps per episode (the adapters truncate after them).
    single_observation_space : gymnasium.spaces.Box
        One copy's observation space (float32).
    single_action_space : gymnasium.spaces.Box
        One copy's action space, ``Box(-1, 1)`` float32.
    noise_dim : int
        Standard normals each copy consumes per step (see :meth:`noise_widths`).
    action_scale : (m,) array
        Physical units per unit of normalised action (the amplifier limits).
    config : EnvConfig
        The frozen, validated keyword arguments (``config_class.from_kwargs``).
    obs_map : ObservationMap
        What a copy observes (:mod:`vibrogym.envs.observation`).
    sensor_noise_std : float
        The configured sensor noise standard deviation (the sensors' unit).

    The privileged ``oracle_*`` methods (:class:`~vibrogym.envs.adapters.OracleAccess`) are
    only annotated here: a core defines those it has, the others stay undefined
    (``AttributeError``).
    """

    render_fps: int = 50
    config_class: ClassVar[type[EnvConfig]]

    num_envs: int
    dt: float
    episode_steps: int
    single_observation_space: Any
    single_action_space: Any
    noise_dim: int
    action_scale: np.ndarray
    config: Any
    obs_map: ObservationMap
    sensor_noise_std: float

    oracle_params: Callable[..., dict]
    oracle_model: Callable[..., Any]
    oracle_performance_model: Callable[..., Any]
    oracle_state: Callable[..., np.ndarray]
    oracle_noise: Callable[..., dict]
    oracle_state_map: Callable[..., np.ndarray]
    oracle_disturbances: Callable[..., dict]

    @abc.abstractmethod
    def __init__(self, num_envs: int, **config: Any) -> None:
        """Build ``num_envs`` copies from the env's keyword arguments ``config``."""

    @abc.abstractmethod
    def reset_copies(self, idx: np.ndarray, rngs: list, options: dict | None) -> None:
        """(Re)start copies ``idx`` with the scenario ``options`` (None: the env default)."""

    @abc.abstractmethod
    def observe(self) -> np.ndarray:
        """Measured signals of all copies, ``(num_envs, obs_dim)`` float32."""

    @abc.abstractmethod
    def step(self, action: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance all copies one control period; return ``(reward[n], terminated[n])``.

        ``noise`` (n, w) standard normals, ``w <= noise_dim`` (see :meth:`noise_widths`;
        missing trailing columns are zeros), is a read-only view, valid for this call (copy
        it before modifying it).
        """

    @abc.abstractmethod
    def info(self) -> dict[str, np.ndarray]:
        """Per-copy diagnostics of the current step (arrays with leading axis ``n``)."""

    def step_one(self, action: np.ndarray, noise: np.ndarray):
        """Optional fast path of the single env: :meth:`step` of a core with one copy.

        ``action`` (m,) float32/float64 inside [-1, 1] (checked by the caller), ``noise``
        (1, w) as for :meth:`step`. Returns ``(reward, terminated)`` as Python scalars, or
        None (the default) when the core has no fast path for this step, in which case
        the caller runs :meth:`step` with the same arguments; a core returning None must
        not have changed anything.
        """
        return

    def noise_widths(self, idx: np.ndarray) -> np.ndarray:
        """How many leading entries of the noise vector copies ``idx`` consume (optional hook).

        Called by the adapters right after :meth:`reset_copies`. The default, ``noise_dim``
        for every copy, draws the full vector; a core that knows a copy leaves trailing
        entries unused in its current scenario (no random force, no noise) returns fewer, and
        those normals are then not drawn at all. :meth:`step` must then accept noise arrays
        with fewer than ``noise_dim`` columns (the missing ones are zeros).
        """
        return np.full(np.size(idx), self.noise_dim, dtype=np.intp)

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
    def design_model(self, *args: Any, **kwargs: Any):  # (each env's own keywords)
        """Continuous-time :class:`~vibrogym.plants.linear.LinearModel` for design (physical units)."""

    @abc.abstractmethod
    def cost_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Q, R)`` in physical units: ``reward = -reward_scale * (y'Qy + u'Ru)``."""

    def design_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Q, R)`` that the model-based baselines design with (physical units); default the
        reward's :meth:`cost_weights`. An env overrides it where the reward's weights give a
        design that saturates its actuators (documented in the env)."""
        return self.cost_weights()

    @abc.abstractmethod
    def evaluation_hints(self, i: int = 0):
        """What the evaluation needs to score copy ``i``'s episode (not shown to controllers):
        a :class:`~vibrogym.envs.contracts.EvaluationHints` (the scored ``info`` keys, their
        names and units, the command key and limits, the excitation end, the natural
        frequencies, the settling floor)."""

    def design_parameters(self) -> dict:
        """The plant's nominal design facts beyond the design model (none by default)."""
        return {}

    def design_options(self) -> dict:
        """The keyword arguments :meth:`design_model` accepts, with their defaults."""
        return {
            k: p.default
            for k, p in inspect.signature(self.design_model).parameters.items()
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        }

    def design_prior(self):
        """The :class:`~vibrogym.envs.contracts.DesignPrior` a multi-model design may grid
        (the plant's declared uncertainty), or None (the default) when it declares none."""
        return None

    def performance_model(self, **kwargs):
        """The outputs ``z`` that the reward's ``Q`` weighs, as a
        :class:`~vibrogym.plants.linear.LinearModel` on the states of
        ``design_model(**kwargs)``; ``None`` (the default) when they are the measured outputs
        of the design model themselves."""
        return None

    @abc.abstractmethod
    def design_noise(self) -> dict:
        """``{"disturbance_std": (q,), "sensor_std": (p,)}``: nominal noise levels for designs."""


class Core(Protocol):
    """What the adapters (:mod:`vibrogym.envs.adapters`) drive: the interface of
    :class:`BatchedCore` (see it for each member), implemented by its subclasses and by the
    torch backends' device cores (:class:`~vibrogym.envs.torch_backend.TorchLinearCore`,
    :class:`~vibrogym.envs.amb_torch.AMBTorchCore`), which define the step on their tensors
    and forward the rest to their numpy host core. Arrays are numpy or torch (``Any``)."""

    render_fps: int
    num_envs: int
    dt: float
    episode_steps: int
    single_observation_space: Any
    single_action_space: Any
    noise_dim: int
    action_scale: np.ndarray
    config: Any
    obs_map: ObservationMap
    sensor_noise_std: float

    def oracle_params(self, i: int = 0) -> dict: ...

    def oracle_model(self, i: int = 0, **params: Any) -> Any: ...

    def oracle_performance_model(self, i: int = 0, **params: Any) -> Any: ...

    def oracle_state(self, i: int = 0) -> np.ndarray: ...

    def oracle_noise(self, i: int = 0) -> dict: ...

    def oracle_state_map(self, old: dict, new: dict) -> np.ndarray: ...

    def oracle_disturbances(self, i: int = 0) -> dict: ...

    def reset_copies(self, idx: np.ndarray, rngs: list, options: dict | None) -> None: ...

    def observe(self) -> Any: ...

    def step(self, action: Any, noise: np.ndarray) -> tuple[Any, Any]: ...

    def step_one(self, action: np.ndarray, noise: np.ndarray) -> Any: ...

    def noise_widths(self, idx: np.ndarray) -> np.ndarray: ...

    def info(self) -> dict: ...

    def info_copy(self, i: int) -> dict: ...

    def render_copy(self, i: int) -> np.ndarray: ...

    def design_model(self, *args: Any, **kwargs: Any) -> Any: ...

    def cost_weights(self) -> tuple[np.ndarray, np.ndarray]: ...

    def design_weights(self) -> tuple[np.ndarray, np.ndarray]: ...

    def evaluation_hints(self, i: int = 0) -> Any: ...

    def design_parameters(self) -> dict: ...

    def design_options(self) -> dict: ...

    def design_prior(self) -> Any: ...

    def performance_model(self, **kwargs: Any) -> Any: ...

    def design_noise(self) -> dict: ...
