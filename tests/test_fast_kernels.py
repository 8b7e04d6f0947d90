"""Compiled single-env kernels (numba, extra ``fast``) against the numpy paths; noise streams.

The kernels of :mod:`vibrogym.envs.fast` and :mod:`vibrogym.envs.amb_kernel` (the AMB's
compiled step, held equal here to its definition :mod:`vibrogym.plants.amb.dynamics`, the
numpy path) add the same terms as the numpy code in another order, so trajectories agree
to rounding: observations (float32) to 1e-6 relative, rewards to 1e-9 relative over whole
episodes (the AMB with its unstable open loop included; the
internal PD keeps it bounded). Without numba these tests are skipped.
"""

import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym.envs import fast, stacked
from vibrogym.envs.batched import NoiseStreams

pytestmark = pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba not installed")

CASES = [
    ("vibrogym/InvertedL-v1", {"episode_length_s": 1.5}, None),
    (
        "vibrogym/InvertedL-v1",
        {"episode_length_s": 1.5, "obs_window": 3},
        {
            "payload_changes": [{"time": 0.5, "tip_mass": 0.010}],
            "excitation": [
                {"kind": "impulse", "time": 0.2, "amplitude": 0.001},
                {"kind": "impulse", "time": 1.0, "amplitude": 0.001},
            ],
        },
    ),
    ("vibrogym/InvertedL-v1", {"episode_length_s": 1.0}, {"name": "random"}),
    ("vibrogym/ViscoelasticBeam-v1", {"episode_length_s": 0.4}, None),
    ("vibrogym/AMBSpindle-v1", {"episode_length_s": 0.2}, None),
    ("vibrogym/AMBSpindle-v1", {"episode_length_s": 0.2}, {"name": "unbalance"}),
    (
        "vibrogym/AMBSpindle-v1",
        {"episode_length_s": 0.2, "force_noise_n": 0.1},
        {"name": "force_step"},
    ),
]


def _rollout(env_id, kwargs, options, compiled, monkeypatch):
    monkeypatch.setattr(stacked, "HAVE_NUMBA", compiled)  # read at each step
    monkeypatch.setattr(fast, "HAVE_NUMBA", compiled)  # read by the AMB core at reset
    env = gym.make(env_id, **kwargs)
    core = env.unwrapped.core
    obs, _ = env.reset(seed=5, options=options)
    m = env.action_space.shape
    acts = 0.3 * np.random.default_rng(2).uniform(-1, 1, (core.episode_steps,) + m)
    out, rew, fast_steps = [obs], [], 0
    original = core.step_one

    def counting(a, n):
        nonlocal fast_steps
        done = original(a, n)
        fast_steps += done is not None
        return done

    core.step_one = counting
    for a in acts.astype(np.float32):
        obs, r, term, _, _ = env.step(a)
        out.append(obs)
        rew.append(r)
        if term:
            break
    return np.array(out), np.array(rew), fast_steps


@pytest.mark.parametrize("env_id,kwargs,options", CASES)
def test_kernel_matches_numpy_path(env_id, kwargs, options, monkeypatch):
    o_fast, r_fast, n_fast = _rollout(env_id, kwargs, options, True, monkeypatch)
    o_np, r_np, n_np = _rollout(env_id, kwargs, options, False, monkeypatch)
    assert n_np == 0
    if options != {"name": "random"} and kwargs.get("obs_window", 1) == 1:
        assert n_fast > 0.9 * len(r_fast)  # the kernel ran on (nearly) every step
    assert o_fast.shape == o_np.shape
    scale = np.abs(o_np).max()
    np.testing.assert_allclose(o_fast, o_np, rtol=1e-6, atol=1e-6 * scale)
    np.testing.assert_allclose(r_fast, r_np, rtol=1e-9, atol=1e-12 * np.abs(r_np).max())


def test_noise_widths_draw_only_what_is_used():
    """Copies draw blocks of their own width from their own generator, zero-padded, and
    the step-major and copy-major reads agree."""
    n, dim, block = 70, 3, 8
    rngs = [np.random.default_rng(i) for i in range(n)]
    widths = np.array([3 if i % 3 == 0 else (2 if i % 3 == 1 else 0) for i in range(n)])
    ns = NoiseStreams(n, dim, block)
    ns.assign(np.arange(n), rngs, widths)
    got = np.array([ns.draw().copy() for _ in range(2 * block)])  # (steps, n, 3)
    for i in (0, 1, 2, 69):
        ref = np.random.default_rng(i)
        w = widths[i]
        expect = np.zeros((2 * block, dim))
        if w:
            expect[:block, :w] = ref.standard_normal((block, w))
            expect[block:, :w] = ref.standard_normal((block, w))
        np.testing.assert_array_equal(got[:, i], expect)
    # a partial reset takes the per-copy path and still serves the same streams
    ns.assign(np.array([1]), [np.random.default_rng(1)], np.array([2]))
    first = ns.draw()
    np.testing.assert_array_equal(
        first[1, :2], np.random.default_rng(1).standard_normal((block, 2))[0]
    )


