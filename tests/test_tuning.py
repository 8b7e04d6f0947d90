"""Protocol v2 tuning: classical options selected on the validation split only."""

import math

import pytest
import yaml

from vibrogym.evaluation.runner import run_jobs
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import Job
from vibrogym.tasks import TaskError, task_from_dict
from vibrogym.tasks.jobs import task_jobs
from vibrogym.tasks.spec import TASKS_DIR
from vibrogym.tasks.tuning import (
    PUBLISHED_SUFFIX,
    Selection,
    grid_label,
    select,
    selection_summary,
    validation_jobs,
)

AVAILABLE = lambda env_id: ["open_loop", "lqg", "lqg_robust"]  # noqa: E731


def _task(**tuning):
    data = yaml.safe_load((TASKS_DIR / "inverted_l_payload.yaml").read_text())
    data["validation"].update(samples=2, seeds=[100])
    data["tuning"] = tuning or {"lqg": {"control_weight_scale": [0.03125, 1.0]}}
    return task_from_dict(data, "inverted_l_payload")


def test_validation_jobs_play_only_validation_draws():
    task = _task()
    jobs = validation_jobs(task, AVAILABLE)
    assert {j.suite for j in jobs} == {f"inverted_l_payload-v{task.version}-validation"}
    labels = [grid_label("lqg", p) for p in task.tuning_grid("lqg")]
    assert sorted({j.controller for j in jobs}) == sorted(labels + ["open_loop"])
    assert labels[0] == grid_label("lqg", {"control_weight_scale": 0.03125})  # by content
    assert len(set(labels)) == 2 and all(lab.startswith("lqg.g") for lab in labels)
    test_names = {sc.name for sc in task.test.scenarios}
    assert {j.scenario for j in jobs} == {"val00", "val01"} and not test_names & {
        j.scenario for j in jobs
    }
    assert {j.seed for j in jobs} == {100}
    assert {
        j.controller_spec.options["control_weight_scale"]
        for j in jobs
        if j.controller != "open_loop"
    } == {0.03125, 1.0}


def test_selection_uses_the_validation_runs_only(tmp_path):
    """Selection by the agents' rule (lowest mean cost ratio over the validation runs), from
    stored validation jobs; poisoned rows on the *test* split under the same labels change
    nothing (the test split is never read)."""
    task = _task()
    jobs = validation_jobs(task, AVAILABLE)
    with ResultStore(tmp_path / "s.sqlite") as store:
        run_jobs(jobs, store, workers=1, backend="serial", progress=False)
        for j in jobs:  # a test-split row of every grid label, with an absurd cost
            fake = Job(
                suite=task.suite_name,
                env_id=j.env_id,
                scenario="jump_2_to_10g",
                controller=j.controller,
                seed=1000,
                scenario_options={},
                controller_spec=j.controller_spec,
                episode_length_s=j.episode_length_s,
                env_kwargs=j.env_kwargs,
            )
            store.record(
                fake,
                {
                    "lq_cost": 1e-9
                    if j.controller == grid_label("lqg", {"control_weight_scale": 1.0})
                    else 1e9
                },
            )
        sel = select(task, store, AVAILABLE)["lqg"]
        rows = {
            (r.controller, r.scenario, r.seed): r.metrics["lq_cost"]
            for r in store.rows(suite=f"inverted_l_payload-v{task.version}-validation")
        }
    by_hand = {}
    for k, point in enumerate(task.tuning_grid("lqg")):
        ratios = [
            rows[(grid_label("lqg", point), sc, 100)] / rows[("open_loop", sc, 100)]
            for sc in ("val00", "val01")
        ]
        by_hand[k] = sum(ratios) / 2
    best = min(by_hand, key=lambda k: (by_hand[k], k))
    assert sel.options == task.tuning_grid("lqg")[best]
    assert sel.validation_score == pytest.approx(by_hand[best], rel=1e-12)
    assert [s for _, s in sel.grid] == pytest.approx([by_hand[0], by_hand[1]], rel=1e-12)
    assert sel.n_runs == 2
    # the reward's own R (scale 1/32 of the published design weight) wins on validation
    assert sel.options["control_weight_scale"] == 0.03125
    assert "lqg: control_weight_scale=0.03125" in selection_summary({"lqg": sel})[0]


