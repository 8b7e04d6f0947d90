"""The test-evaluation log (protocol v2): every scoring of every recipe on a task's test split.

A recipe that is changed after its test score was seen (a retrained agent, an edited
baseline option) gets a new job key (the key hashes the controller's options and an
agent's file digest), and the results store never deletes a row: the old runs stay as
*stale* rows of the task's test suite. This module lists them all, current and replaced,
so a reader can check that no recipe was tuned on the test split: one line per (task
version, label, controller configuration) with when it was first and last scored, its
run count, its mean primary score and whether it is still the current definition.

Rendered by ``vibrogym leaderboard --task all --test-log`` (Markdown); the committed page
is ``docs/test_log.md``, linked from ``docs/leaderboard.md``. It covers what the store it
reads has seen: a store rebuilt from scratch starts a new log.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import math
import re
from collections import defaultdict
from dataclasses import dataclass

from vibrogym.schema import canonical_json

__all__ = ["LogEntry", "test_log", "to_markdown"]


@dataclass(frozen=True)
class LogEntry:
    """One recipe's test evaluations under one task version."""

    suite: str
    label: str
    recipe: str  # 12 hex digits of the controller configuration's hash
    description: str  # baseline and options, or agent directory name and digest
    first_s: float  # Unix time of the first finished run
    last_s: float
    n_runs: int
    mean_score: float  # mean primary score of the done runs (cost ratio where it applies)
    current: bool  # in the suite's current definition (not replaced)


def _describe(ctrl: dict) -> str:
    if ctrl.get("agent"):
        name = str(ctrl["agent"]).rstrip("/").rsplit("/", 1)[-1]
        return f"agent {name} (files {str(ctrl.get('digest') or '?')[:12]})"
    opts = ctrl.get("options") or {}
    shown = {k: v for k, v in opts.items() if k != "prior"}
    text = f"baseline {ctrl.get('baseline')}"
    if shown:
        text += " " + ", ".join(f"{k}={v!r}" for k, v in sorted(shown.items()))
    if "prior" in opts:
        text += " + declared prior"
    return text


def test_log(store, tasks) -> list[LogEntry]:
    """Every test-split recipe of ``tasks`` (any version) stored in ``store``.

    Parameters
    ----------
    store : vibrogym.evaluation.store.ResultStore
    tasks : iterable of vibrogym.tasks.Task
        Their test suites ``<name>-v<k>`` for every version ``k`` found in the store are
        read (validation suites are not: selecting on them is the rule).

    Returns
    -------
    list of LogEntry
        Sorted by task version, then first scoring time, then label.
    """
    names = {t.name: t for t in tasks}
    pattern = re.compile(r"^(?P<name>[a-z][a-z0-9_]*)-v(?P<v>\d+)$")
    groups = defaultdict(list)
    open_loop = {}
    suites: dict[str, str] = {}  # a stored test suite -> the name of its task
    for r in store.rows(status=None):
        m = pattern.match(r.suite)
        if not m or m["name"] not in names:
            continue
        suites[r.suite] = m["name"]
        ctrl = dict((r.config or {}).get("controller") or {})
        ctrl.pop("label", None)
        recipe = hashlib.sha256(canonical_json(ctrl).encode()).hexdigest()[:12]
        groups[(r.suite, r.controller, recipe)].append((r, ctrl))
        if r.controller == "open_loop" and r.status == "done":
            open_loop[(r.suite, r.scenario, r.seed)] = float(r.metrics["lq_cost"])
    stale = set().union(*(store.stale_keys(s) for s in suites)) if suites else set()
    out = []
    for (suite, label, recipe), runs in groups.items():
        task = names[suites[suite]]
        scores = []
        for r, _ in runs:
            if r.status != "done":
                continue
            j = float(r.metrics["lq_cost"])
            if task.primary_score == "lq_cost":
                scores.append(j)
            elif open_loop.get((suite, r.scenario, r.seed)):
                scores.append(j / open_loop[(suite, r.scenario, r.seed)])
        times = [r.finished_at for r, _ in runs]
        out.append(
            LogEntry(
                suite,
                label,
                recipe,
                _describe(runs[0][1]),
                min(times),
                max(times),
                len(runs),
                math.fsum(scores) / len(scores) if scores else math.nan,
                any(r.key not in stale for r, _ in runs),
            )
        )
    return sorted(out, key=lambda e: (e.suite, e.first_s, e.label))


def _utc(t: float) -> str:
    return _dt.datetime.fromtimestamp(t, _dt.timezone.utc).strftime("%Y-%m-%d %H:%M")


def to_markdown(entries: list[LogEntry]) -> str:
    """One table per task version: label, recipe, what it is, first / last scored (UTC),
    runs, mean score, current or replaced."""
    if not entries:
        return "(no test evaluations in this store)\n"
    parts = []
    for suite in sorted({e.suite for e in entries}):
        rows = [e for e in entries if e.suite == suite]
        parts += [
            f"### {suite}",
            "",
            "| label | recipe | configuration | first scored (UTC) | last scored (UTC) "
            "| runs | mean score | status |",
            "|---|---|---|---|---|---|---|---|",
        ]
        parts += [
            f"| {e.label} | `{e.recipe}` | {e.description} | {_utc(e.first_s)} | "
            f"{_utc(e.last_s)} | {e.n_runs} | "
            f"{'-' if math.isnan(e.mean_score) else f'{e.mean_score:.4g}'} | "
            f"{'current' if e.current else 'replaced'} |"
            for e in rows
        ]
        parts.append("")
    return "\n".join(parts)
