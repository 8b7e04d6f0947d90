"""Inverted-L: the acquisition filter, the shared design weights, ALQG convergence and the
LVQ switching decision (issue 19, inverted-L section; docs/inverted_l.md, docs/adaptive.md)."""

import gymnasium as gym
import numpy as np
import pytest
import scipy.signal

import vibrogym  # noqa: F401
from vibrogym import baselines
from vibrogym.baselines.alqg import ALQGController
from vibrogym.baselines.lvq_switching import LVQSwitchingController
from vibrogym.baselines.registry import physical
from vibrogym.commands.payload_experiment import reduced_grid
from vibrogym.envs.inverted_l import DESIGN_CONTROL_WEIGHT
from vibrogym.scoring.metrics import settling_time
from vibrogym.identification.spectral import apparent_frequency
from vibrogym.plants import inverted_l as plant

ENV_ID = "vibrogym/InvertedL-v1"


def _episode(env, ctrl, seed):
    obs, _ = env.reset(seed=seed)
    ctrl.reset(seed)
    rewards, volts, ys = [], [], []
    done = False
    while not done:
        obs, r, te, tr, info = env.step(ctrl.act(obs))
        rewards.append(r)
        volts.append(info["voltage"])
        ys.append(info["sensor_true"])
        done = te or tr
    return np.array(rewards), np.array(volts), np.array(ys)


# ----------------------------------------------------------------------------- filter
def test_filtered_model_response_is_filter_times_plant():
    """Independent computation: scipy.signal.freqs of the Butterworth design times the
    unfiltered modal model's response equals the assembled (filtered) model's response,
    to 1e-9 relative (rounding of two realizations)."""
    p = plant.InvertedLParams()
    filt = plant.DEFAULT_ANTIALIAS
    raw = plant.linear_model(p, 6, static_correction=True)
    full = plant.linear_model(p, 6, static_correction=True, antialias=filt)
    w = 2 * np.pi * np.array([5.0, 27.0, 70.0, 80.0, 150.0, 328.0, 900.0])
    b, a = scipy.signal.butter(filt.order, 2 * np.pi * filt.cutoff_hz, analog=True)
    _, h = scipy.signal.freqs(b, a, worN=w)
    for inputs in ("u", "d"):
        expect = h[:, None, None] * raw.frequency_response(w, inputs)
        got = full.frequency_response(w, inputs)
        np.testing.assert_allclose(got, expect, rtol=1e-9, atol=1e-12 * np.abs(expect).max())
    # the filter's own design: -3 dB at the cut-off, >= 20 dB down at the third mode
    assert abs(h[3]) == pytest.approx(2**-0.5, rel=1e-9)
    f3 = plant.natural_frequencies(0.1, 0.1, 0.002, 3)[2]
    _, h3 = scipy.signal.freqs(b, a, worN=[2 * np.pi * f3])
    assert 20 * np.log10(abs(h3[0])) < -20.0


def test_env_simulates_the_filtered_chain_exactly():
    """The env's noise-free sensor record after an impulse equals a ZOH simulation of the
    assembled filtered model (scipy.signal.dlsim), to rounding."""
    env = gym.make(ENV_ID, sensor_noise_v=0.0, episode_length_s=0.5)
    u = env.unwrapped
    env.reset(seed=0)
    ys, fs = [], []
    for _ in range(100):
        *_, info = env.step(np.zeros(2))
        ys.append(info["sensor_true"])
        fs.append(np.atleast_1d(info["excitation_force"])[:1])
    d = plant.linear_model(
        plant.InvertedLParams(),
        6,
        static_correction=True,
        antialias=u.design_parameters()["antialias"],
    ).discretize(u.dt)
    _, y, _ = scipy.signal.dlsim((d.Ad, d.Ed, d.C, d.F, d.dt), np.array(fs))
    # the env reports the sample at the end of each step: y[k+1]
    x, out = np.zeros(d.Ad.shape[0]), []
    for f in fs:
        x = d.Ad @ x + d.Ed[:, 0] * f[0]
        out.append(d.C @ x)
    np.testing.assert_allclose(
        np.array(ys), np.array(out), rtol=1e-9, atol=1e-12 * np.abs(out).max()
    )
    np.testing.assert_allclose(y[1:], np.array(out)[:-1], rtol=1e-9, atol=1e-12 * np.abs(out).max())


