"""Baselines for ``vibrogym/AMBSpindle-v1``: PID, H-infinity, Hammerstein linearizations.

Every design reads what the env publishes: the linearisation ``design_model(speed_rpm)``
(4 currents in, 4 gaps out, 16 states: rigid body, first bending mode, amplifiers), the
plant parameters (force law, weight current, geometry), ``dt`` (2.5 kHz) and
``action_scale`` (0.5 A per unit action), never the simulator's state.

The internal controller option
------------------------------
Each baseline is designed for the real control problem, ``internal_controller=False``: the
action alone drives the coils and the open loop is unstable. With the env's default
``internal_controller=True`` the rig's decentralized PD runs inside the env and the action
*adds* to its output. By default (``cancel_internal=True``) every baseline then subtracts
an exact replica of that PD (the env publishes it, :class:`~vibrogym.plants.amb.DecentralizedPD`
on the same noisy gap sample the controller sees), so the total command, and the closed
loop, are the same as with the internal controller off, except where the action's
[-1, 1] clipping cuts the difference (:class:`CancelInternal`). With
``cancel_internal=False`` the baseline's command is added to the PD's (e.g. ``pid`` with
``kp=kd=0`` then adds only integral action to the rig's PD).

Registered names
----------------
``pid``
    Decentralized PID per axis on the gaps with a filtered derivative and, like the rig's
    controller, a notch at the bending frequency in the measurement path (without it the
    derivative action destabilises the 500 Hz mode: |z| = 1.0066 at 2.5 kHz).
``hinf``
    Mixed-sensitivity H-infinity per plane (Balini et al. 2010): reduced rigid model,
    additive uncertainty weight covering the bending mode, the amplifier lag and half a
    sample of delay, first-order performance weight; Tustin at 2.5 kHz pre-warped at the
    bending frequency (see :func:`design_hinf`).
``hammerstein_inverse`` / ``hammerstein_integrating``
    A linear force-domain PID(+notch) with integral action, ``F = F'(s)/s``, and the magnet
    force law handled by its inverse (standard method) or by the integrating linearization
    (two-input form with the gap dependence by default), thesis 5.2
    (:func:`hammerstein_controller`).
``lqg_amb``
    Discrete LQG on the 16-state linearisation at the episode's rotor speed (reward
    weights, design noise; :func:`vibrogym.baselines.amb_lqg.design_lqg`).
``pd_unbalance`` / ``hinf_unbalance`` / ``lqg_unbalance``
    The rig's PD, the H-infinity design (behind the rig's 500 Hz notch) or the LQG plus a
    synchronous unbalance compensator at the rotor speed (generalised notch / adaptive
    feed-forward, :mod:`vibrogym.baselines.unbalance`). The speed is read from the env's
    tachometer (``env.unwrapped.tachometer_rpm()``) at the first step of each episode and
    the controller designed for it (:class:`~vibrogym.baselines.unbalance.SpeedScheduled`).
``pd_gravity``
    The rig's PD without the weight-current pre-compensation: rests 138 um below the centre
    (:func:`_pd_gravity`, docs/amb.md).
``hinf_identified`` / ``hinf_identified_reduced``
    H-infinity on the PBSID-identified model, full order and balanced-truncated
    (:mod:`vibrogym.baselines.amb_identified`).
"""

from __future__ import annotations

from functools import lru_cache
from types import SimpleNamespace
from typing import Any

import numpy as np

from vibrogym.baselines.base import BaseController, ControllerWrapper, CopyState, counts
from vibrogym.baselines.hammerstein import LinearizingController, magnet_force
from vibrogym.baselines.hinf import (
    LinearController,
    additive_error,
    first_order_weight,
    mixed_sensitivity,
    performance_weight,
)
from vibrogym.baselines.pid import PIDController
from vibrogym.baselines.registry import register
from vibrogym.baselines.unbalance import SpeedScheduled, design_compensator
from vibrogym.envs import catalog
from vibrogym.errors import ParameterError, ShapeError, check_range
from vibrogym.plants.amb import AMBParams, DecentralizedPD, plane_linear_model
from vibrogym.plants.amb.rotor import PLANE_AXES, PLANE_POS, rotor_matrices

AMB = catalog.env_ids("amb")
UM = 1e6  # design unit of the gaps (micrometres) inside the H-infinity synthesis


def _design(env) -> SimpleNamespace:
    """The AMB env's :meth:`design_parameters` (``params``, ``internal_controller``, ``pd``,
    ``i_eq``) as attributes."""
    facts = getattr(env, "design_parameters", None)
    facts = facts() if callable(facts) else {}
    if "params" not in facts:
        raise ParameterError("expected the unwrapped AMBSpindle env (env.unwrapped)")
    return SimpleNamespace(**facts)


