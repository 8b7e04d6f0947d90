"""The self-contained HTML page of the leaderboards, shared by the suite and task boards.

One file, no external assets: inline CSS, plots as base64 PNG data URIs (matplotlib's Agg
canvas). Every text from a store, a task or an agent directory is escaped
(:func:`html.escape`); anchors are reduced to ``[A-Za-z0-9_.-]``. The page has a summary
at the top (the task board puts its generated headline there, above a table whose rows
link to their sections), a table of contents, then one section per table. Row kinds
(:func:`controller_kind`, :data:`KINDS`) are CSS classes of the table rows. Plots:

* :func:`score_chart`: IQM / mean with its interval per controller, on a log axis when
  every value is positive (cost ratios span 0.01 to 1000); bounds are grey hollow
  diamonds, references green squares, as-published classical designs hollow cyan squares,
  classical controllers blue dots, agents orange triangles, agents trained on simulator
  gradients purple triangles pointing down; the open loop's 1 is a dashed line;
* :func:`response_chart`: time response and spectrum per scored output, open vs closed
  loop, each titled with the output's name and unit (:func:`output_labels`, from what the
  env publishes);
* :func:`validation_bands`: the validation score against env steps that ``vibrogym train
  --task`` stores with an agent (``learning_curve.json``), per family (``ppo.s1``,
  ``ppo.s2`` ... -> ``ppo``): the median over training seeds with the band between the
  25th and 75th percentiles, the selected checkpoints marked;
* :func:`learning_curve`: for agents without one, the periodic evaluations that
  ``vibrogym train`` stores in an agent directory (``logs/evaluations.json``, or
  ``evaluations.json`` beside the model in the bundled reference agents); a labelled note
  where neither is stored.
"""

from __future__ import annotations

import base64
import functools
import html
import io
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "GRADIENT_ALGOS",
    "KINDS",
    "PUBLISHED_SUFFIX",
    "anchor",
    "controller_kind",
    "evaluation_history",
    "fmt_ci",
    "img",
    "learning_curve",
    "learning_section",
    "log_axis",
    "validation_bands",
    "validation_curve",
    "validation_figure",
    "output_labels",
    "page",
    "png",
    "response_chart",
    "score_chart",
    "table",
]

esc = html.escape

#: Row kinds, their marker style on the charts (colour, marker, filled) and legend label.
KINDS = {
    "bound": ("0.45", "D", False, "bound (not a competitor)"),
    "reference": ("tab:green", "s", True, "reference"),
    "classical": ("tab:blue", "o", True, "classical"),
    "published": ("tab:cyan", "s", False, "classical, as published"),
    "agent": ("tab:orange", "^", True, "agent"),
    "gradient": ("tab:purple", "v", True, "agent, simulator gradients"),
}

#: Training algorithms that read the simulator's gradients (``agent.json["algo"]``, one of
#: :data:`vibrogym.agents.hyperparams.ALL_ALGOS`): their agents are rows of kind "gradient".
GRADIENT_ALGOS = ("apg",)

#: Label suffix of a classical design run with its paper's settings (``lqg.published``),
#: shown beside the same design tuned on the validation split (``lqg``).
PUBLISHED_SUFFIX = ".published"

#: Font sizes of the page's charts (points; the figures are drawn at 80 dpi, so 10 pt is
#: 11 px): legends and tick labels, axis labels, titles. Readable on the page at 100 %.
SMALL_FONT, LABEL_FONT, TITLE_FONT = 10, 11, 12

CSS = """body{font-family:system-ui,sans-serif;margin:1.5em 2em;color:#222;max-width:1300px}
h1{margin-bottom:.2em}h2{border-bottom:2px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0}
td,th{border:1px solid #bbb;padding:3px 8px;text-align:right;vertical-align:top}
th{background:#eef}td.name,th.name{text-align:left}
tr.bound{color:#666;font-style:italic;background:#f4f4f4}tr.agent{background:#fff7ec}
tr.reference{background:#f0faf0}tr.published{background:#eef8fb}tr.gradient{background:#f6f0fb}
tr.flagged{color:#a33}ul.headline li{margin:.3em 0}
table.summary td,table.summary th{text-align:left}.tie{color:#a60;font-weight:bold}
nav ul{columns:2;font-size:.95em}.note{color:#555;font-size:.9em}
.missing{color:#a00;font-style:italic}img{margin:4px;max-width:100%}
.legend span{display:inline-block;padding:0 6px;margin-right:6px}"""


