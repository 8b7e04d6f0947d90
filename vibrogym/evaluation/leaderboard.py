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
  the LQG baseline's on the same seed (lower is better, 1 = no better);
* ``return``: the episode return; ``failed``: episodes that ended by a physical failure.

Rendered as Markdown (for the README/docs), CSV, or a self-contained HTML page with plots
(bar charts per metric, time responses and spectra open vs closed loop when the time series
were saved with ``bench --save-series``).

Rows are identified by their job's full identity, never by label alone: one table per
suite, env, scenario and setting; a label naming two controllers is an error; the
references are the bare ``open_loop`` and ``lqg`` baselines; stale rows (an edited suite)
and damaged rows are left out and listed under the tables.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import math
import re
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from vibrogym.errors import ParameterError
from vibrogym.evaluation.store import DamagedRow, ResultRow, ResultStore
from vibrogym.evaluation.suites import canonical_json, job_key

#: Reference baselines of the ratio columns, found by identity (baseline name without
#: design options), never by label: an agent labelled ``lqg`` is not the LQG reference.
REFERENCES = ("open_loop", "lqg")


class LeaderboardError(ParameterError):
    """The stored rows cannot be tabulated unambiguously (e.g. one label, two controllers)."""


@dataclass
class Entry:
    """Aggregated results of one controller on one (env, scenario)."""

    controller: str
    seeds: list[int]
    values: dict[str, list[float]] = field(default_factory=dict)
    reference: str | None = None  # "open_loop" / "lqg" when it is that reference baseline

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

    def notes(self) -> list[str]:
        """One line per reason rows were left out, naming the jobs (at most 10 each)."""
        out = []
        if self.stale:
            names = [f"{r.suite} / {r.env_id} / {r.scenario} / {r.controller} / seed {r.seed}"
                     for r in self.stale]
            more = f"; ... and {len(names) - 10} more" if len(names) > 10 else ""
            out.append(f"{len(self.stale)} stale job(s) left out (planned from an earlier "
                       f"definition of their suite; `--include-stale` shows them): "
                       f"{'; '.join(names[:10])}{more}")
        if self.damaged:
            more = f"; ... and {len(self.damaged) - 10} more" if len(self.damaged) > 10 else ""
            out.append(f"{len(self.damaged)} damaged row(s) left out (rerun `vibrogym bench` "
                       f"to recompute them): {'; '.join(map(str, self.damaged[:10]))}{more}")
        return out


def _modes(metrics: dict) -> int:
    ks = [int(m.group(1)) for k in metrics if (m := re.match(r"mode(\d+)_attenuation_db_", k))]
    return max(ks, default=0)


def _reference(controller: dict) -> str | None:
    """The reference this controller config *is* (a bare open_loop or lqg baseline)."""
    if controller.get("baseline") in REFERENCES and not controller.get("options"):
        return controller["baseline"]
    return None


def _setting(config: dict) -> str:
    """Short hash of what makes two rows of one env and scenario comparable."""
    return job_key({"env_kwargs": config.get("env_kwargs"),
                    "scenario": config.get("scenario"),
                    "episode_length_s": config.get("episode_length_s")})[:8]


def build_tables(store: ResultStore, suite: str | None = None, *,
                 include_stale: bool = False) -> Board:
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
    rows = store.rows(suite=suite, status="done", damaged=damaged)
    stale_keys = store.stale_keys(suite)
    board = Board([], damaged=damaged)
    groups: dict[tuple, dict[str, dict[int, ResultRow]]] = defaultdict(lambda: defaultdict(dict))
    identity: dict[tuple, str] = {}
    for row in rows:
        stale = row.key in stale_keys
        if stale and not include_stale:
            board.stale.append(row)
            continue
        group = (row.suite, row.suite_version if stale else None, row.env_id, row.scenario,
                 _setting(row.config))
        ident = canonical_json(row.config.get("controller"))
        first = identity.setdefault((group, row.controller), ident)
        if first != ident:
            raise LeaderboardError(
                f"suite {row.suite!r}, {row.env_id} / {row.scenario}: the label "
                f"{row.controller!r} names two different controllers ({first} and {ident}); "
                f"labels must be unique: relabel one and bench again")
        groups[group][row.controller][row.seed] = row
    titles = defaultdict(int)
    for g in groups:
        titles[g[:4]] += 1
    for group, by_ctrl in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1] or "",
                                                                 *kv[0][2:])):
        board.tables.append(_table(group, by_ctrl, show_setting=titles[group[:4]] > 1))
    return board


