"""Benchmark tasks: bundled files, held-out test splits, validation messages, sampling."""

import gymnasium as gym
import numpy as np
import pytest
import yaml

from vibrogym.evaluation.suites import expand
from vibrogym.tasks import (
    TaskError,
    available_tasks,
    episode_generators,
    load_task,
    make_training_env,
    task_from_dict,
)
from vibrogym.tasks.spec import TASKS_DIR

TASKS = available_tasks()


def test_bundled_tasks_cover_the_protocol():
    assert {"inverted_l_impulse", "inverted_l_payload", "beam_impulse", "amb_unbalance"} <= set(
        TASKS
    )
    envs = {load_task(n).env_id for n in TASKS}
    assert envs == {
        "vibrogym/InvertedL-v1",
        "vibrogym/ViscoelasticBeam-v1",
        "vibrogym/AMBSpindle-v1",
    }
    pay = load_task("inverted_l_payload")
    # protocol v2: the designer's prior is the training support (2-8 g u 12-20 g)
    assert pay.prior.parameters["tip_mass"] == ((0.002, 0.008), (0.012, 0.020))
    assert pay.prior.as_dict()["parameters"]["tip_mass"] == [[0.002, 0.008], [0.012, 0.020]]
    assert "payload_changes" in pay.training.events and pay.budgets == (100000, 1000000)
    assert pay.equal_prior_baselines == ("lqg_robust", "mpc_robust")


@pytest.mark.parametrize("name", TASKS)
def test_v2_test_splits_extrapolate_and_priors_hold_no_test_value(name):
    """Every bundled task has a declared extrapolation scenario with a value beyond the
    training range's hull, and no held-out test value lies inside the designer's prior."""
    task = load_task(name)
    kinds = [task.held_out[sc.name] for sc in task.test.scenarios]
    assert "extrapolation" in kinds
    supports = {}
    for k, sup in task.training.parameters.items():
        supports.setdefault(k, []).append(sup)
    for spec in task.training.events.values():
        for k, f in spec.fields.items():
            supports.setdefault(k, []).append(f if hasattr(f, "intervals") else f[1])
    for sc in task.test.scenarios:
        held = [v for v in task.training.violations(sc.options) if v.on_value]
        beyond = [v for v in held if v.beyond]
        if task.held_out[sc.name] == "extrapolation":
            assert beyond, sc.name
        else:
            assert held and not beyond, sc.name
        for v in held:  # a held-out value never lies in the prior (v2)
            key = v.field.split(".")[-1].split("[")[0]
            values = v.value if isinstance(v.value, list) else [v.value]
            for iv in task.prior.parameters.get(key, ()):
                assert not any(
                    isinstance(x, (int, float)) and iv[0] <= x <= iv[1] for x in values
                ), (sc.name, key, values, iv)
    hull = {k: (min(s.low for s in ss), max(s.high for s in ss)) for k, ss in supports.items()}
    for k, ivs in task.prior.parameters.items():  # the prior never leaves the training support
        for lo, hi in ivs:
            assert hull[k][0] <= lo <= hi <= hull[k][1]
            assert any(a <= lo and hi <= b for s in supports[k] for a, b in s.intervals)


def test_extrapolation_value_of_the_payload_task_lies_beyond_the_training_range():
    task = load_task("inverted_l_payload")
    sc = next(s for s in task.test.scenarios if task.held_out[s.name] == "extrapolation")
    amps = [abs(e["amplitude"]) for e in sc.options["excitation"]]
    top = max(b for a, b in task.training.events["excitation"].fields["amplitude"].intervals)
    assert min(amps) > top  # 3 mN s > 2 mN s: outside the support's hull, not in a gap


