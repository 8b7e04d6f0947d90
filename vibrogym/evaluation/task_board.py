"""The task leaderboard (protocol v2): per task, one row per controller family.

Each row aggregates *runs*: training seeds (agents labelled ``<family>.s<seed>``,
:func:`vibrogym.agents.submission.split_label`; a baseline's design is deterministic, one
"training seed") x evaluation seeds x the task's test scenarios. An agent row is one
submission (:mod:`vibrogym.agents.submission`): a bundled reference family (``ppo``) or a
user's ``<name>+<recipe digest>``, never both; an agent trained on another task than the
board's gets a note. Per run:

* ``score``: the task's primary score (:data:`vibrogym.tasks.spec.PRIMARY_SCORES`), e.g.
  ``cost_ratio`` = LQ cost / the open loop's LQ cost on the same scenario and seed;
* ``normalised``: ``(J_open - J) / (J_open - J_bound)`` on the same scenario and seed, with
  the task's ``normalise_by`` bound: 0 = open loop, 1 = the bound;
* the stored actuator metrics ``u_peak`` (peak applied command, physical units, max over
  actuators) and ``u_saturated_fraction`` (fraction of samples with any actuator at its
  limit) of :func:`vibrogym.scoring.metrics.episode_metrics`.

Statistics (:mod:`vibrogym.evaluation.statistics`), by the unit of replication, the
training seed: the IQM of the score and of the normalised score with the 95 % hierarchical
bootstrap CI (:func:`~vibrogym.evaluation.statistics.hierarchical_iqm_ci`: training seeds,
then runs, stratified by test scenario; one seed = the stratified bootstrap over runs), the
probability of improvement over the task's ``reference`` at the seed level
(:func:`~vibrogym.evaluation.statistics.seed_probability_of_improvement`), the rank by
the primary score with ties (overlapping CIs) marked. Also per row: the training-seed
count, the fewest env steps any of its agents trained for, the peak command (max over its
runs), the saturated fraction (mean over its runs), the IQM per scenario.

Rows by information (:func:`vibrogym.evaluation.html_report.controller_kind`), each table
ranked within itself only:

* the **main** table: bounds first (listed in the task's ``bounds``, or registered with
  ``kind="bound"``; never ranked), then the ranked ordinary rows: the reference, classical
  designs (tuned on the validation split where the caller says so, ``tuning``), the
  as-published classical designs (``<design>.published``) and the learned agents trained
  to at least the task's smallest budget;
* **gradient**: agents trained on the simulator's gradients (``agent.json["algo"]`` in
  :data:`~vibrogym.evaluation.html_report.GRADIENT_ALGOS`), ranked among themselves;
* **below budget**: agent rows of which some agent trained for fewer env steps than
  ``min(task.budgets)`` (or whose ``agent.json`` cannot be read, so the budget cannot be
  checked), never ranked.

An agent row whose ``checks.json`` reports a failure (:func:`agent_flags`) is listed,
marked flagged, and gets no rank. :func:`headline` states per task who wins from these
numbers alone.
"""

from __future__ import annotations

import csv
import io
import json
import math
import numbers
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from vibrogym.agents.directory import agent_metadata, read_agent_json, resolve_agent_path
from vibrogym.agents.submission import agent_row
from vibrogym.errors import OptionError, ParameterError
from vibrogym.evaluation import html_report as H
from vibrogym.evaluation import produced_by
from vibrogym.evaluation import markdown as md
from vibrogym.evaluation import statistics as st
from vibrogym.evaluation.html_report import controller_kind
from vibrogym.evaluation.leaderboard import replaced_note, superseded
from vibrogym.evaluation.provenance import unverified_note
from vibrogym.evaluation.store import DamagedRow, ResultRow, StoreError
from vibrogym.evaluation.suites import Scenario, Suite

__all__ = [
    "CLASSICAL_KINDS",
    "RECORD_COLUMNS",
    "Row",
    "TABLES",
    "TaskBoard",
    "agent_flags",
    "build_board",
    "cells",
    "columns",
    "headline",
    "row_record",
    "to_csv",
    "to_html",
    "to_markdown",
]

#: Training seeds the protocol asks of every learned row; fewer get a note on the board.
MIN_TRAIN_SEEDS = 5

#: The tables of a task's section, in page order: key -> title (None: the main table;
#: ``{budget}``: the task's smallest budget).
TABLES = {
    "main": None,
    "gradient": "Trained on simulator gradients: ranked among themselves, never against the rest",
    "below_budget": "Below the declared budget (fewer than {budget} env steps, or no "
    "readable agent.json): never ranked",
}

#: Kinds of the ordinary classical rows that the headline compares agents with.
CLASSICAL_KINDS = ("reference", "classical", "published")

#: Keys of a ``tuning`` entry of :func:`build_board`.
TUNING_KEYS = ("options", "validation_score", "grid_size")