def _sim_radius(env, ctrl):
    """Spectral radius of the env's own simulation model (6 modes, filter when present) in
    feedback with the controller's unsaturated realization."""
    from vibrogym.baselines.lvq_switching import closed_loop_matrix

    m = env.unwrapped.core.bank[0]  # the nominal model (vibrogym.envs.linear_spec.ModelEntry)
    A = closed_loop_matrix(m.AdT.T, m.BdT.T, m.CT.T, m.DT.T, *ctrl.realization())
    return np.abs(np.linalg.eigvals(A)).max()


def test_filter_removes_the_aliasing_instability_of_a_fast_kalman_filter():
    """Reward weights (design factor undone) and a 0.1 V Kalman sensor noise: without the
    anti-aliasing filter the aliased third mode destabilises the nominal LQG (measured
    radius 1.077), with the filter in plant and design model it is stable (0.900)."""
    radii = {}
    for order in (0, 2):
        env = gym.make(ENV_ID, antialias_order=order)
        ctrl = baselines.make(
            "lqg", env, control_weight_scale=1 / DESIGN_CONTROL_WEIGHT, sensor_std=0.1
        )
        radii[order] = _sim_radius(env, ctrl)
    assert radii[0] > 1.0 > 0.95 > radii[2]


def test_antialias_can_be_switched_off_and_is_validated():
    env = gym.make(ENV_ID, antialias_order=0)
    assert env.unwrapped.design_parameters()["antialias"] is None
    assert env.unwrapped.design_model().n_states == 4
    with pytest.raises(vibrogym.errors.ParameterError, match="antialias_cutoff_hz"):
        gym.make(ENV_ID, antialias_cutoff_hz=0.0)


# ----------------------------------------------------------------------------- weights
def test_design_weights_are_the_reward_weights_times_the_documented_factor():
    env = gym.make(ENV_ID)
    Q, R = env.unwrapped.cost_weights()
    Qd, Rd = env.unwrapped.design_weights()
    np.testing.assert_array_equal(Qd, Q)
    np.testing.assert_allclose(Rd, DESIGN_CONTROL_WEIGHT * R)


@pytest.mark.parametrize("name", ["lqg", "pole_placement", "alqg"])
def test_default_impulse_stays_inside_the_amplifier_range(name):
    """Peak |u| <= 200 V (the amplifier's 220 V never reached) on the default impulse over
    5 seeds, and the cost stays well below the open loop's (measured for the LQG 0.270 of
    the open loop; with the reward's own weights it was 0.145 but saturated at 220 V)."""
    env = gym.make(ENV_ID, episode_length_s=4.0)
    ol = -vibrogym.rollout(env, baselines.make("open_loop", env), seed=0).episode_return
    ctrl = baselines.make(name, env)
    for seed in range(5):
        r, v, _ = _episode(env, ctrl, seed)
        assert np.abs(v).max() <= 200.0
        assert -r.sum() < (0.35 if name == "lqg" else 0.5) * ol


# ----------------------------------------------------------------------------- ALQG
def _modal_regulator_poles(Ad, Bd, K, dt):
    """Natural frequencies (Hz) and damping of the two lowest oscillatory poles of Ad - Bd K."""
    z = np.linalg.eigvals(Ad - Bd @ K)
    s = np.log(z[np.abs(z) > 1e-6]) / dt
    s = s[s.imag > 1e-6]
    order = np.argsort(np.abs(s))[:2]
    return np.abs(s[order]) / (2 * np.pi), -s[order].real / np.abs(s[order])


