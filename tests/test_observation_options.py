"""Sensor parity options (protocol v2): ``obs_actions`` on the linear envs, ``obs_speed`` on
the AMB spindle.

* ``obs_actions=True`` appends the last ``obs_window`` applied (clipped, float32) actions,
  oldest first; the newest slot holds the action of the step just taken, all slots are zero
  after a reset (and after a copy's autoreset); single env, native vector env and torch
  backend agree; the bounds are [-1, 1] on those entries;
* ``obs_speed=True`` appends ``tachometer_rpm() / 10000`` (bounds [0, 1]), also through the
  AMB's compiled single-env kernel;
* off (the default), observations, spaces and trajectories are what they were, bit for bit;
* bad values name the field; the functional APIs refuse the options by name;
* a task's declared ``observation`` reaches the training env and the saved agent's
  ``env_kwargs``; an agent config that contradicts it is refused.
"""

from __future__ import annotations

import dataclasses
import hashlib

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym.envs.fast import HAVE_NUMBA
from vibrogym.envs.observation import OBSERVATION_KWARGS, SPEED_SCALE_RPM
from vibrogym.errors import OptionError, ParameterError

LINEAR = ("vibrogym/InvertedL-v1", "vibrogym/ViscoelasticBeam-v1")
AMB = "vibrogym/AMBSpindle-v1"
#: short episodes with a random force (noise and the numpy path) per linear env
SHORT = {
    "vibrogym/InvertedL-v1": {"episode_length_s": 0.1, "scenario": "random"},
    "vibrogym/ViscoelasticBeam-v1": {"episode_length_s": 0.03, "scenario": "random"},
}


def _split(env, obs):
    """``(sensor part, action part)`` of observations ``obs`` (..., dim)."""
    lay = env.unwrapped.observation_layout
    return obs[..., lay["sensors"]], obs[..., lay["actions"]]


def _expected_history(actions, window, m):
    """The action part after each step of ``actions`` ((k, m)): the last ``window`` clipped
    float32 actions, oldest first, zeros before the episode; row 0 is the reset's."""
    hist = np.zeros((window, m), np.float32)
    out = [hist.ravel().copy()]
    for a in actions:
        hist = np.concatenate([hist[1:], np.clip(a, -1, 1).astype(np.float32)[None]])
        out.append(hist.ravel().copy())
    return np.array(out)


# --------------------------------------------------------------------- obs_actions
@pytest.mark.parametrize("env_id", LINEAR)
def test_action_history_holds_the_applied_actions_oldest_first(env_id):
    W = 3
    env = gym.make(env_id, obs_window=W, obs_actions=True)
    plain = gym.make(env_id, obs_window=W)
    m = env.action_space.shape[0]
    p = plain.observation_space.shape[0] // W
    # the space: the sensors unbounded, then W * m entries in [-1, 1]
    space = env.observation_space
    assert space.shape == (W * p + W * m,) and space.dtype == np.float32
    np.testing.assert_array_equal(space.low, [-np.inf] * (W * p) + [-1.0] * (W * m))
    np.testing.assert_array_equal(space.high, [np.inf] * (W * p) + [1.0] * (W * m))
    scale = env.unwrapped.observation_scale
    np.testing.assert_array_equal(scale[: W * p], plain.unwrapped.observation_scale)
    np.testing.assert_array_equal(scale[W * p :], np.tile(env.unwrapped.action_scale, W))
    # every input path of the single env: compiled kernel (float32 in range), the float64
    # copy, a list through check_action, out of range (clipped), and 1/3 (rounded to float32)
    actions = [
        np.full(m, 0.5, np.float32),
        np.full(m, -0.25),
        [0.75] * m,
        np.full(m, -3.0),
        np.full(m, 1.0 / 3.0),
        np.linspace(-1.2, 0.4, m, dtype=np.float32),
    ]
    obs, _ = env.reset(seed=1)
    pobs, _ = plain.reset(seed=1)
    seen, sensors = [obs], [pobs]
    for a in actions:
        obs, r, *_ = env.step(a)
        pobs, pr, *_ = plain.step(a)
        assert r == pr  # the option changes what is observed, nothing else
        assert space.contains(obs)
        seen.append(obs)
        sensors.append(pobs)
    sens, hist = _split(env, np.array(seen))
    np.testing.assert_array_equal(sens, np.array(sensors))  # sensors bit for bit unchanged
    expected = _expected_history(np.array([np.asarray(a, float) for a in actions]), W, m)
    np.testing.assert_array_equal(hist, expected)
    assert hist[0].tolist() == [0.0] * (W * m)  # zeros after reset
    np.testing.assert_array_equal(hist[-1][-m:], np.clip(actions[-1], -1, 1))  # newest: last step's
    np.testing.assert_array_equal(hist[4][-m:], [-1.0] * m)  # -3 saturated to -1
    assert hist[5][-1] == np.float32(1.0 / 3.0)
    # physical: obs * scale is the applied voltage (to the float32 rounding of the action)
    _, info = env.step(np.full(m, 0.6, np.float32))[3:]
    volts = (env.unwrapped.core.observe()[0] * scale)[-m:]
    np.testing.assert_allclose(volts, np.atleast_1d(info["voltage"]), rtol=1e-7)