class BoardSplit(Protocol):
    """What a board reads of a task's split (:class:`vibrogym.tasks.spec.Split`)."""

    @property
    def seeds(self) -> tuple[int, ...]: ...
    @property
    def scenarios(self) -> tuple[Scenario, ...]: ...


class BoardTask(Protocol):
    """What a board reads of its task (a :class:`vibrogym.tasks.Task`, passed in rather
    than imported: the tasks layer sits above evaluation)."""

    @property
    def name(self) -> str: ...
    @property
    def version(self) -> int: ...
    @property
    def description(self) -> str: ...
    @property
    def env_id(self) -> str: ...
    @property
    def env_kwargs(self) -> dict: ...
    @property
    def primary_score(self) -> str: ...
    @property
    def primary_score_description(self) -> str: ...
    @property
    def lower_is_better(self) -> bool: ...
    @property
    def reference(self) -> str: ...
    @property
    def equal_prior_baselines(self) -> tuple[str, ...]: ...
    @property
    def bounds(self) -> tuple[str, ...]: ...
    @property
    def normalise_by(self) -> str | None: ...
    @property
    def budgets(self) -> tuple[int, ...]: ...
    @property
    def suite_name(self) -> str: ...
    def split(self, name: str) -> BoardSplit: ...
    def suite(self, split: str = "test", controllers=None) -> Suite: ...
    def training_note(self, label: str, trained_on: str | None) -> str | None: ...


@dataclass
class Row:
    """One controller family on one task."""

    name: str
    kind: str  # a key of html_report.KINDS
    train_seeds: tuple
    score: st.Aggregate  # of the primary score (every row has runs)
    normalised: st.Aggregate | None = None
    p_improvement: float = math.nan
    rank: int | None = None
    tied_with: tuple = ()
    runs: dict = field(default_factory=dict)  # scenario -> {training seed: list of scores}
    agents: dict = field(default_factory=dict)  # label -> agent directory (agent rows)
    flags: list = field(default_factory=list)  # agent checks failed (:func:`agent_flags`)
    table: str = "main"  # a key of TABLES
    num_timesteps: int | None = None  # fewest env steps any of its agents trained for
    per_scenario: dict = field(default_factory=dict)  # scenario -> IQM of the score
    u_peak: float = math.nan  # peak applied command, max over the runs
    saturated: float = math.nan  # fraction of samples with an actuator at its limit, mean
    tuning: dict | None = None  # the validated ``tuning`` entry of this row


@dataclass
class TaskBoard:
    """The rows of one task, table by table (:data:`TABLES`), bounds first, then by rank."""

    task: BoardTask
    rows: list
    notes: list = field(default_factory=list)
    keys: dict = field(default_factory=dict)  # label -> {(scenario, seed): job key}
    with_series: set = field(default_factory=set)  # job keys with stored time series
    env_kwargs: dict = field(default_factory=dict)  # of the stored jobs (for output labels)
    split: str = "test"  # the split whose runs the rows aggregate ("test" or "validation")
    plugins: dict = field(default_factory=dict)  # label -> plugin provenance (.produced_by)

    @property
    def scenarios(self) -> tuple:
        """The scenarios of the board's split (:attr:`Task.test` or :attr:`Task.validation`)."""
        return self.task.split(self.split).scenarios

    @property
    def seeds(self) -> tuple:
        """The evaluation seeds of the board's split."""
        return self.task.split(self.split).seeds


def _check_tuning(tuning) -> dict:
    """``tuning`` (label -> ``{"options", "validation_score", "grid_size"}``) checked."""
    if tuning is None:
        return {}
    if not isinstance(tuning, Mapping):
        raise ParameterError(
            f"tuning: {type(tuning).__name__} is not a mapping label -> "
            f"{{{', '.join(map(repr, TUNING_KEYS))}}}"
        )
    out = {}
    for label, entry in tuning.items():
        where = f"tuning[{label!r}]"
        if not isinstance(entry, Mapping):
            raise ParameterError(
                f"{where}: {entry!r} is not a mapping with the keys {list(TUNING_KEYS)}"
            )
        if set(entry) - set(TUNING_KEYS):
            raise OptionError(
                f"{where}: unknown keys {sorted(set(entry) - set(TUNING_KEYS))};"
                f" allowed: {list(TUNING_KEYS)}"
            )
        if set(TUNING_KEYS) - set(entry):
            raise ParameterError(f"{where}: lacks {sorted(set(TUNING_KEYS) - set(entry))}")
        options, score, size = (entry[k] for k in TUNING_KEYS)
        if not isinstance(options, Mapping):
            raise ParameterError(f"{where}.options: {options!r} is not a mapping name -> value")
        if (
            not isinstance(score, numbers.Real)
            or isinstance(score, bool)
            or not math.isfinite(score)
        ):
            raise ParameterError(f"{where}.validation_score: {score!r} is not a finite number")
        if not isinstance(size, numbers.Integral) or isinstance(size, bool) or size < 1:
            raise ParameterError(
                f"{where}.grid_size: {size!r} is outside the allowed range of integers [1, inf)"
            )
        out[label] = {
            "options": dict(options),
            "validation_score": float(score),
            "grid_size": int(size),
        }
    return out


