"""Embedded SQLite results store: one row per finished job, safe to interrupt and resume.

Usage by a runner
-----------------
.. code-block:: python

    store = ResultStore("results/bench.sqlite")
    for job in store.pending(expand(suite, available=...)):
        t0 = time.time()
        metrics, series = run_episode(job)          # the runner's own code
        store.record(job, metrics, series=series, started_at=t0)

Guarantees
----------
* **One row per job key**, enforced by the primary key on ``jobs.key``
  (:attr:`vibrogym.evaluation.suites.Job.key`). :meth:`ResultStore.record` is an upsert
  that never overwrites a ``done`` row, so a job recorded twice (two workers, a rerun)
  keeps its first result.
* **Atomic, durable writes**: the database runs in WAL mode with ``synchronous=FULL``;
  each record (row plus optional time series) is one ``BEGIN IMMEDIATE ... COMMIT``
  transaction. A process killed at any instant (Ctrl-C, ``kill -9``) leaves every earlier
  job committed and the interrupted one absent, so :meth:`ResultStore.pending` returns
  exactly the jobs still to run.
* **Concurrent writers** (several worker processes, each with its own ``ResultStore``)
  are serialised by SQLite's lock with a ``timeout_s`` wait. A runner may equally write
  only from its parent process. Do not share one instance across a ``fork``.

Rows hold the job's identity columns, ``status`` (``done`` or ``failed``; failed jobs
are pending again unless ``retry_failed=False``), the metrics and the full job config as
JSON (non-finite floats are written as ``Infinity``/``NaN``, which :mod:`json` reads back:
a settling time of ``inf`` stays "did not settle"), the error text, the package version,
the git commit of the source tree if any, start/finish times (Unix seconds, UTC), the
wall time and any extra timings (JSON).

Time series (outputs, actions, rewards ... for plots) are stored as a compressed ``.npz``
(:func:`numpy.savez_compressed`) BLOB in a ``series`` table, in the same transaction as
the row: one file to copy, no orphans, and ``load_series`` never sees half a write.
"""

from __future__ import annotations

import io
import json
import socket
import sqlite3
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import vibrogym
from vibrogym.errors import ParameterError

__all__ = ["ResultRow", "ResultStore", "git_commit"]

SCHEMA_VERSION = 1
STATUSES = ("done", "failed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS jobs (
    key TEXT PRIMARY KEY,
    suite TEXT NOT NULL,
    env_id TEXT NOT NULL,
    scenario TEXT NOT NULL,
    controller TEXT NOT NULL,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
    metrics TEXT NOT NULL,
    config TEXT NOT NULL,
    error TEXT,
    version TEXT NOT NULL,
    git_commit TEXT,
    host TEXT,
    started_at REAL,
    finished_at REAL NOT NULL,
    wall_s REAL,
    timings TEXT NOT NULL,
    attempts INTEGER NOT NULL DEFAULT 1
);
CREATE INDEX IF NOT EXISTS jobs_by_table ON jobs (suite, env_id, scenario, controller);
CREATE TABLE IF NOT EXISTS series (
    key TEXT PRIMARY KEY REFERENCES jobs (key) ON DELETE CASCADE,
    npz BLOB NOT NULL
);
"""

_UPSERT = """
INSERT INTO jobs (key, suite, env_id, scenario, controller, seed, status, metrics, config,
                  error, version, git_commit, host, started_at, finished_at, wall_s, timings)
VALUES (:key, :suite, :env_id, :scenario, :controller, :seed, :status, :metrics, :config,
        :error, :version, :git_commit, :host, :started_at, :finished_at, :wall_s, :timings)
ON CONFLICT (key) DO UPDATE SET
    status = excluded.status, metrics = excluded.metrics, config = excluded.config,
    error = excluded.error, version = excluded.version, git_commit = excluded.git_commit,
    host = excluded.host, started_at = excluded.started_at,
    finished_at = excluded.finished_at, wall_s = excluded.wall_s, timings = excluded.timings,
    attempts = jobs.attempts + 1
