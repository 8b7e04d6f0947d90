"""Classical designs tuned like agents (protocol v2): grids selected on the validation split.

A task declares, per classical baseline, the knobs a designer may turn and a grid
(``tuning:`` in the task file, :attr:`vibrogym.tasks.Task.tuning`), e.g.

.. code-block:: yaml

    tuning:
      lqg: {control_weight_scale: [0.03125, 0.125, 0.5, 1.0], sensor_std: [0.3, 1.0]}

Every grid point plays every validation run of the task (each validation scenario x each
validation seed, draws from the *training* distribution: never a test scenario), and the
point with the lowest **mean** primary score over those runs is selected, ties to the
earlier point in declaration order: exactly the rule that selects an agent's checkpoint
(:data:`vibrogym.agents.validation.SELECTION_RULE`, ``docs/agents.md``). The selected
options then play the test split under the baseline's own name (the task's ``reference``
is the *tuned* nominal design), and the as-published defaults play it as
``<name>.published`` so the papers' designs stay visible (:func:`published_label`).

Validation jobs are stored in the task's validation suite (``<name>-v<version>-validation``)
of the same results store, so a tuning run resumes like any benchmark; :func:`select`
reads them back and refuses to select while any grid point lacks a run.
"""

from __future__ import annotations

import hashlib
import math
from collections import defaultdict
from dataclasses import dataclass, field

from vibrogym.evaluation.suites import ControllerSpec, Job, expand
from vibrogym.schema import canonical_json
from vibrogym.tasks.spec import Task, TaskError

__all__ = [
    "PUBLISHED_SUFFIX",
    "Selection",
    "grid_label",
    "published_label",
    "select",
    "selection_summary",
    "tuned_baselines",
    "validation_jobs",
]

#: Label suffix of a tuned baseline's as-published (default-option) row.
PUBLISHED_SUFFIX = ".published"


def grid_label(baseline: str, options: dict) -> str:
    """Label of ``baseline``'s grid point ``options`` on the validation split: the baseline
    and 8 hex digits of the options' hash (``lqg.g1a2b3c4d``), so a grid that gains or loses
    points keeps the stored runs of the points it still has (no index shifts)."""
    digest = hashlib.sha256(canonical_json(options).encode()).hexdigest()[:8]
    return f"{baseline}.g{digest}"


def published_label(baseline: str) -> str:
    """Label of ``baseline``'s as-published row on the test split (``lqg.published``)."""
    return baseline + PUBLISHED_SUFFIX


@dataclass(frozen=True)
class Selection:
    """What the validation split chose for one baseline.

    Attributes
    ----------
    baseline : str
        The registered baseline.
    options : dict
        The selected grid point's options (without the equal-prior ``prior``).
    validation_score : float
        Its mean primary score over the validation runs.
    grid : tuple of (dict, float)
        Every grid point with its mean validation score, in declaration order.
    n_runs : int
        Validation runs per grid point.
    """

    baseline: str
    options: dict = field(hash=False)
    validation_score: float
    grid: tuple = field(hash=False)
    n_runs: int

    def as_row(self) -> dict:
        """The board's view (``build_board(tuning=...)``): options, score, grid size."""
        return {
            "options": dict(self.options),
            "validation_score": self.validation_score,
            "grid_size": len(self.grid),
        }


def tuned_baselines(task: Task, available) -> list[str]:
    """The task's tuned baselines that apply to its env (``available(env_id)``), in the
    order the task declares them; a tuned name that does not apply raises TaskError."""
    names = set(available(task.env_id))
    missing = [b for b in task.tuning if b not in names]
    if missing:
        raise TaskError(
            f"tasks.{task.name}.tuning: {missing} are not baselines of "
            f"{task.env_id} (its baselines: {sorted(names)})"
        )
    return list(task.tuning)


def _prior_options(task: Task, baseline: str) -> dict:
    """``{"prior": ...}`` for the task's equal-prior baselines (bench passes the declared
    prior to them, :func:`vibrogym.tasks.jobs.task_jobs`), else ``{}``."""
    return {"prior": task.prior.as_dict()} if baseline in task.equal_prior_baselines else {}