def build_board(
    store,
    task: BoardTask,
    *,
    tuning: Mapping | None = None,
    n_resamples: int = st.N_RESAMPLES,
    seed: int = 0,
    split: str = "test",
) -> TaskBoard:
    """Aggregate ``store``'s finished jobs of ``task``'s test split into a :class:`TaskBoard`.

    Parameters
    ----------
    store : ResultStore
        The results (:class:`vibrogym.evaluation.store.ResultStore`).
    task : Task
        The task (:func:`vibrogym.tasks.load_task`).
    tuning : mapping, optional
        Label -> ``{"options": {name: value}, "validation_score": float, "grid_size": int}``:
        the options selected for a classical row on the validation split, its validation
        score and the number of settings tried; shown beside the row. None: no tuning shown.
    n_resamples, seed : int
        Bootstrap resamples and seed (:func:`~vibrogym.evaluation.statistics.hierarchical_iqm_ci`).
    split : {"test", "validation"}
        The split whose runs are aggregated (suite ``task.suite(split).name``; the official
        board is the test split's; ``vibrogym evaluate --split validation`` shows the other).

    Returns
    -------
    TaskBoard
        Stale jobs (of an earlier definition of the task, :meth:`ResultStore.stale_keys`)
        and damaged rows are left out, each with a note.
    """
    tuning = _check_tuning(tuning)
    task.split(split)  # a split the task does not have: its TaskError
    board = TaskBoard(task, [], split=split)
    families, family_agents, actuator = _collect(store, task, board)
    open_loop = families.get("open_loop", {}).get(None, {})
    bound = families.get(task.normalise_by, {}).get(None, {}) if task.normalise_by else {}
    if not open_loop:
        board.notes.append("no open-loop runs: scores and normalised scores need them")
    if task.normalise_by and not bound:
        board.notes.append(f"bound {task.normalise_by!r} has no runs: no normalised score")
    scored = {
        family: _scores(task, runs, open_loop, bound) for family, runs in sorted(families.items())
    }
    for family, (score, norm) in scored.items():
        if not score:
            continue
        agents = family_agents.get(family, {})
        metas = {lab: agent_metadata(resolve_agent_path(p)) for lab, p in agents.items()}
        references = ("open_loop", task.reference, *task.equal_prior_baselines)
        row = Row(
            family,
            controller_kind(
                family,
                bool(agents),
                task.bounds,
                references,
                [m.get("algo") for m in metas.values()],
            ),
            tuple(sorted(families[family], key=str)),
            st.hierarchical_aggregate(score, n_resamples=n_resamples, seed=seed),
            runs=score,
            agents=agents,
            tuning=tuning.get(family),
        )
        if norm:
            row.normalised = st.hierarchical_aggregate(norm, n_resamples=n_resamples, seed=seed)
        row.per_scenario = {sc: st.iqm(per) for sc, per in score.items()}
        peak, saturated = np.array(actuator[family], dtype=float).reshape(-1, 2).T
        row.u_peak, row.saturated = _over_runs(peak, np.max), _over_runs(saturated, np.mean)
        if agents:
            _learned(board, row, metas, min(task.budgets))
        board.rows.append(row)
    board.notes += [
        f"tuning of {label!r}: no such row on this board"
        for label in sorted(set(tuning) - {r.name for r in board.rows})
    ]
    ref = scored.get(task.reference, ({}, {}))[0]
    if not ref:
        board.notes.append(f"reference {task.reference!r} has no runs: no P(improvement)")
    for row in board.rows:
        if ref and row.name != task.reference:
            row.p_improvement = st.seed_probability_of_improvement(
                row.runs, ref, task.lower_is_better
            )
    _rank(board)
    return board


