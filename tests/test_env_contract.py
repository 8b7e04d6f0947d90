"""Contract tests every registered vibrogym env must pass (Gymnasium tests/envs pattern).

Per env a short, demanding configuration: excitation or disturbances that consume noise,
actions beyond the amplifier range, and episodes short enough that the runs cross an
autoreset. Env-specific physics lives in the per-env test files.
"""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import vibrogym  # noqa: F401  (registers the envs)
from catalog_cases import contract_case
from vibrogym.envs import ENV_IDS
from vibrogym.errors import ActionError

#: env id -> its case (a registered env without one fails the collection of this module)
CASES = {env_id: contract_case(env_id) for env_id in ENV_IDS}


def _actions(env_id, shape, seed=1):
    _, amp, steps = CASES[env_id]
    return np.random.default_rng(seed).uniform(-amp, amp, (steps,) + shape)


def _single_rollout(env, actions, seed, autoreset=False):
    """Observations and rewards; with ``autoreset`` mimic NEXT_STEP (reset, reward 0)."""
    obs, _ = env.reset(seed=seed)
    out, rewards, done = [obs], [], False
    for a in actions:
        if done:
            if not autoreset:
                break
            obs, _ = env.reset()
            out.append(obs)
            rewards.append(0.0)
            done = False
            continue
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        done = term or trunc
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_check_env_passes(env_id):
    check_env(gym.make(env_id).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_seeded_determinism_and_seed_matters(env_id):
    kwargs = CASES[env_id][0]
    env = gym.make(env_id, **kwargs)
    acts = _actions(env_id, env.action_space.shape)[:100]
    a1 = _single_rollout(gym.make(env_id, **kwargs), acts, seed=3)
    a2 = _single_rollout(gym.make(env_id, **kwargs), acts, seed=3)
    a3 = _single_rollout(gym.make(env_id, **kwargs), acts, seed=4)
    np.testing.assert_array_equal(a1[0], a2[0])
    np.testing.assert_array_equal(a1[1], a2[1])
    assert not np.array_equal(a1[0], a3[0])  # noise and random excitation follow the seed


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
@pytest.mark.parametrize("num_envs", [1, 3])
def test_vector_matches_single_env(env_id, num_envs):
    """Copy i of the native vector env reproduces the single env seeded with seed + i,
    through an autoreset (NEXT_STEP: the copy resets, ignores its action, reward 0)."""
    kwargs = CASES[env_id][0]
    venv = gym.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs
    )
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    acts = _actions(env_id, (num_envs,) + venv.single_action_space.shape)
    vobs, _ = venv.reset(seed=10)
    vec, vrew = [vobs], []
    for a in acts:
        o, r, _, _, _ = venv.step(a)
        vec.append(o)
        vrew.append(r)
    vec, vrew = np.array(vec), np.array(vrew)
    for i in range(num_envs):
        single, srew = _single_rollout(
            gym.make(env_id, **kwargs), acts[:, i], 10 + i, autoreset=True
        )
        scale = np.abs(single).max()
        np.testing.assert_allclose(vec[:, i], single, rtol=1e-6, atol=1e-9 * scale)
        np.testing.assert_allclose(vrew[:, i], srew, rtol=1e-9, atol=1e-12 * np.abs(srew).max())


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
@pytest.mark.parametrize("expose_state", [False, True])
def test_single_env_info_is_the_vector_info_of_its_copy(env_id, expose_state):
    """The single env's ``info`` (the core's ``info_copy``, its hot path) has the keys, the
    types, dtypes and shapes of the vector env's ``info[key][0]`` (the core's ``info``) and
    the same values: bit-equal except what the compiled single-env kernel adds in another
    order (rounding, as in test_vector_matches_single_env)."""
    kwargs = {**CASES[env_id][0], "expose_state": expose_state}
    single = gym.make(env_id, **kwargs)
    venv = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", **kwargs)
    acts = _actions(env_id, single.action_space.shape)[:40]
    _, sinfo = single.reset(seed=5)
    _, vinfo = venv.reset(seed=5)
    for a in [None, *acts]:
        if a is not None:
            *_, sinfo = single.step(a)
            *_, vinfo = venv.step(a[None])
        assert set(sinfo) == {k for k in vinfo if not k.startswith("_")}
        for key, value in sinfo.items():
            ref = vinfo[key][0]
            assert type(value) is type(ref), key
            assert np.shape(value) == np.shape(ref), key
            assert getattr(value, "dtype", None) == getattr(ref, "dtype", None), key
            if np.asarray(ref).dtype.kind in "fc":
                np.testing.assert_allclose(
                    value, ref, rtol=1e-9, atol=1e-12 * max(np.abs(ref).max(), 1e-300), err_msg=key
                )
            else:
                assert np.array_equal(value, ref), key


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_same_step_autoreset_reports_final_obs(env_id):
    kwargs = dict(CASES[env_id][0])
    venv = gym.make_vec(
        env_id,
        num_envs=2,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        **kwargs,
    )
    steps = venv.unwrapped.core.episode_steps
    venv.reset(seed=0)
    zero = np.zeros((2,) + venv.single_action_space.shape)
    for _ in range(steps - 1):
        _, _, term, trunc, _ = venv.step(zero)
        assert not (term | trunc).any()
    obs, _, term, trunc, info = venv.step(zero)
    assert (term | trunc).all() and info["_final_obs"].all()
    assert info["final_obs"].shape == obs.shape
    assert not np.array_equal(info["final_obs"], obs)  # obs is already the reset one


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_bad_actions_rejected_and_saturation_flagged(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    m = env.action_space.shape[0]
    big = np.zeros(m)
    big[0] = 2.0
    _, _, _, _, info = env.step(big)
    assert info["saturated"][0] and not info["saturated"][1:].any()
    bad = np.zeros(m)
    bad[0] = np.nan
    with pytest.raises(ActionError, match="NaN"):
        env.step(bad)
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(m + 1))
    with pytest.raises(TypeError, match="no_such_option"):  # unknown keyword, named
        gym.make(env_id, no_such_option=1)
    with pytest.raises(TypeError, match="no_such_key"):  # unknown scenario key, named
        env.reset(options={"no_such_key": 1})


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_render_rgb_array_and_pickle(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(0.5 * np.ones(env.action_space.shape))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    a = np.full(env.action_space.shape, 0.1)
    np.testing.assert_array_equal(clone.step(a)[0], env.unwrapped.step(a)[0])


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_observations_do_not_share_memory(env_id):
    env = gym.make(env_id)
    o1, _ = env.reset(seed=0)
    o2 = env.step(np.zeros(env.action_space.shape))[0]
    assert not np.shares_memory(o1, o2)
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    v1, _ = venv.reset(seed=0)
    v2 = venv.step(np.zeros((2,) + venv.single_action_space.shape))[0]
    assert not np.shares_memory(v1, v2)