def anchor(*parts) -> str:
    """An HTML id from ``parts``: characters outside ``[A-Za-z0-9_.-]`` become ``-``."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", "-".join(map(str, parts))).strip("-") or "x"


def controller_kind(name: str, is_agent: bool, bounds=(), references=(), algos=()) -> str:
    """A row's kind (a key of :data:`KINDS`), by what it was allowed to know.

    Parameters
    ----------
    name : str
        The row's label (a family for agents, e.g. ``ppo``).
    is_agent : bool
        Whether the row is a saved agent.
    bounds, references : sequence of str
        Labels to show as bounds and as references.
    algos : iterable of str
        The training algorithms of the row's agents (``agent.json["algo"]``).

    Returns
    -------
    str
        ``"gradient"`` for an agent with any algorithm in :data:`GRADIENT_ALGOS`,
        ``"agent"`` for other agents; ``"bound"`` when ``name`` (or the design it is the
        published version of) is in ``bounds`` or registered with ``kind="bound"``;
        ``"reference"`` (in ``references``); ``"published"`` for a label ending in
        :data:`PUBLISHED_SUFFIX`; else ``"classical"``.
    """
    from vibrogym import baselines

    if is_agent:
        return "gradient" if any(a in GRADIENT_ALGOS for a in algos) else "agent"
    base = name.removesuffix(PUBLISHED_SUFFIX)
    spec = baselines.describe().get(base)
    if name in bounds or base in bounds or getattr(spec, "kind", "controller") == "bound":
        return "bound"
    if name in references:
        return "reference"
    return "published" if name != base else "classical"


def png(fig) -> str:
    """A matplotlib figure as a ``data:image/png;base64,...`` URI."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def img(uri: str, alt: str) -> str:
    return f"<img alt='{esc(alt, quote=True)}' src='{uri}'>"


def table(cols, rows, classes=None, css_class: str = "board", name_col: int = 1) -> str:
    """An HTML table; ``rows`` are lists of cell strings (escaped here) or ``(html,)``
    tuples (trusted markup built by this module); ``classes`` one CSS class per row."""

    def cell(tag, c, i):
        body = c[0] if isinstance(c, tuple) else esc(str(c))
        return f"<{tag}{' class=name' if i == name_col else ''}>{body}</{tag}>"

    out = [
        f'<table class="{css_class}"><tr>'
        + "".join(cell("th", c, i) for i, c in enumerate(cols))
        + "</tr>"
    ]
    for k, r in enumerate(rows):
        cls = f" class='{esc(classes[k], quote=True)}'" if classes else ""
        out.append(f"<tr{cls}>" + "".join(cell("td", c, i) for i, c in enumerate(r)) + "</tr>")
    return "\n".join(out + ["</table>"])


def page(
    title: str, intro: list[str], summary: str, sections: list[tuple[str, str, str]], notes=()
) -> str:
    """The whole page: title, intro lines, the summary, a table of contents of
    ``sections`` (``(anchor, title, body html)``), the sections and the notes."""
    toc = "".join(f"<li><a href='#{a}'>{esc(t)}</a></li>" for a, t, _ in sections)
    out = [
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(title)}</title>",
        f"<style>{CSS}</style></head><body>",
        f"<h1>{esc(title)}</h1>",
    ]
    out += [f"<p class='note'>{esc(line)}</p>" for line in intro]
    out.append(f"<h2 id='summary'>Summary</h2>{summary}")
    out.append(f"<nav><h2 id='contents'>Contents</h2><ul>{toc}</ul></nav>")
    for a, t, body in sections:
        out.append(
            f"<section><h2 id='{a}'>{esc(t)}</h2>{body}"
            f"<p class='note'><a href='#summary'>back to the summary</a></p></section>"
        )
    out += [f"<p class='note'>Note: {esc(n)}</p>" for n in notes]
    out.append("</body></html>")
    return "\n".join(out)


