"""Benchmark runner, leaderboard and CLI on a small inverted-L suite (seconds)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from vibrogym.cli import main
from vibrogym.evaluation.leaderboard import build_tables, to_csv, to_html, to_markdown
from vibrogym.evaluation.runner import run_jobs
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import expand, suite_from_dict
from vibrogym import baselines

SUITE = {
    "name": "tiny",
    "defaults": {"seeds": [0, 1], "controllers": ["open_loop", "lqg", "pole_placement"]},
    "jobs": [
        {
            "env": "vibrogym/InvertedL-v1",
            "episode_length_s": 1.0,
            "scenarios": {
                "impulse": {
                    "options": {
                        "excitation": {"kind": "impulse", "time": 0.05, "amplitude": 1.0e-3}
                    }
                }
            },
        }
    ],
}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "tiny.sqlite"
    jobs = expand(suite_from_dict(SUITE, "tiny"), available=baselines.available)
    with ResultStore(path) as s:
        counts = run_jobs(jobs, s, workers=2, save_series=True, progress=False)
        assert counts == {"total": 6, "skipped": 0, "done": 6, "failed": 0}
        again = run_jobs(jobs, s, workers=2, progress=False)  # resume: nothing to do
        assert again["skipped"] == 6 and again["done"] == 0
        yield s


def test_rows_have_metrics_and_lqg_beats_open_loop(store):
    rows = {(r.controller, r.seed): r for r in store.rows(suite="tiny")}
    assert len(rows) == 6
    lqg, ol = rows[("lqg", 0)].metrics, rows[("open_loop", 0)].metrics
    assert lqg["lq_cost"] < ol["lq_cost"] / 3
    assert lqg["mode1_attenuation_db_sensor1"] > 10.0  # measured ~21 dB
    assert np.isinf(ol["settling_time_s"])  # 1 % damping does not settle within 1 s
    assert rows[("lqg", 0)].config["controller"]["baseline"] == "lqg"


def test_leaderboard_formats(store):
    tables = build_tables(store, suite="tiny")
    md = to_markdown(tables)
    assert "did not settle (2/2)" in md  # the open loop, reported as such
    lqg_row = next(line for line in md.splitlines() if line.startswith("| lqg"))
    cost_ol = float(lqg_row.split("|")[-5].split("±")[0])
    assert cost_ol < 0.34
    csv_text = to_csv(tables)
    assert "cost/open_loop" in csv_text and csv_text.count("\n") > 10
    page = to_html(tables, store)
    # cost, settling-time and peak-command charts plus one response figure
    assert page.count("<img") == 4 and "data:image/png;base64," in page
    assert "<h2 id='summary'>Summary</h2>" in page and "<h2 id='contents'>" in page
    assert "src='http" not in page and "<link" not in page and "<script" not in page


def test_html_rows_are_ranked_by_cost_ratio(store):
    from vibrogym.evaluation.leaderboard import ranking

    ranked = ranking(build_tables(store, suite="tiny").tables[0])
    names = [e.controller for e, *_ in ranked]
    ratios = [a.iqm for _, _, a, _, _ in ranked]
    assert ratios == sorted(ratios) and names[-1] == "open_loop"  # open loop: ratio 1, last
    assert [r for *_, r, _ in ranked] == [1, 2, 3]
    lqg = next(r for r in ranked if r[0].controller == "lqg")
    assert lqg[2].iqm == pytest.approx(np.mean(lqg[0].values["cost/open_loop"]))  # 2 seeds


def test_html_renders_in_headless_chromium(store, tmp_path, chromium_dom):
    page = tmp_path / "board.html"
    page.write_text(to_html(build_tables(store, suite="tiny"), store))
    dom = chromium_dom(page)
    assert '<table class="leaderboard">' in dom
    assert dom.count("data:image/png;base64,") == 4
    # the summary lists every table, linking to its section
    summary = dom.split('id="summary"')[1].split('id="contents"')[0]
    for t in build_tables(store, suite="tiny").tables:
        assert t.title in summary
        assert f'href="#{t.suite}-' in summary


def test_cli_bench_resume_and_leaderboard(tmp_path, capsys):
    suite_file = tmp_path / "tiny.yaml"
    suite_file.write_text(json.dumps(SUITE))  # JSON is YAML
    db = tmp_path / "cli.sqlite"
    assert (
        main(
            [
                "bench",
                "--suite",
                str(suite_file),
                "--store",
                str(db),
                "--workers",
                "1",
                "--no-progress",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "6 jobs, 0 already done, 6 run, 0 failed" in out and "| lqg" in out
    assert (
        main(
            [
                "bench",
                "--suite",
                str(suite_file),
                "--store",
                str(db),
                "--no-progress",
                "--no-leaderboard",
            ]
        )
        == 0
    )
    assert "6 already done, 0 run" in capsys.readouterr().out
    html_file = tmp_path / "board.html"
    assert (
        main(["leaderboard", "--store", str(db), "--format", "html", "--output", str(html_file)])
        == 0
    )
    assert html_file.read_text().startswith("<!DOCTYPE html>")
    png = tmp_path / "lqg.png"
    assert (
        main(
            [
                "plot",
                "--store",
                str(db),
                "--env",
                "vibrogym/InvertedL-v1",
                "--scenario",
                "impulse",
                "--controller",
                "lqg",
                "--output",
                str(png),
            ]
        )
        == 0
    )
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_cli_errors_exit_2(capsys):
    assert main(["evaluate", "--env", "vibrogym/InvertedL-v2", "--controller", "lqg"]) == 2
    assert "did you mean 'vibrogym/InvertedL-v1'" in capsys.readouterr().err
    assert main(["evaluate", "--env", "vibrogym/InvertedL-v1", "--controller", "lqq"]) == 2
    assert "did you mean 'lqg'" in capsys.readouterr().err
    assert main(["leaderboard", "--store", "/nonexistent.sqlite"]) == 2


def test_killed_bench_resumes_without_loss_or_duplicates(tmp_path):
    """A real `vibrogym bench` process killed with SIGKILL mid-run, then rerun."""
    suite = dict(SUITE, defaults={"seeds": list(range(6)), "controllers": ["open_loop", "lqg"]})
    suite_file = tmp_path / "kill.yaml"
    suite_file.write_text(json.dumps(suite))
    db = tmp_path / "kill.sqlite"
    cmd = [
        sys.executable,
        "-m",
        "vibrogym.cli",
        "bench",
        "--suite",
        str(suite_file),
        "--store",
        str(db),
        "--workers",
        "1",
        "--no-progress",
        "--no-leaderboard",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    import time

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if db.exists():
            with ResultStore(db) as s:
                if 2 <= len(s) < 12:
                    break
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    with ResultStore(db) as s:
        partial = len(s)
    assert partial < 12
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with ResultStore(db) as s:
        rows = s.rows()
        assert len(rows) == 12 and len({r.key for r in rows}) == 12
        assert all(r.status == "done" for r in rows)


def test_bench_skips_agents_without_stable_baselines3(monkeypatch, capsys):
    import importlib.util

    from vibrogym.commands.bench import suite_jobs

    _, with_agents = suite_jobs("quick", [])
    assert any(j.controller_spec.kind == "agent" for j in with_agents)
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "stable_baselines3" else real(name, *a),
    )
    _, jobs = suite_jobs("quick", [])
    assert jobs and all(j.controller_spec.kind == "baseline" for j in jobs)
    assert "skipping" in capsys.readouterr().err


def test_run_jobs_rejects_zero_workers():
    """workers=0 used to fall back silently to the CPU count (``0 or cpu_count``)."""
    from vibrogym.errors import ParameterError

    with ResultStore(":memory:") as s:
        with pytest.raises(ParameterError, match="workers"):
            run_jobs([], s, workers=0, progress=False)


def test_ray_backend_matches_serial(tmp_path):
    """The Ray backend (optional extra ``ray``; skipped without it) records the same jobs
    with the same metrics as the serial runner (the inverted-L model is built identically
    in every process: bit-equal returns)."""
    pytest.importorskip("ray")
    jobs = expand(suite_from_dict(SUITE, "tiny"), available=baselines.available)
    metrics = {}
    for backend in ("ray", "serial"):
        with ResultStore(tmp_path / f"{backend}.sqlite") as s:
            counts = run_jobs(jobs, s, workers=2, backend=backend, progress=False)
            assert counts == {"total": 6, "skipped": 0, "done": 6, "failed": 0}
            metrics[backend] = {
                (r.controller, r.seed): r.metrics["return"] for r in s.rows(suite="tiny")
            }
    assert metrics["ray"] == metrics["serial"]
