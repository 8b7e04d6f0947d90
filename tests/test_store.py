"""Results store: rows, upsert rules, time series, and resumption after kill -9."""

import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import vibrogym
from vibrogym.evaluation.store import ResultStore, git_commit
from vibrogym.evaluation.suites import Job

ROOT = Path(__file__).resolve().parents[1]

# A minimal runner: plays the pending jobs of a fixed job list, one commit per job, and
# logs each job it starts. Jobs sleep so that a kill lands while the run is in progress.
WORKER = """
import sys, time
import numpy as np
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import Job

db, log, n, pause = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
jobs = [Job(suite="kill", env_id="vibrogym/InvertedL-v1", scenario="impulse",
            controller="lqg", seed=i) for i in range(n)]
store = ResultStore(db)
with open(log, "a") as f:
    for job in store.pending(jobs):
        f.write(f"{job.seed}\\n")
        f.flush()
        time.sleep(pause)
        store.record(job, {"seed": job.seed, "settling_time_s": float("inf")},
                     series={"y": np.full(200, float(job.seed))})
"""


def make_job(seed=0, **kw):
    base = dict(
        suite="quick",
        env_id="vibrogym/InvertedL-v1",
        scenario="impulse",
        controller="lqg",
        seed=seed,
    )
    return Job(**{**base, **kw})


def spawn(tmp_path, n, pause):
    script = tmp_path / "worker.py"
    script.write_text(WORKER)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [
            sys.executable,
            str(script),
            str(tmp_path / "r.sqlite"),
            str(tmp_path / "log.txt"),
            str(n),
            str(pause),
        ],
        env=env,
    )


def count(db):
    con = sqlite3.connect(db, timeout=30)
    try:
        return con.execute("SELECT COUNT(*) FROM jobs").fetchone()[0]
    except sqlite3.OperationalError:  # the worker has not created the table yet
        return 0
    finally:
        con.close()


def test_kill_9_mid_run_then_resume_gives_every_job_exactly_once(tmp_path):
    n, db = 40, tmp_path / "r.sqlite"
    proc = spawn(tmp_path, n, pause=0.03)
    deadline = time.monotonic() + 60
    while count(db) < 8 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL  # it really was killed, not finished
    with ResultStore(db) as store:
        done_before = {r.seed for r in store.rows()}
    assert 8 <= len(done_before) < n
    started_first = [int(s) for s in (tmp_path / "log.txt").read_text().split()]

    proc = spawn(tmp_path, n, pause=0.0)
    assert proc.wait(timeout=60) == 0
    started_second = [int(s) for s in (tmp_path / "log.txt").read_text().split()]
    started_second = started_second[len(started_first) :]
    # Finished jobs were not rerun; the rest (including the interrupted one) were.
    assert set(started_second) == set(range(n)) - done_before
    assert len(started_second) == len(set(started_second))
    with ResultStore(db) as store:
        rows = store.rows()
        assert len(store) == n
        assert sorted(r.seed for r in rows) == list(range(n))  # each exactly once
        assert len({r.key for r in rows}) == n
        for r in rows:
            assert r.metrics["seed"] == r.seed and r.metrics["settling_time_s"] == math.inf
            np.testing.assert_array_equal(store.load_series(r.key)["y"], np.full(200, r.seed))
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()


def test_two_concurrent_writers_store_each_job_once(tmp_path):
    procs = [spawn(tmp_path, 30, pause=0.002) for _ in range(2)]
    assert [p.wait(timeout=60) for p in procs] == [0, 0]
    with ResultStore(tmp_path / "r.sqlite") as store:
        assert sorted(r.seed for r in store.rows()) == list(range(30))


