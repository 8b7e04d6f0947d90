"""Tests of the Hammerstein linearizations (vibrogym.baselines.hammerstein)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vibrogym.baselines.hammerstein import (
    LinearizingController,
    cubic_nonlinearity,
    incremental_update,
    integrating_rate,
    invert,
    magnet_force,
    pi_increment,
)
from vibrogym.errors import ParameterError
from vibrogym.plants.amb.magnet import pair_current, pair_force
from vibrogym.plants.linear import LinearModel

TAU, KP, KI, R = 0.5, 1.0, 4.0, 1.5  # plant 1/(TAU s + 1); PI; setpoint step
CUBIC = cubic_nonlinearity(1.0)
# magnet pair on a spring: k_i = 4 k i0 / g0^2 = 1 N/A, k_x = 4 k i0^2 / g0^3 = 1000 N/m
MAG = magnet_force(k=2.5e-7, i0=1.0, g0=1e-3)
MASS, DAMP, KS = 0.1, 20.0, 3000.0  # kg, N s/m, N/m (KS > k_x: stable open loop)
MKP, MKI, MR = 500.0, 1e5, 2e-4  # A/m, A/(m s), m
IVP = dict(method="RK45", rtol=1e-10, atol=1e-14)


def test_invert_is_vectorised_and_exact():
    u = np.linspace(-3, 3, 41)
    np.testing.assert_allclose(invert(CUBIC, CUBIC.f(u)), u, atol=1e-12)
    # magnet: invert in i for a grid of gaps at once
    i = np.linspace(-0.9, 0.9, 7)[:, None]
    x = np.linspace(-4e-4, 4e-4, 5)[None, :]
    F = MAG.f(i, x)
    np.testing.assert_allclose(
        invert(MAG, F, np.broadcast_to(x, F.shape)), np.broadcast_to(i, F.shape), atol=1e-12
    )
    assert invert(CUBIC, 1e12)[()] == CUBIC.u_range[1]  # saturated inverse
    with pytest.raises(ParameterError, match="outside"):
        invert(CUBIC, 1e12, saturate=False)


def test_invert_magnet_closed_form_against_bracketing():
    """The magnet's closed-form inverse (``pair_current``, what :func:`invert` uses) against
    Chandrupatla's bracketing root finder on the same force law (``bracket=True``; its
    tolerance 1e-14 A), and the round trip ``F(f^-1(F)) = F``."""
    F = np.linspace(-0.5, 0.5, 9)[:, None]  # inside F(+-i0, x) for every x below
    x = np.broadcast_to(np.array([-3e-4, 0.0, 1e-4, 3e-4])[None, :], (9, 4))
    i = invert(MAG, F, x)
    np.testing.assert_allclose(i, invert(MAG, F, x, bracket=True), rtol=0, atol=1e-13)
    np.testing.assert_allclose(MAG.f(i, x), np.broadcast_to(F, (9, 4)), rtol=0, atol=1e-14)
    rng = np.random.default_rng(0)  # currents across the whole range, gaps up to 0.8 g0
    ii, xx = rng.uniform(-1, 1, 1000), rng.uniform(-8e-4, 8e-4, 1000)
    np.testing.assert_allclose(
        pair_current(pair_force(ii, xx, 2.5e-7, 1.0, 1e-3), xx, 2.5e-7, 1.0, 1e-3),
        ii,
        rtol=0,
        atol=1e-12,
    )
    # saturated: the ends of the range, as the bracketing path gives them
    assert invert(MAG, 1e3, 0.0)[()] == 1.0 and invert(MAG, -1e3, 2e-4)[()] == -1.0


def test_magnet_derivatives_and_linearization_constants():
    """Analytic f_u, f_y against central differences; at (0, 0) they are the digest's
    k_i = 4 k i0 / g0^2 and k_x = 4 k i0^2 / g0^3."""
    k, i0, g0 = 2.5e-7, 1.0, 1e-3
    assert MAG.f_u(0.0, 0.0) == pytest.approx(4 * k * i0 / g0**2, rel=1e-12)
    assert MAG.f_y(0.0, 0.0) == pytest.approx(4 * k * i0**2 / g0**3, rel=1e-12)
    i, x, h = 0.3, 2e-4, 1e-7
    assert MAG.f_u(i, x) == pytest.approx((MAG.f(i + h, x) - MAG.f(i - h, x)) / (2 * h), rel=1e-6)
    assert MAG.f_y(i, x) == pytest.approx(
        (MAG.f(i, x + 1e-10) - MAG.f(i, x - 1e-10)) / 2e-10, rel=1e-5
    )


def _cubic_continuous():
    """Continuous PI loop. Standard method: u = f^-1(u_bar) makes z = u_bar, i.e. the linear
    loop (simulated as such; u(t) then follows from the vectorised inverse). Integrating
    form: du/dt = v / f'(u), simulated on its own."""
    t_eval = np.linspace(0, 10, 501)

    def linear(t, s):
        x, I = s
        return [(-x + KP * (R - x) + I) / TAU, KI * (R - x)]

    def integrating(t, s):
        x, u = s
        xdot = (-x + CUBIC.f(u)) / TAU
        v = KP * (-xdot) + KI * (R - x)
        return [xdot, integrating_rate(CUBIC, v, u)[()]]

    u0 = invert(CUBIC, KP * R)[()]
    lin = solve_ivp(linear, (0, 10), [0, 0], t_eval=t_eval, **IVP)
    integ = solve_ivp(integrating, (0, 10), [0, u0], t_eval=t_eval, **IVP)
    return t_eval, lin, integ