@pytest.mark.parametrize("env_id", LINEAR)
def test_reset_zeroes_the_action_history(env_id):
    env = gym.make(env_id, obs_window=2, obs_actions=True)
    m = env.action_space.shape[0]
    env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(np.full(m, 0.7, np.float32))
    assert np.all(_split(env, obs)[1] == np.float32(0.7))
    obs, _ = env.reset()  # no new seed
    assert np.all(_split(env, obs)[1] == 0.0)
    obs, *_ = env.step(np.full(m, -0.1))
    np.testing.assert_array_equal(_split(env, obs)[1], [0.0] * m + [np.float32(-0.1)] * m)


def _single_like_vector(env_id, kwargs, actions, seed, mode):
    """A single env driven as copy ``i`` of a vector env in autoreset ``mode``."""
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=seed)
    out, done = [obs], False
    for a in actions:
        if mode == AutoresetMode.NEXT_STEP and done:
            obs, _ = env.reset()
            done = False
        else:
            obs, _, term, trunc, _ = env.step(a)
            done = term or trunc
            if mode == AutoresetMode.SAME_STEP and done:
                obs, _ = env.reset()
                done = False
        out.append(obs)
    return np.array(out)


@pytest.mark.parametrize("env_id", LINEAR)
@pytest.mark.parametrize("num_envs", [1, 3])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_action_history_single_equals_vector_across_autoresets(env_id, num_envs, mode):
    kwargs = {**SHORT[env_id], "obs_window": 4, "obs_actions": True}
    venv = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=mode,
        **kwargs,
    )
    steps = 2 * venv.unwrapped.core.episode_steps + 5  # two autoresets
    m = venv.single_action_space.shape[0]
    acts = np.random.default_rng(2).uniform(-1.4, 1.4, (steps, num_envs, m)).astype(np.float32)
    vobs = [venv.reset(seed=10)[0]]
    vobs += [venv.step(a)[0] for a in acts]
    vobs = np.array(vobs)
    assert venv.single_observation_space == gym.make(env_id, **kwargs).observation_space
    for i in range(num_envs):
        single = _single_like_vector(env_id, kwargs, acts[:, i], 10 + i, mode)
        s_sens, s_hist = _split(venv, single)
        v_sens, v_hist = _split(venv, vobs[:, i])
        np.testing.assert_array_equal(v_hist, s_hist)  # the history is a copy of numbers
        np.testing.assert_allclose(v_sens, s_sens, rtol=1e-6, atol=1e-9 * np.abs(s_sens).max())
    # the copy's history restarts at its autoreset: zeros, then the actions after it
    T = venv.unwrapped.core.episode_steps
    reset_row = T + 1 if mode == AutoresetMode.NEXT_STEP else T
    assert np.all(v_hist[reset_row] == 0.0) and np.any(v_hist[reset_row - 1] != 0.0)
    first = reset_row + 1
    np.testing.assert_array_equal(v_hist[first][-m:], np.clip(acts[first - 1, -1], -1, 1))


