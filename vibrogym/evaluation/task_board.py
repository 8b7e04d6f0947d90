"""The task leaderboard (protocol v1): per task, one row per controller family.

Each row aggregates *runs*: training seeds (agents labelled ``<family>.s<seed>``,
:func:`vibrogym.tasks.jobs.split_label`; a baseline's design is deterministic, one
"training seed") x evaluation seeds x the task's test scenarios. Per run:

* ``score``: the task's primary score (:data:`vibrogym.tasks.spec.PRIMARY_SCORES`), e.g.
  ``cost_ratio`` = LQ cost / the open loop's LQ cost on the same scenario and seed;
* ``normalised``: ``(J_open - J) / (J_open - J_bound)`` on the same scenario and seed, with
  the task's ``normalise_by`` bound: 0 = open loop, 1 = the bound.

Columns (:mod:`vibrogym.evaluation.statistics`): the IQM of each with its 95 % stratified
bootstrap CI (strata: the test scenarios), the probability of improvement over the task's
``reference`` (the nominal LQG), and the rank by the primary score with ties (overlapping
CIs) marked. Bounds (listed in the task's ``bounds``, or registered with
``kind="bound"`` in the baseline registry) come first, as bounds: never ranked.
"""

from __future__ import annotations

import csv
import html
import io
import math
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from vibrogym.evaluation import statistics as st

__all__ = ["Row", "TaskBoard", "build_board", "columns", "to_csv", "to_html", "to_markdown"]

#: Training seeds the protocol asks of every learned row; fewer get a note on the board.
MIN_TRAIN_SEEDS = 5


@dataclass
class Row:
    """One controller family on one task."""

    name: str
    kind: str  # "bound", "reference" (open loop, nominal and equal-prior design), "classical", "agent"
    train_seeds: tuple
    score: st.Aggregate | None = None
    normalised: st.Aggregate | None = None
    p_improvement: float = math.nan
    rank: int | None = None
    tied_with: tuple = ()
    runs: dict = field(default_factory=dict)  # scenario -> list of scores


@dataclass
class TaskBoard:
    """The rows of one task, bounds first, then ranked best first."""

    task: object
    rows: list
    notes: list = field(default_factory=list)


def _kind(task, name: str, is_agent: bool) -> str:
    from vibrogym import baselines

    if is_agent:
        return "agent"
    spec = baselines.describe().get(name)  # registry kind "bound" (branch i13b's marker)
    if name in task.bounds or getattr(spec, "kind", "controller") == "bound":
        return "bound"
    if name in ("open_loop", task.reference, task.equal_prior):
        return "reference"
    return "classical"


