"""Structural baselines via the registry: designed from the published model, stable on the
simulation model (closed-loop poles with python-control), better than the open loop."""

import control
import gymnasium as gym
import numpy as np
import pytest

import vibrogym
from vibrogym import baselines
from vibrogym.baselines.structural import sampled_plant
from vibrogym.errors import ParameterError
from vibrogym.plants import inverted_l as il

ENV_ID = "vibrogym/InvertedL-v1"


def _sim_plant(env):
    """The 6-mode simulation model as the env samples it (feedthrough one sample late)."""
    u = env.unwrapped
    sim = il.linear_model(il.InvertedLParams(), u.core.config.sim_modes, static_correction=True)
    return sampled_plant(sim.discretize(u.dt))


@pytest.mark.parametrize("name", ["lqg", "pole_placement"])
def test_linear_baselines_stabilise_the_six_mode_simulation(name):
    """Designed on the 2-mode model, checked on the 6-mode simulation model (spill-over)."""
    env = gym.make(ENV_ID)
    ctrl = baselines.make(name, env)
    loop = control.feedback(_sim_plant(env), ctrl.as_statespace(env.unwrapped.dt), sign=+1)
    # 0.98: the design weights (DESIGN_CONTROL_WEIGHT = 32 on R) keep the designs off the
    # amplifier limit; measured 0.9745 (LQG) and 0.9776 (pole placement)
    assert np.abs(loop.poles()).max() < 0.98


def test_lqg_gains_match_python_control_riccati():
    env = gym.make(ENV_ID)
    ctrl = baselines.make("lqg", env)
    u = env.unwrapped
    d = u.design_model(coordinates="model").discretize(u.dt).sampled()
    Q, R = u.design_weights()
    Qx = d.C.T @ Q @ d.C
    K, _, _ = control.dlqr(
        d.Ad, d.Bd, (Qx + Qx.T) / 2, R + d.D.T @ Q @ d.D, d.C.T @ Q @ d.D, method="scipy"
    )
    np.testing.assert_allclose(ctrl.K, K, rtol=1e-8)


def _returns(scenario, names):
    env = gym.make(ENV_ID)
    return {
        name: vibrogym.rollout(
            env, baselines.make(name, env), seed=1, options={"name": scenario}
        ).episode_return
        for name in names
    }


def test_baselines_beat_open_loop_at_the_design_payload():
    r = _returns("impulse", ("open_loop", "lqg", "pole_placement"))
    assert r["lqg"] > r["open_loop"] / 3  # at least a 3x lower cost
    assert r["pole_placement"] > r["open_loop"] / 3


def test_fixed_designs_after_the_payload_change():
    """Designed for 2 g, run with 10 g: the LQG (fictitious-noise robust tuning) still helps.
    Before the anti-aliasing filter and the design weights the pole-placement design was
    unstable there (-26 vs -6.4 open loop); with them (poles at 5 % damping, the filter in
    the design model) it stays stable and helps (measured -2.42), but less than the LQG
    (-2.02)."""
    r = _returns("payload_change_10g", ("open_loop", "lqg", "pole_placement"))
    assert r["lqg"] > r["open_loop"] / 3
    assert r["open_loop"] < r["pole_placement"] < r["lqg"]


def test_windowed_observation_uses_newest_sample():
    env = gym.make(ENV_ID, obs_window=4)
    ep = vibrogym.rollout(env, baselines.make("lqg", env), seed=0, max_steps=50)
    assert ep.actions.shape == (50, 2)


def test_registry_errors():
    env = gym.make(ENV_ID)
    with pytest.raises(ParameterError, match="did you mean 'lqg'"):
        baselines.make("lqq", env)
    with pytest.raises(TypeError):
        baselines.make("lqg", env, bogus_option=1)
    with pytest.raises(TypeError, match="env instance"):
        baselines.make("lqg", ENV_ID)
    assert {"open_loop", "lqg", "pole_placement"} <= set(baselines.available(env))
