"""Force of an opposing electromagnet pair: the static (Hammerstein) input nonlinearity.

For one bearing axis with bias current ``i0``, control current ``i``, nominal gap ``g0`` and
rotor displacement ``x`` towards the magnet that the positive current strengthens
(digest section 3; Schweitzer & Maslen, *Magnetic Bearings*, 2009, eq. 2.37):

.. math::

    F(i, x) = k \\left[ \\frac{(i_0 + i)^2}{(g_0 - x)^2} - \\frac{(i_0 - i)^2}{(g_0 + x)^2}
    \\right], \\qquad k = \\frac{\\mu_0 N^2 A_{pole}}{4} \\cos\\alpha ,

iron reluctance, leakage and saturation of the iron neglected. Linearised at ``(i, x) =
(0, 0)``: ``F ~ k_i i + k_x x`` with ``k_i = 4 k i0 / g0^2`` and ``k_x = 4 k i0^2 / g0^3``.
All functions broadcast over arrays of any shape (no Python loops).
"""

from __future__ import annotations

import numpy as np


def pair_force(i, x, k: float, i0: float, g0: float) -> np.ndarray:
    """Net force (N) of an opposing pair, positive towards the strengthened magnet.

    Parameters
    ----------
    i : array_like, control current (A).
    x : array_like, rotor displacement (m) towards the magnet driven by ``i0 + i``;
        must satisfy ``|x| < g0`` (the caller stops at the touchdown clearance).
    k : float, force constant (N m^2 / A^2).
    i0 : float, bias current (A).
    g0 : float, nominal air gap (m).
    """
    i = np.asarray(i, dtype=float)
    x = np.asarray(x, dtype=float)
    return k * ((i0 + i) ** 2 / (g0 - x) ** 2 - (i0 - i) ** 2 / (g0 + x) ** 2)


def pair_current(force, x, k: float, i0: float, g0: float) -> np.ndarray:
    """The control current (A) at which :func:`pair_force` gives ``force`` (N) at gap ``x``.

    ``F`` is quadratic in ``i``: with ``a = 1/(g0 - x)^2`` and ``b = 1/(g0 + x)^2``,
    ``F/k = A i^2 + B i + A i0^2`` where ``A = a - b`` and ``B = 2 i0 (a + b)``; its
    discriminant ``B^2 - 4 A (A i0^2 - F/k) = 16 a b i0^2 + 4 A F/k``. The root on the
    increasing branch (``|i| < i0``; the one that stays finite as ``A -> 0`` at ``x = 0``,
    where ``F`` is linear in ``i``) is taken in the form without cancellation,
    ``i = -2 C / (B + sqrt(disc))`` with ``C = A i0^2 - F/k``. Exact up to rounding (a few
    ulp); ``force`` must lie in ``[F(-i0, x), F(i0, x)]`` (else NaN or a root outside).
    """
    f = np.asarray(force, dtype=float)
    x = np.asarray(x, dtype=float)
    a, b = 1.0 / (g0 - x) ** 2, 1.0 / (g0 + x) ** 2
    A, B = a - b, 2.0 * i0 * (a + b)
    C = A * i0**2 - f / k
    return -2.0 * C / (B + np.sqrt(16.0 * a * b * i0**2 + 4.0 * A * (f / k)))


def force_derivatives(i, x, k: float, i0: float, g0: float) -> tuple[np.ndarray, np.ndarray]:
    """Partial derivatives ``(dF/di (N/A), dF/dx (N/m))`` of :func:`pair_force`.

    ``dF/di = 2 k [(i0 + i)/(g0 - x)^2 + (i0 - i)/(g0 + x)^2]`` and
    ``dF/dx = 2 k [(i0 + i)^2/(g0 - x)^3 + (i0 - i)^2/(g0 + x)^3]``.
    """
    i = np.asarray(i, dtype=float)
    x = np.asarray(x, dtype=float)
    a, b = i0 + i, i0 - i
    gm, gp = g0 - x, g0 + x
    dfdi = 2.0 * k * (a / gm**2 + b / gp**2)
    dfdx = 2.0 * k * (a**2 / gm**3 + b**2 / gp**3)
    return dfdi, dfdx


def linear_coefficients(k: float, i0: float, g0: float) -> tuple[float, float]:
    """``(k_i, k_x)`` of the linearisation at the centre with zero control current."""
    return 4.0 * k * i0 / g0**2, 4.0 * k * i0**2 / g0**3