def _collect(store, task: BoardTask, board: TaskBoard) -> tuple[dict, dict, dict]:
    """Read ``store``'s finished test jobs of ``task`` (noting stale and damaged ones on
    ``board``, filling its job keys): ``families`` (family -> {training seed ->
    {(scenario, seed): lq_cost}}, the seed None for a baseline), ``family_agents``
    (family -> {label: agent directory}) and ``actuator`` (family -> [(u_peak,
    u_saturated_fraction)] per run, NaN where not stored)."""
    damaged: list[DamagedRow] = []
    suite = task.suite_name if board.split == "test" else task.suite(board.split).name
    rows, replaced = superseded(store.rows(suite=suite, status="done", damaged=damaged))
    if replaced:
        board.notes.append(replaced_note(replaced))
    stale = store.stale_keys(suite)
    # label -> {(scenario, seed): row}
    runs: defaultdict[str, dict[tuple, ResultRow]] = defaultdict(dict)
    agents: dict[str, str] = {}  # label -> agent directory
    for r in rows:
        if r.key in stale:
            continue
        runs[r.controller][(r.scenario, r.seed)] = r
        produced_by.collect(board.plugins, r)
        board.keys.setdefault(r.controller, {})[(r.scenario, r.seed)] = r.key
        board.env_kwargs = r.config.get("env_kwargs") or {}
        if r.has_series:
            board.with_series.add(r.key)
        if (r.config.get("controller") or {}).get("agent"):
            agents[r.controller] = r.config["controller"]["agent"]
    if stale:
        board.notes.append(f"{len(stale)} stale jobs (of an earlier task definition) left out")
    board.notes += [f"left out {d}" for d in damaged]
    current = [r for r in rows if r.key not in stale]
    if (note := unverified_note(current)) is not None:
        board.notes.append(note)
    families: defaultdict[str, defaultdict[int | None, dict[tuple, float]]] = defaultdict(
        lambda: defaultdict(dict)
    )
    family_agents: defaultdict[str, dict[str, str]] = defaultdict(dict)
    actuator: defaultdict[str, list[tuple[float, float]]] = defaultdict(list)
    for label, by_run in runs.items():
        family, tseed = agent_row(label, agents[label]) if label in agents else (label, None)
        if label in agents:
            family_agents[family][label] = agents[label]
        for key, r in by_run.items():
            families[family][tseed][key] = float(r.metrics["lq_cost"])
            actuator[family].append(
                (r.metrics.get("u_peak", math.nan), r.metrics.get("u_saturated_fraction", math.nan))
            )
    return families, family_agents, actuator


def _over_runs(values: np.ndarray, reduce) -> float:
    """``reduce`` of the finite ``values`` (the runs that store the metric); NaN if none."""
    v = values[np.isfinite(values)]
    return float(reduce(v)) if v.size else math.nan


def _scores(task: BoardTask, runs: dict, open_loop: dict, bound: dict) -> tuple[dict, dict]:
    """A family's runs (``{train seed: {(scenario, seed): lq_cost}}``) as the primary score
    and the normalised score, each ``{scenario: {train seed: [runs]}}``."""
    score: defaultdict[str, defaultdict[int | None, list[float]]] = defaultdict(
        lambda: defaultdict(list)
    )
    norm: defaultdict[str, defaultdict[int | None, list[float]]] = defaultdict(
        lambda: defaultdict(list)
    )
    flat = sorted(
        ((t, sc, s, j) for t, by_run in runs.items() for (sc, s), j in by_run.items()),
        key=lambda run: str(run[:3]),
    )
    for tseed, sc, s, j in flat:
        j_open = open_loop.get((sc, s))
        if task.primary_score == "lq_cost":
            score[sc][tseed].append(j)
        elif j_open:
            score[sc][tseed].append(j / j_open)
        j_bound = bound.get((sc, s))
        if j_open is not None and j_bound is not None and j_open != j_bound:
            norm[sc][tseed].append((j_open - j) / (j_open - j_bound))
    return ({sc: dict(v) for sc, v in score.items()}, {sc: dict(v) for sc, v in norm.items()})


def _learned(board: TaskBoard, row: Row, metas: dict, min_budget: int) -> None:
    """A learned row's flags, training budget and table, with their notes."""
    row.flags, unchecked = agent_flags(row.agents)
    board.notes += [f"{row.name}: {f}" for f in row.flags + unchecked]
    trained_on = {
        (m.get("evaluation") or {}).get("task") if isinstance(m.get("evaluation"), dict) else None
        for m in metas.values()
    }
    board.notes += [
        n for t in sorted(trained_on, key=str) if (n := board.task.training_note(row.name, t))
    ]
    steps = {lab: m.get("num_timesteps") for lab, m in metas.items()}
    unknown = sorted(
        lab
        for lab, n in steps.items()
        if isinstance(n, bool) or not isinstance(n, numbers.Real) or not math.isfinite(n)
    )
    known = [n for lab, n in steps.items() if lab not in unknown]
    fewest = None if unknown else int(min(known))
    row.num_timesteps = fewest
    if unknown:
        board.notes.append(
            f"{row.name}: {', '.join(unknown)}: no readable agent.json "
            f"(num_timesteps): the training budget cannot be checked"
        )
    if fewest is None or fewest < min_budget:  # (None: unknown)
        row.table = "below_budget"
    elif row.kind == "gradient":
        row.table = "gradient"
    if len(row.train_seeds) < MIN_TRAIN_SEEDS:
        board.notes.append(
            f"{row.name}: {len(row.train_seeds)} training seed(s), the "
            f"protocol asks >= {MIN_TRAIN_SEEDS}"
        )


