"""Tests of the multi-input pole-placement parameterization (vibrogym.baselines.pole_placement)."""

import control
import numpy as np
import pytest

from vibrogym.baselines.pole_placement import (
    PolePlacementController,
    ackermann_gain,
    gamma_matrix,
    hankel_matrix,
    lq_cost,
    observer_gain,
    optimal_pole_placement,
    parameterized_gain,
    pole_polynomial,
    real_jordan_matrix,
    reference_gain,
)
from vibrogym.errors import ParameterError
from vibrogym.plants.linear import LinearModel

POLES_C = np.array([-1.0, -2.0, -3 + 1j, -3 - 1j, -0.5, -4.0])
POLES_D = np.array([0.5, 0.2, 0.6 + 0.3j, 0.6 - 0.3j, -0.1, 0.8])


def _sorted_eig(X):
    return np.sort_complex(np.linalg.eigvals(X))


def test_hankel_matrix_layout():
    # p(s) = s^3 + p1 s^2 + p2 s + p3: Pi = [[p2, p1, 1], [p1, 1, 0], [1, 0, 0]]
    Pi = hankel_matrix([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(Pi, [[3.0, 2.0, 1.0], [2.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def test_gamma_shift_relation():
    """Thesis eq. 5.4: [K_p^T (x) I_m] Gamma = Gamma M, with K_p the companion matrix of p."""
    rng = np.random.default_rng(0)
    n, m = 4, 2
    poles = POLES_C[:4]
    coeffs = pole_polynomial(poles)
    M = real_jordan_matrix(poles)
    Gamma = gamma_matrix(rng.standard_normal((m, n)), M, coeffs)
    Kp = np.zeros((n, n))  # companion, det(sI - Kp) = p(s): super-diagonal ones, last row -a_k
    Kp[:-1, 1:] = np.eye(n - 1)
    Kp[-1, :] = -coeffs[::-1][:-1]
    np.testing.assert_allclose(_sorted_eig(Kp), np.sort_complex(poles), atol=1e-9)
    np.testing.assert_allclose(np.kron(Kp.T, np.eye(m)) @ Gamma, Gamma @ M, atol=1e-9)


@pytest.mark.parametrize("m", [1, 2, 3, 5])
@pytest.mark.parametrize("discrete", [False, True])
def test_closed_loop_poles_equal_requested(m, discrete):
    rng = np.random.default_rng(10 + m)
    n = 6
    poles = POLES_D if discrete else POLES_C
    for _ in range(3):
        A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
        L = parameterized_gain(A, B, poles, rng.standard_normal((m, n)))
        np.testing.assert_allclose(_sorted_eig(A - B @ L), np.sort_complex(poles), atol=1e-6)


def test_repeated_poles_with_jordan_m():
    rng = np.random.default_rng(4)
    A, B = rng.standard_normal((5, 5)), rng.standard_normal((5, 2))
    poles = [-1.0, -1.0, -1.0, -2 + 1j, -2 - 1j]
    L = parameterized_gain(A, B, poles, rng.standard_normal((2, 5)))
    # a triple pole is sensitive (error ~ eps^(1/3)); compare the characteristic polynomial
    np.testing.assert_allclose(np.real(np.poly(A - B @ L)), pole_polynomial(poles), atol=1e-7)


def test_single_input_equals_ackermann_and_control_acker():
    rng = np.random.default_rng(1)
    A, b = rng.standard_normal((6, 6)), rng.standard_normal((6, 1))
    L = parameterized_gain(A, b, POLES_C, rng.standard_normal((1, 6)))
    np.testing.assert_allclose(L, ackermann_gain(A, b, POLES_C), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(
        L, np.asarray(control.acker(A, b, POLES_C)).reshape(1, -1), rtol=1e-8, atol=1e-10
    )


@pytest.mark.parametrize("m", [2, 3])
def test_coprime_case_reproduces_any_gain(m):
    """Completeness (thesis 5.1): a gain with the requested poles, here control.place's,
    is reproduced by M = A - B L, G0 = L."""
    rng = np.random.default_rng(20 + m)
    A, B = rng.standard_normal((6, 6)), rng.standard_normal((6, m))
    Lref = reference_gain(A, B, POLES_C)
    np.testing.assert_allclose(_sorted_eig(A - B @ Lref), np.sort_complex(POLES_C), atol=1e-8)
    L = parameterized_gain(A, B, POLES_C, Lref, A - B @ Lref)
    np.testing.assert_allclose(L, Lref, rtol=1e-7, atol=1e-8)


def test_observer_gain_by_duality():
    rng = np.random.default_rng(2)
    A, C = rng.standard_normal((5, 5)), rng.standard_normal((2, 5))
    poles = POLES_D[:5]
    for method in ("parameterized", "place"):
        K = observer_gain(A, C, poles, method=method)
        np.testing.assert_allclose(_sorted_eig(A - K @ C), np.sort_complex(poles), atol=1e-7)
    K1 = observer_gain(A, C[:1], poles, method="ackermann")
    np.testing.assert_allclose(_sorted_eig(A - K1 @ C[:1]), np.sort_complex(poles), atol=1e-7)


def test_errors_for_singular_cases():
    rng = np.random.default_rng(3)
    A, B = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
    poles = POLES_C[:4]
    with pytest.raises(ParameterError, match="unobservable"):
        parameterized_gain(A, B, poles, np.zeros((2, 4)))
    with pytest.raises(ParameterError, match=r"Ctrb\*Gamma is singular"):
        B_bad = np.zeros((4, 2))
        B_bad[0, 0] = 1.0  # (A, B_bad) uncontrollable
        parameterized_gain(np.diag([1.0, 2.0, 3.0, 4.0]), B_bad, poles, rng.standard_normal((2, 4)))
    with pytest.raises(ParameterError, match="det"):
        parameterized_gain(A, B, poles, rng.standard_normal((2, 4)), M=np.eye(4))
    with pytest.raises(ParameterError, match="conjugate"):
        parameterized_gain(A, B, [-1, -2, -3 + 1j, -4], rng.standard_normal((2, 4)))


def test_lq_cost_equals_riccati_value_at_the_lq_optimum():
    """Independent check of lq_cost: for the LQR gain, tr(P X0) equals tr(S X0) with S the CARE
    solution (python-control lqr)."""
    rng = np.random.default_rng(6)
    A, B = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
    Q, R = np.eye(4), 0.5 * np.eye(2)
    K, S, _ = control.lqr(A, B, Q, R)
    assert lq_cost(A, B, K, Q, R) == pytest.approx(np.trace(S), rel=1e-8)
    Ad, Bd = LinearModel(A - 3 * np.eye(4), B, np.eye(4)).discretize(0.1).Ad, B * 0.1
    Kd, Sd, _ = control.dlqr(Ad, Bd, Q, R)
    assert lq_cost(Ad, Bd, Kd, Q, R, discrete=True) == pytest.approx(np.trace(Sd), rel=1e-8)


@pytest.mark.parametrize("discrete", [False, True])
def test_optimised_g0_lowers_lq_cost_and_keeps_poles(discrete):
    """The thesis's case-study recipe: poles fixed, LQ cost minimised over G0. Bounded below
    by the unconstrained LQ optimum tr(S X0)."""
    rng = np.random.default_rng(7)
    n, m = 4, 2
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    if discrete:
        A = 0.9 * A / np.max(np.abs(np.linalg.eigvals(A))) + 0.3 * np.eye(n)
    poles = POLES_D[:4] if discrete else POLES_C[:4]
    Q, R = np.eye(n), np.eye(m)
    res = optimal_pole_placement(A, B, poles, Q, R, discrete=discrete)
    assert res.cost < 0.9 * res.initial_cost
    np.testing.assert_allclose(_sorted_eig(A - B @ res.L), np.sort_complex(poles), atol=1e-6)
    S = (control.dlqr if discrete else control.lqr)(A, B, Q, R)[1]
    assert res.cost >= np.trace(S) * (1 - 1e-9)


def test_pole_placement_controller_closed_loop():
    """Discrete observer-based controller: the closed loop with the plant (python-control
    feedback of the controller's StateSpace) has the state-feedback and observer poles."""
    model = LinearModel(
        [[0, 1, 0, 0], [-4, -0.1, 2, 0], [0, 0, 0, 1], [2, 0, -9, -0.2]],
        [[0, 0], [1, 0], [0, 0], [0, 1]],
        [[1, 0, 0, 0], [0, 0, 1, 0]],
    )
    dm = model.discretize(0.05)
    poles = np.array([0.8, 0.85, 0.7 + 0.2j, 0.7 - 0.2j])
    obs_poles = np.array([0.3, 0.35, 0.4 + 0.1j, 0.4 - 0.1j])
    for method in ("parameterized", "optimal", "place"):
        ctrl = PolePlacementController(dm.Ad, dm.Bd, dm.C, None, poles, obs_poles, method=method)
        plant = control.ss(dm.Ad, dm.Bd, dm.C, dm.D, dm.dt)
        cl = control.feedback(plant, ctrl.as_statespace(), sign=+1)
        expected = np.sort_complex(np.concatenate([poles, obs_poles]))
        np.testing.assert_allclose(np.sort_complex(cl.poles()), expected, atol=1e-6)
    a = ctrl.act(np.array([0.1, -0.2]))
    assert a.shape == (2,) and np.all(np.abs(a) <= 1)
