"""Constrained linear MPC (vibrogym.baselines.mpc): the LQR it must reduce to, the KKT
conditions of its box-constrained QP, closed loops on the structures, option errors."""

import gymnasium as gym
import numpy as np
import pytest
import scipy.optimize

import vibrogym
from vibrogym import baselines
from vibrogym.baselines.lqg import LQGController
from vibrogym.baselines.mpc import DEFAULT_HORIZON, MPCController, condensed_qp
from vibrogym.baselines.registry import physical
from vibrogym.baselines.structural import _design_setup, performance_output
from vibrogym.errors import OptionError, ParameterError

IL, BEAM = "vibrogym/InvertedL-v1", "vibrogym/ViscoelasticBeam-v1"
#: A union prior as the tasks will declare it (kg).
UNION_PRIOR = {
    "design_model": {"tip_mass": 0.002},
    "parameters": {"tip_mass": [[0.002, 0.008], [0.012, 0.020]]},
}


def _impulse(amplitude):
    return {"excitation": {"kind": "impulse", "time": 0.05, "amplitude": amplitude}}


def _reference_lqg(env):
    """An LQG built here, independently of the registry: the reward's weights (not the
    design weights), the design model and noise of ``_design_setup``."""
    u = env.unwrapped
    _, dmodel, W, V = _design_setup(u, {}, None, None)
    Q, R = u.cost_weights()
    return physical(
        u,
        LQGController.from_model(
            dmodel, Q, R, W, V, action_scale=u.action_scale, **performance_output(u, {})
        ),
    )


def test_condensed_qp_reproduces_the_simulated_cost():
    """``U'HU + 2 (F x0)'U`` equals the cost summed along a simulated trajectory less that of
    the free response (``U = 0``: the constant the QP drops); random system with a cross
    weight, 1e-12."""
    rng = np.random.default_rng(1)
    n, m, h = 4, 2, 6
    A, B = rng.standard_normal((n, n)) / 2, rng.standard_normal((n, m))
    L = rng.standard_normal((n, n))
    Qx, Ru, N = L @ L.T, np.diag([2.0, 0.5]), 0.1 * rng.standard_normal((n, m))
    P = Qx + np.eye(n)
    H, F = condensed_qp(A, B, Qx, Ru, N, P, h)
    x0, U = rng.standard_normal(n), rng.standard_normal((h, m))

    def cost(moves):
        x, J = x0, 0.0
        for u in moves:
            J += x @ Qx @ x + 2 * x @ N @ u + u @ Ru @ u
            x = A @ x + B @ u
        return J + x @ P @ x

    V = U.ravel()
    assert V @ H @ V + 2 * (F @ x0) @ V == pytest.approx(cost(U) - cost(0 * U), rel=1e-12)
    np.testing.assert_array_equal(H, H.T)


@pytest.mark.parametrize("env_id,amplitude", [(IL, 1e-5), (BEAM, 3e-5)])
def test_unconstrained_mpc_is_the_lqg_with_the_reward_weights(env_id, amplitude):
    """Bounds inactive (an impulse 1/100 of the default): the terminal cost is the DARE
    solution, so the first move of every step's QP is the LQR's ``-K x_hat`` and the whole
    closed loop equals the LQG's with the same weights, fed the same observations.
    Tolerance 1e-8 of the largest command: with no bound active DAQP solves ``H V = -F x``
    (cond(H) about 12 on the inverted-L, 1.2 on the beam: rounding errors of 1e-14), and
    ``K`` comes from the same Riccati solution ``S`` (measured: 2e-14 and 6e-14)."""
    env = gym.make(env_id, scenario=_impulse(amplitude), episode_length_s=0.5)
    ctrl = baselines.make("mpc", env)
    ep = vibrogym.rollout(env, ctrl, seed=0)
    ref = _reference_lqg(env)
    ref.reset(0)
    expected = np.array([ref.act(obs) for obs in ep.observations[:-1]])
    assert ep.controller_info["saturated_steps"] == 0 and ep.controller_info["qp_failures"] == 0
    assert np.abs(expected).max() > 1e-3  # the loop does act
    np.testing.assert_allclose(ep.actions, expected, rtol=0, atol=1e-8 * np.abs(expected).max())


def test_qp_first_move_equals_minus_k_x():
    """The same identity on the QP alone, from estimates that keep every move inside the box."""
    env = gym.make(IL)
    ctrl = baselines.make("mpc", env).inner
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.standard_normal(ctrl.n_states)
        lqr = -ctrl.K @ x / ctrl.scale
        x, lqr = x * 0.1 / np.abs(lqr).max(), lqr * 0.1 / np.abs(lqr).max()
        moves = ctrl.solve(x)
        assert np.abs(moves).max() < 1.0  # unconstrained
        np.testing.assert_allclose(moves[0], lqr, rtol=0, atol=1e-8 * 0.1)


