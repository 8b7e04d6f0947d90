"""Suites, stores and workers fail safely: YAML bombs, damaged and read-only stores,
row checksums, a second writer, orphaned workers, suite-file errors that quote nothing."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vibrogym.cli import main
from vibrogym.evaluation import suites as S
from vibrogym.evaluation.store import ResultStore, StoreError
from vibrogym.evaluation.suites import Job
from vibrogym.safe_yaml import MAX_YAML_ALIASES, MAX_YAML_BYTES, YAMLInputError, load_yaml

ROOT = Path(__file__).resolve().parents[1]
SUITE = {
    "name": "safe",
    "defaults": {"seeds": [0, 1], "controllers": ["open_loop", "lqg"]},
    "jobs": [
        {"env": "vibrogym/InvertedL-v1", "episode_length_s": 0.3, "scenarios": {"impulse": {}}}
    ],
}


def write_suite(tmp_path, data=SUITE):
    path = tmp_path / f"{data['name']}.yaml"
    path.write_text(json.dumps(data))
    return path


def bench(suite_file, db, *extra):
    return main(
        [
            "bench",
            "--suite",
            str(suite_file),
            "--store",
            str(db),
            "--workers",
            "1",
            "--no-progress",
            *extra,
        ]
    )


@pytest.fixture(scope="module")
def benched(tmp_path_factory):
    """A finished 4-job store (copied by the tests that damage it)."""
    d = tmp_path_factory.mktemp("safe")
    db = d / "r.sqlite"
    assert bench(write_suite(d), db, "--no-leaderboard") == 0
    con = sqlite3.connect(db)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")  # everything in the main file
    con.close()
    return db


def copy(db, tmp_path) -> Path:
    out = tmp_path / "copy.sqlite"
    out.write_bytes(db.read_bytes())
    return out


# ----------------------------------------------------------------------------- YAML
def test_alias_bomb_is_refused_before_expanding():
    """The 'billion laughs': 9 levels of 9 aliases, ~10^9 strings once expanded. Refused
    before expansion: the load's peak allocation stays below 20 MB (tracemalloc; expanding
    it would take gigabytes), a deterministic check rather than a timing."""
    import tracemalloc

    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 9):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    text = "\n".join(lines) + "\njobs: *a8\n"
    assert len(text) < 800
    tracemalloc.start()
    try:
        with pytest.raises(YAMLInputError, match="alias bomb"):
            load_yaml(text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20e6
    many = "x: &x 1\nl: [" + ", ".join(["*x"] * (MAX_YAML_ALIASES + 1)) + "]\n"
    with pytest.raises(YAMLInputError, match=f"more than {MAX_YAML_ALIASES} YAML aliases"):
        load_yaml(many)
    with pytest.raises(YAMLInputError, match="larger than"):
        load_yaml("a: 1\n" * (MAX_YAML_BYTES // 4))
    recursive = "a: &a [*a]\n"
    with pytest.raises(YAMLInputError):
        load_yaml(recursive)
    assert load_yaml("d: &d {x: 1}\ne: *d\n") == {"d": {"x": 1}, "e": {"x": 1}}  # still fine


def test_suite_errors_never_quote_the_file(tmp_path, capsys):
    secret = "hunter2-secret"
    cases = {
        "passwd.yaml": f"root:x:0:0:{secret}:/root:/bin/bash\n",
        "config.yaml": f"password: {secret}\nuser: admin\n",
        "broken.yaml": f"key: [unclosed {secret}\n",
        "binary.yaml": None,
    }
    for name, text in cases.items():
        path = tmp_path / name
        if text is None:
            path.write_bytes(bytes(range(256)) + secret.encode())
        else:
            path.write_text(text)
        assert bench(path, tmp_path / "r.sqlite") == 2, name
        err = capsys.readouterr().err
        assert secret not in err and err.count("\n") == 1, (name, err)
    plain = tmp_path / "notes.txt"
    plain.write_text(secret)
    assert bench(plain, tmp_path / "r.sqlite") == 2
    err = capsys.readouterr().err
    assert "is not a .yaml, .yml or .json file" in err and secret not in err


def test_bundled_suite_lookup_never_climbs_out():
    for name in ("../suites/quick", "../../../etc/passwd", "..", "quick/../quick", "/quick"):
        with pytest.raises(S.SuiteError, match="is not one of|does not exist|is not a .yaml"):
            S.load_suite(name)
    assert S.load_suite("quick").name == "quick"


# ----------------------------------------------------------------------------- stores
def test_damaged_store_files_give_one_clear_error(benched, tmp_path, capsys):
    rng = np.random.default_rng(0)
    (tmp_path / "random.sqlite").write_bytes(rng.bytes(8192))
    data = benched.read_bytes()
    (tmp_path / "truncated.sqlite").write_bytes(data[: len(data) // 2])
    (tmp_path / "header.sqlite").write_bytes(data[:100])
    (tmp_path / "dir.sqlite").mkdir()
    empty = sqlite3.connect(tmp_path / "other.sqlite")
    empty.execute("CREATE TABLE t (x)")
    empty.close()
    for name in ("random", "truncated", "header", "dir", "other"):
        db = tmp_path / f"{name}.sqlite"
        for cmd in (
            ["leaderboard", "--store", str(db)],
            [
                "bench",
                "--suite",
                str(write_suite(tmp_path)),
                "--store",
                str(db),
                "--no-progress",
                "--workers",
                "1",
            ],
        ):
            code = main(cmd)
            err = capsys.readouterr().err
            assert code == 2, (name, cmd[0], err)
            assert (
                ("results store" in err or "--store" in err)
                and "Traceback" not in err
                and err.count("\n") == 1
            )


def test_reading_commands_open_read_only(benched, tmp_path, capsys):
    db = copy(benched, tmp_path)
    db.chmod(0o444)
    before = (db.read_bytes(), db.stat().st_mtime_ns)
    assert main(["leaderboard", "--store", str(db), "--format", "csv"]) == 0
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
                str(tmp_path / "p.png"),
            ]
        )
        == 0
    )
    assert (db.read_bytes(), db.stat().st_mtime_ns) == before
    with ResultStore(db, readonly=True) as store:
        assert len(store) == 4
        with pytest.raises(StoreError, match="read-only"):
            store.record(
                Job(
                    suite="x",
                    env_id="vibrogym/InvertedL-v1",
                    scenario="s",
                    controller="lqg",
                    seed=0,
                ),
                {},
            )
    with pytest.raises(StoreError, match="does not exist"):
        ResultStore(tmp_path / "missing.sqlite", readonly=True)
    if os.geteuid() != 0:  # root writes through file permissions
        assert bench(write_suite(tmp_path), db) == 2
        assert "is read-only" in capsys.readouterr().err


def test_damaged_rows_are_reported_by_job_and_recomputed(benched, tmp_path, capsys):
    """A changed value passes SQLite's integrity_check; the row checksum catches it."""
    db = copy(benched, tmp_path)
    con = sqlite3.connect(db)
    key, metrics = con.execute(
        "SELECT key, metrics FROM jobs WHERE controller = 'lqg' AND seed = 1"
    ).fetchone()
    con.execute(
        "UPDATE jobs SET metrics = ? WHERE key = ?",
        (metrics.replace('"lq_cost": ', '"lq_cost": 1'), key),
    )
    con.commit()
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()
    assert main(["leaderboard", "--store", str(db)]) == 1
    captured = capsys.readouterr()
    assert "1 damaged row(s) left out" in captured.err and key in captured.err
    assert "lqg / seed 1" in captured.err and "| lqg | 1 |" in captured.out  # seed 0 only
    with ResultStore(db, readonly=True) as store:
        with pytest.raises(StoreError, match=f"1 damaged row.*{key}"):
            store.rows()
    assert bench(write_suite(tmp_path), db, "--no-leaderboard") == 0
    captured = capsys.readouterr()
    assert "recomputing damaged job" in captured.err
    assert "4 jobs, 3 already done, 1 run" in captured.out
    with ResultStore(db, readonly=True) as store:
        assert len(store.rows()) == 4 and store.get(key).attempts == 2


