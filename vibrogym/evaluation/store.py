"""Embedded SQLite results store: one row per finished job, safe to interrupt and resume.

Usage by a runner
-----------------
.. code-block:: python

    store = ResultStore("results/bench.sqlite")
    for job in store.pending(expand(suite, available=...)):
        t0 = time.time()
        metrics, series = run_episode(job)          # the runner's own code
        store.record(job, metrics, series=series, started_at=t0)

Reading commands open the store with ``ResultStore(path, readonly=True)`` (SQLite URI
``mode=ro``): nothing is created or written, so a read-only file renders.

Guarantees
----------
* **One row per job key**, enforced by the primary key on ``jobs.key``
  (:attr:`vibrogym.evaluation.suites.Job.key`, a hash of the job's full identity).
  :meth:`ResultStore.record` never overwrites a ``done`` row that verifies, so a job
  recorded twice (two workers, a rerun) keeps its first result.
* **Atomic, durable writes**: the database runs in WAL mode with ``synchronous=FULL``;
  each record (row plus optional time series) is one ``BEGIN IMMEDIATE ... COMMIT``
  transaction. A process killed at any instant (Ctrl-C, ``kill -9``) leaves every earlier
  job committed and the interrupted one absent, so :meth:`ResultStore.pending` returns
  exactly the jobs still to run.
* **Verified rows**: each row carries a SHA-256 ``checksum`` of its values and each time
  series one of its bytes. A row that does not verify (flipped bytes that SQLite's own
  ``integrity_check`` cannot see) is *damaged*: :meth:`rows` reports it by job (or skips
  it into a list the caller passes), :meth:`pending` lists it again, and :meth:`record`
  replaces it.
* **Clear errors**: a missing, truncated, random-bytes or directory "store", a read-only
  file opened for writing, or SQLite errors on the way raise :class:`StoreError`
  (a :class:`~vibrogym.errors.ParameterError`) with one line naming the file and the cause.
* **Concurrent writers** (several processes, each with its own ``ResultStore``) are
  serialised by SQLite's lock with a ``timeout_s`` wait. A benchmark run takes
  :meth:`writer_lock` (an exclusive ``flock`` on ``<store>.lock``, released by the OS
  when the process dies, even by ``kill -9``), so a second bench on the same store is
  refused with a message instead of computing every job again. Do not share one
  instance across a ``fork``.

Suite versions
--------------
:meth:`register_version` records, per suite name, each definition that was run (its
:attr:`~vibrogym.evaluation.suites.Job.suite_version`) and the keys of its jobs. The
version run last is the suite's current one; a row of that suite whose key is not among
the current version's jobs (its episode length, a scenario option, an agent's files ...
were edited since) is *stale*: :meth:`stale_keys` lists it and the leaderboard leaves it
out by default. Unchanged jobs stay current across an edit (same key), so an edit
reruns only what changed. Suites never registered (rows written through the API only)
have no stale rows.

Rows hold the job's identity columns, ``status`` (``done`` or ``failed``; failed jobs
are pending again unless ``retry_failed=False``), the metrics and the full job config as
JSON (non-finite floats are written as ``Infinity``/``NaN``, which :mod:`json` reads back:
a settling time of ``inf`` stays "did not settle"), the error text, the package version,
the git commit of the source tree if any, start/finish times (Unix seconds, UTC), the
wall time, any extra timings (JSON), the suite version and the checksum.

Time series (outputs, actions, rewards ... for plots) are stored as a compressed ``.npz``
(:func:`numpy.savez_compressed`) BLOB in a ``series`` table, in the same transaction as
the row: one file to copy, no orphans, and ``load_series`` never sees half a write.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import hmac
import io
import json
import os
import socket
import sqlite3
import tempfile
import time
import urllib.parse
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import vibrogym
from vibrogym.errors import ParameterError
from vibrogym.evaluation import provenance
from vibrogym.untrusted import UntrustedFileError, parse_json

__all__ = ["DamagedRow", "ResultRow", "ResultStore", "StoreError", "git_commit"]

#: 2: row and series checksums, suite versions (a version-1 store is refused: bench anew).
SCHEMA_VERSION = 2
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
    suite_version TEXT,
    attempts INTEGER NOT NULL DEFAULT 1,
    checksum TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS jobs_by_table ON jobs (suite, env_id, scenario, controller);
CREATE TABLE IF NOT EXISTS series (
    key TEXT PRIMARY KEY REFERENCES jobs (key) ON DELETE CASCADE,
    npz BLOB NOT NULL,
    checksum TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS provenance (
    key TEXT PRIMARY KEY REFERENCES jobs (key) ON DELETE CASCADE,
    machine TEXT NOT NULL,
    code_hash TEXT NOT NULL,
    signer TEXT NOT NULL,
    mac TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS suite_versions (
    suite TEXT NOT NULL,
    version TEXT NOT NULL,
    run_no INTEGER NOT NULL,
    last_run_at REAL NOT NULL,
    PRIMARY KEY (suite, version)
);
CREATE TABLE IF NOT EXISTS version_jobs (
    version TEXT NOT NULL,
    key TEXT NOT NULL,
    PRIMARY KEY (version, key)
);
"""

