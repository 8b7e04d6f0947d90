"""Baselines for the linear structural envs (inverted-L, beam) and generic ones (open loop).

Every design reads the env's design interface: ``design_model(**model_options)`` (the
nominal or reduced continuous model, in the env's own coordinates unless an option says
``coordinates="scaled"``: the designs were tuned there, and the optimised pole placement
depends on the coordinates, 1.3 % LQ cost on the inverted-L impulse), ``dt``,
``action_scale``, ``design_weights()`` (the reward's Q, R unless the env documents a heavier
control weight that keeps its designs off the actuator limits) and ``design_noise()``.
"""

from __future__ import annotations

import numpy as np

from vibrogym.baselines.base import BaseController
from vibrogym.baselines.lqg import LQGController
from vibrogym.baselines.pole_placement import PolePlacementController
from vibrogym.baselines.registry import DESIGN_MODEL, register, windowed
from vibrogym.envs import catalog
from vibrogym.errors import ParameterError, check_range

STRUCTURES = catalog.env_ids("structure")


class OpenLoop(BaseController):
    """Zero action: the uncontrolled structure (the reference of every attenuation)."""

    name = "open_loop"
    supports_batch = True

    def act(self, observation):
        obs = np.asarray(observation)
        shape = obs.shape[:-1] + self.action_shape if obs.ndim > 1 else self.action_shape
        return np.zeros(shape, dtype=np.float32)


@register(
    "open_loop",
    "zero action: the plant as it comes (the bare structure; on the AMB "
    "the rig's internal PD, which the env closes by default)",
)
def _open_loop(env):
    return OpenLoop(env.action_space.shape)


def _design_setup(env, model_options: dict, disturbance_std, sensor_std, sampled=True):
    """Design model (continuous), its sampled discrete form and the noise covariances.

    The discrete model is :meth:`~vibrogym.plants.linear.DiscreteModel.sampled` (the
    feedthrough reaches the controller one sample late, as the envs sample it)."""
    model = env.design_model(**{"coordinates": "model", **model_options})
    dmodel = model.discretize(env.dt)
    dmodel = dmodel.sampled() if sampled else dmodel
    noise = env.design_noise()
    d_std = np.atleast_1d(noise["disturbance_std"] if disturbance_std is None else disturbance_std)
    s_std = np.atleast_1d(noise["sensor_std"] if sensor_std is None else sensor_std)
    # A noise-free sensor would make the Kalman problem singular: floor it at 1e-6 of the
    # model's output scale (documented design choice, not a physical noise level).
    s_std = np.maximum(np.broadcast_to(s_std, (model.n_outputs,)), 1e-9)
    W = np.diag(np.broadcast_to(d_std, (dmodel.Ed.shape[1],)) ** 2)
    V = np.diag(s_std**2)
    return model, dmodel, W, V


def performance_output(env, model_options: dict) -> dict:
    """``{"Cz": ..., "Dz": ...}`` of the output the env's reward weighs, on the states of the
    sampled design model (:func:`_design_setup`), or ``{}`` when the reward weighs the
    measured outputs (``env.performance_model`` returns None).

    In the sampled form the output after step ``k`` is the model's output at ``k + 1``, and
    the reward of step ``k`` weighs exactly that sample, so ``z = Cz x`` with ``Dz = 0``."""
    perf = env.performance_model(**{"coordinates": "model", **model_options})
    if perf is None:
        return {}
    s = perf.discretize(env.dt).sampled()
    return {"Cz": s.C, "Dz": s.D}


@register(
    "lqg",
    "discrete LQG (LQR + steady-state Kalman) on the env's design model, weights from the reward",
    env_ids=STRUCTURES,
    forwards=(DESIGN_MODEL,),
)
def _lqg(
    env,
    *,
    disturbance_std=None,
    sensor_std=None,
    control_weight_scale: float = 1.0,
    integral_rows=None,
    **model_options,
):
    """LQG with the env's ``design_weights()``; ``control_weight_scale`` multiplies R (e.g.
    the thesis's R2 study); ``model_options`` go to ``env.design_model`` (payload,
    reduced-model name)."""
    scale = check_range("control_weight_scale", control_weight_scale, 1e-9, 1e9)
    model, dmodel, W, V = _design_setup(env, model_options, disturbance_std, sensor_std)
    Q, R = env.design_weights()
    ctrl = LQGController.from_model(
        dmodel,
        Q,
        R * scale,
        W,
        V,
        action_scale=env.action_scale,
        integral_rows=integral_rows,
        name="lqg",
        **performance_output(env, model_options),
    )
    return windowed(env, ctrl, model.n_outputs)