def test_flipped_bytes_never_crash_the_reading_commands(benched, tmp_path, capsys):
    rng = np.random.default_rng(1)
    for trial in range(8):
        db = copy(benched, tmp_path)
        data = bytearray(db.read_bytes())
        for pos in rng.integers(4096, len(data), 200):  # after page 1 (the schema)
            data[pos] ^= 1 << int(rng.integers(8))
        db.write_bytes(bytes(data))
        code = main(["leaderboard", "--store", str(db)])
        err = capsys.readouterr().err
        assert code in (0, 1, 2) and "Traceback" not in err, (trial, err)
        assert code == 0 or "damaged" in err


def test_time_series_checksum(benched, tmp_path):
    db = copy(benched, tmp_path)
    con = sqlite3.connect(db)
    key, blob = con.execute("SELECT key, npz FROM series LIMIT 1").fetchone()
    con.execute("UPDATE series SET npz = ? WHERE key = ?", (blob[:-1] + b"x", key))
    con.commit()
    con.close()
    with ResultStore(db, readonly=True) as store:
        with pytest.raises(StoreError, match="time series of job .* are damaged"):
            store.load_series(key)


def test_a_second_bench_on_the_same_store_is_refused(benched, tmp_path, capsys):
    db = copy(benched, tmp_path)
    with ResultStore(db) as store, store.writer_lock("test holder"):
        assert bench(write_suite(tmp_path), db) == 2
        err = capsys.readouterr().err
        assert "is being written by another process (test holder, pid" in err
    assert bench(write_suite(tmp_path), db, "--no-leaderboard") == 0  # released