def _table(group: tuple, by_ctrl: dict[str, dict[int, ResultRow]], show_setting: bool) -> Table:
    suite, stale, env_id, scenario, setting = group
    n_modes = max((_modes(r.metrics) for rows in by_ctrl.values() for r in rows.values()),
                  default=0)
    kinds = {c: _reference(next(iter(rows.values())).config.get("controller", {}))
             for c, rows in by_ctrl.items()}
    refs = {name: {} for name in REFERENCES}
    for c, rows in by_ctrl.items():
        if kinds[c] is not None:
            refs[kinds[c]] = {s: r.metrics.get("lq_cost") for s, r in rows.items()}
    entries, keys, with_series = [], {}, set()
    order = sorted(by_ctrl, key=lambda c: (kinds[c] is None,
                                           REFERENCES.index(kinds[c]) if kinds[c] else 0, c))
    for ctrl in order:
        rows = by_ctrl[ctrl]
        e = Entry(ctrl, sorted(rows), reference=kinds[ctrl])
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
    return Table(suite, env_id, scenario, entries, n_modes, keys, with_series, setting, stale,
                 show_setting)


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
    return (["controller", "seeds", "settling_s"] + [f"att_m{k}_db" for k in range(1, table.n_modes + 1)]
            + ["u_peak", "cost/OL", "cost/LQG", "return", "failed"])


def rows_of(table: Table) -> list[list[str]]:
    out = []
    for e in table.entries:
        failed = int(np.sum(e.values.get("terminated", [])))
        out.append([e.controller, str(len(e.seeds)), _settling(e)]
                   + [_fmt(*e.mean_std(f"att_m{k}")) for k in range(1, table.n_modes + 1)]
                   + [_fmt(*e.mean_std("u_peak")), _fmt(*e.mean_std("cost/open_loop")),
                      _fmt(*e.mean_std("cost/lqg")), _fmt(*e.mean_std("return")),
                      f"{failed}/{len(e.seeds)}"])
    return out


def _by_suite(board: Board):
    """``(suite, tables)`` in the board's order."""
    out: dict[str, list[Table]] = {}
    for t in board.tables:
        out.setdefault(t.suite, []).append(t)
    return out.items()


def to_markdown(board: Board) -> str:
    """One ``## Suite`` section per suite, one table per env and scenario, then the notes."""
    parts = []
    for suite, tables in _by_suite(board):
        parts.append(f"## Suite {suite}\n")
        for t in tables:
            cols = columns(t)
            parts.append(f"### {t.title}\n")
            parts.append("| " + " | ".join(cols) + " |")
            parts.append("|" + "---|" * len(cols))
            parts += ["| " + " | ".join(r) + " |" for r in rows_of(t)]
            parts.append("")
    if not board.tables:
        parts.append("(no finished jobs in the store)\n")
    parts += [f"Note: {n}\n" for n in board.notes()]
    return "\n".join(parts)


