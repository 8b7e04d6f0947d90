"""The runner's design cache: a copied design scores bit-identically to a fresh design.

Independent computation: each job is also run with an empty cache (the controller designed
anew on the job's env, as before the cache existed); metrics and time series must be equal to
the last bit (``==`` on floats, ``np.array_equal`` on arrays), for controllers that keep a
reference to their env (the AMB unbalance compensators read the env's tachometer), adaptive
ones with internal state (ALQG, LVQ switching) and a saved agent.
"""

from __future__ import annotations

import numpy as np
import pytest

from vibrogym.evaluation import runner
from vibrogym.evaluation.design_cache import DesignCache
from vibrogym.evaluation.suites import ControllerSpec, Job

IMPULSE = {"excitation": {"kind": "impulse", "time": 0.05, "amplitude": 1.0e-3}}

CASES = [
    ("vibrogym/InvertedL-v1", "lqg", IMPULSE, 0.6),
    ("vibrogym/InvertedL-v1", "alqg", IMPULSE, 0.6),
    ("vibrogym/InvertedL-v1", "lvq_switching", IMPULSE, 0.6),
    ("vibrogym/ViscoelasticBeam-v1", "lqg", {}, 0.5),
    (
        "vibrogym/AMBSpindle-v1",
        "hinf_unbalance",
        {"speed_rpm": 4500.0, "unbalance_kg_m": 2.0e-6, "unbalance_phase": 0.0},
        0.05,
    ),
]


def _job(env_id, controller, options, length, seed, spec=None):
    return Job(
        suite="cache-test",
        env_id=env_id,
        scenario="s",
        controller=controller,
        seed=seed,
        scenario_options=options,
        episode_length_s=length,
        controller_spec=spec,
    )


def _run_fresh_and_cached(jobs, monkeypatch):
    """Metrics and series of ``jobs`` played with a fresh design each (the first two), and
    all of them through one cache."""
    out = {}
    for mode, todo in (("fresh", jobs[:2]), ("cached", jobs)):
        cache = DesignCache()
        monkeypatch.setattr(runner, "DESIGNS", cache)
        results = []
        for job in todo:
            if mode == "fresh":
                cache._designs.clear()
            metrics, series, _ = runner.run_job(job, save_series=True)
            results.append((metrics, series))
        out[mode] = (results, cache.hits)
    return out


def _assert_identical(a, b):
    (ma, sa), (mb, sb) = a, b
    assert ma.keys() == mb.keys()
    for k in ma:
        assert ma[k] == mb[k] or (np.isnan(ma[k]) and np.isnan(mb[k])), k
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k


@pytest.mark.parametrize(
    "env_id,controller,options,length", CASES, ids=[f"{c[0].split('/')[1]}-{c[1]}" for c in CASES]
)
def test_cached_design_scores_bit_identically(env_id, controller, options, length, monkeypatch):
    # seeds 0, 1, 0: the third job reuses a design whose copy already played an episode
    jobs = [_job(env_id, controller, options, length, seed) for seed in (0, 1, 0)]
    out = _run_fresh_and_cached(jobs, monkeypatch)
    assert out["fresh"][1] == 0 and out["cached"][1] == 2
    fresh, cached = out["fresh"][0], out["cached"][0]
    for a, b in zip(fresh + fresh[:1], cached):
        _assert_identical(a, b)


def test_cached_agent_scores_bit_identically(monkeypatch):
    pytest.importorskip("torch")
    from vibrogym.agents.directory import agent_digest, resolve_agent_path

    name = "reference_agents/ppo_1e5-inverted_l_impulse-s1"
    path = resolve_agent_path(name)
    spec = ControllerSpec(label="ppo", agent=name, digest=agent_digest(path))
    jobs = [_job("vibrogym/InvertedL-v1", "ppo", IMPULSE, 0.4, seed, spec) for seed in (0, 1)]
    out = _run_fresh_and_cached(jobs, monkeypatch)
    assert out["cached"][1] == 1
    for fresh, cached in zip(out["fresh"][0], out["cached"][0]):
        _assert_identical(fresh, cached)


def test_cache_keys_do_not_mix_configurations(monkeypatch):
    """Another env configuration or other controller options design anew."""
    cache = DesignCache()
    monkeypatch.setattr(runner, "DESIGNS", cache)
    base = _job("vibrogym/InvertedL-v1", "lqg", IMPULSE, 0.2, 0)
    other_env = Job(
        suite="cache-test",
        env_id=base.env_id,
        scenario="s",
        controller="lqg",
        seed=0,
        scenario_options=IMPULSE,
        episode_length_s=0.2,
        env_kwargs={"sensor_noise_v": 0.0},
    )
    other_length = _job("vibrogym/InvertedL-v1", "lqg", IMPULSE, 0.3, 0)
    for job in (base, other_env, other_length):
        runner.run_job(job)
    assert cache.misses == 3 and cache.hits == 0


def test_cache_is_bounded():
    cache = DesignCache(max_designs=2)
    for k in "abc":
        cache.controller(k, object(), lambda env: [env])
    assert list(cache._designs) == ["b", "c"]