def test_continuous_time_methods_give_the_same_closed_loop():
    """The integrating form reproduces the standard method's closed loop (the linear loop
    z = u_bar) to the ODE solver's accuracy (rtol 1e-10): outputs and commands within 1e-7
    (measured in the module docstring)."""
    t, lin, integ = _cubic_continuous()
    u_bar = KP * (R - lin.y[0]) + lin.y[1]
    u_std = invert(CUBIC, u_bar)
    np.testing.assert_allclose(CUBIC.f(u_std), u_bar, atol=1e-12)
    assert np.abs(integ.y[0] - lin.y[0]).max() < 1e-7
    assert np.abs(integ.y[1] - u_std).max() < 1e-7
    assert abs(lin.y[0, -1] - R) < 1e-3  # integral action


def _magnet_continuous(form):
    t_eval = np.linspace(0, 0.2, 401)

    def accel(x, xd, i):
        return (MAG.f(i, x) - DAMP * xd - KS * x) / MASS

    def standard(t, s):
        x, xd, I = s
        i = pair_current(MKP * (MR - x) + I, x, 2.5e-7, 1.0, 1e-3)  # = invert(MAG, ...)
        return [xd, accel(x, xd, i), MKI * (MR - x)]

    def integrating(t, s):
        x, xd, i = s
        v = MKP * (-xd) + MKI * (MR - x)
        ydot = xd if form == "two_input" else None
        return [xd, accel(x, xd, i), integrating_rate(MAG, v, i, x, ydot)[()]]

    i0 = invert(MAG, MKP * MR, 0.0)[()]
    fn, s0 = (standard, [0, 0, 0]) if form == "standard" else (integrating, [0, 0, i0])
    return solve_ivp(fn, (0, 0.2), s0, t_eval=t_eval, **IVP).y[0]


def test_two_input_extension_matches_standard_method_for_the_magnet():
    """Magnet force F(i, x) with the gap in the loop: the two-input form equals the inverse
    to 1e-12 m (measured 5e-15 m); the one-input form does not (deviation > 10 % of the
    0.2 mm step, measured 31 %): it leaves the gap dependence f_y dx uncompensated."""
    x_std = _magnet_continuous("standard")
    x_two = _magnet_continuous("two_input")
    x_one = _magnet_continuous("one_input")
    assert np.abs(x_two - x_std).max() < 1e-12
    assert np.abs(x_one - x_std).max() > 0.1 * MR
    assert abs(x_std[-1] - MR) < 0.01 * MR


