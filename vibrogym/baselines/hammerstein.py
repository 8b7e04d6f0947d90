"""Linearization of a static input nonlinearity (Hammerstein plant): inverse vs integrating.

A Hammerstein plant ``y = G(s) z``, ``z = f(u)`` (or ``z = f(u, y)`` when the nonlinearity is
part of an inherent feedback loop, like a magnet force that depends on the gap). With a
linear controller that has integral action, ``F(s) = F'(s) / s``, ``v = F'(s) e``
(Norlander, thesis 5.2; Samuelsson, Norlander & Carlsson, Automatica 41(10), 2005):

* **standard method**: ``u_bar = (1/s) v``, ``u = f^-1(u_bar)`` (root finding);
* **integrating linearization**: ``du/dt = v / f_u(u)`` (no inverse, only the derivative);
* **two-input extension**: from ``dz/dt = f_u du/dt + f_y dy/dt = v``,
  ``du/dt = (v - f_y dy/dt) / f_u``.

In continuous time all give ``z = u_bar`` exactly (the same linear closed loop). Sampled,
the integrating form becomes the incremental algorithm
``u[k] = u[k-1] + (dt v[k] - f_y dy) / f_u(u[k-1], y[k-1])``: first-order accurate only, but
its state *is* the (clipped) actuator command, so it has natural anti-windup, whereas the
standard method's integrator ``u_bar`` keeps integrating while ``u`` saturates.

Measured (``tests/test_hammerstein.py``; plant ``G = 1/(0.5 s + 1)``, ``f(u) = u + u^3``, PI
``kp = 1, ki = 4`` (linear loop: overshoot 6.6 %), setpoint step 1.5):

* continuous time (``solve_ivp`` RK45, rtol 1e-10): the integrating form reproduces the
  standard method's loop (``z = u_bar``) to 7e-11 in ``y`` and 3e-11 in ``u``. Magnet pair
  on a spring (``k_i = 1 N/A``, ``k_x = 1000 N/m``, 0.2 mm step of a 1 mm gap): the
  two-input form agrees with the inverse to 5e-15 m, the one-input form deviates by
  6.2e-5 m (31 % of the step), since it leaves ``f_y dx`` uncompensated;
* discrete, no saturation, setpoint through a 0.3 s prefilter: the inverse method gives
  exactly the sampled linear PI loop; the integrating form differs by 3.9e-2 at
  ``dt = 0.05 s`` and 1.8e-2 at ``0.025 s`` (first order in ``dt``). With the raw step the
  first increment ``kp * 1.5`` is not small, the first-order update overshoots
  (``u = 1.65`` where ``f^-1 = 0.83``) and the difference (1.9) does not shrink with ``dt``:
  prefilter the setpoint (or put ``kp`` on the measurement) for the integrating form;
* discrete, ``dt = 0.05 s``, command limited to ``|u| <= 0.9`` (``z <= 1.63``), raw step:
  overshoot 8.4 % (inverse: its integrator winds up during 64 saturated steps) vs 1.5 %
  (integrating, 18 saturated steps); 2 % settling 3.95 s vs 1.2 s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from scipy.optimize import elementwise

from vibrogym.baselines.base import BaseController
from vibrogym.errors import ParameterError, ShapeError, check_choice

__all__ = [
    "StaticNonlinearity",
    "cubic_nonlinearity",
    "magnet_force",
    "invert",
    "integrating_rate",
    "incremental_update",
    "pi_increment",
    "LinearizingController",
]


@dataclass(frozen=True)
class StaticNonlinearity:
    """``z = f(u, y)`` with partial derivatives; ``y`` is ignored by one-input nonlinearities.

    Attributes
    ----------
    f, f_u : callables ``(u, y) -> array`` (elementwise, broadcasting).
    f_y : callable ``(u, y) -> array`` or ``None`` (one-input).
    u_range : ``(lo, hi)``, the interval on which ``f`` is strictly increasing in ``u``
        (the bracket of the inverse).
    name : label.
    inverse : callable ``(z, y) -> u`` or ``None``: ``f``'s inverse in closed form on
        ``u_range`` (for ``z`` in ``[f(lo, y), f(hi, y)]``); without one :func:`invert`
        finds the root numerically.
    """

    f: Callable
    f_u: Callable
    f_y: Callable | None
    u_range: tuple[float, float]
    name: str = "nonlinearity"
    inverse: Callable | None = None


def cubic_nonlinearity(a: float = 1.0, u_max: float = 1e3) -> StaticNonlinearity:
    """``z = u + a u^3`` (``a >= 0``: strictly increasing, ``f_u = 1 + 3 a u^2 >= 1``)."""
    if not a >= 0:
        raise ParameterError(f"a = {a!r} must be >= 0 (monotone nonlinearity)")
    return StaticNonlinearity(
        f=lambda u, y=None: u + a * u**3,
        f_u=lambda u, y=None: 1.0 + 3.0 * a * u**2,
        f_y=None,
        u_range=(-u_max, u_max),
        name=f"cubic(a={a:g})",
    )


def magnet_force(
    k: float, i0: float, g0: float, current_limit: float | None = None
) -> StaticNonlinearity:
    """Opposing electromagnet pair as a two-input nonlinearity ``z = F(i, x)`` (N).

    The force law is the AMB plant's own (:func:`vibrogym.plants.amb.magnet.pair_force` and
    :func:`~vibrogym.plants.amb.magnet.force_derivatives`; digest sec. 3, Balini et al.
    2010): ``F(i, x) = k [(i0 + i)^2 / (g0 - x)^2 - (i0 - i)^2 / (g0 + x)^2]`` with control
    current ``i`` (A), rotor displacement ``x`` (m) towards the first magnet, bias ``i0``
    (A), nominal gap ``g0`` (m), ``k = mu0 N^2 A_pole / 4`` (N m^2/A^2); linearization
    ``F ~ 4 k i0 / g0^2 i + 4 k i0^2 / g0^3 x``. Increasing in ``i`` on ``(-i0, i0)``;
    ``u_range`` is ``+-current_limit`` (the amplifier's limit, at most ``i0``; default ``i0``).
    The inverse is closed-form (``F`` is quadratic in ``i``:
    :func:`~vibrogym.plants.amb.magnet.pair_current`).
    """
    from vibrogym.plants.amb.magnet import force_derivatives, pair_current, pair_force

    for name, v in (("k", k), ("i0", i0), ("g0", g0)):
        if not (np.isfinite(v) and v > 0):
            raise ParameterError(f"{name} = {v!r} must be positive")
    lim = float(i0 if current_limit is None else current_limit)
    if not 0 < lim <= i0:
        raise ParameterError(f"current_limit = {current_limit!r} A must lie in (0, i0 = {i0}]")

    def f(i, x):
        return pair_force(i, x, k, i0, g0)

    def f_u(i, x):
        return force_derivatives(i, x, k, i0, g0)[0]

    def f_y(i, x):
        return force_derivatives(i, x, k, i0, g0)[1]

    def inverse(force, x):
        return pair_current(force, x, k, i0, g0)

    return StaticNonlinearity(
        f=f, f_u=f_u, f_y=f_y, u_range=(-lim, lim), name="magnet_force", inverse=inverse
    )


def invert(
    nl: StaticNonlinearity, z, y=None, *, saturate: bool = True, bracket: bool = False
) -> np.ndarray:
    """Standard method: ``u = f^-1(z; y)`` on ``nl.u_range``, elementwise (vectorised).

    Uses ``nl.inverse`` (closed form) where the nonlinearity has one and ``bracket`` is
    false, else :func:`scipy.optimize.elementwise.find_root` (Chandrupatla's bracketing
    method, to 1e-14 in ``u``; about 3 ms per call, the magnet's closed form 20 us).
    ``z`` outside ``[f(lo), f(hi)]`` gives the end of the range when ``saturate`` (the
    inverse of a saturated actuator), else :class:`ParameterError`.
    """
    z = np.asarray(z, dtype=float)
    y = np.zeros_like(z) if y is None else np.asarray(y, dtype=float)
    z, y = np.broadcast_arrays(z, y)
    lo, hi = nl.u_range
    zlo, zhi = nl.f(np.full(z.shape, lo), y), nl.f(np.full(z.shape, hi), y)
    outside = (z < zlo) | (z > zhi)
    if np.any(outside) and not saturate:
        raise ParameterError(f"z is outside the range of {nl.name} on u_range = {nl.u_range}")
    zc = np.clip(z, zlo, zhi)
    if nl.inverse is not None and not bracket:
        inside = np.clip(nl.inverse(zc, y), lo, hi)
        return np.where(zc <= zlo, lo, np.where(zc >= zhi, hi, inside))
    res = elementwise.find_root(
        lambda u, zz, yy: nl.f(u, yy) - zz,
        (np.full(z.shape, lo), np.full(z.shape, hi)),
        args=(zc, y),
        tolerances={"xatol": 1e-14, "xrtol": 4 * np.finfo(float).eps},
    )
    u = np.where(zc <= zlo, lo, np.where(zc >= zhi, hi, res.x))
    if not np.all(res.success | (zc <= zlo) | (zc >= zhi)):
        raise ParameterError(f"inverse of {nl.name} did not converge")
    return u


def _check_fu(fu, name):
    if np.any(np.abs(fu) < 1e-300) or not np.all(np.isfinite(fu)):
        raise ParameterError(
            f"{name}: f_u(u) = 0 (or not finite); the integrating "
            "linearization needs an invertible nonlinearity"
        )


def integrating_rate(nl: StaticNonlinearity, v, u, y=None, ydot=None) -> np.ndarray:
    """``du/dt = v / f_u(u)`` (one input) or ``(v - f_y(u, y) dy/dt) / f_u(u, y)`` (two inputs).

    The two-input form is used when ``ydot`` is given (``nl.f_y`` required).
    """
    u = np.asarray(u, dtype=float)
    yy = np.zeros_like(u) if y is None else np.asarray(y, dtype=float)
    fu = nl.f_u(u, yy)
    _check_fu(fu, nl.name)
    num = np.asarray(v, dtype=float)
    if ydot is not None:
        if nl.f_y is None:
            raise ParameterError(f"{nl.name} has no f_y: the two-input form needs one")
        num = num - nl.f_y(u, yy) * np.asarray(ydot, dtype=float)
    return num / fu


def incremental_update(nl: StaticNonlinearity, u_prev, dz, y_prev=None, dy=None) -> np.ndarray:
    """Discrete integrating linearization: ``u[k] = u[k-1] + (dz - f_y dy) / f_u`` at ``k-1``.

    ``dz = dt v[k]`` is the demanded increment of ``z``; ``dy = y[k] - y[k-1]`` (two-input
    form, optional). First-order accurate in the increment.
    """
    return np.asarray(u_prev, dtype=float) + integrating_rate(nl, dz, u_prev, y_prev, dy)


def pi_increment(kp, ki, dt: float):
    """``F'`` of a PI controller as a discrete system ``e -> v``: ``v[k] = kp (e[k] - e[k-1]) / dt + ki e[k]``.

    So ``u_bar[k] = u_bar[k-1] + dt v[k] = kp e[k] + ki dt sum_j e[j]`` (``e[-1] = 0``).
    ``kp, ki`` scalars or (m,) per channel. Returns a discrete :class:`control.StateSpace`.
    """
    import control

    kp, ki = np.atleast_1d(np.asarray(kp, dtype=float)), np.atleast_1d(np.asarray(ki, dtype=float))
    m = max(kp.size, ki.size)
    kp, ki = np.broadcast_to(kp, (m,)), np.broadcast_to(ki, (m,))
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt = {dt!r} s must be a positive sample time")
    # state: e[k-1]
    return control.ss(np.zeros((m, m)), np.eye(m), -np.diag(kp / dt), np.diag(kp / dt + ki), dt)


class LinearizingController(BaseController):
    """Discrete controller with integral action for a Hammerstein actuator, per channel.

    ``e = setpoint - y_meas``; ``v`` from the discrete system ``F'`` (``e -> v``, e.g.
    :func:`pi_increment`); then

    * ``method="inverse"``: ``u_bar[k] = u_bar[k-1] + dt v[k]``, ``u = clip(f^-1(u_bar; y))``;
    * ``method="integrating"``: ``u[k] = clip(u[k-1] + (dt v[k] - f_y dy) / f_u)``, with the
      ``f_y`` term only when ``two_input`` (``dy`` from the nonlinearity's second input).

    Parameters
    ----------
    v_controller : discrete :class:`control.StateSpace` ``e -> v`` (m inputs, m outputs).
    nonlinearity : :class:`StaticNonlinearity` (elementwise per channel).
    method : ``"inverse"`` or ``"integrating"``.
    two_input : integrating method: include the ``f_y dy`` term (the two-input extension).
        A nonlinearity with ``f_y`` always gets its second input ``y`` (in ``f^-1`` and ``f_u``).
    setpoint : scalar or (m,), sensor units.
    action_scale : scalar or (m,), physical command per unit action (the saturation limit).
    measurement_index : (m,) observation entries that are controlled.
    nonlinearity_input_index : (m,) observation entries giving the nonlinearity's second
        input ``y`` (default: ``measurement_index``).
    u0 : initial command (default 0); ``u_bar`` starts at ``f(u0)``.
    z0 : initial value of the nonlinearity's output (optional, scalar or (m,)): then
        ``u_bar`` starts at ``z0`` and the first command before the update is
        ``f^-1(z0; y[0])`` (both methods), e.g. the weight force of a magnetic bearing
        whatever the start gap; ``u0`` is then ignored.
    steady_start : start the linear part ``F'`` in the steady state of the first error
        (``e[-1] = e[0]``: no proportional step and no derivative kick on the first sample,
        which the first-order integrating update would turn into one large, saturating
        increment). Default False (zero state).
    """

    name = "hammerstein"

    def __init__(
        self,
        v_controller,
        nonlinearity: StaticNonlinearity,
        *,
        method="integrating",
        two_input=False,
        setpoint=0.0,
        action_scale=1.0,
        measurement_index=None,
        nonlinearity_input_index=None,
        u0=0.0,
        z0=None,
        steady_start=False,
        name=None,
    ):
        import control

        sys = control.ss(v_controller)
        if not sys.isdtime(strict=True) or sys.ninputs != sys.noutputs:
            raise ParameterError("v_controller must be a discrete square StateSpace e -> v")
        m = sys.noutputs
        super().__init__((m,))
        self.method = check_choice("method", method, {"inverse", "integrating"})
        self.nl, self.two_input = nonlinearity, bool(two_input)
        if self.two_input and nonlinearity.f_y is None:
            raise ParameterError(
                f"two_input=True needs a nonlinearity with f_y ({nonlinearity.name})"
            )
        self.A, self.B = np.asarray(sys.A), np.asarray(sys.B)
        self.C, self.D = np.asarray(sys.C), np.asarray(sys.D)
        self.dt = float(sys.dt)
        self.setpoint = np.broadcast_to(np.asarray(setpoint, dtype=float), (m,)).copy()
        self.scale = np.broadcast_to(np.asarray(action_scale, dtype=float), (m,)).copy()
        if np.any(~np.isfinite(self.scale)) or np.any(self.scale <= 0):
            raise ParameterError(f"action_scale = {action_scale!r} must be positive")
        self.mi = None if measurement_index is None else np.asarray(measurement_index, dtype=int)
        self.ni = (
            self.mi
            if nonlinearity_input_index is None
            else np.asarray(nonlinearity_input_index, dtype=int)
        )
        self.u0 = np.broadcast_to(np.asarray(u0, dtype=float), (m,)).copy()
        self.steady_start = bool(steady_start)
        self.z0 = None if z0 is None else np.broadcast_to(np.asarray(z0, dtype=float), (m,)).copy()
        if name is not None:
            self.name = name
        # the episode state (reset()): the nonlinearity's input and output at the last
        # sample are None until the first sample of the episode
        self._xc: np.ndarray
        self._u: np.ndarray
        self._y_nl: np.ndarray | None
        self._ubar: np.ndarray | None
        self._saturated: int
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Zero the linear part; command back to ``u0``."""
        self._xc = np.zeros(self.A.shape[0])
        self._u = self.u0.copy()
        self._y_nl = None
        self._ubar = None
        self._saturated = 0

    def _select(self, obs, idx):
        return obs if idx is None else obs[idx]

    def act(self, observation) -> np.ndarray:
        obs = np.asarray(observation, dtype=float)
        if not np.all(np.isfinite(obs)):
            raise ValueError("observation contains NaN or inf")
        m = self.action_shape[0]
        y = self._select(obs, self.mi)
        if y.shape != (m,):
            raise ShapeError(f"measured signal has shape {y.shape}, expected ({m},)")
        y_nl = np.zeros(m) if self.nl.f_y is None else self._select(obs, self.ni)
        first = self._ubar is None
        if self._ubar is None:  # the first sample of the episode
            if self.z0 is not None:
                self._u = invert(self.nl, self.z0, y_nl)
                self._ubar = self.z0.copy()
            else:
                self._ubar = self.nl.f(self._u, y_nl)
            self._y_nl = y_nl
        e = self.setpoint - y
        if self.steady_start and first:
            self._xc = np.linalg.solve(np.eye(self.A.shape[0]) - self.A, self.B @ e)
        v = self.C @ self._xc + self.D @ e
        self._xc = self.A @ self._xc + self.B @ e
        lim = self.scale
        if self.method == "inverse":
            self._ubar = self._ubar + self.dt * v
            u = invert(self.nl, self._ubar, y_nl)
        else:
            y_prev = self._y_nl
            if y_prev is None:  # set with _ubar at the first sample
                raise RuntimeError("the last sample's nonlinearity input is missing")
            dy = (y_nl - y_prev) if self.two_input else None
            u = incremental_update(self.nl, self._u, self.dt * v, y_prev, dy)
        # the command range: the action limit and the nonlinearity's own range (e.g. the
        # amplifier limit of the total current when an operating current is added)
        lo = np.maximum(-lim, self.nl.u_range[0])
        hi = np.minimum(lim, self.nl.u_range[1])
        sat = (u > hi) | (u < lo)
        self._saturated += bool(np.any(sat))
        self._u = np.clip(u, lo, hi)
        self._y_nl = y_nl
        return self._u / lim

    def episode_info(self) -> dict[str, Any]:
        return {
            "u": self._u.copy(),
            "u_bar": None if self._ubar is None else self._ubar.copy(),
            "saturated_steps": self._saturated,
        }
