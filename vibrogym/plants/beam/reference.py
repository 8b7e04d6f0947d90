"""Exact frequency response of the three-segment viscoelastic beam (the "true system").

Thesis ch. 5.3 (eqs. 5.13-5.17), digest section 1. Each segment ``j`` of the beam
(``[0, x1]``, ``[x1, x2]`` with both patches, ``[x2, L]``) obeys the frequency-domain
Euler-Bernoulli equation with the GSLS complex modulus,

.. math:: E I_j(i\\omega)\\, w'''' - \\rho A_j \\omega^2 w = 0 ,

whose general solution has four coefficients. The twelve coefficients solve, at each
frequency, the 12 x 12 linear system of

* clamp: ``w(0) = w'(0) = 0``;
* compatibility at ``x1`` and ``x2``: continuity of ``w``, ``w'``, the bending moment
  ``M = EI w'' - Theta u`` (the patch moment acts only on the middle segment, so the voltage
  enters as jumps ``-Theta u`` at ``x1`` and ``+Theta u`` at ``x2``) and the shear force
  ``V = EI w'''``;
* free end: ``M(L) = 0`` and ``EI w'''(L) = -d`` (``d`` > 0 pushes the tip towards ``+w``).

Numerics (why hand-written): no library solves this boundary-value problem in closed form.
The naive basis ``cos, sin, cosh, sinh (k x)`` on the whole beam overflows and loses all
accuracy above about 1e3 rad/s (``e^{kL}`` reaches 1e20 at 1e4 rad/s). Here each segment has
its own local coordinate and basis:

* short segments (``|k| l <= 2``): Krylov functions ``K_n(x) = x^n sum_m (k x)^{4m} /
  (4m + n)!`` by their power series, exact down to ``omega = 0`` (where they are ``1, x, x^2/2,
  x^3/6``);
* long segments: the four exponentials ``exp(lambda (x - a))``, ``lambda in {k, -k, ik, -ik}``,
  each anchored at the segment end ``a`` where it is largest, so every basis function has
  modulus <= 1 on its segment.

The system is then equilibrated (column, then row scaling to unit max-norm) and solved for
both right-hand sides at all frequencies at once (``numpy.linalg.solve`` on a stack). The
scaled condition number stays below about 1e4 from 0 to 1e4 rad/s (asserted in the tests).

Outputs: strain on top of the upper patch at ``xs``, ``eps = -(h(xs)/2) w''(xs)`` (thesis
below eq. 5.16), the deflection ``w(xs)`` and the tip deflection ``w(L)``.
"""

from __future__ import annotations

from math import factorial

import numpy as np

from vibrogym.errors import ParameterError
from vibrogym.plants.beam.params import DEFAULT_PARAMS, BeamParams

#: Output order of :func:`reference_frequency_response` (and of the simulation model).
OUTPUT_NAMES = ("strain", "deflection_sensor", "deflection_tip")
INPUT_NAMES = ("voltage", "tip_force")

_KRYLOV_LIMIT = 2.0  # |k| l below which the series basis is used
_SERIES_TERMS = 14  # (k l)^{4m} / (4m)! < 1e-30 for m >= 14 and |k l| <= 2
_COEF = np.array([[1.0 / factorial(4 * m + n) for m in range(_SERIES_TERMS)] for n in range(4)])


def _krylov(k4: np.ndarray, xi: float, n_deriv: int) -> np.ndarray:
    """Derivative ``n_deriv`` of the Krylov functions K_0..K_3 at ``xi``: shape (k, 4)."""
    # K_n(x) = x^n S_n(k^4 x^4), K_n' = K_{n-1} (n >= 1), K_0' = k^4 K_3.
    z4 = k4 * xi**4
    powers = np.ones((z4.size, _SERIES_TERMS), dtype=complex)
    powers[:, 1:] = z4[:, None]
    powers = np.cumprod(powers, axis=1)  # (k, m): z4**m
    base = (powers @ _COEF.T) * xi ** np.arange(4)  # K_n(xi), (k, 4)
    out = np.empty_like(base)
    for n in range(4):
        j = n - n_deriv
        out[:, n] = base[:, j] if j >= 0 else k4 * base[:, j + 4]
    return out


def _exponential(k: np.ndarray, length: float, xi: float, n_deriv: int) -> np.ndarray:
    """Derivative ``n_deriv`` of the anchored exponentials at ``xi``: shape (k, 4)."""
    lam = k[:, None] * np.array([1.0, -1.0, 1j, -1j])  # (k, 4)
    anchor = np.where(lam.real > 0, length, 0.0)
    return lam**n_deriv * np.exp(lam * (xi - anchor))


def _segment_rows(k4, k, long, length, xi, n_deriv):
    """Basis derivative at ``xi`` of one segment, Krylov or exponential per frequency."""
    out = np.empty((k4.size, 4), dtype=complex)
    short = ~long
    if short.any():
        out[short] = _krylov(k4[short], xi, n_deriv)
    if long.any():
        out[long] = _exponential(k[long], length, xi, n_deriv)
    return out


