"""The native vector envs draw each copy's episodes from a task's training distribution."""

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from vibrogym.errors import ParameterError
from vibrogym.tasks import available_tasks, load_task, make_training_env, make_training_vec_env


def _inside(task, scenario) -> bool:
    """True when the task's own check finds no held-out value in ``scenario``."""
    return not [v for v in task.training.violations(scenario) if v.on_value]


def test_copies_draw_their_own_reproducible_scenarios_like_the_single_env():
    task = load_task("inverted_l_payload")
    a, b = make_training_vec_env(task, 4), make_training_vec_env(task, 4)
    obs_a, _ = a.reset(seed=3)
    obs_b, _ = b.reset(seed=3)
    assert a.unwrapped.scenarios == b.unwrapped.scenarios  # reproducible from the seed
    np.testing.assert_array_equal(obs_a, obs_b)
    masses = [s["tip_mass"] for s in a.unwrapped.scenarios]
    assert len(set(masses)) == 4  # not in lockstep
    for i in range(4):  # copy i == the single env (SampledScenarios) seeded 3 + i
        single = make_training_env(task)
        obs, info = single.reset(seed=3 + i)
        assert info["scenario"] == a.unwrapped.scenarios[i]
        np.testing.assert_array_equal(obs, obs_a[i])
    c = make_training_vec_env(task, 4)
    c.reset(seed=4)
    assert c.unwrapped.scenarios[0] == a.unwrapped.scenarios[1]  # copy i seeded s + i
    # options of an explicit reset override drawn keys
    a.reset(seed=3, options={"tip_mass": 0.005})
    assert [s["tip_mass"] for s in a.unwrapped.scenarios] == [0.005] * 4
    assert a.unwrapped.scenarios[1]["excitation"] == b.unwrapped.scenarios[1]["excitation"]


def test_autoreset_draws_a_new_scenario_per_copy_as_the_single_env_does():
    task = load_task("amb_unbalance")  # 0.5 s episodes = 1250 steps
    venv = make_training_vec_env(task, 3, autoreset_mode=AutoresetMode.SAME_STEP)
    venv.reset(seed=11)
    first = list(venv.unwrapped.scenarios)
    done = np.zeros(3, dtype=bool)
    zero = np.zeros((3, 4), dtype=np.float32)
    for _ in range(1250):  # the rig's PD levitates every copy; episodes end by truncation
        _, _, term, trunc, _ = venv.step(zero)
        done |= term | trunc
        if done.all():
            break
    assert done.all()
    second = venv.unwrapped.scenarios
    for i in range(3):
        assert second[i] != first[i]
        single = make_training_env(task)
        single.reset(seed=11 + i)
        _, info = single.reset()  # the single env's next episode
        assert info["scenario"] == second[i]


@pytest.mark.parametrize("name", available_tasks())
def test_training_vec_env_never_produces_a_test_scenario(name):
    task = load_task(name)
    venv = make_training_vec_env(task, 8)
    tests = [sc.options for sc in task.test.scenarios]
    assert not any(_inside(task, t) for t in tests)  # the check can tell them apart
    for seed in range(0, 200, 8):  # 200 draws: 25 resets of 8 copies
        venv.reset(seed=seed)
        for sc in venv.unwrapped.scenarios:
            assert _inside(task, sc), (name, sc)
            assert sc not in tests


def test_a_sampler_without_sample_is_refused():
    import gymnasium as gym

    with pytest.raises(ParameterError, match="scenario_sampler"):
        gym.make_vec(
            "vibrogym/InvertedL-v1",
            num_envs=2,
            vectorization_mode="vector_entry_point",
            scenario_sampler={"tip_mass": 0.01},
        )
