"""AMB bound (``bound_amb_clairvoyant``) and equal-prior baseline (``robust_unbalance``)."""

import gymnasium as gym
import numpy as np
import pytest

from vibrogym.baselines import available, describe, is_bound, make
from vibrogym.baselines.amb import _lqg_design, _sampled
from vibrogym.baselines.amb_bound import steady_state_feedforward
from vibrogym.baselines.unbalance import frequency_response
from vibrogym.rollout import rollout
from vibrogym.tasks import load_task

AMB = "vibrogym/AMBSpindle-v1"
TASK = load_task("amb_unbalance")


def _env():
    return gym.make(AMB, **TASK.env_kwargs, episode_length_s=TASK.episode_length_s)


def _cost(name, scenario, seed=1000):
    env = _env()
    return -rollout(env, make(name, env), seed=seed, options=scenario.options).episode_return


def test_registered_as_the_amb_task_declares():
    assert is_bound("bound_amb_clairvoyant") and describe()["bound_amb_clairvoyant"].kind == "bound"
    assert not is_bound("robust_unbalance")
    assert {"bound_amb_clairvoyant", "robust_unbalance"} <= set(available(AMB))
    assert TASK.bounds == ("bound_amb_clairvoyant",)
    assert TASK.normalise_by == "bound_amb_clairvoyant"
    assert TASK.equal_prior == "robust_unbalance"


def test_unbalance_response_of_the_design_model_matches_the_nonlinear_simulation():
    """Independent check of the bound's continuous disturbance response ``H(j Omega)``: the
    synchronous gap amplitude of the nominal ``lqg_amb`` loop predicted in the frequency
    domain, ``(I - G K)^-1 H W``, against the time-domain simulation (nonlinear magnets,
    noise off), steady state over the last 0.25 s. Tolerance 3 % (the magnet law is
    linearised; 2.6 um is 1.3 % of the air gap)."""
    env = _env()
    u = env.unwrapped
    options = {
        "speed_rpm": 4500.0,
        "unbalance_kg_m": 2e-6,
        "unbalance_phase": 0.0,
        "sensor_noise_m": 0.0,
    }
    ep = rollout(env, make("lqg_amb", env), seed=0, options=options)
    gaps = np.asarray(ep.infos["gap_true"])[-625:]
    measured = np.sqrt(2 * np.mean(gaps**2, axis=0))
    d = u.oracle_disturbances()
    omega, dt = d["speed_rad_s"], float(u.dt)
    model = u.design_model(speed_rpm=4500.0, coordinates="model")
    A, C = np.asarray(model.A), np.asarray(model.C)
    H = C @ np.linalg.solve(1j * omega * np.eye(A.shape[0]) - A, d["unbalance_input"])
    z = np.exp(1j * omega * dt)
    G = frequency_response(_sampled(u.design_model(speed_rpm=4500.0), dt), z)
    K = frequency_response(_lqg_design(u, 1.0)(4500.0), z)
    W = 2e-6 * omega**2 * np.array([1.0, -1j])
    predicted = np.abs(np.linalg.solve(np.eye(4) - G @ K, H @ W))
    np.testing.assert_allclose(measured, predicted, rtol=0.03)


def test_feedforward_is_the_least_squares_steady_state():
    """``u_ff`` puts the loop's steady state at the minimiser of ``Y'QY + U'RU`` subject to
    ``Y = G U + H W``: the loop's response ``(I - GK)^-1 (G u_ff + H W)`` has that cost and
    random perturbations of ``U`` only raise it (a random complex 4x4 example)."""
    rng = np.random.default_rng(0)
    c = lambda *s: rng.standard_normal(s) + 1j * rng.standard_normal(s)  # noqa: E731
    G, H, K = c(4, 4), c(4, 2), 0.1 * c(4, 4)
    Q, R = np.diag([1.0, 2.0, 3.0, 4.0]), 0.1 * np.eye(4)
    W = c(2)
    F = steady_state_feedforward(G, H, K, Q, R)
    Y = np.linalg.solve(np.eye(4) - G @ K, G @ (F @ W) + H @ W)
    U = K @ Y + F @ W
    np.testing.assert_allclose(Y, G @ U + H @ W, atol=1e-12)
    cost = lambda U: float(  # noqa: E731
        np.real((G @ U + H @ W).conj() @ Q @ (G @ U + H @ W) + U.conj() @ R @ U)
    )
    assert all(cost(U + 1e-3 * c(4)) > cost(U) for _ in range(20))


def test_bound_beats_the_strongest_classical_designs_on_the_test_split():
    """The bound against the best classical rows measured on the AMB test split (seed 1000):
    ``lqg_unbalance`` and ``pd_unbalance`` on the unbalance scenarios, ``pid`` on the step.
    Every competitor: :func:`test_bound_beats_every_classical_competitor` (slow)."""
    for sc in TASK.test.scenarios:
        bound = _cost("bound_amb_clairvoyant", sc)
        for name in ("lqg_amb", "lqg_unbalance", "pd_unbalance", "pid"):
            assert bound <= _cost(name, sc), (sc.name, name)


@pytest.mark.slow
def test_bound_beats_every_classical_competitor():
    names = [n for n in available(AMB) if not is_bound(n)]
    assert "hinf_unbalance" in names and "robust_unbalance" in names
    for sc in TASK.test.scenarios:
        bound = _cost("bound_amb_clairvoyant", sc)
        for name in names:
            assert bound <= _cost(name, sc), (sc.name, name)


def test_equal_prior_design_reads_the_prior_only(monkeypatch):
    """``robust_unbalance`` is selected on design models at a grid over the declared speed
    range (v2: the training support, 1000-4000 u 5000-8000 rpm; no point in its gap, none at
    a test speed), never through the oracle (disabled here)."""
    env = _env()
    u = env.unwrapped
    for attr in ("oracle_params", "oracle_state", "oracle_disturbances"):
        monkeypatch.setattr(u, attr, lambda *a, **k: pytest.fail("oracle read"), raising=False)
    ctrl = make("robust_unbalance", env, prior=TASK.prior.as_dict())
    while not hasattr(ctrl, "selection"):
        ctrl = ctrl.inner
    sel = ctrl.selection
    assert sel["speeds_rpm"] == [1000.0, 2500.0, 4000.0, 5000.0, 8000.0]
    test_speeds = {sc.options["speed_rpm"] for sc in TASK.test.scenarios}
    assert not test_speeds & set(sel["speeds_rpm"])
    costs = {k: np.mean(v) for k, v in sel["costs"].items()}
    # the force steps of the training distribution decide: only the H-infinity design has
    # integral action at speed (the compensators cancel the synchronous part only)
    assert sel["design"] == "hinf_unbalance" and costs["hinf_unbalance"] < costs["lqg_unbalance"]
    narrow = make("robust_unbalance", env, speed_range=[1000.0, 3000.0], n_grid=2)
    while not hasattr(narrow, "selection"):
        narrow = narrow.inner
    assert narrow.selection["speeds_rpm"] == [1000.0, 3000.0]