def _rank(board: TaskBoard) -> None:
    """Rank the main and gradient tables each among themselves (bounds, flagged rows and
    the below-budget table unranked) and sort the rows for display."""
    task = board.task
    for table in ("main", "gradient"):
        ranked = {
            r.name: r.score
            for r in board.rows
            if r.table == table and r.kind != "bound" and not r.flags
        }
        order = {n: (rk, tied) for n, rk, tied in st.rank(ranked, task.lower_is_better)}
        for row in board.rows:
            if row.table == table and row.name in order:
                row.rank, row.tied_with = order[row.name]
    sign = 1.0 if task.lower_is_better else -1.0
    tables = list(TABLES)
    # rows of one rank (IQMs equal to rounding, statistics.IQM_TIE_RTOL) by name
    board.rows.sort(
        key=lambda r: (
            tables.index(r.table),
            r.kind != "bound",
            r.rank is None,
            r.rank or 0,
            0.0 if r.rank else sign * r.score.iqm,
            r.name,
        )
    )


def agent_flags(agents: dict) -> tuple[list[str], list[str]]:
    """What the agents' ``checks.json`` (:func:`vibrogym.agents.checks.check_agent`, written
    when an agent is shipped) says against them: ``(flags, unchecked)``, one flag per failed
    check (destabilises over the long horizon, more than the tolerance at rest) and a note
    naming the agents that were never checked (no readable ``checks.json``)."""
    from vibrogym.agents.checks import CHECKS_FILE

    out, unchecked = [], []
    for label, path in sorted(agents.items()):
        checks = read_agent_json(Path(resolve_agent_path(path), CHECKS_FILE))
        if not isinstance(checks, dict):
            unchecked.append(label)
            continue
        out += [
            f"{label} {reason}" for reason in checks.get("reasons", []) if isinstance(reason, str)
        ]
    note = (
        [f"{', '.join(unchecked)}: no {CHECKS_FILE} (at-rest action and long horizon not checked)"]
        if unchecked
        else []
    )
    return out, note


# --------------------------------------------------------------------------- the headline
def _best(board: TaskBoard, kinds, table: str = "main") -> Row | None:
    """The best-ranked row of ``kinds`` in ``table`` (not the open loop); flagged rows have
    no rank and so never count."""
    ranked = [
        r
        for r in board.rows
        if r.kind in kinds and r.table == table and r.rank is not None and r.name != "open_loop"
    ]
    return min(ranked, key=lambda r: (r.rank, r.name), default=None)


def _seeds(n: int) -> str:
    return f"{n} training seed{'s' if n != 1 else ''}"


def _described(board: TaskBoard, row: Row) -> str:
    """``"ppo (cost_ratio IQM 0.15 [0.12, 0.18], 5 training seeds)"``."""
    a = row.score
    return (
        f"{row.name} ({board.task.primary_score} IQM {H.fmt_ci(a.iqm, a.low, a.high)}, "
        f"{_seeds(len(row.train_seeds))})"
    )


def headline(boards: list[TaskBoard]) -> list[str]:
    """One sentence per task saying who wins, from the boards' numbers only.

    The best ranked ordinary classical row (kinds :data:`CLASSICAL_KINDS`, not the open
    loop) against the best ranked agent of the main table (so unflagged and trained to at
    least the task's smallest budget), by the primary score's IQM and 95 % CI: "a learned
    agent wins" when the agent's CI lies entirely on the better side of the classical
    row's (below it for costs), "classical wins" in the mirror case, else "no significant
    difference". A row without a CI counts as its point. Rows trained on simulator
    gradients, bounds and the below-budget table take no part.
    """
    out = []
    for b in boards:
        name = f"{b.task.name}-v{b.task.version}"
        classical, agent = _best(b, CLASSICAL_KINDS), _best(b, ("agent",))
        if classical is None:
            out.append(f"{name}: no ranked classical row in this store, no comparison.")
            continue
        if agent is None:
            left_out = [
                f"{r.name} ({'flagged' if r.flags else 'below the budget'})"
                for r in b.rows
                if r.kind == "agent"
            ]
            out.append(
                f"{name}: no agent row qualifies (ranked, unflagged, trained for at "
                f"least {min(b.task.budgets)} env steps"
                + (f"; left out: {', '.join(left_out)}" if left_out else "")
                + f"); the best classical row is {_described(b, classical)}."
            )
            continue
        (a_lo, a_hi), (c_lo, c_hi) = agent.score.interval, classical.score.interval
        agent_better, classical_better = (
            (a_hi < c_lo, c_hi < a_lo) if b.task.lower_is_better else (a_lo > c_hi, c_lo > a_hi)
        )
        if agent_better:
            out.append(
                f"{name}: a learned agent wins: {_described(b, agent)} beats "
                f"{_described(b, classical)}; the 95 % CIs do not overlap."
            )
        elif classical_better:
            out.append(
                f"{name}: classical wins: {_described(b, classical)} beats "
                f"{_described(b, agent)}; the 95 % CIs do not overlap."
            )
        else:
            out.append(
                f"{name}: no significant difference between {_described(b, agent)} "
                f"and {_described(b, classical)}: the 95 % CIs overlap."
            )
    return out


# --------------------------------------------------------------------------- rendering
def columns(board: TaskBoard) -> list[str]:
    """Column titles of a task's tables (the same for each of :data:`TABLES`)."""
    return [
        "rank",
        "controller",
        "kind",
        "seeds",
        "runs",
        "train steps",
        f"{board.task.primary_score} IQM [95% CI]",
        "normalised IQM [95% CI]",
        f"P(better than {board.task.reference})",
        "peak command",
        "saturated (%)",
    ]


