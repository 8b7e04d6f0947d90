"""``robust_unbalance``: the AMB's equal-prior baseline, chosen from the declared prior only.

The AMB task declares a speed range and an unbalance range (``task.prior``; the task's
training distribution also has bearing force steps up to 1 N). A designer who knows as
much as that picks among the classical combinations of a stabilising controller and the
synchronous compensator (:mod:`vibrogym.baselines.unbalance`):

* ``lqg_unbalance``: the LQG on the linearisation at the speed + compensator (integral
  action at standstill);
* ``hinf_unbalance``: the per-plane H-infinity design behind the rig's notch + compensator;
* ``pd_unbalance``: the rig's PD + compensator (integral action at standstill).

Each candidate is scored on the env's *design models* (``design_model(speed_rpm)``, the
published linearisation) at ``n_grid`` speeds over the declared range (a union of
intervals since protocol v2: the training support), never at the test values, by the reward's LQ cost ``dt sum (y'Qy + u'Ru)`` over ``horizon_s`` of two
deterministic linear episodes from rest: the declared upper unbalance switched on at
``t = 0`` (a static unbalance at mid-span, i.e. half its force at each bearing of a plane;
averaged over the phases 0 and 90 degrees), plus a step of ``force_step_n`` on every bearing
axis. At each speed the costs are divided by the best candidate's there, and the candidate
with the smallest mean ratio (``criterion="mean"``; ``"worst"``: smallest worst ratio) is
run, scheduled on the tachometer speed like the nominal ``lqg_amb``. A candidate whose loop
is unstable at a grid speed scores infinity there.
"""

from __future__ import annotations

import numpy as np

from vibrogym.baselines.amb import (
    AMB,
    _design,
    _lqg_design,
    _notched_hinf,
    _rig_pd,
    _sampled,
    _scheduled,
)
from vibrogym.baselines.prior_grid import as_intervals, union_grid
from vibrogym.baselines.registry import register
from vibrogym.baselines.unbalance import design_compensator
from vibrogym.errors import ParameterError, check_choice, check_range

__all__ = ["CANDIDATES", "candidate_costs", "select_unbalance_design"]

#: Candidate -> (compensator at standstill, base is the rig's PD).
CANDIDATES = {
    "lqg_unbalance": (True, False),
    "hinf_unbalance": (False, False),
    "pd_unbalance": (True, True),
}
#: The AMB task's declared prior (rpm, kg m), the defaults of ``robust_unbalance``.
SPEED_RANGE_RPM = (0.0, 10000.0)
UNBALANCE_RANGE_KG_M = (0.0, 5.0e-6)


def _bases(env) -> dict:
    """Candidate -> ``speed_rpm -> base controller`` (discrete, gaps (m) -> currents (A))."""
    lqg = _lqg_design(env, 1.0)
    pd = _rig_pd(env)
    return {
        "lqg_unbalance": lqg,
        "hinf_unbalance": lambda s, K=_notched_hinf(env, 500.0): K,
        "pd_unbalance": lambda s: pd,
    }


def _episode_cost(d, K, disturbance: np.ndarray, Q, R) -> float:
    """LQ cost ``dt sum(y'Qy + u'Ru)`` of the discrete loop ``u = K y`` (positive feedback)
    of the design model ``d`` from rest, with the bearing forces ``disturbance`` (steps, 4)."""
    Ak, Bk = np.asarray(K.A), np.asarray(K.B)
    Ck, Dk = np.asarray(K.C), np.asarray(K.D)
    x, xk = np.zeros(d.Ad.shape[0]), np.zeros(Ak.shape[0])
    y = np.zeros(4)
    cost = 0.0
    for f in disturbance:
        u = Ck @ xk + Dk @ y
        xk = Ak @ xk + Bk @ y
        x = d.Ad @ x + d.Bd @ u + d.Ed @ f
        y = d.C @ x
        cost += y @ Q @ y + u @ R @ u
        if not np.isfinite(cost) or cost > 1e12:
            return np.inf
    return float(cost * d.dt)


