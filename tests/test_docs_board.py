"""The committed board pages agree: the README's headline is the leaderboard page's
generated headline (both written by benchmarks/board_docs.py from one store)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _block(path: Path, name: str) -> str:
    m = re.search(rf"<!-- {name}:start -->\n(.*?)<!-- {name}:end -->", path.read_text(), re.S)
    assert m, f"{path} lacks its generated {name!r} block"
    return m[1]


def test_readme_headline_is_the_boards_headline():
    readme = [line for line in _block(ROOT / "README.md", "headline").splitlines() if line]
    board = _block(ROOT / "docs" / "leaderboard.md", "board")
    generated = board.split("Headline (generated from the boards' numbers):", 1)[1]
    generated = generated.split("### ", 1)[0]
    lines = [line for line in generated.splitlines() if line.startswith("- ")]
    assert readme and readme == lines
    # one sentence per bundled task, each saying who wins
    names = sorted(p.stem for p in (ROOT / "vibrogym" / "configs" / "tasks").glob("*.yaml"))
    assert [line.split(":")[0][2:].rsplit("-v", 1)[0] for line in lines] == names


def test_test_log_page_has_its_generated_block():
    assert "| label | recipe |" in _block(ROOT / "docs" / "test_log.md", "log")