def build_board(store, task, *, n_resamples: int = st.N_RESAMPLES, seed: int = 0) -> TaskBoard:
    """Aggregate ``store``'s finished jobs of ``task``'s test split into a :class:`TaskBoard`.

    Stale jobs (of an earlier definition of the task, :meth:`ResultStore.stale_keys`) and
    damaged rows are left out, each with a note.
    """
    from vibrogym.tasks.jobs import split_label

    damaged = []
    rows = store.rows(suite=task.suite_name, status="done", damaged=damaged)
    stale = store.stale_keys(task.suite_name)
    cost = defaultdict(dict)  # label -> {(scenario, seed): lq_cost}
    agents = set()
    for r in rows:
        if r.key in stale:
            continue
        cost[r.controller][(r.scenario, r.seed)] = float(r.metrics["lq_cost"])
        if (r.config.get("controller") or {}).get("agent"):
            agents.add(r.controller)
    board = TaskBoard(task, [])
    if stale:
        board.notes.append(f"{len(stale)} stale jobs (of an earlier task definition) left out")
    board.notes += [f"left out {d}" for d in damaged]
    open_loop = cost.get("open_loop", {})
    bound = cost.get(task.normalise_by, {}) if task.normalise_by else {}
    if not open_loop:
        board.notes.append("no open-loop runs: scores and normalised scores need them")
    if task.normalise_by and not bound:
        board.notes.append(f"bound {task.normalise_by!r} has no runs: no normalised score")
    families = defaultdict(dict)  # family -> {(train_seed, scenario, seed): cost}
    kinds = {}
    for label, runs in cost.items():
        family, tseed = split_label(label) if label in agents else (label, None)
        kinds[family] = _kind(task, family, label in agents)
        for (sc, s), j in runs.items():
            families[family][(tseed, sc, s)] = j
    per_family = {}
    for family, runs in sorted(families.items()):
        score, norm = defaultdict(list), defaultdict(list)
        for (_, sc, s), j in sorted(runs.items(), key=lambda kv: str(kv[0])):
            j_open = open_loop.get((sc, s))
            if task.primary_score == "lq_cost":
                score[sc].append(j)
            elif j_open:
                score[sc].append(j / j_open)
            j_bound = bound.get((sc, s))
            if j_open is not None and j_bound is not None and j_open != j_bound:
                norm[sc].append((j_open - j) / (j_open - j_bound))
        per_family[family] = (dict(score), dict(norm))
        if not score:
            continue
        row = Row(family, kinds[family], tuple(sorted({t for t, _, _ in runs}, key=str)),
                  runs=dict(score))
        row.score = st.aggregate(score, n_resamples=n_resamples, seed=seed)
        if norm:
            row.normalised = st.aggregate(norm, n_resamples=n_resamples, seed=seed)
        board.rows.append(row)
        if row.kind == "agent" and len(row.train_seeds) < MIN_TRAIN_SEEDS:
            board.notes.append(f"{family}: {len(row.train_seeds)} training seed(s), the "
                               f"protocol asks >= {MIN_TRAIN_SEEDS}")
    ref = per_family.get(task.reference, ({}, {}))[0]
    if not ref:
        board.notes.append(f"reference {task.reference!r} has no runs: no P(improvement)")
    for row in board.rows:
        if ref and row.name != task.reference:
            row.p_improvement = st.probability_of_improvement(row.runs, ref, task.lower_is_better)
    ranked = {r.name: r.score for r in board.rows if r.kind != "bound"}
    order = {name: (rk, tied) for name, rk, tied in st.rank(ranked, task.lower_is_better)}
    for row in board.rows:
        if row.name in order:
            row.rank, row.tied_with = order[row.name]
    sign = 1.0 if task.lower_is_better else -1.0
    board.rows.sort(key=lambda r: (r.kind != "bound", r.rank or 0, sign * r.score.iqm, r.name))
    return board


# --------------------------------------------------------------------------- rendering
def columns(board: TaskBoard) -> list[str]:
    """Column titles of a task's table."""
    return ["rank", "controller", "kind", "runs", f"{board.task.primary_score} IQM [95% CI]",
            "normalised IQM [95% CI]", f"P(better than {board.task.reference})"]


def _ci(a: st.Aggregate | None) -> str:
    if a is None:
        return "-"
    if math.isnan(a.low):
        return f"{a.iqm:.4g}"
    return f"{a.iqm:.4g} [{a.low:.4g}, {a.high:.4g}]"


def _rank(row: Row) -> str:
    if row.kind == "bound":
        return "bound"
    tie = f" (tie: {', '.join(map(str, row.tied_with))})" if row.tied_with else ""
    return f"{row.rank}{tie}"


def _runs(row: Row) -> str:
    n_train = len(row.train_seeds)
    return f"{row.score.n_runs} ({n_train} training seed{'s' if n_train != 1 else ''})"


def _cells(board: TaskBoard, row: Row) -> list[str]:
    p = "-" if math.isnan(row.p_improvement) else f"{row.p_improvement:.2f}"
    return [_rank(row), row.name, row.kind, _runs(row), _ci(row.score), _ci(row.normalised), p]


def _header(board: TaskBoard) -> list[str]:
    t = board.task
    from vibrogym.tasks.spec import PRIMARY_SCORES

    lines = [f"{t.description}",
             f"env `{t.env_id}` {t.env_kwargs or ''}; test split: "
             f"{len(t.test.scenarios)} scenarios ({', '.join(s.name for s in t.test.scenarios)})"
             f" x {len(t.test.seeds)} evaluation seeds; score: `{t.primary_score}` "
             f"({PRIMARY_SCORES[t.primary_score][0]}; "
             f"{'lower' if t.lower_is_better else 'higher'} is better); normalised: "
             + (f"open loop = 0, `{t.normalise_by}` = 1" if t.normalise_by else
                "none (the task declares no bound)")
             + f"; P(better than `{t.reference}`) over runs."]
    return lines + [f"note: {n}" for n in board.notes]