#: Columns covered by a row's checksum, in this order (everything but attempts/checksum).
_CHECKED = (
    "key",
    "suite",
    "env_id",
    "scenario",
    "controller",
    "seed",
    "status",
    "metrics",
    "config",
    "error",
    "version",
    "git_commit",
    "host",
    "started_at",
    "finished_at",
    "wall_s",
    "timings",
    "suite_version",
)
_COLUMNS = _CHECKED + ("attempts", "checksum")


#: SQLite extended result codes of a failed write (the file system refused it: EFBIG past
#: a file-size limit, ENOSPC on some file systems): not damage.
_WRITE_FAILURES = (
    "SQLITE_IOERR_WRITE",
    "SQLITE_IOERR_FSYNC",
    "SQLITE_IOERR_TRUNCATE",
    "SQLITE_IOERR_SHMSIZE",
    "SQLITE_IOERR_DIR_FSYNC",
)


class StoreError(ParameterError):
    """The results store cannot be used as asked (missing, damaged, read-only, locked)."""


def _checksum(values: Mapping) -> str:
    """SHA-256 (32 hex digits) of a row's checked values as canonical JSON."""
    text = json.dumps([values[c] for c in _CHECKED], separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:32]


def _blob_checksum(blob: bytes) -> str:
    return hashlib.sha256(blob).hexdigest()[:32]


def _decode(raw: bytes) -> str:
    """SQLite text -> str without failing on damaged bytes (the checksum then fails)."""
    return raw.decode("utf-8", "surrogateescape")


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
    suite_version: str | None
    attempts: int
    has_series: bool
    #: Signed with this machine's key and the signature matches (:mod:`.provenance`).
    verified: bool = False
    #: Where it was computed (JSON: host, CPU, versions) and the package's code hash, as
    #: recorded by the writer (None for a row written without provenance).
    machine: str | None = None
    code_hash: str | None = None


@dataclass(frozen=True)
class DamagedRow:
    """A stored row whose values do not match its checksum (or cannot be parsed).

    The identity fields are as stored, so they may themselves be damaged.
    """

    key: str
    suite: Any
    env_id: Any
    scenario: Any
    controller: Any
    seed: Any
    reason: str

    def __str__(self):
        return (
            f"job {self.key!r} ({self.suite} / {self.env_id} / {self.scenario} / "
            f"{self.controller} / seed {self.seed}): {self.reason}"
        )


def _parse_row(rec: Mapping, has_series: bool, **provenance) -> ResultRow:
    """A verified :class:`ResultRow`; raises ValueError/TypeError when the row is damaged."""
    if not isinstance(rec["checksum"], str) or _checksum(rec) != rec["checksum"]:
        raise ValueError("its values do not match its checksum")
    d = {c: rec[c] for c in _CHECKED}
    for col in ("metrics", "config", "timings"):
        try:
            d[col] = parse_json(d[col], col)  # nesting capped
        except UntrustedFileError as exc:
            raise ValueError(str(exc)) from None
        if not isinstance(d[col], dict):
            raise ValueError(f"{col} is not a JSON object")
    for col in ("metrics", "timings"):  # what _metrics_json writes: name -> number or null
        if not all(isinstance(v, (int, float)) or v is None for v in d[col].values()):
            raise ValueError(f"{col} holds a value that is not a number")
    if not isinstance(d["seed"], int) or d["status"] not in STATUSES:
        raise ValueError("seed or status has the wrong type")
    return ResultRow(**d, attempts=int(rec["attempts"]), has_series=has_series, **provenance)


#: Caps on a job's stored time series (what :func:`vibrogym.evaluation.runner` writes:
#: ``outputs``, ``commands`` and ``open_loop_outputs`` of shape (samples, channels),
#: ``rewards``, ``fs``, ``mode_freqs_hz``); a series past them is damaged, not plotted.
#: The longest bundled episode has 25,000 samples of at most 4 channels (the AMB).
MAX_SERIES_BYTES, MAX_SERIES_SAMPLES, MAX_SERIES_CHANNELS = 64 << 20, 2_000_000, 16
_SERIES_2D = ("outputs", "commands", "open_loop_outputs")


