"""An optional torch backend for the vector envs of the linear structural envs.

:class:`TorchVectorEnv` is a ``gymnasium.vector.VectorEnv`` whose observations, rewards,
flags and infos are torch tensors on a chosen ``device`` (``"cpu"`` or a CUDA device), for
users who train on GPUs. It is the numpy vector env (:class:`~vibrogym.envs.adapters.CoreVectorEnv`
with its seeding, autoreset and truncation, unchanged) around a :class:`TorchLinearCore`, which
keeps the state of all copies on the device and reuses the numpy core
(:class:`~vibrogym.envs.stacked.StackedLinearCore`) for all bookkeeping.

What runs where, per step:

* **device**: the stacked product ``[a, f, x] -> [x', y, u]`` of all copies (one
  ``torch.matmul``, or one per payload group), the noisy measurement and the observation
  window, the reward, the action check and saturation, the info tensors;
* **host** (the numpy core, cheap or rare): seeding and the per-copy noise streams
  (:class:`~vibrogym.envs.batched.NoiseStreams`: copy ``i`` equals the numpy env seeded
  ``seed + i``), the noise scaling, the event schedule and the excitation force (the random
  force filter runs there when a copy has one), resets, and the payload-change
  re-projection of the inverted-L env (on event steps the state goes device -> host, the
  numpy code runs, the state goes back).

Transfers per step: the scaled noise ``(n, p + 1)`` and, on steps with a force, the force row
``(n,)`` host -> device (the noise blocks are drawn per 256 steps on the host but handed out
per step); the action check reads one scalar back (``max |a|``: NaN and out-of-range
actions); terminations and truncations are built on the host ``(n,)`` and sent over.

Returned values: observations float32 ``(n, obs_dim)``; rewards ``(n,)`` in the env's
``dtype`` (``torch.float64`` default, or ``torch.float32``: the reward is computed on the
device in that precision, and float32 is what RL libraries train with anyway);
terminations/truncations bool ``(n,)``; ``infos`` a dict of tensors with a leading copy axis,
each key ``k`` paired with a bool mask ``_k``: the env's keys (``time`` float64 s, the
configuration entries float64, the signals in ``dtype``; see each env's docstring) plus
``saturated`` (bool ``(n, m)``), and in ``SAME_STEP`` mode ``final_obs`` / ``final_info``.

Only the linear envs (``vibrogym/InvertedL-v1``, ``vibrogym/ViscoelasticBeam-v1``) are
supported: the AMB spindle's step is nonlinear (sub-steps with the exact magnet forces,
touchdown detection per copy) and was not ported; asking for it raises
:class:`~vibrogym.errors.ParameterError`. The CUDA path is written for but has not been
tested on a GPU here (the development machine has none); the tests run on the CPU.
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from gymnasium.envs.registration import load_env_creator
from gymnasium.vector import AutoresetMode

from vibrogym.envs.adapters import CoreVectorEnv
from vibrogym.envs.stacked import StackedLinearCore, check_dtype
from vibrogym.errors import ActionError, ParameterError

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
    cls = load_env_creator(ENV_IDS[env_id][1])
    if not issubclass(cls.core_class, StackedLinearCore):
        from vibrogym.envs.catalog import env_ids

        linear = sorted(env_ids(linear=True))
        raise ParameterError(
            f"the torch backend supports only the linear envs {linear}, not {env_id!r} (its "
            "step is nonlinear: sub-steps with the exact magnet forces and touchdown; use "
            "backend='numpy')")
    return cls


class TorchLinearCore:
    """A :class:`~vibrogym.envs.stacked.StackedLinearCore` whose state lives on a torch device.

    ``host`` is the numpy core (built with the same ``dtype``): it keeps the configuration,
    the scenarios, the schedule, the excitation and the noise scaling; this class mirrors its
    two work buffers and its observation window on ``device`` and runs the product, the
    measurement, the window and the reward there (see the module docstring). Attributes it
    does not define (``dt``, ``episode_steps``, the spaces, ``noise_dim``, ``noise_widths``,
    the design interface ...) are the host core's.
    """

    def __init__(self, host: StackedLinearCore, device: torch.device, dtype: torch.dtype):
        self.host, self.device, self.dtype = host, device, dtype
        h, n = host, host.num_envs
        self.num_envs = n
        self._bufs = tuple(torch.zeros(b.shape, dtype=dtype, device=device) for b in h._bufs)
        rows = h.layout()
        self._views = [{k: b[r] for k, r in rows.items()} for b in self._bufs]
        self._win = torch.zeros(h.window.buf.shape, dtype=torch.float32, device=device)
        self._obs = self._win.view(n, -1)
        om = h.obs_map  # declared scales (vibrogym.envs.observation)
        self._obs_scale = torch.tensor(np.tile(om.sensor_scale, h.window.window),
                                       dtype=torch.float32, device=device)
        self._state_scale = torch.tensor(om.state_scale, dtype=dtype, device=device)
        self._w = torch.as_tensor(h._w, device=device)
        self._t0 = torch.zeros(n, dtype=torch.float64, device=device)  # reset steps (exact)
        self._on_cpu = device.type == "cpu"
        self._no_noise = torch.zeros((h.p, n), dtype=dtype, device=device)
        # payload changes re-project the state in numpy: sync around the host's events
        self._event_sync = type(h)._on_event is not StackedLinearCore._on_event
        self._host_MT = None
        self._sync_models()

    def __getattr__(self, name):
        if name.startswith("_") or name == "host":
            raise AttributeError(name)
        return getattr(self.host, name)

    # -- host <-> device -------------------------------------------------------------------
    def _put(self, a: np.ndarray) -> torch.Tensor:
        """A host array on the device (shares memory on the CPU; used at once)."""
        t = torch.from_numpy(np.ascontiguousarray(a))
        return t if self._on_cpu else t.to(self.device)

    def _sync_models(self) -> None:
        """The host's (grouped) transposed stacked matrices on the device, after a regroup."""
        h = self.host
        if h._MT is self._host_MT:
            return
        self._host_MT = h._MT
        self._MT = self._put(h._MT)
        self._groups = None if h._groups is None else [
            (self._put(MT), self._put(cols)) for MT, cols in h._groups]

    def _download(self, b: int, rows: slice) -> None:
        self.host._bufs[b][rows] = self._bufs[b][rows].cpu().numpy()

    # -- BatchedCore interface ---------------------------------------------------------------
    def reset_copies(self, idx, rngs, options) -> None:
        """The host core restarts copies ``idx``; their columns go to the device."""
        h = self.host
        h.reset_copies(idx, rngs, options)
        idx = np.asarray(idx, dtype=np.int64)
        cols = self._put(idx)
        m, b = h.m, h._cur
        self._bufs[b][m:, cols] = self._put(h._bufs[b][m:, idx])  # force, x, y, u
        self._bufs[1 - b][m, cols] = self._put(h._bufs[1 - b][m, idx])
        self._win[cols] = self._put(h.window.buf[idx])
        self._t0[cols] = self._put(h._t0[idx].astype(np.float64))
        self._sync_models()

    def step(self, action: torch.Tensor, noise: np.ndarray):
        """One step of all copies: host bookkeeping (:meth:`StackedLinearCore._excite`,
        :meth:`StackedLinearCore._advance`) around the device product. ``action`` (n, m)
        on the device, already checked; ``noise`` the host's standard normals."""
        h = self.host
        b = h._cur
        was_zero = h._fzero[b]
        parts, event = h._excite(b, noise)
        src, dst = self._views[b], self._views[1 - b]
        src["a"].copy_(action.T)
        if not (was_zero and h._fzero[b]):  # keep the device force row equal to the host's
            src["f"].copy_(self._put(h._views[b]["f"]))
        if self._groups is None:
            torch.matmul(self._MT, src["in"], out=dst["out"])
        else:
            for MT, cols in self._groups:
                dst["out"][:, cols] = MT @ src["in"][:, cols]
        sync = event and self._event_sync
        if sync:
            self._download(1 - b, slice(h.m + 1, None))
        h._advance(event)
        if sync:
            dst["out"].copy_(self._put(h._views[1 - b]["out"]))
            self._sync_models()
        noise_T = self._no_noise if parts[0] is None else self._put(parts[1]).T[:h.p]
        win = self._win
        if win.shape[1] > 1:
            win[:, :-1] = win[:, 1:].clone()
        win[:, -1] = (dst["meas"] + noise_T).T
        reward = self._w @ dst["yu"].square()
        return reward, np.zeros(self.num_envs, dtype=bool)

    def observe(self) -> torch.Tensor:
        """``(n, obs_dim)`` float32 observations of the host's :attr:`obs_map` (a new tensor)."""
        if self.host.obs_map.is_state:
            return (self.x / self._state_scale).float()
        return self._obs / self._obs_scale

    @property
    def x(self) -> torch.Tensor:
        """``(n, nx)`` state of all copies on the device (a view)."""
        return self._views[self.host._cur]["x"].T

    @property
    def y_true(self) -> torch.Tensor:
        """``(n, q)`` noise-free outputs after the step just taken (a view)."""
        return self._views[self.host._cur]["y"].T

    @property
    def input(self) -> torch.Tensor:
        """``(n, m)`` applied physical inputs of the step just taken (a view)."""
        return self._views[self.host._cur]["u"].T

    @property
    def force(self) -> torch.Tensor:
        """``(n,)`` excitation force of the step just taken (N; a view)."""
        return self._views[1 - self.host._cur]["f"]

    def _copy(self, a) -> torch.Tensor:
        """A new device tensor from a device signal or a host configuration array."""
        if isinstance(a, torch.Tensor):
            return a.clone()
        return torch.from_numpy(np.array(a)) if self._on_cpu else self._put(a)

    def info(self) -> dict:
        """The env's ``info`` keys as device tensors (built by the host core's
        :meth:`~vibrogym.envs.stacked.StackedLinearCore._info_from`)."""
        h = self.host
        time = (h._t - self._t0) * h.dt  # as numpy's (t - t0) * dt: exact integers, one product
        return h._info_from(self.x, self.y_true, self.input, self.force, time, self._copy)

    def render_copy(self, i: int) -> np.ndarray:
        """The host core's frame of copy ``i`` after copying the device state to the host."""
        self._download(self.host._cur, slice(self.host.m, None))
        return self.host.render_copy(i)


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

    def __init__(self, env_id: str, num_envs: int = 1, *, device="cpu", dtype=torch.float64,
                 autoreset_mode=AutoresetMode.NEXT_STEP, render_mode: str | None = None,
                 **config):
        host_class = _host_vector_class(env_id)
        self.device = resolve_device(device)
        self.dtype, name = resolve_dtype(dtype)
        self._on_cpu = self.device.type == "cpu"
        self.core_class = functools.partial(_make_core, host_class.core_class, self.device,
                                            (self.dtype, name))
        super().__init__(num_envs, autoreset_mode=autoreset_mode, render_mode=render_mode,
                         **config)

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
        peak = float(a.abs().max()) if a.numel() else 0.0
        if peak <= 1.0:
            return a.to(self.dtype), torch.zeros(shape, dtype=torch.bool, device=self.device)
        if not np.isfinite(peak) or not bool(torch.isfinite(a).all()):
            bad = torch.nonzero(~torch.isfinite(a))
            raise ActionError(f"action contains NaN or inf at {bad.shape[0]} entries, first at "
                              f"{bad[0].tolist()}")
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
