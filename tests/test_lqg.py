"""Tests of the discrete LQG library (vibrogym.baselines.lqg)."""

import control
import numpy as np
import pytest

from vibrogym.baselines.lqg import (
    LQGController,
    ObserverController,
    discrete_lqr,
    kalman_gains,
    output_weights,
)
from vibrogym.errors import ParameterError, ShapeError
from vibrogym.plants.linear import LinearModel


def _random_plant(rng, n=4, m=2, p=2, q=2, dt=0.01):
    """A stable-ish random continuous model, ZOH-discretized (exact, via LinearModel)."""
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    A += np.diag([2.0] + [0.0] * (n - 1))  # one unstable pole
    model = LinearModel(
        A,
        rng.standard_normal((n, m)),
        rng.standard_normal((p, n)),
        D=0.1 * rng.standard_normal((p, m)),
        E=rng.standard_normal((n, q)),
        F=0.1 * rng.standard_normal((p, q)),
    )
    return model.discretize(dt)


def test_scalar_riccati_closed_forms():
    """Scalar DARE: b^2 s^2 + (r(1-a^2) - q b^2) s - q r = 0 (positive root), K = a b s/(r + b^2 s);
    the Kalman prior variance solves the dual equation with (a, c, w, v)."""
    a, b, q, r = 1.2, 0.5, 2.0, 0.3
    K, S, _ = discrete_lqr([[a]], [[b]], [[q]], [[r]])
    beta = r * (1 - a**2) - q * b**2
    s = (-beta + np.sqrt(beta**2 + 4 * b**2 * q * r)) / (2 * b**2)
    assert S[0, 0] == pytest.approx(s, rel=1e-10)
    assert K[0, 0] == pytest.approx(a * b * s / (r + b**2 * s), rel=1e-10)

    c, w, v = 0.7, 0.4, 0.05
    kg = kalman_gains([[a]], [[c]], [[1.0]], [[w]], [[v]])
    beta = v * (1 - a**2) - w * c**2
    p = (-beta + np.sqrt(beta**2 + 4 * c**2 * w * v)) / (2 * c**2)
    assert kg.P[0, 0] == pytest.approx(p, rel=1e-10)
    assert kg.Mx[0, 0] == pytest.approx(p * c / (c**2 * p + v), rel=1e-10)
    assert kg.Kp[0, 0] == pytest.approx(a * p * c / (c**2 * p + v), rel=1e-10)
    assert kg.Pf[0, 0] == pytest.approx(p - p**2 * c**2 / (c**2 * p + v), rel=1e-10)


def test_output_weights_reproduce_cost():
    rng = np.random.default_rng(0)
    C, D = rng.standard_normal((2, 3)), rng.standard_normal((2, 1))
    Q, R = np.diag([2.0, 3.0]), np.array([[0.5]])
    Qx, Ru, N = output_weights(C, D, Q, R)
    x, u = rng.standard_normal(3), rng.standard_normal(1)
    z = C @ x + D @ u
    assert x @ Qx @ x + 2 * x @ N @ u + u @ Ru @ u == pytest.approx(z @ Q @ z + u @ R @ u)


