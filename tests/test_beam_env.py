"""ViscoelasticBeam-v1: Gymnasium conformance, determinism, single vs vector, physics, bad input."""

import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym.errors import ActionError, ParameterError
from vibrogym.plants.beam import reference_frequency_response

ENV_ID = "vibrogym/ViscoelasticBeam-v1"
#: The short, demanding configuration of tests/test_env_contract.py for this env: (kwargs of
#: an episode with random excitation crossing an autoreset, action amplitude, steps).
CONTRACT_CASE = (
    {
        "episode_length_s": 0.2,
        "obs_window": 3,
        "scenario": {
            "excitation": [
                {"kind": "random", "std": 0.05},
                {"kind": "impulse", "time": 0.01, "amplitude": 0.005},
            ]
        },
    },
    1.2,
    500,
)
VOLTS = 100.0  # amplifier limit of the default beam (vibrogym.plants.beam.params)
if ENV_ID not in gym.registry:  # until vibrogym.envs registers it
    gym.register(
        id=ENV_ID,
        entry_point="vibrogym.envs.beam:ViscoelasticBeamEnv",
        vector_entry_point="vibrogym.envs.beam:ViscoelasticBeamVectorEnv",
        max_episode_steps=None,
    )


def test_free_decay_follows_first_mode():
    """Released from a 10 mm tip deflection, no noise, no control: the tip oscillates at
    the first resonance of the exact model (period from zero crossings, 1 %)."""
    env = gym.make(ENV_ID, sensor_noise=0.0, scenario="initial_deflection")
    _, info0 = env.reset(seed=0)
    assert info0["deflection_tip"] == pytest.approx(0.01, rel=1e-9)
    tip = np.array([env.step(np.zeros(1))[4]["deflection_tip"] for _ in range(3000)])
    t = env.unwrapped.dt * np.arange(1, 3001)
    late = t > 1.0  # after the higher modes have decayed
    s = np.sign(tip[late])
    crossings = t[late][1:][s[1:] != s[:-1]]
    w_meas = np.pi / np.mean(np.diff(crossings))
    w = np.geomspace(10, 20, 2001)
    w1 = w[np.argmax(np.abs(reference_frequency_response(w)[:, 2, 1]))]
    assert w_meas == pytest.approx(w1, rel=0.01)
    assert np.abs(tip[-300:]).max() < 0.01 * np.exp(-0.02 * w1 * 2.5)  # decays (zeta > 0.02)


def test_static_voltage_gives_reference_static_strain():
    env = gym.make(
        ENV_ID, sensor_noise=0.0, scenario={"excitation": {"kind": "none"}}, episode_length_s=6.0
    )
    env.reset(seed=0)
    # 6 s: the GSLS creep (slowest pole 2.5 rad/s) has settled; the first mode still rings
    # (zeta 0.024), so average over its last two periods
    strain = [env.step(np.array([0.5]))[4]["strain_true"] for _ in range(6000)]
    w1 = env.unwrapped.core.evaluation_hints().mode_freqs_hz[0] * 2 * np.pi
    n = int(round(2 * 2 * np.pi / w1 / env.unwrapped.dt))
    static = reference_frequency_response([0.0])[0, 0, 0].real * 0.5 * VOLTS * 1e6
    assert np.mean(strain[-n:]) == pytest.approx(static, rel=2e-3)


def test_saturation_flagged_and_bad_actions_rejected():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([2.0]))
    assert info["saturated"][0] and info["voltage"] == pytest.approx(VOLTS)
    with pytest.raises(ActionError, match="NaN"):
        env.step(np.array([np.nan]))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(2))


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"control_rate_hz": 200}, r"control_rate_hz = 200 Hz is outside the allowed range"),
        ({"obs_window": 0}, "obs_window"),
        ({"design_model": "method9"}, "design_model"),
        ({"scenario": {"excitation": {"kind": "impulse", "amplitude": 1.0}}}, "amplitude"),
        ({"scenario": "nonexistent"}, "scenario name"),
        ({"cost_output": "energy"}, "cost_output"),
        ({"deflection_ref": 0.0}, "deflection_ref"),
    ],
)
def test_invalid_parameters_raise_named_errors(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        gym.make(ENV_ID, **kwargs)


def test_design_models_published_not_the_simulation():
    env = gym.make(ENV_ID).unwrapped
    for name in ("method1", "method2", "subspace"):
        m = env.design_model(model=name)
        assert m.n_states == 6 and m.n_outputs == 1
    assert env.design_model(all_outputs=True).n_outputs == 3
    # strain in microstrain, like the observation
    g0 = env.design_model().D[0, 0]
    assert g0 == pytest.approx(env.design_model(model="method1").D[0, 0])
    assert 0.1 < abs(g0) < 1.0  # ~0.6 microstrain per volt of local patch strain
    Q, R = env.cost_weights()
    assert Q[0, 0] == pytest.approx(1 / 0.01**2) and R[0, 0] == pytest.approx(1 / VOLTS**2)
    # the performance output lives on the design model's states: the tip deflection row
    z = env.performance_model(model="subspace")
    full = env.design_model(model="subspace", all_outputs=True)
    assert z.n_outputs == 1 and z.output_names == ("deflection_tip",)
    np.testing.assert_array_equal(z.A, full.A)
    np.testing.assert_array_equal(z.C, full.C[2:])
    strain_env = gym.make(ENV_ID, cost_output="strain").unwrapped
    assert strain_env.performance_model().output_names == ("strain",)
    assert strain_env.cost_weights()[0][0, 0] == pytest.approx(1.0)
    assert "state" not in env.reset(seed=0)[1]
    env2 = gym.make(ENV_ID, expose_state=True)
    assert env2.reset(seed=0)[1]["state"].shape == (20,)


@pytest.mark.parametrize("cost_output", ["tip", "strain"])
def test_reward_is_the_cost_of_the_performance_output(cost_output):
    """The reward, recomputed from ``info`` with the documented weights: tip deflection over
    10 mm (default) or strain over 1 microstrain (the thesis's eq. 5.23), voltage over 100 V."""
    env = gym.make(ENV_ID, cost_output=cost_output)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    dt = env.unwrapped.dt
    for _ in range(200):
        _, r, _, _, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        z = info["deflection_tip"] / 0.01 if cost_output == "tip" else info["strain_true"]
        assert r == pytest.approx(-dt * (z**2 + (info["voltage"] / VOLTS) ** 2), rel=1e-5)


def test_default_lqg_damps_the_tip_and_the_reward_says_so():
    """Issue 19 acceptance: after the default impulse the default LQG (Method 1, tip cost,
    Kalman filter on the strain) lowers the tip-deflection RMS by at least 3 dB against the
    open loop (measured 7.1 dB: 1.99 -> 0.88 mm) without saturating (peak 33 V of 100 V),
    and its return is correspondingly better (measured -0.053 vs -0.197). Before the issue
    (strain cost, 0.5 mm patches) the tip RMS dropped by 0.08 dB."""
    from vibrogym import baselines
    from vibrogym.rollout import rollout

    env = gym.make(ENV_ID)
    ep0 = rollout(env, baselines.make("open_loop", env), seed=0)
    ep1 = rollout(env, baselines.make("lqg", env), seed=0)
    rms = [np.sqrt(np.mean(np.square(ep.infos["deflection_tip"]))) for ep in (ep0, ep1)]
    assert 20 * np.log10(rms[0] / rms[1]) > 3.0
    assert np.abs(ep1.infos["voltage"]).max() < 0.9 * VOLTS
    assert ep1.episode_return > 2.0 * ep0.episode_return  # returns are negative