WHERE jobs.status <> 'done'
"""


def git_commit(path: str | Path | None = None) -> str | None:
    """Commit hash of the git checkout containing ``path`` (default: this package), or None.

    Reads ``.git/HEAD`` (following a ``ref:``, loose or packed, and a worktree's
    ``gitdir:`` file) instead of running ``git``: no subprocess, and no dependency on git
    being installed. Returns None outside a checkout or before the first commit.
    """
    start = Path(path if path is not None else vibrogym.__file__).resolve()
    for d in [start, *start.parents]:
        dot = d / ".git"
        if dot.exists():
            break
    else:
        return None
    try:
        if dot.is_file():  # worktree or submodule: "gitdir: <path>"
            dot = (d / dot.read_text().split(":", 1)[1].strip()).resolve()
        head = (dot / "HEAD").read_text().strip()
        if not head.startswith("ref:"):
            return head or None
        ref = head[4:].strip()
        common = dot
        if (dot / "commondir").is_file():
            common = (dot / (dot / "commondir").read_text().strip()).resolve()
        for base in (dot, common):
            if (base / ref).is_file():
                return (base / ref).read_text().strip() or None
        packed = common / "packed-refs"
        if packed.is_file():
            for line in packed.read_text().splitlines():
                parts = line.split()
                if len(parts) == 2 and parts[1] == ref:
                    return parts[0]
    except (OSError, IndexError):
        return None
    return None


@dataclass(frozen=True)
class ResultRow:
    """One stored job (see the module docstring for the columns)."""

    key: str
    suite: str
    env_id: str
    scenario: str
    controller: str
    seed: int
    status: str
    metrics: dict
    config: dict
    error: str | None
    version: str
    git_commit: str | None
    host: str | None
    started_at: float | None
    finished_at: float
    wall_s: float | None
    timings: dict
    attempts: int
    has_series: bool


def _metrics_json(metrics: Mapping) -> str:
    """Flat metrics as JSON; numpy scalars become floats; anything else is an error."""
    if not isinstance(metrics, Mapping):
        raise TypeError(f"metrics must be a mapping of name -> number, got {type(metrics)}")
    out = {}
    for name, v in metrics.items():
        if not isinstance(name, str):
            raise TypeError(f"metric name {name!r} is not a string")
        if v is None or isinstance(v, (bool, np.bool_)):
            out[name] = None if v is None else bool(v)
        elif isinstance(v, (int, float, np.integer, np.floating)):
            out[name] = float(v)
        else:
            raise TypeError(f"metric {name!r} = {v!r} is not a number (store one float per name)")
    return json.dumps(out, sort_keys=True)


class ResultStore:
    """Results of benchmark jobs in one SQLite file (see the module docstring).

    Parameters
    ----------
    path : str or Path
        Database file, created with its parent directory if missing; ``":memory:"`` for a
        throw-away store.
    timeout_s : float
        How long a write waits for another process's lock before raising.
    """

    def __init__(self, path: str | Path, timeout_s: float = 60.0):
        self.path = str(path)
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._con = sqlite3.connect(self.path, timeout=timeout_s, isolation_level=None)
        self._con.execute("PRAGMA journal_mode=WAL")
        self._con.execute("PRAGMA synchronous=FULL")
        self._con.execute("PRAGMA foreign_keys=ON")
        self._con.execute(f"PRAGMA busy_timeout={int(timeout_s * 1000)}")
        with self._transaction():
            for statement in _SCHEMA.split(";"):  # not executescript: it would COMMIT
                if statement.strip():
                    self._con.execute(statement)
            self._con.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)",
                              (str(SCHEMA_VERSION),))
        stored = self._con.execute(
            "SELECT value FROM meta WHERE name = 'schema_version'").fetchone()[0]
        if int(stored) != SCHEMA_VERSION:
            self._con.close()
            raise ParameterError(f"results store {self.path!r} has schema version {stored}, "
                                 f"this vibrogym reads version {SCHEMA_VERSION}")
        self._commit = git_commit()
        self._host = socket.gethostname()

    # -- transactions ---------------------------------------------------------------
    class _Tx:
        def __init__(self, con):
            self.con = con

        def __enter__(self):
            self.con.execute("BEGIN IMMEDIATE")
            return self.con

        def __exit__(self, exc_type, exc, tb):
            self.con.execute("ROLLBACK" if exc_type else "COMMIT")
            return False

    def _transaction(self):
        return ResultStore._Tx(self._con)

    # -- writing ----------------------------------------------------------------------
    def record(self, job, metrics: Mapping[str, float], *, status: str = "done",
               error: str | None = None, series: Mapping[str, Any] | None = None,
               started_at: float | None = None, finished_at: float | None = None,
               timings: Mapping[str, float] | None = None) -> bool:
        """Store a finished job in one transaction.

        Parameters
        ----------
        job : vibrogym.evaluation.suites.Job
            Any object with ``key``, ``suite``, ``env_id``, ``scenario``, ``controller``,
            ``seed`` and ``config()``.
        metrics : mapping of str to float
            The flat metrics row (e.g. :func:`vibrogym.evaluation.metrics.episode_metrics`).
        status : {"done", "failed"}
            ``failed`` rows keep the ``error`` text and are pending again by default.
        series : mapping of str to array_like, optional
            Time series to keep for plots (e.g. ``t``, ``outputs``, ``actions``,
            ``rewards``), saved with :func:`numpy.savez_compressed`.
        started_at, finished_at : float, optional
            Unix times (s); ``finished_at`` defaults to now, and ``wall_s`` is their
            difference when both are known.
        timings : mapping, optional
            Extra timings (s), stored as JSON (e.g. design and simulation time).

        Returns
        -------
        bool
            True if written; False if the key already holds a ``done`` row (kept as it was).
        """
        if status not in STATUSES:
            raise ParameterError(f"status = {status!r} is not one of {list(STATUSES)}")
        finished_at = time.time() if finished_at is None else float(finished_at)
        wall = None if started_at is None else finished_at - float(started_at)
        row = {
            "key": job.key, "suite": job.suite, "env_id": job.env_id, "scenario": job.scenario,
            "controller": job.controller, "seed": int(job.seed), "status": status,
            "metrics": _metrics_json(metrics),
            "config": json.dumps(job.config(), sort_keys=True),
            "error": error, "version": vibrogym.__version__, "git_commit": self._commit,
            "host": self._host, "started_at": started_at, "finished_at": finished_at,
            "wall_s": wall, "timings": _metrics_json(timings or {}),
        }
        blob = None
        if series is not None:
            buf = io.BytesIO()
            np.savez_compressed(buf, **{k: np.asarray(v) for k, v in series.items()})
            blob = buf.getvalue()
        with self._transaction() as con:
            written = con.execute(_UPSERT, row).rowcount == 1
            if written:
                con.execute("DELETE FROM series WHERE key = ?", (job.key,))
                if blob is not None:
                    con.execute("INSERT INTO series VALUES (?, ?)", (job.key, blob))
        return written

    # -- reading ----------------------------------------------------------------------
    def done_keys(self) -> set[str]:
        """Keys of the jobs finished successfully."""
        cur = self._con.execute("SELECT key FROM jobs WHERE status = 'done'")
        return {k for (k,) in cur}

    def pending(self, jobs: Iterable, retry_failed: bool = True) -> list:
        """The jobs (in their given order) that still have to run.

        A job is pending unless its key holds a ``done`` row (or, with
        ``retry_failed=False``, any row). Duplicates in ``jobs`` are returned once.
        """
        cur = self._con.execute("SELECT key FROM jobs" if not retry_failed else
                                "SELECT key FROM jobs WHERE status = 'done'")
        finished = {k for (k,) in cur}
        out, seen = [], set()
        for job in jobs:
            if job.key not in finished and job.key not in seen:
                seen.add(job.key)
                out.append(job)
        return out

    def get(self, key: str) -> ResultRow | None:
        """The row of ``key``, or None."""
        rows = self._select("WHERE jobs.key = ?", (key,))
        return rows[0] if rows else None

    def rows(self, *, suite: str | None = None, env_id: str | None = None,
             scenario: str | None = None, controller: str | None = None,
             status: str | None = "done") -> list[ResultRow]:
        """Rows matching every given filter (``status=None``: any status), in key order."""
        where, args = [], []
        for col, val in (("suite", suite), ("env_id", env_id), ("scenario", scenario),
                         ("controller", controller), ("status", status)):
            if val is not None:
                where.append(f"jobs.{col} = ?")
                args.append(val)
        return self._select(("WHERE " + " AND ".join(where)) if where else "", tuple(args))

    def _select(self, where: str, args: tuple) -> list[ResultRow]:
        cur = self._con.execute(
            "SELECT jobs.*, series.key IS NOT NULL FROM jobs "
            f"LEFT JOIN series ON series.key = jobs.key {where} ORDER BY jobs.key", args)
        names = [d[0] for d in cur.description][:-1]
        out = []
        for rec in cur:
            d = dict(zip(names, rec[:-1]))
            for col in ("metrics", "config", "timings"):
                d[col] = json.loads(d[col])
            out.append(ResultRow(**d, has_series=bool(rec[-1])))
        return out

    def load_series(self, key: str) -> dict[str, np.ndarray]:
        """The time series saved with job ``key`` (KeyError if none were saved)."""
        rec = self._con.execute("SELECT npz FROM series WHERE key = ?", (key,)).fetchone()
        if rec is None:
            raise KeyError(f"no time series stored for job {key!r}")
        with np.load(io.BytesIO(rec[0]), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}

    def __len__(self) -> int:
        return self._con.execute("SELECT COUNT(*) FROM jobs").fetchone()[0]

    def close(self) -> None:
        """Close the connection (also on ``with ResultStore(...) as store:`` exit)."""
        self._con.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