def test_partial_reset_zeroes_only_the_reset_copies():
    venv = gym.make_vec(
        "vibrogym/ViscoelasticBeam-v1",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        obs_window=2,
        obs_actions=True,
        autoreset_mode=AutoresetMode.DISABLED,
    )
    venv.reset(seed=0)
    obs = venv.step(np.array([[0.1], [0.2], [0.3]]))[0]
    np.testing.assert_array_equal(obs[:, 3], np.float32([0.1, 0.2, 0.3]))
    obs, _ = venv.reset(options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(obs[:, 2:], np.float32([[0.0, 0.1], [0.0, 0.0], [0.0, 0.3]]))


def test_action_history_pickles_with_the_env():
    import pickle

    env = gym.make("vibrogym/InvertedL-v1", obs_window=2, obs_actions=True).unwrapped
    env.reset(seed=0)
    env.step(np.array([0.5, -0.5], np.float32))
    twin = pickle.loads(pickle.dumps(env))
    a = np.array([0.25, 0.125], np.float32)
    np.testing.assert_array_equal(env.step(a)[0], twin.step(a)[0])
    assert twin.core.window.actions.base is twin.core.window.abuf  # views rebuilt


# ----------------------------------------------------------------------- obs_speed
def test_obs_speed_is_the_tachometer_over_10000_rpm_through_the_kernel():
    env = gym.make(AMB, obs_speed=True, scenario="unbalance")
    plain = gym.make(AMB, scenario="unbalance")
    space = env.observation_space
    assert space.shape == (5,)
    np.testing.assert_array_equal(space.low, [-np.inf] * 4 + [0.0])
    np.testing.assert_array_equal(space.high, [np.inf] * 4 + [1.0])
    np.testing.assert_array_equal(
        env.unwrapped.observation_scale,
        np.append(plain.unwrapped.observation_scale, SPEED_SCALE_RPM),
    )
    obs, _ = env.reset(seed=4)
    pobs, _ = plain.reset(seed=4)
    assert env.unwrapped.core._kernel_ready == HAVE_NUMBA  # the compiled single-env path stays on
    assert obs[4] == np.float32(env.unwrapped.tachometer_rpm() / 10000.0) == np.float32(0.6)
    acts = np.random.default_rng(0).uniform(-0.3, 0.3, (40, 4)).astype(np.float32)
    for a in acts:
        obs, r, *_ = env.step(a)
        pobs, pr, *_ = plain.step(a)
        np.testing.assert_array_equal(obs[:4], pobs)  # the gaps bit for bit unchanged
        assert r == pr and obs[4] == np.float32(0.6) and space.contains(obs)
    for rpm in (0.0, 4500.0, 10000.0):
        obs, _ = env.reset(options={"name": "unbalance", "speed_rpm": rpm})
        assert (
            obs[4]
            == np.float32(rpm / SPEED_SCALE_RPM)
            == np.float32(env.unwrapped.tachometer_rpm() / 10000.0)
        )


@pytest.mark.parametrize("kw", [{"obs_window": 3}, {"observation": "state"}])
def test_obs_speed_with_a_window_or_the_state(kw):
    """Not windowed: one entry after the gap window (or after the state); the numpy step
    (``obs_window`` > 1 is not the kernel's) gives the same entry."""
    env = gym.make(AMB, obs_speed=True, scenario="unbalance", **kw)
    plain = gym.make(AMB, scenario="unbalance", **kw)
    assert env.observation_space.shape == (plain.observation_space.shape[0] + 1,)
    obs, _ = env.reset(seed=2)
    np.testing.assert_array_equal(obs[:-1], plain.reset(seed=2)[0])
    for _ in range(5):
        obs, *_ = env.step(np.zeros(4, np.float32))
        np.testing.assert_array_equal(obs[:-1], plain.step(np.zeros(4, np.float32))[0])
        assert obs[-1] == np.float32(0.6)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_obs_speed_single_equals_vector_across_touchdown_autoresets(mode):
    kw = {"scenario": "levitate", "episode_length_s": 0.06, "obs_speed": True}
    n = 3
    acts = np.random.default_rng(0).uniform(-1.3, 1.3, (200, n, 4)).astype(np.float32)
    venv = gym.make_vec(
        AMB, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kw
    )
    vobs = np.array([venv.reset(seed=10)[0]] + [venv.step(a)[0] for a in acts])
    for i in range(n):
        np.testing.assert_array_equal(
            _single_like_vector(AMB, kw, acts[:, i], 10 + i, mode), vobs[:, i]
        )


def test_obs_speed_per_copy_after_partial_resets():
    venv = gym.make_vec(
        AMB,
        num_envs=3,
        vectorization_mode="vector_entry_point",
        obs_speed=True,
        autoreset_mode=AutoresetMode.DISABLED,
    )
    obs, _ = venv.reset(seed=0, options={"speed_rpm": 3000.0})
    np.testing.assert_array_equal(obs[:, -1], np.float32([0.3] * 3))
    obs, _ = venv.reset(options={"speed_rpm": 7500.0, "reset_mask": np.array([0, 1, 0], bool)})
    np.testing.assert_array_equal(obs[:, -1], np.float32([0.3, 0.75, 0.3]))
    obs = venv.step(np.zeros((3, 4)))[0]
    np.testing.assert_array_equal(obs[:, -1], np.float32([0.3, 0.75, 0.3]))
    assert venv.unwrapped.oracle_params(1)["speed_rpm"] == 7500.0


# ------------------------------------------------------------------ defaults unchanged
def _episode_bytes(env_id, **kwargs):
    """Observations and rewards of a seeded episode with actions beyond the limits, single
    env and a 3-copy vector env, as bytes."""
    kw = {"episode_length_s": 0.05, "obs_window": 2, **kwargs}
    env = gym.make(env_id, **kw)
    venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", **kw)
    m = env.action_space.shape[0]
    acts = np.random.default_rng(5).uniform(-1.2, 1.2, (40, 3, m)).astype(np.float32)
    parts = [env.reset(seed=7)[0], venv.reset(seed=7)[0]]
    for a in acts:
        o, r, term, trunc, _ = env.step(a[0])
        vo, vr, *_ = venv.step(a)
        parts += [o, np.float64(r), vo, vr]
        if term or trunc:
            parts.append(env.reset()[0])
    return b"".join(np.ascontiguousarray(p).tobytes() for p in parts), env.observation_space


@pytest.mark.parametrize(
    "env_id,option", [(LINEAR[0], "obs_actions"), (LINEAR[1], "obs_actions"), (AMB, "obs_speed")]
)
def test_default_observation_is_unchanged_bit_for_bit(env_id, option):
    """The default equals the option given as False, bit for bit (same run), the default space
    is still ``Box(-inf, inf)`` of the sensor window, and the option on changes only the
    appended entries (its sensor part and rewards are the default's)."""
    default, space = _episode_bytes(env_id)
    off, off_space = _episode_bytes(env_id, **{option: False})
    assert hashlib.sha256(default).hexdigest() == hashlib.sha256(off).hexdigest()
    assert space == off_space == gym.spaces.Box(-np.inf, np.inf, space.shape, np.float32)
    assert (
        gym.make(env_id, **{option: False}).unwrapped.core.config
        == gym.make(env_id).unwrapped.core.config
    )
    # on: the same trajectory with the extra entries left out
    env, plain = gym.make(env_id, **{option: True}), gym.make(env_id)
    base = env.unwrapped.core.obs_map.base_dim
    o, _ = env.reset(seed=3)
    np.testing.assert_array_equal(o[:base], plain.reset(seed=3)[0])
    a = np.full(env.action_space.shape, 0.4, np.float32)
    for _ in range(10):
        o, r, *_ = env.step(a)
        po, pr, *_ = plain.step(a)
        np.testing.assert_array_equal(o[:base], po)
        assert r == pr


# ------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "env_id,option", [(LINEAR[0], "obs_actions"), (LINEAR[1], "obs_actions"), (AMB, "obs_speed")]
)
@pytest.mark.parametrize("bad", ["yes", 1, None, 0.0])
def test_bad_option_values_name_the_field(env_id, option, bad):
    with pytest.raises(ParameterError, match=f"^{option} "):
        gym.make(env_id, **{option: bad})


