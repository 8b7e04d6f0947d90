"""Controllers on a batch of env copies (``baselines.batch``, the batched form of ``base``).

Independent computation: each copy of a batched rollout on the native vector env is played
again alone, by a freshly designed controller on the single env seeded with the copy's
seed (the per-episode path every result was computed with before batching); both forms
return every action in the action space's dtype (float32; issue 30). Tolerances:
the vector env's step and the controllers' block products add in another order than one
copy's (last-bit differences, ``<= 1.9e-17`` absolute per step on the inverted-L, measured
in the batching issue), which stable closed loops keep at rounding level: returns within
1e-9 relative, actions within 1e-9 absolute (actions are in [-1, 1]); counters exact.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401
from catalog_cases import IDS, contract_case
from vibrogym import baselines
from vibrogym.baselines.batch import CopyView, PerCopy, for_batch
from vibrogym.envs import make_vector_env
from vibrogym.errors import ShapeError
from vibrogym.rollout import rollout

SEEDS = [3, 4, 5]
#: Short episodes (s) that still hold the envs' impulses / settling (an env not listed: its
#: contract case's episode, without options).
LENGTHS = {
    "vibrogym/InvertedL-v1": 0.4,
    "vibrogym/ViscoelasticBeam-v1": 0.3,
    "vibrogym/AMBSpindle-v1": 0.04,
}
#: Scenarios that make the adaptive and switching baselines act: a payload change on the
#: inverted-L (ALQG, LVQ, the clairvoyant bound redesign), a speed with unbalance on the AMB.
OPTIONS = {
    "vibrogym/InvertedL-v1": {"payload_changes": [{"time": 0.2, "tip_mass": 0.02}]},
    "vibrogym/ViscoelasticBeam-v1": {},
    "vibrogym/AMBSpindle-v1": {
        "speed_rpm": 4500.0,
        "unbalance_kg_m": 2.0e-6,
        "unbalance_phase": 0.0,
    },
}
#: Every (catalog env, baseline that applies to it) pair.
CASES = [(env_id, name) for env_id in IDS for name in baselines.available(env_id)]


@pytest.mark.parametrize("env_id,name", CASES, ids=[f"{e.split('/')[1]}-{n}" for e, n in CASES])
def test_batched_copy_plays_as_the_single_env(env_id, name):
    length = LENGTHS.get(env_id, contract_case(env_id)[0]["episode_length_s"])
    options = OPTIONS.get(env_id, {})
    env = gym.make(env_id, episode_length_s=length)
    vec = make_vector_env(env_id, len(SEEDS), episode_length_s=length)
    batch = for_batch(baselines.make(name, env), env, vec)
    ep = rollout(vec, batch, seed=SEEDS, options=options)
    for i, seed in enumerate(SEEDS):
        alone = rollout(env, baselines.make(name, env), seed=seed, options=options)
        copy = ep.copy(i)
        assert len(copy.rewards) == len(alone.rewards)
        # every step's action in the action space's dtype (float32), single and batched form
        assert copy.actions.dtype == alone.actions.dtype == env.action_space.dtype
        assert all(env.action_space.contains(a) for a in alone.actions)
        assert bool(copy.terminated) == bool(alone.terminated)
        np.testing.assert_allclose(copy.actions, alone.actions, rtol=0, atol=1e-9)
        assert copy.episode_return == pytest.approx(alone.episode_return, rel=1e-9)
        assert copy.controller_info.keys() == alone.controller_info.keys()
        for key, value in alone.controller_info.items():
            if np.ndim(value) == 0:
                assert copy.controller_info[key] == pytest.approx(value, rel=1e-9), key


def test_native_batches_where_the_controller_allows():
    """The linear designs and the MPC (its QPs per copy inside) act on the whole batch at
    once; the adaptive and privileged ones through one copy per env copy."""
    env = gym.make("vibrogym/InvertedL-v1")
    vec = make_vector_env("vibrogym/InvertedL-v1", 2)
    for name in ("lqg", "pole_placement", "rate_feedback", "open_loop", "mpc", "mpc_robust"):
        assert not isinstance(for_batch(baselines.make(name, env), env, vec), PerCopy), name
    for name in ("alqg", "lvq_switching", "bound_clairvoyant_lqg"):
        assert isinstance(for_batch(baselines.make(name, env), env, vec), PerCopy), name
    amb = gym.make("vibrogym/AMBSpindle-v1")
    amb_vec = make_vector_env("vibrogym/AMBSpindle-v1", 2)
    for name in ("hinf", "hinf_unbalance", "lqg_amb"):
        assert not isinstance(for_batch(baselines.make(name, amb), amb, amb_vec), PerCopy), name


def test_masked_reset_restarts_only_those_copies():
    """``reset(mask=...)``: the masked copy acts as a fresh controller on its observations,
    the other goes on as if nothing happened."""
    env = gym.make("vibrogym/InvertedL-v1")
    ctrl = baselines.make("lqg", env)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(6, 2, env.observation_space.shape[0]))
    ctrl.reset()
    for k in range(3):
        ctrl.act(obs[k])
    ctrl.reset(mask=np.array([False, True]))
    out = np.array([ctrl.act(obs[k]) for k in range(3, 6)])
    fresh, cont = baselines.make("lqg", env), baselines.make("lqg", env)
    fresh.reset()
    cont.reset()
    for k in range(3):
        cont.act(obs[k, 0])
    np.testing.assert_allclose(out[:, 1], [fresh.act(obs[k, 1]) for k in range(3, 6)], atol=1e-12)
    np.testing.assert_allclose(out[:, 0], [cont.act(obs[k, 0]) for k in range(3, 6)], atol=1e-12)
    with pytest.raises(ShapeError, match="mask"):
        ctrl.reset(mask=np.array([True, False, True]))
    with pytest.raises(ShapeError, match="copies"):
        ctrl.act(obs[0, :1][:, :])  # one copy where the batch has two: reset() first


def test_per_copy_views_read_their_own_copy():
    """A :class:`CopyView` binds the copy index of the oracle and tachometer reads."""
    vec = make_vector_env("vibrogym/AMBSpindle-v1", 2)
    vec.reset(seed=[0, 1], options={"speed_rpm": 3000.0})
    vec.reset(seed=[0, 2], options={"speed_rpm": 6000.0, "reset_mask": np.array([False, True])})
    views = [CopyView(vec, i) for i in range(2)]
    assert [v.tachometer_rpm() for v in views] == [3000.0, 6000.0]
    assert views[1].oracle_params() == vec.oracle_params(1)
    assert views[0].unwrapped is views[0] and views[0].dt == vec.dt
    assert views[0].action_space == vec.single_action_space


def test_per_copy_seeds_and_infos():
    """:class:`PerCopy` gives each copy its own seed (one seed: ``seed + i``, as the vector
    env seeds its copies) and reports each copy's own diagnostics."""
    seen = []

    class Recorder(baselines.base.BaseController):
        def reset(self, seed=None):
            seen.append(seed)

        def act(self, observation):
            return np.zeros(self.action_shape)

        def episode_info(self):
            return {"last_seed": seen[-1]}

    batch = PerCopy([Recorder((2,)) for _ in range(3)])
    batch.reset(7)
    assert seen == [7, 8, 9]
    batch.reset([1, 5, 9], mask=np.array([False, True, False]))
    assert seen[-1] == 5 and len(seen) == 4
    assert batch.act(np.zeros((3, 4))).shape == (3, 2)
    with pytest.raises(ShapeError, match="one row per copy"):
        batch.act(np.zeros((2, 4)))
    with pytest.raises(ShapeError, match="seed has 2 entries"):
        batch.reset([1, 2])