def _notch(dt: float, notch_hz: float | None, zeta_zero: float, zeta_pole: float):
    """Discrete notch ``(s^2 + 2 zz w s + w^2) / (s^2 + 2 zp w s + w^2)`` (Tustin, pre-warped)."""
    import control

    if notch_hz is None:
        return control.ss([], [], [], [[1.0]], dt)
    check_range("notch_hz", notch_hz, 1.0, 0.45 / dt, "Hz")
    wn = 2 * np.pi * notch_hz
    N = control.tf([1.0, 2 * zeta_zero * wn, wn**2], [1.0, 2 * zeta_pole * wn, wn**2])
    return control.sample_system(control.ss(N), dt, method="tustin", prewarp_frequency=wn)


class ChannelFilter:
    """The same discrete SISO filter on each of ``m`` channels (state ``(m, order)``)."""

    def __init__(self, sys, m: int):
        self.A, self.B = np.asarray(sys.A), np.asarray(sys.B).ravel()
        self.C, self.D = np.asarray(sys.C).ravel(), float(np.asarray(sys.D).ravel()[0])
        self.m = int(m)
        self.x = np.zeros((self.m, self.A.shape[0]))

    def reset(self, y0=None):
        """Zero state, or the steady state of a constant input ``y0`` (m,)."""
        n = self.A.shape[0]
        if y0 is None or n == 0:
            self.x = np.zeros((self.m, n))
        else:
            gain = np.linalg.solve(np.eye(n) - self.A, self.B)
            self.x = np.asarray(y0, dtype=float)[:, None] * gain[None, :]

    def __call__(self, y):
        out = self.x @ self.C + self.D * y
        self.x = self.x @ self.A.T + y[:, None] * self.B[None, :]
        return out


class NotchedPID(BaseController):
    """:class:`~vibrogym.baselines.pid.PIDController` behind a measurement notch per axis.

    The notch starts in the steady state of the first measurement (no kick).
    """

    name = "pid"

    def __init__(self, pid: PIDController, notch):
        super().__init__(pid.action_shape)
        self.pid = pid
        self.filter = ChannelFilter(notch, pid.action_shape[0])
        self.reset()

    def reset(self, seed=None):
        self.pid.reset(seed)
        self._fresh = True

    def act(self, observation):
        y = np.asarray(observation, dtype=float)
        if self._fresh:
            self.filter.reset(y)
            self._fresh = False
        return self.pid.act(self.filter(y))

    def episode_info(self):
        return self.pid.episode_info()

    def as_statespace(self):
        """Unsaturated discrete controller gaps -> currents (A), positive feedback."""
        import control

        N4 = control.append(
            *(
                [
                    control.ss(
                        self.filter.A,
                        self.filter.B[:, None],
                        self.filter.C[None, :],
                        [[self.filter.D]],
                        self.pid.dt,
                    )
                ]
                * self.filter.m
            )
        )
        return self.pid.as_statespace() * N4


class CancelInternal(CopyState, ControllerWrapper):
    """Run ``inner`` (designed for the bare plant) on an env whose internal PD is on.

    The env's command is ``pd(y) + scale * action``; this wrapper returns
    ``action = clip(inner_action - replica_pd(y) / scale)`` with a replica of the env's PD
    (its published discrete model), reset like the env's (steady state of the first gap
    sample), so the total command equals the inner controller's while the difference stays
    within the action range. ``episode_info`` adds ``cancel_clipped_steps``.
    """

    wraps_batches = True

    def __init__(self, inner: BaseController, pd_model, action_scale):
        super().__init__(inner)
        self.scale = np.asarray(action_scale, dtype=float)
        self.A, self.B = np.asarray(pd_model.A), np.asarray(pd_model.B)
        self.C, self.D = np.asarray(pd_model.C), np.asarray(pd_model.D)
        # the steady state of a constant gap y is x = (I - A)^-1 B y
        self._steady = np.linalg.solve(np.eye(self.A.shape[0]) - self.A, self.B)
        self.reset()

    # the per-copy states of initial_state(), set by reset_states() (base.CopyState)
    _x: np.ndarray
    _fresh: np.ndarray
    _clipped: np.ndarray

    def initial_state(self) -> dict[str, np.ndarray]:
        """Replica state (set from the first sample: ``_fresh``) and the clip counter."""
        return {"_x": np.zeros(self.A.shape[0]), "_fresh": np.ones(()), "_clipped": np.zeros(())}

    def reset(self, seed=None, mask=None):
        super().reset(seed, mask)
        self.reset_states(mask)

    def act(self, observation):
        y = self.lead(np.asarray(observation, dtype=float), self.B.shape[1])
        # the env resets its PD to the steady state of the first sample
        x = np.where(self._fresh[..., None] > 0, y @ self._steady.T, self._x)
        u_pd = x @ self.C.T + y @ self.D.T
        self._x = x @ self.A.T + y @ self.B.T
        self._fresh = np.zeros_like(self._fresh)
        a = np.asarray(self.inner.act(observation), dtype=float) - u_pd / self.scale
        self._clipped = self._clipped + np.any(np.abs(a) > 1.0, axis=-1)
        return np.clip(a, -1.0, 1.0)

    def episode_info(self):
        return {**self.inner.episode_info(), "cancel_clipped_steps": counts(self._clipped)}