@pytest.mark.parametrize("link", ["symlink", "hardlink"])
def test_a_link_to_the_store_is_the_same_store(benched, tmp_path, capsys, link):
    """The writer lock keys on the file (real path, device + inode), not the name used."""
    db = copy(benched, tmp_path)
    other = tmp_path / "elsewhere"
    other.mkdir()
    alias = other / "alias.sqlite"
    alias.symlink_to(db) if link == "symlink" else os.link(db, alias)
    with ResultStore(db) as store, store.writer_lock("test holder"):
        assert bench(write_suite(tmp_path), alias) == 2
        assert "is being written by another process (test holder" in capsys.readouterr().err


def _immutable(path: Path, on: bool) -> bool:
    """``chattr +i/-i`` (refuses writes even to root, as a read-only mount does)."""
    out = subprocess.run(["chattr", "+i" if on else "-i", str(path)], capture_output=True)
    return out.returncode == 0


def test_a_wal_store_reads_from_a_read_only_folder(benched, tmp_path):
    """SQLite cannot open a WAL database read-only where it cannot create the ``-shm``
    file; a store closed by its writer is in rollback-journal mode, and the reader falls
    back to ``immutable`` for one that is not."""
    folder = tmp_path / "ro"
    folder.mkdir()
    db = folder / "r.sqlite"
    db.write_bytes(benched.read_bytes())
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA journal_mode=WAL").fetchone()[0] == "wal"  # as a writer leaves it
    con.close()
    for side in ("-wal", "-shm"):
        Path(str(db) + side).unlink(missing_ok=True)
    if not _immutable(folder, True):
        pytest.skip("chattr +i is not available here")
    try:
        with ResultStore(db, readonly=True) as store:
            assert len(store.rows()) == 4
        assert main(["leaderboard", "--store", str(db), "--format", "csv"]) == 0
    finally:
        _immutable(folder, False)
    with ResultStore(db) as store:  # a writer's close leaves rollback-journal mode
        assert store._con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    con.close()


