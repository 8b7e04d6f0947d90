"""An agent directory during a run: where it is, the digest of its files, its loaded form.

* :func:`resolve_agent_path`: an agent path as given, or relative to the installed package
  (the bundled ``reference_agents/...`` of the suites and tasks);
* :func:`agent_digest`: a SHA-256 of the directory's files, part of every job key of the
  agent (:class:`vibrogym.evaluation.suites.ControllerSpec`), so a retrained agent in the
  same directory is a new job;
* :func:`load_agent`: the validated :class:`~vibrogym.agents.saved_agent.SavedAgent`;
  :func:`agent_metadata`: its ``agent.json``, read leniently (a board lists what it can
  read); :func:`read_agent_json`: any JSON file of the directory, leniently.

One owner per process
---------------------
One ``vibrogym bench --task`` plans an agent's jobs twice (the agent jobs checked before the
validation runs, then the whole test split), checks them twice, plays them, and builds the
board: before this module each step read the agent again, per agent nine parses of its
``agent.json`` and eight of its ``config.yml`` (two of each in the two scans of all 103
bundled agents) and four hashes of all its files (the digest). Every such read now goes
through :func:`cached`, one per-process memo keyed by the resolved directory and validated
by its :func:`signature`, the ``lstat`` and ``stat`` (inode, size, modification and change
times in ns) of each entry: a file rewritten, replaced, added or removed changes it, so the
next call reads the directory again. The change time cannot be set from user space
(``os.utime`` sets only access and modification times), so an edit that keeps size and
modification time still shows. What a timestamp cannot show is a second write within the
same clock tick as the first (a coarse-grained file system: FAT keeps 2 s); as git does
with its "racily clean" index entries, a value read while any entry of the directory is
younger than :data:`STABLE_S` is returned but not kept. Callers get their own copy of a
kept value (:func:`copy.deepcopy`), so one caller's change never reaches another.

These functions lived in :mod:`vibrogym.evaluation.suites` (the path and digest) and in
each reader until issue 32: they are facts about an agent directory, so they sit in the
agents layer, below evaluation and tasks, which ask here.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = [
    "MAX_AGENT_JSON_BYTES",
    "PACKAGE_DIR",
    "STABLE_S",
    "agent_digest",
    "agent_metadata",
    "cached",
    "load_agent",
    "read_agent_json",
    "resolve_agent_path",
    "signature",
]

#: The installed ``vibrogym`` package (its ``reference_agents/`` are the bundled agents).
PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: Size limit (bytes) of a JSON file read leniently from an agent directory (``agent.json``,
#: ``checks.json``, ``learning_curve.json``; the reference agents' are a few kB).
MAX_AGENT_JSON_BYTES = 1 << 20


def resolve_agent_path(path: str) -> str:
    """An agent path as given, or relative to the installed ``vibrogym`` package (where the
    bundled suites' ``reference_agents/...`` live) when it does not exist relative to the
    working directory."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return str(p)
    return str(PACKAGE_DIR / p)


def agent_digest(path: str | Path) -> str | None:
    """SHA-256 (32 hex digits) of an agent directory's regular files, names and bytes.

    Hashes every file directly in the directory (sorted by name; the agent format has no
    sub-directories), so any change to weights, metadata or normalisation gives a new
    digest and hence new job keys. None if ``path`` is not a directory (the job then
    fails when it runs, with the loader's message). A file that is a symlink out of the
    directory or larger than :data:`~vibrogym.agents.saved_agent.MAX_AGENT_FILE_BYTES`
    is refused (:class:`~vibrogym.untrusted.UntrustedFileError`) before it is read.
    """
    p = Path(path)
    if not p.is_dir():
        return None
    return cached("digest", p, _digest)


def load_agent(path: str | Path):
    """:meth:`SavedAgent.load <vibrogym.agents.saved_agent.SavedAgent.load>` of ``path``,
    once per process while the directory is unchanged (:func:`cached`); each call returns
    its own copy, with ``path`` as given. Raises what the loader raises (nothing is kept
    then)."""
    from vibrogym.agents.saved_agent import SavedAgent

    agent = cached("agent", path, SavedAgent.load)
    return agent if agent.path == Path(path) else dataclasses.replace(agent, path=Path(path))


def agent_metadata(path: str | Path) -> dict:
    """``agent.json`` of the agent directory ``path`` as a dict, leniently: the loaded
    agent's (:func:`load_agent`, so a valid agent is read once for every reader), else
    whatever JSON object the file holds (a board shows the fields it can read), else
    ``{}``."""
    from vibrogym.agents.saved_agent import META_FILE, AgentFormatError

    try:
        return load_agent(path).metadata
    except (AgentFormatError, OSError):
        meta = read_agent_json(Path(path, META_FILE))
        return meta if isinstance(meta, dict) else {}


def read_agent_json(path: str | Path) -> Any:
    """The JSON value of a file in an agent directory (a regular file inside it, at most
    :data:`MAX_AGENT_JSON_BYTES`, nesting capped: :func:`vibrogym.untrusted.read_json`;
    never code), or None where it is missing, refused or not JSON."""
    from vibrogym.untrusted import UntrustedFileError, read_json

    try:
        return read_json(
            path, max_bytes=MAX_AGENT_JSON_BYTES, root=Path(path).parent, what="agent file"
        )
    except (UntrustedFileError, OSError, ValueError):
        return None


#: Entries younger than this (s) make a read of their directory unkept (see the module
#: docstring): FAT's 2 s timestamps, the coarsest a local file system keeps.
STABLE_S = 2.0
#: Most values kept (the oldest goes first); a bench keeps a few per agent.
MAX_ENTRIES = 4096
_CACHE: dict[tuple[str, str], tuple[tuple, Any]] = {}


def _stat_key(st: os.stat_result) -> tuple:
    return st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns


def signature(path: str | Path) -> tuple | None:
    """What :func:`cached` compares: per entry of the directory (sorted by name) its name,
    its ``lstat`` and, for an entry that resolves, its ``stat`` (inode, size, modification
    and change time in ns); None when ``path`` is not a readable directory."""
    try:
        with os.scandir(path) as it:
            entries = sorted(it, key=lambda e: e.name)
            out = []
            for e in entries:
                try:
                    target = _stat_key(e.stat(follow_symlinks=True))
                except OSError:  # a dangling link
                    target = None
                out.append((e.name, _stat_key(e.stat(follow_symlinks=False)), target))
    except OSError:
        return None
    return tuple(out)


def _settled(sig: tuple, now_ns: int) -> bool:
    """Whether no entry of a :func:`signature` changed within :data:`STABLE_S` of
    ``now_ns`` (or after it: a clock ahead of this one)."""
    limit = now_ns - int(STABLE_S * 1e9)
    return all(max(k[2], k[3]) < limit for _, lk, tk in sig for k in (lk, tk) if k)


def cached(kind: str, path: str | Path, compute: Callable[[Path], Any]) -> Any:
    """``compute(Path(path))``, computed once per process for each ``kind`` of value and
    resolved directory while its :func:`signature` stays the same (see the module
    docstring); a copy of the kept value each call. Not kept: a value read while the
    directory was younger than :data:`STABLE_S`, or when ``compute`` raises (the error
    propagates)."""
    p = Path(path)
    try:
        key = (kind, str(p.resolve()))
    except OSError:
        return compute(p)
    sig = signature(p)
    hit = _CACHE.get(key)
    if sig is not None and hit is not None and hit[0] == sig:
        return copy.deepcopy(hit[1])
    value = compute(p)
    if sig is not None and _settled(sig, time.time_ns()) and signature(p) == sig:
        _CACHE.pop(key, None)
        _CACHE[key] = (sig, value)
        while len(_CACHE) > MAX_ENTRIES:
            del _CACHE[next(iter(_CACHE))]
        return copy.deepcopy(value)
    return value


def _digest(p: Path) -> str:
    from vibrogym.agents.saved_agent import MAX_AGENT_FILE_BYTES
    from vibrogym.untrusted import read_bytes

    h = hashlib.sha256()
    for f in sorted(q for q in p.iterdir() if q.is_file()):  # is_file: no FIFO, no device
        data = read_bytes(f, max_bytes=MAX_AGENT_FILE_BYTES, root=p, what="agent file")
        h.update(f"{f.name}\0{len(data)}\0".encode("utf-8", "surrogateescape"))
        h.update(data)
    return h.hexdigest()[:32]
