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
import io
import math
from collections import defaultdict
from dataclasses import dataclass, field

from vibrogym.evaluation import html_report as H
from vibrogym.evaluation import statistics as st
from vibrogym.evaluation.html_report import controller_kind
from vibrogym.evaluation.suites import resolve_agent_path

__all__ = ["Row", "TaskBoard", "agent_flags", "build_board", "columns", "to_csv", "to_html", "to_markdown"]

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
    agents: dict = field(default_factory=dict)  # label -> agent directory (agent rows)
    flags: list = field(default_factory=list)  # agent checks failed (:func:`agent_flags`)


@dataclass
class TaskBoard:
    """The rows of one task, bounds first, then ranked best first."""

    task: object
    rows: list
    notes: list = field(default_factory=list)
    keys: dict = field(default_factory=dict)  # label -> {(scenario, seed): job key}
    with_series: set = field(default_factory=set)  # job keys with stored time series
    env_kwargs: dict = field(default_factory=dict)  # of the stored jobs (for output labels)


def _kind(task, name: str, is_agent: bool) -> str:
    return controller_kind(name, is_agent, task.bounds,
                           ("open_loop", task.reference, task.equal_prior))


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
    agents = {}  # label -> agent directory
    board = TaskBoard(task, [])
    for r in rows:
        if r.key in stale:
            continue
        cost[r.controller][(r.scenario, r.seed)] = float(r.metrics["lq_cost"])
        board.keys.setdefault(r.controller, {})[(r.scenario, r.seed)] = r.key
        board.env_kwargs = r.config.get("env_kwargs") or {}
        if r.has_series:
            board.with_series.add(r.key)
        if (r.config.get("controller") or {}).get("agent"):
            agents[r.controller] = r.config["controller"]["agent"]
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
    kinds, family_agents = {}, defaultdict(dict)
    for label, runs in cost.items():
        family, tseed = split_label(label) if label in agents else (label, None)
        kinds[family] = _kind(task, family, label in agents)
        if label in agents:
            family_agents[family][label] = agents[label]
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
                  runs=dict(score), agents=family_agents.get(family, {}))
        row.score = st.aggregate(score, n_resamples=n_resamples, seed=seed)
        if norm:
            row.normalised = st.aggregate(norm, n_resamples=n_resamples, seed=seed)
        board.rows.append(row)
        if row.kind == "agent" and len(row.train_seeds) < MIN_TRAIN_SEEDS:
            board.notes.append(f"{family}: {len(row.train_seeds)} training seed(s), the "
                               f"protocol asks >= {MIN_TRAIN_SEEDS}")
        if row.kind == "agent":
            row.flags, unchecked = agent_flags(row.agents)
            board.notes += [f"{family}: {f}" for f in row.flags + unchecked]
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


def agent_flags(agents: dict) -> tuple[list[str], list[str]]:
    """What the agents' ``checks.json`` (:func:`vibrogym.agents.checks.check_agent`, written
    when an agent is shipped) says against them: ``(flags, unchecked)``, one flag per failed
    check (destabilises over the long horizon, more than the tolerance at rest) and a note
    naming the agents that were never checked (no ``checks.json``)."""
    import json
    from pathlib import Path

    from vibrogym.agents.checks import CHECKS_FILE

    out, unchecked = [], []
    for label, path in sorted(agents.items()):
        try:
            checks = json.loads(Path(resolve_agent_path(path), CHECKS_FILE).read_text())
        except (OSError, ValueError):
            unchecked.append(label)
            continue
        if not isinstance(checks, dict):
            unchecked.append(label)
            continue
        out += [f"{label} {reason}" for reason in checks.get("reasons", [])
                if isinstance(reason, str)]
    note = [f"{', '.join(unchecked)}: no {CHECKS_FILE} (at-rest action and long horizon "
            f"not checked)"] if unchecked else []
    return out, note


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
    kind = f"{row.kind} (flagged)" if row.flags else row.kind
    return [_rank(row), row.name, kind, _runs(row), _ci(row.score), _ci(row.normalised), p]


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


def _best(board: TaskBoard, kinds) -> Row | None:
    """The best-ranked row of ``kinds`` (not the open loop)."""
    ranked = [r for r in board.rows if r.kind in kinds and r.rank is not None
              and r.name != "open_loop"]
    return min(ranked, key=lambda r: r.rank, default=None)


def _summary_cell(board: TaskBoard, row: Row | None, with_name: bool = True) -> str:
    if row is None:
        return "-"
    agg = row.normalised or row.score
    value = H.fmt_ci(agg.iqm, agg.low, agg.high)
    return f"{row.name}: {value}" if with_name else value