@pytest.mark.parametrize("integral", [False, True])
def test_closed_loop_eigenvalues_match_python_control_interconnection(integral):
    """Separation principle with feedthrough D and correlated noise (H != 0): the poles of
    control.feedback(plant, controller) equal eig(A - B K) and eig(A - Kp C)."""
    rng = np.random.default_rng(3)
    dm = _random_plant(rng)
    kw = dict(integral_rows=[0], Qi=[[10.0]]) if integral else {}
    ctrl = LQGController.from_model(
        dm, Q=np.eye(2), R=0.1 * np.eye(2), W=np.eye(2), V=0.01 * np.eye(2), **kw
    )
    assert np.any(ctrl.kalman.Mw)  # the cross covariance is active
    plant = control.ss(dm.Ad, dm.Bd, dm.C, dm.D, dm.dt)
    cl = control.feedback(plant, ctrl.as_statespace(), sign=+1)
    got = np.sort_complex(cl.poles())
    n = dm.Ad.shape[0]
    if integral:
        Aa = np.block([[dm.Ad, np.zeros((n, 1))], [dm.dt * dm.C[:1], np.eye(1)]])
        Ba = np.vstack([dm.Bd, dm.dt * dm.D[:1]])
        state_fb = np.linalg.eigvals(Aa - Ba @ np.hstack([ctrl.K, ctrl.Ki]))
    else:
        state_fb = np.linalg.eigvals(dm.Ad - dm.Bd @ ctrl.K)
    expected = np.sort_complex(
        np.concatenate([state_fb, np.linalg.eigvals(dm.Ad - ctrl.kalman.Kp @ dm.C)])
    )
    np.testing.assert_allclose(got, expected, atol=1e-8)
    assert np.all(np.abs(got) < 1.0)


def test_act_matches_statespace_realization_when_unsaturated():
    rng = np.random.default_rng(5)
    dm = _random_plant(rng)
    ctrl = LQGController.from_model(
        dm, np.eye(2), np.eye(2), np.eye(2), 0.01 * np.eye(2), integral_rows=[1], action_scale=1e6
    )
    ys = rng.standard_normal((50, 2))
    u_act = np.array([ctrl.act(y) * 1e6 for y in ys])
    Ac, Bc, Cc, Dc = ctrl.realization()
    xc = np.zeros(Ac.shape[0])
    u_ss = []
    for y in ys:
        u_ss.append(Cc @ xc + Dc @ y)
        xc = Ac @ xc + Bc @ y
    np.testing.assert_allclose(u_act, np.array(u_ss), rtol=1e-9, atol=1e-9)
    assert ctrl.episode_info()["saturated_steps"] == 0


