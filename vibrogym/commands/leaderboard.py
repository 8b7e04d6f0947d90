"""``vibrogym leaderboard``: render the results store as Markdown, CSV or HTML."""

from __future__ import annotations

from pathlib import Path

from vibrogym.errors import ParameterError


def add_parser(sub):
    p = sub.add_parser("leaderboard", help="render results as Markdown, CSV or HTML",
                       description="Aggregate the finished jobs of a results store per env and "
                                   "scenario (mean and spread over seeds).")
    p.add_argument("--store", default="results/quick.sqlite", help="results database")
    p.add_argument("--suite", default=None, help="only this suite's jobs")
    p.add_argument("--task", default=None, metavar="NAME",
                   help="render the task leaderboard of a task ('all': every bundled task) "
                        "from a store written by `bench --task`")
    p.add_argument("--format", choices=["markdown", "csv", "html"], default="markdown")
    p.add_argument("--output", default=None, help="write to this file instead of stdout")
    return p


def run(args) -> int:
    from vibrogym.evaluation.leaderboard import build_tables, to_csv, to_html, to_markdown
    from vibrogym.evaluation.store import ResultStore

    if not Path(args.store).exists():
        raise ParameterError(f"--store {args.store!r} does not exist (run `vibrogym bench` first)")
    if args.task is not None:
        return _write(args, _task_text(args))
    with ResultStore(args.store) as store:
        tables = build_tables(store, suite=args.suite)
        text = {"markdown": lambda: to_markdown(tables), "csv": lambda: to_csv(tables),
                "html": lambda: to_html(tables, store)}[args.format]()
    return _write(args, text)


def _task_text(args) -> str:
    from vibrogym.evaluation import task_board
    from vibrogym.evaluation.store import ResultStore
    from vibrogym.tasks import available_tasks, load_task

    tasks = [load_task(n) for n in (available_tasks() if args.task == "all" else [args.task])]
    with ResultStore(args.store) as store:
        boards = [task_board.build_board(store, t) for t in tasks]
    return {"markdown": task_board.to_markdown, "csv": task_board.to_csv,
            "html": task_board.to_html}[args.format](boards)


def _write(args, text: str) -> int:
    if args.output:
        Path(args.output).write_text(text)
        print(f"wrote {args.output}")
    else:
        print(text)
    return 0