def validation_jobs(task: Task, available=None) -> list[Job]:
    """Every grid point of every tuned baseline, plus the open loop (the score's reference),
    on every validation run of ``task``.

    Parameters
    ----------
    task : Task
    available : callable, optional
        ``available(env_id) -> baseline names`` (default: the baseline registry).

    Returns
    -------
    list of Job
        Suite ``<name>-v<version>-validation``; grid point ``options`` of ``lqg`` is
        labelled :func:`grid_label` ``("lqg", options)``. Empty when the task tunes nothing.
    """
    from vibrogym import baselines

    available = baselines.available if available is None else available
    specs = [
        ControllerSpec(
            label=grid_label(b, point), baseline=b, options={**point, **_prior_options(task, b)}
        )
        for b in tuned_baselines(task, available)
        for point in task.tuning_grid(b)
    ]
    if not specs:
        return []
    specs.insert(0, ControllerSpec(label="open_loop", baseline="open_loop"))
    return expand(task.suite("validation", controllers=specs), available=available)


def _scores(task: Task, store, jobs: list[Job]) -> dict[str, dict[tuple, float]]:
    """Label -> {(scenario, seed): primary score} of the stored runs of ``jobs`` (matched
    by job key, so runs of an earlier grid never count); a failed run scores ``inf`` (a
    design that cannot be made or does not run is out of the selection)."""
    stored = {r.key: r for r in store.rows(suite=task.suite(split="validation").name, status=None)}
    cost: defaultdict[str, dict[tuple, float]] = defaultdict(dict)
    for job in jobs:
        r = stored.get(job.key)
        if r is not None:
            cost[job.controller][(job.scenario, job.seed)] = (
                float(r.metrics["lq_cost"]) if r.status == "done" else math.inf
            )
    if task.primary_score == "lq_cost":
        return cost
    ol = cost.get("open_loop", {})
    return {lab: {k: j / ol[k] for k, j in runs.items() if k in ol} for lab, runs in cost.items()}


def select(task: Task, store, available=None) -> dict[str, Selection]:
    """Select each tuned baseline's options from the validation runs in ``store``.

    Parameters
    ----------
    task : Task
    store : vibrogym.evaluation.store.ResultStore
        Holding the finished :func:`validation_jobs` of ``task``.
    available : callable, optional
        As in :func:`validation_jobs`.

    Returns
    -------
    dict
        Baseline -> :class:`Selection`.

    Raises
    ------
    TaskError
        A grid point is missing validation runs (run :func:`validation_jobs` first; the
        open loop's count as missing for every point), or every grid point of a baseline
        failed.
    """
    from vibrogym import baselines

    available = baselines.available if available is None else available
    scores = _scores(task, store, validation_jobs(task, available))
    runs = [(sc.name, s) for sc in task.validation.scenarios for s in task.validation.seeds]
    out = {}
    for b in tuned_baselines(task, available):
        grid = []
        for point in task.tuning_grid(b):
            got = scores.get(grid_label(b, point), {})
            missing = [r for r in runs if r not in got]
            if missing:
                raise TaskError(
                    f"{task.name}: {len(missing)} of {len(runs)} validation runs "
                    f"of {grid_label(b, point)} ({b} {point}) are not in the store; "
                    f"run the validation jobs first (bench --task resumes them)"
                )
            grid.append((point, math.fsum(got[r] for r in runs) / len(runs)))
        finite = [(i, s) for i, (_, s) in enumerate(grid) if math.isfinite(s)]
        if not finite:
            raise TaskError(f"{task.name}: every grid point of {b} scored non-finite on validation")
        best = min(finite, key=lambda t: (t[1], t[0]))[0]  # lowest mean, earlier on ties
        out[b] = Selection(b, dict(grid[best][0]), grid[best][1], tuple(grid), len(runs))
    return out


def selection_summary(selections: dict[str, Selection]) -> list[str]:
    """One line per tuned baseline: the selected options, its validation score and the
    grid's range of scores (for the CLI and the docs)."""
    lines = []
    for b, sel in selections.items():
        opts = ", ".join(f"{k}={v!r}" for k, v in sel.options.items())
        scores = [s for _, s in sel.grid if math.isfinite(s)]
        lines.append(
            f"{b}: {opts} (validation {sel.validation_score:.4g} over {sel.n_runs} "
            f"runs; grid of {len(sel.grid)}: {min(scores):.4g} .. {max(scores):.4g})"
        )
    return lines
