"""Closed-loop pole regions and the weight search that puts a design into one.

Kumar, Singh & Chandrawat (sec. 4.1; digest section 2): "the gain matrix K is calculated
repeatedly by increasing the value of the weighing matrix R until all the CL poles lie in a
certain specified stable region", so that every class of the LVQ table gives "a uniform CL
performance". The paper does not give the region; here it is the set of discrete poles
``z = exp(s dt)`` whose continuous equivalents ``s = ln(z) / dt`` (principal branch, as
python-control's ``damp``) have

* decay rate ``sigma = -Re(s) = -ln|z| / dt >= min_decay_rate`` (1/s): a disc
  ``|z| <= exp(-min_decay_rate dt)``, the envelope ``exp(-sigma t)`` of the slowest pole;
* damping ratio ``zeta = -Re(s) / |s| >= min_damping``: a logarithmic-spiral sector.

A pole at ``z = 0`` (deadbeat) has infinite decay rate and damping 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from vibrogym.errors import ParameterError, check_range

__all__ = ["PoleRegion", "decay_and_damping", "weight_into_region"]


def decay_and_damping(poles, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Decay rate ``sigma`` (1/s) and damping ratio ``zeta`` of discrete poles ``z``.

    ``s = ln(z) / dt`` on the principal branch (python-control ``damp`` for a discrete
    system: ``wn = |s|``, ``zeta = -Re(s) / wn``); ``z = 0`` gives ``sigma = inf``,
    ``zeta = 1``.
    """
    z = np.asarray(poles, dtype=complex).ravel()
    dt = check_range("dt", dt, 1e-12, 1e6, "s")
    sigma = np.full(z.shape, np.inf)
    zeta = np.ones(z.shape)
    nz = np.abs(z) > 1e-300
    s = np.log(z[nz]) / dt
    sigma[nz] = -s.real
    wn = np.abs(s)
    zeta[nz] = np.where(wn > 0, -s.real / np.where(wn > 0, wn, 1.0), -np.sign(s.real))
    return sigma, zeta


@dataclass(frozen=True)
class PoleRegion:
    """Discrete-time pole region: decay rate ``>= min_decay_rate`` (1/s) and damping ratio
    ``>= min_damping`` (see the module docstring). ``rtol`` is the relative slack of the
    membership test (a design defining the region lies on its boundary)."""

    min_decay_rate: float
    min_damping: float = 0.0
    rtol: float = 1e-9

    def __post_init__(self):
        check_range("min_decay_rate", self.min_decay_rate, 0.0, 1e9, "1/s")
        check_range("min_damping", self.min_damping, 0.0, 1.0)
        check_range("rtol", self.rtol, 0.0, 0.1)

    @classmethod
    def achieved_by(cls, poles, dt: float, *, damping: bool = True) -> "PoleRegion":
        """The tightest region containing ``poles``: their smallest decay rate and (if
        ``damping``) their smallest damping ratio."""
        sigma, zeta = decay_and_damping(poles, dt)
        return cls(float(sigma.min()), float(zeta.min()) if damping else 0.0)

    def radius(self, dt: float) -> float:
        """Radius of the decay-rate disc, ``exp(-min_decay_rate dt)``."""
        return float(np.exp(-self.min_decay_rate * dt))

    def contains(self, poles, dt: float) -> bool:
        """Whether every pole lies in the region."""
        sigma, zeta = decay_and_damping(poles, dt)
        return bool(
            np.all(sigma >= self.min_decay_rate * (1.0 - self.rtol))
            and np.all(zeta >= self.min_damping * (1.0 - self.rtol))
        )


def weight_into_region(
    design: Callable[[float], object],
    closed_loop_poles: Callable[[object], list],
    region: PoleRegion,
    dt: float,
    *,
    rho0: float = 1.0,
    factor: float = 2**0.25,
    rho_min: float = 1e-4,
    rho_max: float = 1e8,
):
    """Largest control weight ``rho = rho0 factor^k`` (integer ``k``) whose design puts
    every closed-loop pole in ``region``.

    ``design(rho)`` returns a controller; ``closed_loop_poles(ctrl)`` the list of pole arrays
    (one per plant the region must hold for). From ``rho0``: while the design is outside,
    ``rho <- rho / factor`` (more control: faster, more damped controlled modes) until it is
    inside; or (and only if ``rho0`` is inside) ``rho <- rho * factor`` while the next design is still inside,
    so the class gets the least control effort that meets the common specification (the
    source raises ``R`` until the poles enter the region). Returns ``(rho, ctrl)``.

    Raises
    ------
    ParameterError
        When no ``rho >= rho_min`` puts every pole in the region.
    """
    check_range("factor", factor, 1.0 + 1e-9, 1e3)

    def inside(r):
        try:
            ctrl = design(r)
            return all(region.contains(p, dt) for p in closed_loop_poles(ctrl)), ctrl
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            return False, None

    rho = float(rho0)
    ok, ctrl = inside(rho)
    if not ok:
        while not ok:
            rho /= factor
            if rho < rho_min:
                raise ParameterError(
                    f"no control weight down to rho_min = {rho_min:g} puts "
                    f"every closed-loop pole in {region}"
                )
            ok, ctrl = inside(rho)
        return rho, ctrl
    while rho * factor <= rho_max:
        ok, nxt = inside(rho * factor)
        if not ok:
            break
        rho, ctrl = rho * factor, nxt
    return rho, ctrl
