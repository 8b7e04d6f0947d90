"""Physics checks of the AMB spindle plant (vibrogym.plants.amb).

Independent references: the closed-form force law and its hand derivatives, central finite
differences, the rigid-rotor closed forms for the unstable poles and the gyroscopic whirl
frequencies (Genta 2005, ch. 4), and a tight scipy ``solve_ivp`` (DOP853) integration.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vibrogym.errors import ParameterError
from vibrogym.plants.amb import (
    AMBParams,
    AMBSimulator,
    DecentralizedPD,
    equilibrium,
    force_derivatives,
    linear_coefficients,
    linear_model,
    linearized_model,
    pair_force,
    plane_linear_model,
    plane_model,
    whirl_frequencies,
)
from vibrogym.plants.amb.rotor import N_POS, rotor_matrices

P = AMBParams()
K, I0, G0 = P.force_constant, P.bias_current, P.air_gap


# -- force law -------------------------------------------------------------------------------
def test_force_constant_matches_issue_numbers():
    # k = mu0 N^2 A cos(22.5 deg) / 4; issue 4: k_i about 22 N/A, k_x about 2.7e4 N/m
    k = 4e-7 * np.pi * 200**2 * 1.5e-4 * np.cos(np.pi / 8) / 4
    assert K == pytest.approx(k, rel=1e-12)
    ki, kx = linear_coefficients(K, I0, G0)
    assert ki == pytest.approx(22.0, rel=0.02)
    assert kx == pytest.approx(2.7e4, rel=0.02)
    assert (P.current_gain, P.position_stiffness) == pytest.approx((ki, kx), rel=1e-12)


def test_force_symmetry_and_exact_linearity_in_current_at_centre():
    i = np.linspace(-0.5, 0.5, 11)[:, None]
    x = np.linspace(-0.2e-3, 0.2e-3, 9)[None, :]
    F = pair_force(i, x, K, I0, G0)
    np.testing.assert_allclose(pair_force(-i, -x, K, I0, G0), -F, rtol=1e-12, atol=1e-12)
    assert pair_force(0.0, 0.0, K, I0, G0) == 0.0
    ki, kx = linear_coefficients(K, I0, G0)
    np.testing.assert_allclose(pair_force(i, 0.0, K, I0, G0), ki * i, rtol=1e-12)
    # the gap dependence is nonlinear: at half the gap the force is far from k_x x
    assert pair_force(0.0, 0.2e-3, K, I0, G0) > 1.5 * kx * 0.2e-3


def test_force_derivatives_against_finite_differences():
    rng = np.random.default_rng(0)
    i = rng.uniform(-0.4, 0.4, 50)
    x = rng.uniform(-0.15e-3, 0.15e-3, 50)
    dfi, dfx = force_derivatives(i, x, K, I0, G0)
    hi, hx = 1e-6, 1e-10
    fdi = (pair_force(i + hi, x, K, I0, G0) - pair_force(i - hi, x, K, I0, G0)) / (2 * hi)
    fdx = (pair_force(i, x + hx, K, I0, G0) - pair_force(i, x - hx, K, I0, G0)) / (2 * hx)
    np.testing.assert_allclose(dfi, fdi, rtol=1e-6)
    np.testing.assert_allclose(dfx, fdx, rtol=1e-6)
    ki, kx = linear_coefficients(K, I0, G0)
    assert force_derivatives(0.0, 0.0, K, I0, G0) == pytest.approx((ki, kx), rel=1e-12)


# -- linear model ----------------------------------------------------------------------------
def test_open_loop_unstable_with_rigid_closed_forms():
    sys = linearized_model(0.0)
    assert (sys.ninputs, sys.noutputs, sys.nstates) == (4, 4, 16)
    poles = sys.poles()
    unstable = np.sort(poles[poles.real > 1e-6].real)
    assert unstable.size == 4 and np.allclose(poles[poles.real > 1e-6].imag, 0)
    # rigid rotor on the negative stiffness: sqrt(2 k_x / m) and sqrt(2 k_x a^2 / J_t);
    # the vertical k_x includes the weight current: 4 k (i0^2 + i_w^2) / g0^3.
    # Tolerance 0.3 %: the bending mode couples slightly.
    kxh = P.position_stiffness
    kxv = 4 * K * (I0**2 + P.weight_current**2) / G0**3
    a, m, jt = P.bearing_position, P.rotor_mass, P.transverse_inertia
    expected = np.sort(
        [
            np.sqrt(2 * kxh / m),
            np.sqrt(2 * kxh * a**2 / jt),
            np.sqrt(2 * kxv / m),
            np.sqrt(2 * kxv * a**2 / jt),
        ]
    )
    np.testing.assert_allclose(unstable, expected, rtol=3e-3)


def test_plane_models_order_8_and_equal_to_full_model_blocks():
    full = linear_model(0.0)
    w = np.array([10.0, 300.0, 3000.0])
    H = full.frequency_response(w)
    for plane, ax in (("x", [0, 1]), ("y", [2, 3])):
        sysp = plane_model(plane)
        assert (sysp.ninputs, sysp.noutputs, sysp.nstates) == (2, 2, 8)
        Hp = plane_linear_model(plane).frequency_response(w)
        np.testing.assert_allclose(Hp, H[:, ax][:, :, ax], rtol=1e-9)
    # at standstill the planes are decoupled
    assert np.abs(H[:, :2][:, :, 2:]).max() < 1e-12 * np.abs(H).max()


def test_linearization_matches_jacobian_of_nonlinear_rhs():
    sim = AMBSimulator(P, 1)
    s0 = sim.s_eq[None]
    i_eq = sim.i_eq[None]
    zero = np.zeros((1, 4))
    f0 = sim.rhs(s0, i_eq, zero, np.zeros(1))[0]
    assert np.abs(f0[N_POS : 2 * N_POS]).max() < 1e-9  # the equilibrium is one
    lm = linear_model(0.0)
    scale = np.r_[np.full(6, 1e-6), np.full(6, 1e-4), np.full(4, 1e-5)]
    J = np.zeros((16, 16))
    for j in range(16):
        d = np.zeros(16)
        d[j] = scale[j]
        J[:, j] = (
            sim.rhs(s0 + d, i_eq, zero, np.zeros(1))[0]
            - sim.rhs(s0 - d, i_eq, zero, np.zeros(1))[0]
        ) / (2 * scale[j])
    np.testing.assert_allclose(J, lm.A, rtol=1e-5, atol=1e-6 * np.abs(lm.A).max())


def test_gyroscopic_splitting_matches_closed_form():
    # Ideal amplifier, bending mode moved far up, and bearing-displacement feedback that
    # leaves a net positive stiffness k per bearing: the tilt whirl then follows the closed form.
    p = AMBParams(amplifier_bandwidth_hz=0.0, bending_frequency_hz=20000.0)
    k_net = 3e4
    mats = rotor_matrices(p)
    _, i_eq = equilibrium(p)
    kx = force_derivatives(i_eq, 0.0, p.force_constant, p.bias_current, p.air_gap)[1]
    gain = (k_net + kx) / p.current_gain
    freqs = {}
    for speed in (0.0, 10000.0):
        lm = linear_model(speed, p)
        Kfb = np.zeros((4, lm.n_states))
        Kfb[:, :N_POS] = gain[:, None] * mats.Tb
        ev = np.linalg.eigvals(lm.A - lm.B @ Kfb)
        freqs[speed] = np.sort(np.abs(ev[(ev.imag > 1) & (np.abs(ev) < 5000)]))
    trans = np.sqrt(2 * k_net / p.rotor_mass)
    for speed in (0.0, 10000.0):
        tilt = whirl_frequencies(speed, p, stiffness=k_net)
        expected = np.sort(np.r_[trans, trans, tilt])
        np.testing.assert_allclose(freqs[speed], expected, rtol=2e-3)
    back, fwd = whirl_frequencies(10000.0, p, stiffness=k_net)
    assert fwd - back > 0.1 * back  # a clear split at full speed (14 %)


# -- simulation ------------------------------------------------------------------------------
def _closed_loop_run(sim, steps, method="etd"):
    pd = DecentralizedPD(sim.dt, num_copies=sim.n)
    out = []
    for _ in range(steps):
        y = sim.gaps()
        out.append(y.copy())
        u = pd(y) + sim.i_eq
        (sim.advance if method == "etd" else sim.advance_rk4)(u)
    return np.array(out)


def _offset_state(sim):
    s = sim.s_eq.copy()
    s[0] += 0.08e-3
    s[3] += 0.10e-3
    s[1] += 0.3e-3
    return s[None]


def test_default_substeps_against_fine_reference_integration():
    # Hard case: 0.1 mm start offset (half the touchdown clearance), 10 000 rpm, G2.5-class
    # unbalance; 20 control periods. Reference: DOP853 with rtol 1e-11 per control period.
    dt, steps, speed, unb = 1 / 2500, 20, 10000.0, 2e-6
    sim = AMBSimulator(P, 1, dt)  # default 4 sub-steps: 10 kHz
    sim.reset([0], _offset_state(sim), speed, unb)
    Y = _closed_loop_run(sim, steps)[:, 0]
    ref = AMBSimulator(P, 1, dt)
    ref.reset([0], _offset_state(ref), speed, unb)
    pd = DecentralizedPD(dt)
    s = ref.state[0].copy()
    om = ref.omega[0]
    R = []
    for k in range(steps):
        y = s[:N_POS] @ ref.Ts.T
        R.append(y)
        u = pd(y[None]) + ref.i_eq
        sol = solve_ivp(
            lambda t, x: ref.rhs(x[None], u, np.zeros((1, 4)), np.array([om * t]))[0],
            (k * dt, (k + 1) * dt),
            s,
            method="DOP853",
            rtol=1e-11,
            atol=1e-15,
        )
        s = sol.y[:, -1]
    R = np.array(R)
    err = np.abs(Y - R).max() / np.abs(R).max()
    assert err < 0.01  # measured 2.5e-3 at 10 kHz (docs/amb.md)
    sim2 = AMBSimulator(P, 1, dt)
    sim2.reset([0], _offset_state(sim2), speed, unb)
    Y4 = _closed_loop_run(sim2, steps, method="rk4")[:, 0]
    assert np.abs(Y4 - R).max() / np.abs(R).max() < 1e-3


def test_pd_stabilises_linear_model_and_notch_is_needed():
    import control

    for dt in (1 / 2500, 1 / 10000):
        for speed in (0.0, 10000.0):
            G = control.c2d(linearized_model(speed), dt, "zoh")
            cl = control.feedback(G, DecentralizedPD(dt).linear_model(), sign=1)
            assert np.abs(cl.poles()).max() < 1.0
    G = control.c2d(linearized_model(0.0), 1 / 2500, "zoh")
    cl = control.feedback(G, DecentralizedPD(1 / 2500, notch_hz=None).linear_model(), sign=1)
    assert np.abs(cl.poles()).max() > 1.0  # the bending mode goes unstable without the notch


def test_pd_steady_state_reset_has_no_derivative_kick():
    pd = DecentralizedPD(1 / 2500, num_copies=2)
    y0 = np.array([[1e-5, -2e-5, 3e-5, 0.0], [0.0, 0.0, 0.0, 4e-5]])
    pd.reset(None, y0)
    for _ in range(3):  # constant input: the output stays at the static gain -k_p y0
        np.testing.assert_allclose(pd(y0), -2500.0 * y0, rtol=1e-9, atol=1e-15)


def test_levitation_from_offset_and_touchdown_without_control():
    sim = AMBSimulator(P, 2)
    s = _offset_state(sim)[0]
    sim.reset([0, 1], np.stack([s, s]))
    pd = DecentralizedPD(sim.dt, num_copies=2)
    for _ in range(500):  # 0.2 s
        u = pd(sim.gaps()) + sim.i_eq
        u[1] = sim.i_eq  # copy 1: no feedback, only the weight current
        sim.advance(u)
    assert not sim.touchdown[0] and sim.touchdown[1]
    dev = np.abs(sim.gaps()[0] - sim.s_eq[:N_POS] @ sim.Ts.T).max()
    assert dev < 1e-6  # settled back to the equilibrium within 1 um
    frozen = sim.state[1].copy()
    sim.advance(np.tile(sim.i_eq, (2, 1)))
    np.testing.assert_array_equal(sim.state[1], frozen)
    assert sim.radial_bearing_displacement()[1].max() >= P.touchdown_clearance


def test_unbalance_response_is_synchronous():
    speed = 6000.0
    sim = AMBSimulator(P, 1)
    sim.reset([0], None, speed, 5e-6)
    Y = _closed_loop_run(sim, 1500)[500:, 0, 0]  # settle 0.2 s, then 0.4 s
    spec = np.abs(np.fft.rfft(Y - Y.mean()))
    f = np.fft.rfftfreq(Y.size, sim.dt)
    assert f[np.argmax(spec)] == pytest.approx(speed / 60.0, abs=2 * (f[1] - f[0]))


def test_bad_parameters_name_the_culprit():
    with pytest.raises(ParameterError, match="air_gap"):
        AMBParams(air_gap=1.0)
    with pytest.raises(ParameterError, match="speed_rpm"):
        linearized_model(20000.0)
    with pytest.raises(ParameterError, match="substeps"):
        AMBSimulator(P, 1, substeps=0)
    with pytest.raises(ParameterError, match="plane"):
        plane_model("z")
    with pytest.raises(ParameterError, match="weight-compensation"):
        AMBParams(rotor_mass=5.0)
