"""Metrics on signals with known answers (vibrogym.scoring.metrics).

Every expected value here is computed independently of the implementation: closed-form
decay times of a damped oscillator, amplitudes of synthesised sinusoids, and textbook loop
margins.
"""

import math

import control
import numpy as np
import pytest

from vibrogym.errors import ParameterError, ShapeError
from vibrogym.scoring import metrics as M


def damped(fs, f, zeta, seconds, phase=0.0, amp=1.0):
    """amp * exp(-zeta w t) cos(w_d t + phase): the free response of one mode."""
    w = 2 * math.pi * f
    t = np.arange(int(round(seconds * fs))) / fs
    return amp * np.exp(-zeta * w * t) * np.cos(w * math.sqrt(1 - zeta**2) * t + phase)


# --------------------------------------------------------------------------- settling time
@pytest.mark.parametrize(
    "fs, f, zeta",
    [
        (1000.0, 10.0, 0.02),
        (200.0, 29.14, 0.01),  # inverted-L mode 1 (2 g) at the paper's 200 Hz rate
        (200.0, 74.24, 0.01),  # mode 2: under 3 samples per period
        (10000 / 6, 300.0, 0.02),  # AMB rate (10 kHz / 6)
        (5000.0, 50.0, 0.005),
    ],
)
@pytest.mark.parametrize("band", [0.02, 0.05])
def test_damped_sinusoid_settles_at_closed_form_time_within_one_sample(fs, f, zeta, band):
    # Envelope exp(-zeta w t) reaches band at t = ln(1/band) / (zeta w) (issue 7's test).
    exact = math.log(1 / band) / (zeta * 2 * math.pi * f)
    y = damped(fs, f, zeta, 1.4 * exact)
    ts = M.settling_time(y, fs, band=band)
    # The first sample inside the band for good lies in [exact, exact + 1/fs).
    assert exact - 1e-9 <= ts < exact + 1 / fs


def test_settling_time_is_measured_from_the_excitation_end():
    fs, f, zeta = 1000.0, 10.0, 0.02
    exact = math.log(50) / (zeta * 2 * math.pi * f)
    forced = 0.7 * np.sin(2 * math.pi * 3.0 * np.arange(500) / fs)  # 0.5 s of excitation
    y = np.concatenate([forced, damped(fs, f, zeta, 1.4 * exact)])
    assert abs(M.settling_time(y, fs, start_time=0.5) - exact) < 1 / fs
    # Counted from t = 0 instead, the large forced part dominates: a different answer.
    assert M.settling_time(y, fs) > exact + 0.4


def test_sine_start_is_judged_against_its_first_crest():
    fs, f, zeta = 1000.0, 10.0, 0.02
    w = 2 * math.pi * f
    wd, sigma = w * math.sqrt(1 - zeta**2), zeta * w
    y = damped(fs, f, zeta, 5.0, phase=-math.pi / 2)  # exp(-sigma t) sin(wd t)
    t_crest = math.atan(wd / sigma) / wd  # first maximum of the response
    expected = t_crest + math.log(50) / sigma
    assert abs(M.settling_time(y, fs) - expected) <= 2 / fs


def test_mimo_settling_time_is_the_worst_sensor():
    fs, f = 1000.0, 10.0
    slow, fast = damped(fs, f, 0.01, 8.0), damped(fs, f, 0.04, 8.0, amp=5.0)
    y = np.stack([fast, slow], axis=1)
    per = M.settling_time(y, fs, per_channel=True)
    expected = [math.log(50) / (z * 2 * math.pi * f) for z in (0.04, 0.01)]
    np.testing.assert_allclose(per, expected, atol=1 / fs)
    assert M.settling_time(y, fs) == per.max()


def test_undamped_growing_and_diverged_signals_did_not_settle():
    fs = 1000.0
    t = np.arange(5000) / fs
    sine = np.sin(2 * math.pi * 10 * t)
    assert M.settling_time(sine, fs) == math.inf
    assert M.settling_time(sine[:-25], fs) == math.inf  # cut at a zero crossing
    assert M.settling_time(np.exp(0.5 * t) * sine, fs) == math.inf
    assert M.settling_time(t, fs) == math.inf
    diverged = damped(fs, 10.0, 0.05, 5.0)
    diverged[-100:] = np.inf
    assert M.settling_time(diverged, fs) == math.inf


