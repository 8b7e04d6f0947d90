"""Tests of multivariable ARX RLS and the ARX <-> state-space conversions."""

import numpy as np
import pytest

from vibrogym.errors import ParameterError
from vibrogym.identification.rls import (
    ARXModel,
    MultivariableRLS,
    arx_to_state_space,
    state_space_to_arx,
)
from vibrogym.plants import inverted_l as plant

DT = 0.005


def _plant(tip_mass=0.010):
    return plant.linear_model(plant.InvertedLParams(tip_mass=tip_mass), 2).discretize(DT)


def _markov(Ad, Bd, C, k):
    return np.stack([C @ np.linalg.matrix_power(Ad, i) @ Bd for i in range(k)])


def test_true_arx_and_canonical_form_reproduce_the_plant():
    """The exact ARX of the 2-mode plant (order 2, 2 outputs = 4 states) realised in block
    observable canonical form has the plant's Markov parameters C Ad^i Bd (an independent
    input-output invariant), to 1e-9 relative."""
    dm = _plant()
    arx = state_space_to_arx(dm.Ad, dm.Bd, dm.C, 2)
    Ad, Bd, C, Ke = arx_to_state_space(arx)
    ref = _markov(dm.Ad, dm.Bd, dm.C, 12)
    np.testing.assert_allclose(_markov(Ad, Bd, C, 12), ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(Ad)), np.sort_complex(np.linalg.eigvals(dm.Ad)), atol=1e-9
    )
    # innovations form of the ARX predictor: Ad - Ke C is nilpotent (deadbeat)
    assert np.abs(np.linalg.matrix_power(Ad - Ke @ C, 2)).max() < 1e-12


def test_rls_converges_to_the_true_arx_of_the_noise_free_plant():
    dm = _plant()
    true = state_space_to_arx(dm.Ad, dm.Bd, dm.C, 2)
    rls = MultivariableRLS(2, 2, 2, forgetting=1.0, p0=1e4)
    rng = np.random.default_rng(0)
    x, u_prev = np.zeros(4), np.zeros(2)
    for _ in range(600):
        rls.update(dm.C @ x, u_prev)
        u = 50.0 * rng.standard_normal(2)  # V, persistently exciting
        x = dm.Ad @ x + dm.Bd @ u
        u_prev = u
    est = rls.model
    np.testing.assert_allclose(est.A, true.A, atol=1e-6)
    np.testing.assert_allclose(est.B, true.B, atol=1e-6 * np.abs(true.B).max())
    assert rls.updates == 600 - 2


def test_dead_zone_freezes_adaptation_on_pure_noise():
    """Eq. 24: with omega^2 <= delta^2 nothing adapts (estimate and covariance unchanged)."""
    sigma = 0.02
    initial = ARXModel(np.zeros((2, 2, 2)), np.zeros((2, 2, 2)))
    rls = MultivariableRLS(2, 2, 2, forgetting=0.95, dead_zone=3 * sigma, initial=initial)
    theta0, P0 = rls.theta.copy(), rls.P.copy()
    rng = np.random.default_rng(2)
    for _ in range(2000):
        assert not rls.update(sigma * rng.standard_normal(2), np.zeros(2))
    assert rls.updates == 0 and rls.frozen == 2000 - 2
    np.testing.assert_array_equal(rls.theta, theta0)
    np.testing.assert_array_equal(rls.P, P0)
    # ... and the same data with no dead zone does adapt (and forgetting winds P up)
    free = MultivariableRLS(2, 2, 2, forgetting=0.95, dead_zone=0.0, initial=initial)
    for _ in range(200):
        free.update(sigma * rng.standard_normal(2), np.zeros(2))
    assert free.updates == 198 and not np.allclose(free.theta, theta0)


def test_errors_name_the_parameter():
    with pytest.raises(ParameterError, match="forgetting"):
        MultivariableRLS(2, 2, 2, forgetting=1.5)
    dm = _plant()
    with pytest.raises(ParameterError, match="order"):
        state_space_to_arx(dm.Ad, dm.Bd, dm.C, 3)