def _ci(a: st.Aggregate | None) -> str:
    return "-" if a is None else H.fmt_ci(a.iqm, a.low, a.high)


def _rank_cell(row: Row) -> str:
    if row.kind == "bound":
        return "bound"
    if row.rank is None:
        return "-"
    tie = f" (tie: {', '.join(map(str, row.tied_with))})" if row.tied_with else ""
    return f"{row.rank}{tie}"


def _number(x: float, fmt: str) -> str:
    return "-" if not math.isfinite(x) else format(x, fmt)


def cells(board: TaskBoard, row: Row) -> list[str]:
    """A row's cells under :func:`columns`, formatted as on the board."""
    kind = f"{row.kind} (flagged)" if row.flags else row.kind
    return [
        _rank_cell(row),
        row.name,
        kind,
        str(len(row.train_seeds)),
        str(row.score.n_runs),
        "-" if row.num_timesteps is None else str(row.num_timesteps),
        _ci(row.score),
        _ci(row.normalised),
        _number(row.p_improvement, ".2f"),
        _number(row.u_peak, ".4g"),
        _number(100 * row.saturated, ".3g"),
    ]


def _scenario_names(board: TaskBoard) -> list[str]:
    """The test scenarios in the task's order, then any other stored one."""
    names = [s.name for s in board.scenarios]
    return names + sorted({sc for r in board.rows for sc in r.per_scenario} - set(names))


def _tables(board: TaskBoard) -> list[tuple[str | None, list[str], list[list[str]], list]]:
    """The tables of a task's section, as ``(title or None, columns, cells, rows)``: the
    main table, the gradient and below-budget tables where they have rows, the options
    selected on validation where given, and the scores per scenario."""
    out = []
    for key, title in TABLES.items():
        rows = [r for r in board.rows if r.table == key]
        if rows:
            out.append(
                (
                    title and title.format(budget=min(board.task.budgets)),
                    columns(board),
                    [cells(board, r) for r in rows],
                    rows,
                )
            )
    tuned = [r for r in board.rows if r.tuning]
    if tuned:
        out.append(
            (
                "Selected on the validation split",
                ["controller", "selected options", "validation score", "grid size"],
                [
                    [
                        r.name,
                        ", ".join(f"{k}={v}" for k, v in sorted(r.tuning["options"].items()))
                        or "(defaults)",
                        f"{r.tuning['validation_score']:.4g}",
                        str(r.tuning["grid_size"]),
                    ]
                    for r in tuned
                ],
                tuned,
            )
        )
    if board.rows:
        names = _scenario_names(board)
        out.append(
            (
                f"Per scenario: {board.task.primary_score} IQM",
                ["controller", "kind"] + names,
                [
                    [r.name, r.kind]
                    + [_number(r.per_scenario.get(n, math.nan), ".4g") for n in names]
                    for r in board.rows
                ],
                board.rows,
            )
        )
    return out


def _header(board: TaskBoard) -> list[str]:
    t = board.task
    lines = [
        f"{t.description}",
        f"env `{t.env_id}` {t.env_kwargs or ''}; {board.split} split: "
        f"{len(board.scenarios)} scenarios ({', '.join(s.name for s in board.scenarios)})"
        f" x {len(board.seeds)} evaluation seeds; score: `{t.primary_score}` "
        f"({t.primary_score_description}; "
        f"{'lower' if t.lower_is_better else 'higher'} is better); normalised: "
        + (
            f"open loop = 0, `{t.normalise_by}` = 1"
            if t.normalise_by
            else "none (the task declares no bound)"
        )
        + f"; 95 % CIs: hierarchical bootstrap (training seeds, then runs, by scenario); "
        f"P(better than `{t.reference}`) over training seeds' mean scores; peak "
        f"command: the largest applied command of the row's runs (V or A); "
        f"saturated: mean share of samples with an actuator at its limit.",
        produced_by.line(board.plugins),
    ]
    return lines


def to_markdown(boards: list[TaskBoard]) -> str:
    """The :func:`headline`, then one section per task: header lines and its tables
    (:data:`TABLES`, the options selected on validation, the scores per scenario)."""
    if not boards:
        return "(no tasks)\n"
    parts = ["Headline (generated from the boards' numbers):", ""]
    parts += [f"- {line}" for line in headline(boards)] + [""]
    for b in boards:
        parts.append(f"### {b.task.name} (v{b.task.version})\n")
        parts += [f"{md.cell(line)}  " for line in _header(b)]  # plugin names: the store's
        parts.append("")
        for title, cols, cells, _ in _tables(b):
            if title:
                parts += [f"{title}:", ""]
            parts += md.table(cols, cells)
            parts.append("")
        if b.notes:  # below the tables: the board first
            parts += [f"note: {md.cell(n)}  " for n in b.notes] + [""]
    return "\n".join(parts)


