"""``lqg_robust``: the equal-prior classical baseline, designed from the declared prior only.

A learned agent trained over a parameter range should be compared with a classical designer
who knew as much: the nominal design model *and* the declared uncertainty, never the
simulator's matrices at the test values. What a designer may know is the env's
:class:`~vibrogym.envs.contracts.DesignPrior` (``env.design_prior()``): design-model keyword
ranges (inverted-L: the payload, ``tip_mass`` 2-20 g) and published alternative design
models (beam: its three reduced models). The designer here is a multi-model selection over it:

1. candidates: the nominal ``lqg`` design (same weights, same fictitious noise) repeated on
   the design models of the prior: every published model (or the default one) combined
   with every point of a grid over the ranges (``n_candidates`` points per range, one
   range's points evenly spaced, a union of intervals sharing them by length:
   :func:`~vibrogym.baselines.prior_grid.union_grid`; several ranges: their product);
2. each candidate is scored against every *evaluation* design model (the same grid with
   ``n_grid`` points) by the closed-loop cost of a tip-force impulse,
   ``J = d' Ecl' P Ecl d`` with ``P`` the discrete Lyapunov solution of the loop
   (:func:`closed_loop`, :func:`impulse_cost`), divided by the cost of the design made for
   that evaluation model itself (so every model weighs alike); a candidate that
   destabilises any evaluation model is out;
3. the candidate with the smallest ``criterion`` of those ratios (``"mean"`` or
   ``"worst"``; default: the prior's, inverted-L mean, beam worst) is the controller.

Everything comes from the env's design interface (``design_prior``, ``design_model``,
``performance_model``, ``design_weights`` for the designs, ``cost_weights`` for the scores,
``design_noise``, ``dt``, ``action_scale``): no oracle, no env-specific branch. The designs
follow the nominal ``lqg``'s rules exactly (its design weights and performance output), so
the two differ only in the model they use.
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.linalg

from vibrogym.baselines.lqg import LQGController
from vibrogym.baselines.prior_grid import as_intervals, union_grid
from vibrogym.baselines.registry import DESIGN_PRIOR, register
from vibrogym.baselines.structural import STRUCTURES, _design_setup, performance_output
from vibrogym.envs.contracts import CRITERIA
from vibrogym.errors import OptionError, ParameterError, check_choice, check_range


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


def _lqg(env, model_options: dict, sensor_std=None, control_weight_scale: float = 1.0) -> tuple:
    """The nominal ``lqg`` design (the env's ``design_weights`` on the output the reward
    weighs, ``R`` times ``control_weight_scale``) on ``env.design_model(**model_options)``,
    its sampled discrete model (the plant it is scored on) and that plant's performance
    output matrix (None: the measured outputs)."""
    _, dmodel, W, V = _design_setup(env, model_options, None, sensor_std)
    Q, R = env.design_weights()
    perf = performance_output(env, model_options)
    ctrl = LQGController.from_model(
        dmodel,
        Q,
        R * control_weight_scale,
        W,
        V,
        action_scale=env.action_scale,
        name="lqg_robust",
        **perf,
    )
    return ctrl, dmodel, perf.get("Cz")  # dmodel is already the sampled form


def select(
    env,
    candidates: list[dict],
    evaluations: list[dict],
    criterion: str = "mean",
    control_weight_scale: float = 1.0,
):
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
        key = (
            repr(
                sorted((k, round(v, 12) if isinstance(v, float) else v) for k, v in model.items())
            ),
            repr(sensor_std),
            scale,
        )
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


def _env_name(env) -> str:
    spec = getattr(env, "spec", None)
    return spec.id if spec is not None else type(env).__name__


@register(
    "lqg_robust",
    "equal-prior LQG: the nominal design repeated over the env's declared "
    "design prior (inverted-L: payload 2-20 g, best mean cost; beam: the "
    "reduced models, best worst case)",
    env_ids=STRUCTURES,
    forwards=(DESIGN_PRIOR,),
)
def lqg_robust(
    env,
    *,
    criterion: str | None = None,
    n_candidates: int | None = None,
    n_grid: int | None = None,
    control_weight_scale: float = 1.0,
    sensor_std=None,
    prior: dict | None = None,
    **ranges,
):
    """The selection of the module docstring over ``env.design_prior()``.

    Parameters
    ----------
    env : an env (unwrapped) whose design interface publishes a
        :class:`~vibrogym.envs.contracts.DesignPrior`.
    criterion : ``"mean"`` or ``"worst"`` of the cost ratios (default: the prior's).
    n_candidates, n_grid : grid points per range of the candidates and of the evaluation
        models (default: the prior's, inverted-L 19 and 10); only for a prior with ranges.
    control_weight_scale : multiplies the candidates' design weight ``R``; ``sensor_std``
        sets their Kalman sensor noise, as in ``lqg`` (the knobs a task's tuning grid
        turns); the evaluation designs keep the nominal rules.
    prior : a task's declared prior (``{"parameters": {"tip_mass": [low, high]}}``, or a
        union of intervals there): its range of a prior keyword replaces the default one;
        parameters the env's prior does not range over (the inverted-L's limb lengths) are
        not gridded.
    **ranges : ``<name>_range`` per range of the env's prior (``tip_mass_range``, kg):
        ``[low, high]`` or a union ``[[low, high], ...]`` inside the declared range
        (:func:`~vibrogym.baselines.prior_grid.as_intervals`); default the declared range.

    Returns
    -------
    LQGController
        With ``design`` (its candidate: ``{"model": design-model keywords, "sensor_std"}``),
        ``candidates``, ``cost_ratios`` ((n_candidates, n_evaluations)), ``design_<name>``
        per range (``design_tip_mass``, kg) and, with published models,
        ``design_model_name``.

    Raises
    ------
    ParameterError
        The env publishes no design prior (named), a grid option without ranges, a range
        outside the declared one.
    OptionError
        A ``<name>_range`` option the env's prior does not have.
    """
    design_prior = env.design_prior()
    if design_prior is None:
        raise ParameterError(
            f"lqg_robust: env {_env_name(env)!r} publishes no design prior "
            f"(its design_prior() is None): nothing to design over"
        )
    allowed = design_prior.range_options
    unknown = sorted(set(ranges) - set(allowed))
    if unknown:
        raise OptionError(
            f"lqg_robust: unknown option(s) {unknown} on {_env_name(env)!r}; "
            f"its prior's ranges are {sorted(allowed) or 'none'}"
        )
    if not design_prior.ranges and (n_candidates is not None or n_grid is not None):
        raise ParameterError(
            f"lqg_robust: n_candidates and n_grid need a prior with ranges; "
            f"the prior of {_env_name(env)!r} has the models "
            f"{list(design_prior.models)} only"
        )
    declared = dict(prior.get("parameters") or {}) if prior is not None else {}
    intervals = []
    for r in design_prior.ranges:
        value = declared.get(r.name, ranges.get(f"{r.name}_range", (r.low, r.high)))
        intervals.append(as_intervals(f"{r.name}_range", value, r.low, r.high, r.unit))
    n_candidates = design_prior.n_candidates if n_candidates is None else n_candidates
    n_grid = design_prior.n_grid if n_grid is None else n_grid
    key = design_prior.model_keyword
    models = [{key: name} for name in design_prior.models] or [{}]

    def model_sets(name: str, n: int) -> list[dict]:
        grids = [union_grid(name, iv, n) for iv in intervals]
        points = [
            {r.name: float(v) for r, v in zip(design_prior.ranges, combo)}
            for combo in itertools.product(*grids)
        ]
        return [{**m, **pt} for m in models for pt in points]

    cands = [
        {"model": m, "sensor_std": sensor_std} for m in model_sets("n_candidates", n_candidates)
    ]
    evals = model_sets("n_grid", n_grid)
    ctrl = select(
        env,
        cands,
        evals,
        design_prior.criterion if criterion is None else criterion,
        control_weight_scale,
    )
    for r in design_prior.ranges:
        setattr(ctrl, f"design_{r.name}", ctrl.design["model"][r.name])
    if design_prior.models:
        ctrl.design_model_name = ctrl.design["model"][key]
    return ctrl