def test_record_get_rows_and_metadata(tmp_path):
    store = ResultStore(tmp_path / "sub" / "r.sqlite")
    job = make_job(scenario_options={"excitation": {"kind": "impulse"}})
    metrics = {
        "lq_cost": np.float64(1.5),
        "settling_time_s": math.inf,
        "n": 3,
        "bad_spectrum": float("nan"),
        "stable": True,
    }
    assert store.record(
        job, metrics, started_at=100.0, finished_at=102.5, timings={"design_s": 0.25}
    )
    row = store.get(job.key)
    assert row.status == "done" and row.seed == 0 and row.controller == "lqg"
    assert row.metrics["lq_cost"] == 1.5 and row.metrics["settling_time_s"] == math.inf
    assert math.isnan(row.metrics["bad_spectrum"]) and row.metrics["stable"] is True
    assert row.config == json.loads(json.dumps(job.config()))
    assert row.wall_s == 2.5 and row.timings == {"design_s": 0.25}
    assert row.version == vibrogym.__version__ and row.git_commit == git_commit()
    assert not row.has_series and row.attempts == 1
    store.record(make_job(1, controller="open_loop"), {"lq_cost": 4.0})
    assert [r.controller for r in store.rows(controller="open_loop")] == ["open_loop"]
    assert len(store.rows(suite="quick")) == 2 and store.rows(suite="other") == []
    assert store.get("nope") is None
    with pytest.raises(TypeError, match="metric 'y' .* is not a number"):
        store.record(make_job(2), {"y": np.zeros(3)})
    with pytest.raises(ValueError, match="status"):
        store.record(make_job(2), {}, status="running")
    assert store.get(make_job(2).key) is None  # a refused record leaves nothing behind


def test_done_rows_are_never_overwritten_and_failed_rows_are_retried(tmp_path):
    store = ResultStore(tmp_path / "r.sqlite")
    a, b, c = make_job(0), make_job(1), make_job(2)
    assert store.record(a, {"v": 1.0})
    assert not store.record(a, {"v": 2.0})  # duplicate: the first result stays
    assert store.get(a.key).metrics == {"v": 1.0}
    assert store.record(b, {}, status="failed", error="Traceback ... boom")
    assert store.pending([a, b, c, c]) == [b, c]  # in order, once each
    assert store.pending([a, b, c], retry_failed=False) == [c]
    assert store.record(b, {"v": 3.0})  # the retry replaces the failure
    row = store.get(b.key)
    assert (row.status, row.error, row.attempts, row.metrics) == ("done", None, 2, {"v": 3.0})
    assert store.done_keys() == {a.key, b.key} and len(store) == 2


def test_time_series_round_trip_compressed(tmp_path):
    store = ResultStore(tmp_path / "r.sqlite")
    job = make_job()
    t = np.arange(2000) / 200.0
    series = {"t": t, "outputs": np.zeros((2000, 2)), "actions": np.ones((2000, 2), np.float32)}
    store.record(job, {}, series=series)
    back = store.load_series(job.key)
    assert set(back) == set(series)
    for k in series:
        np.testing.assert_array_equal(back[k], series[k])
        assert back[k].dtype == series[k].dtype
    assert store.get(job.key).has_series
    size = store._con.execute("SELECT length(npz) FROM series").fetchone()[0]
    assert size < sum(v.nbytes for v in series.values()) / 10  # compressed
    with pytest.raises(KeyError):
        store.load_series(make_job(5).key)


def test_store_reopens_with_wal_and_checks_its_schema(tmp_path):
    db = tmp_path / "r.sqlite"
    with ResultStore(db) as store:
        store.record(make_job(), {"v": 1.0})
    with ResultStore(db) as store:  # reopening keeps the data
        assert len(store) == 1
        assert store._con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    con = sqlite3.connect(db)
    con.execute("UPDATE meta SET value = '99' WHERE name = 'schema_version'")
    con.commit()
    con.close()
    with pytest.raises(ValueError, match="schema version 99"):
        ResultStore(db)


def test_git_commit_reads_head_refs_and_packed_refs(tmp_path):
    sha = "0123456789abcdef0123456789abcdef01234567"
    repo = tmp_path / "repo"
    (repo / ".git" / "refs" / "heads").mkdir(parents=True)
    (repo / "pkg").mkdir()
    (repo / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    assert git_commit(repo / "pkg") is None  # no commit yet
    (repo / ".git" / "packed-refs").write_text(f"# pack-refs\n{sha} refs/heads/main\n")
    assert git_commit(repo / "pkg") == sha
    (repo / ".git" / "refs" / "heads" / "main").write_text(sha[::-1] + "\n")
    assert git_commit(repo / "pkg") == sha[::-1]  # a loose ref wins over the packed one
    (repo / ".git" / "HEAD").write_text(sha + "\n")  # detached HEAD
    assert git_commit(repo) == sha
