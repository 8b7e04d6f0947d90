"""Write the committed board pages from a ``bench --task all`` store, so no number is typed.

From one store it regenerates, each between its markers (everything else on the pages is
left as written):

* ``docs/leaderboard.md`` between ``<!-- board:start -->`` and ``<!-- board:end -->``: the
  task boards (:func:`vibrogym.evaluation.task_board.to_markdown`: the generated headline,
  then per task its table, tuning selections and per-scenario scores);
* ``README.md`` between ``<!-- headline:start -->`` and ``<!-- headline:end -->``: the
  headline sentences (:func:`vibrogym.evaluation.task_board.headline`), the same lines;
* ``docs/test_log.md`` between ``<!-- log:start -->`` and ``<!-- log:end -->``: the
  test-evaluation log (:mod:`vibrogym.evaluation.test_log`).

``tests/test_docs_board.py`` checks that the README's headline equals the page's.

Usage::

    OPENBLAS_NUM_THREADS=1 .venv/bin/vibrogym bench --task all --workers 2
    .venv/bin/python benchmarks/board_docs.py --store results/tasks.sqlite
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from vibrogym.commands._common import task_boards
from vibrogym.evaluation import task_board, test_log
from vibrogym.evaluation.store import ResultStore
from vibrogym.tasks import available_tasks, load_task

ROOT = Path(__file__).resolve().parents[1]


def replace_block(path: Path, name: str, body: str) -> None:
    """Replace the text between ``<!-- name:start -->`` and ``<!-- name:end -->`` in
    ``path`` by ``body`` (the markers stay); a page without both markers is an error."""
    text = path.read_text()
    pattern = re.compile(rf"(<!-- {name}:start -->\n).*?(<!-- {name}:end -->)", re.S)
    if not pattern.search(text):
        raise SystemExit(f"{path}: no '<!-- {name}:start -->' ... '<!-- {name}:end -->' block")
    path.write_text(pattern.sub(lambda m: m[1] + body.rstrip("\n") + "\n" + m[2], text))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--store", type=Path, default=ROOT / "results" / "tasks.sqlite")
    args = p.parse_args(argv)
    tasks = [load_task(n) for n in available_tasks()]
    with ResultStore(args.store, readonly=True) as store:
        boards = task_boards(tasks, store)
        log = test_log.to_markdown(test_log.test_log(store, tasks))
    replace_block(ROOT / "docs" / "leaderboard.md", "board", task_board.to_markdown(boards))
    replace_block(
        ROOT / "README.md",
        "headline",
        "\n".join(f"- {line}" for line in task_board.headline(boards)),
    )
    replace_block(ROOT / "docs" / "test_log.md", "log", log)
    print("wrote docs/leaderboard.md, README.md (headline), docs/test_log.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