def test_a_failed_grid_point_is_out_and_missing_runs_refuse(tmp_path):
    task = _task()
    jobs = validation_jobs(task, AVAILABLE)
    with ResultStore(tmp_path / "s.sqlite") as store:
        first = grid_label("lqg", {"control_weight_scale": 0.03125})
        with pytest.raises(TaskError, match=rf"validation runs of {first} .* are not in the store"):
            select(task, store, AVAILABLE)
        for j in jobs:
            if j.controller == first:
                store.record(j, {}, status="failed", error="design failed")
            else:
                store.record(j, {"lq_cost": 2.0 if j.controller == "open_loop" else 1.0})
        sel = select(task, store, AVAILABLE)["lqg"]
    assert sel.options == {"control_weight_scale": 1.0} and sel.validation_score == 0.5
    assert math.isinf(sel.grid[0][1])


def test_task_jobs_play_the_selection_and_the_published_design():
    task = _task(
        lqg={"control_weight_scale": [0.03125, 1.0]},
        lqg_robust={"control_weight_scale": [0.03125, 1.0]},
    )
    with pytest.raises(TaskError, match=r"tunes \['lqg', 'lqg_robust'\] on its validation split"):
        task_jobs(task, bundled=False, available=AVAILABLE)
    sels = {
        b: Selection(b, {"control_weight_scale": 0.03125}, 0.2, (), 2)
        for b in ("lqg", "lqg_robust")
    }
    jobs = task_jobs(task, bundled=False, available=AVAILABLE, selections=sels)
    opts = {j.controller: j.controller_spec.options for j in jobs}
    assert set(opts) == {
        "open_loop",
        "lqg",
        "lqg" + PUBLISHED_SUFFIX,
        "lqg_robust",
        "lqg_robust" + PUBLISHED_SUFFIX,
    }
    assert opts["lqg"] == {"control_weight_scale": 0.03125} and opts["lqg.published"] == {}
    prior = {"prior": task.prior.as_dict()}  # equal-prior rows always get the prior
    assert opts["lqg_robust"] == {"control_weight_scale": 0.03125, **prior}
    assert opts["lqg_robust.published"] == prior
    assert {j.suite for j in jobs} == {task.suite_name}


def test_a_grid_that_gains_a_point_keeps_the_stored_runs_of_the_others():
    small = validation_jobs(_task(lqg={"control_weight_scale": [0.03125, 1.0]}), AVAILABLE)
    large = validation_jobs(_task(lqg={"control_weight_scale": [0.01, 0.03125, 1.0]}), AVAILABLE)
    assert {j.key for j in small} < {j.key for j in large}  # same keys: nothing reruns


def test_v1_agents_are_the_current_tasks_agents():
    """The tasks keep v1's training distribution and validation split (``training_versions:
    [1, 2]``; the inverted-L tasks' v3 changed only the LVQ row: ``[1, 2, 3]``), so the
    bundled agents trained on v1 play their boards."""
    pytest.importorskip("stable_baselines3")
    from vibrogym.tasks import load_task

    for name, n_agents in (("inverted_l_payload", 41), ("amb_unbalance", 15)):
        task = load_task(name)
        assert task.training_suite_names == tuple(
            f"{name}-v{v}" for v in range(1, task.version + 1)
        )
        sels = {b: Selection(b, {}, 0.1, (), 12) for b in task.tuning}
        agents = {
            j.controller_spec.agent
            for j in task_jobs(task, selections=sels)
            if j.controller_spec.agent
        }
        assert len(agents) == n_agents


class _NoTestSplit:
    """A test split that fails the test on any use."""

    def __getattr__(self, name):
        pytest.fail(f"the tuning read the test split ({name})")


def test_tuning_runs_with_the_test_split_disabled(tmp_path):
    """Grid jobs and the selection never touch ``task.test`` (replaced by a split that
    fails on any attribute access)."""
    import dataclasses

    task = dataclasses.replace(_task(), test=_NoTestSplit())
    jobs = validation_jobs(task, AVAILABLE)
    with ResultStore(tmp_path / "s.sqlite") as store:
        for j in jobs:
            store.record(j, {"lq_cost": 2.0 if j.controller == "open_loop" else 1.0})
        sel = select(task, store, AVAILABLE)["lqg"]
    assert sel.validation_score == 0.5 and sel.n_runs == 2