def test_noise_above_the_band_means_not_settled_and_below_it_does_not_matter():
    fs, f, zeta = 1000.0, 10.0, 0.02
    y = damped(fs, f, zeta, 5.0)
    exact = math.log(50) / (zeta * 2 * math.pi * f)
    rng = np.random.default_rng(0)
    for _ in range(5):  # floor 3 % of the peak > 2 % band: never "settled" by luck
        assert M.settling_time(y + 0.03 * rng.standard_normal(y.size), fs) == math.inf
    ts = M.settling_time(y + 1e-4 * rng.standard_normal(y.size), fs)
    assert abs(ts - exact) < 0.01


def test_monotone_decay_settles_only_when_seen_inside_the_band():
    fs = 100.0
    t = np.arange(1000) / fs  # 10 s of exp(-t): enters the 2 % band at ln 50 = 3.91 s
    assert abs(M.settling_time(np.exp(-t), fs) - math.log(50)) < 1 / fs
    # Entering at 3.91 s of a 5 s record it has not been seen staying as long as its descent.
    assert M.settling_time(np.exp(-t[:500]), fs) == math.inf
    assert M.settling_time(np.zeros(10), fs) == 0.0


def test_max_envelope_is_early_by_up_to_half_a_period():
    fs, f, zeta = 1000.0, 10.0, 0.02
    exact = math.log(50) / (zeta * 2 * math.pi * f)
    y = damped(fs, f, zeta, 1.4 * exact)
    ts = M.settling_time(y, fs, method="max")
    assert exact - 0.5 / f <= ts <= exact + 1 / fs


def test_settling_time_rejects_bad_arguments():
    y = damped(100.0, 5.0, 0.05, 2.0)
    with pytest.raises(ParameterError, match="band"):
        M.settling_time(y, 100.0, band=1.5)
    with pytest.raises(ParameterError, match="start_time"):
        M.settling_time(y, 100.0, start_time=3.0)
    with pytest.raises(ParameterError, match="method"):
        M.settling_time(y, 100.0, method="hilbert")
    with pytest.raises(ShapeError):
        M.settling_time(np.zeros((3, 2, 2)), 100.0)


# --------------------------------------------------------------------------- spectra
def two_sensor_signal(fs=200.0, n=1024):
    """Two sensors, two modes (the inverted-L's 29.14 and 74.24 Hz), known amplitudes."""
    t = np.arange(n) / fs
    s1, s2 = (np.sin(2 * math.pi * f * t) for f in (29.14, 74.24))
    c1, c2 = (np.cos(2 * math.pi * f * t + 0.4) for f in (29.14, 74.24))
    amps = np.array([[0.3, 0.04], [0.05, 0.2]])  # [mode, sensor]
    y = np.stack([amps[0, 0] * s1 + amps[1, 0] * c2, amps[0, 1] * c1 + amps[1, 1] * s2], 1)
    return y, amps


def test_modal_amplitude_of_sinusoids_is_their_amplitude_in_db():
    y, amps = two_sensor_signal()
    expected = 20 * np.log10(amps)
    # Rectangular window, zero-padded periodogram: scalloping < 0.06 dB, plus sidelobe
    # leakage between the modes (the 0.04 component sits 45 Hz from a 0.2 one).
    got = M.modal_amplitude_db(y, 200.0, [29.14, 74.24])
    assert got.shape == (2, 2)
    np.testing.assert_allclose(got, expected, atol=0.15)
    # Flat-top window, Welch averaging: amplitude-accurate to 0.01 dB.
    got = M.modal_amplitude_db(y, 200.0, [29.14, 74.24], window="flattop", nperseg=256)
    np.testing.assert_allclose(got, expected, atol=0.01)


def test_psd_scaling_matches_parseval_for_the_rectangular_window():
    # One-sided PSD peak of A sin at a bin centre: (A^2 / 2) * N / fs  (unit^2 / Hz).
    fs, n, a = 100.0, 1000, 0.7
    t = np.arange(n) / fs
    y = a * np.sin(2 * math.pi * 12.5 * t)
    got = M.modal_amplitude_db(y, fs, [12.5], scaling="psd")
    assert got[0, 0] == pytest.approx(10 * math.log10(a**2 / 2 * n / fs), abs=1e-6)


def test_modal_attenuation_of_scaled_sinusoids():
    y, _ = two_sensor_signal()
    closed = y * np.array([0.1, 1 / 3])
    att = M.modal_attenuation(y, closed, 200.0, [29.14, 74.24])
    np.testing.assert_allclose(att, [[20.0, 20 * math.log10(3)]] * 2, atol=1e-9)


