"""An optional torch backend for the vector envs of the linear structural envs.

:class:`TorchVectorEnv` is a ``gymnasium.vector.VectorEnv`` whose observations, rewards,
flags and infos are torch tensors on a chosen ``device`` (``"cpu"`` or a CUDA device), for
users who train on GPUs. It is the numpy vector env (:class:`~vibrogym.envs.adapters.CoreVectorEnv`
with its seeding, autoreset and truncation, unchanged) around a :class:`TorchLinearCore`, which
keeps the state of all copies on the device and reuses the numpy core
(:class:`~vibrogym.envs.stacked.StackedLinearCore`) for all bookkeeping.

What runs where, per step:

* **device**: the step :func:`vibrogym.envs.functional.linear_step` (the stacked product
  ``[a, f, x] -> [x', y, u]`` of all copies, one per payload group selected with ``where``,
  the noisy measurement, the observation window, the reward), out-of-place, so autograd
  follows it (see "Gradients" below); the action check and saturation; the info tensors;
* **host** (the numpy core through its public
  :class:`~vibrogym.envs.stacked.LinearCoreProtocol`): seeding and the per-copy noise
  streams (:class:`~vibrogym.envs.batched.NoiseStreams`: copy ``i`` equals the numpy env
  seeded ``seed + i``), the noise scaling, the event schedule and the excitation force (the
  random force filter runs there when a copy has one), resets, and the payload changes of
  the inverted-L env (on event steps the state goes device -> host, the numpy core picks the
  new models and returns the re-projection maps, which are applied on the device).

Transfers per step: the scaled sensor noise ``(p, n)`` and, on steps with a force, the force
row ``(n,)`` host -> device (the noise blocks are drawn per 256 steps on the host but handed
out per step); the action check reads one scalar back (``max |a|``: NaN and out-of-range
actions); terminations and truncations are built on the host ``(n,)`` and sent over.

Gradients: :meth:`TorchVectorEnv.model_parameters` (the discrete model matrices, leaf
tensors), :meth:`TorchVectorEnv.set_state` (an initial state that may require grad),
:meth:`TorchVectorEnv.detach` (cut the graph: truncated back-propagation through time); a
reset of all copies starts a new graph. Gymnasium's numpy-only vector wrappers run through
:func:`numpy_wrapped`. See ``docs/backends.md`` ("Gradients").

Returned values: observations float32 ``(n, obs_dim)``; rewards ``(n,)`` in the env's
``dtype`` (``torch.float64`` default, or ``torch.float32``: the reward is computed on the
device in that precision, and float32 is what RL libraries train with anyway);
terminations/truncations bool ``(n,)``; ``infos`` a dict of tensors with a leading copy axis,
each key ``k`` paired with a bool mask ``_k``: the env's keys (``time`` float64 s, the
configuration entries float64, the signals in ``dtype``; see each env's docstring) plus
``saturated`` (bool ``(n, m)``), and in ``SAME_STEP`` mode ``final_obs`` / ``final_info``.

``obs_actions=True`` is supported: the action history is a device tensor updated out of
place from the checked, clipped actions (gradients reach them), equal to the numpy env's.

Only the linear envs (``vibrogym/InvertedL-v1``, ``vibrogym/ViscoelasticBeam-v1``) are
supported: the AMB spindle's step is nonlinear (sub-steps with the exact magnet forces,
touchdown detection per copy) and is not served here (``make_vec(..., backend="torch")``
gives it :class:`~vibrogym.envs.amb_torch.AMBTorchVectorEnv`); asking this class for it raises
:class:`~vibrogym.errors.ParameterError`. The CUDA path is written for but has not been
tested on a GPU here (the development machine has none; ``docs/backends.md`` names the
untested code paths); the tests run on the CPU.
"""

from __future__ import annotations

import functools
from typing import Any, Protocol

import numpy as np
import torch
from gymnasium.envs.registration import load_env_creator
from gymnasium.vector import AutoresetMode

from vibrogym.envs.adapters import CoreVectorEnv
from vibrogym.envs.batched import Core
from vibrogym.envs.functional import linear_step, stacked_matrix
from vibrogym.envs.stacked import StackedLinearCore, check_dtype
from vibrogym.errors import ActionError, ParameterError, ShapeError