def to_csv(board: Board) -> str:
    """Long format: one line per (suite, table, controller, metric) with mean, std and n."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["suite", "env", "scenario", "setting", "stale", "controller", "seeds", "metric",
                "mean", "std", "n"])
    for t in board.tables:
        for e in t.entries:
            for name in sorted(e.values):
                mean, std = e.mean_std(name)
                w.writerow([t.suite, t.env_id, t.scenario, t.setting, t.stale or "", e.controller,
                            len(e.seeds), name, repr(mean), repr(std), len(e.values[name])])
    return buf.getvalue()


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _bar_chart(table: Table, metric: str, label: str) -> str | None:
    from vibrogym.envs.rendering import new_figure

    names, means, stds = [], [], []
    for e in table.entries:
        mean, std = e.mean_std(metric)
        if np.isfinite(mean):
            names.append(e.controller)
            means.append(mean)
            stds.append(std)
    if not names:
        return None
    fig = new_figure(520, 300)
    ax = fig.add_axes([0.32, 0.18, 0.63, 0.72])
    ax.barh(names, means, xerr=stds, color="tab:blue", alpha=0.8)
    ax.set_xlabel(label)
    ax.set_title(f"{table.scenario}: {label}", fontsize=10)
    return _png(fig)


def _series_plots(store: ResultStore, table: Table) -> list[tuple[str, str]]:
    """Time responses and spectra (open vs closed loop) of the first seed of each controller,
    for the jobs whose time series were stored (none after ``bench --no-save-series``)."""
    from vibrogym.envs.rendering import new_figure

    images = []
    for e in table.entries:
        if e.reference == "open_loop":
            continue
        key = table.keys[e.controller][e.seeds[0]]
        if key not in table.with_series:
            continue
        series = store.load_series(key)
        if "open_loop_outputs" not in series:
            continue
        y, yo = series["outputs"], series["open_loop_outputs"]
        fs = float(series["fs"])
        t = np.arange(y.shape[0]) / fs
        fig = new_figure(720, 320)
        ax1 = fig.add_axes([0.08, 0.15, 0.4, 0.72])
        ax1.plot(t, yo[:, 0], color="0.6", lw=0.8, label="open loop")
        ax1.plot(t, y[:, 0], color="tab:red", lw=0.8, label=e.controller)
        ax1.set_xlabel("time (s)")
        ax1.set_title("output 1", fontsize=10)
        ax1.legend(fontsize=8)
        ax2 = fig.add_axes([0.57, 0.15, 0.4, 0.72])
        f = np.fft.rfftfreq(y.shape[0], 1 / fs)
        ax2.semilogy(f, np.abs(np.fft.rfft(yo[:, 0])) + 1e-30, color="0.6", lw=0.8)
        ax2.semilogy(f, np.abs(np.fft.rfft(y[:, 0])) + 1e-30, color="tab:red", lw=0.8)
        for fk in series.get("mode_freqs_hz", []):
            ax2.axvline(fk, color="k", ls=":", lw=0.8)
        ax2.set_xlabel("frequency (Hz)")
        ax2.set_title("spectrum, modes dotted", fontsize=10)
        images.append((e.controller, _png(fig)))
    return images


def to_html(board: Board, store: ResultStore | None = None,
            title: str = "vibrogym leaderboard") -> str:
    """A self-contained HTML page (plots embedded as PNG data URIs; every text escaped)."""
    esc = html.escape
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(title)}</title>",
           "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
           "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}"
           "td:first-child{text-align:left}img{margin:4px}</style></head><body>",
           f"<h1>{esc(title)}</h1>"]
    if not board.tables:
        out.append("<p>No finished jobs in the store.</p>")
    for suite, tables in _by_suite(board):
        out.append(f"<h2>Suite {esc(suite)}</h2>")
        for t in tables:
            anchor = esc(f"{t.suite}-{t.env_id}-{t.scenario}-{t.setting}", quote=True)
            out.append(f"<h3 id='{anchor}'>{esc(t.title)}</h3>")
            out.append("<table class='leaderboard'><tr>"
                       + "".join(f"<th>{esc(c)}</th>" for c in columns(t)) + "</tr>")
            for r in rows_of(t):
                out.append("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>")
            out.append("</table><div>")
            for metric, label in (("cost/open_loop", "cost / open loop"),
                                  ("settling_time_s", "settling time (s)"),
                                  ("u_peak", "peak command")):
                img = _bar_chart(t, metric, label)
                if img:
                    out.append(f"<img alt='{esc(label)}' src='{img}'>")
            if store is not None:
                for ctrl, img in _series_plots(store, t):
                    out.append(f"<img alt='response {esc(ctrl)}' src='{img}'>")
            out.append("</div>")
    out += [f"<p class='note'>{esc(n)}</p>" for n in board.notes()]
    out.append("</body></html>")
    return "\n".join(out)