@pytest.mark.parametrize("z_open, z_closed", [(0.01, 0.05), (0.005, 0.02)])
def test_added_damping_attenuates_the_resonance_peak_by_the_damping_ratio(z_open, z_closed):
    # The spectrum of exp(-zeta w t) cos(w_d t) peaks at about 1 / (2 zeta w), so raising
    # the damping from z1 to z2 attenuates the mode by 20 log10(z2 / z1) dB.
    fs, f = 1000.0, 10.0
    seconds = 12 / (z_open * 2 * math.pi * f)
    y_open, y_closed = damped(fs, f, z_open, seconds), damped(fs, f, z_closed, seconds)
    att = M.modal_attenuation(y_open, y_closed, fs, [f])
    assert att[0, 0] == pytest.approx(20 * math.log10(z_closed / z_open), abs=0.1)


def test_modal_amplitude_errors_name_the_problem():
    y, _ = two_sensor_signal()
    with pytest.raises(ParameterError, match=r"mode_freqs\[1\]"):
        M.modal_amplitude_db(y, 200.0, [29.14, 150.0])  # above Nyquist
    with pytest.raises(ParameterError, match="no spectral line"):
        M.modal_amplitude_db(y[:16], 200.0, [29.14], rel_band=0.01)
    with pytest.raises(ShapeError, match="same shape"):
        M.modal_attenuation(y, y[:-1], 200.0, [29.14])
    bad = y.copy()
    bad[5, 1] = np.nan
    got = M.modal_amplitude_db(bad, 200.0, [29.14])
    assert np.isnan(got[0, 1]) and np.isfinite(got[0, 0])


# --------------------------------------------------------------------------- amplitudes
def test_rms_peak_and_actuator_stats():
    t = np.arange(1000) / 1000.0
    y = np.stack([2.0 * np.sin(2 * math.pi * 5 * t), np.full(t.size, -0.5)], 1)
    np.testing.assert_allclose(M.rms(y), [2 / math.sqrt(2), 0.5], rtol=1e-12)
    np.testing.assert_allclose(M.peak(y), [2.0, 0.5], rtol=1e-6)
    u = np.array([[0.0, 220.0], [-220.0, 10.0], [100.0, -220.0], [0.0, 0.0]])
    st = M.actuator_stats(u, 220.0)
    np.testing.assert_allclose(st["peak"], [220.0, 220.0])
    np.testing.assert_allclose(st["rms"], np.sqrt((u**2).mean(0)))
    np.testing.assert_allclose(st["saturated_fraction"], [0.25, 0.5])
    assert st["saturated_fraction_any"] == 0.75
    st = M.actuator_stats(u, [300.0, 220.0])  # per-actuator limits
    np.testing.assert_allclose(st["saturated_fraction"], [0.0, 0.5])
    with pytest.raises(ShapeError):
        M.actuator_stats(u, [1.0, 2.0, 3.0])
    with pytest.raises(ParameterError):
        M.actuator_stats(u, 0.0)


def test_lq_cost_is_the_negative_return():
    assert M.lq_cost([-1.0, -2.5, -0.5]) == 4.0
    assert M.lq_cost(np.zeros(3)) == 0.0


# --------------------------------------------------------------------------- linear loops
def test_siso_margins_match_textbook_values():
    # L = 1 / (s (s + 1)^2): phase -180 deg at w = 1 where |L| = 1/2, so gm = 2 (6.02 dB).
    m = M.stability_margins(control.tf([1], [1, 2, 1, 0]))
    assert m["gain_margin_db"] == pytest.approx(20 * math.log10(2), abs=1e-6)
    assert m["phase_crossover_rad_s"] == pytest.approx(1.0, abs=1e-6)
    assert m["closed_loop_stable"] == 1.0
    # L = 1 / (s (s + 1)): |L| = 1 at w^2 = (sqrt 5 - 1) / 2, pm = 90 deg - atan(w).
    wc = math.sqrt((math.sqrt(5) - 1) / 2)
    m = M.stability_margins(control.tf([1], [1, 1, 0]))
    assert m["gain_crossover_rad_s"] == pytest.approx(wc, abs=1e-6)
    assert m["phase_margin_deg"] == pytest.approx(90 - math.degrees(math.atan(wc)), abs=1e-4)
    assert m["gain_margin_db"] == math.inf
    # Gain 4 on the first loop: gm < 1, the closed loop is unstable.
    m = M.stability_margins(4 * control.tf([1], [1, 2, 1, 0]))
    assert m["closed_loop_stable"] == 0.0 and m["gain_margin_db"] < 0