def test_a_full_disk_says_so_and_keeps_the_finished_rows(benched, tmp_path):
    """A write past a file-size limit (EFBIG, as a full disk gives ENOSPC) is reported as
    such, not as a damaged store; the rows already in the store stay readable."""
    db = copy(benched, tmp_path)
    size = db.stat().st_size
    code = f"""
import resource, sys
from vibrogym.evaluation.store import ResultStore, StoreError
from vibrogym.evaluation.suites import Job
resource.setrlimit(resource.RLIMIT_FSIZE, ({size + 16384}, {size + 16384}))
store = ResultStore({str(db)!r})
try:
    for i in range(10000):
        store.record(Job(suite="x", env_id="vibrogym/InvertedL-v1", scenario="s",
                         controller="lqg", seed=i), {{"lq_cost": 1.0, "pad": float(i)}},
                     series={{"outputs": [[float(i)] * 8] * 64}})
except StoreError as exc:
    print(exc)
    sys.exit(3)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 3, out.stderr[-2000:]
    assert "disk is full or a file-size limit" in out.stdout and "damaged" not in out.stdout
    with ResultStore(db, readonly=True) as store:
        assert len(store.rows(suite="safe")) == 4


# ----------------------------------------------------------------------------- workers
def _state(pid: int) -> str | None:
    """The /proc state letter of ``pid`` (None: gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return None


def _read(path: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError:  # the process just exited
        return b""


def _threads(pid: int) -> int:
    try:
        return len(list(Path(f"/proc/{pid}/task").iterdir()))
    except OSError:
        return 0


def _poll(condition, polls: int, period_s: float) -> None:
    """Call ``condition`` every ``period_s`` until it holds, at most ``polls`` times (a
    bounded wait for another process; the caller asserts on what it found)."""
    for _ in range(polls):
        time.sleep(period_s)
        if condition():
            return


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_exit_when_the_bench_parent_is_killed(tmp_path):
    """kill -9 of the bench process only: no worker (nor resource tracker) survives."""
    suite = dict(SUITE, defaults={"seeds": list(range(40)), "controllers": ["open_loop", "lqg"]})
    suite["jobs"] = [dict(SUITE["jobs"][0], episode_length_s=2.0)]
    path = write_suite(tmp_path, suite)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "vibrogym.cli",
            "bench",
            "--suite",
            str(path),
            "--store",
            str(tmp_path / "r.sqlite"),
            "--workers",
            "2",
            "--no-progress",
            "--no-leaderboard",
        ],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    kids: list[int] = []

    def workers_ready() -> bool:
        kids[:] = _children(proc.pid)
        workers = [p for p in kids if b"spawn_main" in _read(f"/proc/{p}/cmdline")]
        # initialised: the watch thread runs beside the main thread (BLAS: 1 thread)
        return len(workers) == 2 and all(_threads(p) >= 2 for p in workers)

    _poll(workers_ready, polls=600, period_s=0.2)
    assert len(kids) >= 3, kids  # 2 workers and the resource tracker
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    alive = list(kids)

    def all_gone() -> bool:
        alive[:] = [p for p in kids if _state(p) not in (None, "Z")]
        return not alive

    _poll(all_gone, polls=50, period_s=0.1)
    assert not alive, [(p, _read(f"/proc/{p}/cmdline")[:80]) for p in alive]


def test_ctrl_c_keeps_finished_jobs_and_returns_promptly(tmp_path):
    """SIGINT to the bench's process group (what Ctrl-C sends): the workers ignore it, the
    parent records what finishes within the grace period, stops the rest, says what was
    kept and exits 130 without waiting for the running batches; the rerun plays exactly
    the jobs that were not kept."""
    data = {
        "name": "intr",
        "defaults": {"seeds": list(range(12)), "controllers": ["lqg"]},
        "jobs": [
            {"env": "vibrogym/InvertedL-v1", "episode_length_s": 4.0, "scenarios": {"impulse": {}}}
        ],
    }
    suite = write_suite(tmp_path, data)
    db = tmp_path / "r.sqlite"
    cmd = [
        sys.executable,
        "-m",
        "vibrogym.cli",
        "bench",
        "--suite",
        str(suite),
        "--store",
        str(db),
        "--workers",
        "2",
        "--batch-size",
        "1",
        "--no-progress",
        "--no-leaderboard",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )

    def two_rows_or_exited() -> bool:
        if proc.poll() is not None:
            return True
        try:
            with ResultStore(db, readonly=True) as store:
                return len(store) >= 2
        except StoreError:  # not created yet
            return False

    _poll(two_rows_or_exited, polls=1200, period_s=0.2)
    assert proc.poll() is None, proc.communicate()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)  # the grace period is 3 s; a hang fails here
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted: the" in err and "Traceback" not in err, err[-2000:]
    kept = int(err.split("interrupted: the ")[1].split()[0])
    with ResultStore(db, readonly=True) as store:
        assert len(store.rows()) == kept >= 2
    assert subprocess.run(cmd, capture_output=True, text=True, timeout=600).returncode == 0
    with ResultStore(db, readonly=True) as store:
        rows = store.rows()
    assert len(rows) == 12 and len({r.key for r in rows}) == 12
    assert sum(r.attempts for r in rows) == 12  # nothing recorded twice
