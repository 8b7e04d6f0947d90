"""Plant core: exact ZOH discretization, frequency response, modal quantities."""

import control
import numpy as np
import pytest
import scipy.signal

from vibrogym.errors import ShapeError
from vibrogym.plants.linear import LinearModel, modal_model


def _oscillator(wn=10.0, zeta=0.05):
    return modal_model([wn], zeta, [[1.0]], [[1.0]], disturbance_shapes=[[2.0]])


def test_zoh_matches_scipy_cont2discrete_including_disturbance():
    m = _oscillator()
    d = m.discretize(0.01)
    ref = scipy.signal.cont2discrete(
        (m.A, np.hstack([m.B, m.E]), m.C, np.zeros((1, 2))), 0.01, "zoh"
    )
    np.testing.assert_allclose(d.Ad, ref[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.hstack([d.Bd, d.Ed]), ref[1], rtol=1e-12, atol=1e-14)


def test_frequency_response_matches_python_control():
    rng = np.random.default_rng(1)
    A = rng.standard_normal((5, 5)) - 3 * np.eye(5)
    m = LinearModel(
        A, rng.standard_normal((5, 2)), rng.standard_normal((3, 5)), D=rng.standard_normal((3, 2))
    )
    w = np.logspace(-1, 2, 7)
    H = m.frequency_response(w)
    ref = control.frequency_response(m.to_control(inputs="u"), w)
    np.testing.assert_allclose(H, np.moveaxis(ref.complex, -1, 0), rtol=1e-10)


def test_natural_frequencies_and_damping():
    wn, zeta = _oscillator(12.0, 0.03).natural_frequencies()
    np.testing.assert_allclose(wn, [12.0], rtol=1e-12)
    np.testing.assert_allclose(zeta, [0.03], rtol=1e-10)


def test_shape_errors_name_the_matrix():
    with pytest.raises(ShapeError, match="C has shape"):
        LinearModel(np.eye(2), np.ones((2, 1)), np.ones((1, 3)))
    with pytest.raises(ValueError, match="dt"):
        _oscillator().discretize(-1.0)
