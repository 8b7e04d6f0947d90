"""``vibrogym evaluate --task NAME``: one row of a task's board, scored on its test split.

The row (``--agent DIR`` or ``--controller NAME|DIR``) plays the task's test split (or
``--split validation``) beside the open loop and the task's ``normalise_by`` bound
(:func:`vibrogym.tasks.jobs.row_jobs`), through the batched runner
(:func:`vibrogym.evaluation.runner.run_jobs`, in this process), into a results store: a
temporary one by default, or ``--store PATH`` (e.g. ``results/tasks.sqlite`` after
``bench --task``: runs already there are reused, and the reference's runs give the
P(improvement) column). The numbers are the board's own
(:func:`vibrogym.evaluation.task_board.build_board`): the primary score's IQM with its
95 % hierarchical bootstrap CI, the normalised score, P(improvement) where the store holds
the reference's runs, peak command and saturated fraction; then the score per scenario
and over all runs (IQM and mean).
"""

from __future__ import annotations

import dataclasses
import json
import math
import tempfile
import time
from pathlib import Path

from vibrogym.errors import InputFileError, ParameterError

#: Output formats of ``evaluate --task``.
FORMATS = ("table", "json", "csv")
#: Flags of ``evaluate --env`` that a task's split fixes itself.
_NOT_WITH_TASK = ("env", "scenario", "scenario_option", "episode_length_s")


def check_args(args) -> None:
    """Refuse the flags a task's split already fixes, and a row given twice or not at all."""
    given = [f"--{k.replace('_', '-')}" for k in _NOT_WITH_TASK if getattr(args, k, None)]
    if args.seeds is not None:
        given.append("--seeds")
    if given:
        raise ParameterError(
            f"{', '.join(given)}: not with --task (the task's "
            f"{args.split} split fixes the env, scenarios, seeds and "
            f"episode length)"
        )
    if (args.agent is None) == (args.controller is None):
        raise ParameterError("--task needs exactly one of --agent DIR and --controller NAME")


def _row(args, task, options):
    """``(label, jobs)`` of the row that ``--agent`` / ``--controller`` names."""
    from vibrogym.commands.evaluate import agent_dir
    from vibrogym.tasks.jobs import row_jobs

    path = (
        agent_dir(args.agent, "--agent")
        if args.agent is not None
        else agent_dir(args.controller, "--controller")
    )
    if path is not None:
        if options:
            raise ParameterError(
                f"--option {sorted(options)} applies to baselines; a saved "
                f"agent takes no design options"
            )
        return row_jobs(task, agent=path, split=args.split)
    return row_jobs(task, baseline=args.controller, options=options, split=args.split)


def _versioned(jobs, store):
    """``jobs`` added to their suite's current version in ``store`` (so a store that
    ``bench --task`` wrote keeps its rows current), or unversioned where it has none."""
    current = store.current_version(jobs[0].suite)
    return [dataclasses.replace(j, suite_version=current) for j in jobs]


def evaluate_task(args, options: dict) -> int:
    """Play the row (see the module docstring), print it in ``args.format``; exit code 1
    when a job failed."""
    from vibrogym.commands._common import open_store
    from vibrogym.evaluation import task_board
    from vibrogym.evaluation.preflight import check_jobs
    from vibrogym.evaluation.runner import run_jobs
    from vibrogym.tasks import load_task

    check_args(args)
    task = load_task(args.task)
    label, jobs = _row(args, task, options)
    # nothing runs before a bad name, option or (untrusted) agent is reported
    check_jobs(jobs, args.trust_agent)
    with tempfile.TemporaryDirectory(prefix="vibrogym-evaluate-") as tmp:
        path = args.store or Path(tmp) / "evaluate.sqlite"
        if args.store and Path(args.store).is_dir():
            raise InputFileError(f"--store {args.store!r} is a directory; name a file in it")
        with open_store(path, must_exist=False) as store:
            start = time.perf_counter()
            counts = run_jobs(
                _versioned(jobs, store),
                store,
                backend="serial",
                progress=args.progress,
                trust_agents=args.trust_agent,
                exact_agents=args.exact_agents,
            )
            wall_s = time.perf_counter() - start
            board = task_board.build_board(store, task, split=args.split)
    row = next((r for r in board.rows if r.name == task_row_family(label)), None)
    if row is None:
        raise ParameterError(
            f"{label}: no finished run on the {args.split} split "
            f"({counts['failed']} of {counts['total']} jobs failed)"
        )
    shown = [
        r for r in board.rows if r is not row and (r.kind == "bound" or r.name == "open_loop")
    ] + [row]
    print(
        {"table": _table, "json": _json, "csv": _csv}[args.format](
            board, row, shown, wall_s, counts
        )
    )
    return 1 if counts["failed"] else 0


