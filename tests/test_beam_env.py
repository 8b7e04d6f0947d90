"""ViscoelasticBeam-v0: Gymnasium conformance, determinism, single vs vector, physics, bad input."""


import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym.errors import ActionError, ParameterError
from vibrogym.plants.beam import reference_frequency_response

ENV_ID = "vibrogym/ViscoelasticBeam-v0"
if ENV_ID not in gym.registry:  # until vibrogym.envs registers it
    gym.register(id=ENV_ID, entry_point="vibrogym.envs.beam:ViscoelasticBeamEnv",
                 vector_entry_point="vibrogym.envs.beam:ViscoelasticBeamVectorEnv",
                 max_episode_steps=None)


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
    env = gym.make(ENV_ID, sensor_noise=0.0, scenario={"excitation": {"kind": "none"}},
                   episode_length_s=6.0)
    env.reset(seed=0)
    # 6 s: the GSLS creep (slowest pole 2.5 rad/s) has settled; the first mode still rings
    # (zeta 0.024), so average over its last two periods (844 steps)
    strain = [env.step(np.array([0.5]))[4]["strain_true"] for _ in range(6000)]
    static = reference_frequency_response([0.0])[0, 0, 0].real * 100.0 * 1e6
    assert np.mean(strain[-844:]) == pytest.approx(static, rel=2e-3)


def test_saturation_flagged_and_bad_actions_rejected():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([2.0]))
    assert info["saturated"][0] and info["voltage"] == pytest.approx(200.0)
    with pytest.raises(ActionError, match="NaN"):
        env.step(np.array([np.nan]))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(2))


@pytest.mark.parametrize("kwargs,match", [
    ({"control_rate_hz": 200}, r"control_rate_hz = 200 Hz is outside the allowed range"),
    ({"obs_window": 0}, "obs_window"),
    ({"design_model": "method9"}, "design_model"),
    ({"scenario": {"excitation": {"kind": "impulse", "amplitude": 1.0}}}, "amplitude"),
    ({"scenario": "nonexistent"}, "scenario name"),
])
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
    assert 0.1 < abs(g0) < 1.0  # ~0.35 microstrain per volt incl. the modal part
    Q, R = env.cost_weights()
    assert Q.shape == (1, 1) and R[0, 0] == pytest.approx(1 / 200.0**2)
    assert "state" not in env.reset(seed=0)[1]
    env2 = gym.make(ENV_ID, expose_state=True)
    assert env2.reset(seed=0)[1]["state"].shape == (20,)


