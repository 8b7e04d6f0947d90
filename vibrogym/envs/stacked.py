"""The batched core of the linear structural envs: one stacked matrix product per step.

A linear env (:mod:`~vibrogym.envs.inverted_l`, :mod:`~vibrogym.envs.beam`) simulates the
ZOH discretization ``x' = Ad x + Bd u + Ed f``, ``y = C x' + D u + F f`` of its plant with the
normalised action ``a`` (``u = s a``, ``s`` the actuator scale) and one scalar excitation
force ``f``. :class:`StackedLinearCore` writes both equations as one product of a row
``[a, f, x]`` with the stacked matrix

.. math::

    M = \\begin{bmatrix} s B_d^T & s (B_d^T C^T + D^T) & s I \\\\
                         E_d^T & E_d^T C^T + F^T & 0 \\\\
                         A_d^T & A_d^T C^T & 0 \\end{bmatrix}

whose result is ``[x', y, u]``: the next state, the noise-free outputs and the applied
physical input, from which the reward is one more product (``[y, u]^2 @ w`` with the diagonal
cost weights ``w``). The work buffers are feature-major, ``(width, n)`` with the rows
``[a | f | x | y | u]``, so that the product ``M' @ [a; f; x]`` of one buffer's first rows
lands in the other buffer's last rows: two buffers alternate, no state is copied, and every
per-signal operation runs over a contiguous row of all copies. Per step and batch the hot path is seven numpy
calls (action copy, product, noise scaling, noisy measurement, reward, terminated flags),
plus the excitation force on the steps that have one.

Action history (``obs_actions=True``, :meth:`StackedLinearCore._init_observation`): the
step also appends the applied (clipped) action to the window's ``abuf`` (one shifted copy
of ``(n, W, m)`` float32, in :meth:`StackedLinearCore.step` and after the compiled
:meth:`StackedLinearCore.step_one`), and the observation appends it after the sensors. Off
(the default) nothing of it runs and the observation is the sensor window alone.

Results match the plain two-equation update to rounding (the products are associated
differently: ``C (Ad x)`` becomes ``(C Ad) x``), about 1e-15 relative.

Step counters: ``k`` (per copy, steps since its reset) is ``t - t0`` with ``t`` one Python
integer for the whole batch, so the hot path never touches a per-copy counter array.

Precision: ``dtype`` (``"float64"``, the default, or ``"float32"``) is the type of the stacked
matrices, the work buffers, the scaled noise and the reward; the excitation filter state and
the payload re-projection stay float64 (they are written into the buffers). float32 halves the
memory traffic of the product; its error against float64 is measured in
``tests/test_float32.py`` and ``docs/backends.md``.

The step itself is :func:`vibrogym.envs.functional.linear_step` (written once against the
array API; here with the numpy work buffers as ``out=``). Backends that keep the state
elsewhere (:mod:`vibrogym.envs.torch_backend`) drive the core through the small public
protocol :class:`LinearCoreProtocol`: :meth:`StackedLinearCore.begin_step` (noise scaling,
event schedule, excitation force: host bookkeeping), the product on their own arrays,
:meth:`StackedLinearCore.end_step` (count the step, run scheduled events, return their
state maps), and :meth:`StackedLinearCore.info_from` (the ``info`` dict from the signals,
in any array library).
"""

from __future__ import annotations

import abc
from typing import Protocol

import numpy as np

from vibrogym.envs.batched import BatchedCore
from vibrogym.envs.excitation import EventSchedule, ForceExcitation, ObservationWindow
from vibrogym.envs.fast import HAVE_NUMBA, linear_step_one
from vibrogym.envs.functional import linear_step
from vibrogym.envs.observation import ObservationMap, ObservationPart
from vibrogym.errors import ParameterError, check_choice

#: Allowed values of the ``dtype`` keyword of the linear envs.
DTYPES = ("float32", "float64")