def task_row_family(label: str) -> str:
    """The board row a job label belongs to (an agent's ``<family>.s<seed>`` -> family)."""
    from vibrogym.agents.submission import split_label

    return split_label(label)[0]


def per_scenario(board, row) -> list[dict]:
    """The row's primary score per scenario of the board's split, then over all its runs:
    ``{"scenario", "n_runs", "score_iqm", "score_mean"}``. The IQMs are the board's
    (:attr:`~vibrogym.evaluation.task_board.Row.per_scenario` and the row's score); the
    last entry, scenario ``"all"``, is the mean row (IQM over every run and plain mean)."""
    from vibrogym.evaluation import task_board

    out = []
    for sc in [s.name for s in board.scenarios]:
        runs = [x for xs in row.runs.get(sc, {}).values() for x in xs]
        if runs:
            out.append(
                {
                    "scenario": sc,
                    "n_runs": len(runs),
                    "score_iqm": row.per_scenario[sc],
                    "score_mean": sum(runs) / len(runs),
                }
            )
    record = task_board.row_record(board, row)
    return out + [
        {
            "scenario": "all",
            "n_runs": record["n_runs"],
            "score_iqm": record["score_iqm"],
            "score_mean": record["score_mean"],
        }
    ]


def _number(x) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.4g}"


def _table(board, row, shown, wall_s, counts) -> str:
    """Markdown tables: the board's columns (without the rank, which would rank against
    whatever the store holds) for the row and its context rows, then the score per scenario
    with the mean row."""
    from vibrogym.evaluation import markdown as md, task_board

    t = board.task
    cols = task_board.columns(board)[1:]
    lines = [
        f"{t.name} (v{t.version}), {board.split} split: {len(board.scenarios)} scenarios "
        f"x {len(board.seeds)} evaluation seeds; row {row.name} ({row.kind}); "
        f"{counts['done']} runs played, {counts['skipped']} reused, {counts['failed']} "
        f"failed, {wall_s:.1f} s",
        "",
    ]
    lines += md.table(cols, (task_board.cells(board, r)[1:] for r in shown))
    score = t.primary_score
    lines += ["", f"{row.name}: {score} per scenario", ""]
    lines += md.table(
        ["scenario", "runs", f"{score} IQM", f"{score} mean"],
        (
            [p["scenario"], p["n_runs"], _number(p["score_iqm"]), _number(p["score_mean"])]
            for p in per_scenario(board, row)
        ),
    )
    lines += [""] + [
        f"note: {n}" for n in board.notes if n.startswith(row.name) or "P(improvement)" in n
    ]
    return "\n".join(lines).rstrip()


def _json(board, row, shown, wall_s, counts) -> str:
    """One JSON object: ``task``, ``split``, ``controller``, ``rows`` (the board's
    :func:`~vibrogym.evaluation.task_board.row_record` of the row and its context rows),
    ``per_scenario`` (:func:`per_scenario`), ``jobs`` (counts) and ``wall_time_s``;
    non-finite numbers become null."""
    from vibrogym.evaluation import task_board

    def finite(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: finite(x) for k, x in v.items()}
        if isinstance(v, list):
            return [finite(x) for x in v]
        return v

    out = {
        "task": board.task.name,
        "version": board.task.version,
        "split": board.split,
        "controller": row.name,
        "rows": [task_board.row_record(board, r) for r in shown],
        "per_scenario": per_scenario(board, row),
        "jobs": counts,
        "wall_time_s": round(wall_s, 2),
    }
    return json.dumps(finite(out), allow_nan=False, indent=1)


def _csv(board, row, shown, wall_s, counts) -> str:
    """The board's own CSV (:func:`~vibrogym.evaluation.task_board.to_csv`) of the row and
    its context rows."""
    from vibrogym.evaluation import task_board

    return task_board.to_csv([dataclasses.replace(board, rows=shown)]).rstrip()