# Not registered for the beam: its strain output is dominated by feedthrough with zeros
# paired to the poles, so moving the poles to 20 % damping needs gains that saturate the
# amplifier 87 % of the time and the loop diverges (measured: return -1.5e4 vs -58 open
# loop); the thesis uses LQG there.
@register(
    "pole_placement",
    "observer-based state feedback, multi-input pole placement "
    "(thesis 5.1) with G0 optimised for the reward's LQ cost",
    env_ids=catalog.env_ids("kumar"),
    forwards=(DESIGN_MODEL,),
)
def _pole_placement(
    env,
    *,
    damping: float = 0.05,
    observer_speedup: float = 1.0,
    observer_damping: float = 0.3,
    method: str = "optimal",
    **model_options,
):
    """Poles: the design model's natural frequencies with damping ratio ``damping``;
    observer poles at ``observer_speedup`` times those frequencies with ``observer_damping``;
    both mapped to the z-plane by ``z = exp(s dt)``. ``method`` as in
    :class:`~vibrogym.baselines.pole_placement.PolePlacementController`.

    Defaults from a scan on the inverted-L with its anti-aliasing filter in the design
    model (seed 0, default impulse, 3 s; cost relative to the open loop, peak voltage):
    damping 0.2: 0.15, 220 V (saturated); 0.1: 0.17-0.30, 220 V for every observer tried
    (speed-up 0.5-1, damping 0.3-0.7); 0.05 with observer (1.0, 0.3): 0.26, 177 V, the
    one setting on the scan that stays clearly below 200 V (the pole locations, not the LQ
    weights of G0, set the gain). A 2x faster observer puts the second mode's observer
    poles above the Nyquist frequency, where ``exp(s dt)`` aliases them, and the loop is
    unstable."""
    zeta = check_range("damping", damping, 0.0, 0.99)
    speed = check_range("observer_speedup", observer_speedup, 0.1, 100.0)
    zeta_o = check_range("observer_damping", observer_damping, 0.0, 0.99)
    # Same-step model: the held-command states of the sampled form are unobservable to the
    # current-estimator observer (C Ad has zero columns there). On the inverted-L the
    # feedthrough is 0.02 V/V, and the loop with the sampled simulation model is stable.
    model, dmodel, _, _ = _design_setup(env, model_options, None, None, sampled=False)
    wn, zeta_ol = model.natural_frequencies()

    def z_poles(speedup, z):
        # Poles damped less than z (the structure's modes) get damping z at speedup x their
        # natural frequency. Better damped ones (the anti-aliasing filter's, 0.71) keep their
        # damping and move 10 % faster per repetition (1.1, 1.2, ...): the parameterization
        # needs every requested pole distinct from the open-loop ones and from each other.
        w, zz = speedup * wn, np.maximum(zeta_ol, z)
        for k in np.flatnonzero(zeta_ol >= z):
            earlier = np.sum(np.isclose(wn[:k], wn[k]) & (zeta_ol[:k] >= z))
            w[k] = wn[k] * (1.1 + 0.1 * earlier)
        s = -zz * w + 1j * w * np.sqrt(1 - zz * zz)
        if np.any(s.imag * env.dt >= np.pi):
            raise ParameterError(
                f"requested poles up to {s.imag.max() / (2 * np.pi):.1f} Hz "
                f"(damped) lie above the Nyquist frequency "
                f"{0.5 / env.dt:.1f} Hz; lower observer_speedup or damping"
            )
        return np.exp(np.concatenate([s, s.conj()]) * env.dt)

    Q, R = env.design_weights()
    Qx = dmodel.C.T @ Q @ dmodel.C
    ctrl = PolePlacementController(
        dmodel.Ad,
        dmodel.Bd,
        dmodel.C,
        dmodel.D,
        z_poles(1.0, zeta),
        z_poles(speed, zeta_o),
        method=method,
        Q=Qx,
        R=R,
        action_scale=env.action_scale,
        name="pole_placement",
    )
    return windowed(env, ctrl, model.n_outputs)