def test_tuning_grids_expand_in_declaration_order_and_are_validated():
    task = load_task("inverted_l_payload")
    grid = task.tuning_grid("lqg")
    assert len(grid) == 28 and grid[0] == {"control_weight_scale": 0.0078125, "sensor_std": 0.03}
    assert grid[1] == {"control_weight_scale": 0.0078125, "sensor_std": 0.1}  # last varies fastest
    assert {"control_weight_scale": 0.03125, "sensor_std": 0.3} in grid  # the reward's own R
    assert task.tuning_grid("open_loop") == []
    _bad(
        lambda d: d["tuning"].update(bound_lqr={"x": [1]}),
        r"tuning.bound_lqr: .* bounds are not tuned",
    )
    _bad(
        lambda d: d["tuning"].update(lqg={"control_weight_scale": []}),
        r"tuning.lqg.control_weight_scale: \[\] is not a non-empty list",
    )
    _bad(
        lambda d: d["tuning"].update(lqg={"a": list(range(9)), "b": list(range(8))}),
        r"tuning.lqg: .* a grid of at most 64 points \(it has 72\)",
    )
    _bad(
        lambda d: d["tuning"].update(lqg={"a": [1, 1]}),
        r"tuning.lqg.a: \[1, 1\] is not distinct values",
    )
    _bad(
        lambda d: d.update(training_versions=[1]),
        r"training_versions: \[1\] is not a list of versions 1..3",
    )
    _bad(
        lambda d: d.update(observation={"tip_mass": 0.003}),
        r"observation: \['tip_mass'\] are already env.kwargs",
    )


@pytest.mark.parametrize("name", TASKS)
def test_test_scenarios_lie_outside_the_training_distribution(name):
    task = load_task(name)
    for sc in task.test.scenarios:
        held_out = [v for v in task.training.violations(sc.options) if v.on_value]
        assert held_out, f"{name}/{sc.name} could be drawn in training"
    # ... and the sampler never leaves its declared support (so it never draws them)
    rng = np.random.default_rng(0)
    for _ in range(500):
        assert task.training.violations(task.sample_training_scenario(rng)) == []
    for sc in task.validation.scenarios:  # validation: fixed draws from training
        assert task.training.violations(sc.options) == []
    assert not set(task.validation.seeds) & set(task.test.seeds)


@pytest.mark.parametrize("name", TASKS)
def test_test_split_is_a_suite_and_the_env_accepts_every_scenario(name):
    task = load_task(name)
    jobs = expand(task.suite(), available=lambda env_id: ["open_loop"])
    assert len(jobs) == len(task.test.scenarios) * len(task.test.seeds)
    assert {j.suite for j in jobs} == {task.suite_name}
    assert all(j.episode_length_s == task.episode_length_s for j in jobs)
    env = gym.make(task.env_id, **task.env_kwargs, episode_length_s=task.episode_length_s)
    rng = np.random.default_rng(3)
    for options in [sc.options for sc in task.test.scenarios] + [
        task.sample_training_scenario(rng) for _ in range(2)
    ]:
        env.reset(seed=0, options=options)  # the env validates every key and range
    env.close()


def test_training_env_draws_fresh_independent_scenarios():
    task = load_task("inverted_l_payload")
    a, b = make_training_env(task), make_training_env(task)
    _, info_a = a.reset(seed=7)
    _, info_b = b.reset(seed=7)
    assert info_a["scenario"] == info_b["scenario"]  # reproducible
    first = info_a["scenario"]
    _, info = a.reset()
    assert info["scenario"] != first  # a new draw every episode
    _, other = b.reset(seed=8)  # copies seeded seed + i are not in lockstep
    times = lambda s: [e["time"] for e in s["excitation"]]  # noqa: E731
    assert times(other["scenario"]) != times(first)
    assert info_a["tip_mass"] == first["tip_mass"]  # the env really runs the draw
    gens4 = [g.random() for g in episode_generators(5, 4)]
    gens2 = [g.random() for g in episode_generators(5, 2)]
    assert gens4[:2] == gens2 and len(set(gens4)) == 4  # copy i independent of n


def _data(name="inverted_l_payload"):
    return yaml.safe_load((TASKS_DIR / f"{name}.yaml").read_text())


def _bad(mutate, match, name="inverted_l_payload"):
    data = _data(name)
    mutate(data)
    with pytest.raises(TaskError, match=match):
        task_from_dict(data, name)