def test_option_combinations_and_the_wrong_env_are_refused():
    for env_id in LINEAR:
        with pytest.raises(ParameterError, match=r"obs_actions = True needs observation='sensors'"):
            gym.make(env_id, obs_actions=True, observation="state")
        with pytest.raises(OptionError, match="obs_speed"):  # the AMB's option only
            gym.make(env_id, obs_speed=True)
    with pytest.raises(OptionError, match="obs_actions"):
        gym.make(AMB, obs_actions=True)
    assert set(OBSERVATION_KWARGS) >= {"obs_window", "observation", "obs_actions", "obs_speed"}
    # numpy booleans are booleans; the published layout names the blocks
    env = gym.make(LINEAR[1], obs_window=2, obs_actions=np.bool_(True))
    assert env.unwrapped.observation_layout == {"sensors": slice(0, 2), "actions": slice(2, 4)}
    assert gym.make(AMB, obs_speed=np.bool_(True)).unwrapped.observation_layout == {
        "sensors": slice(0, 4),
        "speed": slice(4, 5),
    }
    assert gym.make(AMB).unwrapped.observation_layout == {"sensors": slice(0, 4)}


# ------------------------------------------------------------ torch and functional
@pytest.mark.parametrize("env_id", LINEAR)
def test_torch_backend_keeps_the_same_action_history(env_id):
    torch = pytest.importorskip("torch")
    kw = {**SHORT[env_id], "obs_window": 3, "obs_actions": True}
    n = 3
    args = dict(
        num_envs=n,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        **kw,
    )
    venv, tenv = gym.make_vec(env_id, **args), gym.make_vec(env_id, backend="torch", **args)
    assert tenv.single_observation_space == venv.single_observation_space
    steps = venv.unwrapped.core.episode_steps + 5
    m = venv.single_action_space.shape[0]
    acts = np.random.default_rng(1).uniform(-1.3, 1.3, (steps, n, m)).astype(np.float32)
    vo, to = venv.reset(seed=3)[0], tenv.reset(seed=3)[0]
    np.testing.assert_array_equal(to.numpy(), vo)
    for a in acts:
        vo, to = venv.step(a)[0], tenv.step(torch.as_tensor(a))[0]
        v_sens, v_hist = _split(venv, vo)
        t_sens, t_hist = _split(venv, to.numpy())
        np.testing.assert_array_equal(t_hist, v_hist)
        np.testing.assert_allclose(t_sens, v_sens, rtol=1e-6, atol=1e-9 * np.abs(v_sens).max())
    tenv.reset(options={"reset_mask": np.array([True, False, False])})
    hist = _split(venv, tenv.unwrapped.core.observe().numpy())[1]
    assert np.all(hist[0] == 0.0) and np.any(hist[1:] != 0.0)
    # the history is on the graph: the observation depends on the (clipped) action
    tenv.reset(seed=0)
    a = torch.full((n, m), 0.5, dtype=torch.float64, requires_grad=True)
    obs = tenv.step(a)[0]
    obs[:, -m:].sum().backward()
    np.testing.assert_array_equal(a.grad.numpy(), np.ones((n, m)))