def _wrap(env, ctrl, cancel_internal: bool):
    facts = _design(env)
    if facts.internal_controller and cancel_internal:
        return CancelInternal(ctrl, facts.pd.linear_model(), env.action_scale)
    return ctrl


# -- PID ---------------------------------------------------------------------------------
@register(
    "pid",
    "decentralized PID per gap with derivative filter and bending notch "
    "(the rig-like floor baseline)",
    env_ids=AMB,
)
def _pid(
    env,
    *,
    kp: float = 2500.0,
    ki: float = 5e4,
    kd: float = 5.0,
    derivative_filter_hz: float = 1500.0,
    notch_hz: float | None = 500.0,
    notch_zeta_zero: float = 0.05,
    notch_zeta_pole: float = 0.5,
    anti_windup: bool = True,
    cancel_internal: bool = True,
):
    """Gains in A/m, A/(m s), A s/m: the rig's PD (``kp``, ``kd``, filter and notch as
    :class:`~vibrogym.plants.amb.DecentralizedPD`) plus integral action with corner
    ``ki / kp = 20 rad/s``. Closed-loop (linearization, 2.5 kHz): stable at 0 and 6000 rpm,
    checked in ``tests/test_baselines_amb.py``."""
    _design(env)
    check_range("kp", kp, 0.0, 1e6, "A/m")
    check_range("ki", ki, 0.0, 1e8, "A/(m s)")
    check_range("kd", kd, 0.0, 1e4, "A s/m")
    check_range("derivative_filter_hz", derivative_filter_hz, 1.0, 1e5, "Hz")
    tf = 1.0 / (2 * np.pi * derivative_filter_hz)
    pid = PIDController(
        kp,
        ki,
        kd,
        dt=env.dt,
        tf=tf,
        action_scale=env.action_scale,
        anti_windup=anti_windup,
        n_channels=4,
    )
    ctrl = NotchedPID(pid, _notch(env.dt, notch_hz, notch_zeta_zero, notch_zeta_pole))
    return _wrap(env, ctrl, cancel_internal)


# -- H-infinity --------------------------------------------------------------------------
def rigid_plane_model(plane: str, params: AMBParams):
    """Reduced rigid model of one plane (translation and tilt, ideal amplifier, no bending):
    2 currents (A) in, 2 gaps (um) out, 4 states, a ``control.StateSpace``."""
    import dataclasses

    import control

    ideal = plane_linear_model(plane, dataclasses.replace(params, amplifier_bandwidth_hz=0.0))
    keep = [0, 1, 3, 4]  # x_c, beta and their rates; the bending coordinate is dropped
    return control.ss(ideal.A[np.ix_(keep, keep)], ideal.B[keep], UM * ideal.C[:, keep], 0.0)


def uncertainty_weight(plane: str, params: AMBParams, dt: float, margin: float = 1.1, omega=None):
    """Additive uncertainty weight of one plane and the error it covers.

    The error is ``sigma_max(G_full(jw) e^{-jw dt/2} - G_rigid(jw))`` (um/A): the full
    plane model (bending mode, 400 Hz amplifiers) with half a sample of delay (the
    zero-order hold; 2nd-order Pade) against the rigid model. The weight is a first-order
    high-pass (:func:`~vibrogym.baselines.hinf.first_order_weight`: low-frequency level at
    the error at 1 rad/s, high-frequency level at the largest error below half the bending
    frequency, corner where the error first reaches 1/sqrt(2) of that level) plus a second-order
    band-pass at the bending frequency (damping 0.03, peak at the bending error), the sum
    scaled so that ``|W_u| >= margin * error`` on the grid (1 rad/s to Nyquist).

    Returns ``(W_u, omega, error)``.
    """
    import control

    full = plane_linear_model(plane, params).to_control(inputs="u")
    rig = rigid_plane_model(plane, params)
    delay = control.ss(control.tf(*control.pade(dt / 2, 2)))
    # scale the matrices explicitly: with python-control 0.10.2, ``(1e6 * G) * H`` came out
    # wrong by O(1) here (fine with a factor 2: a conditioning problem of its realization)
    full = control.ss(full.A, full.B, UM * full.C, UM * full.D)
    truth = control.series(control.append(delay, delay), full)
    w = np.geomspace(1.0, np.pi / dt, 3000) if omega is None else np.asarray(omega)
    err = additive_error(truth, rig, w)
    return cover_error(err, w, 2 * np.pi * params.bending_frequency_hz, margin), w, err


