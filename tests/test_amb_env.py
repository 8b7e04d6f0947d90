"""AMBSpindle-v1: Gymnasium conformance, determinism, single vs vector, levitation, touchdown."""

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from vibrogym.envs.amb import AMBSpindleEnv, AMBSpindleVectorEnv
from vibrogym.errors import ActionError, ParameterError

#: The short, demanding configuration of tests/test_env_contract.py for this env: (kwargs of
#: an episode with random excitation crossing an autoreset, action amplitude, steps).
CONTRACT_CASE = (
    {
        "episode_length_s": 0.04,
        "force_noise_n": 0.05,
        "scenario": {
            "name": "unbalance",
            "force_steps": [{"time": 0.01, "force": [0.5, 0, -1.0, 0]}],
        },
    },
    0.3,
    230,
)


@pytest.mark.parametrize("scenario", ["unbalance", "force_step", "offset"])
def test_internal_controller_levitates_a_whole_episode(scenario):
    env = AMBSpindleEnv(scenario=scenario)
    env.reset(seed=0)
    steps, peak = 0, 0.0
    while True:
        _, r, term, trunc, info = env.step(np.zeros(4))
        steps += 1
        if steps > 20:
            peak = max(peak, np.abs(info["gap_true"]).max())
        assert not term
        if trunc:
            break
    assert steps == 2500  # 1 s at 2.5 kHz
    assert peak < 0.5 * 0.2e-3  # well inside the touchdown clearance
    assert info["termination_reason"] == ""
    if scenario == "force_step":
        # no integral action: a static force leaves an offset, about F / (k_i k_p - k_x)
        # = 1 N / 2.4e4 N/m = 41 um at the bearings (vertical k_x includes the weight current)
        assert np.mean(info["gap_true"][2:]) == pytest.approx(-41e-6, rel=0.15)


def test_touchdown_terminates_with_reason_and_penalty():
    env = AMBSpindleEnv(internal_controller=False)
    env.reset(seed=0)
    for k in range(200):
        _, r, term, trunc, info = env.step(np.zeros(4))
        if term:
            break
    assert term and not trunc
    assert info["touchdown"] and info["termination_reason"] == "touchdown"
    assert r < -100.0  # the touchdown penalty (100) plus the step cost
    assert k * env.dt < 0.05  # without control the rotor falls within tens of ms
    still = {"start_offset_std": 0.0, "start_offset": [0, 0, 1e-6, 1e-6]}
    venv = AMBSpindleVectorEnv(
        2, internal_controller=False, scenario=still, autoreset_mode=AutoresetMode.SAME_STEP
    )
    venv.reset(seed=0)
    for _ in range(200):
        _, _, term, _, info = venv.step(np.zeros((2, 4)))
        if term.any():
            break
    assert term.all() and info["_final_info"].all()
    assert list(info["final_info"]["termination_reason"]) == ["touchdown", "touchdown"]


def test_saturation_flagged_and_bad_actions_rejected():
    env = AMBSpindleEnv()
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.0, 0.0, 2.0, 0.0]))
    np.testing.assert_array_equal(info["saturated"], [False, False, True, False])
    assert info["current_saturated"][2]  # 0.5 A + 0.17 A weight current > 0.5 A limit
    with pytest.raises(ActionError, match="NaN"):
        env.step(np.array([np.nan, 0.0, 0.0, 0.0]))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(3))


@pytest.mark.parametrize(
    "kwargs,exc,match",
    [
        ({"control_rate_hz": -1}, ParameterError, "control_rate_hz"),
        ({"bogus": 1}, TypeError, "bogus"),
        ({"plant": {"air_gap": 1.0}}, ParameterError, "air_gap"),
        ({"plant": {"nonsense": 1.0}}, TypeError, "nonsense"),
        ({"scenario": {"speed_rpm": 20000}}, ParameterError, "scenario.speed_rpm"),
        ({"scenario": {"start_offset": [1e-3, 0, 0, 0]}}, ParameterError, r"start_offset\[0\]"),
        (
            {"scenario": {"force_steps": [{"time": 0.1, "force": [9.0, 0, 0, 0]}]}},
            ParameterError,
            r"force_steps\[0\].force\[0\]",
        ),
        ({"scenario": {"name": "spin"}}, ParameterError, "scenario name"),
    ],
)
def test_bad_configuration_names_the_culprit(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        AMBSpindleEnv(**kwargs)


def test_design_interface_and_render():
    env = AMBSpindleEnv(render_mode="rgb_array")
    env.reset(seed=0)
    model = env.design_model()
    assert model.n_inputs == 4 and model.n_outputs == 4
    assert np.max(model.poles().real) > 100.0  # open-loop unstable
    Q, R = env.cost_weights()
    assert Q.shape == (4, 4) and R.shape == (4, 4)
    np.testing.assert_allclose(env.action_scale, 0.5)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


def test_noise_free_copies_draw_no_normals():
    """Without sensor and process noise a copy consumes no normals (noise width 0) and
    measures the true gaps exactly; a noisy copy draws all 8 per step and does not."""
    for noise, width in ((0.0, 0), (0.2e-6, 8)):
        env = AMBSpindleVectorEnv(
            2, scenario="levitate", sensor_noise_m=noise, episode_length_s=0.01
        )
        env.reset(seed=[0, 7])
        assert env._noise._width.tolist() == [width, width]
        for _ in range(10):
            obs, _, _, _, info = env.step(np.full((2, 4), 0.1, dtype=np.float32))
        exact = np.array_equal(obs * env.observation_scale, info["gap_true"].astype(np.float32))
        assert exact == (noise == 0.0)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_copies_equal_single_envs_across_touchdown_autoresets(mode):
    """Copy i of a vector env seeded s equals a single env seeded s + i reset the same way,
    over episodes that end at different times (random +-1.3 actions: touchdowns) and longer
    than one 256-step noise block, so the per-copy noise streams run on across resets."""
    n, steps, seed = 3, 420, 10
    kw = {"scenario": "levitate", "episode_length_s": 0.06}
    acts = np.random.default_rng(0).uniform(-1.3, 1.3, (steps, n, 4)).astype(np.float32)
    venv = AMBSpindleVectorEnv(n, autoreset_mode=mode, **kw)
    vobs = [venv.reset(seed=seed)[0]]
    vobs += [venv.step(a)[0] for a in acts]
    vobs = np.array(vobs)
    for i in range(n):
        env = AMBSpindleEnv(**kw)
        obs, _ = env.reset(seed=seed + i)
        sobs, done, resets = [obs], False, 0
        for a in acts[:, i]:
            if mode == AutoresetMode.NEXT_STEP and done:
                obs, _ = env.reset()
                done, resets = False, resets + 1
            else:
                obs, _, term, trunc, _ = env.step(a)
                done = term or trunc
                if mode == AutoresetMode.SAME_STEP and done:
                    obs, _ = env.reset()
                    done, resets = False, resets + 1
            sobs.append(obs)
        assert resets >= 3  # touchdowns and truncations at different times per copy
        np.testing.assert_array_equal(np.array(sobs), vobs[:, i])