def test_mimo_loop_at_a_time_margins_on_a_triangular_loop():
    # With L = [[L1, c], [0, L2]] breaking loop 0 leaves L1 (nothing feeds back through c)
    # and breaking loop 1 leaves L2: the per-channel margins equal the SISO ones.
    l1 = control.tf([1], [1, 2, 1, 0])
    l2 = control.tf([1], [1, 1, 0])
    c = control.tf([0.5], [1, 3])
    z = control.tf([0], [1], 0)
    loop = control.ss(control.combine_tf([[l1, c], [z, l2]]))
    m = M.stability_margins(loop)
    s1, s2 = M.stability_margins(l1), M.stability_margins(l2)
    assert m["gain_margin_db_ch0"] == pytest.approx(s1["gain_margin_db"], abs=1e-5)
    assert m["phase_margin_deg_ch1"] == pytest.approx(s2["phase_margin_deg"], abs=1e-4)
    assert m["gain_margin_db"] == pytest.approx(s1["gain_margin_db"], abs=1e-5)
    worst_pm = min(s1["phase_margin_deg"], s2["phase_margin_deg"])  # L1's 21.4 deg
    assert m["phase_margin_deg"] == pytest.approx(worst_pm, abs=1e-4)
    assert m["closed_loop_stable"] == 1.0
    # For a diagonal loop min_w sigma_min(I + L) is the smaller SISO distance to -1
    # (to the accuracy of the frequency grid).
    diag = control.ss(control.combine_tf([[l1, z], [z, l2]]))
    md = M.stability_margins(diag)
    smallest = min(s1["stability_margin"], s2["stability_margin"])
    assert md["return_difference_min_sv"] == pytest.approx(smallest, rel=1e-3)


def test_closed_loop_stable_continuous_discrete_and_systems():
    assert M.closed_loop_stable([-1 + 2j, -1 - 2j, -0.1])
    assert not M.closed_loop_stable([-1.0, 1e-9])
    assert M.closed_loop_stable([0.5, -0.9 + 0.1j], dt=0.01)
    assert not M.closed_loop_stable([1.0001], dt=0.01)
    assert not M.closed_loop_stable([-0.5], margin=1.0)
    sys = control.c2d(control.ss(control.tf([1], [1, 2, 1])), 0.01)
    assert M.closed_loop_stable(sys)
    assert not M.closed_loop_stable(control.ss(control.tf([1], [1, -1])))


# --------------------------------------------------------------------------- episode row
def test_episode_metrics_row_agrees_with_the_individual_metrics():
    fs = 200.0
    y_open, _ = two_sensor_signal(fs)
    y_open = y_open * np.exp(-np.arange(y_open.shape[0]) / fs)[:, None]
    y = 0.5 * y_open
    u = np.clip(np.sin(np.arange(y.shape[0]) / 7.0)[:, None] * [1.2, 0.3], -1, 1)
    r = -np.ones(y.shape[0])
    row = M.episode_metrics(
        y,
        u,
        r,
        fs,
        mode_freqs=[29.14, 74.24],
        open_loop_outputs=y_open,
        output_names=["sensor 1", "sensor 2"],
    )
    assert all(isinstance(v, float) for v in row.values())
    assert row["lq_cost"] == y.shape[0]
    assert row["duration_s"] == y.shape[0] / fs
    assert row["settling_time_s"] == M.settling_time(y, fs)
    assert row["rms_sensor_1"] == pytest.approx(M.rms(y)[0])
    assert row["peak_sensor_2"] == pytest.approx(M.peak(y)[1])
    assert row["u_peak"] == 1.0 and row["u_peak_u2"] == pytest.approx(0.3, abs=1e-3)
    assert 0 < row["u_saturated_fraction"] == row["u_saturated_fraction_u1"] < 1
    assert row["u_saturated_fraction_u2"] == 0.0
    for k in (1, 2):
        for s in ("sensor_1", "sensor_2"):
            assert row[f"mode{k}_attenuation_db_{s}"] == pytest.approx(20 * math.log10(2))
    amp = M.modal_amplitude_db(y, fs, [29.14, 74.24])
    assert row["mode2_amplitude_db_sensor_1"] == amp[1, 0]
    with pytest.raises(ShapeError):
        M.episode_metrics(y, u, r, fs, mode_freqs=[29.14], open_loop_outputs=y_open[:10])


