"""``lqg_robust``: the equal-prior classical baseline, designed from the declared prior only.

A learned agent trained over a parameter range should be compared with a classical designer
who knew as much: the nominal design model *and* the declared parameter range, never the
simulator's matrices at the test values. The designer here is a multi-model selection:

1. candidates: the nominal ``lqg`` design (same weights, same fictitious noise) repeated on
   the design models of a grid over the declared range (inverted-L: payloads from
   ``TIP_MASS_RANGE_KG``, 2-20 g; beam: the three published reduced models, each with the
   nominal fictitious sensor noise);
2. each candidate is scored against every *evaluation* design model of the prior (inverted-L:
   ``env.design_model(tip_mass=m)`` on the payload grid; beam: every reduced model) by the
   closed-loop cost of a tip-force impulse, ``J = d' Ecl' P Ecl d`` with ``P`` the discrete
   Lyapunov solution of the loop (:func:`closed_loop`, :func:`impulse_cost`), divided by the
   cost of the design made for that evaluation model itself (so every model weighs alike);
   a candidate that destabilises any evaluation model is out;
3. the candidate with the smallest ``criterion`` of those ratios (``"mean"``, default, or
   ``"worst"``) is the controller.

Everything comes from the env's design interface (``design_model``, ``performance_model``,
``design_weights`` for the designs, ``cost_weights`` for the scores, ``design_noise``, ``dt``,
``action_scale``): no oracle. The designs follow the nominal ``lqg``'s rules exactly (its
design weights and performance output), so the two differ only in the model they use.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from vibrogym.baselines.lqg import LQGController
from vibrogym.baselines.prior_grid import as_intervals, union_grid
from vibrogym.baselines.registry import register
from vibrogym.baselines.structural import STRUCTURES, _design_setup, performance_output
from vibrogym.errors import ParameterError, check_choice, check_range
from vibrogym.plants import beam as beam_plant
from vibrogym.plants import inverted_l as il_plant

CRITERIA = ("mean", "worst")


def closed_loop(plant, ctrl, Cz=None):
    """The loop of a discrete ``plant`` (strictly proper, e.g. a
    :meth:`~vibrogym.plants.linear.DiscreteModel.sampled` model) with an
    :class:`~vibrogym.baselines.lqg.ObserverController` (unsaturated, its
    :meth:`~vibrogym.baselines.lqg.ObserverController.realization`).

    Returns
    -------
    Acl : closed-loop state matrix, state ``[plant, controller]``.
    Ecl : disturbance input of the loop.
    Cz : rows ``[z; u]`` of the loop: the performance output ``z = Cz x`` of the plant's
        states (argument ``Cz``; default the measured outputs ``y``), physical commands.
    """
    if np.any(plant.D) or np.any(plant.F):
        raise ParameterError("closed_loop needs a strictly proper plant (use model.sampled())")
    Ac, Bc, Cc, Dc = ctrl.realization()
    Ap, Bp, Ep, Cp = plant.Ad, plant.Bd, plant.Ed, plant.C
    Acl = np.block([[Ap + Bp @ Dc @ Cp, Bp @ Cc], [Bc @ Cp, Ac]])
    Ecl = np.vstack([Ep, np.zeros((Ac.shape[0], Ep.shape[1]))])
    Cp_z = Cp if Cz is None else np.asarray(Cz, dtype=float)
    Cz = np.block([[Cp_z, np.zeros((Cp_z.shape[0], Ac.shape[0]))], [Dc @ Cp, Cc]])
    return Acl, Ecl, Cz


def spectral_radius(plant, ctrl) -> float:
    """Largest closed-loop eigenvalue magnitude of :func:`closed_loop` (< 1: stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop(plant, ctrl)[0]))))


def impulse_cost(plant, ctrl, Q, R, Cz=None) -> float:
    """``sum_k z_k'Q z_k + u_k'R u_k`` after a unit impulse on each disturbance input (summed),
    ``inf`` for an unstable loop; ``z`` the performance output ``Cz x`` (default the measured
    outputs)."""
    Acl, Ecl, Cz = closed_loop(plant, ctrl, Cz)
    if np.max(np.abs(np.linalg.eigvals(Acl))) >= 1.0:
        return np.inf
    Wz = scipy.linalg.block_diag(Q, R)
    # Smith's doubling, P = sum_k (A^k)' X A^k summed over 2^j terms after j squarings: the
    # beam's loops have creep poles at |z| = 0.9996, where solve_discrete_lyapunov loses
    # all accuracy (measured: a negative "cost"); 2^40 terms reach 1e-6 of |z|^(2^40) ~ 0
    P, Ak = Cz.T @ Wz @ Cz, Acl
    for _ in range(40):
        P = P + Ak.T @ P @ Ak
        Ak = Ak @ Ak
        if not np.abs(Ak).max() > 1e-12:  # the rest adds < 1e-24 of the terms so far
            break
    return float(np.trace(Ecl.T @ P @ Ecl))


def _lqg(env, model_options: dict, sensor_std=None, control_weight_scale: float = 1.0
         ) -> tuple:
    """The nominal ``lqg`` design (the env's ``design_weights`` on the output the reward
    weighs, ``R`` times ``control_weight_scale``) on ``env.design_model(**model_options)``,
    its sampled discrete model (the plant it is scored on) and that plant's performance
    output matrix (None: the measured outputs)."""
    _, dmodel, W, V = _design_setup(env, model_options, None, sensor_std)
    Q, R = env.design_weights()
    perf = performance_output(env, model_options)
    ctrl = LQGController.from_model(dmodel, Q, R * control_weight_scale, W, V,
                                    action_scale=env.action_scale, name="lqg_robust", **perf)
    return ctrl, dmodel, perf.get("Cz")  # dmodel is already the sampled form


