"""The leaderboard: per env and scenario, one row per controller, aggregated over seeds.

Columns (mean +- sample standard deviation over seeds):

* ``settling_s``: settling time (s) of the worst sensor into the 2 % band of its peak
  after the excitation; "did not settle (k/n)" when any seed did not settle or ended by a
  physical failure, never a number that looks good; "n/a" when the excitation lasts to
  the end of the episode (random forcing);
* ``att_m<k>_db``: modal attenuation of mode k (dB, open-loop over closed-loop spectral
  peak) at the *worst* scored output (as the settling time: a controller that quiets
  the beam's strain gauge but not its tip gets the tip's number), same scenario and seed
  as the open loop; per-output values are in the CSV and the store;
* ``u_peak``: peak actuator command (physical units: V or A);
* ``cost/OL`` and ``cost/LQG``: the LQ cost (negative return) over the open loop's and over
  the env's nominal LQG's (:data:`NOMINAL_LQG`: ``lqg``, on the AMB ``lqg_amb``) on the
  same seed (lower is better, 1 = no better);
* ``return``: the episode return; ``failed``: episodes that ended by a physical failure.

Rendered as Markdown (for the README/docs), CSV, or a self-contained HTML page
(:mod:`vibrogym.evaluation.html_report`: summary, contents, rows ranked by cost / open loop
with ties marked, log-scale charts, labelled responses open vs closed loop when the time
series were saved with ``bench --save-series``, learning curves of agents).

Every page says which code produced it: the vibrogym version and each plugin (name and
version) whose controllers have rows (:mod:`.produced_by`).

Rows are identified by their job's full identity, never by label alone: one table per
suite, env, scenario and setting; a label naming two controllers is an error; the
references are the bare ``open_loop`` and nominal LQG baselines; stale rows (an edited suite)
and damaged rows are left out and listed under the tables.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from vibrogym.agents.directory import resolve_agent_path
from vibrogym.errors import ParameterError
from vibrogym.evaluation.provenance import unverified_note
from vibrogym.evaluation.store import DamagedRow, ResultRow, ResultStore, StoreError
from vibrogym.evaluation import html_report as H
from vibrogym.evaluation import produced_by
from vibrogym.evaluation import markdown as md
from vibrogym.evaluation import statistics as st
from vibrogym.evaluation.suites import job_key
from vibrogym.schema import canonical_json

#: Reference baselines of the ratio columns, found by identity (baseline name without
#: design options), never by label: an agent labelled ``lqg`` is not the LQG reference.
REFERENCES = ("open_loop", "lqg")
#: The baselines that are their env's nominal LQG (the ``lqg`` reference of the ratio
#: columns): ``lqg`` on the structural envs, ``lqg_amb`` on the AMB (which has no ``lqg``).
NOMINAL_LQG = ("lqg", "lqg_amb")


class LeaderboardError(ParameterError):
    """The stored rows cannot be tabulated unambiguously (e.g. one label, two controllers)."""


@dataclass
class Entry:
    """Aggregated results of one controller on one (env, scenario)."""

    controller: str
    seeds: list[int]
    values: dict[str, list[float]] = field(default_factory=dict)
    reference: str | None = None  # "open_loop" / "lqg" when it is that reference baseline
    agent: str | None = None  # the agent directory of an agent row

    def mean_std(self, name: str):
        v = np.asarray(self.values.get(name, []), dtype=float)
        if v.size == 0:
            return math.nan, math.nan
        if not np.all(np.isfinite(v)):  # e.g. "did not settle" (inf): no meaningful spread
            return float(np.mean(v)), math.nan
        return float(np.mean(v)), float(np.std(v, ddof=1)) if v.size > 1 else 0.0


@dataclass
class Table:
    """One leaderboard table: the rows of one suite, env, scenario and setting.

    ``setting`` is a short hash of the env kwargs, scenario options and episode length
    (shown only when two tables would otherwise share a title); ``stale`` marks a table
    of rows from an earlier definition of the suite (``include_stale=True``).
    """

    suite: str
    env_id: str
    scenario: str
    entries: list[Entry]
    n_modes: int
    keys: dict = field(default_factory=dict)  # controller -> {seed: job key}
    with_series: set = field(default_factory=set)  # job keys that have stored time series
    setting: str = ""
    stale: str | None = None  # the suite version of a stale table
    show_setting: bool = False
    env_kwargs: dict = field(default_factory=dict)  # of the rows (one setting: all the same)

    @property
    def title(self) -> str:
        out = f"{self.env_id} / {self.scenario}"
        if self.show_setting:
            out += f" [setting {self.setting}]"
        if self.stale:
            out += f" (stale: earlier suite definition {self.stale[:8]})"
        return out


@dataclass
class Board:
    """The tables of a store plus the rows left out of them (listed under the tables)."""

    tables: list[Table]
    stale: list[ResultRow] = field(default_factory=list)
    damaged: list[DamagedRow] = field(default_factory=list)
    plugins: dict = field(default_factory=dict)  # label -> plugin provenance (.produced_by)
    #: Rows of an agent whose files changed since (:func:`superseded`), left out.
    replaced: list[ResultRow] = field(default_factory=list)
    #: Rows in the tables that this machine cannot verify (:mod:`.provenance`).
    shown: list[ResultRow] = field(default_factory=list)

    def notes(self) -> list[str]:
        """One line per reason rows were left out, naming the jobs (at most 10 each)."""
        out = []
        if self.stale:
            names = [
                f"{r.suite} / {r.env_id} / {r.scenario} / {r.controller} / seed {r.seed}"
                for r in self.stale
            ]
            more = f"; ... and {len(names) - 10} more" if len(names) > 10 else ""
            out.append(
                f"{len(self.stale)} stale job(s) left out (planned from an earlier "
                f"definition of their suite; `--include-stale` shows them): "
                f"{'; '.join(names[:10])}{more}"
            )
        if self.damaged:
            more = f"; ... and {len(self.damaged) - 10} more" if len(self.damaged) > 10 else ""
            out.append(
                f"{len(self.damaged)} damaged row(s) left out (rerun `vibrogym bench` "
                f"to recompute them): {'; '.join(map(str, self.damaged[:10]))}{more}"
            )
        if self.replaced:
            out.append(replaced_note(self.replaced))
        if (note := unverified_note(self.shown)) is not None:
            out.append(note)
        return out


def superseded(rows: list[ResultRow]) -> tuple[list[ResultRow], list[ResultRow]]:
    """``(current, replaced)``: the rows of an agent whose files changed since they ran.

    An agent's job key holds its :func:`~vibrogym.agents.directory.agent_digest`, so an
    edited (retrained, re-converted) agent directory benched again gives new rows under
    the same label and path. Of the digests of one (suite, label) whose controllers are
    otherwise identical, the rows of the one that finished last are current; the others
    are replaced (shown as such, never mixed into one row and never a refusal of the
    store). Labels naming genuinely different controllers are left to the caller.
    """
    groups: dict[tuple, list[ResultRow]] = defaultdict(list)
    for r in rows:
        ctrl = r.config.get("controller")
        if isinstance(ctrl, dict) and ctrl.get("agent") is not None:
            groups[(r.suite, r.controller)].append(r)
    old: set[str] = set()
    for group in groups.values():
        latest: dict = {}
        bases = set()
        for r in group:
            ctrl = dict(r.config["controller"])
            digest = ctrl.pop("digest", None)
            bases.add(canonical_json(ctrl))
            latest[digest] = max(latest.get(digest, -math.inf), r.finished_at)
        if len(latest) > 1 and len(bases) == 1:
            newest = max(latest, key=latest.__getitem__)
            old |= {r.key for r in group if r.config["controller"].get("digest") != newest}
    return [r for r in rows if r.key not in old], [r for r in rows if r.key in old]


def replaced_note(rows: list[ResultRow]) -> str:
    """The note on the rows :func:`superseded` left out."""
    labels = sorted({r.controller for r in rows})
    return (
        f"{len(rows)} row(s) of {', '.join(labels[:10])} left out: the agent's files "
        f"changed since they ran (the rows of its current files are shown)"
    )


def _modes(metrics: dict) -> int:
    ks = [int(m.group(1)) for k in metrics if (m := re.match(r"mode(\d+)_attenuation_db_", k))]
    return max(ks, default=0)


def _reference(controller: dict) -> str | None:
    """The reference this controller config *is*: ``"open_loop"`` (the bare open loop),
    ``"lqg"`` (a bare :data:`NOMINAL_LQG` baseline) or None."""
    if controller.get("options"):
        return None
    baseline = controller.get("baseline")
    return "lqg" if baseline in NOMINAL_LQG else baseline if baseline in REFERENCES else None


def _setting(config: dict) -> str:
    """Short hash of what makes two rows of one env and scenario comparable."""
    return job_key(
        {
            "env_kwargs": config.get("env_kwargs"),
            "scenario": config.get("scenario"),
            "episode_length_s": config.get("episode_length_s"),
        }
    )[:8]


def build_tables(
    store: ResultStore, suite: str | None = None, *, include_stale: bool = False
) -> Board:
    """Aggregate the store's finished rows (optionally of one suite) into tables.

    One table per (suite, env, scenario, setting): rows of different suites, env kwargs,
    scenario options or episode lengths are never mixed. Within a table a controller
    label must name one controller (same kind, name or path, options and agent digest);
    two would make its row ambiguous and raise :class:`LeaderboardError`. The ratio
    columns divide by the rows that *are* the open-loop and LQG baselines (by identity).
    Stale rows (:meth:`ResultStore.stale_keys`) are left out unless ``include_stale``
    (then in tables of their own); damaged rows are left out. Both are listed in
    :meth:`Board.notes`.
    """
    damaged: list[DamagedRow] = []
    rows, replaced = superseded(store.rows(suite=suite, status="done", damaged=damaged))
    stale_keys = store.stale_keys(suite)
    board = Board([], damaged=damaged, replaced=replaced)
    groups: dict[tuple, dict[str, dict[int, ResultRow]]] = defaultdict(lambda: defaultdict(dict))
    identity: dict[tuple, str] = {}
    for row in rows:
        stale = row.key in stale_keys
        if stale and not include_stale:
            board.stale.append(row)
            continue
        group = (
            row.suite,
            row.suite_version if stale else None,
            row.env_id,
            row.scenario,
            _setting(row.config),
        )
        ident = canonical_json(row.config.get("controller"))
        first = identity.setdefault((group, row.controller), ident)
        if first != ident:
            raise LeaderboardError(
                f"suite {row.suite!r}, {row.env_id} / {row.scenario}: the label "
                f"{row.controller!r} names two different controllers ({first} and {ident}); "
                f"labels must be unique: relabel one and bench again"
            )
        groups[group][row.controller][row.seed] = row
        produced_by.collect(board.plugins, row)
        board.shown.append(row)
    titles: defaultdict[tuple, int] = defaultdict(int)  # tables per (suite .. scenario)
    for g in groups:
        titles[g[:4]] += 1
    for group, by_ctrl in sorted(
        groups.items(), key=lambda kv: (kv[0][0], kv[0][1] or "", *kv[0][2:])
    ):
        board.tables.append(_table(group, by_ctrl, show_setting=titles[group[:4]] > 1))
    return board


def _table(group: tuple, by_ctrl: dict[str, dict[int, ResultRow]], show_setting: bool) -> Table:
    suite, stale, env_id, scenario, setting = group
    n_modes = max(
        (_modes(r.metrics) for rows in by_ctrl.values() for r in rows.values()), default=0
    )
    kinds = {
        c: _reference(next(iter(rows.values())).config.get("controller", {}))
        for c, rows in by_ctrl.items()
    }
    refs: dict[str, dict[int, float | None]] = {name: {} for name in REFERENCES}
    for c, rows in by_ctrl.items():
        kind = kinds[c]
        if kind is not None:
            refs[kind] = {s: r.metrics.get("lq_cost") for s, r in rows.items()}
    entries, keys, with_series = [], {}, set()
    order = sorted(
        by_ctrl, key=lambda c: (kinds[c] is None, REFERENCES.index(kinds[c]) if kinds[c] else 0, c)
    )
    for ctrl in order:
        rows = by_ctrl[ctrl]
        e = Entry(
            ctrl,
            sorted(rows),
            reference=kinds[ctrl],
            agent=(next(iter(rows.values())).config.get("controller") or {}).get("agent"),
        )
        keys[ctrl] = {s: r.key for s, r in rows.items()}
        with_series |= {r.key for r in rows.values() if r.has_series}
        for seed in e.seeds:
            m = rows[seed].metrics
            for name in ("settling_time_s", "u_peak", "return", "lq_cost", "terminated"):
                if name in m:
                    e.values.setdefault(name, []).append(m[name])
            for k in range(1, n_modes + 1):
                att = [v for key, v in m.items() if key.startswith(f"mode{k}_attenuation_db_")]
                if att:
                    e.values.setdefault(f"att_m{k}", []).append(float(np.min(att)))
            for ref in REFERENCES:
                base = refs[ref].get(seed)
                if base and m.get("lq_cost") is not None:
                    e.values.setdefault(f"cost/{ref}", []).append(m["lq_cost"] / base)
        entries.append(e)
    any_row = next(iter(next(iter(by_ctrl.values())).values()))
    return Table(
        suite,
        env_id,
        scenario,
        entries,
        n_modes,
        keys,
        with_series,
        setting,
        stale,
        show_setting,
        any_row.config.get("env_kwargs") or {},
    )


def _fmt(mean: float, std: float, digits: int = 3) -> str:
    if math.isnan(mean):
        return "-"
    return f"{mean:.{digits}g} ± {std:.2g}" if std and math.isfinite(std) else f"{mean:.{digits}g}"


def _settling(e: Entry) -> str:
    v = np.asarray(e.values.get("settling_time_s", []), dtype=float)
    if v.size == 0:
        return "-"
    if np.all(np.isnan(v)):
        return "n/a (excited to the end)"
    bad = int(np.sum(np.isinf(v)))
    if bad:
        return f"did not settle ({bad}/{v.size})"
    return _fmt(*e.mean_std("settling_time_s"))


def columns(table: Table) -> list[str]:
    return (
        ["controller", "seeds", "settling_s"]
        + [f"att_m{k}_db" for k in range(1, table.n_modes + 1)]
        + ["u_peak", "cost/OL", "cost/LQG", "return", "failed"]
    )


def rows_of(table: Table) -> list[list[str]]:
    out = []
    for e in table.entries:
        failed = int(np.sum(e.values.get("terminated", [])))
        out.append(
            [e.controller, str(len(e.seeds)), _settling(e)]
            + [_fmt(*e.mean_std(f"att_m{k}")) for k in range(1, table.n_modes + 1)]
            + [
                _fmt(*e.mean_std("u_peak")),
                _fmt(*e.mean_std("cost/open_loop")),
                _fmt(*e.mean_std("cost/lqg")),
                _fmt(*e.mean_std("return")),
                f"{failed}/{len(e.seeds)}",
            ]
        )
    return out


def _by_suite(board: Board):
    """``(suite, tables)`` in the board's order."""
    out: dict[str, list[Table]] = {}
    for t in board.tables:
        out.setdefault(t.suite, []).append(t)
    return out.items()