def test_vector_rollout_takes_each_copys_info_when_it_ends():
    """A copy that ends early (an AMB touchdown) reports its diagnostics at its own last
    step, not after the padded steps the others still play."""
    env_id = "vibrogym/AMBSpindle-v1"
    vec = make_vector_env(env_id, 2, episode_length_s=0.05)
    env = gym.make(env_id, episode_length_s=0.05)

    class KickOne(baselines.base.BaseController):
        """Full current on copy 0 (it touches down), nothing on copy 1; counts its acts."""

        supports_batch = True

        def reset(self, seed=None, mask=None):
            self.calls = np.zeros(2, dtype=int)

        def act(self, observation):
            self.calls += 1
            return np.array([[1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0]])

        def episode_infos(self):
            return [{"calls": int(c)} for c in self.calls]

    ep = rollout(vec, KickOne(env.action_space.shape), seed=[0, 1])
    assert bool(ep.terminated[0]) and not bool(ep.terminated[1])
    assert ep.controller_info[0]["calls"] == ep.lengths[0] < ep.lengths[1]
    assert ep.controller_info[1]["calls"] == ep.lengths[1]


def test_evaluation_hints_are_per_copy():
    """Copy ``i``'s hints are those of the single env that played its scenario (the
    natural frequencies follow its payload, the excitation end its own schedule)."""
    env_id = "vibrogym/InvertedL-v1"
    options = [
        {"tip_mass": 0.002},
        {"tip_mass": 0.02, "excitation": {"kind": "impulse", "time": 0.1, "amplitude": 1.0e-3}},
    ]
    vec = make_vector_env(env_id, 2, episode_length_s=0.2)
    ep = rollout(
        vec,
        for_batch(baselines.make("open_loop", gym.make(env_id)), gym.make(env_id), vec),
        seed=[0, 1],
        options=options,
    )
    assert ep.lengths.tolist() == [40, 40]
    for i, opts in enumerate(options):
        env = gym.make(env_id, episode_length_s=0.2)
        rollout(env, baselines.make("open_loop", env), seed=i, options=opts)
        single, copy = env.unwrapped.evaluation_hints(), vec.unwrapped.evaluation_hints(i)
        np.testing.assert_array_equal(copy.mode_freqs_hz, single.mode_freqs_hz)
        assert copy.excitation_end_s == single.excitation_end_s
    assert not np.array_equal(
        vec.unwrapped.evaluation_hints(0).mode_freqs_hz,
        vec.unwrapped.evaluation_hints(1).mode_freqs_hz,
    )