def log_axis(values) -> bool:
    """True if the finite ``values`` are all positive and span more than a factor of 10."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return bool(v.size and np.all(v > 0) and v.max() > 10 * v.min())


def score_chart(items, xlabel: str, ref_line: float | None = 1.0) -> str | None:
    """Dot-and-interval chart, best at the top.

    ``items``: ``(name, kind, centre, low, high)`` (``low``/``high`` NaN: no interval),
    in display order. Log x axis when every finite value is positive and they span more
    than a factor of 10 (cost ratios: 0.01 to 1000), else linear.
    """
    from vibrogym.envs.rendering import new_figure

    items = [i for i in items if np.isfinite(i[2])]
    if not items:
        return None
    log = log_axis([v for i in items for v in i[2:]])
    height = 110 + 22 * len(items)
    fig = new_figure(640, height)
    ax = fig.add_axes([0.3, 55 / height, 0.66, 1 - 105 / height])
    seen = set()
    for y, (name, kind, c, lo, hi) in zip(range(len(items))[::-1], items):
        colour, marker, filled, label = KINDS.get(kind, KINDS["classical"])
        err = None
        if np.isfinite(lo) and np.isfinite(hi):
            err = [[max(c - lo, 0.0)], [max(hi - c, 0.0)]]
        ax.errorbar(
            [c],
            [y],
            xerr=err,
            fmt=marker,
            color=colour,
            ms=7,
            capsize=3,
            mfc=colour if filled else "white",
            ls="none",
            label=None if kind in seen else label,
        )
        seen.add(kind)
    if ref_line is not None and (not log or ref_line > 0):
        ax.axvline(ref_line, color="k", ls="--", lw=0.8)
    if log:
        ax.set_xscale("log")
    ax.set_yticks(range(len(items))[::-1], [i[0] for i in items], fontsize=LABEL_FONT)
    ax.set_ylim(-0.7, len(items) - 0.3)
    ax.grid(True, axis="x", which="both", alpha=0.3)
    ax.set_xlabel(xlabel + (" (log scale)" if log else ""), fontsize=LABEL_FONT)
    ax.legend(
        fontsize=SMALL_FONT,
        loc="lower left",
        bbox_to_anchor=(0.0, 1.01),
        ncol=4,
        frameon=False,
        borderaxespad=0.0,
    )
    return png(fig)


#: SI prefixes for the response axes: exponent -> symbol.
_PREFIX = {-9: "n", -6: "µ", -3: "m", 0: ""}


def _scaled(label: str, peak: float) -> tuple[str, float]:
    """``("x left (µm)", 1e6)`` for ``"x left (m)"`` and a peak of 1e-5: a prefix for
    the SI units m, V, A, N so the axis needs no "1e-5" offset."""
    m = re.fullmatch(r"(?P<name>.*)\((?P<unit>m|V|A|N)\)", label)
    if m is None or not np.isfinite(peak) or peak <= 0:
        return label, 1.0
    exp = int(min(max(math.floor(math.log10(peak) / 3) * 3, -9), 0))
    return f"{m.group('name')}({_PREFIX[exp]}{m.group('unit')})", 10.0**-exp


def _humanise(name: str) -> str:
    """``sensor1`` -> ``sensor 1``, ``tip_deflection`` -> ``tip deflection``."""
    return re.sub(r"(?<=[A-Za-z])(?=\d)", " ", str(name).replace("_", " ")).strip()


@functools.lru_cache(maxsize=32)
def _labels(env_id: str, kwargs_json: str) -> tuple[str, ...]:
    import gymnasium as gym

    from vibrogym.envs.catalog import check_env_id

    # the id comes from a store row: checked before gym.make, which would import a
    # 'module:Name' id's module
    env = gym.make(check_env_id(env_id, field="store row env_id"), **json.loads(kwargs_json))
    # the design interface: duck-typed (a plugin's env may be a row's env too)
    unwrapped: Any = env.unwrapped
    try:
        hints = unwrapped.evaluation_hints()
    finally:
        env.close()
    return tuple(
        f"{_humanise(name)} ({unit})" for name, unit in zip(hints.output_names, hints.output_units)
    )


def output_labels(env_id: str, env_kwargs: dict | None, n: int) -> list[str]:
    """Names and units of the ``n`` scored outputs, e.g. ``"sensor 1 (V)"``.

    Names and units from the env core's ``evaluation_hints()`` (``output_names``,
    ``output_units``). Falls back to ``"output k"`` where the env cannot be made or
    publishes less.
    """
    try:
        labels = list(_labels(env_id, json.dumps(env_kwargs or {}, sort_keys=True)))
    except Exception:  # noqa: BLE001 - a label is never worth failing the page over
        labels = []
    return labels[:n] + [f"output {k + 1}" for k in range(len(labels), n)]


def response_chart(
    curves: dict[str, np.ndarray], fs: float, labels: list[str], mode_freqs=()
) -> str:
    """Time responses (left) and amplitude spectra (right), one row per output.

    ``curves``: legend label -> ``(T, p)`` outputs; the first is drawn grey (the open loop).
    """
    from vibrogym.envs.rendering import new_figure

    first = next(iter(curves.values()))
    p = first.shape[1]
    fig = new_figure(900, 60 + 190 * p)
    colours = ["0.6", "tab:red", "tab:blue", "tab:orange", "tab:green", "tab:purple"]
    axes = fig.subplots(p, 2, squeeze=False)
    fig.subplots_adjust(
        left=0.1,
        right=0.98,
        top=1 - 30 / (60 + 190 * p),
        bottom=45 / (60 + 190 * p),
        hspace=0.55,
        wspace=0.22,
    )
    for k in range(p):
        at, af = axes[k]
        label, scale = _scaled(
            labels[k], max(float(np.max(np.abs(y[:, k]), initial=0.0)) for y in curves.values())
        )
        for (name, y), colour in zip(curves.items(), colours):
            t = np.arange(y.shape[0]) / fs
            at.plot(t, scale * y[:, k], color=colour, lw=0.8, label=name)
            f = np.fft.rfftfreq(y.shape[0], 1 / fs)
            af.semilogy(
                f, scale * np.abs(np.fft.rfft(y[:, k])) / y.shape[0] + 1e-30, color=colour, lw=0.8
            )
        for fk in mode_freqs:
            af.axvline(fk, color="k", ls=":", lw=0.8)
        at.set_title(label, fontsize=TITLE_FONT)
        at.set_ylabel(label, fontsize=LABEL_FONT)
        af.set_title(f"{label}: amplitude spectrum (modes dotted)", fontsize=TITLE_FONT)
        unit = re.search(r"\(([^()]*)\)$", label)
        af.set_ylabel("|FFT| / N" + (f" ({unit.group(1)})" if unit else ""), fontsize=LABEL_FONT)
        if k == 0:
            at.legend(fontsize=SMALL_FONT)
    axes[-1][0].set_xlabel("time (s)")
    axes[-1][1].set_xlabel("frequency (Hz)")
    return png(fig)


def evaluation_history(agent_dir: str | Path) -> list[dict] | None:
    """The periodic evaluations ``vibrogym train`` stored with an agent (JSON, never code):
    ``logs/evaluations.json`` or ``evaluations.json``; None where neither exists or
    parses as a list."""
    from vibrogym.agents.directory import read_agent_json

    for rel in ("logs/evaluations.json", "evaluations.json"):
        data = read_agent_json(Path(agent_dir) / rel)
        if isinstance(data, list):
            return data
    return None


def learning_curve(agents: dict[str, str], metric: str = "lq_cost") -> tuple[str | None, list]:
    """Learning curves (``metric`` of the periodic training evaluations vs env steps) of
    ``agents`` (label -> agent directory); ``(png or None, labels with no history)``."""
    from vibrogym.envs.rendering import new_figure

    curves, missing = {}, []
    for label, path in sorted(agents.items()):
        hist = evaluation_history(path) or []
        pts = [
            (h["step"], h["metrics"][metric])
            for h in hist
            if isinstance(h, dict)
            and isinstance(h.get("metrics"), dict)
            and isinstance(h["metrics"].get(metric), (int, float))
            and isinstance(h.get("step"), (int, float))
        ]
        if pts:
            curves[label] = np.array(pts, dtype=float)
        else:
            missing.append(label)
    if not curves:
        return None, missing
    fig = new_figure(620, 300)
    ax = fig.add_axes([0.12, 0.16, 0.84, 0.72])
    for label, c in curves.items():
        ax.plot(c[:, 0], c[:, 1], marker="o", ms=3, lw=1, label=label)
    if all(np.all(c[:, 1] > 0) for c in curves.values()):
        ax.set_yscale("log")
    _steps_axis(ax, [c[:, 0] for c in curves.values()])
    ax.set_ylabel(f"{metric} (training evaluation)")
    ax.set_title(
        "learning curves: periodic evaluations stored by `vibrogym train`", fontsize=TITLE_FONT
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=SMALL_FONT)
    return png(fig), missing


def _steps_axis(ax, steps) -> None:
    """The env-steps x axis of a learning-curve chart: logarithmic when every step is
    positive (budgets of 1e5 and 1e6 on one chart: a linear axis squeezes the 1e5 curves
    into its first tenth), else linear."""
    if all(np.all(np.asarray(s) > 0) for s in steps):
        ax.set_xscale("log")
        ax.set_xlabel("env steps (log scale)", fontsize=LABEL_FONT)
    else:
        ax.set_xlabel("env steps", fontsize=LABEL_FONT)
    ax.tick_params(labelsize=SMALL_FONT)


def validation_curve(agent_dir: str | Path) -> dict | None:
    """``{"steps", "scores", "selected"}`` from an agent's ``learning_curve.json`` (JSON,
    never code; written by ``vibrogym train --task``); None where there is none."""
    from vibrogym.agents.directory import read_agent_json

    data = read_agent_json(Path(agent_dir) / "learning_curve.json")
    try:
        pts = [(float(p["step"]), float(p["validation_score"])) for p in data["points"]]
        selected = float(data["selected_step"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not pts:
        return None
    steps, scores = np.array(sorted(pts)).T
    return {"steps": steps, "scores": scores, "selected": selected}


def validation_bands(agents: dict[str, str]) -> tuple[dict, list]:
    """Per board row (labels ``<family>.s<seed>``, grouped as the task board groups them:
    :func:`~vibrogym.agents.submission.agent_row`): ``{"steps", "median", "q25", "q75",
    "seeds", "selected"}`` over the training seeds, at the steps every seed evaluated; and
    the labels with no ``learning_curve.json``."""
    from vibrogym.agents.submission import agent_row

    by_family: dict[str, list[dict]] = {}
    missing: list[str] = []
    for label, path in sorted(agents.items()):
        curve = validation_curve(path)
        if curve is None:
            missing.append(label)
        else:
            by_family.setdefault(agent_row(label, path)[0], []).append(curve)
    out = {}
    for family, curves in by_family.items():
        common = sorted(set.intersection(*(set(c["steps"]) for c in curves)))
        if not common:
            continue
        y = np.array(
            [[c["scores"][np.searchsorted(c["steps"], s)] for s in common] for c in curves]
        )
        q25, med, q75 = np.percentile(y, [25, 50, 75], axis=0)
        out[family] = {
            "steps": np.array(common),
            "median": med,
            "q25": q25,
            "q75": q75,
            "seeds": len(curves),
            "selected": [c["selected"] for c in curves],
        }
    return out, missing


def validation_figure(bands: dict, title: str = "validation score during training"):
    """A matplotlib figure of :func:`validation_bands` (median line, IQR band, selected
    checkpoints as ticks on the axis), or None when ``bands`` is empty."""
    from vibrogym.envs.rendering import new_figure

    if not bands:
        return None
    fig = new_figure(620, 320)
    ax = fig.add_axes([0.12, 0.15, 0.84, 0.73])
    for k, (family, b) in enumerate(sorted(bands.items())):
        colour = f"C{k % 10}"
        ax.plot(
            b["steps"],
            b["median"],
            color=colour,
            marker="o",
            ms=3,
            lw=1.2,
            label=f"{family} (median of {b['seeds']} seeds, IQR band)",
        )
        ax.fill_between(b["steps"], b["q25"], b["q75"], color=colour, alpha=0.2, lw=0)
        ax.plot(
            b["selected"],
            np.full(len(b["selected"]), np.nanmin(b["q25"])),
            "|",
            color=colour,
            ms=10,
            mew=1.5,
        )
    if all(np.all(b["q25"] > 0) for b in bands.values()):
        ax.set_yscale("log")
    _steps_axis(ax, [b["steps"] for b in bands.values()])
    ax.set_ylabel("validation score (mean cost ratio)")
    ax.set_title(f"{title}; | = selected checkpoints", fontsize=TITLE_FONT)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=SMALL_FONT)
    return fig


def learning_section(agents: dict[str, str]) -> str:
    """The learning-curve block of a section: the validation bands of the agents that
    store ``learning_curve.json``, the training evaluations of the others, and a "no
    learning curve stored" note naming the agents with neither."""
    if not agents:
        return ""
    out = ["<h3>Learning curves</h3>"]
    bands, rest = validation_bands(agents)
    fig = validation_figure(bands)
    if fig is not None:
        out.append(img(png(fig), "validation learning curves"))
        out.append(
            "<p class='note'>validation score (mean cost ratio over the task's "
            "validation runs, the checkpoint-selection score; never the test split) "
            "against env steps: median over training seeds, band from the 25th to the "
            "75th percentile.</p>"
        )
    uri, missing = learning_curve({lab: agents[lab] for lab in rest}) if rest else (None, [])
    if uri:
        out.append(img(uri, "learning curves"))
        out.append(
            "<p class='note'>lq_cost of the periodic evaluation episodes during "
            "training (the env's default scenario, not this board's test split).</p>"
        )
    if missing:
        out.append(
            "<p class='missing'>no learning curve stored for: "
            + esc(", ".join(missing))
            + " (the agent directory has no "
            "evaluations.json)</p>"
        )
    return "\n".join(out)


def fmt_ci(centre: float, low: float, high: float) -> str:
    """``"0.225 [0.15, 0.3]"``, ``"0.225"`` without an interval, ``"-"`` without a value."""
    if centre is None or not math.isfinite(centre):
        return "-"
    if not (math.isfinite(low) and math.isfinite(high)):
        return f"{centre:.4g}"
    return f"{centre:.4g} [{low:.4g}, {high:.4g}]"