def sampled_plant(dmodel):
    """The discrete plant as the structural envs sample it (feedthrough one sample late, see
    :meth:`~vibrogym.plants.linear.DiscreteModel.sampled`): ``control.StateSpace`` from the
    physical command to the observation after the step."""
    import control

    s = dmodel.sampled()
    return control.ss(s.Ad, s.Bd, s.C, s.D, s.dt)


def _rate_ctrl(env, gain, tf, n_outputs):
    from vibrogym.baselines.pid import RateFeedbackController

    m = env.action_space.shape[0]
    G = np.asarray(gain, dtype=float)
    G = np.eye(m, n_outputs) * G if G.ndim < 2 else G
    return RateFeedbackController(
        G, dt=env.dt, tf=tf, action_scale=env.action_scale, name="rate_feedback"
    )


@register(
    "rate_feedback",
    "collocated rate feedback u = -g dy/dt per actuator/sensor pair, "
    "gain chosen for the best damped design-model loop",
    env_ids=STRUCTURES,
    forwards=(DESIGN_MODEL,),
)
def _rate_feedback(
    env,
    *,
    gain=None,
    tf: float | None = None,
    n_gains: int = 61,
    gain_margin: float = 3.0,
    **model_options,
):
    """``u_i = -g s / (tf s + 1) y_i`` (:class:`~vibrogym.baselines.pid.RateFeedbackController`,
    sensor ``i`` to actuator ``i``; ``tf`` default ``2 dt``). Without ``gain`` (physical
    command per unit sensor rate, scalar, per channel or a matrix), ``g`` is the scalar of
    either sign, on a log grid of ``n_gains`` magnitudes spanning 8 decades around the gain
    that makes the rate loop gain 1 at a design-model resonance, that maximises the smallest damping ratio of the
    closed loop with the design model as the env samples it (:func:`sampled_plant`), among
    the gains whose loop stays stable at ``gain_margin`` times the gain (default 3, a 9.5 dB
    gain margin: on the beam the design models lack the modes above 300 rad/s, and the
    best-damped gain is unstable on the simulation model without a margin (loop radius 1.18
    with Method 1) and with a 6 dB margin (1.017); with 9.5 dB all three are stable. The
    inverted-L's gain is the same with or without the margin)."""
    import control

    margin = check_range("gain_margin", gain_margin, 1.0, 100.0)

    model = env.design_model(**{"coordinates": "model", **model_options})
    dmodel = model.discretize(env.dt)
    p = model.n_outputs
    if gain is not None:
        return windowed(env, _rate_ctrl(env, gain, tf, p), p)
    plant = sampled_plant(dmodel)
    wn, _ = model.natural_frequencies()
    H = model.frequency_response(wn)  # (k, p, m) at the design model's natural frequencies
    peak = np.array([np.abs(np.diagonal(H[k])).max() for k in range(wn.size)])
    g0 = np.min(1.0 / (peak * wn))  # rate loop gain ~1 at the resonance that needs least
    best, best_g = -np.inf, 0.0
    for g in np.concatenate(
        [-g0 * np.geomspace(1e-4, 1e4, int(n_gains)), g0 * np.geomspace(1e-4, 1e4, int(n_gains))]
    ):
        K = _rate_ctrl(env, g, tf, p).as_statespace()
        z = control.feedback(plant, K, sign=+1).poles()
        if np.max(np.abs(z)) >= 1.0:
            continue
        K_margin = _rate_ctrl(env, margin * g, tf, p).as_statespace()
        if np.max(np.abs(control.feedback(plant, K_margin, sign=+1).poles())) >= 1.0:
            continue
        s = np.log(z[np.abs(z.imag) > 1e-9]) / env.dt  # oscillatory poles only
        zeta = np.min(-s.real / np.abs(s)) if s.size else 1.0
        if zeta > best:
            best, best_g = zeta, g
    if not np.isfinite(best):
        raise ParameterError("rate_feedback: no gain on the grid stabilises the design model")
    ctrl = _rate_ctrl(env, best_g, tf, p)
    ctrl.design_damping = float(best)
    return windowed(env, ctrl, p)
