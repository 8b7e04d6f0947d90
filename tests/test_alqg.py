"""Tests of the explicit adaptive LQG (vibrogym.baselines.alqg)."""

import gymnasium as gym
import numpy as np

import vibrogym  # noqa: F401
from vibrogym.baselines.alqg import ALQGController, initial_arx
from vibrogym.baselines.registry import physical
from vibrogym.identification.rls import state_space_to_arx


def _env(scenario="impulse", **kw):
    return gym.make("vibrogym/InvertedL-v1", scenario=scenario, **kw)


def test_initial_estimate_is_the_exact_arx_of_the_2g_design_model():
    env = _env(episode_length_s=1.0)
    dm = env.unwrapped.design_model(tip_mass=0.002).discretize(env.unwrapped.dt)
    ctrl = physical(
        env, ALQGController.from_env(env)
    )  # order 4: 2 modes + 2 x 2 filter states = 8 states
    ref = state_space_to_arx(dm.Ad, dm.Bd, dm.C, 4)
    np.testing.assert_allclose(ctrl.initial.A, ref.A)
    # the least-squares route (used when n_states != order * p) finds the same model: the
    # unfiltered 4-state model with one extra unreachable state, at order 2
    d4 = env.unwrapped.design_model(tip_mass=0.002, antialias=False).discretize(env.unwrapped.dt)
    ref2 = state_space_to_arx(d4.Ad, d4.Bd, d4.C, 2)
    Z = np.zeros((4, 1))
    d5 = type(d4)(
        np.block([[d4.Ad, Z], [Z.T, 0.5]]),
        np.vstack([d4.Bd, [[0.0, 0.0]]]),
        np.vstack([d4.Ed, [[0.0]]]),
        np.hstack([d4.C, np.zeros((2, 1))]),
        d4.D,
        d4.F,
        d4.dt,
    )
    ls = initial_arx(d5, 2)
    np.testing.assert_allclose(ls.A, ref2.A, rtol=1e-4, atol=1e-6)  # RLS prior p0 = 1e6


def test_redesign_guard_keeps_last_good_controller_and_counts():
    env = _env(episode_length_s=1.0)
    inner = ALQGController.from_env(env, redesign_every=1)
    ctrl = physical(env, inner)  # the env's observations are scaled (issue 13)
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    for _ in range(5):
        obs, *_ = env.step(ctrl.act(obs))
    good = inner.observer
    # an unstabilizable estimate: unstable AR part, zero input matrices
    d = inner.rls.n_params
    theta = np.zeros((d, 2))
    theta[:2] = -2.5 * np.eye(2)  # A_1 = -2.5 I: y(t) = 2.5 y(t-1) + ..., pole at z = 2.5
    theta[4:] = 0.0
    inner.rls.theta = theta
    inner._adapted_since = True
    inner.rls.delta = 1e9  # freeze further adaptation
    obs, *_ = env.step(ctrl.act(obs))
    info = inner.episode_info()
    assert info["redesign_failures"] == 1
    assert inner.observer is good


def test_alqg_adapts_and_stays_bounded_on_the_10g_scenario():
    env = _env("payload_change_10g", episode_length_s=5.0)
    ctrl = physical(env, ALQGController.from_env(env, rho=2.0))
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    ys = []
    done = False
    while not done:
        obs, _, te, tr, info = env.step(ctrl.act(obs))
        ys.append(info["sensor_true"])
        done = te or tr
    ys = np.array(ys)
    ei = ctrl.episode_info()
    assert ei["redesigns"] >= 1 and ei["adaptation_steps"] > 0 and ei["frozen_steps"] > 0
    # the response to the 3.6 s impulse decays: last 0.4 s well below its peak
    after = np.abs(ys[720:])
    assert after[-80:].max() < 0.2 * after.max()
