"""AMB baselines (vibrogym.baselines.amb): designed from the published linearization, checked
on it with python-control and on the nonlinear env with the internal controller off."""

import control
import gymnasium as gym
import numpy as np
import pytest

import vibrogym
from vibrogym import baselines
from vibrogym.plants.amb import AMBParams, linear_model, plane_linear_model
from vibrogym.plants.amb.magnet import pair_force

ENV_ID = "vibrogym/AMBSpindle-v1"
DT = 1 / 2500
CLEARANCE = AMBParams().touchdown_clearance


def _loop_radius(K, speed_rpm):
    """Largest |z| of the sampled loop of the full 16-state linearization with K (y -> u)."""
    d = linear_model(speed_rpm).discretize(DT)
    return np.abs(control.feedback(control.ss(d.Ad, d.Bd, d.C, d.D, DT), K, sign=+1).poles()).max()


@pytest.fixture(scope="module")
def env():
    return gym.make(ENV_ID, internal_controller=False, episode_length_s=0.4)


@pytest.fixture(scope="module")
def hinf(env):
    return baselines.make("hinf", env)


def test_hinf_design_weights_and_linear_closed_loop(hinf):
    """Per plane: gamma near 1 (paper: 3.1-3.4 with its weights), robust-stability part
    ||W_u K S|| < 1 (measured 0.92 / 0.95); the weight covers the additive error, checked at
    the bending frequency from the state-space matrices by hand; the discrete loop with the
    full linearization (bending mode, amplifiers, gyroscopics) is stable at 0 and 6000 rpm."""
    design = hinf.design
    for plane in ("x", "y"):
        assert 1.0 < design["designs"][plane].gamma < 1.5
        assert design["rs_norm"][plane] < 1.0
        full = plane_linear_model(plane)
        wb = 2 * np.pi * AMBParams().bending_frequency_hz
        G = full.C @ np.linalg.solve(1j * wb * np.eye(full.n_states) - full.A, full.B)
        rig = design["designs"][plane].plant
        Gr = (
            np.asarray(rig.C)
            @ np.linalg.solve(1j * wb * np.eye(4) - np.asarray(rig.A), np.asarray(rig.B))
            / 1e6
        )
        err = np.linalg.svd(G * np.exp(-0.5j * wb * DT) - Gr, compute_uv=False)[0] * 1e6
        assert abs(design["weights"][plane](1j * wb)) >= 1.05 * err
    for speed in (0.0, 6000.0):
        assert _loop_radius(design["K"], speed) < 0.999


def test_hinf_levitates_a_whole_unbalance_episode(hinf):
    env = gym.make(ENV_ID, internal_controller=False, scenario="unbalance")  # 1 s at 6000 rpm
    open_ep = vibrogym.rollout(env, baselines.make("open_loop", env), seed=0)
    assert open_ep.terminated  # the real problem: unstable without control (~30 ms)
    ep = vibrogym.rollout(env, hinf, seed=0)
    assert not ep.terminated and ep.lengths == 2500
    gaps = ep.infos["gap_true"]
    assert np.abs(gaps).max() < 0.1 * CLEARANCE  # measured 8.1 um of 200 um
    assert np.abs(ep.infos["current_command"]).max() < 0.5  # measured 0.03 A


def test_pid_notch_is_needed_and_internal_controller_is_cancelled(env):
    """The decentralized PID without the notch destabilises the bending mode (measured
    |z| = 1.0066); with it the loop is stable at 0 and 6000 rpm. With the internal PD on,
    the baseline cancels it: the same trajectory as with it off (to float32 rounding)."""
    pid = baselines.make("pid", env)
    assert _loop_radius(pid.as_statespace(), 0.0) < 0.999
    assert _loop_radius(pid.as_statespace(), 6000.0) < 0.999
    assert _loop_radius(baselines.make("pid", env, notch_hz=None).as_statespace(), 0.0) > 1.0
    opts = {"name": "offset"}
    off = vibrogym.rollout(env, pid, seed=3, options=opts)
    env_on = gym.make(ENV_ID, episode_length_s=0.4)  # internal_controller=True (default)
    on = vibrogym.rollout(env_on, baselines.make("pid", env_on), seed=3, options=opts)
    assert not off.terminated and off.lengths == 1000
    np.testing.assert_allclose(on.infos["gap_true"], off.infos["gap_true"], atol=1e-10)
    assert on.controller_info["cancel_clipped_steps"] == 0


def _hammer(env, method, options, **kw):
    ctrl = baselines.make(f"hammerstein_{method}", env, **kw)
    return vibrogym.rollout(env, ctrl, seed=0, options=options), ctrl


def test_hammerstein_variants_levitate_and_need_the_gap_term(env):
    """Both forms levitate from a 20 um start offset with sensor noise and remove the offset
    by integral action. Discrete-time difference: the integrating form's first-order
    increment rectifies the sensor noise into a force bias, held by a mean gap offset
    (measured -0.29 um vertical vs -0.04 um for the inverse); without noise both agree
    (measured final means 1.34e-3 um each). The one-input integrating form leaves the
    negative stiffness k_x uncompensated and touches down."""
    start = {"start_offset": [20e-6] * 4}
    means = {}
    for method in ("inverse", "integrating"):
        ep, _ = _hammer(env, method, start)
        assert not ep.terminated and ep.lengths == 1000
        assert np.abs(ep.infos["gap_true"]).max() < 25e-6
        means[method] = np.abs(ep.infos["gap_true"][-300:, 2:].mean(axis=0)).max()
    assert means["integrating"] > 3 * means["inverse"]
    quiet = {**start, "sensor_noise_m": 0.0}
    y_inv = _hammer(env, "inverse", quiet)[0].infos["gap_true"]
    y_int = _hammer(env, "integrating", quiet)[0].infos["gap_true"]
    assert np.abs(y_inv - y_int).max() < 0.02 * 20e-6
    assert np.abs(y_int[-100:]).max() < 0.02e-6
    one, _ = _hammer(env, "integrating", start, two_input=False)
    assert one.terminated


def test_hammerstein_saturation_inverse_winds_up_integrating_does_not(env):
    """A 3.8 N horizontal force step drives the currents to the 0.5 A limit; both recover.
    The standard method's force integrator runs past the force the saturated magnets can
    give (windup); the integrating form's state is the clipped current itself."""
    step = {"force_steps": [{"time": 0.05, "force": [3.8, 3.8, 0.0, 0.0]}]}
    excess = {}
    for method in ("inverse", "integrating"):
        ctrl = baselines.make(f"hammerstein_{method}", env)
        obs, _ = env.reset(seed=0, options=step)
        ctrl.reset(0)
        p = AMBParams()
        worst, done, peak_i = -np.inf, False, 0.0
        while not done:
            obs, _, term, trunc, info = env.step(ctrl.act(obs))
            done = term or trunc
            x_b = ctrl.M @ np.asarray(obs, dtype=float)
            f_lo, f_hi = (
                pair_force(i, x_b[:2], p.force_constant, p.bias_current, p.air_gap)
                for i in (-p.current_limit, p.current_limit)
            )
            zb = ctrl.episode_info()["u_bar"][:2]
            worst = max(worst, float(np.max(np.maximum(zb - f_hi, f_lo - zb))))
            peak_i = max(peak_i, float(np.abs(info["coil_current"]).max()))
        assert not term
        assert peak_i > 0.49  # the amplifier limit was reached
        excess[method] = worst
    assert excess["inverse"] > 0.1  # N beyond the saturated force
    assert ctrl.episode_info()["saturated_steps"] > 0  # integrating: clipped, reported
