"""The beam LQG study (vibrogym.evaluation.beam_study), its CLI command, and rate feedback."""

import argparse
from dataclasses import replace

import control
import gymnasium as gym
import numpy as np
import pytest

import vibrogym
from vibrogym import baselines
from vibrogym.baselines.structural import sampled_plant
from vibrogym.commands import beam_study as cmd
from vibrogym.evaluation import beam_study as bs
from vibrogym.plants import beam as plant
from vibrogym.plants.linear import DiscreteModel

ENV_ID = "vibrogym/ViscoelasticBeam-v1"


@pytest.fixture(scope="module")
def env():
    return gym.make(ENV_ID, episode_length_s=1.0, cost_output="strain")


@pytest.mark.parametrize("cost_output", ["strain", "tip"])
def test_lqg_gain_is_python_controls_dlqr_on_the_sampled_model(cost_output):
    """The study's LQR gain equals control.dlqr on the sampled design model with the weight
    on the env's performance output (strain, or tip deflection after the step)."""
    env = gym.make(ENV_ID, cost_output=cost_output)
    ctrl = bs.design_lqg(env, "method1", 0.1)
    u = env.unwrapped
    d = u.design_model(model="method1", coordinates="model").discretize(u.dt)
    A, B, C, _ = bs.augmented_design(d)
    p = u.design_model(model="method1", all_outputs=True, coordinates="model").discretize(u.dt)
    row = 0 if cost_output == "strain" else 2
    Cz = np.hstack([p.C[row : row + 1], p.D[row : row + 1]])  # [x, u[k-1]] (method1: F = 0)
    if cost_output == "strain":
        np.testing.assert_allclose(Cz, C)
    Q, R = u.cost_weights()
    Qx = Cz.T @ Q @ Cz
    K, _, _ = control.dlqr(A, B, (Qx + Qx.T) / 2, R, method="scipy")
    np.testing.assert_allclose(ctrl.K, K, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("model,r2", [("method1", 1.0), ("method2", 0.01)])
def test_frequency_evaluation_matches_python_control(env, model, r2):
    """The study's closed-loop peak attenuations (hand-written sensitivity formula on
    frequency responses) equal those of the closed loop that python-control builds
    (``control.feedback`` of the two-input sampled simulation model with the controller,
    then its frequency response) to 0.01 dB; the loop is stable on it."""
    u = env.unwrapped
    dt = u.dt
    peaks = plant.resonance_peaks(plant.DEFAULT_PARAMS, 3)
    omega = np.unique(np.concatenate([wk * np.linspace(0.85, 1.15, 121) for wk in peaks]))
    sim = plant.simulation_model(plant.DEFAULT_PARAMS)
    ctrl = bs.design_lqg(env, model, r2)
    fe = bs.frequency_evaluation(
        ctrl,
        u.design_model(model=model, coordinates="model"),
        bs.sampled_channels(sim, dt),
        omega,
        dt,
        peaks,
    )
    d = sim.discretize(dt)
    scale = np.array([1e6, 1.0])[:, None]  # [strain (microstrain), tip (m)]
    two = sampled_plant(
        DiscreteModel(
            d.Ad,
            np.hstack([d.Bd, d.Ed]),
            d.Ed,
            scale * d.C[[0, 2]],
            scale * np.hstack([d.D, d.F])[[0, 2]],
            scale * d.F[[0, 2]],
            dt,
        )
    )
    two = control.ss(
        two.A, two.B[:, :2], two.C, two.D[:, :2], dt, inputs=["u", "d"], outputs=["strain", "tip"]
    )
    K = control.ss(*ctrl.realization(), dt, inputs=["strain"], outputs=["u"])
    loop = control.interconnect([two, K], inplist=["d"], outlist=["strain", "tip"])
    assert np.abs(loop.poles()).max() < 1.0
    closed = loop(np.exp(1j * omega * dt))[:, 0, :]  # (2 outputs, k) from d
    opened = two(np.exp(1j * omega * dt))[:, 1, :]
    for j, key in enumerate(("attenuation_db", "tip_attenuation_db")):
        att = [
            20 * np.log10(np.abs(opened[j, sel]).max() / np.abs(closed[j, sel]).max())
            for sel in (np.abs(omega / wk - 1) <= 0.15 for wk in peaks)
        ]
        np.testing.assert_allclose(fe[key], att, atol=0.01)


@pytest.fixture(scope="module")
def study():
    """The thesis's study (strain cost, Models 1 and 2, R2 in {1, 0.1, 0.01}), short
    episodes (the findings guarded below are frequency-domain ones)."""
    rows, open_row = bs.run_study(
        ("method1", "method2"), bs.R2_VALUES, episode_length_s=1.0, n_freq=600
    )
    return {(r.model, r.r2): r for r in rows}, open_row


def test_model1_attenuates_all_three_peaks_model2_only_the_first(study):
    """Thesis 5.3.2: controllers on Model 1 "suppress the three first resonance peaks
    significantly, while the latter ones only suppress the first peak to any larger degree".
    Measured (strain, dB): Model 1 33/17/8, 43/26/16, 51/35/22; Model 2 33/2/-7, 43/7/-26,
    52/25/-5 for R2 = 1, 0.1, 0.01. Model 2's third peak is amplified at every R2."""
    rows, _ = study
    for r2 in bs.R2_VALUES:
        m1, m2 = rows["method1", r2], rows["method2", r2]
        assert min(m1.attenuation_db) > 5.0 and m1.attenuation_db[0] > 30.0
        assert m2.attenuation_db[0] > 30.0 and m2.attenuation_db[2] < 0.0
        assert m1.attenuation_db[1] > m2.attenuation_db[1] + 8.0
        assert m1.attenuation_db[2] > m2.attenuation_db[2] + 10.0


def test_robustness_test_separates_the_models(study):
    """Thesis 5.3.2: |T Delta| < 1 holds for Model 1 and fails for Model 2. Measured: Model 2
    fails at every R2 (1.7, 2.5, 2.9), at its misplaced second mode (107 rad/s; its peak is
    6.5 % off); Model 1 passes at R2 = 1 and 0.1 (0.21, 0.61) -- by a factor 5, not "by
    several orders of magnitude" -- and fails at R2 = 0.01 (1.4) at the fourth mode
    (514 rad/s), which no order-6 model contains. Small-gain theorem: every design that
    passes is stable on the simulation model."""
    rows, _ = study
    for r2 in bs.R2_VALUES:
        m2 = rows["method2", r2]
        assert m2.rs > 1.0 and abs(m2.rs_omega / 106.5 - 1) < 0.05
    assert rows["method1", 1.0].rs < 0.5 and rows["method1", 0.1].rs < 1.0
    m1 = rows["method1", 0.01]
    assert m1.rs > 1.0 and abs(m1.rs_omega / 514.0 - 1) < 0.03
    for r in rows.values():
        assert r.rs >= 1.0 or r.sim_radius < 1.0


def test_tip_cost_damps_the_first_mode_robustly(study):
    """The env's default cost (tip deflection) on Method 1, R2 = 1: tip peak 1 attenuated by
    16 dB (the strain design: 2 dB), robust (max |T Delta| 0.03) but with a higher
    sensitivity peak than the strain design (max |S| 7.6 vs 2.3 dB): thesis 5.3.1's
    deflection design was "not at all satisfying"; here it damps, at some robustness cost."""
    rows, _ = study
    tip, _ = bs.run_study(("method1",), (1.0,), cost_output="tip", episode_length_s=1.0, n_freq=600)
    tip, strain = tip[0], rows["method1", 1.0]
    assert tip.tip_attenuation_db[0] > 12.0 > 4.0 > strain.tip_attenuation_db[0]
    assert tip.rs < 0.1 and tip.sim_radius < strain.sim_radius
    assert tip.s_peak_db > strain.s_peak_db + 3.0


def test_study_table(study):
    rows, open_row = study
    table = bs.format_table(list(rows.values()), open_row, markdown=True)
    assert table.count("\n") == 8 and "method2" in table and "max\\|T Delta\\|" in table


def test_plant_summary_shape():
    """The reference responses' shape (docs/beam.md): G_u peaks 13.2, 12.9, 10.8 dB over its
    static gain, each followed by an anti-resonance (20, 123, 315 rad/s); the fourth mode
    hardly actuated (the patch pair's slope difference nearly vanishes for it)."""
    s = bs.plant_summary()
    np.testing.assert_allclose(s["gu_peak_db"], [13.2, 12.9, 10.8], atol=0.2)
    assert np.all(s["gu_antiresonance_db"][-3:] < -10.0)
    assert np.all(np.diff(np.r_[s["peaks"], 350.0]) > 0) and s["peaks"][2] < 300.0
    # peak-to-static ratio of G_u (the measure of feedthrough dominance): 4.6
    assert 10 ** (s["gu_peak_db"].max() / 20) > 4.0
    # the patch span: the fourth mode's G_u peak is below the static level on [5, 155] mm
    # (measured -1.9 dB) but 6.7 dB above it on [5, 105] mm; the old 0.5 mm pair on
    # [5, 55] mm gave 1.7 / 1.6 / 2.1 dB (peak-to-static ratio 1.21)
    assert bs.plant_summary(n_peaks=4)["gu_peak_db"][3] < 0.0
    p100 = replace(plant.DEFAULT_PARAMS, patch_end=0.105)
    assert bs.plant_summary(p100, n_peaks=4)["gu_peak_db"][3] > 5.0
    old = replace(plant.DEFAULT_PARAMS, patch_thickness=0.5e-3, patch_end=0.055)
    np.testing.assert_allclose(bs.plant_summary(old)["gu_peak_db"], [1.7, 1.6, 2.1], atol=0.2)


def test_cli_command_prints_the_table(capsys):
    parser = argparse.ArgumentParser(prog="vibrogym")
    cmd.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        [
            "beam-study",
            "--models",
            "subspace",
            "--r2",
            "0.1",
            "--episode-length-s",
            "0.5",
            "--n-freq",
            "200",
        ]
    )
    assert cmd.run(args) == 0
    out = capsys.readouterr().out
    assert "subspace" in out and "max|T Delta|" in out and "open loop" in out


def test_rate_feedback_on_both_structures():
    """Collocated rate feedback: the gain chosen on the design model (with its 9.5 dB gain
    margin) also gives a stable loop with the beam's simulation model and helps in the env
    (measured return -0.180 vs -0.197 open loop over 5 s, seed 1)."""
    env = gym.make(ENV_ID, episode_length_s=2.0)
    ctrl = baselines.make("rate_feedback", env)
    dt = env.unwrapped.dt
    d = plant.simulation_model(plant.DEFAULT_PARAMS).discretize(dt)
    sim = sampled_plant(
        DiscreteModel(d.Ad, d.Bd, d.Ed, 1e6 * d.C[:1], 1e6 * d.D[:1], 1e6 * d.F[:1], dt)
    )
    assert np.abs(control.feedback(sim, ctrl.as_statespace(), sign=+1).poles()).max() < 1.0
    r = vibrogym.rollout(env, ctrl, seed=1).episode_return
    r0 = vibrogym.rollout(env, baselines.make("open_loop", env), seed=1).episode_return
    assert r > r0
    il = gym.make("vibrogym/InvertedL-v1")
    assert baselines.make("rate_feedback", il).G.shape == (2, 2)
