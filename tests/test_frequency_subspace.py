"""Frequency-domain subspace identification (McKelvey, Akcay & Ljung 1996, Algorithm 1).

For noise-free data of a finite-order system the algorithm is exact (their Theorem 3): the
identified model reproduces the data and the true eigenvalues to round-off. The
continuous-time conversions are checked against scipy.signal.cont2discrete.
"""

import numpy as np
import pytest
from scipy.signal import cont2discrete

from vibrogym.errors import ParameterError, ShapeError
from vibrogym.identification.frequency_subspace import (
    frequency_subspace,
    inverse_tustin,
    inverse_zoh,
)


def _random_system(rng, n=4, p=2, m=2):
    """A stable real discrete-time system with poles of modulus 0.5-0.95."""
    r = rng.uniform(0.5, 0.95, n // 2)
    th = rng.uniform(0.2, 2.8, n // 2)
    A = np.zeros((n, n))
    for k, (rk, tk) in enumerate(zip(r, th)):
        A[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = rk * np.array(
            [[np.cos(tk), -np.sin(tk)], [np.sin(tk), np.cos(tk)]]
        )
    T = rng.standard_normal((n, n))
    return (
        T @ A @ np.linalg.inv(T),
        rng.standard_normal((n, m)),
        rng.standard_normal((p, n)),
        rng.standard_normal((p, m)),
    )


def _frf(A, B, C, D, z):
    n = A.shape[0]
    return np.stack([C @ np.linalg.solve(zk * np.eye(n) - A, B) + D for zk in z])


def test_exact_for_noise_free_mimo_data():
    rng = np.random.default_rng(1)
    A, B, C, D = _random_system(rng)
    M = 40
    z = np.exp(1j * np.pi * np.arange(M + 1) / M)
    G = _frf(A, B, C, D, z)
    Ah, Bh, Ch, Dh, sv = frequency_subspace(G, 4, return_singular_values=True)
    assert sv[4] < 1e-10 * sv[0]  # the order is visible in the singular values
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(Ah)), np.sort_complex(np.linalg.eigvals(A)), atol=1e-10
    )
    np.testing.assert_allclose(_frf(Ah, Bh, Ch, Dh, z), G, atol=1e-10)
    zt = np.exp(1j * np.array([0.123, 1.7]))  # off the sampled grid
    np.testing.assert_allclose(_frf(Ah, Bh, Ch, Dh, zt), _frf(A, B, C, D, zt), atol=1e-10)


def test_noisy_data_gives_close_model():
    rng = np.random.default_rng(2)
    A, B, C, D = _random_system(rng, n=2, p=1, m=1)
    M = 200
    z = np.exp(1j * np.pi * np.arange(M + 1) / M)
    G = _frf(A, B, C, D, z)
    noisy = G + 1e-3 * (rng.standard_normal(G.shape) + 1j * rng.standard_normal(G.shape))
    Ah = frequency_subspace(noisy, 2)[0]
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(Ah)), np.sort_complex(np.linalg.eigvals(A)), atol=5e-3
    )


def test_inverse_zoh_round_trip():
    rng = np.random.default_rng(3)
    Ac = np.array([[0.0, 1.0], [-400.0, -2.0]])
    Bc = rng.standard_normal((2, 2))
    dt = 0.01
    Ad, Bd = cont2discrete((Ac, Bc, np.eye(2), np.zeros((2, 2))), dt, method="zoh")[:2]
    A2, B2 = inverse_zoh(Ad, Bd, dt)
    np.testing.assert_allclose(A2, Ac, atol=1e-9)
    np.testing.assert_allclose(B2, Bc, atol=1e-9)


def test_inverse_tustin_maps_frequency_exactly():
    rng = np.random.default_rng(4)
    A, B, C, D = _random_system(rng)
    dt = 0.02
    Ac, Bc, Cc, Dc = inverse_tustin(A, B, C, D, dt)
    w = np.array([0.3, 1.0, 2.5])  # rad/sample
    wc = 2 / dt * np.tan(w / 2)
    Hc = np.stack([Cc @ np.linalg.solve(1j * x * np.eye(4) - Ac, Bc) + Dc for x in wc])
    np.testing.assert_allclose(Hc, _frf(A, B, C, D, np.exp(1j * w)), atol=1e-10)
    # and scipy's bilinear discretization of the result gives A back
    Ad = cont2discrete((Ac, Bc, Cc, Dc), dt, method="bilinear")[0]
    np.testing.assert_allclose(Ad, A, atol=1e-10)


def test_errors():
    G = np.ones((11, 1, 1), dtype=complex)
    with pytest.raises(ParameterError, match="order"):
        frequency_subspace(G, 0)
    with pytest.raises(ParameterError, match="block_rows"):
        frequency_subspace(G, 5, block_rows=3)
    with pytest.raises(ShapeError):
        frequency_subspace(np.ones((3, 3, 3, 3)), 1)
    with pytest.raises(ParameterError, match="negative real axis"):
        inverse_zoh(np.array([[-0.5]]), np.array([[1.0]]), 0.1)
