"""PBSID-opt on closed-loop AMB data, plus unit checks of the identification toolbox.

Protocol (Balini et al. 2010, sec. IV): the env's internal decentralized controller keeps the
rotor levitated; a PRBS low-passed at 800 Hz is added to the currents of one plane (the
horizontal and the vertical plane in separate experiments: two env copies); data at 10 kHz,
FIR-decimated by 6 to 1.67 kHz (both u and y); 6 000 identification samples; sensor noise
0.2 um (in-band SNR about 37 dB, measured below). Truth: the linearisation
:func:`vibrogym.plants.amb.plane_linear_model`. Tolerances from issue 4.
"""

import numpy as np
import pytest
import scipy.signal

from vibrogym.baselines.amb_identified import closed_loop_records
from vibrogym.envs.amb import AMBSpindleCore
from vibrogym.errors import ParameterError, ShapeError
from vibrogym.identification.excitation import filtered_prbs, fir_decimate
from vibrogym.identification.pbsid import horizons, moesp, pbsid_opt, pole_spread, select_order
from vibrogym.plants.amb import AMBParams, plane_linear_model

FAST_HZ, DECIMATE, N_ID = 10000.0, 6, 6000
PLANES = {"x": (0, [0, 1]), "y": (1, [2, 3])}


@pytest.fixture(scope="module")
def closed_loop_data():
    U, Y, Y0, y_eq = closed_loop_records(AMBParams(), N_ID)
    data = {}
    for plane, (c, ax) in PLANES.items():
        dec = [fir_decimate(a[:, c, ax], DECIMATE)[40:] for a in (U, Y - y_eq, Y0 - y_eq)]
        data[plane] = dec
        data[plane + "_plain"] = [a[240::DECIMATE, c, ax] for a in (U, Y - y_eq)]
    return data


def _rigid(poles):
    r = poles[np.abs(poles) < 1000.0]
    return r[np.argsort(r.real)]


@pytest.mark.parametrize("plane", ["x", "y"])
def test_pbsid_closed_loop_order_rigid_poles_and_bending(closed_loop_data, plane):
    u, y, y0 = closed_loop_data[plane]
    snr_db = 10 * np.log10(np.var(y0) / np.var(y - y0))
    assert 30.0 < snr_db < 45.0  # the 30-45 dB band (measured about 37 dB)
    model = pbsid_opt(u, y, p=20, f=20, dt=DECIMATE / FAST_HZ)
    assert model.order == 8
    true = plane_linear_model(plane).poles()
    true_rigid = np.sort(true[np.abs(true) < 1000.0].real)
    est = _rigid(model.continuous_poles())
    assert est.size == 4
    assert np.all(np.abs(est.imag) < 1e-6)  # real poles
    assert np.array_equal(np.sign(est.real), np.sign(true_rigid))  # two unstable, two stable
    np.testing.assert_allclose(est.real, true_rigid, rtol=0.03)
    bend_true = np.abs(true[true.imag > 2000.0][0])
    bend = np.abs(model.continuous_poles())
    bend = bend[(bend > 2000.0) & (np.abs(model.continuous_poles().imag) > 2000.0)]
    assert bend.size == 2
    assert np.abs(bend / bend_true - 1).max() < 0.005


def test_plain_subsampling_breaks_the_rigid_poles(closed_loop_data):
    """Keeping every 6th sample without the anti-alias FIR (the issue-4 finding)."""
    u, y = closed_loop_data["x_plain"]
    model = pbsid_opt(u, y, p=20, f=20, order=8, dt=DECIMATE / FAST_HZ)
    est = _rigid(model.continuous_poles())
    true = plane_linear_model("x").poles()
    true_rigid = np.sort(true[np.abs(true) < 1000.0].real)
    # measured: real poles but biased by 7-11 % (the FIR-decimated data: < 0.3 %); the issue's
    # study saw complex rigid poles; either way the 3 % tolerance is lost
    err = np.abs(est.real / true_rigid - 1).max() if est.size == 4 else np.inf
    assert err > 0.05 or np.abs(est.imag).max() > 1.0


def test_pbsid_on_a_known_open_loop_system():
    """A random stable 4th-order system in open loop with white measurement noise."""
    rng = np.random.default_rng(0)
    poles = np.array([0.9 * np.exp(0.3j), 0.9 * np.exp(-0.3j), 0.6, -0.5])
    A = np.diag(poles.real)
    A[0, 1], A[1, 0] = 0.9 * np.sin(0.3), -0.9 * np.sin(0.3)
    B = rng.standard_normal((4, 1))
    C = rng.standard_normal((1, 4))
    u = rng.standard_normal(6000)
    x = np.zeros(4)
    y = np.zeros(6000)
    for k in range(6000):
        y[k] = C[0] @ x
        x = A @ x + B[:, 0] * u[k]
    y += 0.01 * y.std() * rng.standard_normal(6000)
    m = pbsid_opt(u, y, p=15, f=10)
    assert m.order == 4
    np.testing.assert_allclose(np.sort_complex(m.poles()), np.sort_complex(poles), atol=0.01)
    mo = moesp(u, y, f=10, order=4)
    np.testing.assert_allclose(np.sort_complex(mo.poles()), np.sort_complex(poles), atol=0.01)
    # the B, D estimates reproduce the frequency response
    w = np.linspace(0.1, 3.0, 7)
    Htrue = C @ np.linalg.solve(np.exp(1j * w)[:, None, None] * np.eye(4) - A, B)
    for model in (m, mo):
        H = model.C @ np.linalg.solve(np.exp(1j * w)[:, None, None] * np.eye(4) - model.A, model.B)
        np.testing.assert_allclose(H[:, 0, 0], Htrue[:, 0, 0], rtol=0.05)