def candidate_costs(
    env, speeds, unbalance_kg_m: float, force_step_n: float, horizon_s: float
) -> dict:
    """Candidate -> ``(n_speeds,)`` LQ costs on the design models (module docstring)."""
    from vibrogym.plants.amb.rotor import rpm_to_rad_s

    dt = float(env.dt)
    Q, R = env.cost_weights()
    n = int(round(horizon_s / dt))
    t = np.arange(n) * dt
    bases = _bases(env)
    out = {name: np.zeros(len(speeds)) for name in CANDIDATES}
    for j, speed in enumerate(speeds):
        d = env.design_model(speed_rpm=float(speed), coordinates="model").discretize(dt)
        plant = _sampled(env.design_model(speed_rpm=float(speed)), dt)
        amp = 0.5 * unbalance_kg_m * float(rpm_to_rad_s(speed)) ** 2  # half at each bearing
        runs = [np.full((n, 4), force_step_n)]
        for phase in (0.0, 0.5 * np.pi):  # axes [x_l, x_r, y_l, y_r]: cos on x, sin on y
            ang = float(rpm_to_rad_s(speed)) * t + phase
            runs.append(amp * np.column_stack([np.cos(ang), np.cos(ang), np.sin(ang), np.sin(ang)]))
        for name, (standstill, _) in CANDIDATES.items():
            K = bases[name](float(speed))
            if speed > 0.0 or standstill:
                try:
                    K = K + design_compensator(plant, K, float(speed))[0]
                except ParameterError:
                    out[name][j] = np.inf
                    continue
            step, *unb = (_episode_cost(d, K, f, Q, R) for f in runs)
            out[name][j] = step + 0.5 * sum(unb)
    return out


def select_unbalance_design(costs: dict, criterion: str = "mean") -> str:
    """The candidate with the smallest mean (or worst) cost ratio to the best per speed."""
    check_choice("criterion", criterion, ("mean", "worst"))
    table = np.array([costs[name] for name in CANDIDATES])
    best = table.min(axis=0)
    if not np.all(np.isfinite(best)):
        raise ParameterError("robust_unbalance: no candidate is stable at every grid speed")
    ratio = table / best
    score = ratio.mean(axis=1) if criterion == "mean" else ratio.max(axis=1)
    return list(CANDIDATES)[int(np.argmin(score))]


_SELECTED: dict[tuple, tuple[str, dict]] = {}


@register(
    "robust_unbalance",
    "equal-prior AMB design: the best of LQG / H-infinity / PD + "
    "synchronous compensator over the declared speed and unbalance "
    "range (design models only)",
    env_ids=AMB,
)
def _robust_unbalance(
    env,
    *,
    speed_range=SPEED_RANGE_RPM,
    unbalance_range=UNBALANCE_RANGE_KG_M,
    force_step_n: float = 1.0,
    n_grid: int = 5,
    horizon_s: float = 0.5,
    criterion: str = "mean",
    cancel_internal: bool = True,
    prior: dict | None = None,
):
    """Options: ``speed_range`` (rpm) and ``unbalance_range`` (kg m; the upper end is scored),
    each an interval or a union of intervals (the ``n_grid`` speeds are spread over the
    union, :func:`~vibrogym.baselines.prior_grid.union_grid`, never in its gaps), or
    ``prior`` (a task's ``prior.as_dict()``: its ``parameters.speed_rpm`` and
    ``parameters.unbalance_kg_m`` replace them); ``force_step_n`` (N, the training
    distribution's largest step), ``n_grid`` speeds, ``horizon_s`` (s), ``criterion``
    (``"mean"`` | ``"worst"``). ``ctrl.selection`` holds the chosen candidate and the costs."""
    if prior is not None:
        params = dict(prior.get("parameters") or {})
        speed_range = params.get("speed_rpm", speed_range)
        unbalance_range = params.get("unbalance_kg_m", unbalance_range)
    speed_iv = as_intervals("speed_range", speed_range, 0.0, 10000.0, "rpm")
    u_hi = as_intervals("unbalance_range", unbalance_range, 0.0, 1e-4, "kg m")[-1][1]
    force = check_range("force_step_n", force_step_n, 0.0, 5.0, "N")
    horizon = check_range("horizon_s", horizon_s, 10 * float(env.dt), 10.0, "s")
    check_choice("criterion", criterion, ("mean", "worst"))
    speeds = tuple(float(s) for s in union_grid("n_grid", speed_iv, n_grid))
    key = (repr(_design(env).params), float(env.dt), speeds, u_hi, force, horizon, criterion)
    if key not in _SELECTED:
        costs = candidate_costs(env, speeds, u_hi, force, horizon)
        _SELECTED[key] = (select_unbalance_design(costs, criterion), costs)
    name, costs = _SELECTED[key]
    standstill, internal_pd = CANDIDATES[name]
    ctrl = _scheduled(
        env,
        "robust_unbalance",
        _bases(env)[name],
        unbalance=True,
        mu=0.01,
        standstill=standstill,
        internal_pd=internal_pd,
        cancel_internal=cancel_internal,
    )
    ctrl.selection = {
        "design": name,
        "speeds_rpm": list(speeds),
        "costs": {k: [float(c) for c in v] for k, v in costs.items()},
    }
    return ctrl