#: Columns of :func:`row_record` (and of :func:`to_csv`, before the per-scenario IQMs).
RECORD_COLUMNS = (
    "task",
    "version",
    "split",
    "controller",
    "kind",
    "rank",
    "tied_with",
    "n_runs",
    "n_train_seeds",
    "score",
    "score_iqm",
    "score_low",
    "score_high",
    "score_mean",
    "normalised_iqm",
    "normalised_low",
    "normalised_high",
    "reference",
    "p_improvement",
    "table",
    "flagged",
    "num_timesteps",
    "u_peak",
    "saturated_fraction",
    "selected_options",
    "validation_score",
    "grid_size",
)


def row_record(board: TaskBoard, row: Row) -> dict:
    """One row's numbers, unformatted, keyed by :data:`RECORD_COLUMNS` (None where the row
    has no such number: no normalised score, no rank, no tuning).

    ``score_mean`` is the plain mean of the primary score over all the row's runs (beside
    the IQM); ``saturated_fraction`` a fraction (not %); ``selected_options`` a dict (None
    without tuning); ``tied_with`` a list of ranks. Not-a-number stays ``nan``.
    """
    n, t = row.normalised, row.tuning or {}
    runs = [x for per_seed in row.runs.values() for xs in per_seed.values() for x in xs]
    return {
        "task": board.task.name,
        "version": board.task.version,
        "split": board.split,
        "controller": row.name,
        "kind": row.kind,
        "rank": row.rank,
        "tied_with": list(row.tied_with),
        "n_runs": row.score.n_runs,
        "n_train_seeds": len(row.train_seeds),
        "score": board.task.primary_score,
        "score_iqm": row.score.iqm,
        "score_low": row.score.low,
        "score_high": row.score.high,
        "score_mean": float(np.mean(runs)) if runs else math.nan,
        "normalised_iqm": n.iqm if n else None,
        "normalised_low": n.low if n else None,
        "normalised_high": n.high if n else None,
        "reference": board.task.reference,
        "p_improvement": row.p_improvement,
        "table": row.table,
        "flagged": bool(row.flags),
        "num_timesteps": row.num_timesteps,
        "u_peak": row.u_peak,
        "saturated_fraction": row.saturated,
        "selected_options": dict(t["options"]) if t else None,
        "validation_score": t.get("validation_score"),
        "grid_size": t.get("grid_size"),
    }