def check_dtype(value) -> np.dtype:
    """The numpy dtype named by ``value`` (``"float32"``/``"float64"`` or the numpy types);
    :class:`~vibrogym.errors.ParameterError` naming ``dtype`` otherwise."""
    name = value
    if not isinstance(value, str):
        try:
            name = np.dtype(value).name
        except TypeError:
            pass
    return np.dtype(check_choice("dtype", name, DTYPES))


def _copy_numpy(a: np.ndarray) -> np.ndarray:
    """The copy of the numpy ``info``: a new array with ``a``'s values and memory layout
    (``"K"``: a plain memory copy of the feature-major rows, not a transpose)."""
    return a.copy("K")


class LinearCoreProtocol(Protocol):
    """What a backend needs from a linear core (:class:`StackedLinearCore` implements it).

    Sizes ``num_envs`` (n), ``nx``, ``m``, ``q``, ``p``; ``dt`` (s); ``obs_map``
    (:class:`~vibrogym.envs.observation.ObservationMap`); ``window``
    (:class:`~vibrogym.envs.excitation.ObservationWindow`, its ``buf`` (n, W, p) float32 and,
    with ``obs_actions``, ``abuf`` (n, W, m) float32, else None);
    ``action_scale`` (m,); the state views ``x`` (n, nx), ``y_true`` (n, q), ``input``
    (n, m), ``force`` (n,) and the step counts ``k`` (n,).
    """

    num_envs: int
    nx: int
    m: int
    q: int
    p: int
    dt: float

    @property
    def reward_weights(self) -> np.ndarray:
        """(q + m,) reward per squared ``[y, u]``."""

    def model_groups(self) -> list:
        """``[(model index, copies (k,) int array), ...]``: which model each copy runs."""

    def discrete_matrices(self, model: int) -> dict:
        """``{"Ad", "Bd", "Ed", "C", "D", "F"}`` of model ``model`` (float64, read-only)."""

    def begin_step(self, noise: np.ndarray) -> tuple:
        """Host bookkeeping before a step; returns ``(sensor noise (p, n) or None, force
        (n,) N or None when zero, event)``."""

    def end_step(self, event: bool, state=None):
        """Count the step; on event steps write ``state`` (None or ``(x, y, u)`` copy-major
        numpy arrays) first, run the events and return their state maps (or None)."""

    def info_from(self, x, y, u, f, time, copy) -> dict:
        """The ``info`` dict from the signals (any array library)."""


