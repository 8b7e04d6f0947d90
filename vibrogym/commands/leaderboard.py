"""``vibrogym leaderboard``: render the results store as Markdown, CSV or HTML."""

from __future__ import annotations

import sys

from vibrogym.commands._common import (
    default_store,
    named_tasks,
    open_store,
    output_file,
    task_boards,
)
from vibrogym.errors import InputFileError, ParameterError


def add_parser(sub):
    p = sub.add_parser(
        "leaderboard",
        help="render results as Markdown, CSV or HTML",
        description="Aggregate the finished jobs of a results store per suite, env "
        "and scenario (mean and spread over seeds). Opens the store "
        "read-only. Exit code 1 if damaged rows were left out.",
    )
    p.add_argument(
        "--store",
        default=None,
        help=f"results database (default: {default_store('quick')}; with --task "
        f"{default_store('tasks')}, which `bench --task` writes)",
    )
    p.add_argument("--suite", default=None, help="only this suite's jobs")
    p.add_argument(
        "--task",
        default=None,
        metavar="NAME",
        help="render the task leaderboard of a task ('all': every bundled task) "
        "from a store written by `bench --task`",
    )
    p.add_argument("--format", choices=["markdown", "csv", "html"], default="markdown")
    p.add_argument("--output", default=None, help="write to this file instead of stdout")
    p.add_argument(
        "--include-stale",
        action="store_true",
        help="also show jobs of earlier definitions of a suite (own tables)",
    )
    p.add_argument(
        "--test-log",
        action="store_true",
        help="with --task: instead of the board, the test-evaluation log (every "
        "recipe ever scored on the tasks' test splits, current and replaced; "
        "Markdown)",
    )
    return p


def run(args) -> int:
    from vibrogym.evaluation.leaderboard import build_tables, to_csv, to_html, to_markdown

    output = output_file(args.output) if args.output else None
    if args.task is not None:
        return _task_board(args, output)
    if args.test_log:
        raise ParameterError("--test-log lists a task's test evaluations: give --task NAME|all")
    store_path = args.store or default_store("quick")
    with open_store(store_path, must_exist=True, readonly=True) as store:
        board = build_tables(store, suite=args.suite, include_stale=args.include_stale)
        text = {
            "markdown": lambda: to_markdown(board),
            "csv": lambda: to_csv(board),
            "html": lambda: to_html(board, store),
        }[args.format]()
    _write(text, output)
    for note in board.notes():
        print(f"vibrogym leaderboard: note: {note}", file=sys.stderr)
    return 1 if board.damaged else 0


def _task_board(args, output) -> int:
    """``leaderboard --task``: the task leaderboard (:mod:`vibrogym.evaluation.task_board`)."""
    from vibrogym.evaluation import task_board

    tasks = named_tasks(args.task)
    path = args.store or default_store("tasks")
    run = f"vibrogym bench --task {args.task}" + (f" --store {args.store}" if args.store else "")
    try:
        store = open_store(path, must_exist=True, readonly=True)
    except InputFileError:
        raise InputFileError(
            f"--store {path!r} does not exist: run `{run}` first (or "
            f"`vibrogym evaluate --task NAME --agent DIR` for one row)"
        ) from None
    with store:
        if args.test_log:
            from vibrogym.evaluation import test_log

            return _write(test_log.to_markdown(test_log.test_log(store, tasks)), output)
        boards = task_boards(tasks, store)
        empty = [b.task.suite_name for b in boards if not b.rows]
        if len(empty) == len(boards):
            raise InputFileError(
                f"--store {path!r} holds no finished test runs of "
                f"{', '.join(empty)}: run `{run}` first"
            )
        text = (
            task_board.to_html(boards, store)
            if args.format == "html"
            else {"markdown": task_board.to_markdown, "csv": task_board.to_csv}[args.format](boards)
        )
    return _write(text, output)


def _write(text: str, output) -> int:
    if output is not None:
        output.write_text(text)
        print(f"wrote {output}")
    else:
        print(text)
    return 0
