"""Some rows of a task board: a task's test split for chosen controllers and agents only.

``vibrogym bench --task NAME --agent DIR`` runs every applicable baseline and the bundled
agents too; on a shared machine this script runs the same jobs (:func:`vibrogym.tasks.jobs.task_jobs`,
the same runner, the same store format) for a subset of rows and prints the board
(:func:`vibrogym.evaluation.task_board.build_board`: IQM cost ratio, bootstrap CI,
normalised score, P(better than the reference)). ``open_loop`` (every cost ratio's
reference) and the task's ``normalise_by`` bound always run; a chosen baseline that the
task tunes plays its grid on the validation split first and the test split with the
selected options and as published (``<name>.published``), as in ``bench --task``. Results go to ``--store``
(resumable, like ``bench``).

Usage::

    PYTHONPATH=. python benchmarks/task_rows.py --task inverted_l_payload \\
        --controllers lqg lqg_robust --bundled ppo --agent runs/apg-s1 --store /tmp/rows.sqlite
"""

from __future__ import annotations

import argparse
from pathlib import Path

from vibrogym import baselines
from vibrogym.evaluation import task_board
from vibrogym.evaluation.runner import run_jobs
from vibrogym.evaluation.store import ResultStore
from vibrogym.tasks import load_task
from vibrogym.agents.submission import split_label
from vibrogym.tasks.jobs import task_jobs
from vibrogym.tasks.tuning import select, validation_jobs


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", required=True)
    p.add_argument("--controllers", nargs="*", default=[], help="baseline names")
    p.add_argument(
        "--bundled",
        nargs="*",
        default=[],
        help="bundled reference agent families (ppo, sac, td3, recurrent_ppo)",
    )
    p.add_argument("--agent", action="append", default=[], help="agent directory (repeatable)")
    p.add_argument("--store", required=True)
    p.add_argument("--workers", type=int, default=1)
    args = p.parse_args(argv)
    task = load_task(args.task)
    keep = {"open_loop", *([task.normalise_by] if task.normalise_by else []), *args.controllers}
    available = lambda env_id: sorted(keep & set(baselines.available(env_id)))  # noqa: E731
    mine = {str(Path(a).resolve()) for a in args.agent}
    with ResultStore(args.store) as store:
        # the chosen baselines' tuning grids on the validation split first (protocol v2)
        run_jobs(validation_jobs(task, available), store, workers=args.workers, progress=False)
        selections = select(task, store, available)
        jobs = [
            j
            for j in task_jobs(
                task,
                args.agent,
                bundled=bool(args.bundled),
                available=available,
                selections=selections,
            )
            if j.controller_spec.agent is None
            or j.controller_spec.agent in mine
            or split_label(j.controller)[0] in args.bundled
        ]
        counts = run_jobs(jobs, store, workers=args.workers, progress=False)
        print(counts)
        print(
            task_board.to_markdown(
                [
                    task_board.build_board(
                        store, task, tuning={b: s.as_row() for b, s in selections.items()}
                    )
                ]
            )
        )
    return 0 if counts["failed"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
