"""InvertedL-v1: Gymnasium conformance, determinism, single vs vector, physics, bad input."""

import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym.envs.inverted_l import InvertedLVectorEnv
from vibrogym.errors import ActionError, ParameterError

ENV_ID = "vibrogym/InvertedL-v1"
#: The short, demanding configuration of tests/test_env_contract.py for this env: (kwargs of
#: an episode with random excitation crossing an autoreset, action amplitude, steps).
CONTRACT_CASE = (
    {
        "episode_length_s": 0.5,
        "scenario": {
            "name": "payload_change_10g",
            "payload_changes": [{"time": 0.2, "tip_mass": 0.010}],
            "excitation": {"kind": "random", "std": 0.005},
        },
    },
    1.2,
    260,
)


def test_free_decay_matches_modal_damping():
    """Open loop, no noise: mode 1's energy decays as exp(-2 zeta w1 t) (ZOH exactness)."""
    env = gym.make(
        ENV_ID,
        expose_state=True,
        sensor_noise_v=0.0,
        scenario={"excitation": {"kind": "initial_deflection", "amplitude": 1e-3}},
    )
    env.reset(seed=0)
    core = env.unwrapped.core
    w1 = core.bank[0].data.omega[0]
    energy = []
    for _ in range(400):
        _, _, _, _, info = env.step(np.zeros(2))
        x = info["state"]
        energy.append(x[1] ** 2 + w1**2 * x[0] ** 2)
    t = env.unwrapped.dt * np.arange(1, 401)
    slope = np.polyfit(t, np.log(energy), 1)[0]
    zeta = -slope / (2 * w1)
    # oscillation of the energy of a damped mode biases a log-linear fit by ~zeta^2
    assert zeta == pytest.approx(0.01, rel=0.02)


def test_payload_change_keeps_physical_state_continuous():
    """At the change the nodal displacements and velocities are kept: the projection onto
    the new modes reproduces them up to the part outside the 6 retained modes."""
    env = gym.make(
        ENV_ID,
        expose_state=True,
        sensor_noise_v=0.0,
        scenario={
            "payload_changes": [{"time": 0.1, "tip_mass": 0.02}],
            "excitation": {"kind": "initial_deflection", "amplitude": 1e-3},
        },
    )
    env.reset(seed=0)
    core = env.unwrapped.core
    for _ in range(19):
        env.step(np.zeros(2))
    old = core.entry(0)
    x_mid = core.x[0] @ old.AdT  # the state at the change instant, still in the old modes
    _, _, _, _, info = env.step(np.zeros(2))
    assert info["tip_mass"] == pytest.approx(0.02)
    new = core.entry(0)
    for part in (0, 1):  # displacements, velocities
        nm = 2 * core.config.sim_modes  # modal states first, then the anti-aliasing filter states
        before = old.data.Phi @ x_mid[part:nm:2]
        after = new.data.Phi @ core.x[0, part:nm:2]
        assert np.linalg.norm(after - before) < 0.02 * np.linalg.norm(before)


def test_saturation_flagged_and_bad_actions_rejected():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([2.0, -0.5]))
    np.testing.assert_array_equal(info["saturated"], [True, False])
    np.testing.assert_allclose(info["voltage"], [220.0, -110.0])
    with pytest.raises(ActionError, match="NaN"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(3))


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"tip_mass": 0.5}, r"tip_mass = 0.5 kg is outside the allowed range \[0.002, 0.02\] kg"),
        ({"control_rate_hz": -1}, "control_rate_hz"),
        ({"scenario": {"tip_mass": 0.5}}, "scenario.tip_mass"),
        ({"scenario": {"excitation": {"kind": "hammer"}}}, "excitation"),
        ({"scenario": "nonexistent"}, "scenario name"),
    ],
)
def test_invalid_parameters_raise_named_errors(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        gym.make(ENV_ID, **kwargs)


def test_design_model_is_nominal_not_episode_truth():
    env = gym.make(ENV_ID, tip_mass=0.002)
    env.reset(seed=0, options={"tip_mass": 0.02})
    design = env.unwrapped.design_model()
    assert design.n_states == 8  # 2 design modes (vs 6 simulated) + 2 x 2 filter states
    assert env.unwrapped.design_model(antialias=False).n_states == 4
    f_design = env.unwrapped.design_model(antialias=False).natural_frequencies()[0] / (2 * np.pi)
    np.testing.assert_allclose(
        f_design, vibrogym.plants.inverted_l.natural_frequencies(0.1, 0.1, 0.002, 2)
    )


def test_empty_random_window_at_start_gives_no_force_beside_a_random_copy():
    # A random window [0, 0) is empty: that copy must get no force even when another copy of
    # the batch has a random force (before the fix it got the random force all episode).
    env = InvertedLVectorEnv(2)
    env.reset(seed=0, options={"name": "random"})
    for _ in range(5):  # copy 1 past its window's start edge: no event refreshes copy 0
        env.step(np.zeros((2, 2), dtype=np.float32))
    env.reset(
        options={
            "reset_mask": [True, False],
            "excitation": {"kind": "random", "start": 0.0, "stop": 0.0, "std": 0.5},
        }
    )
    forces = []
    for _ in range(20):
        *_, info = env.step(np.zeros((2, 2), dtype=np.float32))
        forces.append(info["excitation_force"])
    forces = np.array(forces)
    assert np.all(forces[:, 0] == 0.0)
    assert np.any(forces[:, 1] != 0.0)