def cover_error(err, w, wb: float, margin: float = 1.1):
    """The weight of :func:`uncertainty_weight` for an error curve ``err`` (um/A) on the grid
    ``w`` (rad/s) with a resonance at ``wb`` (rad/s): first-order high-pass plus a band-pass
    (damping 0.03) at ``wb``, scaled so that ``|W_u| >= margin * err`` on the grid. Returns
    a :class:`control.TransferFunction`."""
    import control

    below = w < 0.5 * wb
    hf = err[below].max()
    corner = w[np.argmax(err >= hf / np.sqrt(2))]  # |W1| is hf / sqrt(2) at its corner
    W1 = first_order_weight(err[0], hf, corner)
    z = 0.03
    peak = err[np.argmin(np.abs(w - wb))]
    W2 = control.tf([2 * z * wb * peak, 0.0], [1.0, 2 * z * wb, wb**2])
    W0 = W1 + W2
    mag = np.abs(W0(1j * w)).ravel()
    alpha = margin * np.max(err / mag)
    return control.tf(alpha * W0)


@lru_cache(maxsize=8)
def design_hinf(
    params: AMBParams,
    dt: float,
    bandwidth_rad_s: float = 30.0,
    max_sensitivity: float = 2.0,
    low_freq_error: float = 1e-3,
    margin: float = 1.1,
):
    """Per-plane mixed-sensitivity designs and the 4x4 discrete controller (cached).

    Per plane: ``mixed_sensitivity(G_rigid, W_p, W_u)`` with ``W_p =
    performance_weight(max_sensitivity, bandwidth_rad_s, low_freq_error)`` (first order) and
    ``W_u`` from :func:`uncertainty_weight`; the controller (order 8) is discretized by
    Tustin pre-warped at the bending frequency (where the design must hold the gain down;
    without pre-warping the bending pair is unstable at 2.5 kHz, |z| = 1.0014 for the
    default weights).

    Returns ``dict(K=discrete StateSpace gaps (m) -> currents (A), 4x4 block diagonal in
    the axis order; designs={plane: HinfDesign}; weights={plane: W_u}; rs_norm={plane:
    ||W_u K S||_inf on the rigid model})``.
    """
    import control

    designs, weights, rs = {}, {}, {}
    blocks = {}
    Wp = performance_weight(max_sensitivity, bandwidth_rad_s, low_freq_error)
    wb = 2 * np.pi * params.bending_frequency_hz
    for plane in ("x", "y"):
        Wu, w, _ = uncertainty_weight(plane, params, dt, margin)
        G = rigid_plane_model(plane, params)
        d = mixed_sensitivity(G, Wp, Wu)
        designs[plane], weights[plane] = d, Wu
        Gw = np.moveaxis(G(1j * w), -1, 0)
        Kw = np.moveaxis(d.K(1j * w), -1, 0)
        KS = Kw @ np.linalg.inv(np.eye(2) + Gw @ Kw)
        rs[plane] = float(
            np.max(np.linalg.svd(KS, compute_uv=False)[:, 0] * np.abs(Wu(1j * w)).ravel())
        )
        Kd = d.discretize(dt, method="tustin", prewarp_rad_s=wb)  # um -> A
        blocks[plane] = control.ss(Kd.A, UM * Kd.B, Kd.C, UM * Kd.D, dt)  # m -> A
    K = control.append(blocks["x"], blocks["y"])  # inputs/outputs [xl, xr, yl, yr]
    return {"K": K, "designs": designs, "weights": weights, "rs_norm": rs}


@register(
    "hinf",
    "mixed-sensitivity H-infinity per plane on the rigid model, additive "
    "uncertainty for bending mode and amplifier (Balini et al. 2010), 2.5 kHz",
    env_ids=AMB,
)
def _hinf(
    env,
    *,
    bandwidth_rad_s: float = 30.0,
    max_sensitivity: float = 2.0,
    low_freq_error: float = 1e-3,
    margin: float = 1.1,
    cancel_internal: bool = True,
):
    """See :func:`design_hinf`; defaults from the scan in ``docs/baselines.md``."""
    facts = _design(env)
    check_range("bandwidth_rad_s", bandwidth_rad_s, 0.1, 1e4, "rad/s")
    check_range("margin", margin, 1.0, 10.0)
    out = design_hinf(
        facts.params,
        float(env.dt),
        float(bandwidth_rad_s),
        float(max_sensitivity),
        float(low_freq_error),
        float(margin),
    )
    ctrl = LinearController(out["K"], action_scale=env.action_scale, name="hinf")
    ctrl.design = out
    return _wrap(env, ctrl, cancel_internal)


