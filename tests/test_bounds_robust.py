"""Bounds (clairvoyant LQG, full-state LQR) and the equal-prior ``lqg_robust`` (issue 13).

Reference numbers measured on this code (seed 0, returns; the issue's own measurements in
brackets): inverted-L impulse lqg -0.757, clairvoyant -0.721 (0.95x [0.95x]), LQR -0.719;
payload_change_10g lqg -1.004, clairvoyant -0.755 (0.75x [0.75x on a constant 10 g]);
beam impulse lqg -6.56, clairvoyant -0.71, LQR -0.013.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import vibrogym
from vibrogym.baselines import describe, is_bound, make
from vibrogym.baselines.robust import closed_loop, impulse_cost, spectral_radius
from vibrogym.baselines.structural import sampled_plant
from vibrogym.plants.inverted_l import TIP_MASS_RANGE_KG

IL, BEAM = "vibrogym/InvertedL-v1", "vibrogym/ViscoelasticBeam-v1"


def _return(env_id, name, scenario, seed=0):
    env = gym.make(env_id, scenario=scenario)
    return vibrogym.rollout(env, make(name, env), seed=seed).episode_return


def test_bounds_are_registered_as_bounds():
    specs = describe()
    for name in ("bound_clairvoyant_lqg", "bound_lqr"):
        assert specs[name].kind == "bound" and specs[name].is_bound and is_bound(name)
    for name in ("lqg", "lqg_robust", "open_loop"):
        assert specs[name].kind == "controller" and not is_bound(name)
    assert not is_bound("no_such_baseline")


@pytest.mark.parametrize(
    "env_id,scenario", [(IL, "impulse"), (IL, "payload_change_10g"), (BEAM, "impulse")]
)
@pytest.mark.parametrize("bound", ["bound_clairvoyant_lqg", "bound_lqr"])
def test_each_bound_beats_or_ties_the_nominal_lqg(env_id, scenario, bound):
    nominal = _return(env_id, "lqg", scenario)
    assert _return(env_id, bound, scenario) >= nominal - 1e-9 * abs(nominal)


def test_clairvoyant_lqg_switches_at_the_payload_change():
    env = gym.make(IL, scenario="payload_change_10g")
    ep = vibrogym.rollout(env, make("bound_clairvoyant_lqg", env), seed=0)
    assert ep.controller_info["switches"] == 1


def test_closed_loop_matches_python_control():
    """The loop of :func:`closed_loop` has the poles of ``control.feedback`` (independent
    construction; 1e-9)."""
    import control

    env = gym.make(IL)
    ctrl = make("lqg", env)
    plant = env.unwrapped.design_model().discretize(env.unwrapped.dt)
    ours = np.sort_complex(np.linalg.eigvals(closed_loop(plant.sampled(), ctrl)[0]))
    ref = np.sort_complex(
        control.feedback(sampled_plant(plant), ctrl.as_statespace(), sign=+1).poles()
    )
    np.testing.assert_allclose(ours, ref, atol=1e-9)


def test_impulse_cost_matches_the_simulated_loop():
    """:func:`impulse_cost` equals the summed cost of the loop's simulated impulse response
    (the beam: slow creep poles, where a Lyapunov solver fails; 1e-6 relative)."""
    env = gym.make(BEAM).unwrapped
    Q, R = env.cost_weights()
    ctrl = make("lqg", env, model="method2")
    plant = env.design_model(model="subspace").discretize(env.dt).sampled()
    Acl, Ecl, Cz = closed_loop(plant, ctrl)
    w = np.concatenate([np.diag(Q), np.diag(R)])
    x, total = Ecl[:, 0].copy(), 0.0
    x0 = x @ x
    for _ in range(400_000):
        z = Cz @ x
        total += z @ (w * z)
        x = Acl @ x
        if x @ x < 1e-24 * x0:  # the state decayed (a per-term test can stop at a zero
            break  # crossing of the oscillation; creep poles: ~1e5 steps)
    assert impulse_cost(plant, ctrl, Q, R) == pytest.approx(total, rel=1e-6)


def test_lqg_robust_is_stable_over_the_declared_payload_range():
    """Closed-loop spectral radius < 1 against the *simulation* model (6 modes, read through
    the env's oracle interface) at every payload of a 2-20 g grid."""
    env = gym.make(IL).unwrapped
    ctrl = make("lqg_robust", env)
    assert TIP_MASS_RANGE_KG[0] <= ctrl.design_tip_mass <= TIP_MASS_RANGE_KG[1]
    for m in np.linspace(*TIP_MASS_RANGE_KG, 10):
        assert spectral_radius(env.oracle_model(tip_mass=float(m)).sampled(), ctrl) < 1.0, m


def test_lqg_robust_reads_the_prior_only(monkeypatch):
    """Building it with every oracle method disabled gives the same design."""
    env = gym.make(IL).unwrapped
    before = make("lqg_robust", env, n_candidates=7, n_grid=4)

    def forbidden(*args, **kwargs):
        raise AssertionError("lqg_robust read the oracle")

    for name in ("oracle_model", "oracle_state", "oracle_noise", "oracle_params"):
        monkeypatch.setattr(env.core, name, forbidden)
    after = make("lqg_robust", env, n_candidates=7, n_grid=4)
    np.testing.assert_array_equal(before.K, after.K)


def test_lqg_robust_prior_option_and_criterion():
    env = gym.make(IL).unwrapped
    narrow = make(
        "lqg_robust",
        env,
        prior={"parameters": {"tip_mass": [0.015, 0.020]}},
        n_candidates=6,
        n_grid=3,
    )
    assert 0.015 <= narrow.design_tip_mass <= 0.020
    worst = make("lqg_robust", env, criterion="worst", n_candidates=7, n_grid=4)
    assert np.all(np.isfinite(worst.cost_ratios.max(axis=1).min()))
    with pytest.raises(vibrogym.errors.ParameterError, match="criterion"):
        make("lqg_robust", env, criterion="median")
    with pytest.raises(vibrogym.errors.ParameterError, match="tip_mass_range"):
        make("lqg_robust", env, tip_mass_range=(0.001, 0.02))


def test_lqg_robust_trades_the_design_point_for_the_range():
    """Measured (seed 0): designed at 7 g it costs 1.13x the 2 g lqg on the 2 g impulse and
    0.86x / 0.84x on the payload changes to 10 / 20 g: it must win on the changes."""
    for scenario in ("payload_change_10g", "payload_change_20g"):
        assert _return(IL, "lqg_robust", scenario) > _return(IL, "lqg", scenario)


def test_lqg_robust_beam_picks_a_reduced_model_stable_on_the_simulation():
    env = gym.make(BEAM).unwrapped
    ctrl = make("lqg_robust", env)
    assert ctrl.design_model_name in ("method1", "method2", "subspace")
    assert spectral_radius(env.oracle_model().sampled(), ctrl) < 1.0