def _checked_series(blob: bytes) -> dict[str, np.ndarray]:
    """The arrays of a stored series archive, each checked (uncompressed size from the zip
    directory before anything is inflated, numeric dtype, shapes and caps above); raises
    ValueError for anything else."""
    with np.load(io.BytesIO(blob), allow_pickle=False) as z:
        if sum(i.file_size for i in z.zip.infolist()) > MAX_SERIES_BYTES:
            raise ValueError(f"more than {MAX_SERIES_BYTES} bytes uncompressed")
        out = {k: z[k] for k in z.files}
    for name, a in out.items():
        if a.dtype.kind not in "fiub":
            raise ValueError(f"{name} has dtype {a.dtype}, not a number")
        if (
            a.ndim > 2
            or (a.ndim == 2 and a.shape[1] > MAX_SERIES_CHANNELS)
            or (a.ndim >= 1 and a.shape[0] > MAX_SERIES_SAMPLES)
        ):
            raise ValueError(
                f"{name} has shape {a.shape} (at most {MAX_SERIES_SAMPLES} "
                f"samples of {MAX_SERIES_CHANNELS} channels)"
            )
    for name in _SERIES_2D:
        if name in out and out[name].ndim != 2:
            raise ValueError(f"{name} has shape {out[name].shape}, not (samples, channels)")
    if "fs" in out and (out["fs"].size != 1 or not 0 < float(out["fs"].reshape(())) < 1e7):
        raise ValueError("the sampling rate fs is not one number in (0, 1e7) Hz")
    if (
        "open_loop_outputs" in out
        and out["open_loop_outputs"].shape != out.get("outputs", np.empty(0)).shape
    ):
        raise ValueError("open_loop_outputs and outputs differ in shape")
    return out


def _blob_ok(blob, checksum) -> bool:
    return isinstance(blob, bytes) and _blob_checksum(blob) == checksum


def _series_ok(blob, checksum) -> bool:
    """Whether a stored series blob verifies (checksum) and passes :func:`_checked_series`."""
    if not _blob_ok(blob, checksum):
        return False
    try:
        _checked_series(blob)
    except (ValueError, TypeError, OSError, EOFError, zipfile.BadZipFile):
        return False
    return True


def _metrics_json(metrics: Mapping) -> str:
    """Flat metrics as JSON; numpy scalars become floats; anything else is an error."""
    if not isinstance(metrics, Mapping):
        raise TypeError(f"metrics must be a mapping of name -> number, got {type(metrics)}")
    out: dict[str, float | bool | None] = {}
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


