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

from vibrogym.evaluation.store import ResultStore

REFERENCES = ("open_loop", "lqg")


@dataclass
class Entry:
    """Aggregated results of one controller on one (env, scenario)."""

    controller: str
    seeds: list[int]
    values: dict[str, list[float]] = field(default_factory=dict)

    def mean_std(self, name: str):
        v = np.asarray(self.values.get(name, []), dtype=float)
        if v.size == 0:
            return math.nan, math.nan
        if not np.all(np.isfinite(v)):  # e.g. "did not settle" (inf): no meaningful spread
            return float(np.mean(v)), math.nan
        return float(np.mean(v)), float(np.std(v, ddof=1)) if v.size > 1 else 0.0


@dataclass
class Table:
    env_id: str
    scenario: str
    entries: list[Entry]
    n_modes: int
    keys: dict = field(default_factory=dict)  # controller -> {seed: job key}


def _modes(metrics: dict) -> int:
    ks = [int(m.group(1)) for k in metrics if (m := re.match(r"mode(\d+)_attenuation_db_", k))]
    return max(ks, default=0)


def build_tables(store: ResultStore, suite: str | None = None) -> list[Table]:
    """Aggregate the store's finished rows (optionally of one suite) into tables."""
    groups: dict[tuple, dict[str, dict[int, object]]] = defaultdict(lambda: defaultdict(dict))
    for row in store.rows(suite=suite, status="done"):
        groups[(row.env_id, row.scenario)][row.controller][row.seed] = row
    tables = []
    for (env_id, scenario), by_ctrl in sorted(groups.items()):
        n_modes = max((_modes(r.metrics) for rows in by_ctrl.values() for r in rows.values()),
                      default=0)
        refs = {name: {s: r.metrics.get("lq_cost") for s, r in by_ctrl.get(name, {}).items()}
                for name in REFERENCES}
        entries, keys = [], {}
        order = sorted(by_ctrl, key=lambda c: (c not in REFERENCES, c))
        for ctrl in order:
            rows = by_ctrl[ctrl]
            e = Entry(ctrl, sorted(rows))
            keys[ctrl] = {s: r.key for s, r in rows.items()}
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
        tables.append(Table(env_id, scenario, entries, n_modes, keys))
    return tables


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


def to_markdown(tables: list[Table]) -> str:
    parts = []
    for t in tables:
        cols = columns(t)
        parts.append(f"### {t.env_id} / {t.scenario}\n")
        parts.append("| " + " | ".join(cols) + " |")
        parts.append("|" + "---|" * len(cols))
        parts += ["| " + " | ".join(r) + " |" for r in rows_of(t)]
        parts.append("")
    return "\n".join(parts) if parts else "(no finished jobs in the store)\n"


def to_csv(tables: list[Table]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["env", "scenario", "controller", "seeds", "metric", "mean", "std", "n"])
    for t in tables:
        for e in t.entries:
            for name in sorted(e.values):
                mean, std = e.mean_std(name)
                w.writerow([t.env_id, t.scenario, e.controller, len(e.seeds), name,
                            repr(mean), repr(std), len(e.values[name])])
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
    """Time responses and spectra (open vs closed loop) of seed-0-like jobs with series."""
    from vibrogym.envs.rendering import new_figure

    images = []
    for e in table.entries:
        if e.controller == "open_loop":
            continue
        key = table.keys[e.controller][e.seeds[0]]
        series = store.load_series(key)
        if not series or "open_loop_outputs" not in series:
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


def to_html(tables: list[Table], store: ResultStore | None = None,
            title: str = "vibrogym leaderboard") -> str:
    """A self-contained HTML page (plots embedded as PNG data URIs)."""
    esc = html.escape
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(title)}</title>",
           "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
           "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}"
           "td:first-child{text-align:left}img{margin:4px}</style></head><body>",
           f"<h1>{esc(title)}</h1>"]
    if not tables:
        out.append("<p>No finished jobs in the store.</p>")
    for t in tables:
        out.append(f"<h2 id='{esc(t.env_id)}-{esc(t.scenario)}'>{esc(t.env_id)} / {esc(t.scenario)}</h2>")
        out.append("<table class='leaderboard'><tr>" + "".join(f"<th>{esc(c)}</th>" for c in columns(t)) + "</tr>")
        for r in rows_of(t):
            out.append("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>")
        out.append("</table><div>")
        for metric, label in (("cost/open_loop", "cost / open loop"), ("settling_time_s", "settling time (s)"),
                              ("u_peak", "peak command")):
            img = _bar_chart(t, metric, label)
            if img:
                out.append(f"<img alt='{esc(label)}' src='{img}'>")
        if store is not None:
            for ctrl, img in _series_plots(store, t):
                out.append(f"<img alt='response {esc(ctrl)}' src='{img}'>")
        out.append("</div>")
    out.append("</body></html>")
    return "\n".join(out)
