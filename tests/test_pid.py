"""Tests of the discrete PID and collocated rate-feedback baselines (vibrogym.baselines.pid)."""

import control
import numpy as np
import pytest

from vibrogym.baselines.pid import PIDController, RateFeedbackController
from vibrogym.errors import ParameterError, ShapeError
from vibrogym.plants.linear import LinearModel


def _first_order(dt, tau=0.5, gain=2.0):
    return LinearModel([[-1 / tau]], [[gain / tau]], [[1.0]]).discretize(dt)


def _run_pi(ctrl, dm, steps, scale):
    x, ys = np.zeros(1), []
    for _ in range(steps):
        y = dm.C @ x
        ys.append(y[0])
        x = dm.Ad @ x + dm.Bd @ (ctrl.act(y) * scale)
    return np.array(ys)


def test_pi_removes_steady_state_error():
    dm = _first_order(0.01)
    ctrl = PIDController(1.0, 4.0, dt=0.01, setpoint=0.7, action_scale=100.0)
    ys = _run_pi(ctrl, dm, 1000, 100.0)
    assert ys[-1] == pytest.approx(0.7, abs=1e-6)


def test_act_matches_statespace_and_closed_loop_poles():
    """Two decoupled loops: act() reproduces the realization, and feedback() of the sampled
    plant with it has the poles of each loop's characteristic polynomial, computed here from
    the difference equations by hand (1st-order plant, PID with filter)."""
    dt = 0.01
    ctrl = PIDController(
        [1.0, 2.0], [3.0, 1.0], [0.05, 0.02], dt=dt, tf=[0.02, 0.01], action_scale=1e6
    )
    rng = np.random.default_rng(0)
    ys = np.vstack([np.zeros(2), rng.standard_normal((99, 2))])
    acts = np.array([ctrl.act(y) for y in ys]) * 1e6
    resp = control.forced_response(ctrl.as_statespace(), U=ys.T)
    np.testing.assert_allclose(acts, resp.outputs.T, rtol=1e-10, atol=1e-10)

    dm = _first_order(dt)
    kp, ki, kd, tf = 1.0, 3.0, 0.05, 0.02
    K = PIDController(kp, ki, kd, dt=dt, tf=tf).as_statespace()
    cl = control.feedback(control.ss(dm.Ad, dm.Bd, dm.C, dm.D, dt), K, sign=+1)
    ad, bd = dm.Ad[0, 0], dm.Bd[0, 0]
    a, b = tf / (tf + dt), kd / (tf + dt)
    # e -> u: C(z) = kp + ki dt / (z - 1) + b (z - 1) / (z - a); plant P(z) = bd / (z - ad);
    # closed loop (z - ad)(z - 1)(z - a) + bd N(z) = 0,
    # N(z) = kp (z - 1)(z - a) + ki dt (z - a) + b (z - 1)^2.
    zz = np.poly1d([1.0, 0.0])
    N = kp * (zz - 1) * (zz - a) + ki * dt * (zz - a) + b * (zz - 1) ** 2
    char = (zz - ad) * (zz - 1) * (zz - a) + bd * N
    expected = np.sort_complex(np.roots(char.coeffs))
    got = np.sort_complex(cl.poles())
    got = got[np.abs(got) > 1e-9]  # the e_prev state adds a pole at z = 0 (its mode is cancelled)
    np.testing.assert_allclose(got, expected, atol=1e-8)


def test_derivative_filter_matches_continuous_response():
    """Derivative part vs kd s / (tf s + 1) well below Nyquist: the backward difference has
    relative error ~ w dt / 2; at w <= 0.02 / dt we allow 2 %."""
    dt, kd, tf = 1e-3, 0.1, 5e-3
    ctrl = PIDController(0.0, 0.0, kd, dt=dt, tf=tf)
    K = ctrl.as_statespace()
    omega = np.logspace(0, np.log10(0.02 / dt), 20)
    disc = np.array([complex(np.squeeze(K(np.exp(1j * w * dt)))) for w in omega])
    cont = -kd * 1j * omega / (tf * 1j * omega + 1)  # u = kd D e, e = -y
    np.testing.assert_allclose(disc, cont, rtol=0.02)


def test_clamping_anti_windup_reduces_overshoot():
    """Large setpoint step through a tight actuator limit: with clamping the overshoot is at
    most 20 % of the one without (measured: 4.3 % vs 40.7 % of the step)."""
    dt = 0.01
    dm = _first_order(dt)
    runs = {}
    for aw in (True, False):
        ctrl = PIDController(2.0, 20.0, dt=dt, setpoint=1.0, action_scale=0.8, anti_windup=aw)
        ys = _run_pi(ctrl, dm, 600, 0.8)
        runs[aw] = ys.max() - 1.0
        assert ys[-1] == pytest.approx(1.0, abs=1e-3)
        assert ctrl.episode_info()["saturated_steps"] > 10
    assert runs[False] > 0.2
    assert runs[True] < 0.2 * runs[False]


def test_rate_feedback_adds_predicted_damping():
    """Mode w = 20 rad/s, zeta = 0.01, b c = 1: u = -g y' adds g / (2 w) to the damping ratio.
    With dt = 1 ms and tf = 2 ms the sampled loop's dominant pair has zeta within 5 % of
    0.01 + g / (2 w) = 0.26."""
    w, zeta, g, dt = 20.0, 0.01, 10.0, 1e-3
    model = LinearModel([[0.0, 1.0], [-(w**2), -2 * zeta * w]], [[0.0], [1.0]], [[1.0, 0.0]])
    dm = model.discretize(dt)
    ctrl = RateFeedbackController(g, dt=dt, action_scale=1e6)
    cl = control.feedback(control.ss(dm.Ad, dm.Bd, dm.C, dm.D, dt), ctrl.as_statespace(), sign=+1)
    z = cl.poles()
    s = np.log(z[np.abs(z) > 1e-9].astype(complex)) / dt
    pair = s[np.argmin(np.abs(np.abs(s) - w))]
    zeta_cl = -pair.real / abs(pair)
    assert zeta_cl == pytest.approx(zeta + g / (2 * w), rel=0.05)
    # act() equals the realization
    rng = np.random.default_rng(1)
    ys = np.vstack([np.zeros(1), rng.standard_normal((50, 1))])
    ctrl.reset()
    acts = np.array([ctrl.act(y) for y in ys]) * 1e6
    resp = control.forced_response(ctrl.as_statespace(), U=ys.T)
    np.testing.assert_allclose(acts[:, 0], resp.outputs, rtol=1e-10, atol=1e-10)


def test_rate_feedback_matrix_gain_and_clipping():
    ctrl = RateFeedbackController(
        np.array([[1.0, 0.5], [0.0, 2.0]]), dt=0.01, action_scale=1.0, observation_index=[3, 1]
    )
    ctrl.act(np.zeros(4))
    a = ctrl.act(np.array([0.0, 1.0, 0.0, 1.0]))
    assert np.all(a == -1.0) and ctrl.episode_info()["saturated_steps"] == 1


def test_errors():
    with pytest.raises(ParameterError, match="dt"):
        PIDController(1.0, dt=0.0)
    with pytest.raises(ParameterError, match="kp"):
        PIDController(-1.0, dt=0.1)
    with pytest.raises(ParameterError, match="action_scale"):
        PIDController(1.0, dt=0.1, action_scale=0.0)
    with pytest.raises(ShapeError):
        PIDController([1.0, 1.0], dt=0.1).act(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        RateFeedbackController(1.0, dt=0.1).act(np.array([np.nan]))