#: torch dtypes by name (the ``dtype`` argument of :class:`TorchVectorEnv`).
TORCH_DTYPES = {"float32": torch.float32, "float64": torch.float64}


def resolve_dtype(dtype) -> tuple[torch.dtype, str]:
    """``(torch dtype, numpy name)`` of ``dtype``: ``torch.float32``/``torch.float64``, their
    names or the numpy types; :class:`~vibrogym.errors.ParameterError` otherwise."""
    for name, td in TORCH_DTYPES.items():
        if dtype is td:
            return td, name
    name = check_dtype(dtype).name
    return TORCH_DTYPES[name], name


def resolve_device(device) -> torch.device:
    """``device`` as a ``torch.device`` that can hold a tensor now, or
    :class:`~vibrogym.errors.ParameterError` naming ``device``."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError, ValueError) as exc:
        raise ParameterError(f"device = {device!r} is not a torch device ({exc})") from None
    try:
        torch.empty(1, device=dev)
    except (RuntimeError, AssertionError, ValueError) as exc:  # e.g. CUDA not available
        raise ParameterError(f"device = {device!r} is not available here ({exc})") from None
    return dev


def _host_vector_class(env_id: str):
    from vibrogym.envs import ENV_IDS

    if env_id not in ENV_IDS:
        raise ParameterError(f"env_id = {env_id!r} is not one of {sorted(ENV_IDS)}")
    cls = load_env_creator(ENV_IDS[env_id][1])  # a CoreVectorEnv subclass
    core_class = getattr(cls, "core_class", None)
    if not (isinstance(core_class, type) and issubclass(core_class, StackedLinearCore)):
        from vibrogym.envs.catalog import env_ids

        linear = sorted(env_ids(linear=True))
        raise ParameterError(
            f"the torch backend supports only the linear envs {linear}, not {env_id!r} (its "
            "step is nonlinear: sub-steps with the exact magnet forces and touchdown; use "
            "backend='numpy')"
        )
    return cls


class TorchLinearCore:
    """A linear core whose state lives on a torch device, out-of-place (differentiable).

    ``host`` is the numpy core (built with the same ``dtype``): it keeps the configuration,
    the scenarios, the schedule, the excitation and the noise scaling, and is driven through
    its public protocol (:class:`~vibrogym.envs.stacked.LinearCoreProtocol`). This class
    keeps the state ``x`` (nx, n), outputs ``y`` (q, n), inputs ``u`` (m, n), force ``f``
    (n,) and the observation window (n, W, p) as tensors, replaced (never written in place)
    by :func:`vibrogym.envs.functional.linear_step` every step, so that autograd follows a
    whole episode (see :meth:`TorchVectorEnv.detach`, :meth:`TorchVectorEnv.set_state`,
    :meth:`TorchVectorEnv.model_parameters`). Attributes it does not define (``dt``,
    ``episode_steps``, the spaces, ``noise_dim``, ``noise_widths``, the design interface ...)
    are the host core's.
    """

    def __init__(self, host: StackedLinearCore, device: torch.device, dtype: torch.dtype):
        self.host, self.device, self.dtype = host, device, dtype
        n = self.num_envs = host.num_envs
        self._on_cpu = device.type == "cpu"
        self._x = torch.zeros((host.nx, n), dtype=dtype, device=device)
        self._y = torch.zeros((host.q, n), dtype=dtype, device=device)
        self._u = torch.zeros((host.m, n), dtype=dtype, device=device)
        self._f = torch.zeros(n, dtype=dtype, device=device)
        self._win = torch.zeros(host.window.buf.shape, dtype=torch.float32, device=device)
        # obs_actions: the last W applied actions (n, W, m) float32, oldest first (as the host's
        # ObservationWindow.abuf; out-of-place like the window, so gradients reach the actions)
        abuf = host.window.abuf
        self._awin = (
            None if abuf is None else torch.zeros(abuf.shape, dtype=torch.float32, device=device)
        )
        om = host.obs_map  # declared scales (vibrogym.envs.observation)
        self._obs_scale = torch.tensor(
            np.tile(om.sensor_scale, host.window.window), dtype=torch.float32, device=device
        )
        self._state_scale = torch.tensor(om.state_scale, dtype=dtype, device=device)
        self._w = torch.tensor(np.array(host.reward_weights), dtype=dtype, device=device)
        self._zero_row = torch.zeros((1, n), dtype=dtype, device=device)
        self._params: list[dict] = []  # per host model: discrete matrices (leaf tensors)
        self._MT: dict[int, torch.Tensor] = {}  # per host model: stacked matrix (cached)
        self._groups: list[tuple[int, torch.Tensor]] | None = None  # (model, copies mask)
        self._ids: np.ndarray | None = None
        self._single: int  # the model of all copies when _groups is None (_sync_models)

    def __getattr__(self, name):
        if name.startswith("_") or name == "host":
            raise AttributeError(name)
        return getattr(self.host, name)

    # -- host <-> device -------------------------------------------------------------------
    def _put(self, a) -> torch.Tensor:
        """A host array on the device (shares memory on the CPU; used at once)."""
        t = torch.from_numpy(np.ascontiguousarray(a))
        return t if self._on_cpu else t.to(self.device)

    def model_parameters(self) -> list[dict]:
        """Per model of the host core (index as its ``model_id``): the discrete matrices
        ``{"Ad", "Bd", "Ed", "C", "D", "F"}`` as leaf tensors in ``dtype`` (the ones the
        simulation uses: set ``requires_grad_()`` on them, then :meth:`detach` to rebuild
        the stacked matrices from them)."""
        while len(self._params) < len(self.host.models):
            mats = self.host.discrete_matrices(len(self._params))
            self._params.append(
                {
                    k: torch.tensor(np.array(v), dtype=self.dtype, device=self.device)
                    for k, v in mats.items()
                }
            )
        return self._params

    def _model_T(self, i: int) -> torch.Tensor:
        if i not in self._MT:
            P = self.model_parameters()[i]
            AdT, BdT, EdT, CT, DT, FT = (P[k].T for k in ("Ad", "Bd", "Ed", "C", "D", "F"))
            self._MT[i] = stacked_matrix(AdT, BdT, EdT, CT, DT, FT, self.host.action_scale).T
        return self._MT[i]

    def _sync_models(self) -> None:
        """The model groups of the host (after resets and events)."""
        h = self.host
        ids = h.model_id.copy()
        if self._ids is not None and np.array_equal(ids, self._ids):
            return
        self._ids = ids
        groups = h.model_groups()
        self._groups = (
            None
            if len(groups) == 1
            else [(g, self._put(np.isin(np.arange(self.num_envs), cols))) for g, cols in groups]
        )
        self._single = groups[0][0]

    def _stacked(self):
        """``(MT, groups)`` for :func:`~vibrogym.envs.functional.stacked_product`."""
        if self._groups is None:
            return self._model_T(self._single), None
        return None, [(self._model_T(g), mask) for g, mask in self._groups]

    def detach(self) -> None:
        """Cut the autograd graph: the state, outputs, force and window become leaves
        (truncated back-propagation through time), and the stacked matrices are rebuilt
        from :meth:`model_parameters` on the next step."""
        self._x, self._y, self._u, self._f, self._win = (
            t.detach() for t in (self._x, self._y, self._u, self._f, self._win)
        )
        if self._awin is not None:
            self._awin = self._awin.detach()
        self._MT.clear()

    def set_state(self, x: torch.Tensor) -> None:
        """Replace the state of all copies by ``x`` ((n, nx), may require grad): the outputs
        become ``C x + D u + F f`` of each copy's model and the newest window sample their
        noise-free measured part (as a reset does)."""
        h = self.host
        if tuple(x.shape) != (self.num_envs, h.nx):
            raise ShapeError(
                f"state has shape {tuple(x.shape)}, expected ({self.num_envs}, {h.nx})"
            )
        self._x = x.to(device=self.device, dtype=self.dtype).T
        self._sync_models()
        self._y = self._outputs(self._x)
        self._win = torch.cat([self._win[:, :-1], self._y[: h.p].T[:, None].float()], dim=1)

    def _outputs(self, x):
        """``C x + D u + F f`` of every copy with its model's matrices (feature-major)."""
        groups = [(self._single, None)] if self._groups is None else self._groups
        y = None
        for g, mask in groups:
            P = self.model_parameters()[g]
            yg = P["C"] @ x + P["D"] @ self._u + P["F"][:, :1] * self._f
            y = yg if y is None or mask is None else torch.where(mask, yg, y)
        return y

    # -- BatchedCore interface ---------------------------------------------------------------
    def reset_copies(self, idx, rngs, options) -> None:
        """The host core restarts copies ``idx``; their columns replace the device's. When
        every copy restarts, the tensors start a new autograd graph (and the stacked
        matrices are rebuilt from :meth:`model_parameters`); a partial reset keeps the
        other copies' graph."""
        h = self.host
        h.reset_copies(idx, rngs, options)
        idx = np.asarray(idx, dtype=np.int64)
        dt = self.dtype
        new = [
            self._put(a).to(dt) for a in (h.x[idx].T, h.y_true[idx].T, h.input[idx].T, h.force[idx])
        ] + [self._put(h.window.buf[idx])]
        if idx.size == self.num_envs and np.array_equal(idx, np.arange(self.num_envs)):
            self._x, self._y, self._u, self._f, self._win = new
            if self._awin is not None:
                self._awin = torch.zeros_like(self._awin)
            self._MT.clear()
        else:
            cols = self._put(idx)
            self._x, self._y, self._u = (
                t.index_copy(1, cols, v) for t, v in zip((self._x, self._y, self._u), new[:3])
            )
            self._f = self._f.index_copy(0, cols, new[3])
            self._win = self._win.index_copy(0, cols, new[4])
            if self._awin is not None:
                self._awin = self._awin.index_fill(0, cols, 0.0)
        self._sync_models()

    def step(self, action: torch.Tensor, noise: np.ndarray):
        """One step of all copies: the host's bookkeeping
        (:meth:`~vibrogym.envs.stacked.StackedLinearCore.begin_step`, ``end_step``) around
        :func:`~vibrogym.envs.functional.linear_step` on the device tensors. ``action``
        (n, m) on the device, already checked; ``noise`` the host's standard normals."""
        h = self.host
        sensor_noise, force, event = h.begin_step(noise)
        f = self._zero_row if force is None else self._put(force.copy())[None]
        inp = torch.cat([action.T, f, self._x])
        noise_T = None if sensor_noise is None else self._put(sensor_noise)
        MT, groups = self._stacked()
        nx, q = h.nx, h.q

        def events(out):
            if not event:
                h.end_step(False)
                return out
            x, y, u = out[:nx], out[nx : nx + q], out[nx + q :]
            maps = h.end_step(True, tuple(t.detach().T.cpu().numpy() for t in (x, y, u)))
            if maps is None:
                return out
            x, y = self._apply_maps(maps, x, y, u, f[0])
            return torch.cat([x, y, u])

        out, self._win, reward = linear_step(
            MT, inp, self._w, self._win, noise_T, nx=nx, p=h.p, groups=groups, between=events
        )
        self._x, self._y, self._u, self._f = out[:nx], out[nx : nx + q], out[nx + q :], f[0]
        if self._awin is not None:  # the applied (clipped) actions, newest last
            self._awin = torch.cat([self._awin[:, 1:], action.to(torch.float32)[:, None]], dim=1)
        return reward, np.zeros(self.num_envs, dtype=bool)

    def _apply_maps(self, maps: dict, x, y, u, f):
        """The host's event maps (:meth:`StackedLinearCore._on_event`) on the device state:
        ``x <- S x``, ``y <- C x + D u + F f`` for the copies hit; models regrouped."""
        cols = self._put(maps["cols"].astype(np.int64))
        S, C, D, F = (self._put(maps[k]).to(self.dtype) for k in ("S", "C", "D", "F"))
        xs = torch.einsum("hij,jh->ih", S, x[:, cols])
        ys = (
            torch.einsum("hij,jh->ih", C, xs)
            + torch.einsum("hij,jh->ih", D, u[:, cols])
            + F.T * f[cols]
        )
        self._sync_models()
        return x.index_copy(1, cols, xs), y.index_copy(1, cols, ys)

    def observe(self) -> torch.Tensor:
        """``(n, obs_dim)`` float32 observations of the host's :attr:`obs_map` (a new tensor)."""
        if self.host.obs_map.is_state:
            return (self.x / self._state_scale).float()
        obs = self._win.reshape(self.num_envs, -1) / self._obs_scale
        if self._awin is None:
            return obs
        return torch.cat([obs, self._awin.reshape(self.num_envs, -1)], dim=1)

    @property
    def x(self) -> torch.Tensor:
        """``(n, nx)`` state of all copies on the device."""
        return self._x.T

    @property
    def y_true(self) -> torch.Tensor:
        """``(n, q)`` noise-free outputs after the step just taken."""
        return self._y.T

    @property
    def input(self) -> torch.Tensor:
        """``(n, m)`` applied physical inputs of the step just taken."""
        return self._u.T

    @property
    def force(self) -> torch.Tensor:
        """``(n,)`` excitation force of the step just taken (N)."""
        return self._f

    def _copy(self, a) -> torch.Tensor:
        """A new device tensor from a device signal or a host configuration array."""
        if isinstance(a, torch.Tensor):
            return a.clone()
        return torch.from_numpy(np.array(a)) if self._on_cpu else self._put(a)

    def info(self) -> dict:
        """The env's ``info`` keys as device tensors (built by the host core's
        :meth:`~vibrogym.envs.stacked.StackedLinearCore.info_from`)."""
        time = self._put(self.host.k * self.host.dt)  # numpy's exact (t - t0) * dt
        return self.host.info_from(self.x, self.y_true, self.input, self.force, time, self._copy)

    def render_copy(self, i: int) -> np.ndarray:
        """The host core's frame of copy ``i`` after copying the device state to the host."""
        h = self.host
        h.x[i], h.input[i] = (t[i].detach().cpu().numpy() for t in (self.x, self.input))
        return h.render_copy(i)