def test_episode_metrics_settling_not_applicable_when_excited_to_the_end():
    """Random forcing up to the last sample leaves no free response: NaN, not a number
    that looks good and not an error."""
    from vibrogym.scoring.metrics import episode_metrics

    fs = 100.0
    y = np.random.default_rng(0).standard_normal((200, 2))
    m = episode_metrics(y, np.zeros((200, 1)), -np.ones(200), fs, excitation_end_s=2.0)
    assert math.isnan(m["settling_time_s"]) and math.isnan(m["settling_time_s_y1"])
    assert m["lq_cost"] == pytest.approx(200.0)


# --------------------------------------------------------------------------- step disturbances (issue 19)
def test_settling_of_a_step_response_is_into_the_band_around_the_new_steady_state():
    """Step response of w_n^2 / (s^2 + 2 zeta w_n s + w_n^2) (zeta = 0.1, 5 Hz), step at
    0.2 s on top of a zero record: settles ln(1 / band) / (zeta w_n) after the step, within
    two samples (the crests of |y - 1| lie at t = k pi / w_d and are exactly
    e^{-zeta w_n t}, the step size 1 is the peak); judged around zero (the old definition)
    it never settles."""
    fs, zeta, wn, t0 = 2000.0, 0.1, 2 * np.pi * 5.0, 0.2
    t = np.arange(int(4.0 * fs)) / fs
    tau = np.maximum(t - t0, 0.0)
    wd, sig = wn * np.sqrt(1 - zeta**2), zeta * wn
    y = np.where(
        t >= t0, 1 - np.exp(-sig * tau) * (np.cos(wd * tau) + sig / wd * np.sin(wd * tau)), 0.0
    )
    expected = math.log(1 / 0.02) / sig
    assert abs(M.settling_time(y, fs, start_time=t0) - expected) <= 2 / fs
    assert (
        abs(M.settling_time(-3e-5 * y, fs, start_time=t0, reference="final") - expected) <= 2 / fs
    )
    assert M.settling_time(y, fs, start_time=t0, reference="zero") == math.inf


def test_settling_floor_ignores_a_channel_the_excitation_does_not_reach():
    """A channel with only stationary noise never settles into 2 % of its own peak; under an
    absolute floor above the noise it counts as settled at once (AMB: 1 um floor, the
    horizontal gaps under a vertical force step move 0.5 um from sensor noise)."""
    fs = 1000.0
    rng = np.random.default_rng(0)
    t = np.arange(2000) / fs
    y = np.column_stack([np.exp(-5 * t) * np.cos(60 * t), 1e-3 * rng.standard_normal(t.size)])
    assert M.settling_time(y, fs) == math.inf
    per = M.settling_time(y, fs, floor=[0.0, 5e-3], per_channel=True)
    assert per[1] == 0.0 and abs(per[0] - math.log(50) / 5) < 0.05
    with pytest.raises(ParameterError):
        M.settling_time(y, fs, floor=-1.0)
    with pytest.raises(ParameterError):
        M.settling_time(y, fs, reference="mean")


def test_amb_force_step_settles_with_every_classical_controller():
    """Issue 19: on force_step every controller "did not settle". With the new steady state
    and the env's 1 um floor the rig PD settles in 0.059 s (seed 0; 44 um offset kept), pid
    and hinf in 0.070 / 0.072 s (measured, 1 s episodes, seeds 0-1)."""
    import gymnasium as gym

    import vibrogym
    from vibrogym import baselines
    from vibrogym.scoring.episode import score_episode

    for name, lo, hi in (("open_loop", 0.04, 0.08), ("pid", 0.05, 0.09)):
        env = gym.make("vibrogym/AMBSpindle-v1", scenario="force_step", episode_length_s=0.5)
        ep = vibrogym.rollout(env, baselines.make(name, env), seed=0)
        ts = score_episode(ep, env)["settling_time_s"]
        assert lo < ts < hi, (name, ts)


def test_the_former_module_name_names_the_same_metrics():
    """``vibrogym.evaluation.metrics`` (the metrics' home before they moved below the agents)
    and the package-level names of ``vibrogym.evaluation`` are :mod:`vibrogym.scoring.metrics`'s
    objects, not copies."""
    import vibrogym.evaluation as E
    from vibrogym.evaluation import metrics as old

    assert old.__all__ == M.__all__
    assert all(getattr(old, name) is getattr(M, name) for name in M.__all__)
    assert E.settling_time is M.settling_time and E.episode_metrics is M.episode_metrics