def to_markdown(board: Board) -> str:
    """One ``## Suite`` section per suite, one table per env and scenario, then the notes."""
    parts = [md.cell(produced_by.line(board.plugins)) + "\n"]  # plugin names: the store's
    for suite, tables in _by_suite(board):
        parts.append(f"## Suite {md.cell(suite)}\n")
        for t in tables:
            cols = columns(t)
            parts.append(f"### {md.cell(t.title)}\n")
            parts += md.table(cols, rows_of(t))
            parts.append("")
    if not board.tables:
        parts.append("(no finished jobs in the store)\n")
    parts += [f"Note: {md.cell(n)}\n" for n in board.notes()]
    return "\n".join(parts)


def to_csv(board: Board) -> str:
    """Long format: one line per (suite, table, controller, metric) with mean, std and n."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(
        [
            "suite",
            "env",
            "scenario",
            "setting",
            "stale",
            "controller",
            "seeds",
            "metric",
            "mean",
            "std",
            "n",
        ]
    )
    for t in board.tables:
        for e in t.entries:
            for name in sorted(e.values):
                mean, std = e.mean_std(name)
                w.writerow(
                    [
                        t.suite,
                        t.env_id,
                        t.scenario,
                        t.setting,
                        t.stale or "",
                        e.controller,
                        len(e.seeds),
                        name,
                        repr(mean),
                        repr(std),
                        len(e.values[name]),
                    ]
                )
    return buf.getvalue()


def ranking(
    table: Table, n_resamples: int = 1000
) -> list[tuple[Entry, str, st.Aggregate | None, int | None, tuple]]:
    """The table's rows for the page, best first: ``(entry, kind, aggregate, rank, tied_with)``.

    Score: the LQ cost over the open loop's on the same seed (or the LQ cost where the
    table has no open loop), IQM and 95 % bootstrap CI over seeds
    (:mod:`vibrogym.evaluation.statistics`); ties are overlapping CIs. Bounds come first,
    unranked; rows without a score last.
    """
    metric = (
        "cost/open_loop"
        if any(e.values.get("cost/open_loop") for e in table.entries)
        else "lq_cost"
    )
    kinds = {
        e.controller: H.controller_kind(
            e.controller, e.agent is not None, references=REFERENCES + NOMINAL_LQG
        )
        for e in table.entries
    }
    aggs = {
        e.controller: st.aggregate(
            np.asarray(e.values[metric], dtype=float), n_resamples=n_resamples
        )
        for e in table.entries
        if e.values.get(metric)
    }
    order = {
        n: (rk, tied)
        for n, rk, tied in st.rank({n: a for n, a in aggs.items() if kinds[n] != "bound"})
    }
    rows = []
    for e in table.entries:
        rank, tied = order.get(e.controller, (None, ()))
        rows.append((e, kinds[e.controller], aggs.get(e.controller), rank, tied))
    return sorted(
        rows,
        key=lambda r: (
            r[1] != "bound",
            r[2] is None,
            r[3] or 0,
            r[2].iqm if r[2] else 0.0,
            r[0].controller,
        ),
    )


def _anchor(t: Table) -> str:
    return H.anchor(t.suite, t.env_id, t.scenario, t.setting)


def _ratio(agg) -> str:
    return "-" if agg is None else H.fmt_ci(agg.iqm, agg.low, agg.high)


def _summary(board: Board, ranked: dict) -> str:
    """One line per table: best controller, the LQG, the best agent (cost / open loop)."""
    rows = []
    for t in board.tables:
        rk = ranked[id(t)]

        def best(kinds):
            return next(
                (
                    r
                    for r in rk
                    if r[1] in kinds and r[3] is not None and r[0].reference != "open_loop"
                ),
                None,
            )

        lqg = next((r for r in rk if r[0].reference == "lqg"), None)
        cells = [
            f"{r[0].controller}: {_ratio(r[2])}" if r else "-"
            for r in (best(("classical", "reference")), best(("agent",)))
        ]
        rows.append(
            [
                (f"<a href='#{_anchor(t)}'>{H.esc(t.title)}</a>",),
                t.suite,
                cells[0],
                _ratio(lqg[2]) if lqg else "-",
                cells[1],
            ]
        )
    cols = [
        "env / scenario",
        "suite",
        "best controller: cost/OL IQM",
        "LQG: cost/OL IQM",
        "best agent: cost/OL IQM",
    ]
    return (
        H.table(cols, rows, css_class="summary", name_col=0) + "<p class='note'>cost/OL: LQ "
        "cost over the open loop's on the same seed (lower is better, 1 = no better); IQM "
        "over seeds, with its 95 % bootstrap CI in brackets where one is computed (a row "
        "with too few seeds shows the IQM alone); LQG: the env's nominal LQG (lqg, on "
        "the AMB lqg_amb).</p>"
    )


def _responses(store: ResultStore, table: Table, ranked) -> str:
    """Open loop, LQG, best controller and best agent on their first common seed."""
    picks = [r[0] for r in ranked if r[0].reference == "lqg"]
    for kinds in (("classical",), ("agent",)):
        picks += [r[0] for r in ranked if r[1] in kinds and r[3] is not None][:1]
    for seed in sorted({s for e in picks for s in e.seeds}):
        keys = {e.controller: table.keys[e.controller].get(seed) for e in picks}
        keys = {c: k for c, k in keys.items() if k in table.with_series}
        if not keys:
            continue
        try:
            series = {c: store.load_series(k) for c, k in keys.items()}
        except StoreError:  # damaged: left out here (bench --save-series recomputes them)
            continue
        if not all({"outputs", "fs"} <= set(v) for v in series.values()):
            continue  # not what the runner writes
        first = next(iter(series.values()))
        curves = {"open loop": first["open_loop_outputs"]} if "open_loop_outputs" in first else {}
        curves.update({c: s["outputs"] for c, s in series.items()})
        labels = H.output_labels(table.env_id, table.env_kwargs, first["outputs"].shape[1])
        uri = H.response_chart(curves, float(first["fs"]), labels, first.get("mode_freqs_hz", ()))
        return f"<h3>Responses, seed {seed}</h3>" + H.img(uri, f"responses {table.title}")
    return ""


def _section(board: Board, t: Table, ranked, store) -> str:
    cols = ["rank"] + columns(t)
    body_rows = dict(zip((e.controller for e in t.entries), rows_of(t)))
    rows = [
        [
            "bound"
            if kind == "bound"
            else "-"
            if rank is None
            else f"{rank}" + (f" (tie: {', '.join(map(str, tied))})" if tied else "")
        ]
        + body_rows[e.controller]
        for e, kind, _, rank, tied in ranked
    ]
    out = [H.table(cols, rows, [r[1] for r in ranked], "leaderboard")]
    uri = H.score_chart(
        [
            (e.controller, kind, a.iqm, a.low, a.high)
            for e, kind, a, _, _ in ranked
            if a is not None
        ],
        "cost / open loop: IQM, 95 % CI over seeds",
    )
    if uri:
        out.append(H.img(uri, "cost / open loop"))
    for metric, label in (
        ("settling_time_s", "settling time (s): mean ± s.d."),
        ("u_peak", "peak command (V or A): mean ± s.d."),
    ):
        items = [(e.controller, kind, *_mean_band(e, metric)) for e, kind, *_ in ranked]
        uri = H.score_chart(items, label, None)
        if uri:
            out.append(H.img(uri, label))
    if store is not None:
        out.append(_responses(store, t, ranked))
    agents = {e.controller: resolve_agent_path(e.agent) for e, *_ in ranked if e.agent}
    out.append(H.learning_section(agents))
    return "\n".join(out)


def _mean_band(e: Entry, metric: str) -> tuple[float, float, float]:
    mean, std = e.mean_std(metric)
    return (mean, mean - std, mean + std) if math.isfinite(std) else (mean, math.nan, math.nan)


def to_html(
    board: Board, store: ResultStore | None = None, title: str = "vibrogym leaderboard"
) -> str:
    """The self-contained page (:mod:`vibrogym.evaluation.html_report`): a summary of every
    env and scenario, contents, then per table its ranked rows, a log-scale cost chart,
    settling-time and peak-command charts, the responses (when the store holds time
    series) and the agents' learning curves."""
    ranked = {id(t): ranking(t) for t in board.tables}
    sections = [
        (_anchor(t), f"Suite {t.suite}: {t.title}", _section(board, t, ranked[id(t)], store))
        for t in board.tables
    ]
    intro = [
        "Rows: bounds first (never ranked), then by cost / open loop; 'tie: k' marks "
        "rows whose 95 % CI overlaps rank k's.",
        produced_by.line(board.plugins),
    ]
    if not board.tables:
        intro.append("No finished jobs in the store.")
    return H.page(title, intro, _summary(board, ranked), sections, board.notes())
