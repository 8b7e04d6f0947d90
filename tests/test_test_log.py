"""The test-evaluation log lists every recipe scored on a test split, replaced ones too."""

import math

from vibrogym.evaluation import test_log
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import ControllerSpec, Job
from vibrogym.tasks import load_task

TASK = load_task("inverted_l_impulse")


def _job(label, options, scenario="impulse_1mNs", seed=1000, suite=TASK.suite_name, version="v-a"):
    return Job(
        suite=suite,
        env_id=TASK.env_id,
        scenario=scenario,
        controller=label,
        seed=seed,
        scenario_options={},
        episode_length_s=TASK.episode_length_s,
        controller_spec=ControllerSpec(label=label, baseline=label.split(".")[0], options=options),
        env_kwargs=TASK.env_kwargs,
        suite_version=version,
    )


def test_a_replaced_recipe_stays_in_the_log(tmp_path):
    with ResultStore(tmp_path / "s.sqlite") as store:
        first = [_job("open_loop", {}), _job("lqg", {"control_weight_scale": 1.0})]
        store.register_version(TASK.suite_name, "v-a", [j.key for j in first])
        store.record(first[0], {"lq_cost": 4.0}, finished_at=100.0)
        store.record(first[1], {"lq_cost": 1.0}, finished_at=101.0)
        # the recipe changes after its test score was seen: a new definition of the suite
        second = [
            _job("open_loop", {}, version="v-b"),
            _job("lqg", {"control_weight_scale": 0.03125}, version="v-b"),
        ]
        store.register_version(TASK.suite_name, "v-b", [j.key for j in second])
        store.record(second[1], {"lq_cost": 0.5}, finished_at=200.0)
        # validation runs are not test evaluations
        store.record(
            _job("lqg.t00", {}, suite=TASK.suite_name + "-validation", scenario="val00", seed=100),
            {"lq_cost": 1.0},
        )
        entries = test_log.test_log(store, [TASK])
    lqg = [e for e in entries if e.label == "lqg"]
    assert len(lqg) == 2 and {e.suite for e in entries} == {TASK.suite_name}
    old, new = sorted(lqg, key=lambda e: e.first_s)
    assert (old.current, new.current) == (False, True)
    assert old.mean_score == 0.25 and new.mean_score == 0.125  # cost / the open loop's 4.0
    assert "control_weight_scale=1.0" in old.description and old.recipe != new.recipe
    text = test_log.to_markdown(entries)
    assert "| replaced |" in text and "| current |" in text and "1970-01-01 00:01" in text
    assert not math.isnan(old.mean_score)
