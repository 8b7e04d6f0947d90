"""Synchronous unbalance compensation and speed-scheduled AMB baselines
(vibrogym.baselines.unbalance, amb_lqg): checked on the published linearisation with
python-control and on the nonlinear env the way the leaderboard scores them."""

import control
import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg

import vibrogym
from vibrogym import baselines
from vibrogym.baselines.amb import _lqg_design, _notched_hinf, _rig_pd, _sampled
from vibrogym.baselines.amb_lqg import design_lqg
from vibrogym.baselines.unbalance import (
    design_compensator,
    frequency_response,
    input_sensitivity,
    loop_radius,
)
from vibrogym.scoring.episode import score_episode
from vibrogym.plants.amb import AMBParams, linear_model
from vibrogym.plants.amb.rotor import rpm_to_rad_s

ENV_ID = "vibrogym/AMBSpindle-v1"
DT = 1 / 2500
PARAMS = AMBParams()


def _disturbance_loop(speed, K):
    """Sampled loop from the bearing forces (N) to the gaps (m) with ``u = K y``, built from
    the matrices by hand (state ``[x, x_K]``)."""
    d = linear_model(speed, PARAMS).discretize(DT)
    Ac, Bc, Cc, Dc = (np.asarray(m) for m in (K.A, K.B, K.C, K.D))
    A = np.block([[d.Ad + d.Bd @ Dc @ d.C, d.Bd @ Cc], [Bc @ d.C, Ac]])
    B = np.vstack([d.Ed, np.zeros((Ac.shape[0], 4))])
    C = np.hstack([d.C, np.zeros((4, Ac.shape[0]))])
    return control.ss(A, B, C, np.zeros((4, 4)), DT)


@pytest.mark.parametrize("speed", [1000.0, 3000.0, 6000.0, 9000.0, 10000.0])
def test_compensator_is_an_internal_model_and_the_loop_stays_stable(speed):
    """The compensator puts poles at e^{+-j W dt}: the sampled closed loop from the bearing
    forces to the gaps has a zero there (python-control's evaluation of the interconnection,
    not the design formula: < 1e-6 of the loop without it) and stays stable on the
    linearisation (gyroscopic at that speed) with the rig PD and with the H-infinity design."""
    env = gym.make(ENV_ID).unwrapped
    theta = float(rpm_to_rad_s(speed)) * DT
    for K in (_rig_pd(env), _notched_hinf(env, 500.0)):
        G = _sampled(linear_model(speed, PARAMS), DT)
        comp, mu = design_compensator(G, K, speed, mu=0.01)
        assert mu == 0.01
        assert loop_radius(G, K + comp) < 0.9995
        z = np.exp(1j * theta)
        base = np.abs(frequency_response(_disturbance_loop(speed, K), z)).max()
        comp_resp = np.abs(frequency_response(_disturbance_loop(speed, K + comp), z)).max()
        assert comp_resp < 1e-6 * base
        # T = (I - G K)^-1 G against python-control's feedback interconnection
        T = frequency_response(control.feedback(G, K, sign=+1), z)
        np.testing.assert_allclose(input_sensitivity(G, K, theta), T, rtol=1e-8, atol=1e-14)


def test_rate_is_halved_where_the_loop_would_go_unstable():
    """With the rig PD, mu = 0.02 makes the loop unstable at 9000 rpm (|z| 1.004, measured);
    the design halves it to a stable rate."""
    env = gym.make(ENV_ID).unwrapped
    G, K = _sampled(linear_model(9000.0, PARAMS), DT), _rig_pd(env)
    from vibrogym.baselines.unbalance import synchronous_compensator

    theta = float(rpm_to_rad_s(9000.0)) * DT
    T = input_sensitivity(G, K, theta)
    assert loop_radius(G, K + synchronous_compensator(T, theta, DT, 0.02)) > 1.0
    comp, mu = design_compensator(G, K, 9000.0, mu=0.02)
    assert mu == 0.01 and loop_radius(G, K + comp) < 1.0


def test_lqg_closed_loop_poles_are_the_regulator_and_estimator_poles():
    """Separation principle: the sampled loop of the design model with ``lqg_amb``'s
    controller has the poles ``eig(A - B K) U eig(A - L C)`` of the textbook gains from the
    two discrete Riccati equations (written out here on the model with positions and
    velocities in um; python-control's slycot ``dlqr``/``dlqe`` fail on this model in SI
    and in um: "dimension of the solution does not equal N"), to 1e-6 relative, at 0 and
    9000 rpm: checks the realisation, the scaling back to metres and the current-estimator
    form."""
    env = gym.make(ENV_ID).unwrapped
    Q, R = env.cost_weights()
    n = env.design_noise()
    W, V = np.diag(n["disturbance_std"] ** 2), np.diag(n["sensor_std"] ** 2)
    for speed in (0.0, 9000.0):
        K = design_lqg(env.design_model(speed_rpm=speed), DT, Q, R, W, V)
        d = linear_model(speed, PARAMS).discretize(DT)
        S = np.diag(np.r_[np.full(12, 1e6), np.ones(4)])
        Si = np.linalg.inv(S)
        A, B, E, C = S @ d.Ad @ Si, S @ d.Bd, S @ d.Ed, 1e6 * d.C @ Si
        Qx = C.T @ (Q / 1e12) @ C
        P = scipy.linalg.solve_discrete_are(A, B, (Qx + Qx.T) / 2, R)
        Klqr = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        Pf = scipy.linalg.solve_discrete_are(A.T, C.T, E @ W @ E.T, V * 1e12)
        L = A @ Pf @ C.T @ np.linalg.inv(C @ Pf @ C.T + V * 1e12)
        expected = np.concatenate([np.linalg.eigvals(A - B @ Klqr), np.linalg.eigvals(A - L @ C)])
        got = control.feedback(control.ss(d.Ad, d.Bd, d.C, d.D, DT), K, sign=+1).poles()
        for p in expected:
            assert np.min(np.abs(got - p)) < 1e-6 * max(1.0, abs(p))


