"""The beam LQG study (vibrogym.evaluation.beam_study), its CLI command, and rate feedback."""

import argparse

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

ENV_ID = "vibrogym/ViscoelasticBeam-v0"


@pytest.fixture(scope="module")
def env():
    return gym.make(ENV_ID, episode_length_s=1.0)


@pytest.fixture(scope="module")
def sim_strain(env):
    """The simulation model sampled as the env does, strain (microstrain) from u and from d."""
    dt = env.unwrapped.dt
    d = plant.simulation_model(plant.DEFAULT_PARAMS).discretize(dt)
    C, D, F = 1e6 * d.C[:1], 1e6 * d.D[:1], 1e6 * d.F[:1]
    return (sampled_plant(DiscreteModel(d.Ad, d.Bd, d.Ed, C, D, F, dt)),
            sampled_plant(DiscreteModel(d.Ad, d.Ed, d.Bd, C, F, D, dt)))


def test_lqg_gain_is_python_controls_dlqr_on_the_sampled_model(env):
    ctrl = bs.design_lqg(env, "method1", 0.1)
    u = env.unwrapped
    design = u.design_model(model="method1", coordinates="model")
    A, B, C, _ = bs.augmented_design(design.discretize(u.dt))
    Q, R = u.cost_weights()
    K, _, _ = control.dlqr(A, B, C.T @ Q @ C, R, method="scipy")
    np.testing.assert_allclose(ctrl.K, K, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("model,r2", [("method1", 1.0), ("method2", 0.01)])
def test_frequency_evaluation_matches_the_exact_sampled_loop(env, sim_strain, model, r2):
    """With the (state-space) simulation model as the "true" plant, the study's
    approximation (nominal discrete loop times the continuous relative error) gives the
    attenuation at the three peaks of the exact sampled loop within 1 dB (measured 0.6 dB
    at most); the loop is stable on it."""
    u = env.unwrapped
    dt = u.dt
    peaks = plant.resonance_peaks(plant.DEFAULT_PARAMS, 3)
    omega = np.unique(np.concatenate([wk * np.linspace(0.85, 1.15, 121) for wk in peaks]))
    G = 1e6 * plant.simulation_model(plant.DEFAULT_PARAMS).frequency_response(omega, "all")[:, 0]
    ctrl = bs.design_lqg(env, model, r2)
    fe = bs.frequency_evaluation(ctrl, u.design_model(model=model, coordinates="model"), G,
                                  omega, dt, peaks)
    z = np.exp(1j * omega * dt)
    Pu, Pd = (bs._freq(s, z) for s in sim_strain)
    Y = Pd / (1 - Pu * bs._freq(ctrl.as_statespace(dt), z))
    exact = [20 * np.log10(np.abs(Pd[sel]).max() / np.abs(Y[sel]).max())
             for sel in (np.abs(omega / wk - 1) <= 0.15 for wk in peaks)]
    np.testing.assert_allclose(fe["attenuation_db"], exact, atol=1.0)
    loop = control.feedback(sim_strain[0], ctrl.as_statespace(dt), sign=+1)
    assert np.abs(loop.poles()).max() < 1.0


def test_study_reproduces_the_thesis_ordering():
    """Short run (Methods 1 and 2, R2 = 1): both attenuate the first peak strongly; Method 1
    attenuates the third peak markedly more than Method 2 (thesis: controllers on Model 1
    "notably better"; measured 19.6 vs 10.3 dB); robust-stability test passed for both at
    R2 = 1 (measured 0.43, 0.59); both beat the open loop in the env."""
    rows, open_row = bs.run_study(("method1", "method2"), (1.0,), episode_length_s=1.0,
                                  n_freq=300)
    m1, m2 = rows
    assert m1.attenuation_db[0] > 30 and m2.attenuation_db[0] > 30
    assert m1.attenuation_db[2] > m2.attenuation_db[2] + 5
    assert m1.rs < 1 and m2.rs < 1
    assert m1.sim_radius < 1 and m2.sim_radius < 1
    assert m1.episode_return > open_row["episode_return"] / 3
    table = bs.format_table(rows, open_row, markdown=True)
    assert table.count("\n") == 4 and "method2" in table and "max\\|T Delta\\|" in table


def test_cli_command_prints_the_table(capsys):
    parser = argparse.ArgumentParser(prog="vibrogym")
    cmd.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["beam-study", "--models", "subspace", "--r2", "0.1",
                              "--episode-length-s", "0.5", "--n-freq", "200"])
    assert cmd.run(args) == 0
    out = capsys.readouterr().out
    assert "subspace" in out and "max|T Delta|" in out and "open loop" in out


def test_rate_feedback_on_both_structures():
    """Collocated rate feedback: the gain chosen on the design model also gives a stable
    loop with the beam's simulation model and helps in the env (measured return -51.3 vs
    -58.0 open loop, seed 1)."""
    env = gym.make(ENV_ID, episode_length_s=2.0)
    ctrl = baselines.make("rate_feedback", env)
    dt = env.unwrapped.dt
    d = plant.simulation_model(plant.DEFAULT_PARAMS).discretize(dt)
    sim = sampled_plant(DiscreteModel(d.Ad, d.Bd, d.Ed, 1e6 * d.C[:1], 1e6 * d.D[:1],
                                      1e6 * d.F[:1], dt))
    assert np.abs(control.feedback(sim, ctrl.as_statespace(), sign=+1).poles()).max() < 1.0
    r = vibrogym.rollout(env, ctrl, seed=1).episode_return
    r0 = vibrogym.rollout(env, baselines.make("open_loop", env), seed=1).episode_return
    assert r > r0
    il = gym.make("vibrogym/InvertedL-v0")
    assert baselines.make("rate_feedback", il).G.shape == (2, 2)