def test_amb_torch_appends_the_tachometer():
    torch = pytest.importorskip("torch")
    kw = {"scenario": "unbalance", "episode_length_s": 0.02, "obs_speed": True}
    args = dict(num_envs=2, vectorization_mode="vector_entry_point", **kw)
    venv, tenv = gym.make_vec(AMB, **args), gym.make_vec(AMB, backend="torch", **args)
    vo, to = venv.reset(seed=1)[0], tenv.reset(seed=1)[0]
    assert to.shape == (2, 5) and np.all(to[:, -1].numpy() == np.float32(0.6))
    np.testing.assert_allclose(to.numpy(), vo, rtol=1e-6)
    for _ in range(5):
        a = np.full((2, 4), 0.1)
        vo, to = venv.step(a)[0], tenv.step(torch.as_tensor(a))[0]
        np.testing.assert_allclose(to.numpy(), vo, rtol=1e-5, atol=1e-6)
    st = gym.make_vec(AMB, backend="torch", observation="state", **args)
    so = st.reset(seed=1)[0]
    assert so.shape == (2, 17) and np.all(so[:, -1].numpy() == np.float32(0.6))


def test_functional_apis_refuse_the_options_by_name():
    pytest.importorskip("torch")
    from vibrogym.envs.amb_functional import amb_params
    from vibrogym.envs.functional import linear_params

    for env_id in LINEAR:
        with pytest.raises(
            ParameterError,
            match=r"obs_actions = True is not supported by the "
            r"functional API \(vibrogym.envs.functional\)",
        ):
            linear_params(env_id, obs_actions=True)
        assert linear_params(env_id, obs_actions=False).window == 1  # off: as before
    with pytest.raises(
        ParameterError,
        match=r"obs_speed = True is not supported by the "
        r"functional API \(vibrogym.envs.amb_functional\)",
    ):
        amb_params(obs_speed=True)
    assert amb_params(obs_speed=False).dt == amb_params().dt