def test_select_order_rule_and_excitation_helpers():
    sv = np.array([10.0, 9.0, 4.0, 3.5, 1.0, 0.9, 0.8])
    assert select_order(sv) == 4  # largest n with s_n / s_(n+1) > 2
    assert select_order(np.ones(5)) == 1
    w = filtered_prbs(20000, 10000.0, 800.0, amplitude=1.0, n_channels=2, seed=1)
    f, pxx = scipy.signal.welch(w[:, 0], fs=10000.0, nperseg=1024)
    assert pxx[f < 400].mean() > 100 * pxx[f > 2500].mean()  # low-passed at 800 Hz
    assert abs(np.corrcoef(w[:, 0], w[:, 1])[0, 1]) < 0.1
    # the FIR decimator keeps a slow sine (after its delay) and removes an aliasing one
    t = np.arange(12000) / 10000.0
    slow = np.sin(2 * np.pi * 50 * t)
    fast = np.sin(2 * np.pi * 3000 * t)
    d = fir_decimate(np.column_stack([slow, fast]), 6)
    assert d.shape == (2000, 2)
    assert np.std(d[100:, 0]) == pytest.approx(np.std(slow), rel=0.02)
    assert np.std(d[100:, 1]) < 0.01


def test_bad_input_is_rejected():
    with pytest.raises(ShapeError):
        pbsid_opt(np.zeros((100, 1)), np.zeros((90, 1)))
    with pytest.raises(ParameterError, match="too short"):
        pbsid_opt(
            np.random.default_rng(0).standard_normal(50),
            np.random.default_rng(1).standard_normal(50),
            p=20,
        )
    with pytest.raises(ParameterError, match="cutoff_hz"):
        filtered_prbs(100, 1000.0, 600.0)
    with pytest.raises(ParameterError, match="factor"):
        fir_decimate(np.zeros(10), 0)


@pytest.fixture(scope="module")
def white_excitation_data():
    """Issue 19's failing case: 0.03 A white-noise excitation (std per 10 kHz sample) on the
    horizontal currents, 4 seeds as 4 copies of one core, FIR-decimated as above."""
    seeds = (0, 1, 2, 3)
    n_fast = N_ID * DECIMATE + 240
    core = AMBSpindleCore(
        len(seeds),
        control_rate_hz=FAST_HZ,
        episode_length_s=10.0,
        sensor_noise_m=0.2e-6,
        scenario={"start_offset_std": 0.0},
    )
    core.reset_copies(np.arange(len(seeds)), [np.random.default_rng(100 + s) for s in seeds], None)
    w = 0.03 * np.stack(
        [np.random.default_rng(200 + s).standard_normal((n_fast, 2)) for s in seeds], axis=1
    )
    y_eq = core.sim.s_eq[:6] @ core.sim.Ts.T
    U = np.zeros((n_fast, len(seeds), 2))
    Y = np.zeros((n_fast, len(seeds), 2))
    action = np.zeros((len(seeds), 4))
    rng = np.random.default_rng(300)
    for k in range(n_fast):
        Y[k] = core.observe()[:, :2]
        action[:, :2] = w[k] / core.params.current_limit
        core.step(action, rng.standard_normal((len(seeds), 8)))
        U[k] = core.command[:, :2]
    assert not core.sim.touchdown.any()
    return [
        (fir_decimate(U[:, i], DECIMATE)[40:], fir_decimate(Y[:, i] - y_eq[:2], DECIMATE)[40:])
        for i in range(len(seeds))
    ]


def test_stabilised_order_rule_finds_8_where_the_gap_rule_loses_the_amplifiers(
    white_excitation_data,
):
    """With 0.03 A white excitation the amplifier pair's gap is weak (here s8 / s9 = 1.86-2.09
    over the 4 seeds): the issue-4 gap rule (> 2) picks 6 on 3 of them, the
    stabilisation-diagram rule (gap > 1.5 whose order-8 poles agree over p = 12, 16, 20, 24
    within 0.15) picks 8 on every seed (the 8-seed table in docs/amb.md: 8/8 vs 0/8)."""
    gap_orders, ratios = [], []
    for u, y in white_excitation_data:
        model = pbsid_opt(u, y, p=20, f=20, dt=DECIMATE / FAST_HZ)
        sv = model.singular_values
        ratios.append(sv[7] / sv[8])
        gap_orders.append(pbsid_opt(u, y, p=20, f=20, dt=DECIMATE / FAST_HZ, rule="gap").order)
        assert model.order == 8, (model.order, ratios)
    assert gap_orders.count(6) >= 3


def test_stabilisation_helpers():
    assert horizons(20) == [20, 12, 16, 24]
    assert horizons(2) == [2]  # one horizon: every candidate counts as stabilised
    z = np.array([0.5, 0.9 + 0.1j, 0.9 - 0.1j])
    assert pole_spread(z, [z, z[::-1]]) == 0.0
    assert pole_spread(z, [z + 0.01]) == pytest.approx(0.01 / abs(1 - z[1]))  # worst pole
    with pytest.raises(ParameterError):
        pbsid_opt(np.zeros((100, 1)), np.zeros((100, 1)), rule="aic")