# -- Hammerstein linearizations ----------------------------------------------------------
class BearingEstimate(ControllerWrapper):
    """Appends the rigid-body estimate of the 4 bearing displacements to the 4 gaps.

    ``x_b = M y`` per plane from the sensors at ``+-sensor_position`` to the bearings at
    ``+-bearing_position`` (translation and tilt; the bending mode is neglected). The inner
    controller then sees ``[y (4), x_b (4)]``.
    """

    def __init__(self, inner: BaseController, params: AMBParams):
        super().__init__(inner)
        mats = rotor_matrices(params)
        M = np.zeros((4, 4))
        for plane, axes in PLANE_AXES.items():
            rigid = PLANE_POS[plane][:2]
            M[np.ix_(axes, axes)] = mats.Tb[np.ix_(axes, rigid)] @ np.linalg.inv(
                mats.Ts[np.ix_(axes, rigid)]
            )
        self.M = M

    wraps_batches = True

    def act(self, observation):
        y = np.asarray(observation, dtype=float)
        if y.shape[-1:] != (4,) or y.ndim > 2:
            raise ShapeError(f"observation has shape {y.shape}, expected (4,) or (n, 4)")
        return self.inner.act(np.concatenate([y, y @ self.M.T], axis=-1))


def force_increment(
    dt: float,
    kp: float,
    ki: float,
    kd: float,
    derivative_filter_hz: float,
    notch_hz: float | None,
    notch_zeta_zero: float = 0.05,
    notch_zeta_pole: float = 0.5,
):
    """``F'`` of a force-domain PID(+notch) as a discrete system ``e -> v`` per axis (4x4).

    ``F(z) = K_pd(z) N(z) + ki dt z / (z - 1)`` (PD with filtered derivative and notch by
    Tustin, backward-Euler integral) and ``v = (1 - z^-1) F(z) e / dt``, so that the
    linearizing controller's ``z_bar[k] = z_bar[k-1] + dt v[k]`` reproduces ``F e``.
    Gains in N/m, N/(m s), N s/m.
    """
    import control

    wd = 2 * np.pi * derivative_filter_hz
    pd = control.sample_system(
        control.ss(control.tf([kp / wd + kd, kp], [1.0 / wd, 1.0])), dt, method="tustin"
    )
    pdn = pd * _notch(dt, notch_hz, notch_zeta_zero, notch_zeta_pole)
    diff = control.ss(control.tf([1.0, -1.0], [dt, 0.0], dt))  # (1 - z^-1) / dt
    V = control.ss(diff * pdn) + control.ss([], [], [], [[ki]], dt)
    return control.append(*([control.ss(V)] * 4))


class CommandOffset(CopyState, ControllerWrapper):
    """Returns ``inner``'s action minus ``offset / scale``: the inner controller commands the
    total coil current (A), the env's action is the command about the weight current.

    ``release_steps``: the offset is subtracted gradually, ``(1 - exp(-k / release_steps))``
    of it at the ``k``-th step of an episode (``k = 0`` first), so the command starts at the
    env's own weight current and moves to ``inner``'s total current (a per-copy step count);
    ``None`` (default): all of it from the first step.
    """

    wraps_batches = True

    def __init__(self, inner: BaseController, offset, scale, release_steps: float | None = None):
        super().__init__(inner)
        self.shift = np.asarray(offset, dtype=float) / np.asarray(scale, dtype=float)
        if release_steps is not None:
            release_steps = check_range("release_steps", release_steps, 1e-6, 1e9)
        self.release_steps = release_steps
        self.reset()

    # the per-copy states of initial_state(), set by reset_states() (base.CopyState)
    _k: np.ndarray

    def initial_state(self) -> dict[str, np.ndarray]:
        """The step count of the episode."""
        return {"_k": np.zeros(())}

    def reset(self, seed=None, mask=None):
        super().reset(seed, mask)
        self.reset_states(mask)

    def act(self, observation):
        y = np.asarray(observation, dtype=float)
        self.lead(y, y.shape[-1])
        a = np.asarray(self.inner.act(observation), dtype=float)
        if self.release_steps is None:
            return a - self.shift
        part = -np.expm1(-self._k / self.release_steps)
        self._k = self._k + 1.0
        return a - part[..., None] * self.shift