def test_commands_stay_in_the_box_and_the_saturated_qp_satisfies_kkt():
    """A 5x impulse saturates the amplifiers: every action within [-1, 1]; at a step with a
    bound active the solver's moves satisfy the KKT conditions of
    ``min 1/2 V'HV + f'V, -1 <= V <= 1`` (gradient ``g = HV + f``: zero on free moves,
    ``g <= 0`` at +1, ``g >= 0`` at -1; to 1e-9 of ``|f|``: DAQP is an active-set method, so
    its solution is exact for its final active set), and scipy's bounded L-BFGS-B finds no
    lower objective (1e-9 relative)."""
    env = gym.make(IL, scenario=_impulse(0.005), episode_length_s=0.5)
    ctrl = baselines.make("mpc", env)
    obs, _ = env.reset(seed=0)
    ctrl.reset(0)
    for _ in range(100):
        action = ctrl.act(obs)
        assert np.all(np.abs(action) <= 1.0)
        if np.any(np.abs(action) >= 1.0 - 1e-9):
            break
        obs, *_ = env.step(action)
    else:
        pytest.fail("the 5x impulse did not saturate the amplifiers")
    inner = ctrl.inner
    f = inner.qp_linear @ ctrl.episode_info()["x_hat"]
    V = inner.solve(ctrl.episode_info()["x_hat"]).ravel()
    g = inner.qp_hessian @ V + f
    tol = 1e-9 * np.abs(f).max()
    upper, lower = V >= 1.0 - 1e-9, V <= -1.0 + 1e-9
    free = ~(upper | lower)
    assert upper.any() or lower.any()
    assert np.all(g[upper] <= tol) and np.all(g[lower] >= -tol)
    assert np.abs(g[free]).max(initial=0.0) <= tol

    def objective(v):
        return 0.5 * v @ inner.qp_hessian @ v + f @ v, inner.qp_hessian @ v + f

    ref = scipy.optimize.minimize(
        objective,
        np.zeros_like(V),
        jac=True,
        method="L-BFGS-B",
        bounds=[(-1.0, 1.0)] * V.size,
        options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 10_000},
    )
    ours = objective(V)[0]
    assert ours <= ref.fun + 1e-9 * abs(ref.fun)


@pytest.mark.parametrize("env_id,length_s", [(IL, 2.0), (BEAM, 1.0)])
def test_closed_loop_beats_the_open_loop_and_the_registered_lqg(env_id, length_s):
    """Default impulse: commands finite and in range, no QP failure, the LQ cost ratio
    (episode returns, as in the README) below the open loop's and no worse than the
    registered ``lqg``'s. Measured cost ratios: inverted-L (2 s) 0.144 against lqg's 0.271
    (its design weight is 32 R, MPC's the reward's R: the limit is a constraint here);
    beam (1 s) 0.529 both, equal to 1e-14 (same weights, no bound ever active)."""
    env = gym.make(env_id, episode_length_s=length_s)
    free = vibrogym.rollout(env, baselines.make("open_loop", env), seed=0)
    lqg = vibrogym.rollout(env, baselines.make("lqg", env), seed=0)
    ep = vibrogym.rollout(env, baselines.make("mpc", env), seed=0)
    assert np.all(np.isfinite(ep.actions)) and np.all(np.isfinite(ep.observations))
    assert np.abs(ep.actions).max() <= 1.0
    assert ep.controller_info["qp_failures"] == 0
    ratio = ep.episode_return / free.episode_return
    assert 0.0 < ratio < 1.0
    assert ratio <= lqg.episode_return / free.episode_return * (1 + 1e-9)


@pytest.mark.parametrize("solver", ["osqp", "proxqp"])
def test_other_solvers_give_the_same_commands(solver):
    """OSQP and ProxQP (with the tight tolerances of SOLVER_SETTINGS) against DAQP on a
    saturating episode of the inverted-L: the same commands to 1e-6 of the limit (their
    tolerance 1e-9 on the normalised QP, cond(H) about 12; measured 2e-8 and 1e-9. On the
    beam a warm-started ProxQP stops 6e-5 short of a bound: docs/performance.md)."""
    pytest.importorskip({"osqp": "osqp", "proxqp": "proxsuite"}[solver])
    env = gym.make(IL, scenario=_impulse(0.005), episode_length_s=0.3)
    ref = vibrogym.rollout(env, baselines.make("mpc", env), seed=0)
    other = vibrogym.rollout(env, baselines.make("mpc", env, solver=solver), seed=0)
    assert ref.controller_info["saturated_steps"] > 0
    np.testing.assert_allclose(other.actions, ref.actions, rtol=0, atol=1e-6)


def test_solver_failure_falls_back_to_the_clipped_lqr_and_is_counted():
    """A solver that finds nothing (the ``qpsolvers`` call replaced by one that reports no
    solution): every step whose unconstrained minimiser leaves the box (so the solver runs:
    8 of the 20 at the default impulse) falls back to the clipped LQR command and is
    counted; the other steps' first move is the LQR's too (the unconstrained optimum, to
    rounding: 1e-12 of the unit limit), so the whole episode is the clipped LQR's."""
    env = gym.make(IL, episode_length_s=0.1)
    ctrl = baselines.make("mpc", env)
    inner = ctrl.inner

    class NotFound:
        found, x = False, None

    inner._solve = lambda *args, **kwargs: NotFound()
    ep = vibrogym.rollout(env, ctrl, seed=0)
    ref = _reference_lqg(env)
    ref.reset(0)
    expected = np.array([ref.act(obs) for obs in ep.observations[:-1]])
    info = ep.controller_info
    assert 0 < info["qp_failures"] == info["qp_solves"] < len(ep.actions) == 20
    np.testing.assert_allclose(ep.actions, expected, rtol=0, atol=1e-12)