@pytest.mark.parametrize("grams", [10, 20])
def test_alqg_converges_to_the_lqg_of_the_new_payload_and_beats_the_fixed_design(grams):
    """After the identification window (the 3.6 s impulse) the ALQG's regulator poles (the
    closed-loop poles Ad - Bd K of its design, independent of the state coordinates) lie
    within 3 % in frequency of those of the LQG designed for the true new payload (the 2 g
    design's are 30-50 % away), and its cost after the second impulse is below the fixed
    2 g LQG's (measured 10 g: 0.80 vs 1.01; 20 g: 0.68 vs 0.92), without saturating."""
    scen = f"payload_change_{grams}g"
    env = gym.make(ENV_ID, scenario=scen, episode_length_s=6.0)
    dt = env.unwrapped.dt
    k2 = int(round(3.6 / dt))
    alqg = physical(env, ALQGController.from_env(env))
    r_a, v_a, y_a = _episode(env, alqg, 0)
    fixed = baselines.make("lqg", env)
    r_f, _, y_f = _episode(env, fixed, 0)
    assert -r_a[k2:].sum() < -r_f[k2:].sum()
    assert np.abs(v_a).max() <= 200.0
    # ... and it settles after the second impulse no later than the fixed design (measured
    # 0.71 vs 1.04 s at 10 g, 1.03 vs 1.67 s at 20 g; v0: 1.68 vs 0.43 s)
    fs = 1.0 / dt
    assert settling_time(y_a, fs, 0.02, 3.6) <= settling_time(y_f, fs, 0.02, 3.6)
    # the converged design at the second impulse
    env2 = gym.make(ENV_ID, scenario=scen, episode_length_s=3.6)
    _episode(env2, alqg, 0)
    o = alqg.observer
    f_a, _ = _modal_regulator_poles(o.Ad, o.Bd, o.K, dt)
    ref = baselines.make("lqg", env2, tip_mass=grams / 1000)
    f_r, _ = _modal_regulator_poles(ref.Ad, ref.Bd, ref.K, dt)
    old = baselines.make("lqg", env2)
    f_o, _ = _modal_regulator_poles(old.Ad, old.Bd, old.K, dt)
    np.testing.assert_allclose(f_a, f_r, rtol=0.03)
    assert np.all(np.abs(f_o / f_r - 1) > 0.25)


# ----------------------------------------------------------------------------- LVQ
@pytest.fixture(scope="module")
def lvq_env():
    return gym.make(ENV_ID, scenario="payload_change_10g", episode_length_s=3.7)


def test_lvq_switches_to_the_right_class_over_seeds(lvq_env, tmp_path_factory):
    """Reduced grid (20 systems; the cost criterion gives 13 classes there): at 10 g the first
    identification window (R = 512, 2.56 s) selects the class of the true 10 g
    configuration in every one of 6 seeds."""
    ctrl = physical(
        lvq_env,
        LVQSwitchingController.from_env(
            lvq_env, window=512, grid=reduced_grid(), cache=tmp_path_factory.mktemp("lvq")
        ),
    )
    assert ctrl.table.n_classes >= 4
    f = apparent_frequency(plant.natural_frequencies(0.1, 0.1, 0.010, 2), 200.0)
    right = int(ctrl.table.classify(f)[0])
    assert right != ctrl.initial_class
    for seed in range(6):
        _episode(lvq_env, ctrl, seed)
        assert ctrl.switches == 1 and ctrl.current == right


def test_lvq_switching_stays_inside_the_amplifier_range_on_the_default_impulse(tmp_path):
    """The class designs use the same design weights: peak |u| <= 200 V on the default
    impulse over 5 seeds (reduced grid, temporary cache)."""
    env = gym.make(ENV_ID, episode_length_s=4.0)
    ol = -vibrogym.rollout(env, baselines.make("open_loop", env), seed=0).episode_return
    ctrl = physical(env, LVQSwitchingController.from_env(env, grid=reduced_grid(), cache=tmp_path))
    for seed in range(5):
        r, v, _ = _episode(env, ctrl, seed)
        assert np.abs(v).max() <= 200.0
        assert -r.sum() < 0.5 * ol