def hammerstein_controller(
    env,
    method: str,
    *,
    kp: float = 2.7e4,
    ki: float = 5.4e5,
    kd: float = 109.0,
    derivative_filter_hz: float = 1500.0,
    notch_hz: float | None = 500.0,
    two_input: bool = True,
):
    """Force-domain PID with integral action plus a linearization of the magnet force.

    The linear part commands the force ``z`` (N) of each bearing axis (its integrator
    starts at the weight force ``F(i_w, 0)`` whatever the start gap, so the negative
    stiffness is compensated from the first step); ``method="inverse"`` solves ``F(i, x_b) = z`` for the
    total coil current ``i`` (standard method, :func:`~vibrogym.baselines.hammerstein.invert`),
    ``"integrating"`` runs ``i[k] = i[k-1] + (dt v - f_x dx_b) / f_i`` (``two_input=False``
    drops the gap term), both clipped at the amplifier limit (+-0.5 A total). ``x_b`` is
    the rigid-body bearing estimate (:class:`BearingEstimate`). Default gains: the rig's PD
    mapped into the force domain with the negative stiffness compensated (``kp = k_i 2500 -
    k_x`` ~ 2.7e4 N/m, ``kd = k_i 5`` ~ 109 N s/m), the same derivative filter and notch,
    integral action at ``ki / kp = 20 rad/s``.

    Limitation: the controller clips the *total* current at +-0.5 A, while the env clips the
    action at +-0.5 A about the weight current first, so a vertical axis cannot go below
    ``-0.5 + 2 i_w`` = -0.33 A total; the controller does not know (rare: pulling down).
    """
    facts = _design(env)
    p = facts.params
    for name, v, hi in (("kp", kp, 1e8), ("ki", ki, 1e10), ("kd", kd, 1e5)):
        check_range(name, v, 0.0, hi)
    nl = magnet_force(p.force_constant, p.bias_current, p.air_gap, current_limit=p.current_limit)
    V = force_increment(env.dt, kp, ki, kd, derivative_filter_hz, notch_hz)
    inner = LinearizingController(
        V,
        nl,
        method=method,
        two_input=two_input and method == "integrating",
        action_scale=p.current_limit,
        measurement_index=np.arange(4),
        nonlinearity_input_index=np.arange(4, 8),
        z0=nl.f(np.asarray(facts.i_eq, dtype=float), 0.0),
        steady_start=True,
        name=f"hammerstein_{method}",
    )
    scale = np.asarray(env.action_scale, dtype=float)
    return CommandOffset(BearingEstimate(inner, p), facts.i_eq, scale)


@register(
    "hammerstein_inverse",
    "force-domain PID with integral action + inverse of the "
    "magnet force law (standard method, thesis 5.2)",
    env_ids=AMB,
    forwards=(hammerstein_controller,),
    fixed=("method",),
)
def _hammerstein_inverse(env, *, cancel_internal: bool = True, **options):
    return _wrap(env, hammerstein_controller(env, "inverse", **options), cancel_internal)


@register(
    "hammerstein_integrating",
    "force-domain PID with integral action + integrating "
    "linearization di/dt = (v - f_x dx/dt) / f_i (thesis 5.2)",
    env_ids=AMB,
    forwards=(hammerstein_controller,),
    fixed=("method",),
)
def _hammerstein_integrating(env, *, cancel_internal: bool = True, **options):
    return _wrap(env, hammerstein_controller(env, "integrating", **options), cancel_internal)


# -- speed-scheduled designs and unbalance compensation ----------------------------------
def _tachometer(env):
    reader = getattr(env, "tachometer_rpm", None)
    if not callable(reader):
        raise ParameterError(
            "the env publishes no tachometer_rpm(): speed-scheduled AMB "
            "baselines need the unwrapped AMBSpindle env"
        )
    return reader


def _sampled(model, dt: float):
    """A published design model (:class:`~vibrogym.plants.linear.LinearModel`) sampled at
    ``dt`` (ZOH) as a discrete ``control.StateSpace``, currents (A) -> gaps (m)."""
    import control

    d = model.discretize(dt)
    return control.ss(d.Ad, d.Bd, d.C, d.D, dt)


def _scheduled(
    env,
    name: str,
    base,
    *,
    unbalance: bool,
    mu: float,
    standstill: bool,
    internal_pd: bool,
    cancel_internal: bool,
):
    """A :class:`SpeedScheduled` controller: ``base(speed_rpm)`` (discrete, gaps (m) ->
    currents (A)) plus, with ``unbalance``, the synchronous compensator designed for it on
    the env's design model at that speed (none at standstill unless ``standstill``).
    ``internal_pd``: ``base`` is the rig's own PD, which the env already runs when its
    internal controller is on; only the compensator is then commanded."""
    facts = _design(env)
    check_range("mu", mu, 1e-6, 0.5)
    tacho = _tachometer(env)
    rig_on = internal_pd and facts.internal_controller

    def design(speed_rpm: float):
        plant = _sampled(env.design_model(speed_rpm=float(speed_rpm)), float(env.dt))
        K = base(speed_rpm)
        if not unbalance or (speed_rpm == 0.0 and not standstill):
            return K
        comp, _ = design_compensator(plant, K, speed_rpm, mu=mu)
        return comp if rig_on else K + comp

    ctrl = SpeedScheduled(design, tacho, env.action_scale, name)
    return ctrl if rig_on else _wrap(env, ctrl, cancel_internal)