def test_errors_name_the_field():
    _bad(
        lambda d: d.update(primry_score="x"),
        r"tasks.inverted_l_payload: unknown key 'primry_score' \(did you mean 'primary_score'",
    )
    _bad(lambda d: d.pop("prior"), r"missing required key 'prior'")
    _bad(lambda d: d.update(primary_score="speed"), r"primary_score: 'speed' is not one of")
    _bad(lambda d: d.update(version=0), r"version: 0 is not a positive integer")
    _bad(lambda d: d.update(budgets=["lots"]), r"budgets\[0\]: 'lots' is not a number")
    _bad(
        lambda d: d["training"]["parameters"].update(tip_mass=[0.02, 0.002]),
        r"training.parameters.tip_mass\[0\]: \[0.02, 0.002\] is not an interval with low <= high",
    )
    _bad(
        lambda d: d["training"]["events"]["excitation"].update(time=[0.0, 99.0]),
        r"training.events.excitation.time: .* within the episode \[0, 10.24\] s",
    )
    _bad(
        lambda d: d["training"]["events"]["payload_changes"].update(count=[3, 1]),
        r"payload_changes.count: \[3, 1\] is not \[min, max\] integers",
    )
    _bad(
        lambda d: d.update(normalise_by="lqg"),
        r"normalise_by: 'lqg' is not one of the task's bounds",
    )
    _bad(lambda d: d["env"]["kwargs"].update(episode_length_s=3.0), r"env.kwargs.episode_length_s")
    _bad(
        lambda d: d["validation"].update(seeds=[1000]),
        r"validation.seeds: \[1000\] are also test seeds",
    )


def test_test_scenarios_must_be_held_out_explicit_and_declared():
    def inside(d):  # 8 g is a training value: nothing held out any more
        d["test"]["scenarios"]["jump_2_to_10g"]["options"]["payload_changes"][0]["tip_mass"] = 0.008

    _bad(inside, r"test.scenarios.jump_2_to_10g.options: .* lies inside the training distribution")

    def named(d):
        d["test"]["scenarios"]["jump_2_to_10g"]["options"]["name"] = "payload_change_10g"

    _bad(named, r"test.scenarios.jump_2_to_10g.options.name: .*spell the scenario out")

    def unset(d):
        d["test"]["scenarios"]["jump_2_to_10g"]["options"]["sensor_noise_v"] = 0.05

    _bad(unset, r"options.sensor_noise_v: the training distribution does not set 'sensor_noise_v'")

    def prior_beyond_training(d):  # v2: the prior holds only what a learner sees
        d["prior"]["parameters"]["tip_mass"] = [0.002, 0.020]

    _bad(
        prior_beyond_training,
        r"prior.parameters.tip_mass\[0\]: \[0.002, 0.02\] is not an "
        r"interval inside the training support",
    )

    def undeclared(d):
        del d["test"]["scenarios"]["jump_2_to_10g"]["held_out"]

    _bad(
        undeclared,
        r"jump_2_to_10g.held_out: None is not one of \['interpolation', 'extrapolation'\]",
    )

    def wrong_kind(d):  # 10 g lies in the gap 8-12 g: interpolation, not extrapolation
        d["test"]["scenarios"]["jump_2_to_10g"]["held_out"] = "extrapolation"

    _bad(
        wrong_kind,
        r"jump_2_to_10g.held_out: 'extrapolation', but every held-out value lies "
        r"inside the training range",
    )

    def wrong_kind2(d):
        d["test"]["scenarios"]["jump_2_to_10g_3mNs"]["held_out"] = "interpolation"

    _bad(
        wrong_kind2,
        r"jump_2_to_10g_3mNs.held_out: 'interpolation', but .*amplitude = 0.003 "
        r".* lies beyond the training range",
    )

    def no_extrapolation(d):
        del d["test"]["scenarios"]["jump_2_to_10g_3mNs"]

    _bad(no_extrapolation, r"test.scenarios: no scenario has held_out: extrapolation")


def test_load_task_by_name_or_path(tmp_path):
    with pytest.raises(
        TaskError, match=r"'inverted_l_payloa' is not one of .*did you mean 'inverted_l_payload'"
    ):
        load_task("inverted_l_payloa")
    with pytest.raises(TaskError, match="is not one of"):
        load_task("../suites/quick")  # a name never climbs out of the bundled folder
    data = _data()
    path = tmp_path / "inverted_l_payload.yaml"
    path.write_text(yaml.safe_dump(data))
    assert load_task(path).name == "inverted_l_payload"
    path2 = tmp_path / "other.yaml"
    path2.write_text(yaml.safe_dump(data))
    with pytest.raises(
        TaskError, match=r"tasks.other.name: 'inverted_l_payload' is not the file name"
    ):
        load_task(path2)