# ------------------------------------------------------------------ training glue
def _task(name, observation):
    from vibrogym.tasks import load_task

    return dataclasses.replace(load_task(name), observation=observation)


def test_training_env_gets_the_tasks_declared_observation():
    from vibrogym.tasks import make_training_env, make_training_vec_env, training_env_kwargs

    task = _task("beam_impulse", {"obs_actions": True})
    kw = training_env_kwargs(task)
    assert kw["obs_actions"] is True and kw["episode_length_s"] == task.episode_length_s
    env = make_training_env(task, obs_window=4)
    assert env.observation_space.shape == (8,)  # 4 strain samples, 4 past actions
    venv = make_training_vec_env(task, 2, obs_window=4)
    assert venv.single_observation_space == env.observation_space
    # the agent's own keys stay (obs_window); the task's declared ones are added
    merged = task.learner_env_kwargs({"obs_window": 4, "obs_actions": True})
    assert merged["obs_window"] == 4 and merged["obs_actions"] is True
    with pytest.raises(
        ParameterError,
        match=r"task 'beam_impulse' declares the learner "
        r"observation \{'obs_actions': True\}; the agent "
        r"config's env_kwargs sets obs_actions = False",
    ):
        task.learner_env_kwargs({"obs_actions": False})
    with pytest.raises(ParameterError, match=r"obs_actions = False"):
        training_env_kwargs(task, obs_actions=False)
    # a sensor the task does not declare is refused too (the inverted-L declares none)
    bare = _task("inverted_l_impulse", {})
    with pytest.raises(
        ParameterError, match=r"obs_actions = True \(the task does not declare it\)"
    ):
        bare.learner_env_kwargs({"obs_actions": True})
    off = bare.learner_env_kwargs({"obs_actions": np.False_})["obs_actions"]
    assert not off and gym.make(bare.env_id, obs_actions=off).observation_space.shape == (2,)
    amb = _task("amb_unbalance", {"obs_speed": True})
    assert gym.make(amb.env_id, **training_env_kwargs(amb)).observation_space.shape == (5,)


def test_train_records_the_observation_and_the_agent_replays(tmp_path):
    """``train(task=...)`` with a task declaring ``obs_actions``: the agent's ``env_kwargs``
    hold it (with the config's own ``obs_window``), and the saved agent replays through
    :class:`~vibrogym.agents.saved_agent.AgentController` on the env built from them."""
    pytest.importorskip("stable_baselines3")
    from vibrogym.agents.hyperparams import from_dict, load_config
    from vibrogym.agents.saved_agent import SavedAgent
    from vibrogym.agents.train import EvalSettings, train
    from vibrogym.rollout import rollout

    env_id = "vibrogym/ViscoelasticBeam-v1"
    task = _task("beam_impulse", {"obs_actions": True})
    block = {
        **load_config("ppo", env_id).to_dict(),
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 1,
        "policy_kwargs": {"net_arch": [8]},
        "n_envs": 2,
        "n_timesteps": 128,
        "env_kwargs": {"obs_window": 2},
    }
    config = from_dict("ppo", env_id, block)
    result = train(
        config,
        tmp_path / "a",
        seed=1,
        progress=False,
        checkpoint_freq=0,
        eval_settings=EvalSettings(seed=0, freq=0),
        task=task,
    )
    agent = SavedAgent.load(tmp_path / "a")
    assert agent.env_kwargs["obs_actions"] is True and agent.env_kwargs["obs_window"] == 2
    env = agent.make_env(episode_length_s=0.05)
    assert env.observation_space.shape == (4,)
    ep = rollout(env, agent.controller(env), seed=0)
    assert np.isfinite(ep.rewards).all() and result.agent.env_kwargs == agent.env_kwargs
    bad = from_dict("ppo", env_id, {**block, "env_kwargs": {"obs_actions": False}})
    with pytest.raises(ParameterError, match="obs_actions = False"):
        train(bad, tmp_path / "b", seed=1, progress=False, task=task)