def _rig_pd(env):
    return DecentralizedPD(env.dt).linear_model()


def _notched_hinf(env, notch_hz: float | None, **weights):
    import control

    K = design_hinf(_design(env).params, float(env.dt), **weights)["K"]
    if notch_hz is None:
        return K
    return K * control.append(*([_notch(env.dt, notch_hz, 0.05, 0.5)] * 4))


def _lqg_design(env, control_weight_scale: float):
    from vibrogym.baselines.amb_lqg import design_lqg

    Q, R = env.cost_weights()
    noise = env.design_noise()
    W, V = np.diag(noise["disturbance_std"] ** 2), np.diag(noise["sensor_std"] ** 2)
    return lambda speed_rpm: design_lqg(
        env.design_model(speed_rpm=speed_rpm), env.dt, Q, R, W, V, control_weight_scale
    )


@register(
    "pd_unbalance",
    "the rig's PD plus synchronous unbalance compensation at the "
    "tachometer speed (generalised notch / adaptive feed-forward)",
    env_ids=AMB,
)
def _pd_unbalance(env, *, mu: float = 0.01, standstill: bool = True, cancel_internal: bool = True):
    """``mu``: adaptation rate per sample (synchronous gap decays like ``(1 - mu)^k``);
    ``standstill``: at 0 rpm the compensator is integral action (the PD has none)."""
    pd = _rig_pd(env)
    return _scheduled(
        env,
        "pd_unbalance",
        lambda s: pd,
        unbalance=True,
        mu=mu,
        standstill=standstill,
        internal_pd=True,
        cancel_internal=cancel_internal,
    )


@register(
    "pd_gravity",
    "the rig's PD without gravity pre-compensation: no weight current, "
    "the rotor rests off centre where the PD carries the weight",
    env_ids=AMB,
)
def _pd_gravity(env, *, release_s: float | None = 0.02, cancel_internal: bool = True):
    """The rig's decentralized PD (:class:`~vibrogym.plants.amb.DecentralizedPD` defaults:
    2500 A/m, 5 A s/m, 1.5 kHz derivative filter, 500 Hz notch) as a plain PD under gravity,
    without the weight-current pre-compensation: the env's weight current ``i_eq``
    (published in ``design_parameters()``, 0.169 A in each vertical coil) is taken off the
    command (:class:`CommandOffset`), so the coils carry the PD's current alone and its
    proportional action has to hold the weight.

    Rest position: the bearing displacement ``x`` with ``F(-k_p y_s(x), x) = m g / 2``
    (exact pair force :func:`~vibrogym.plants.amb.magnet.pair_force`; ``y_s = x + (phi(z_s)
    - phi(z_b)) q_y`` the sensor reading, ``q_y`` the static bending sag): -138.2 um at the
    bearings, -137.9 um at the sensors for the default plant (69 % of the 200 um touchdown
    clearance; the centre linearization predicts ``-m g / (2 (k_i k_p - k_x))`` = -135 um).
    There the restoring stiffness is ``k_p dF/di - dF/dx`` = 24.5 kN/m per bearing (27.2 at
    the centre); the second root, about -256 um, is unstable. No integral action removes
    the offset (``pid`` and ``pd_unbalance`` at standstill have it).

    ``release_s`` (s): every episode starts levitated at the centre on the weight current;
    taking it off in one sample is a 3.7 N step per bearing that the PD catches only at
    207 um (touchdown, measured on ``levitate``, seed 0), so the compensation is released
    exponentially with this time constant (:class:`CommandOffset` ``release_steps``;
    0.02 s: peak 138.3 um, no overshoot). ``None``: all at once.
    """
    facts = _design(env)
    ctrl = LinearController(_rig_pd(env), action_scale=env.action_scale, name="pd_gravity")
    steps = None
    if release_s is not None and check_range("release_s", release_s, 0.0, 10.0, "s") > 0:
        steps = release_s / env.dt
    return _wrap(
        env, CommandOffset(ctrl, facts.i_eq, env.action_scale, release_steps=steps), cancel_internal
    )


