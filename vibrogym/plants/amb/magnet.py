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
