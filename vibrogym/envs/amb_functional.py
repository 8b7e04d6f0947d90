"""Functional API of the AMB spindle: ``state, obs, reward = step(params, state, action, noise)``.

For users who write their own (e.g. back-propagation-through-time) training loops. The step
is the one definition :func:`vibrogym.plants.amb.dynamics.env_step`, here on torch tensors
(or numpy arrays: pass ``xp=numpy``), with nothing written in place::

    import torch
    from vibrogym.envs.amb_functional import amb_params, reset, step

    k = amb_params().force_constant.clone().requires_grad_()  # N m^2/A^2
    params = amb_params(force_constant=k)            # the env's keyword arguments too
    offset = torch.full((8, 4), 20e-6, dtype=torch.float64, requires_grad=True)  # m
    state = reset(params, offset)                    # 8 copies at rest at these offsets
    actions = torch.zeros(100, 8, 4, dtype=torch.float64, requires_grad=True)
    loss = 0.0
    for a in actions:
        state, obs, reward = step(params, state, a, torch.zeros(8, 0))
        loss = loss - reward.sum()
    loss.backward()                                  # actions.grad, offset.grad, k.grad

Differentiable inputs: the actions, the initial state (``reset``'s start offsets, or any
``AMBState`` field), and the plant parameters of the exact magnet law, ``force_constant``
``k`` (N m^2/A^2), ``bias_current`` ``i0`` (A) and ``air_gap`` ``g0`` (m), plus every tensor
of :class:`AMBStepParams` (weight currents, the internal PD's matrices, the reward weights).
The rotor's mass, inertias and bending stiffness enter only through the sub-step
propagators (matrix exponentials computed with scipy at construction), so they are not
differentiable here. A parameter changed from its nominal value changes the exact magnet
law only; the propagators keep the nominal linearisation, which is exact for the scheme
(the residual ``F - k_i i - k_x x`` then carries the difference; :mod:`.simulate`).

Saturation is a clip (gradient 1 inside the current limit, 0 beyond); a copy that touches
down freezes (its state stops depending on later actions) and its reward carries the
touchdown penalty once, as in the env.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vibrogym.errors import ParameterError
from vibrogym.plants.amb import dynamics
from vibrogym.plants.amb.dynamics import Array
from vibrogym.plants.amb.layout import MAGNET, RIGID_COORDS, STATE
from vibrogym.plants.amb.rotor import N_STATES


class AMBStepParams(NamedTuple):
    """Everything :func:`step` needs besides the state (tensors or numpy arrays)."""

    env: dynamics.EnvConstants
    prop: dynamics.Propagators
    magnet: dynamics.Magnet
    mid: tuple  # sub-step midpoints (s)
    limit: float  # A, current limit
    clear2: float  # m^2, squared touchdown clearance
    TbT: Array  # (6, 4)
    ideal_amplifier: bool
    dt: float  # s, control period
    gap_scale: float  # m per unit observation (GAP_SCALE_M)
    s_eq: Array  # (16,) the levitated equilibrium
    offset_map: Array  # (4, 4) bearing offsets -> the rigid coordinates (layout.RIGID_COORDS)
    pd_gain: Array  # (o,) the PD's steady state per unit gap, or None
    speed: tuple  # (omega rad/s, unbalance amplitude U Omega^2 N, phase rad)
    force_constant: Array  # k (N m^2 / A^2), as given
    bias_current: Array  # i0 (A)
    air_gap: Array  # g0 (m)


class AMBState(NamedTuple):
    """State of ``n`` copies: ``s`` (n, 16), ``r_prev`` (n, 4) last magnet residual (N),
    ``pd`` (4n, o) or None, ``y_meas`` (n, 4) last measured gaps (m), ``force`` (n, 4) held
    external forces (N), ``theta`` (n,) unbalance angle (rad), ``omega`` (n,) speed (rad/s),
    ``unb_amp`` (n,) unbalance force amplitude (N), ``touchdown`` (n,) bool, ``std`` (n, 1)
    sensor noise std (m)."""

    s: Array
    r_prev: Array
    pd: Array
    y_meas: Array
    force: Array
    theta: Array
    omega: Array
    unb_amp: Array
    touchdown: Array
    std: Array

    def detach(self) -> AMBState:
        """The same values cut from the autograd graph (truncated back-propagation)."""
        return AMBState(*(v.detach() if hasattr(v, "detach") else v for v in self))


def _converter(xp, dtype, device):
    if xp is np:
        return lambda a: None if a is None else np.asarray(a, dtype=float)
    import torch

    def conv(a):
        if a is None or isinstance(a, torch.Tensor):
            return a
        return torch.as_tensor(np.asarray(a, dtype=float), dtype=dtype, device=device)

    return conv


def params_from_core(
    core, *, xp=None, dtype=None, device=None, force_constant=None, bias_current=None, air_gap=None
) -> AMBStepParams:
    """:class:`AMBStepParams` of a reset :class:`~vibrogym.envs.amb.AMBSpindleCore` (its
    propagators at its copies' speeds) on ``xp`` (torch by default; float64, CPU).

    ``force_constant``, ``bias_current``, ``air_gap``: the magnet law's ``k``, ``i0``,
    ``g0`` (floats or tensors, e.g. with ``requires_grad``); default the core's plant.
    """
    if xp is None:
        import torch as xp
    if xp is not np:
        dtype = xp.float64 if dtype is None else dtype
    T = _converter(xp, dtype, device)
    sim = core.sim
    k = T(sim._k if force_constant is None else force_constant)
    i0 = T(sim._i0 if bias_current is None else bias_current)
    g0 = T(sim._g0 if air_gap is None else air_gap)
    # the current rows of P' carry sqrt(k): PT = base + sqrt(k) E (same numbers as the sim's)
    pattern = np.zeros_like(sim._PT)
    eye = np.eye(STATE.current.width)
    pattern[MAGNET.i_pos.cols, STATE.current.cols] = eye
    pattern[MAGNET.i_neg.cols, STATE.current.cols] = -eye
    rk = xp.sqrt(k)
    PT = T(np.where(pattern != 0, 0.0, sim._PT)) + rk * T(pattern)
    p = sim.propagators()
    prop = dynamics.Propagators(PT, T(p.MzT), T(p.GuT), T(p.g), T(p.Mz), T(p.Gu))
    pd = core.pd
    env = dynamics.EnvConstants(
        T(core.action_scale),
        T(core.i_eq),
        None if pd is None else (T(pd._AT), T(pd._BT), T(pd._C), pd._D),
        T(sim._TsT),
        T(core._qd),
        T(core._rd),
        core.reward_scale,
        core.touchdown_penalty,
        core.force_noise,
    )
    from vibrogym.envs.amb import GAP_SCALE_M

    sc = core.default_scenario
    return AMBStepParams(
        env,
        prop,
        dynamics.Magnet(rk * i0, g0),
        tuple(float(h) for h in sim._mid),
        sim._limit,
        sim._clear2,
        T(sim._TbT),
        sim._tau == 0,
        core.dt,
        GAP_SCALE_M,
        T(sim.s_eq),
        T(core._offset_map),
        None if pd is None else T(core._pd_gain),
        (float(sim.omega[0]), float(sim.unb_amp[0]), sc["unbalance_phase"]),
        k,
        i0,
        g0,
    )


def amb_params(
    *,
    xp=None,
    dtype=None,
    device=None,
    force_constant=None,
    bias_current=None,
    air_gap=None,
    **env_kwargs,
) -> AMBStepParams:
    """:class:`AMBStepParams` of ``AMBSpindle-v1`` made with ``env_kwargs`` (the env's
    keyword arguments; the scenario's speed and unbalance are taken from its default
    scenario; ``obs_speed=True`` is refused with a
    :class:`~vibrogym.errors.ParameterError`, :func:`step` observes the gaps only). See
    :func:`params_from_core` for the magnet parameters."""
    from vibrogym.envs.amb import AMBSpindleCore

    core = AMBSpindleCore(1, **env_kwargs)
    if core.obs_speed:
        raise ParameterError(
            "obs_speed = True is not supported by the functional API "
            "(vibrogym.envs.amb_functional): its step returns the newest gaps only (the speed "
            "is state.omega, rad/s); use the torch vector env (backend='torch'), which "
            "supports it"
        )
    core.reset_copies(np.zeros(1, dtype=np.intp), [np.random.default_rng(0)], None)
    return params_from_core(
        core,
        xp=xp,
        dtype=dtype,
        device=device,
        force_constant=force_constant,
        bias_current=bias_current,
        air_gap=air_gap,
    )


def reset(params: AMBStepParams, start_offset) -> AMBState:
    """Copies at rest at the levitated equilibrium plus rigid bearing offsets ``start_offset``
    ((n, 4) m, axis order ``x_left, x_right, y_left, y_right``; differentiable), as the env's
    reset does (PD in the steady state of the start gaps, no external force, the default
    scenario's speed and unbalance, noise std 0: pass noise of width 0)."""
    xp = dynamics.namespace(start_offset)
    n = start_offset.shape[0]
    rigid = start_offset @ params.offset_map  # (n, 4): the RIGID_COORDS x_c, beta_x, y_c, beta_y
    zero = xp.zeros((n,), dtype=start_offset.dtype)
    cols = [rigid[:, RIGID_COORDS.index(j)] if j in RIGID_COORDS else zero for j in range(N_STATES)]
    s = params.s_eq + xp.stack(cols, axis=1)
    gaps = s[:, STATE.position.cols] @ params.env.TsT
    sT = s.T
    r_prev = dynamics.magnet_residual(params.prop.PT @ sT, params.magnet).T
    pd = (
        None
        if params.pd_gain is None
        else xp.reshape(gaps[..., None] * params.pd_gain, (4 * n, -1))
    )
    omega, amp, phase = params.speed
    full = lambda v: xp.full((n,), v, dtype=start_offset.dtype)  # noqa: E731
    return AMBState(
        s,
        r_prev,
        pd,
        gaps,
        xp.zeros((n, 4), dtype=start_offset.dtype),
        full(phase),
        full(omega),
        full(amp),
        xp.zeros((n,), dtype=xp.bool),
        xp.zeros((n, 1), dtype=start_offset.dtype),
    )


def step(params: AMBStepParams, state: AMBState, action, noise):
    """One control period: ``(state', obs (n, 4) gaps / 2^-17 m, reward (n,))``.

    ``action`` (n, 4) in [-1, 1] (clip it yourself: the env's action clip is not part of the
    dynamics), ``noise`` (n, w) standard normals, ``w`` = 0 (noise-free), 4 (sensor noise
    of ``state.std``) or 8 (and the process force of ``force_noise_n``).
    """
    out = dynamics.env_step(
        state.s,
        state.r_prev,
        state.pd,
        state.y_meas,
        state.force,
        state.theta,
        state.omega,
        state.unb_amp,
        state.touchdown,
        state.std,
        action,
        noise,
        params.env,
        params.prop,
        params.magnet,
        params.mid,
        params.limit,
        params.clear2,
        params.TbT,
        params.ideal_amplifier,
    )
    new = state._replace(
        s=out["s"],
        r_prev=out["r_prev"],
        pd=out["pd_state"],
        y_meas=out["y_meas"],
        touchdown=out["touchdown"],
        theta=state.theta + state.omega * params.dt,
    )
    return new, out["y_meas"] / params.gap_scale, out["reward"]