@register(
    "hinf_unbalance",
    "H-infinity per plane behind the rig's 500 Hz notch plus "
    "synchronous unbalance compensation at the tachometer speed",
    env_ids=AMB,
)
def _hinf_unbalance(
    env, *, mu: float = 0.01, notch_hz: float | None = 500.0, cancel_internal: bool = True
):
    """The :func:`design_hinf` controller (default weights) in series with the rig's notch
    (``zeta`` 0.05 / 0.5, as the PD; without it the noise it feeds to the bending mode
    amplifies the mode by 5-7 dB against the rig PD) plus the compensator; no compensator at
    standstill (the H-infinity design already has near-integral action, 1e-3 low-frequency
    error; a second integrator made the loop unstable, ``|z| = 1.24``)."""
    K = _notched_hinf(env, notch_hz)
    return _scheduled(
        env,
        "hinf_unbalance",
        lambda s: K,
        unbalance=True,
        mu=mu,
        standstill=False,
        internal_pd=False,
        cancel_internal=cancel_internal,
    )


@register(
    "lqg_amb",
    "discrete LQG on the linearisation at the tachometer speed (gyroscopic, "
    "bending mode, amplifiers; reward weights)",
    env_ids=AMB,
)
def _lqg_amb(env, *, control_weight_scale: float = 1.0, cancel_internal: bool = True):
    """See :func:`vibrogym.baselines.amb_lqg.design_lqg`."""
    check_range("control_weight_scale", control_weight_scale, 1e-6, 1e6)
    return _scheduled(
        env,
        "lqg_amb",
        _lqg_design(env, control_weight_scale),
        unbalance=False,
        mu=0.01,
        standstill=False,
        internal_pd=False,
        cancel_internal=cancel_internal,
    )


@register(
    "lqg_unbalance",
    "LQG at the tachometer speed plus synchronous unbalance compensation",
    env_ids=AMB,
)
def _lqg_unbalance(
    env,
    *,
    control_weight_scale: float = 1.0,
    mu: float = 0.01,
    standstill: bool = True,
    cancel_internal: bool = True,
):
    """:func:`_lqg_amb` plus the compensator (integral action at standstill by default)."""
    check_range("control_weight_scale", control_weight_scale, 1e-6, 1e6)
    return _scheduled(
        env,
        "lqg_unbalance",
        _lqg_design(env, control_weight_scale),
        unbalance=True,
        mu=mu,
        standstill=standstill,
        internal_pd=False,
        cancel_internal=cancel_internal,
    )


def controller_info(ctrl) -> dict[str, Any]:
    """Small summary of a designed AMB baseline (for docs and reports)."""
    out = {"name": ctrl.name}
    design = getattr(ctrl, "design", None)
    if design is not None:
        out["gamma"] = {k: d.gamma for k, d in design["designs"].items()}
        out["rs_norm"] = dict(design["rs_norm"])
    return out


def results_table(
    seed: int = 0,
    scenario: str = "unbalance",
    names=("open_loop", "pid", "hinf", "hammerstein_inverse", "hammerstein_integrating"),
) -> str:
    """Markdown table of each baseline on one seeded scenario, internal controller off
    (plus the rig's internal PD alone): return, levitated steps, peak and RMS gap (true,
    um), peak current command (A). Rerun: ``python -m vibrogym.baselines.amb``."""
    import gymnasium as gym

    from vibrogym.baselines import make
    from vibrogym.rollout import rollout

    head = (
        "| controller | return | levitated steps | touchdown | gap RMS (um) "
        "| gap peak (um) | peak current (A) |"
    )
    lines = [head, "|---|---|---|---|---|---|---|"]
    runs = [("open loop + rig PD (internal_controller=True)", True, "open_loop")]
    runs += [(n, False, n) for n in names]
    for label, internal, name in runs:
        env = gym.make(catalog.id_of("AMBSpindle"), internal_controller=internal, scenario=scenario)
        ep = rollout(env, make(name, env), seed=seed)
        g, i = ep.infos["gap_true"], ep.infos["current_command"]
        lines.append(
            f"| {label} | {ep.episode_return:.3f} | {int(ep.lengths)} | "
            f"{'yes' if bool(ep.terminated) else 'no'} | "
            f"{1e6 * np.sqrt(np.mean(g**2)):.2f} | {1e6 * np.abs(g).max():.1f} | "
            f"{np.abs(i).max():.3f} |"
        )
        env.close()
    return "\n".join(lines)


if __name__ == "__main__":  # python -m vibrogym.baselines.amb [seed] [scenario]
    import sys

    print(
        results_table(
            int(sys.argv[1]) if len(sys.argv) > 1 else 0,
            sys.argv[2] if len(sys.argv) > 2 else "unbalance",
        )
    )