def test_tachometer_schedules_the_design():
    env = gym.make(
        ENV_ID, scenario={"name": "unbalance", "speed_rpm": 3000.0}, episode_length_s=0.01
    )
    ctrl = baselines.make("pd_unbalance", env)
    vibrogym.rollout(env, ctrl, seed=0)
    assert env.unwrapped.tachometer_rpm() == 3000.0
    assert ctrl.episode_info()["speed_rpm"] == 3000.0
    vibrogym.rollout(env, ctrl, seed=0, options={"name": "unbalance", "speed_rpm": 9000.0})
    assert ctrl.episode_info()["speed_rpm"] == 9000.0


def _scored(name, speed, seed=0, length=1.0):
    """cost / rig-PD cost and the worst bending-mode attenuation (dB) vs the rig PD, as the
    leaderboard computes them (the suite's open_loop row is the rig PD)."""
    opts = {"name": "unbalance", "speed_rpm": speed}
    env = gym.make(ENV_ID, scenario=opts, episode_length_s=length)
    ref = vibrogym.rollout(env, baselines.make("open_loop", env), seed=seed)
    env = gym.make(ENV_ID, scenario=opts, episode_length_s=length)
    ep = vibrogym.rollout(env, baselines.make(name, env), seed=seed)
    m = score_episode(ep, env, ref.infos["gap_true"])
    att = min(v for k, v in m.items() if k.startswith("mode1_attenuation_db"))
    return ep.episode_return / ref.episode_return, att, bool(ep.terminated)


@pytest.mark.parametrize("speed", [3000.0, 6000.0, 9000.0])
def test_unbalance_compensation_beats_the_rig_pd_without_amplifying_the_bending_mode(speed):
    """Issue 19's acceptance, seed 0, 1 s as the standard suite: at 3000, 6000 and 9000 rpm
    the compensated controllers cost less than the rig's PD (measured over seeds 0-4:
    pd_unbalance 0.036 / 0.099 / 0.20, hinf_unbalance 0.036 / 0.12 / 0.25 of the PD's cost;
    the earlier baselines 0.58-1.25) and the best of them, hinf_unbalance, does not amplify
    the first bending mode (+3.2 / +1.6 / +0.9 dB mean, worst seed +0.5 dB; plain hinf -5.4
    to -5.8 dB). pd_unbalance leaves the mode as the PD does (+1.0 / +0.5 / +0.2 dB mean,
    worst seed -0.06 dB: the spectral peak of a noise-driven mode varies by about 1 dB from
    record to record, hence the -1 dB bound; its deterministic counterpart, the closed-loop
    damping, is asserted in test_bending_mode_damping_is_not_reduced)."""
    for name, floor_db in (("hinf_unbalance", 0.0), ("pd_unbalance", -1.0)):
        ratio, att, terminated = _scored(name, speed)
        assert not terminated
        assert ratio < 0.5, (name, speed, ratio)
        assert att > floor_db, (name, speed, att)


def _bending_damping(G, K):
    """Damping ratio of the least damped closed-loop pole pair within 20 % of 500 Hz."""
    p = control.feedback(G, K, sign=+1).poles()
    s = np.log(p[np.abs(p.imag) > 0]) / DT
    near = s[np.abs(np.abs(s) / (2 * np.pi * 500.0) - 1) < 0.2]
    return float(np.min(-near.real / np.abs(near)))


def test_bending_mode_damping_is_not_reduced():
    """Deterministic counterpart of the spectral bending-mode metric (which is noise-driven
    and varies by a few dB with the record): on the linearisation at 3000 / 6000 / 9000 rpm
    the least damped closed-loop pair near 500 Hz keeps the rig PD's damping (0.0045; the
    notch leaves the mode near its structural 0.005) with pd_unbalance and hinf_unbalance, while
    the plain H-infinity design lowers it."""
    env = gym.make(ENV_ID).unwrapped
    from vibrogym.baselines.amb import design_hinf

    for speed in (3000.0, 6000.0, 9000.0):
        G = _sampled(linear_model(speed, PARAMS), DT)
        pd, hinf_n = _rig_pd(env), _notched_hinf(env, 500.0)
        lqg = _lqg_design(env, 1.0)(speed)
        ref = _bending_damping(G, pd)
        for K in (pd, hinf_n, lqg):  # measured 0.0044, 0.0048, 0.0058
            comp, _ = design_compensator(G, K, speed)
            assert _bending_damping(G, K + comp) >= 0.95 * ref
        # measured: 0.0045 with the rig PD, 0.0026 with the plain (un-notched) hinf
        assert _bending_damping(G, design_hinf(PARAMS, DT)["K"]) < 0.7 * ref