def _csv_cell(value) -> str:
    """A :func:`row_record` value as a CSV cell: floats by ``repr`` (exact), booleans 0/1,
    None empty, lists space-separated, dicts as sorted JSON."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return " ".join(map(str, value))
    if isinstance(value, dict):
        return json.dumps(value, sort_keys=True, default=str)
    return str(value)


def to_csv(boards: list[TaskBoard]) -> str:
    """One line per (task, row) with the numbers unformatted: :func:`row_record`'s columns,
    then one ``score_iqm[<scenario>]`` column per scenario of any of the boards (empty
    where the task has no such scenario).

    ``table`` is a key of :data:`TABLES`; ``saturated_fraction`` a fraction (not %);
    ``selected_options`` JSON (empty without tuning).
    """
    scenarios = list(dict.fromkeys(n for b in boards for n in _scenario_names(b)))
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(list(RECORD_COLUMNS) + [f"score_iqm[{n}]" for n in scenarios])
    for b in boards:
        for r in b.rows:
            record = row_record(b, r)
            w.writerow(
                [_csv_cell(record[k]) for k in RECORD_COLUMNS]
                + [repr(r.per_scenario[s]) if s in r.per_scenario else "" for s in scenarios]
            )
    return buf.getvalue()


def _summary_cell(board: TaskBoard, row: Row | None, with_name: bool = True) -> str:
    if row is None:
        return "-"
    agg = row.normalised or row.score
    value = H.fmt_ci(agg.iqm, agg.low, agg.high)
    return f"{row.name}: {value}" if with_name else value


def _summary(boards: list[TaskBoard]) -> str:
    """The headline, then one line per task: best classical row, the reference, best agent
    (as in :func:`headline`: ranked in the main table, so unflagged and at budget)."""
    rows = []
    for b in boards:
        ref = next((r for r in b.rows if r.name == b.task.reference), None)
        a = H.anchor("task", b.task.name)
        link = (f"<a href='#{a}'>{H.esc(b.task.name)}</a>",)
        if not b.rows:
            rows.append([link, "-", "no runs in this store", "-", "-"])
            continue
        rows.append(
            [
                link,
                "normalised" if b.task.normalise_by else b.task.primary_score,
                _summary_cell(b, _best(b, CLASSICAL_KINDS)),
                _summary_cell(b, ref, with_name=False),
                _summary_cell(b, _best(b, ("agent",))),
            ]
        )
    cols = [
        "task",
        "score shown",
        "best controller IQM [95% CI]",
        "nominal LQG (reference) IQM [95% CI]",
        "best agent IQM [95% CI]",
    ]
    lines = "".join(f"<li>{H.esc(line)}</li>" for line in headline(boards))
    return (
        f"<ul class='headline'>{lines}</ul>"
        + H.table(cols, rows, css_class="summary", name_col=0)
        + "<p class='note'>"
        "normalised: open loop = 0, the task's bound = 1 (higher is better); tasks "
        "without a bound show their primary score. Best agent: ranked in the main table "
        "(unflagged, trained to the declared budget, not on simulator gradients).</p>"
    )


def _responses(board: TaskBoard, store) -> str:
    """Open loop, reference, best controller and best agent on the first stored test run."""
    keys = board.keys
    picks = [board.task.reference] + [
        r.name for r in (_best(board, ("classical", "published")),) if r is not None
    ]
    agent = _best(board, ("agent",))
    if agent is not None:
        picks.append(sorted(agent.agents)[0])
    for sc in board.scenarios:
        for seed in board.seeds:
            run = {lab: keys.get(lab, {}).get((sc.name, seed)) for lab in picks}
            run = {lab: k for lab, k in run.items() if k in board.with_series}
            if not run:
                continue
            try:
                series = {lab: store.load_series(k) for lab, k in run.items()}
                first = next(iter(series.values()))
                ol = keys.get("open_loop", {}).get((sc.name, seed))
                y_open = (
                    store.load_series(ol)["outputs"]
                    if ol in board.with_series
                    else first.get("open_loop_outputs")
                )
            except (StoreError, KeyError):  # damaged or incomplete: left out (bench
                continue  # --save-series recomputes damaged series)
            if not all({"outputs", "fs"} <= set(v) for v in series.values()):
                continue  # not what the runner writes
            curves = {} if y_open is None else {"open loop": y_open}
            curves.update({lab: s["outputs"] for lab, s in series.items()})
            labels = H.output_labels(board.task.env_id, board.env_kwargs, first["outputs"].shape[1])
            uri = H.response_chart(
                curves, float(first["fs"]), labels, first.get("mode_freqs_hz", ())
            )
            return f"<h3>Responses: scenario {H.esc(sc.name)}, seed {seed}</h3>" + H.img(
                uri, f"{board.task.name} responses"
            )
    return (
        "<p class='missing'>no time series stored (bench with --save-series for response plots)</p>"
    )


def _section(board: TaskBoard, store) -> str:
    out = [f"<p>{H.esc(line)}</p>" for line in _header(board)]
    if not board.rows:
        return "\n".join(
            out
            + [
                f"<p class='missing'>no finished runs of this task in the "
                f"store (`vibrogym bench --task {H.esc(board.task.name)}`)</p>",
                _notes_html(board),
            ]
        )
    for title, cols, cells, rows in _tables(board):
        if title:
            out.append(f"<h3>{H.esc(title)}</h3>")
        css = "task-board" if title is None else "task-detail"
        out.append(
            H.table(
                cols,
                cells,
                [r.kind + (" flagged" if r.flags else "") for r in rows],
                css,
                name_col=1 if cols[0] == "rank" else 0,
            )
        )
    uri = H.score_chart(
        [(r.name, r.kind, r.score.iqm, r.score.low, r.score.high) for r in board.rows],
        f"{board.task.primary_score} IQM, 95 % CI",
        1.0 if board.task.primary_score == "cost_ratio" else None,
    )
    if uri:
        out.append(H.img(uri, f"{board.task.name} scores"))
    if store is not None:
        out.append(_responses(board, store))
    agents = {lab: resolve_agent_path(p) for r in board.rows for lab, p in r.agents.items()}
    out.append(H.learning_section(agents))
    return "\n".join(out + [_notes_html(board)])


def _notes_html(board: TaskBoard) -> str:
    """The board's notes folded into one ``<details>`` element below its tables and plots
    (empty without notes)."""
    if not board.notes:
        return ""
    items = "".join(f"<li>{H.esc(n)}</li>" for n in board.notes)
    return (
        f"<details class='notes'><summary>{len(board.notes)} note"
        f"{'s' if len(board.notes) != 1 else ''} on this board</summary><ul>{items}</ul>"
        f"</details>"
    )


def to_html(boards: list[TaskBoard], store=None, title: str = "vibrogym task leaderboard") -> str:
    """The self-contained page (:mod:`vibrogym.evaluation.html_report`): the headline and a
    summary of every task, contents, then per task its header, tables, log-scale score
    chart, the responses (when ``store`` holds time series) and the agents' learning
    curves."""
    sections = [
        (H.anchor("task", b.task.name), f"{b.task.name} (v{b.task.version})", _section(b, store))
        for b in boards
    ]
    intro = [
        "Rows: bounds first (never ranked), then by rank; 'tie: k' marks rows whose 95 % "
        "CI overlaps rank k's. Agents trained on simulator gradients are ranked among "
        "themselves; agents below the declared budget and flagged agents are not ranked."
    ]
    return H.page(title, intro, _summary(boards), sections)
