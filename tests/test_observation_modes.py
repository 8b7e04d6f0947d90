"""Observation modes and the declared observation scaling (issue 13).

* ``observation="state"`` returns the simulation state divided by the published power-of-two
  scale, so ``obs * observation_scale`` equals the float32 state bit for bit;
* ``observation="sensors"`` returns the measured window divided by the declared sensor scale
  (``obs * observation_scale`` is the physical measurement, bit for bit);
* the scaled observations are O(1) (percentiles of ``|obs|``);
* the classical baselines, which are designed in physical units, play exactly as if the env
  were unscaled (their returns match a run with unit scales bit for bit).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import vibrogym
from vibrogym.baselines import make
from vibrogym.baselines.registry import PhysicalObservation
from vibrogym.envs.observation import ObservationMap
from vibrogym.errors import ParameterError

ENVS = ["vibrogym/InvertedL-v1", "vibrogym/ViscoelasticBeam-v1", "vibrogym/AMBSpindle-v1"]
#: a scored scenario per env with its most exciting default
SCENARIO = {
    "vibrogym/InvertedL-v1": "payload_change_10g",
    "vibrogym/ViscoelasticBeam-v1": "impulse",
    "vibrogym/AMBSpindle-v1": "offset",
}
SENSOR_KEY = {
    "vibrogym/InvertedL-v1": "sensor_true",
    "vibrogym/ViscoelasticBeam-v1": "strain_true",
    "vibrogym/AMBSpindle-v1": "gap_true",
}
NOMINAL = {
    "vibrogym/InvertedL-v1": "lqg",
    "vibrogym/ViscoelasticBeam-v1": "lqg",
    "vibrogym/AMBSpindle-v1": "pid",
}


def _episode(env, controller, seed=0, steps=None):
    obs, info = env.reset(seed=seed)
    controller.reset(seed)
    out, infos = [obs], [info]
    for _ in range(steps or env.unwrapped.core.episode_steps):
        obs, _, term, trunc, info = env.step(controller.act(obs))
        out.append(obs)
        infos.append(info)
        if term or trunc:
            break
    return np.array(out), infos


@pytest.mark.parametrize("env_id", ENVS)
def test_state_mode_returns_the_state_exactly(env_id):
    env = gym.make(env_id, observation="state", expose_state=True, scenario=SCENARIO[env_id])
    assert env.unwrapped.observation_mode == "state"
    scale = env.unwrapped.observation_scale
    assert env.observation_space.shape == scale.shape
    assert np.all(np.log2(scale) == np.round(np.log2(scale)))  # powers of two
    obs, infos = _episode(env, _ZeroAction(env), steps=300)
    states = np.array([i["state"] for i in infos])
    assert obs.shape == states.shape
    np.testing.assert_array_equal(obs * scale, states.astype(np.float32))
    np.testing.assert_array_equal(env.unwrapped.oracle_state(), infos[-1]["state"])


@pytest.mark.parametrize("env_id", ENVS)
def test_sensor_mode_is_the_measurement_over_the_published_scale(env_id):
    noise = {
        "vibrogym/InvertedL-v1": {"sensor_noise_v": 0.0},
        "vibrogym/ViscoelasticBeam-v1": {"sensor_noise": 0.0},
        "vibrogym/AMBSpindle-v1": {"sensor_noise_m": 0.0},
    }[env_id]
    env = gym.make(env_id, obs_window=3, scenario=SCENARIO[env_id], **noise)
    scale = env.unwrapped.observation_scale
    p = scale.size // 3
    np.testing.assert_array_equal(scale, np.tile(scale[:p], 3))
    obs, infos = _episode(env, make("open_loop", env), steps=200)
    true = np.array([np.atleast_1d(i[SENSOR_KEY[env_id]]) for i in infos])[:, :p]
    # noise-free: the newest sample of the window is the true output, as float32, scaled
    np.testing.assert_array_equal(obs[:, -p:] * scale[-p:], true.astype(np.float32))


@pytest.mark.parametrize("env_id", ENVS)
def test_scaled_observations_are_order_one(env_id):
    """Under the nominal controller on the scored scenario the sensors' 99th percentile of
    |obs| lies in [0.1, 10] (measured: InvertedL 0.58, beam 0.61, AMB 3.7), and so does the
    largest per-state 99th percentile in state mode lies in [0.1, 100] (the state scales are
    stationary standard deviations, or declared physical ones on the AMB; measured, open
    loop: 3.7, 5.6, 5.2)."""
    env = gym.make(env_id, scenario=SCENARIO[env_id])
    obs, _ = _episode(env, make(NOMINAL[env_id], env))
    assert 0.1 <= np.percentile(np.abs(obs), 99) <= 10.0
    env = gym.make(env_id, scenario=SCENARIO[env_id], observation="state")
    obs, _ = _episode(env, _ZeroAction(env))
    p99 = np.percentile(np.abs(obs), 99, axis=0)
    assert 0.1 <= p99.max() <= 100.0, p99


class _ZeroAction:
    def __init__(self, env):
        self.shape = env.action_space.shape

    def reset(self, seed=None):
        pass

    def act(self, obs):
        return np.zeros(self.shape, np.float32)


def _unit_scaled(env):
    """Give ``env`` unit observation scales (the behaviour before the scaling)."""
    core = env.unwrapped.core
    om = core.obs_map
    core.obs_map = ObservationMap(
        om.mode, np.ones_like(om.sensor_scale), np.ones_like(om.state_scale), core.obs_window
    )


@pytest.mark.parametrize(
    "env_id,name",
    [
        ("vibrogym/InvertedL-v1", "lqg"),
        ("vibrogym/InvertedL-v1", "alqg"),
        ("vibrogym/ViscoelasticBeam-v1", "lqg"),
        ("vibrogym/ViscoelasticBeam-v1", "rate_feedback"),
        ("vibrogym/AMBSpindle-v1", "pid"),
        ("vibrogym/AMBSpindle-v1", "hinf"),
    ],
)
def test_baselines_play_exactly_as_on_unscaled_observations(env_id, name):
    scaled = gym.make(env_id, scenario=SCENARIO[env_id])
    ctrl = make(name, scaled)
    assert isinstance(ctrl, PhysicalObservation)
    np.testing.assert_array_equal(ctrl.observation_scale, scaled.unwrapped.observation_scale)
    plain = gym.make(env_id, scenario=SCENARIO[env_id])
    _unit_scaled(plain)
    # designed alike; fed the unscaled observation directly (scale 1), its action cast to the
    # action space's float32 as ``make`` casts it (issue 30)
    inner = PhysicalObservation(make(name, plain).inner, 1.0, plain.action_space.dtype)
    a = vibrogym.rollout(scaled, ctrl, seed=3, max_steps=1500)
    b = vibrogym.rollout(plain, inner, seed=3, max_steps=1500)
    np.testing.assert_array_equal(a.actions, b.actions)
    assert a.episode_return == b.episode_return


@pytest.mark.parametrize("env_id", ENVS)
def test_state_mode_single_equals_vector(env_id):
    kw = {"observation": "state", "scenario": SCENARIO[env_id]}
    venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", **kw)
    vobs, _ = venv.reset(seed=10)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.2, 0.2, (50, 3) + venv.single_action_space.shape).astype(np.float32)
    vs = [vobs]
    for a in acts:
        vs.append(venv.step(a)[0])
    for i in range(3):
        env = gym.make(env_id, **kw)
        o, _ = env.reset(seed=10 + i)
        ss = [o]
        for a in acts:
            ss.append(env.step(a[i])[0])
        np.testing.assert_allclose(np.array(ss), np.array(vs)[:, i], rtol=1e-5, atol=1e-6)


def test_bad_observation_arguments_name_the_field():
    with pytest.raises(ParameterError, match="observation"):
        gym.make("vibrogym/InvertedL-v1", observation="pixels")
    with pytest.raises(ParameterError, match="obs_window"):
        gym.make("vibrogym/ViscoelasticBeam-v1", observation="state", obs_window=4)
    env = gym.make("vibrogym/InvertedL-v1", observation="state")
    with pytest.raises(ParameterError, match="sensors"):
        make("lqg", env)


def test_runner_scores_an_agent_with_its_own_observation_window(tmp_path):
    """An agent trained with ``obs_window=8`` is scored on an env with that window (the
    suite's other keywords kept), a baseline on the suite's own env."""
    import json

    from vibrogym.evaluation.runner import make_env
    from vibrogym.evaluation.suites import ControllerSpec, Job

    meta = json.loads(
        (
            __import__("pathlib").Path(vibrogym.__file__).parent
            / "reference_agents"
            / "ppo_1e5-inverted_l_impulse-s1"
            / "agent.json"
        ).read_text()
    )
    meta["env_kwargs"] = {"obs_window": 8, "sensor_noise_v": 0.5}
    (tmp_path / "agent.json").write_text(json.dumps(meta))
    (tmp_path / "policy.safetensors").write_bytes(b"")
    (tmp_path / "vecnormalize.npz").write_bytes(b"")
    kw = {"sensor_noise_v": 0.01}
    agent = Job(
        "s",
        "vibrogym/InvertedL-v1",
        "impulse",
        "a",
        0,
        env_kwargs=kw,
        controller_spec=ControllerSpec(label="a", agent=str(tmp_path)),
    )
    env = make_env(agent)
    assert env.observation_space.shape == (16,)
    assert env.unwrapped.sensor_noise_std == 0.01  # the suite's noise, not the agent's
    base = Job("s", "vibrogym/InvertedL-v1", "impulse", "lqg", 0, env_kwargs=kw)
    assert make_env(base).observation_space.shape == (2,)