def to_markdown(boards: list[TaskBoard]) -> str:
    """One section per task: header lines and the table (bounds first, then by rank)."""
    parts = []
    for b in boards:
        parts.append(f"### {b.task.name} (v{b.task.version})\n")
        parts += [f"{line}  " for line in _header(b)]
        parts.append("")
        cols = columns(b)
        parts.append("| " + " | ".join(cols) + " |")
        parts.append("|" + "---|" * len(cols))
        parts += ["| " + " | ".join(_cells(b, r)) + " |" for r in b.rows]
        parts.append("")
    return "\n".join(parts) if parts else "(no tasks)\n"


def to_csv(boards: list[TaskBoard]) -> str:
    """One line per (task, row) with the numbers unformatted."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["task", "version", "controller", "kind", "rank", "tied_with", "n_runs",
                "n_train_seeds", "score", "score_iqm", "score_low", "score_high",
                "normalised_iqm", "normalised_low", "normalised_high", "reference",
                "p_improvement"])
    for b in boards:
        for r in b.rows:
            n = r.normalised
            w.writerow([b.task.name, b.task.version, r.name, r.kind,
                        "" if r.rank is None else r.rank, " ".join(map(str, r.tied_with)),
                        r.score.n_runs, len(r.train_seeds), b.task.primary_score,
                        repr(r.score.iqm), repr(r.score.low), repr(r.score.high),
                        repr(n.iqm) if n else "", repr(n.low) if n else "",
                        repr(n.high) if n else "", b.task.reference, repr(r.p_improvement)])
    return buf.getvalue()


def _chart(board: TaskBoard) -> str | None:
    """Horizontal bars of the score IQM with the CI as error bars (PNG data URI)."""
    from vibrogym.envs.rendering import new_figure
    from vibrogym.evaluation.leaderboard import _png

    rows = [r for r in board.rows if np.isfinite(r.score.iqm)]
    if not rows:
        return None
    height = 80 + 22 * len(rows)  # px: 50 below the axes for the label, 30 above
    fig = new_figure(560, height)
    ax = fig.add_axes([0.3, 50 / height, 0.65, 1 - 80 / height])
    y = np.arange(len(rows))[::-1]
    iqm = np.array([r.score.iqm for r in rows])
    lo = np.array([r.score.iqm - (r.score.low if np.isfinite(r.score.low) else r.score.iqm)
                   for r in rows])
    hi = np.array([(r.score.high if np.isfinite(r.score.high) else r.score.iqm) - r.score.iqm
                   for r in rows])
    colors = ["0.6" if r.kind == "bound" else "tab:blue" for r in rows]
    ax.barh(y, iqm, xerr=[lo, hi], color=colors, alpha=0.85)
    ax.set_yticks(y, [r.name for r in rows], fontsize=8)
    ax.set_xlabel(f"{board.task.primary_score} (IQM, 95 % CI; grey: bounds)")
    return _png(fig)


def to_html(boards: list[TaskBoard], title: str = "vibrogym task leaderboard") -> str:
    """A self-contained HTML page: per task its header, table and an IQM +- CI chart."""
    esc = html.escape
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(title)}</title>",
           "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
           "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}"
           "td:nth-child(2){text-align:left}tr.bound{color:#666;font-style:italic}</style>"
           "</head><body>", f"<h1>{esc(title)}</h1>"]
    for b in boards:
        out.append(f"<h2 id='{esc(b.task.name)}'>{esc(b.task.name)} (v{b.task.version})</h2>")
        out += [f"<p>{esc(line)}</p>" for line in _header(b)]
        out.append("<table class='task-board'><tr>"
                   + "".join(f"<th>{esc(c)}</th>" for c in columns(b)) + "</tr>")
        for r in b.rows:
            out.append(f"<tr class='{esc(r.kind)}'>"
                       + "".join(f"<td>{esc(c)}</td>" for c in _cells(b, r)) + "</tr>")
        out.append("</table>")
        img = _chart(b)
        if img:
            out.append(f"<div><img alt='{esc(b.task.name)} scores' src='{img}'></div>")
    out.append("</body></html>")
    return "\n".join(out)