class TorchCore(Core, Protocol):
    """A core on a torch device (:class:`TorchLinearCore`,
    :class:`~vibrogym.envs.amb_torch.AMBTorchCore`): the adapters' interface plus the
    gradient methods :class:`TorchVectorEnv` delegates to."""

    def detach(self) -> None: ...

    def set_state(self, x: Any, /) -> None: ...

    def model_parameters(self) -> list[dict]: ...


def _make_core(host_core_class, device, dtype, num_envs, **config):
    """``core_class`` of :class:`TorchVectorEnv` (a module-level function, picklable)."""
    td, name = dtype
    return TorchLinearCore(host_core_class(num_envs, dtype=name, **config), device, td)


class TorchVectorEnv(CoreVectorEnv):
    """The vector env of a linear vibrogym env with its state and outputs on a torch device.

    Parameters
    ----------
    env_id : ``"vibrogym/InvertedL-v1"`` or ``"vibrogym/ViscoelasticBeam-v1"`` (the AMB env
        raises :class:`~vibrogym.errors.ParameterError`, see the module docstring).
    num_envs : number of copies.
    device : torch device of the state and of everything returned (default ``"cpu"``).
    dtype : ``torch.float64`` (default) or ``torch.float32`` (or their names): the precision
        of the simulation on the device and the host (the env's ``dtype`` keyword).
    autoreset_mode, render_mode, **config : as for the numpy vector env
        (:class:`~vibrogym.envs.adapters.CoreVectorEnv`) and the env's keyword arguments.

    ``step(actions)`` takes a tensor (any device; numpy arrays too) of shape ``(n, m)``;
    returns ``(obs, rewards, terminations, truncations, infos)`` as described in the module
    docstring. Copy ``i`` reproduces the numpy vector env (and the single env) seeded with
    ``seed + i``, to rounding (``tests/test_torch_backend.py``). Also reachable as
    ``gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point",
    backend="torch", device=...)``.
    """

    core: TorchCore

    def __init__(
        self,
        env_id: str,
        num_envs: int = 1,
        *,
        device="cpu",
        dtype=torch.float64,
        autoreset_mode=AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **config,
    ):
        host_class = _host_vector_class(env_id)
        self.device = resolve_device(device)
        self.dtype, name = resolve_dtype(dtype)
        self._on_cpu = self.device.type == "cpu"
        self.core_class = functools.partial(
            _make_core, host_class.core_class, self.device, (self.dtype, name)
        )
        super().__init__(num_envs, autoreset_mode=autoreset_mode, render_mode=render_mode, **config)

    # -- gradients -------------------------------------------------------------------------
    def detach(self) -> None:
        """Cut the autograd graph at the current step (truncated back-propagation through
        time): call it after ``loss.backward()`` and before stepping on
        (:meth:`TorchLinearCore.detach`)."""
        self.core.detach()

    def set_state(self, x) -> None:
        """Start the copies from state ``x`` ((n, nx) tensor, may require grad); see
        :meth:`TorchLinearCore.set_state`. Call it after ``reset()``."""
        self.core.set_state(torch.as_tensor(x))

    def model_parameters(self, requires_grad: bool = False) -> list[dict]:
        """The discrete model matrices the simulation uses, per model
        (:meth:`TorchLinearCore.model_parameters`); ``requires_grad=True`` marks them and
        rebuilds the stacked matrices from them (a :meth:`detach`)."""
        params = self.core.model_parameters()
        if requires_grad:
            for P in params:
                for t in P.values():
                    t.requires_grad_(True)
            self.core.detach()
        return params

    def reset(self, *, seed=None, options: dict | None = None):
        """As the numpy vector env's; a ``reset_mask`` may also be a bool tensor (any device)."""
        if options and isinstance(options.get("reset_mask"), torch.Tensor):
            options = {**options, "reset_mask": options["reset_mask"].cpu().numpy()}
        return super().reset(seed=seed, options=options)

    # -- array hooks of CoreVectorEnv ------------------------------------------------------
    def _check_action(self, actions, shape):
        """Actions as a device tensor in ``dtype``, saturated to [-1, 1]; one scalar read back
        (``max |a|``, NaN when any entry is NaN) decides between the fast path and the checks."""
        # checked in float64, as the numpy env does, then cast: a float32 env must flag
        # 1 + 1e-8 as saturated and clip 1e39 rather than see it as inf
        a = torch.as_tensor(actions, device=self.device).to(torch.float64)
        if tuple(a.shape) != shape:
            raise ActionError(f"action has shape {tuple(a.shape)}, expected {shape}")
        peak = float(a.detach().abs().max()) if a.numel() else 0.0
        if peak <= 1.0:
            return a.to(self.dtype), torch.zeros(shape, dtype=torch.bool, device=self.device)
        if not np.isfinite(peak) or not bool(torch.isfinite(a).all()):
            bad = torch.nonzero(~torch.isfinite(a))
            raise ActionError(
                f"action contains NaN or inf at {bad.shape[0]} entries, first at {bad[0].tolist()}"
            )
        clipped = a.clamp(-1.0, 1.0)
        return clipped.to(self.dtype), clipped != a

    def _to_out(self, flags: np.ndarray) -> torch.Tensor:
        t = torch.from_numpy(flags)
        return t if self._on_cpu else t.to(self.device)

    @staticmethod
    def _copy(obs: torch.Tensor) -> torch.Tensor:
        return obs.clone()

    def _zero_where(self, reward, mask: np.ndarray):
        return torch.where(self._to_out(mask), 0.0, reward)

    def _outputs(self, obs, reward, terminated, truncated, infos) -> tuple:
        return obs.clone(), reward, self._to_out(terminated), self._to_out(truncated), infos


def numpy_wrapped(venv: TorchVectorEnv, wrapper, *args, **kwargs):
    """``venv`` inside a numpy-only Gymnasium vector wrapper, tensors outside.

    Gymnasium's stateful vector wrappers (``RecordEpisodeStatistics``,
    ``NormalizeObservation``, ``NormalizeReward`` ...) keep numpy statistics and fail on
    tensors. This returns ``ArrayConversion(wrapper(ArrayConversion(venv, torch -> numpy)),
    numpy -> torch)`` (``gymnasium.wrappers.vector.ArrayConversion``): the wrapper sees the
    numpy arrays it was written for, the caller gets tensors on ``venv.device`` and may pass
    tensors as actions. Per step the observations, rewards, flags and infos make one round
    trip to the host, and no gradient passes the wrapper (use the bare env for gradients).

    Example: ``numpy_wrapped(venv, gymnasium.wrappers.vector.NormalizeReward, gamma=0.99)``.
    """
    from gymnasium.wrappers.vector import ArrayConversion

    inner = ArrayConversion(venv, env_xp=torch, target_xp=np, env_device=venv.device)
    return ArrayConversion(
        wrapper(inner, *args, **kwargs), env_xp=np, target_xp=torch, target_device=venv.device
    )
