"""The ``dtype="float32"`` option of the linear envs against float64 (the reference).

Independent computation: the same env, seed and controller run in float64. Measured on this
machine (max |obs32 - obs64| / max |obs64| over the episode; |return32 - return64| /
|return64|), numpy path and numba kernel alike:

| case | obs | return |
|---|---|---|
| InvertedL impulse, open loop (2000 steps) | 5e-7 | 1.3e-6 |
| InvertedL payload_change_10g, LQG | 2e-7 | 1.2e-7 |
| InvertedL payload_change_10g, open loop | 7e-7 | 9e-7 |
| Beam impulse, open loop (5000 steps) | 5.9e-6 | 2.9e-5 |
| Beam impulse, LQG | 5e-7 | 7.5e-7 |
| Beam random force, open loop | 1.2e-5 | 2.4e-5 |

Tolerances below: 5e-5 on observations, 1e-4 on returns (a few times the worst case). The
deviation must also be non-zero (above 1e-9): a float32 run that silently ran in float64
fails. Numbers also in docs/backends.md.
"""

import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym import baselines
from catalog_cases import LINEAR
from vibrogym.envs import catalog, fast, stacked
from vibrogym.errors import ParameterError

OBS_TOL, RETURN_TOL = 5e-5, 1e-4

CASES = [
    ("vibrogym/InvertedL-v1", None, None),
    ("vibrogym/InvertedL-v1", "payload_change_10g", "lqg"),
    ("vibrogym/InvertedL-v1", "payload_change_10g", None),
    ("vibrogym/ViscoelasticBeam-v1", None, None),
    ("vibrogym/ViscoelasticBeam-v1", None, "lqg"),
    ("vibrogym/ViscoelasticBeam-v1", "random", None),
]


def _episode(env_id, dtype, scenario, controller, seed=0):
    """Observations (float64) and rewards of one full default-length episode."""
    env = gym.make(env_id, dtype=dtype)
    ctrl = None if controller is None else baselines.make(controller, env)
    obs, _ = env.reset(seed=seed, options=None if scenario is None else {"name": scenario})
    if ctrl is not None:
        ctrl.reset(seed)
    zero = np.zeros(env.action_space.shape, np.float32)
    out, rewards, done = [obs], [], False
    while not done:
        obs, r, term, trunc, _ = env.step(zero if ctrl is None else ctrl.act(obs))
        out.append(obs)
        rewards.append(r)
        done = term or trunc
    assert env.unwrapped.core.dtype == np.dtype(dtype)
    return np.array(out, dtype=float), np.array(rewards)


@pytest.mark.parametrize("env_id,scenario,controller", CASES)
def test_float32_error_against_float64(env_id, scenario, controller):
    o64, r64 = _episode(env_id, "float64", scenario, controller)
    o32, r32 = _episode(env_id, "float32", scenario, controller)
    assert o32.shape == o64.shape
    d_obs = np.abs(o32 - o64).max() / np.abs(o64).max()
    d_ret = abs(r32.sum() - r64.sum()) / abs(r64.sum())
    assert 1e-9 < d_obs < OBS_TOL
    assert d_ret < RETURN_TOL
    assert np.isfinite(r32).all() and r32.dtype == np.float64  # rewards returned as float64


def test_float32_buffers_and_bad_dtype():
    core = gym.make("vibrogym/ViscoelasticBeam-v1", dtype="float32").unwrapped.core
    assert core._MT.dtype == np.float32 and core._bufs[0].dtype == np.float32
    assert core._w.dtype == np.float32 and core._scale.dtype == np.float32
    assert gym.make("vibrogym/InvertedL-v1", dtype=np.float32).unwrapped.core.dtype == np.float32
    with pytest.raises(
        ParameterError, match=r"dtype = 'float16' is not one of \['float32', 'float64'\]"
    ):
        gym.make("vibrogym/InvertedL-v1", dtype="float16")
    with pytest.raises(ParameterError, match="dtype"):
        gym.make_vec(
            "vibrogym/ViscoelasticBeam-v1",
            num_envs=2,
            vectorization_mode="vector_entry_point",
            dtype="int32",
        )
    for env_id in catalog.env_ids(linear=False):  # the nonlinear envs stay float64
        with pytest.raises(TypeError, match="dtype"):
            gym.make(env_id, dtype="float32")


@pytest.mark.parametrize("env_id", LINEAR)
def test_float32_vector_env_matches_single_env(env_id):
    """Copy i of the float32 vector env follows the float32 single env seeded seed + i (to
    float32 rounding: the products are summed in another order) and stays within the float32
    tolerance of the float64 vector env, through an autoreset."""
    kw = {"episode_length_s": 0.3, "scenario": "random"}
    shape = gym.make(env_id).action_space.shape
    acts = 0.5 * np.random.default_rng(1).uniform(-1, 1, (400, 3) + shape)
    runs = {}
    for dtype in ("float32", "float64"):
        venv = gym.make_vec(
            env_id, num_envs=3, vectorization_mode="vector_entry_point", dtype=dtype, **kw
        )
        obs = [venv.reset(seed=7)[0]]
        obs += [venv.step(a)[0] for a in acts]
        runs[dtype] = np.array(obs, dtype=float)
    scale = np.abs(runs["float64"]).max()
    np.testing.assert_allclose(runs["float32"], runs["float64"], rtol=0, atol=OBS_TOL * scale)
    env = gym.make(env_id, dtype="float32", **kw)
    single, done = [env.reset(seed=8)[0]], False
    for a in acts[:, 1]:
        if done:  # NEXT_STEP: the vector copy resets on the call after the last step
            single.append(env.reset()[0])
            done = False
            continue
        obs, _, term, trunc, _ = env.step(a)
        single.append(obs)
        done = term or trunc
    np.testing.assert_allclose(
        runs["float32"][:, 1], np.array(single, dtype=float), rtol=0, atol=1e-5 * scale
    )


@pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed")
def test_float32_kernel_matches_numpy_path(monkeypatch):
    """The compiled single-env step (numba, float32 buffers, float64 accumulation) against the
    float32 numpy path: same trajectory to float32 rounding, and the kernel does run."""
    runs = {}
    for compiled in (True, False):
        monkeypatch.setattr(stacked, "HAVE_NUMBA", compiled)
        env = gym.make("vibrogym/InvertedL-v1", dtype="float32", episode_length_s=2.0)
        core = env.unwrapped.core
        calls = []
        original = core.step_one

        def counting(a, n):
            done = original(a, n)
            calls.append(done is not None)
            return done

        core.step_one = counting
        obs = [env.reset(seed=2)[0]]
        rew = []
        for _ in range(core.episode_steps):
            o, r, *_ = env.step(np.full(2, 0.1, np.float32))
            obs.append(o)
            rew.append(r)
        fast_steps = sum(calls)
        runs[compiled] = (np.array(obs, float), np.array(rew), fast_steps, core)
    o_fast, r_fast, n_fast, core = runs[True]
    o_np, r_np, _, _ = runs[False]
    assert n_fast > 0.9 * core.episode_steps  # the kernel ran on (nearly) every step
    scale = np.abs(o_np).max()
    np.testing.assert_allclose(o_fast, o_np, rtol=0, atol=1e-5 * scale)
    np.testing.assert_allclose(r_fast, r_np, rtol=0, atol=1e-5 * np.abs(r_np).max())
