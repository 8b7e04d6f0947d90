"""Some rows of a task board: a task's test split for chosen controllers and agents only.

``vibrogym bench --task NAME --agent DIR`` runs every applicable baseline and the bundled
agents too; on a shared machine this script runs the same jobs (:func:`vibrogym.tasks.jobs.task_jobs`,
the same runner, the same store format) for a subset of rows and prints the board
(:func:`vibrogym.evaluation.task_board.build_board`: IQM cost ratio, bootstrap CI,
normalised score, P(better than the reference)). ``open_loop`` (every cost ratio's
reference) and the task's ``normalise_by`` bound always run. Results go to ``--store``
(resumable, like ``bench``).

Usage::

    PYTHONPATH=. python benchmarks/task_rows.py --task inverted_l_payload \\
        --controllers lqg lqg_robust --bundled ppo --agent runs/apg-s1 --store /tmp/rows.sqlite
"""

from __future__ import annotations

import argparse
from pathlib import Path

from vibrogym.evaluation import task_board
from vibrogym.evaluation.runner import run_jobs
from vibrogym.evaluation.store import ResultStore
from vibrogym.tasks import load_task
from vibrogym.tasks.jobs import split_label, task_jobs


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", required=True)
    p.add_argument("--controllers", nargs="*", default=[], help="baseline names")
    p.add_argument("--bundled", nargs="*", default=[],
                   help="bundled reference agent families (ppo, sac, td3, recurrent_ppo)")
    p.add_argument("--agent", action="append", default=[], help="agent directory (repeatable)")
    p.add_argument("--store", required=True)
    p.add_argument("--workers", type=int, default=1)
    args = p.parse_args(argv)
    task = load_task(args.task)
    keep = {"open_loop", *([task.normalise_by] if task.normalise_by else []), *args.controllers}
    mine = {str(Path(a).resolve()) for a in args.agent}
    jobs = [j for j in task_jobs(task, args.agent, bundled=bool(args.bundled))
            if j.controller in keep or j.controller_spec.agent in mine
            or j.controller_spec.agent is not None
            and split_label(j.controller)[0] in args.bundled]
    with ResultStore(args.store) as store:
        counts = run_jobs(jobs, store, workers=args.workers, progress=False)
        print(counts)
        print(task_board.to_markdown([task_board.build_board(store, task)]))
    return 0 if counts["failed"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