def _assemble(omega: np.ndarray, p: BeamParams):
    """Equilibrated system ``(A, rhs, col_scale, basis)`` at every frequency."""
    nk = omega.size
    lengths = np.diff(p.breakpoints)
    EI = p.bending_stiffness(omega)  # (k, 3)
    rhoA = p.mass_per_length()
    k4 = rhoA[None, :] * omega[:, None] ** 2 / EI  # (k, 3)
    k = k4**0.25
    long = np.abs(k) * lengths[None, :] > _KRYLOV_LIMIT

    def phi(j, xi, n):
        return _segment_rows(k4[:, j], k[:, j], long[:, j], lengths[j], xi, n)

    A = np.zeros((nk, 12, 12), dtype=complex)
    rhs = np.zeros((nk, 12, 2), dtype=complex)
    A[:, 0, 0:4] = phi(0, 0.0, 0)
    A[:, 1, 0:4] = phi(0, 0.0, 1)
    theta = p.actuator_moment
    for joint, (left, right) in enumerate(((0, 1), (1, 2))):
        r0 = 2 + 4 * joint
        for n in range(4):
            scale_l = EI[:, left, None] if n >= 2 else 1.0
            scale_r = EI[:, right, None] if n >= 2 else 1.0
            A[:, r0 + n, 4 * left : 4 * left + 4] = scale_l * phi(left, lengths[left], n)
            A[:, r0 + n, 4 * right : 4 * right + 4] = -scale_r * phi(right, 0.0, n)
        rhs[:, r0 + 2, 0] = -theta if joint == 0 else theta
    A[:, 10, 8:12] = EI[:, 2, None] * phi(2, lengths[2], 2)
    A[:, 11, 8:12] = EI[:, 2, None] * phi(2, lengths[2], 3)
    rhs[:, 11, 1] = -1.0
    col = 1.0 / np.max(np.abs(A), axis=1, keepdims=True)  # (k, 1, 12)
    A = A * col
    row = 1.0 / np.max(np.abs(A), axis=2, keepdims=True)  # (k, 12, 1)
    return A * row, rhs * row, col[:, 0, :], phi


def _check_omega(omega) -> np.ndarray:
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1:
        raise ParameterError(f"omega must be a 1-D array of frequencies, got shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or np.any(w > 1e5):
        raise ParameterError("omega must hold finite frequencies in [0, 1e5] rad/s")
    return w


def reference_frequency_response(omega, params: BeamParams | None = None) -> np.ndarray:
    """Exact responses from ``[u, d]`` to ``[strain, w(xs), w(L)]``.

    Parameters
    ----------
    omega : array_like, shape (k,)
        Angular frequencies (rad/s), 0 <= omega <= 1e5.
    params : BeamParams, optional
        Beam data (default :data:`~vibrogym.plants.beam.params.DEFAULT_PARAMS`).

    Returns
    -------
    H : ndarray, complex, shape (k, 3, 2)
        ``H[i, o, j]``: output ``o`` (strain (-), deflection at ``xs`` (m), tip deflection (m))
        per unit input ``j`` (voltage (V), tip force (N)), as :data:`OUTPUT_NAMES` and
        :data:`INPUT_NAMES`.
    """
    p = DEFAULT_PARAMS if params is None else params
    w = _check_omega(omega)
    A, rhs, col, phi = _assemble(w, p)
    coef = np.linalg.solve(A, rhs) * col[:, :, None]  # (k, 12, 2)
    edges = p.breakpoints
    xs = p.xs
    js = min(int(np.searchsorted(edges, xs, side="right")) - 1, 2)
    xi_s = xs - edges[js]
    c_s = coef[:, 4 * js : 4 * js + 4, :]
    strain = -p.surface_half_thickness(xs) * np.einsum("kn,knm->km", phi(js, xi_s, 2), c_s)
    defl_s = np.einsum("kn,knm->km", phi(js, xi_s, 0), c_s)
    tip = np.einsum("kn,knm->km", phi(2, edges[3] - edges[2], 0), coef[:, 8:12, :])
    return np.stack([strain, defl_s, tip], axis=1)


def reference_response(omega, params: BeamParams | None = None, output: str = "strain"):
    """Exact frequency responses ``(G_u, G_d)`` of the beam (thesis eq. 5.17).

    Parameters
    ----------
    omega : array_like, shape (k,)
        Angular frequencies (rad/s).
    params : BeamParams, optional
    output : {"strain", "deflection_sensor", "deflection_tip"}
        ``"strain"`` (default): strain at ``xs`` (dimensionless); the deflections ``w(xs)``
        and ``w(L)`` (m) give the thesis' ``H_u, H_d``.

    Returns
    -------
    G_u, G_d : ndarray, complex, shape (k,)
        Response per volt of patch voltage and per newton of tip force.
    """
    if output not in OUTPUT_NAMES:
        raise ParameterError(f"output = {output!r} is not one of {list(OUTPUT_NAMES)}")
    H = reference_frequency_response(omega, params)[:, OUTPUT_NAMES.index(output), :]
    return H[:, 0], H[:, 1]


def condition_numbers(omega, params: BeamParams | None = None) -> np.ndarray:
    """2-norm condition numbers of the equilibrated 12 x 12 systems at ``omega``."""
    p = DEFAULT_PARAMS if params is None else params
    A = _assemble(_check_omega(omega), p)[0]
    return np.linalg.cond(A)