def _discrete_run(method, dt, u_limit, T=15.0, prefilter_s=None):
    """Sampled loop; setpoint step R, optionally through a first-order prefilter (time
    constant prefilter_s), updated each step through the public ``setpoint`` attribute."""
    dm = LinearModel([[-1 / TAU]], [[1 / TAU]], [[1.0]]).discretize(dt)  # input z, held
    ctrl = LinearizingController(
        pi_increment(KP, KI, dt), CUBIC, method=method, setpoint=R, action_scale=u_limit
    )
    x, ys = np.zeros(1), []
    for k in range(int(round(T / dt))):
        if prefilter_s:
            ctrl.setpoint = np.array([R * (1 - np.exp(-k * dt / prefilter_s))])
        y = dm.C @ x
        ys.append(y[0])
        u = ctrl.act(y) * u_limit
        x = dm.Ad @ x + dm.Bd @ CUBIC.f(u)
    return np.array(ys), ctrl


def test_discrete_inverse_equals_linear_pi_and_integrating_converges_first_order():
    """Unsaturated, prefiltered setpoint (0.3 s): the inverse method makes the sampled loop
    exactly the linear PI loop; the incremental integrating form differs by O(dt) (measured
    see the module docstring; ratio accepted in [1.6, 2.8] when dt halves). With a raw step
    the first increment kp * R is not small and the difference does not vanish with dt."""
    diffs = []
    for dt in (0.05, 0.025):
        y_inv, _ = _discrete_run("inverse", dt, 1e3, T=8.0, prefilter_s=0.3)
        y_int, _ = _discrete_run("integrating", dt, 1e3, T=8.0, prefilter_s=0.3)
        diffs.append(np.abs(y_inv - y_int).max())
        # linear PI on the same sampled plant: u_bar[k] = kp e[k] + ki dt sum_j e[j]
        a, b = np.exp(-dt / TAU), 1 - np.exp(-dt / TAU)
        x, S, ref = 0.0, 0.0, []
        for k in range(y_inv.size):
            ref.append(x)
            e = R * (1 - np.exp(-k * dt / 0.3)) - x
            S += e
            x = a * x + b * (KP * e + KI * dt * S)
        np.testing.assert_allclose(y_inv, ref, atol=1e-10)
    assert 1e-4 < diffs[0] < 0.1
    assert 1.6 < diffs[0] / diffs[1] < 2.8


def test_saturation_windup_inverse_vs_natural_anti_windup_integrating():
    """Setpoint step, |u| <= 0.9 (z <= 1.629 against the required 1.5): the inverse method
    winds up, the integrating form does not (overshoot and settling in the module
    docstring); both settle at the setpoint."""
    over, settle = {}, {}
    for method in ("inverse", "integrating"):
        y, ctrl = _discrete_run(method, 0.05, 0.9, T=20.0)
        assert ctrl.episode_info()["saturated_steps"] > 5
        assert abs(y[-1] - R) < 1e-3
        over[method] = (y.max() - R) / R
        settle[method] = 0.05 * (np.flatnonzero(np.abs(y - R) > 0.02 * R)[-1] + 1)
    assert over["inverse"] > 0.05
    assert over["integrating"] < 0.5 * over["inverse"]
    assert settle["integrating"] < 0.5 * settle["inverse"]


def test_incremental_update_and_errors():
    u = incremental_update(CUBIC, 0.5, 0.01)
    assert u == pytest.approx(0.5 + 0.01 / (1 + 3 * 0.25))
    u2 = incremental_update(MAG, 0.1, 0.02, y_prev=1e-4, dy=1e-6)
    assert u2 == pytest.approx(0.1 + (0.02 - MAG.f_y(0.1, 1e-4) * 1e-6) / MAG.f_u(0.1, 1e-4))
    flat = cubic_nonlinearity(0.0)
    with pytest.raises(ParameterError, match="f_u"):
        integrating_rate(type(flat)(flat.f, lambda u, y=None: 0 * u, None, (-1, 1)), 1.0, 0.0)
    with pytest.raises(ParameterError, match="f_y"):
        LinearizingController(pi_increment(1, 1, 0.1), CUBIC, two_input=True)
    with pytest.raises(ParameterError, match="method"):
        LinearizingController(pi_increment(1, 1, 0.1), CUBIC, method="exact")
    with pytest.raises(ParameterError, match="a = "):
        cubic_nonlinearity(-1.0)
