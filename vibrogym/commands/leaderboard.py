"""``vibrogym leaderboard``: render the results store as Markdown, CSV or HTML."""

from __future__ import annotations

from vibrogym.commands._common import open_store, output_file


def add_parser(sub):
    p = sub.add_parser("leaderboard", help="render results as Markdown, CSV or HTML",
                       description="Aggregate the finished jobs of a results store per env and "
                                   "scenario (mean and spread over seeds).")
    p.add_argument("--store", default="results/quick.sqlite", help="results database")
    p.add_argument("--suite", default=None, help="only this suite's jobs")
    p.add_argument("--format", choices=["markdown", "csv", "html"], default="markdown")
    p.add_argument("--output", default=None, help="write to this file instead of stdout")
    return p


def run(args) -> int:
    from vibrogym.evaluation.leaderboard import build_tables, to_csv, to_html, to_markdown

    output = output_file(args.output) if args.output else None
    with open_store(args.store, must_exist=True) as store:
        tables = build_tables(store, suite=args.suite)
        text = {"markdown": lambda: to_markdown(tables), "csv": lambda: to_csv(tables),
                "html": lambda: to_html(tables, store)}[args.format]()
    if output is not None:
        output.write_text(text)
        print(f"wrote {output}")
    else:
        print(text)
    return 0