@contextlib.contextmanager
def exclusive_lock(lock: Path, holder: str, *, busy, cannot_open=None):
    """Hold an exclusive ``flock`` on the file ``lock`` (created if missing), with ``holder``
    written into it for whoever finds it taken.

    Raises ``busy(held_by)`` at once (``held_by``: the holder text found in the file) if
    another process holds it, ``cannot_open(OSError)`` (or the ``OSError``) if the file
    cannot be created. The OS releases the lock when its holder exits in any way
    (``kill -9`` included), so it never needs clearing by hand. No-op where ``fcntl`` is
    missing (Windows). Used by the results store's writer lock and the training sweep's
    output lock.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover (Windows)
        yield
        return
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        if cannot_open is None:
            raise
        raise cannot_open(exc) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            held_by = os.pread(fd, 400, 0).decode("utf-8", "replace").strip() or "unknown"
            raise busy(held_by) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, holder.encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the flock


class ResultStore:
    """Results of benchmark jobs in one SQLite file (see the module docstring).

    Parameters
    ----------
    path : str or Path
        Database file, created with its parent directory if missing (unless
        ``readonly``); ``":memory:"`` for a throw-away store.
    timeout_s : float
        How long a write waits for another process's lock before raising.
    readonly : bool
        Open an existing store for reading only (SQLite ``mode=ro``): nothing is created
        or written, and any write raises :class:`StoreError`.

    Raises
    ------
    StoreError
        If the path is a directory, does not exist (``readonly``), is not a vibrogym
        results store (random bytes, truncated, another database), has another schema
        version, or cannot be written (a read-only file opened for writing).
    """

    def __init__(self, path: str | Path, timeout_s: float = 60.0, readonly: bool = False):
        self.path = str(path)
        self.readonly = bool(readonly)
        memory = self.path == ":memory:"
        self._con: sqlite3.Connection | None = None  # (None: not open yet, or closed)
        if not memory:
            p = Path(self.path)
            if p.is_dir():
                raise StoreError(f"results store {self.path!r} is a directory, not a store file")
            if self.readonly and not p.is_file():
                raise StoreError(
                    f"results store {self.path!r} does not exist (run `vibrogym bench` first)"
                )
            if not self.readonly:
                try:
                    p.parent.mkdir(parents=True, exist_ok=True)
                except OSError as exc:
                    raise StoreError(
                        f"results store {self.path!r}: cannot create its folder ({exc.strerror})"
                    ) from None
        with self._errors(close=True):
            if self.readonly:
                tables = self._open_readonly(timeout_s)
            else:
                self._con = sqlite3.connect(self.path, timeout=timeout_s, isolation_level=None)
                tables = self._tables(timeout_s)
            if tables and "meta" not in tables:  # never adopt another application's database
                self._db.close()
                raise StoreError(
                    f"results store {self.path!r} is a SQLite database but not a "
                    f"vibrogym results store (tables {sorted(tables)[:5]})"
                )
            if not self.readonly:
                self._db.execute("PRAGMA journal_mode=WAL")
                self._db.execute("PRAGMA synchronous=FULL")
                with self._transaction():
                    for statement in _SCHEMA.split(";"):  # not executescript: it would COMMIT
                        if statement.strip():
                            self._db.execute(statement)
                    self._db.execute(
                        "INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)",
                        (str(SCHEMA_VERSION),),
                    )
            self._check_schema()
            self._has_provenance = self.readonly is False or "provenance" in tables
        self._commit = git_commit()
        self._host = socket.gethostname()
        try:
            self._key = provenance.load_key(create=not self.readonly)
        except UntrustedFileError as exc:
            self._db.close()
            raise StoreError(str(exc)) from None
        self._signer = None if self._key is None else provenance.signer_id(self._key)

    @property
    def _db(self) -> sqlite3.Connection:
        """The open connection (:class:`StoreError` once the store is closed)."""
        if self._con is None:
            raise StoreError(f"results store {self.path!r} is closed")
        return self._con

    def _tables(self, timeout_s: float) -> set[str]:
        """Configure the fresh connection; the names of the database's tables."""
        self._db.text_factory = _decode
        self._db.execute(f"PRAGMA busy_timeout={int(timeout_s * 1000)}")
        self._db.execute("PRAGMA foreign_keys=ON")
        return {
            name
            for (name,) in self._db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
        }

    def _open_readonly(self, timeout_s: float) -> set[str]:
        """Open with SQLite's ``mode=ro``; where that cannot work (a WAL store on a read-only
        mount: SQLite cannot create the ``-shm`` file) open it as ``immutable``, which
        is exact for a store a bench closed (:meth:`close` leaves it in rollback-journal
        mode with its WAL checkpointed)."""
        base = f"file:{urllib.parse.quote(str(Path(self.path).resolve()))}?mode=ro"
        try:
            self._con = sqlite3.connect(base, uri=True, timeout=timeout_s, isolation_level=None)
            return self._tables(timeout_s)
        except sqlite3.OperationalError as exc:
            if "unable to open" not in str(exc).lower() and "readonly" not in str(exc).lower():
                raise
            if self._con is not None:
                self._db.close()
            self._con = sqlite3.connect(
                base + "&immutable=1", uri=True, timeout=timeout_s, isolation_level=None
            )
            return self._tables(timeout_s)

    def _check_schema(self):
        try:
            rec = self._db.execute(
                "SELECT value FROM meta WHERE name = 'schema_version'"
            ).fetchone()
        except sqlite3.OperationalError:  # no meta table: another SQLite database
            rec = None
        if rec is None:
            self._db.close()
            raise StoreError(
                f"results store {self.path!r} is damaged or not a vibrogym "
                f"results store (no schema version)"
            )
        if str(rec[0]) != str(SCHEMA_VERSION):
            self._db.close()
            raise StoreError(
                f"results store {self.path!r} has schema version {rec[0]}, "
                f"this vibrogym reads version {SCHEMA_VERSION}; bench into a new "
                f"--store"
            )

    @contextlib.contextmanager
    def _errors(self, close: bool = False):
        """Translate SQLite's errors into one-line :class:`StoreError` s naming the file
        (``close``: also close the connection, for a failed open)."""
        try:
            yield
        except sqlite3.Error as exc:
            if close and self._con is not None:
                with contextlib.suppress(sqlite3.Error):
                    self._db.close()
            msg = str(exc)
            low = msg.lower()
            code = getattr(exc, "sqlite_errorname", "") or ""
            if code == "SQLITE_FULL" or "disk is full" in low or code in _WRITE_FAILURES:
                why = (
                    "could not be written: the disk is full or a file-size limit was "
                    "reached; the rows already finished are kept: free space (or raise "
                    "the limit) and bench again"
                )
            elif "readonly" in low or "read-only" in low:
                why = (
                    "is read-only: `vibrogym bench` needs to write it (the leaderboard and "
                    "plot commands only read it)"
                )
            elif "not a database" in low or "malformed" in low or "disk i/o" in low:
                why = (
                    "is damaged or not a vibrogym results store (truncated, overwritten?): "
                    "restore a copy or bench into a new --store"
                )
            elif "locked" in low or "busy" in low:
                why = "is locked by another process (waited for the timeout)"
            elif "unable to open" in low:
                why = "cannot be opened (check the path and its permissions)"
            else:
                why = "cannot be used"
            raise StoreError(f"results store {self.path!r} {why} (SQLite: {msg})") from None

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

    @contextlib.contextmanager
    def writer_lock(self, what: str = "a vibrogym bench"):
        """Hold the store's single-writer lock (``flock`` on the files of
        :meth:`_lock_files`, so a symlink or hard link to the store is the same store)
        while running.

        Raises :class:`StoreError` at once, naming the holder, if another process holds
        it. The OS releases the lock when its holder exits in any way (``kill -9``
        included), so it never needs clearing by hand. No-op for ``":memory:"`` and where
        ``fcntl`` is missing (Windows).
        """
        if self.path == ":memory:":
            yield
            return
        if self.readonly:
            raise StoreError(f"results store {self.path!r} is opened read-only; cannot write")
        holder = (
            f"{what}, pid {os.getpid()} on {socket.gethostname()}, since "
            f"{time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}"
        )
        with contextlib.ExitStack() as stack:
            for lock in self._lock_files():
                stack.enter_context(
                    exclusive_lock(
                        lock,
                        holder,
                        busy=lambda held_by: StoreError(
                            f"results store {self.path!r} is being written by another process "
                            f"({held_by}); wait for it to finish or use another --store"
                        ),
                        cannot_open=lambda exc, lock=lock: StoreError(
                            f"results store {self.path!r}: cannot create its lock file "
                            f"{str(lock)!r} ({exc.strerror})"
                        ),
                    )
                )
            yield

    def _lock_files(self) -> list[Path]:
        """The writer lock's files: ``<real path>.lock`` next to the store (one name for
        every symlink to it, and seen by other machines sharing the folder) and one keyed
        by the file's identity, device and inode, in the temporary folder (one for every
        hard link to it on this machine)."""
        real = Path(os.path.realpath(self.path))
        st = real.stat()
        ident = Path(tempfile.gettempdir()) / f"vibrogym-store-{st.st_dev}-{st.st_ino}.lock"
        return [Path(str(real) + ".lock"), ident]

    # -- writing ----------------------------------------------------------------------
    def record(
        self,
        job,
        metrics: Mapping[str, float],
        *,
        status: str = "done",
        error: str | None = None,
        series: Mapping[str, Any] | None = None,
        started_at: float | None = None,
        finished_at: float | None = None,
        timings: Mapping[str, float] | None = None,
    ) -> bool:
        """Store a finished job in one transaction.

        Parameters
        ----------
        job : vibrogym.evaluation.suites.Job
            Any object with ``key``, ``suite``, ``env_id``, ``scenario``, ``controller``,
            ``seed`` and ``config()`` (and optionally ``suite_version``).
        metrics : mapping of str to float
            The flat metrics row (e.g. :func:`vibrogym.scoring.metrics.episode_metrics`).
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
            True if written; False if the key already holds a verified ``done`` row (kept
            as it was). A damaged row under the key is replaced.
        """
        if status not in STATUSES:
            raise ParameterError(f"status = {status!r} is not one of {list(STATUSES)}")
        finished_at = time.time() if finished_at is None else float(finished_at)
        wall = None if started_at is None else finished_at - float(started_at)
        row = {
            "key": job.key,
            "suite": job.suite,
            "env_id": job.env_id,
            "scenario": job.scenario,
            "controller": job.controller,
            "seed": int(job.seed),
            "status": status,
            "metrics": _metrics_json(metrics),
            "config": json.dumps(job.config(), sort_keys=True),
            "error": error,
            "version": vibrogym.__version__,
            "git_commit": self._commit,
            "host": self._host,
            "started_at": None if started_at is None else float(started_at),
            "finished_at": finished_at,
            "wall_s": wall,
            "timings": _metrics_json(timings or {}),
            "suite_version": getattr(job, "suite_version", None),
        }
        row["checksum"] = _checksum(row)
        blob = None
        if series is not None:
            buf = io.BytesIO()
            arrays = {k: np.asarray(v) for k, v in series.items()}
            # mypy matches **arrays against allow_pickle: bool too (no series is so named)
            np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]  # (see above)
            blob = buf.getvalue()
        with self._errors(), self._transaction() as con:
            old = con.execute(
                f"SELECT {', '.join(_COLUMNS)} FROM jobs WHERE key = ?", (job.key,)
            ).fetchone()
            attempts = 1
            if old is not None:
                old = dict(zip(_COLUMNS, old))
                try:
                    if _parse_row(old, False).status == "done" and self._vouched_for(
                        con, job.key, old["checksum"]
                    ):
                        if blob is None or self._series_intact(job.key, con):
                            return False
                        con.execute("DELETE FROM series WHERE key = ?", (job.key,))
                        con.execute(
                            "INSERT INTO series VALUES (?, ?, ?)",
                            (job.key, blob, _blob_checksum(blob)),
                        )
                        self._sign(con, job.key, old["checksum"], _blob_checksum(blob))
                        return True  # a done row keeps its metrics; damaged series replaced
                except (ValueError, TypeError):
                    pass  # damaged: replaced below
                attempts = int(old["attempts"]) + 1 if isinstance(old["attempts"], int) else 1
                con.execute("DELETE FROM jobs WHERE key = ?", (job.key,))  # cascades to series
            con.execute(
                f"INSERT INTO jobs ({', '.join(_COLUMNS)}) VALUES "
                f"({', '.join(':' + c for c in _COLUMNS)})",
                {**row, "attempts": attempts},
            )
            if blob is not None:
                con.execute(
                    "INSERT INTO series VALUES (?, ?, ?)", (job.key, blob, _blob_checksum(blob))
                )
            self._sign(
                con, job.key, row["checksum"], None if blob is None else _blob_checksum(blob)
            )
        return True

    # -- provenance (see vibrogym.evaluation.provenance) ------------------------------
    @property
    def can_sign(self) -> bool:
        """Whether this process has a signing key (so it can verify and sign rows)."""
        return self._key is not None

    def _mac(self, key: str, row_checksum, series_checksum, machine, code) -> str:
        if self._key is None:  # (the callers sign and verify only with a key)
            raise StoreError(f"results store {self.path!r}: no signing key on this machine")
        return provenance.mac(
            self._key, key, str(row_checksum), str(series_checksum or "-"), str(machine), str(code)
        )

    def _sign(self, con, key: str, row_checksum: str, series_checksum: str | None) -> None:
        """Record where row ``key`` was computed and sign it with this machine's key (the
        signer and MAC left empty when there is no key: the row is then unverified)."""
        machine, code = provenance.machine(), provenance.code_hash()
        signed = self._key is not None
        con.execute(
            "INSERT OR REPLACE INTO provenance VALUES (?, ?, ?, ?, ?)",
            (
                key,
                machine,
                code,
                self._signer if signed else "",
                self._mac(key, row_checksum, series_checksum, machine, code) if signed else "",
            ),
        )

    def _signature(self, key, row_checksum, series_checksum, machine, code, signer, mac):
        """True: signed with this machine's key and matching; False: this key's fingerprint
        but no match (edited after it was signed); None: unverified (unsigned, signed with
        another key, or no key on this machine)."""
        if self._key is None or not signer or signer != self._signer:
            return None
        return isinstance(mac, str) and hmac.compare_digest(
            mac, self._mac(key, row_checksum, series_checksum, machine, code)
        )

    def _vouched_for(self, con, key: str, row_checksum: str) -> bool:
        """Whether the done row stored under ``key`` is kept by :meth:`record`: always
        without a key (nothing can be verified), else only if it verifies with this key."""
        if self._key is None:
            return True
        rec = con.execute(
            "SELECT series.checksum, provenance.machine, provenance.code_hash, "
            "provenance.signer, provenance.mac FROM jobs "
            "LEFT JOIN series ON series.key = jobs.key "
            "LEFT JOIN provenance ON provenance.key = jobs.key "
            "WHERE jobs.key = ?",
            (key,),
        ).fetchone()
        return bool(self._signature(key, row_checksum, *rec))

    def register_version(self, suite: str, version: str, keys: Iterable[str]) -> None:
        """Record that ``version`` of ``suite`` (with jobs ``keys``) is being run now.

        It becomes the suite's current version; keys accumulate (a bench adding agents to
        the same definition adds their jobs). See the module docstring.
        """
        with self._errors(), self._transaction() as con:
            run_no = con.execute(
                "SELECT COALESCE(MAX(run_no), 0) + 1 FROM suite_versions"
            ).fetchone()[0]
            con.execute(
                "INSERT INTO suite_versions VALUES (?, ?, ?, ?) ON CONFLICT "
                "(suite, version) DO UPDATE SET run_no = excluded.run_no, "
                "last_run_at = excluded.last_run_at",
                (suite, version, run_no, time.time()),
            )
            con.executemany(
                "INSERT OR IGNORE INTO version_jobs VALUES (?, ?)", [(version, k) for k in keys]
            )

    # -- reading ----------------------------------------------------------------------
    def _scan(self, where: str = "", args: tuple = ()):
        """(rows that pass their checksum and signature, damaged rows) matching ``where``,
        in key order."""
        cols = ", ".join(f"jobs.{c}" for c in _COLUMNS)
        if self._has_provenance:
            prov = (
                "provenance.machine, provenance.code_hash, provenance.signer, provenance.mac",
                "LEFT JOIN provenance ON provenance.key = jobs.key",
            )
        else:  # a store written before provenance, opened read-only: every row unverified
            prov = ("NULL, NULL, NULL, NULL", "")
        with self._errors():
            recs = self._db.execute(
                f"SELECT {cols}, series.checksum, {prov[0]} FROM jobs LEFT JOIN series "
                f"ON series.key = jobs.key {prov[1]} {where} ORDER BY jobs.key",
                args,
            ).fetchall()
        good, bad = [], []
        n = len(_COLUMNS)
        for rec in recs:
            d = dict(zip(_COLUMNS, rec[:n]))
            series_checksum, machine, code, signer, mac = rec[n:]
            try:
                row = _parse_row(
                    d,
                    series_checksum is not None,
                    machine=machine if isinstance(machine, str) else None,
                    code_hash=code if isinstance(code, str) else None,
                )
                state = self._signature(
                    d["key"], d["checksum"], series_checksum, machine, code, signer, mac
                )
                if state is False:
                    raise ValueError(
                        "its signature does not match (edited after this machine signed it)"
                    )
                good.append(dataclasses.replace(row, verified=bool(state)))
            except (ValueError, TypeError) as exc:
                bad.append(
                    DamagedRow(
                        d["key"],
                        d["suite"],
                        d["env_id"],
                        d["scenario"],
                        d["controller"],
                        d["seed"],
                        f"damaged row: {exc}",
                    )
                )
        return good, bad

    def _series_intact(self, key: str, con=None) -> bool:
        """Whether job ``key`` has no stored series or series that verify (checksum and
        :func:`_checked_series`)."""
        rec = (
            (con or self._db)
            .execute("SELECT npz, checksum FROM series WHERE key = ?", (key,))
            .fetchone()
        )
        return rec is None or _series_ok(*rec)

    def damaged_series_keys(self) -> set[str]:
        """Keys of the jobs whose stored time series fail their checksum or checks (read
        one at a time)."""
        with self._errors():
            keys = [k for (k,) in self._db.execute("SELECT key FROM series")]
            return {k for k in keys if not self._series_intact(k)}

    def done_keys(self) -> set[str]:
        """Keys of the jobs finished successfully (rows that verify)."""
        return {r.key for r in self._scan("WHERE jobs.status = 'done'")[0]}

    def pending(
        self,
        jobs: Iterable,
        retry_failed: bool = True,
        series: bool = False,
        keep_unverified: bool = True,
    ) -> list:
        """The jobs (in their given order) that still have to run.

        A job is pending unless its key holds a ``done`` row that passes its checksum (or,
        with ``retry_failed=False``, any such row); a damaged row (checksum, or a signature
        of this machine's key that does not match) is pending again, and with ``series`` (a
        run that saves time series) so is a job whose stored series are damaged
        (:meth:`record` then replaces only the series). With ``keep_unverified=False``
        (bench's default) a row this machine cannot verify is pending too, when it has a
        signing key (:mod:`.provenance`). Duplicates in ``jobs`` are returned once.
        """
        good = self._scan()[0]
        trust_all = keep_unverified or self._key is None
        finished = {
            r.key
            for r in good
            if (r.status == "done" or not retry_failed) and (trust_all or r.verified)
        }
        if series:
            finished -= self.damaged_series_keys()
        out, seen = [], set()
        for job in jobs:
            if job.key not in finished and job.key not in seen:
                seen.add(job.key)
                out.append(job)
        return out

    def get(self, key: str) -> ResultRow | None:
        """The row of ``key``, or None (:class:`StoreError` if it is damaged)."""
        rows = self.rows(status=None, key=key)
        return rows[0] if rows else None

    def rows(
        self,
        *,
        suite: str | None = None,
        env_id: str | None = None,
        scenario: str | None = None,
        controller: str | None = None,
        status: str | None = "done",
        key: str | None = None,
        damaged: list | None = None,
    ) -> list[ResultRow]:
        """Verified rows matching every given filter (``status=None``: any status).

        Damaged rows (see the module docstring) raise :class:`StoreError` naming each
        job, unless a list is passed as ``damaged``: they are then appended to it as
        :class:`DamagedRow` and left out.
        """
        where, args = [], []
        for col, val in (
            ("suite", suite),
            ("env_id", env_id),
            ("scenario", scenario),
            ("controller", controller),
            ("status", status),
            ("key", key),
        ):
            if val is not None:
                where.append(f"jobs.{col} = ?")
                args.append(val)
        good, bad = self._scan(("WHERE " + " AND ".join(where)) if where else "", tuple(args))
        if bad and damaged is None:
            shown = "; ".join(map(str, bad[:5])) + (
                f"; ... and {len(bad) - 5} more" if len(bad) > 5 else ""
            )
            raise StoreError(f"results store {self.path!r} has {len(bad)} damaged row(s): {shown}")
        if damaged is not None:
            damaged.extend(bad)
        return good

    def current_version(self, suite: str) -> str | None:
        """The version of ``suite`` run last (:meth:`register_version`), None if none was."""
        with self._errors():
            row = self._db.execute(
                "SELECT version FROM suite_versions WHERE suite = ? ORDER BY run_no DESC LIMIT 1",
                (suite,),
            ).fetchone()
        return None if row is None else row[0]

    def stale_keys(self, suite: str | None = None) -> set[str]:
        """Keys of stored jobs not in their suite's current version (see the module doc)."""
        query = """
            SELECT jobs.key FROM jobs JOIN suite_versions AS cur ON cur.suite = jobs.suite
            WHERE cur.run_no = (SELECT MAX(run_no) FROM suite_versions WHERE suite = cur.suite)
              AND jobs.key NOT IN (SELECT key FROM version_jobs WHERE version = cur.version)
        """
        args: tuple = ()
        if suite is not None:
            query += " AND jobs.suite = ?"
            args = (suite,)
        with self._errors():
            return {k for (k,) in self._db.execute(query, args)}

    def load_series(self, key: str) -> dict[str, np.ndarray]:
        """The time series saved with job ``key`` (KeyError if none were saved;
        :class:`StoreError` if they are damaged)."""
        with self._errors():
            rec = self._db.execute(
                "SELECT npz, checksum FROM series WHERE key = ?", (key,)
            ).fetchone()
        if rec is None:
            raise KeyError(f"no time series stored for job {key!r}")
        blob, checksum = rec
        if not _blob_ok(blob, checksum):
            raise StoreError(
                f"results store {self.path!r}: the time series of job {key!r} "
                f"are damaged (checksum mismatch)"
            )
        try:
            return _checked_series(blob)
        except (ValueError, TypeError, OSError, EOFError, zipfile.BadZipFile) as exc:
            raise StoreError(
                f"results store {self.path!r}: the time series of job {key!r} "
                f"are damaged ({str(exc)[:160]})"
            ) from None

    def __len__(self) -> int:
        with self._errors():
            return self._db.execute("SELECT COUNT(*) FROM jobs").fetchone()[0]

    def close(self) -> None:
        """Close the connection (also on ``with ResultStore(...) as store:`` exit).

        A writer first checkpoints the WAL into the main file and switches the store to
        rollback-journal mode, so the file alone holds every row and opens read-only
        anywhere (a read-only mount included); the next writer turns WAL on again. Where
        another connection still has the store open, the switch is skipped (it stays WAL).
        """
        if self._con is None:
            return
        if not self.readonly and self.path != ":memory:":
            with contextlib.suppress(sqlite3.Error):
                self._db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
                self._db.execute("PRAGMA journal_mode=DELETE")
        self._db.close()
        self._con = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