def test_simulated_cost_matches_riccati_prediction():
    """Noise-driven plant (H = 0, D != 0): the time-average of z'Qz + u'Ru under the controller's
    act() matches tr(S GWG') + tr(Lambda K Pf K') within 4 batch-means standard errors
    (and 10 %). 40 000 steps in 40 batches, seeded."""
    rng = np.random.default_rng(11)
    dm = _random_plant(rng, n=3, m=1, p=1, q=1, dt=0.05)
    W, V = np.array([[1.0]]), np.array([[0.02]])
    Q, R = np.array([[1.0]]), np.array([[0.1]])
    ctrl = LQGController(dm.Ad, dm.Bd, dm.C, dm.D, Q, R, W, V, G=dm.Ed, action_scale=1e6)
    J_pred = ctrl.predicted_cost()
    steps, burn = 40_000, 500
    x = np.zeros(3)
    w = rng.standard_normal((steps, 1))
    v = np.sqrt(V[0, 0]) * rng.standard_normal((steps, 1))
    cost = np.empty(steps)
    for k in range(steps):
        u = ctrl_act_with_feedthrough(ctrl, dm, x, v[k])
        z = dm.C @ x + dm.D @ u
        cost[k] = z @ Q @ z + u @ R @ u
        x = dm.Ad @ x + dm.Bd @ u + dm.Ed @ w[k]
    c = cost[burn:]
    batches = c[: len(c) // 40 * 40].reshape(40, -1).mean(axis=1)
    se = batches.std(ddof=1) / np.sqrt(40)
    assert abs(c.mean() - J_pred) < 4 * se
    assert abs(c.mean() - J_pred) < 0.1 * J_pred


def ctrl_act_with_feedthrough(ctrl, dm, x, v):
    """Plant output with feedthrough D u[k] where u[k] depends on y[k]: the fixed point is
    y = Cx + v + D u(y); with the controller's (unsaturated, linear) Dc it is solved exactly."""
    Ac, Bc, Cc, Dc = ctrl.realization()
    xi = np.concatenate([ctrl._xbar, ctrl._q])
    p = dm.C.shape[0]
    # y = Cx + v + D (Cc xi + Dc y)  ->  (I - D Dc) y = Cx + v + D Cc xi
    y = np.linalg.solve(np.eye(p) - dm.D @ Dc, dm.C @ x + v + dm.D @ Cc @ xi)
    return ctrl.act(y) * ctrl.scale


def test_estimator_uses_clipped_command():
    """Strongly saturating start: the estimate equals a Kalman filter run on the *applied*
    (clipped) command at every step (an estimator fed the unclipped command deviates while
    saturated), and the noise-free estimation error decays to zero."""
    dm = LinearModel([[0.0, 1.0], [-4.0, -0.4]], [[0.0], [1.0]], [[1.0, 0.0]]).discretize(0.02)
    ctrl = LQGController(
        dm.Ad, dm.Bd, dm.C, None, [[100.0]], [[1e-4]], 100 * np.eye(2), [[1e-4]], action_scale=0.5
    )
    Mx = ctrl.kalman.Mx
    x, xbar_ref = np.array([1.0, 0.0]), np.zeros(2)
    saturated, worst = 0, 0.0
    for _ in range(1500):
        y = dm.C @ x
        a = ctrl.act(y)
        assert np.all(np.abs(a) <= 1.0)
        saturated += abs(a[0]) == 1.0
        xhat_ref = xbar_ref + Mx @ (y - dm.C @ xbar_ref)
        worst = max(worst, np.abs(ctrl.episode_info()["x_hat"] - xhat_ref).max())
        xbar_ref = dm.Ad @ xhat_ref + dm.Bd @ (a * 0.5)
        err = np.linalg.norm(ctrl.episode_info()["x_hat"] - x)  # x_hat[k|k] against x[k]
        x = dm.Ad @ x + dm.Bd @ (a * 0.5)
    assert saturated > 100
    assert worst < 1e-12
    assert err < 1e-6
    assert ctrl.episode_info()["saturated_steps"] == saturated


def test_errors_name_the_culprit():
    dm = LinearModel([[0.0]], [[1.0]], [[1.0]]).discretize(0.1)
    with pytest.raises(ParameterError, match="positive definite"):
        LQGController(dm.Ad, dm.Bd, dm.C, None, [[1.0]], [[0.0]], [[1.0]], [[1.0]])
    with pytest.raises(ParameterError, match="measurement noise"):
        LQGController(dm.Ad, dm.Bd, dm.C, None, [[1.0]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(ParameterError, match="action_scale"):
        LQGController(dm.Ad, dm.Bd, dm.C, None, [[1.0]], [[1.0]], [[1.0]], [[1.0]], action_scale=0)
    with pytest.raises(ParameterError, match="dt"):
        LQGController(
            dm.Ad, dm.Bd, dm.C, None, [[1.0]], [[1.0]], [[1.0]], [[1.0]], integral_rows=[0]
        )
    ctrl = LQGController(dm.Ad, dm.Bd, dm.C, None, [[1.0]], [[1.0]], [[1.0]], [[1.0]])
    with pytest.raises(ShapeError, match="observation"):
        ctrl.act(np.zeros(2))
    with pytest.raises(ValueError, match="NaN"):
        ctrl.act(np.array([np.nan]))


def test_reset_restores_initial_behaviour():
    dm = LinearModel([[0.0, 1.0], [-1.0, -0.1]], [[0.0], [1.0]], [[1.0, 0.0]]).discretize(0.05)
    ctrl = ObserverController(dm.Ad, dm.Bd, dm.C, None, [[1.0, 0.5]], [[0.5], [0.2]])
    first = [ctrl.act(np.array([0.3])).copy() for _ in range(3)]
    ctrl.reset(seed=1)
    again = [ctrl.act(np.array([0.3])).copy() for _ in range(3)]
    np.testing.assert_array_equal(first, again)