def _summary(boards: list[TaskBoard]) -> str:
    """One line per task: best controller, nominal LQG (the reference), best agent."""
    rows = []
    for b in boards:
        ref = next((r for r in b.rows if r.name == b.task.reference), None)
        a = H.anchor("task", b.task.name)
        link = (f"<a href='#{a}'>{H.esc(b.task.name)}</a>",)
        if not b.rows:
            rows.append([link, "-", "no runs in this store", "-", "-"])
            continue
        rows.append([link, "normalised" if b.task.normalise_by else b.task.primary_score,
                     _summary_cell(b, _best(b, ("classical", "reference"))),
                     _summary_cell(b, ref, with_name=False),
                     _summary_cell(b, _best(b, ("agent",)))])
    cols = ["task", "score shown", "best controller IQM [95% CI]",
            "nominal LQG (reference) IQM [95% CI]", "best agent IQM [95% CI]"]
    return (H.table(cols, rows, css_class="summary", name_col=0) + "<p class='note'>normalised: open loop = 0, the "
            "task's bound = 1 (higher is better); tasks without a bound show their primary "
            "score.</p>")


def _responses(board: TaskBoard, store) -> str:
    """Open loop, reference, best controller and best agent on the first stored test run."""
    keys = board.keys
    picks = [board.task.reference] + [r.name for r in (_best(board, ("classical",)),)
                                      if r is not None]
    agent = _best(board, ("agent",))
    if agent is not None:
        picks.append(sorted(agent.agents)[0])
    for sc in board.task.test.scenarios:
        for seed in board.task.test.seeds:
            run = {lab: keys.get(lab, {}).get((sc.name, seed)) for lab in picks}
            run = {lab: k for lab, k in run.items() if k in board.with_series}
            if not run:
                continue
            series = {lab: store.load_series(k) for lab, k in run.items()}
            first = next(iter(series.values()))
            ol = keys.get("open_loop", {}).get((sc.name, seed))
            y_open = (store.load_series(ol)["outputs"] if ol in board.with_series
                      else first.get("open_loop_outputs"))
            curves = {} if y_open is None else {"open loop": y_open}
            curves.update({lab: s["outputs"] for lab, s in series.items()})
            labels = H.output_labels(board.task.env_id, board.env_kwargs,
                                     first["outputs"].shape[1])
            uri = H.response_chart(curves, float(first["fs"]), labels,
                                   first.get("mode_freqs_hz", ()))
            return (f"<h3>Responses: scenario {H.esc(sc.name)}, seed {seed}</h3>"
                    + H.img(uri, f"{board.task.name} responses"))
    return ("<p class='missing'>no time series stored (bench with --save-series for "
            "response plots)</p>")


def _section(board: TaskBoard, store) -> str:
    out = [f"<p>{H.esc(line)}</p>" for line in _header(board)]
    if not board.rows:
        return "\n".join(out + [f"<p class='missing'>no finished runs of this task in the "
                                 f"store (`vibrogym bench --task {H.esc(board.task.name)}`)</p>"])
    out.append(H.table(columns(board), [_cells(board, r) for r in board.rows],
                       [r.kind for r in board.rows], "task-board"))
    uri = H.score_chart([(r.name, r.kind, r.score.iqm, r.score.low, r.score.high)
                         for r in board.rows],
                        f"{board.task.primary_score} IQM, 95 % CI",
                        1.0 if board.task.primary_score == "cost_ratio" else None)
    if uri:
        out.append(H.img(uri, f"{board.task.name} scores"))
    if store is not None:
        out.append(_responses(board, store))
    agents = {lab: resolve_agent_path(p) for r in board.rows for lab, p in r.agents.items()}
    out.append(H.learning_section(agents))
    return "\n".join(out)


def to_html(boards: list[TaskBoard], store=None, title: str = "vibrogym task leaderboard") -> str:
    """The self-contained page (:mod:`vibrogym.evaluation.html_report`): a summary of every
    task, contents, then per task its header, ranked table, log-scale score chart, the
    responses (when ``store`` holds time series) and the agents' learning curves."""
    sections = [(H.anchor("task", b.task.name), f"{b.task.name} (v{b.task.version})",
                 _section(b, store)) for b in boards]
    intro = ["Rows: bounds first (never ranked), then by rank; 'tie: k' marks rows whose 95 % "
             "CI overlaps rank k's."]
    return H.page(title, intro, _summary(boards), sections)
