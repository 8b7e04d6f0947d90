"""Differentiable torch vector env of ``vibrogym/AMBSpindle-v1``.

``gym.make_vec("vibrogym/AMBSpindle-v1", N, vectorization_mode="vector_entry_point",
backend="torch")`` gives :class:`AMBTorchVectorEnv`: the numpy vector env's seeding, noise
streams, autoreset and truncation (:class:`~vibrogym.envs.adapters.CoreVectorEnv`, unchanged)
around :class:`AMBTorchCore`, which holds the copies' state as torch tensors and steps it by
the one definition :func:`vibrogym.plants.amb.dynamics.env_step` (the functional API
:mod:`vibrogym.envs.amb_functional` on the env's parameters). Nothing on the graph is
written in place, so ``loss.backward()`` through an episode reaches the actions, the initial
state (:meth:`AMBTorchVectorEnv.set_state` after ``reset``, or any field of
:attr:`AMBTorchCore.state`) and the plant parameters (``AMBTorchVectorEnv(...,
force_constant=k, bias_current=i0, air_gap=g0)`` with tensors that require grad, or
:meth:`AMBTorchVectorEnv.model_parameters` ``(requires_grad=True)``; see
:mod:`vibrogym.envs.amb_functional` for what is differentiable and what is not).

The host (numpy core) keeps the bookkeeping: scenarios and resets (a reset copy's state is
taken from the host's reset rows by a ``torch.where``, which also cuts that copy's graph),
the force-step schedule, the noise streams (copy ``i`` equals the numpy env seeded
``seed + i``: trajectories agree to rounding, ``tests/test_amb_torch.py``). Touchdown
terminates the copy (the host reads the flags back, one ``(n,)`` transfer per step).

``obs_speed=True`` is supported (the host's tachometer entry, set at each copy's reset,
appended to the observation; no gradient: the speed is a scenario constant).

Returned: observations ``(n, obs_dim)`` in the env's dtype (float64 by default, not float32 as
numpy's: gradients need the precision); rewards ``(n,)``; infos ``time``, ``gap_true``,
``current_command``, ``coil_current``, ``current_saturated``, ``external_force``,
``speed_rpm``, ``touchdown``, ``saturated`` (tensors; no ``termination_reason`` strings).

Truncated back-propagation: :meth:`AMBTorchVectorEnv.detach` (``env.unwrapped.detach()``)
cuts the graph of the state and the observation window; the next steps start a new graph.
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from gymnasium.vector import AutoresetMode

from vibrogym.envs.adapters import CoreVectorEnv
from vibrogym.envs.amb import AMBSpindleCore
from vibrogym.envs.amb_functional import AMBState, AMBStepParams, params_from_core
from vibrogym.envs.functional import push_window
from vibrogym.envs.torch_backend import TorchVectorEnv, resolve_device, resolve_dtype
from vibrogym.errors import EnvStateError, ParameterError
from vibrogym.plants.amb import dynamics
from vibrogym.plants.amb.layout import N_AXES, ROW, STATE


class AMBTorchCore:
    """The AMB core with its state on a torch device (see the module docstring)."""

    def __init__(
        self, host: AMBSpindleCore, device: torch.device, dtype: torch.dtype, magnet: dict
    ):
        if host.sim._tau == 0:
            raise ParameterError(
                "plant.amplifier_bandwidth_hz = 0 (ideal amplifier) is not "
                "supported by backend='torch'"
            )
        self.host = host
        self.device, self.dtype = device, dtype
        self._magnet = magnet
        # params, state and window: set by the first reset_copies() (see _episode)
        self.params: AMBStepParams | None = None
        self._prop_key: int | tuple[float, ...] | None = None
        self.state: AMBState | None = None
        self.window: torch.Tensor | None = None  # (n, obs_window, 4) measured gaps, oldest first
        n = host.num_envs
        z = lambda *shape: torch.zeros(shape, dtype=dtype, device=device)  # noqa: E731
        self.command, self.y_true, self.saturated = (
            z(n, 4),
            z(n, 4),
            torch.zeros((n, 4), dtype=torch.bool, device=device),
        )
        om = host.obs_map
        self._obs_scale = self._put(om.scale[: om.base_dim])  # the gaps' (or state's) scale
        # obs_speed: (n, 1) tachometer reading / SPEED_SCALE_RPM
        self._speed: torch.Tensor | None = None

    def __getattr__(self, name):  # the host core's configuration and design interface
        if name == "host":
            raise AttributeError(name)
        return getattr(self.host, name)

    def _put(self, a) -> torch.Tensor:
        return torch.as_tensor(np.array(a, dtype=float), dtype=self.dtype, device=self.device)

    def _episode(self) -> tuple[AMBStepParams, AMBState, torch.Tensor]:
        """``(params, state, window)`` of the running episodes (set by :meth:`reset_copies`)."""
        if self.params is None or self.state is None or self.window is None:
            raise EnvStateError("the AMB torch core has no episode yet: call reset() first")
        return self.params, self.state, self.window

    def _host_state(self) -> AMBState:
        """The host's packed rows as an :class:`AMBState` of device tensors."""
        h, sim = self.host, self.host.sim
        pd = h._col(h.layout.row.pd)
        return AMBState(
            self._put(sim.state),
            self._put(sim._r_prev),
            None if h.pd is None else self._put(pd).reshape(N_AXES * h.num_envs, -1),
            self._put(h._col(ROW.y_meas)),
            self._put(h.force),
            self._put(sim.theta),
            self._put(sim.omega),
            self._put(sim.unb_amp),
            torch.as_tensor(sim.touchdown, device=self.device),
            self._put(h._col(ROW.std)),
        )

    def reset_copies(self, idx, rngs, options) -> None:
        self.host.reset_copies(idx, rngs, options)
        sim = self.host.sim
        key = id(sim._shared) if sim._shared is not None else tuple(sim.speed_rpm.tolist())
        if self.params is None or key != self._prop_key:  # new propagators (another speed)
            self.params = params_from_core(
                self.host, dtype=self.dtype, device=self.device, **self._magnet
            )
            self._prop_key = key
        fresh = self._host_state()
        gaps = fresh.s[:, STATE.position.cols] @ self.params.env.TsT
        win = gaps[:, None, :].expand(-1, self.host.obs_window, -1)
        if self.state is None or self.window is None or len(idx) == self.host.num_envs:
            self.state, self.window = fresh, win
        else:
            mask = torch.zeros(self.host.num_envs, dtype=torch.bool, device=self.device)
            mask[torch.as_tensor(idx, device=self.device)] = True
            self.state = AMBState(
                *(
                    None
                    if new is None
                    else torch.where(
                        mask.reshape((-1,) + (1,) * (new.dim() - 1))
                        if new.shape[0] == mask.shape[0]
                        else mask.repeat_interleave(N_AXES)[:, None],
                        new,
                        old,
                    )
                    for new, old in zip(fresh, self.state)
                )
            )
            self.window = torch.where(mask[:, None, None], win, self.window)
        if self.host.obs_speed:  # the host's float32 entry, in the env's dtype
            self._speed = torch.as_tensor(self.host._speed_obs, device=self.device).to(self.dtype)
        rows = torch.as_tensor(idx, device=self.device)
        keep = torch.ones(self.host.num_envs, dtype=torch.bool, device=self.device)
        keep[rows] = False
        self.command = torch.where(keep[:, None], self.command, 0.0)
        self.y_true = torch.where(keep[:, None], self.y_true, gaps)
        eq_sat = torch.as_tensor(self.host._eq_saturated, device=self.device)
        self.saturated = torch.where(keep[:, None], self.saturated, eq_sat)

    def step(self, action: torch.Tensor, noise: np.ndarray):
        """One step of all copies (``action`` (n, 4) on the device, checked and clipped)."""
        h = self.host
        p, st, window = self._episode()
        event = h.events()
        if event:  # the schedule set new held forces on the host
            st = st._replace(force=self._put(h.force))
        out = dynamics.env_step(
            st.s,
            st.r_prev,
            st.pd,
            st.y_meas,
            st.force,
            st.theta,
            st.omega,
            st.unb_amp,
            st.touchdown,
            st.std,
            action,
            self._put(noise),
            p.env,
            p.prop,
            p.magnet,
            p.mid,
            p.limit,
            p.clear2,
            p.TbT,
        )
        self.state = st._replace(
            s=out["s"],
            r_prev=out["r_prev"],
            pd=out["pd_state"],
            y_meas=out["y_meas"],
            touchdown=out["touchdown"],
            theta=st.theta + st.omega * p.dt,
        )
        self.window = push_window(window, out["y_meas"].T)
        self.command, self.y_true, self.saturated = out["command"], out["y_true"], out["saturated"]
        h.tick(event)
        td = out["touchdown"].cpu().numpy()
        h.sim.touchdown = td  # the host's flag (its resets and info read it)
        return out["reward"], td

    def set_state(self, s) -> None:
        """Start the copies from rotor states ``s`` ((n, 16) tensor, may require grad; call
        after ``reset()``); the magnet residual of the last sub-step is recomputed from it,
        the PD states and the last measurement stay those of the reset."""
        p, st, _ = self._episode()
        s = torch.as_tensor(s, dtype=self.dtype, device=self.device)
        r = dynamics.magnet_residual(p.prop.PT @ s.T, p.magnet).T
        self.state = st._replace(s=s, r_prev=r)

    def model_parameters(self) -> list[dict]:
        """The magnet law's parameters the simulation uses (one model): ``force_constant``,
        ``bias_current``, ``air_gap`` (tensors)."""
        p = self._episode()[0]
        return [
            {
                "force_constant": p.force_constant,
                "bias_current": p.bias_current,
                "air_gap": p.air_gap,
            }
        ]

    def mark_parameters(self) -> list[dict]:
        """:meth:`model_parameters` as new leaves that require grad, the simulation rebuilt
        from them (a :meth:`detach`)."""
        self._magnet = {
            k: v.detach().clone().requires_grad_(True)
            for k, v in self.model_parameters()[0].items()
        }
        self.detach()
        return self.model_parameters()

    def detach(self) -> None:
        """Cut the graph of the state and the observation window (truncated BPTT), and
        rebuild the parameters' derived tensors from their leaves (``sqrt(k) i0`` ...), whose
        graph the last ``backward()`` freed."""
        _, state, window = self._episode()
        self.params = params_from_core(
            self.host, dtype=self.dtype, device=self.device, **self._magnet
        )
        self.state = state.detach()
        self.window = window.detach()
        self.command, self.y_true = self.command.detach(), self.y_true.detach()

    def observe(self) -> torch.Tensor:
        _, state, window = self._episode()
        if self.host.obs_map.is_state:
            obs = state.s / self._obs_scale
        else:
            obs = window.reshape(window.shape[0], -1) / self._obs_scale
        return obs if self._speed is None else torch.cat([obs, self._speed], dim=1)

    def info(self) -> dict:
        h, state = self.host, self._episode()[1]
        return {
            "time": torch.as_tensor(h.k * h.dt, device=self.device),
            "gap_true": self.y_true,
            "current_command": self.command,
            "coil_current": state.s[:, STATE.current.cols],
            "current_saturated": self.saturated,
            "external_force": state.force,
            "speed_rpm": torch.as_tensor(h.sim.speed_rpm, device=self.device),
            "touchdown": state.touchdown,
        }

    def render_copy(self, i: int) -> np.ndarray:
        self.host.sim.state[i] = self._episode()[1].s[i].detach().cpu().numpy()
        return self.host.render_copy(i)