def test_noise_stream_runs_on_across_resets_without_a_new_seed():
    """A reset that keeps the generator and width continues the block (nothing drawn is
    thrown away); a new generator starts a new block."""
    block = 8
    ns = NoiseStreams(2, 2, block)
    rngs = [np.random.default_rng(5), np.random.default_rng(6)]
    ns.assign(np.arange(2), rngs)
    ref = np.random.default_rng(6).standard_normal((2 * block, 2))
    got = [ns.draw()[1].copy() for _ in range(3)]
    ns.assign(np.array([1]), [rngs[1]])  # copy 1 resets, same generator: runs on
    got += [ns.draw()[1].copy() for _ in range(2 * block - 3)]
    np.testing.assert_array_equal(np.array(got), ref)
    ns.assign(np.array([1]), [np.random.default_rng(6)])  # a new seed: a new stream
    np.testing.assert_array_equal(ns.draw()[1], ref[0])


def test_drifted_noise_reads_are_the_same_compiled_and_in_numpy(monkeypatch):
    """Copies at different block positions (after partial resets), some frozen (about to
    reset): the compiled gather (``fast.gather_noise``) serves the same arrays, positions
    and fast-path switch as the numpy indexing it replaces, bit for bit."""
    from vibrogym.envs import fast

    if fast.gather_noise is None:
        pytest.skip("numba not installed")

    def run():
        n, block = 9, 8
        ns = NoiseStreams(n, 2, block)
        ns.assign(np.arange(n), [np.random.default_rng(i) for i in range(n)])
        out, mask = [], np.random.default_rng(0)
        for k in range(30):
            if k in (3, 11):  # partial resets with new streams: positions drift apart
                idx = np.array([1, 4]) if k == 3 else np.array([0, 7, 8])
                ns.assign(idx, [np.random.default_rng(100 + k + i) for i in idx])
            frozen = (mask.random(n) < 0.2) if k % 4 == 1 else None
            out.append(ns.draw(frozen).copy())
            out.append(ns._pos.copy() if ns._common < 0 else np.full(n, ns._common))
        return out

    compiled = run()
    monkeypatch.setattr(fast, "gather_noise", None)
    for a, b in zip(compiled, run(), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    "scenario,kw",
    [("unbalance", {"force_noise_n": 0.1}), ("levitate", {"internal_controller": False})],
)
def test_amb_vector_kernel_matches_definition_and_single_envs(scenario, kw, monkeypatch):
    """The fused kernel over 130 copies (three chunks of :data:`amb_kernel.CHUNK`, the last
    partial) against the array-API definition (the numpy path, :mod:`vibrogym.plants.amb.dynamics`):
    rewards to 1e-9 relative, observations (float32) to 1e-6 (BLAS and the kernel sum in
    different orders); and copy i bit for bit equal to the single env seeded seed + i
    (the kernel's arithmetic per copy does not depend on its chunk)."""
    from vibrogym.envs import amb_kernel
    from vibrogym.envs.amb import AMBSpindleEnv, AMBSpindleVectorEnv

    n, steps = 130, 60
    assert n > 2 * amb_kernel.CHUNK
    acts = np.random.default_rng(3).uniform(-1.2, 1.2, (steps, n, 4)).astype(np.float32)
    runs = {}
    for compiled in (True, False):
        monkeypatch.setattr(fast, "HAVE_NUMBA", compiled)
        venv = AMBSpindleVectorEnv(n, scenario=scenario, episode_length_s=0.02, **kw)
        obs = [venv.reset(seed=9)[0]]
        rew, term = [], []
        for a in acts:
            o, r, te, _, _ = venv.step(a)
            obs.append(o), rew.append(r), term.append(te)
        runs[compiled] = np.array(obs), np.array(rew), np.array(term)
    (o_k, r_k, t_k), (o_d, r_d, t_d) = runs[True], runs[False]
    assert t_d.sum() > 0  # touchdowns (and autoresets) inside the window
    np.testing.assert_array_equal(t_k, t_d)
    np.testing.assert_allclose(r_k, r_d, rtol=1e-9, atol=1e-12 * np.abs(r_d).max())
    np.testing.assert_allclose(o_k, o_d, rtol=1e-6, atol=1e-6 * np.abs(o_d).max())
    monkeypatch.setattr(fast, "HAVE_NUMBA", True)
    for i in (0, 64, 129):
        env = AMBSpindleEnv(scenario=scenario, episode_length_s=0.02, **kw)
        seq, done = [env.reset(seed=9 + i)[0]], False
        for a in acts[:, i]:
            if done:
                seq.append(env.reset()[0])
                done = False
                continue
            o, _, te, tr, _ = env.step(a)
            seq.append(o)
            done = te or tr
        np.testing.assert_array_equal(np.array(seq), o_k[:, i])
