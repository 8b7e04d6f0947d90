"""InvertedL-v0: Gymnasium conformance, determinism, single vs vector, physics, bad input."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym.errors import ActionError, ParameterError

ENV_ID = "vibrogym/InvertedL-v0"


def _rollout(env, actions, seed, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
    return np.array(out), np.array(rewards)


def test_check_env_passes():
    env = gym.make(ENV_ID).unwrapped
    check_env(env, skip_render_check=True)


def test_seeded_determinism_and_seed_matters():
    acts = np.random.default_rng(0).uniform(-1, 1, (300, 2))
    a1 = _rollout(gym.make(ENV_ID), acts, seed=3)
    a2 = _rollout(gym.make(ENV_ID), acts, seed=3)
    a3 = _rollout(gym.make(ENV_ID), acts, seed=4)
    np.testing.assert_array_equal(a1[0], a2[0])
    np.testing.assert_array_equal(a1[1], a2[1])
    assert not np.array_equal(a1[0], a3[0])  # measurement noise depends on the seed


@pytest.mark.parametrize("num_envs", [1, 3, 7])
def test_vector_matches_single_env(num_envs):
    """Copy i of the native vector env reproduces the single env seeded with seed + i,
    through a payload change and an autoreset (episodes of 0.5 s, 1.3 s of steps)."""
    kwargs = {"episode_length_s": 0.5, "scenario": {"name": "payload_change_10g",
              "payload_changes": [{"time": 0.2, "tip_mass": 0.010}],
              "excitation": {"kind": "random", "std": 0.005}}}
    steps = 260
    acts = np.random.default_rng(1).uniform(-1.2, 1.2, (steps, num_envs, 2))
    venv = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    vobs, _ = venv.reset(seed=10)
    vec = [vobs]
    vrew = []
    for a in acts:
        o, r, term, trunc, info = venv.step(a)
        vec.append(o)
        vrew.append(r)
    vec, vrew = np.array(vec), np.array(vrew)
    for i in range(num_envs):
        env = gym.make(ENV_ID, **kwargs)
        obs, _ = env.reset(seed=10 + i)
        single, srew = [obs], []
        done = False
        for a in acts[:, i]:
            if done:  # NEXT_STEP: the vector env resets this copy and ignores the action
                obs, _ = env.reset()
                single.append(obs)
                srew.append(0.0)
                done = False
                continue
            obs, r, term, trunc, _ = env.step(a)
            single.append(obs)
            srew.append(r)
            done = term or trunc
        np.testing.assert_allclose(vec[:, i], np.array(single), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(vrew[:, i], srew, rtol=1e-9, atol=1e-12)


def test_same_step_autoreset_reports_final_obs():
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                        episode_length_s=0.05, autoreset_mode=AutoresetMode.SAME_STEP)
    venv.reset(seed=0)
    for _ in range(9):
        _, _, _, trunc, info = venv.step(np.zeros((2, 2)))
        assert not trunc.any()
    obs, _, _, trunc, info = venv.step(np.zeros((2, 2)))
    assert trunc.all() and info["_final_obs"].all()
    assert info["final_obs"].shape == (2, 2)


def test_free_decay_matches_modal_damping():
    """Open loop, no noise: mode 1's energy decays as exp(-2 zeta w1 t) (ZOH exactness)."""
    env = gym.make(ENV_ID, expose_state=True, sensor_noise_v=0.0,
                   scenario={"excitation": {"kind": "initial_deflection", "amplitude": 1e-3}})
    env.reset(seed=0)
    core = env.unwrapped.core
    w1 = core.bank.models[0][4].omega[0]
    energy = []
    for _ in range(400):
        _, _, _, _, info = env.step(np.zeros(2))
        x = info["state"]
        energy.append(x[1] ** 2 + w1**2 * x[0] ** 2)
    t = env.unwrapped.dt * np.arange(1, 401)
    slope = np.polyfit(t, np.log(energy), 1)[0]
    zeta = -slope / (2 * w1)
    # oscillation of the energy of a damped mode biases a log-linear fit by ~zeta^2
    assert zeta == pytest.approx(0.01, rel=0.02)


def test_payload_change_keeps_physical_state_continuous():
    """At the change the nodal displacements and velocities are kept: the projection onto
    the new modes reproduces them up to the part outside the 6 retained modes."""
    env = gym.make(ENV_ID, expose_state=True, sensor_noise_v=0.0,
                   scenario={"payload_changes": [{"time": 0.1, "tip_mass": 0.02}],
                             "excitation": {"kind": "initial_deflection", "amplitude": 1e-3}})
    env.reset(seed=0)
    core = env.unwrapped.core
    for _ in range(19):
        env.step(np.zeros(2))
    AdT, _, _, _, old = core.bank.models[core.model_id[0]][:5]
    x_mid = core.x[0] @ AdT  # the state at the change instant, still in the old modes
    _, _, _, _, info = env.step(np.zeros(2))
    assert info["tip_mass"] == pytest.approx(0.02)
    new = core.bank.models[core.model_id[0]][4]
    for part in (0, 1):  # displacements, velocities
        before = old.Phi @ x_mid[part::2]
        after = new.Phi @ core.x[0, part::2]
        assert np.linalg.norm(after - before) < 0.02 * np.linalg.norm(before)


def test_saturation_flagged_and_bad_actions_rejected():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([2.0, -0.5]))
    np.testing.assert_array_equal(info["saturated"], [True, False])
    np.testing.assert_allclose(info["voltage"], [220.0, -110.0])
    with pytest.raises(ActionError, match="NaN"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(3))


@pytest.mark.parametrize("kwargs,match", [
    ({"tip_mass": 0.5}, r"tip_mass = 0.5 kg is outside the allowed range \[0.002, 0.02\] kg"),
    ({"control_rate_hz": -1}, "control_rate_hz"),
    ({"scenario": {"tip_mass": 0.5}}, "scenario.tip_mass"),
    ({"scenario": {"excitation": {"kind": "hammer"}}}, "excitation"),
    ({"scenario": "nonexistent"}, "scenario name"),
])
def test_invalid_parameters_raise_named_errors(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        gym.make(ENV_ID, **kwargs)


def test_unknown_keywords_raise_type_error():
    with pytest.raises(TypeError, match="payload"):
        gym.make(ENV_ID, payload=0.01)
    env = gym.make(ENV_ID)
    with pytest.raises(TypeError, match="bogus"):
        env.reset(options={"bogus": 1})


def test_render_rgb_array_and_pickle():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.5, -0.5]))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    np.testing.assert_array_equal(clone.core.x, env.unwrapped.core.x)


def test_design_model_is_nominal_not_episode_truth():
    env = gym.make(ENV_ID, tip_mass=0.002)
    env.reset(seed=0, options={"tip_mass": 0.02})
    design = env.unwrapped.design_model()
    assert design.n_states == 4  # 2 design modes vs 6 simulated
    f_design = design.natural_frequencies()[0] / (2 * np.pi)
    np.testing.assert_allclose(f_design, vibrogym.plants.inverted_l.natural_frequencies(0.1, 0.1, 0.002, 2))