def select(env, candidates: list[dict], evaluations: list[dict], criterion: str = "mean",
           control_weight_scale: float = 1.0):
    """Pick the candidate design of the module docstring.

    Parameters
    ----------
    candidates : keyword sets ``{"model": {...design_model options}, "sensor_std": ...}``.
    evaluations : ``design_model`` option sets of the prior's evaluation models.
    criterion : ``"mean"`` or ``"worst"`` of the cost ratios.
    control_weight_scale : multiplies the candidates' ``R`` (the evaluation models' own
        designs, which only weigh the models, keep the nominal one).

    Returns
    -------
    ctrl : the chosen :class:`~vibrogym.baselines.lqg.LQGController` with attributes
        ``design`` (its candidate), ``cost_ratios`` ((n_candidates, n_evaluations) array) and
        ``candidates``.
    """
    check_choice("criterion", criterion, CRITERIA)
    scale = check_range("control_weight_scale", control_weight_scale, 1e-9, 1e9)
    Q, R = env.cost_weights()
    cache: dict = {}

    def design(model: dict, sensor_std=None, scale=1.0):
        key = (repr(sorted((k, round(v, 12) if isinstance(v, float) else v)
                           for k, v in model.items())), repr(sensor_std), scale)
        if key not in cache:
            cache[key] = _lqg(env, model, sensor_std, scale)
        return cache[key]

    plants, own = [], []
    for ev in evaluations:
        ctrl, plant, Cz = design(ev)
        plants.append((plant, Cz))
        own.append(impulse_cost(plant, ctrl, Q, R, Cz))
    ratios = np.empty((len(candidates), len(evaluations)))
    designs = []
    for i, cand in enumerate(candidates):
        ctrl, _, _ = design(cand["model"], cand.get("sensor_std"), scale)
        designs.append(ctrl)
        ratios[i] = [impulse_cost(p, ctrl, Q, R, Cz) / j for (p, Cz), j in zip(plants, own)]
    score = ratios.mean(axis=1) if criterion == "mean" else ratios.max(axis=1)
    if not np.isfinite(score).any():
        raise ParameterError("lqg_robust: no candidate stabilises every model of the prior")
    best = int(np.argmin(score))
    ctrl = designs[best]
    ctrl.design, ctrl.candidates, ctrl.cost_ratios = candidates[best], candidates, ratios
    return ctrl


@register("lqg_robust", "equal-prior LQG: the nominal design repeated over the declared "
                        "prior (inverted-L: payload 2-20 g, best mean cost; beam: the reduced "
                        "models, best worst case)", env_ids=STRUCTURES)
def _lqg_robust(env, **options):
    """Dispatch on the env (the beam's prior is its reduced models, the inverted-L's the
    payload range)."""
    if env.spec is not None and env.spec.id.startswith("vibrogym/ViscoelasticBeam"):
        return lqg_robust_beam(env, **options)
    return lqg_robust_inverted_l(env, **options)


def lqg_robust_inverted_l(env, *, tip_mass_range=il_plant.TIP_MASS_RANGE_KG,
                          n_candidates: int = 19, n_grid: int = 10, criterion: str = "mean",
                          control_weight_scale: float = 1.0, sensor_std=None,
                          prior: dict | None = None):
    """Payload candidates and evaluation grid: ``n_candidates`` and ``n_grid`` evenly spaced
    payloads (kg) over ``tip_mass_range`` (default the declared 2-20 g), ``[low, high]`` or
    a union of disjoint intervals ``[[low, high], ...]``
    (:func:`~vibrogym.baselines.prior_grid.as_intervals`; the points are shared among the
    intervals by length, each keeping its ends: :func:`~vibrogym.baselines.prior_grid.union_grid`).
    ``control_weight_scale`` multiplies the design weight ``R`` and ``sensor_std`` sets the
    candidates' Kalman sensor noise, as in ``lqg`` (the knobs a task's tuning grid turns);
    the evaluation designs keep the nominal rules.
    ``prior``: a task's declared prior (``{"parameters": {"tip_mass": [low, high]}}``, or a
    union there); its payload range replaces ``tip_mass_range``."""
    if prior is not None:
        tip_mass_range = dict(prior.get("parameters") or {}).get("tip_mass", tip_mass_range)
    intervals = as_intervals("tip_mass_range", tip_mass_range, *il_plant.TIP_MASS_RANGE_KG,
                             "kg")
    cands = [{"model": {"tip_mass": float(m)}, "sensor_std": sensor_std}
             for m in union_grid("n_candidates", intervals, n_candidates)]
    evals = [{"tip_mass": float(m)} for m in union_grid("n_grid", intervals, n_grid)]
    ctrl = select(env, cands, evals, criterion, control_weight_scale)
    ctrl.design_tip_mass = ctrl.design["model"]["tip_mass"]
    return ctrl


def lqg_robust_beam(env, *, criterion: str = "worst", prior: dict | None = None):
    """Candidates: the nominal LQG on each reduced model; evaluated on every reduced model
    (the model uncertainty of the prior), worst case by default. (Lower fictitious sensor
    noise looks better on all three reduced models but is worse on the simulation, whose
    higher modes none of them has: R2 = 1 of ``design_noise`` stays.) ``prior`` is accepted
    for the bench's sake; the beam's prior is its published reduced models."""
    models = [{"model": m} for m in beam_plant.DESIGN_MODELS]
    ctrl = select(env, [{"model": m} for m in models], models, criterion)
    ctrl.design_model_name = ctrl.design["model"]["model"]
    return ctrl
