"""The batched runner (``evaluation.batched``): a controller's seeds as one vector env.

Independent computation: the same jobs through the per-episode runner (``batch_size=1``:
one single env per job, how every result was computed before batching). Tolerances as in
``tests/test_batched_controllers.py`` (a block product's rounding, kept at rounding level
by the stable loops): metrics within 1e-9 relative; the attenuations (dB) within 1e-8 dB
absolute, since an attenuation near 0 dB is the difference of two nearly equal log
amplitudes (relative errors of the amplitudes grow by 8.7 / |attenuation dB|: on the
standard suite the largest such change was 1.1e-9 dB, a relative 7e-9 of -0.15 dB).
Agents: as above with ``exact_agents`` (one forward per copy, as alone); with the float32 block
forward within 1e-4 relative in the return (float32 rounding, 1.2e-7 per action, over a
closed loop; measured 1.5e-5 at most on the standard suite).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vibrogym.baselines.base import BaseController
from vibrogym.baselines.registry import _REGISTRY, register
from vibrogym.evaluation.batched import make_batches, run_batch
from vibrogym.evaluation.runner import run_jobs
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import ControllerSpec, Job

ROOT = Path(__file__).resolve().parents[1]
IMPULSE = {"excitation": {"kind": "impulse", "time": 0.05, "amplitude": 1.0e-3}}
CASES = [
    ("vibrogym/InvertedL-v1", "lqg", IMPULSE, 0.5),
    ("vibrogym/InvertedL-v1", "alqg", IMPULSE, 0.5),
    ("vibrogym/ViscoelasticBeam-v1", "lqg", {}, 0.3),
    (
        "vibrogym/AMBSpindle-v1",
        "hinf_unbalance",
        {"speed_rpm": 4500.0, "unbalance_kg_m": 2.0e-6, "unbalance_phase": 0.0},
        0.05,
    ),
]


#: A second scenario for the inverted-L rows: the copies of one batch then reset with two
#: sets of options (a payload jump besides the impulse).
PAYLOAD = {**IMPULSE, "tip_mass": 0.02, "payload_changes": [{"time": 0.2, "tip_mass": 0.01}]}


def _jobs(seeds=(0, 1, 2), cases=CASES, spec=None, scenarios=(("s", None),)):
    return [
        Job(
            suite="batch-test",
            env_id=e,
            scenario=name,
            controller=c,
            seed=s,
            scenario_options=o if options is None else options,
            episode_length_s=t,
            controller_spec=spec,
        )
        for e, c, o, t in cases
        for name, options in scenarios
        for s in seeds
    ]


def _metrics(path) -> dict:
    with ResultStore(path, readonly=True) as store:
        return {row.key: row.metrics for row in store.rows()}


def _assert_close(a: dict, b: dict, rel=1e-9):
    assert a.keys() == b.keys()
    for name, x in a.items():
        y = b[name]
        if isinstance(x, float) and (math.isnan(x) or math.isinf(x)):
            assert x == y or (math.isnan(x) and math.isnan(y)), name
        elif "attenuation_db" in name:
            assert y == pytest.approx(x, abs=1e-8), name
        else:
            assert y == pytest.approx(x, rel=rel, abs=1e-300), name


def test_batched_rows_equal_the_per_episode_rows(tmp_path):
    jobs = _jobs() + _jobs(cases=CASES[:2], scenarios=(("payload", PAYLOAD),))
    assert len(make_batches(jobs, 32)) == len(CASES)  # the payload jobs join the impulse's
    for size, name in ((1, "single"), (32, "batched")):
        with ResultStore(tmp_path / f"{name}.sqlite") as store:
            counts = run_jobs(jobs, store, workers=1, progress=False, batch_size=size)
        assert counts == {"total": 18, "skipped": 0, "done": 18, "failed": 0}
    single, batched = _metrics(tmp_path / "single.sqlite"), _metrics(tmp_path / "batched.sqlite")
    assert single.keys() == batched.keys() == {job.key for job in jobs}
    for key in single:
        _assert_close(single[key], batched[key])


def test_batches_group_by_everything_but_scenario_and_seed():
    jobs = _jobs(seeds=range(5))
    batches = make_batches(jobs, 3)
    assert [len(b) for b in batches] == [3, 2] * len(CASES)
    for batch in batches:
        assert len({(j.env_id, j.controller) for j in batch}) == 1
    shorter = [
        Job(
            **{
                **{
                    f: getattr(j, f)
                    for f in (
                        "suite",
                        "env_id",
                        "scenario",
                        "controller",
                        "seed",
                        "scenario_options",
                    )
                },
                "episode_length_s": 0.2,
            }
        )
        for j in jobs[:2]
    ]
    assert len(make_batches(jobs[:2] + shorter, 32)) == 2  # another episode length
    assert sorted(j.key for b in batches for j in b) == sorted(j.key for j in jobs)
    assert all(len(b) == 1 for b in make_batches(jobs, 1))


def test_an_interrupted_batched_run_resumes_without_loss_or_duplicates(tmp_path, monkeypatch):
    """Ctrl-C while a batch's rows are being written: the rows written stay, the rest run
    on the next call (as a smaller batch), each job once."""
    jobs = _jobs(seeds=range(4), cases=CASES[:1])
    path = tmp_path / "r.sqlite"
    real = ResultStore.record
    written = []

    def record_then_interrupt(self, job, *args, **kwargs):
        if len(written) == 2:
            raise KeyboardInterrupt
        written.append(job.key)
        return real(self, job, *args, **kwargs)

    monkeypatch.setattr(ResultStore, "record", record_then_interrupt)
    with ResultStore(path) as store, pytest.raises(KeyboardInterrupt):
        run_jobs(jobs, store, workers=1, progress=False)
    monkeypatch.setattr(ResultStore, "record", real)
    with ResultStore(path) as store:
        counts = run_jobs(jobs, store, workers=1, progress=False)
        keys = [row.key for row in store.rows()]
    assert counts == {"total": 4, "skipped": 2, "done": 2, "failed": 0}
    assert sorted(keys) == sorted(j.key for j in jobs)  # each job once


@pytest.fixture()
def failing_on_seed_2():
    """A baseline whose episode fails on seed 2 only."""

    class FailsOnTwo(BaseController):
        name = "fails_on_two"

        def reset(self, seed=None):
            if seed == 2:
                raise RuntimeError("seed 2 is refused")

        def act(self, observation):
            return np.zeros(self.action_shape)

    register("fails_on_two", "test: fails on seed 2")(
        lambda env: FailsOnTwo(env.action_space.shape)
    )
    yield
    del _REGISTRY["fails_on_two"]


def test_a_failing_seed_fails_alone(tmp_path, failing_on_seed_2):
    """A batch that raises is played again job by job: the failing seed is recorded with its
    own error, the other seeds as done."""
    jobs = _jobs(seeds=range(4), cases=[("vibrogym/InvertedL-v1", "fails_on_two", {}, 0.1)])
    with ResultStore(tmp_path / "r.sqlite") as store:
        counts = run_jobs(jobs, store, workers=1, progress=False)
        rows = {row.seed: row for row in store.rows(status=None)}
    assert counts["done"] == 3 and counts["failed"] == 1
    assert rows[2].status == "failed" and "seed 2 is refused" in rows[2].error
    assert all(rows[s].status == "done" for s in (0, 1, 3))


def test_batch_size_is_checked(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        for bad in (0, -1, 2.5, True):
            with pytest.raises(ValueError, match="batch_size"):
                run_jobs(_jobs()[:1], store, workers=1, progress=False, batch_size=bad)


def test_an_agent_batch_is_exact_per_copy_or_float32_close():
    pytest.importorskip("stable_baselines3")
    agent = ROOT / "vibrogym" / "reference_agents" / "ppo_1e5-inverted_l_payload-s1"
    spec = ControllerSpec(label="ppo_test", agent=str(agent)).with_digest()
    jobs = _jobs(cases=[("vibrogym/InvertedL-v1", "ppo_test", IMPULSE, 0.4)], spec=spec)
    from vibrogym.evaluation.runner import run_job

    alone = [run_job(job)[0] for job in jobs]
    exact = [m for m, _, _ in run_batch(jobs, exact_agents=True)]
    blocks = [m for m, _, _ in run_batch(jobs)]
    for a, e, b in zip(alone, exact, blocks):
        _assert_close(a, e)  # the agent's forward as alone: the env's rounding only
        assert b["return"] == pytest.approx(a["return"], rel=1e-4)
        assert b["lq_cost"] == pytest.approx(a["lq_cost"], rel=1e-4)
