"""Controller plugins: the example of docs/plugins.md, run as written, reaches a leaderboard.

The page's ``python`` block is saved as the module it names, its ``yaml`` block as the
suite, and each ``vibrogym`` line of its ``bash`` block runs as a real process
(``python -m vibrogym.cli``) in that directory, so the process backend's workers must
import the plugin by its module path as a user's would.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from vibrogym.evaluation.store import ResultStore

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "plugins.md"


def code_blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", PAGE.read_text(), flags=re.S)


def cli(args: list[str], cwd: Path, **env) -> subprocess.CompletedProcess:
    environ = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    environ.pop("VIBROGYM_PLUGINS", None)
    return subprocess.run(
        [sys.executable, "-m", "vibrogym.cli", *args],
        cwd=cwd,
        env=environ,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """The page's module and suite written to a fresh directory; its commands run there."""
    work = tmp_path_factory.mktemp("plugin")
    (work / "velocity_feedback.py").write_text(code_blocks("python")[0])
    (work / "my_suite.yaml").write_text(code_blocks("yaml")[0])
    outputs = []
    for line in code_blocks("bash")[0].splitlines():
        if line.startswith("vibrogym "):
            done = cli(line.split()[1:], work)
            assert done.returncode == 0, (line, done.stdout, done.stderr)
            outputs.append(done.stdout)
    return work, outputs


def test_the_documented_example_reaches_the_leaderboard(example):
    work, (evaluate_out, _, board) = example
    assert "velocity_feedback" in evaluate_out.splitlines()[0]
    assert any(line.startswith("| velocity_feedback") for line in board.splitlines()), board
    # the page names the plugin that produced it: a local file, so its source digest
    assert re.match(
        r"Produced by vibrogym \S+ plus plugins: velocity_feedback unversioned, "
        r"sha256 [0-9a-f]{12} \(velocity_feedback\)\.",
        board,
    ), board[:200]
    with ResultStore(work / "results" / "my_suite.sqlite") as store:
        rows = store.rows(suite="my_suite")
    assert len(rows) == 6 and all(r.status == "done" for r in rows)
    cost = {(r.controller, r.seed): r.metrics["lq_cost"] for r in rows}
    for seed in (0, 1):  # the law damps: measured 0.72 of the open loop's cost on seed 0
        ratio = cost[("velocity_feedback", seed)] / cost[("open_loop", seed)]
        assert 0.3 < ratio < 0.95, ratio


def test_plugin_options_are_checked_before_any_job(example, tmp_path):
    work, _ = example
    suite = (work / "my_suite.yaml").read_text().replace("gain: 0.01", "gian: 0.01")
    (work / "typo.yaml").write_text(suite.replace("name: my_suite", "name: typo"))
    done = cli(
        ["bench", "--plugin", "velocity_feedback", "--suite", "typo.yaml", "--no-progress"], work
    )
    assert done.returncode == 2
    assert "unknown option(s) ['gian'] (did you mean 'gain'?)" in done.stderr
    assert not (work / "results" / "typo.sqlite").exists()
    done = cli(["bench", "--suite", "my_suite.yaml", "--no-progress"], work)  # no --plugin
    assert done.returncode == 2 and "'velocity_feedback' is not one of" in done.stderr


def test_entry_point_plugins_are_found_without_flags(example, tmp_path):
    """An installed distribution's ``vibrogym.controllers`` entry point (a minimal
    ``*.dist-info`` on the path is what pip installs) is loaded by every command, and
    listed as installed (test_plugin_fence.py: it joins no bundled board unnamed)."""
    work, _ = example
    dist = tmp_path / "vf_demo-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: vf-demo\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[vibrogym.controllers]\nvf_builder = velocity_feedback:make_velocity_feedback\n"
    )
    path = os.pathsep.join([str(ROOT), str(tmp_path), str(work)])
    done = cli(["list"], work, PYTHONPATH=path)
    assert done.returncode == 0, done.stderr
    listed = {line.split()[0]: line for line in done.stdout.splitlines() if line.startswith("  ")}
    assert {"vf_builder", "velocity_feedback"} <= set(listed)
    # installed, not named: listed with its distribution, kept off the bundled boards
    for name in ("vf_builder", "velocity_feedback"):
        assert listed[name].endswith(
            "[plugin vf-demo 0.1; installed: joins a board only "
            "with --plugin MODULE or --controller NAME]"
        ), listed[name]