class StackedLinearCore(BatchedCore):
    """Batched linear structural core (see the module docstring); subclasses set the model.

    The linear envs' one subclass is :class:`~vibrogym.envs.spec_core.LinearSpecCore`,
    which reads a declared plant. A subclass sets ``self.models`` (a list of stacked
    matrices, :func:`~vibrogym.envs.functional.stacked_matrix`), ``self.model_id`` ((n,)
    index per copy) and ``self.noise_std`` ((n, 1) sensor noise per copy), calls
    :meth:`_init_stacked` in its ``__init__`` (then :meth:`_init_observation` and
    :meth:`_regroup`) and :meth:`_start` from ``reset_copies`` (after
    ``self.excitation.reset``), and may override :meth:`_on_event` (called after the state
    update on steps with scheduled events, e.g. payload changes); whatever changes
    ``model_id`` outside :meth:`_start` must call :meth:`_regroup` afterwards (the hot
    path's per-model groups). The first ``p`` of the ``q`` outputs are measured; the noise
    row is ``[sensor noises (p), random-force innovation]``.
    """

    models: list[np.ndarray]  # set by the subclass (see above)
    model_id: np.ndarray
    noise_std: np.ndarray

    def _init_stacked(
        self,
        num_envs: int,
        nx: int,
        m: int,
        q: int,
        p: int,
        weights: np.ndarray,
        obs_window: int,
        dtype="float64",
        obs_actions: bool = False,
    ) -> None:
        """Allocate the work buffers. ``weights`` ((q + m,)): reward per squared output/input;
        ``dtype``: see the module docstring (checked with :func:`check_dtype`);
        ``obs_actions``: keep the action history of the observation (see
        :meth:`_init_observation`)."""
        n = self.num_envs = int(num_envs)
        self.dtype = dt = check_dtype(dtype)
        self._zero = dt.type(0.0)
        self.nx, self.m, self.q, self.p = nx, m, q, p
        self.state_dim = nx
        width = m + 1 + nx + q + m
        # feature-major work buffers (width, n): every per-signal operation of the step runs
        # over one contiguous row of n copies (numpy loops over (n, 2) arrays row by row)
        self._bufs = (np.zeros((width, n), dt), np.zeros((width, n), dt))
        self._cur = 0
        self._fzero = [True, True]
        self._w = np.ascontiguousarray(weights, dtype=dt)
        self._sq = np.zeros((q + m, n), dt)
        # the noise row is scaled copy-major: the rows of the noise blocks lie far apart in
        # memory, and reading each row once (not once per signal) is what keeps that cheap
        self._scale = np.zeros((n, p + 1), dt)  # [sensor noise std (p), random-force gain]
        self._parts: dict = {}  # noise width -> (scale, scaled noise, its (p, n) sensor part, innovation)
        self._t = 0
        self._t0 = np.zeros(n, dtype=np.int64)
        self.schedule = EventSchedule(n)
        self.excitation = ForceExcitation(n, self.dt, self.schedule)
        self.window = ObservationWindow(n, obs_window, p, m if obs_actions else 0)
        # None: all copies share the model self._MT; else (MT, copies) per model
        self._groups: list[tuple[np.ndarray, np.ndarray]] | None = None
        self._make_views()

    def _init_observation(self, mode: str, sensor_scale, state_scale) -> None:
        """Set :attr:`obs_map` and ``single_observation_space``: the sensors (or the state) of
        :class:`~vibrogym.envs.observation.ObservationMap` and, with the action history of
        :meth:`_init_stacked` (``obs_actions=True``), the part ``"actions"``: the last
        ``obs_window`` applied actions, normalised and clipped as the action space (bounds
        [-1, 1], scale ``action_scale`` per entry), oldest first, ``m`` entries per step.
        Requires ``action_scale`` and :meth:`_init_stacked` first."""
        window = self.window
        parts: tuple[ObservationPart, ...] = ()
        if window.m:
            parts = (
                ObservationPart("actions", np.tile(self.action_scale, window.window), -1.0, 1.0),
            )
        self.obs_map = ObservationMap(mode, sensor_scale, state_scale, window.window, parts)
        if window.m and self.obs_map.is_state:
            raise ParameterError(
                "obs_actions = True needs observation='sensors' (the state "
                "already holds the whole history)"
            )
        self.single_observation_space = self.obs_map.space

    def layout(self) -> dict:
        """Rows of the work buffers by name (slices; ``"f"`` an int): ``a`` action, ``f`` force,
        ``in`` the product's input ``[a, f, x]``, ``out`` its result ``[x', y, u]``, ``x``,
        ``y``, ``meas`` (the measured first ``p`` outputs), ``u``, ``yu``."""
        m, nx, q, p = self.m, self.nx, self.q, self.p
        cut = m + 1 + nx
        return {
            "a": slice(0, m),
            "f": m,
            "in": slice(0, cut),
            "out": slice(m + 1, None),
            "x": slice(m + 1, cut),
            "y": slice(cut, cut + q),
            "meas": slice(cut, cut + p),
            "u": slice(cut + q, None),
            "yu": slice(cut, None),
        }

    def _make_views(self) -> None:
        rows = self.layout()
        self._views = [{k: b[r] for k, r in rows.items()} for b in self._bufs]
        self._parts = {}
        self._last_T = self.window.last.T  # (p, n) float32 view of the newest sample

    def __getstate__(self):
        state = dict(self.__dict__)
        for key in ("_views", "_parts", "_last_T"):
            del state[key]  # views would be pickled as copies: rebuilt from the buffers
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._make_views()

    # -- state views (copy-major views of the buffer holding the current step) ----------
    @property
    def k(self) -> np.ndarray:
        """``(n,)`` steps since each copy's reset (a new array)."""
        return self._t - self._t0

    @property
    def x(self) -> np.ndarray:
        """``(n, nx)`` state of all copies (a view; valid until the next step)."""
        return self._views[self._cur]["x"].T

    @property
    def y_true(self) -> np.ndarray:
        """``(n, q)`` noise-free outputs after the step just taken (a view)."""
        return self._views[self._cur]["y"].T

    @property
    def input(self) -> np.ndarray:
        """``(n, m)`` applied physical inputs of the step just taken (a view)."""
        return self._views[self._cur]["u"].T

    @property
    def force(self) -> np.ndarray:
        """``(n,)`` excitation force of the step just taken (N; a view)."""
        return self._views[1 - self._cur]["f"]

    def _row(self, i: int) -> np.ndarray:
        """``[y (q), u (m)]`` of copy ``i`` after the step just taken (a new array)."""
        return self._views[self._cur]["yu"][:, i].copy()

    def _time_force(self, i: int) -> tuple:
        """``(time (s), excitation force (N))`` of copy ``i`` as numpy scalars (single env)."""
        b = 1 - self._cur
        force = self._zero if self._fzero[b] else self._views[b]["f"][i]
        return np.float64((self._t - int(self._t0[i])) * self.dt), force

    # -- reset helpers -------------------------------------------------------------------
    def _regroup(self) -> None:
        """Group the copies by model (``_groups`` None when all share one): the transposed
        stacked matrices the hot path multiplies, rebuilt from ``models`` and ``model_id``."""
        ids, dt = np.unique(self.model_id), self.dtype
        self._MT = np.ascontiguousarray(self.models[int(ids[0])].T, dtype=dt)
        self._groups = (
            None
            if ids.size == 1
            else [
                (
                    np.ascontiguousarray(self.models[int(g)].T, dtype=dt),
                    np.flatnonzero(self.model_id == g),
                )
                for g in ids
            ]
        )

    def _start(self, idx, x0: np.ndarray, y0: np.ndarray) -> None:
        """Start copies ``idx`` at state ``x0`` with outputs ``y0``, no input, no force."""
        self.x[idx] = x0
        self.y_true[idx] = y0
        self.input[idx] = 0.0
        for b in self._views:
            b["f"][idx] = 0.0
        self._t0[idx] = self._t
        self._scale[idx, : self.p] = self.noise_std[idx]
        self._scale[:, self.p] = self.excitation.random_gain
        self._parts = {}
        self.window.reset(idx, y0[..., : self.p])
        self._regroup()
        self.schedule.recount(self.k)

    def noise_widths(self, idx):
        """Normals per step of copies ``idx``: all ``p + 1`` if the copy has sensor noise or a
        random force, none if it has neither (its trajectory does not depend on them, and
        the rng serves nothing else, so dropping them changes no trajectory)."""
        idx = np.atleast_1d(idx)
        random = self.excitation.random_window[idx, 1] > self.excitation.random_window[idx, 0]
        noisy = self.noise_std[idx, 0] > 0
        return np.where(random | noisy, self.p + 1, 0).astype(np.intp)

    def _noise_parts(self, w: int) -> tuple:
        """Contiguous work arrays for noise rows of width ``w`` (0, p or p + 1; the missing
        entries are zeros): ``(scale or None, scaled noise, sensor part (p, n), innovation)``."""
        n, p, dt = self.num_envs, self.p, self.dtype
        parts: tuple[np.ndarray | None, np.ndarray, np.ndarray, np.ndarray]
        if w == 0:
            zeros = np.zeros((n, p + 1), dt)
            parts = (None, zeros, zeros[:, :p].T, zeros[:, p])
        else:
            e = np.zeros((n, w), dt)
            innovation = e[:, p] if w > p else np.zeros(n, dt)
            parts = (np.ascontiguousarray(self._scale[:, :w]), e, e[:, :p].T, innovation)
        self._parts[w] = parts
        return parts

    # -- the hot path --------------------------------------------------------------------
    def step(self, action, noise):
        b = self._cur
        src, dst = self._views[b], self._views[1 - b]
        np.copyto(src["a"], action.T)
        if self.window.m:
            self.window.push_actions(action)
        parts, event = self._excite(b, noise)
        _, _, reward = linear_step(
            self._MT,
            src["in"],
            self._w,
            self.window.buf,
            parts[2],
            nx=self.nx,
            p=self.p,
            groups=self._groups,
            between=lambda out: (self._advance(event), out)[1],
            out=dst["out"],
            last_T=self._last_T,
            sq=self._sq,
        )
        return reward, np.zeros(self.num_envs, dtype=bool)

    # -- the public core protocol (LinearCoreProtocol) -----------------------------------
    @property
    def reward_weights(self) -> np.ndarray:
        """(q + m,) reward per squared ``[y, u]`` (negative, ``dt``-scaled; read-only view)."""
        w = self._w.view()
        w.flags.writeable = False
        return w

    def model_groups(self) -> list:
        """``[(model index, copies), ...]``: the copies (int arrays) that run each model of
        ``self.models`` now (one entry when all share one)."""
        ids = np.unique(self.model_id)
        return [(int(g), np.flatnonzero(self.model_id == g)) for g in ids]

    @abc.abstractmethod
    def discrete_matrices(self, model: int) -> dict:
        """``{"Ad", "Bd", "Ed", "C", "D", "F"}``: the ZOH model ``self.models[model]`` is
        stacked from (float64; outputs in the env's units)."""

    def begin_step(self, noise: np.ndarray) -> tuple:
        """Bookkeeping before a step whose product a backend runs on its own arrays:
        returns ``(sensor noise, force, event)``, the scaled sensor noise ``(p, n)`` (None
        when no copy draws any), the excitation force ``(n,)`` in N (None when zero) and
        whether a scheduled event falls on this step (pass it to :meth:`end_step`)."""
        b = self._cur
        parts, event = self._excite(b, noise)
        return (
            None if parts[0] is None else parts[2],
            None if self._fzero[b] else self._views[b]["f"],
            event,
        )

    def end_step(self, event: bool, state=None):
        """After the product: count the step; on event steps with ``state`` (``(x, y, u)``:
        the backend's result, copy-major numpy arrays) written into the work buffers first,
        run the events. Returns the events' state maps (see :meth:`_on_event`) or None."""
        return self._advance(event, state)

    def info_from(self, x, y, u, f, time, copy) -> dict:
        """The ``info`` dict from the signals of the current step (see :meth:`_info_from`)."""
        return self._info_from(x, y, u, f, time, copy)

    def _excite(self, b: int, noise: np.ndarray) -> tuple:
        """Bookkeeping before the product of a step from buffer ``b``: scale the noise row,
        tick the event schedule and write the excitation force into buffer ``b``'s force
        row. Returns ``(noise parts of _noise_parts, event)``; ``event``: some copy has a
        scheduled event on this step (pass it to :meth:`_advance`)."""
        parts = self._parts.get(noise.shape[1]) or self._noise_parts(noise.shape[1])
        if parts[0] is not None:
            np.multiply(noise, parts[0], out=parts[1])
        sched = self.schedule
        event = not sched.quiet
        if not event:
            sched.quiet -= 1
        if event or self.excitation.random_any or not self._fzero[b]:
            self._fzero[b] = self.excitation.write(
                self.k, event, parts[3], self._views[b]["f"], self._fzero[b]
            )
        return parts, event

    def _advance(self, event: bool, state=None):
        """After the product: the result buffer becomes the current one, the step is counted
        and, on event steps, :meth:`_on_event` runs (after ``state`` is written, see
        :meth:`end_step`) and the schedule is recounted; returns its state maps."""
        self._cur = 1 - self._cur
        self._t += 1
        if event:
            if state is not None:
                self.x[...], self.y_true[...], self.input[...] = state
            maps = self._on_event()
            self.schedule.recount(self.k)
            return maps
        return None

    def step_one(self, action, noise):
        """The compiled single-copy step (:func:`vibrogym.envs.fast.linear_step_one`) on quiet
        steps without a random force; None (use :meth:`step`) otherwise or without numba."""
        b = self._cur
        if (
            not HAVE_NUMBA
            or not self.schedule.quiet
            or self.excitation.random_any
            or not self._fzero[b]
            or self._groups is not None
        ):
            return None
        self.schedule.quiet -= 1
        reward = linear_step_one(
            action,
            noise[0],
            self._scale[0],
            self._bufs[b],
            self._bufs[1 - b],
            self._MT,
            self.window.buf[0],
            self._w,
        )
        if self.window.m:
            self.window.push_actions(action)
        self._cur = 1 - b
        self._t += 1
        return reward, False

    def _on_event(self):
        """Scheduled events after the state update (``self.k`` already advanced). Returns
        None, or the linear maps they applied, for backends that keep the state elsewhere:
        a dict with ``cols`` (h,) the copies hit, ``S`` (h, nx, nx), ``C`` (h, q, nx), ``D``
        (h, q, m), ``F`` (h, q): ``x <- S x``, then ``y <- C x + D u + F f`` per copy."""
        return None

    # -- privileged interface shared by the linear envs (bounds only: OracleAccess) -----
    def oracle_performance_model(self, i: int = 0, **params):
        """PRIVILEGED. :meth:`oracle_model` with the outputs the reward weighs (here the
        measured outputs; an env with a separate performance output overrides it)."""
        return self.oracle_model(i, **params)

    def oracle_state(self, i: int = 0) -> np.ndarray:
        """PRIVILEGED. Copy ``i``'s simulation state (float64, a copy)."""
        return np.array(self.x[i], dtype=float)

    def oracle_noise(self, i: int = 0) -> dict:
        """PRIVILEGED. Copy ``i``'s true noise: ``sensor_std`` ((p,), the measured outputs'
        units), ``force_std`` (N, the random tip force's stationary std, 0 without one) and
        ``force_pole`` (its first-order low-pass pole per step: ``f+ = a f + sqrt(1-a^2)
        force_std w``)."""
        return {
            "sensor_std": np.full(self.p, float(self.noise_std[i, 0])),
            "force_std": float(self.excitation.random_std[i]),
            "force_pole": float(self.excitation.random_pole[i]),
        }

    def observe(self):
        """The observation of :attr:`obs_map` (:mod:`vibrogym.envs.observation`; a new array):
        the sensor window (or the state), then the action history with ``obs_actions``."""
        acts = self.window.actions
        return self.obs_map(self.window.obs, self.x, () if acts is None else (acts,))

    def info(self):
        return self._info_from(
            self.x, self.y_true, self.input, self.force, self.k * self.dt, _copy_numpy
        )

    @abc.abstractmethod
    def _info_from(self, x, y, u, f, time, copy) -> dict:
        """The ``info`` dict from the signals of the current step: ``x`` (n, nx), ``y``
        (n, q), ``u`` (n, m), ``f`` (n,), ``time`` (n,) s (a new array), in any array
        library; ``copy(a)`` returns a new array of that library from one of them or from a
        numpy array of the core's configuration (e.g. per-copy parameters). Subclasses
        define the keys (see each env's docstring)."""