def _make_core(device, dtype, magnet, num_envs, **config):
    """``core_class`` of :class:`AMBTorchVectorEnv` (module level: picklable)."""
    return AMBTorchCore(AMBSpindleCore(num_envs, **config), device, dtype, magnet)


class AMBTorchVectorEnv(TorchVectorEnv):
    """The AMB spindle's vector env on torch, differentiable (see the module docstring).

    Parameters
    ----------
    num_envs : number of copies.
    device : torch device (default ``"cpu"``; CUDA untested here).
    dtype : ``torch.float64`` (default) or ``torch.float32``.
    force_constant, bias_current, air_gap : the magnet law's ``k`` (N m^2/A^2), ``i0`` (A),
        ``g0`` (m) as floats or tensors (e.g. requiring grad); default the plant's.
    autoreset_mode, render_mode, **config : as for the numpy vector env and the env.
    """

    core: AMBTorchCore

    def __init__(
        self,
        num_envs: int = 1,
        *,
        device="cpu",
        dtype=torch.float64,
        autoreset_mode=AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        force_constant=None,
        bias_current=None,
        air_gap=None,
        **config,
    ):
        self.device = resolve_device(device)
        self.dtype, _ = resolve_dtype(dtype)
        self._on_cpu = self.device.type == "cpu"
        magnet = {
            "force_constant": force_constant,
            "bias_current": bias_current,
            "air_gap": air_gap,
        }
        self.core_class = functools.partial(_make_core, self.device, self.dtype, magnet)
        CoreVectorEnv.__init__(
            self, num_envs, autoreset_mode=autoreset_mode, render_mode=render_mode, **config
        )

    def detach(self) -> None:
        """Cut the autograd graph of every copy's state (truncated back-propagation through
        time); the values are unchanged."""
        self.core.detach()

    def set_state(self, s) -> None:
        """Start the copies from rotor states ``s`` ((n, 16), may require grad; after
        ``reset()``): :meth:`AMBTorchCore.set_state`."""
        self.core.set_state(s)

    def model_parameters(self, requires_grad: bool = False) -> list[dict]:
        """The magnet law's parameters (``force_constant``, ``bias_current``, ``air_gap``;
        one model); ``requires_grad=True`` makes them new leaves that require grad and
        rebuilds the simulation from them (as the linear torch env's method)."""
        if requires_grad:
            return self.core.mark_parameters()
        return self.core.model_parameters()