def test_mpc_robust_takes_a_union_prior_and_uses_lqg_robusts_payload():
    """The equal-prior MPC designs on the payload lqg_robust selects from the same prior
    (here a union of two intervals), and runs."""
    env = gym.make(IL, episode_length_s=1.0)
    lqg = baselines.make("lqg_robust", env, prior=UNION_PRIOR)
    mpc = baselines.make("mpc_robust", env, prior=UNION_PRIOR)
    assert mpc.name == "mpc_robust" and isinstance(mpc.inner, MPCController)
    assert mpc.design_tip_mass == lqg.design_tip_mass
    assert 0.002 <= mpc.design_tip_mass <= 0.008 or 0.012 <= mpc.design_tip_mass <= 0.020
    free = vibrogym.rollout(env, baselines.make("open_loop", env), seed=0)
    ep = vibrogym.rollout(env, mpc, seed=0)
    assert np.all(np.isfinite(ep.actions)) and ep.episode_return / free.episode_return < 0.5


def test_registration():
    assert {"mpc", "mpc_robust"} <= set(baselines.available(IL))
    assert "mpc" in baselines.available(BEAM) and "mpc_robust" not in baselines.available(BEAM)
    assert not {"mpc", "mpc_robust"} & set(baselines.available("vibrogym/AMBSpindle-v1"))
    env = gym.make(IL)
    opts = baselines.option_defaults("mpc", env)
    assert opts["horizon"] == DEFAULT_HORIZON and opts["solver"] == "daqp"
    assert {"tip_mass", "control_weight_scale", "sensor_std", "disturbance_std"} <= set(opts)
    robust = baselines.option_defaults("mpc_robust", env)
    assert {"prior", "criterion", "n_candidates", "horizon"} <= set(robust)
    assert "tip_mass" not in robust  # the selection picks it


@pytest.mark.parametrize(
    "name,options,error,match",
    [
        (
            "mpc",
            {"horizon": 0},
            ParameterError,
            r"horizon = 0 is outside the allowed range \[1, 200\]",
        ),
        ("mpc", {"horizon": 2.5}, ParameterError, r"horizon must be an integer in \[1, 200\]"),
        (
            "mpc",
            {"control_weight_scale": 0.0},
            ParameterError,
            r"control_weight_scale = 0.0 is outside the allowed range \[1e-09, 1e\+09\]",
        ),
        (
            "mpc",
            {"solver": "quadprog"},
            ParameterError,
            r"solver = 'quadprog' is not one of \[.*'daqp'",
        ),
        (
            "mpc",
            {"horizn": 10},
            OptionError,
            r"unknown option\(s\) \['horizn'\].*did you mean 'horizon'",
        ),
        ("mpc", {"tip_mass": 1.0}, ParameterError, "tip_mass"),
        ("mpc_robust", {"tip_mass": 0.01}, OptionError, r"unknown option\(s\) \['tip_mass'\]"),
        ("mpc_robust", {"horizon": 500}, ParameterError, r"horizon = 500 is outside"),
        (
            "mpc_robust",
            {"prior": {"parameters": {"tip_mass": [[0.002, 0.010], [0.008, 0.02]]}}},
            ParameterError,
            "tip_mass_range = .* intervals disjoint",
        ),
    ],
)
def test_option_errors_name_the_field_and_range(name, options, error, match):
    env = gym.make(IL)
    with pytest.raises(error, match=match):
        baselines.make(name, env, **options)


def test_design_model_must_be_strictly_proper():
    """The beam's same-step model has the voltage-to-strain feedthrough (D != 0)."""
    env = gym.make(BEAM)
    _, dmodel, W, V = _design_setup(env.unwrapped, {}, None, None, sampled=False)
    Q, R = env.unwrapped.cost_weights()
    with pytest.raises(ParameterError, match=r"strictly proper design model \(D = 0\)"):
        MPCController.from_model(dmodel, Q, R, W, V, action_scale=100.0)


def test_copies_and_pickles_act_alike():
    """The runner's design cache hands out deep copies, process workers pickles: both play
    the episode of the original bit for bit."""
    import copy
    import pickle

    env = gym.make(IL, scenario=_impulse(0.005), episode_length_s=0.2)
    ctrl = baselines.make("mpc", env)
    ref = vibrogym.rollout(env, ctrl, seed=0).actions
    for other in (copy.deepcopy(ctrl), pickle.loads(pickle.dumps(ctrl))):
        np.testing.assert_array_equal(vibrogym.rollout(env, other, seed=0).actions, ref)
