"""Benchmark tasks: bundled files, held-out test splits, validation messages, sampling."""

import gymnasium as gym
import numpy as np
import pytest
import yaml

from vibrogym.evaluation.suites import expand
from vibrogym.tasks import (TaskError, available_tasks, episode_generators, load_task,
                            make_training_env, task_from_dict)
from vibrogym.tasks.spec import TASKS_DIR

TASKS = available_tasks()


def test_bundled_tasks_cover_the_protocol():
    assert {"inverted_l_impulse", "inverted_l_payload", "beam_impulse", "amb_unbalance"} <= set(TASKS)
    envs = {load_task(n).env_id for n in TASKS}
    assert envs == {"vibrogym/InvertedL-v1", "vibrogym/ViscoelasticBeam-v1",
                    "vibrogym/AMBSpindle-v1"}
    pay = load_task("inverted_l_payload")
    assert pay.prior.parameters["tip_mass"] == (0.002, 0.020)
    assert "payload_changes" in pay.training.events and pay.budgets == (100000, 1000000)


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
            task.sample_training_scenario(rng) for _ in range(2)]:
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
    _bad(lambda d: d.update(primry_score="x"),
         r"tasks.inverted_l_payload: unknown key 'primry_score' \(did you mean 'primary_score'")
    _bad(lambda d: d.pop("prior"), r"missing required key 'prior'")
    _bad(lambda d: d.update(primary_score="speed"), r"primary_score: 'speed' is not one of")
    _bad(lambda d: d.update(version=0), r"version: 0 is not a positive integer")
    _bad(lambda d: d.update(budgets=["lots"]), r"budgets\[0\]: 'lots' is not a number")
    _bad(lambda d: d["training"]["parameters"].update(tip_mass=[0.02, 0.002]),
         r"training.parameters.tip_mass\[0\]: \[0.02, 0.002\] is not an interval with low <= high")
    _bad(lambda d: d["training"]["events"]["excitation"].update(time=[0.0, 99.0]),
         r"training.events.excitation.time: .* within the episode \[0, 10.24\] s")
    _bad(lambda d: d["training"]["events"]["payload_changes"].update(count=[3, 1]),
         r"payload_changes.count: \[3, 1\] is not \[min, max\] integers")
    _bad(lambda d: d.update(normalise_by="lqg"), r"normalise_by: 'lqg' is not one of the task's bounds")
    _bad(lambda d: d["env"]["kwargs"].update(episode_length_s=3.0), r"env.kwargs.episode_length_s")
    _bad(lambda d: d["validation"].update(seeds=[1000]), r"validation.seeds: \[1000\] are also test seeds")


def test_test_scenarios_must_be_held_out_explicit_and_inside_the_prior():
    def inside(d):  # 8 g is a training value: nothing held out any more
        d["test"]["scenarios"]["jump_2_to_10g"]["options"]["payload_changes"][0]["tip_mass"] = 0.008
    _bad(inside, r"test.scenarios.jump_2_to_10g.options: .* lies inside the training distribution")

    def named(d):
        d["test"]["scenarios"]["jump_2_to_10g"]["options"]["name"] = "payload_change_10g"
    _bad(named, r"test.scenarios.jump_2_to_10g.options.name: .*spell the scenario out")

    def unset(d):
        d["test"]["scenarios"]["jump_2_to_10g"]["options"]["sensor_noise_v"] = 0.05
    _bad(unset, r"options.sensor_noise_v: the training distribution does not set 'sensor_noise_v'")

    def beyond_prior(d):
        d["prior"]["parameters"]["tip_mass"] = [0.002, 0.009]
    _bad(beyond_prior, r"jump_2_to_10g.options.tip_mass: 0.01 is not within the declared prior")


def test_load_task_by_name_or_path(tmp_path):
    with pytest.raises(TaskError, match=r"'inverted_l_payloa' is not one of .*did you mean 'inverted_l_payload'"):
        load_task("inverted_l_payloa")
    with pytest.raises(TaskError, match="is not one of"):
        load_task("../suites/quick")  # a name never climbs out of the bundled folder
    data = _data()
    path = tmp_path / "inverted_l_payload.yaml"
    path.write_text(yaml.safe_dump(data))
    assert load_task(path).name == "inverted_l_payload"
    path2 = tmp_path / "other.yaml"
    path2.write_text(yaml.safe_dump(data))
    with pytest.raises(TaskError, match=r"tasks.other.name: 'inverted_l_payload' is not the file name"):
        load_task(path2)
