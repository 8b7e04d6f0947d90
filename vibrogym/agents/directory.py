"""Where an agent directory is, and the digest of its files.

* :func:`resolve_agent_path`: an agent path as given, or relative to the installed package
  (the bundled ``reference_agents/...`` of the suites and tasks);
* :func:`agent_digest`: a SHA-256 of the directory's files, part of every job key of the
  agent (:class:`vibrogym.evaluation.suites.ControllerSpec`), so a retrained agent in the
  same directory is a new job.

These lived in :mod:`vibrogym.evaluation.suites` until the agents' own submission labels
(:func:`vibrogym.agents.submission.agent_row`) needed them: they are facts about an agent
directory, so they sit in the agents layer, below evaluation and tasks.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["PACKAGE_DIR", "agent_digest", "resolve_agent_path"]

#: The installed ``vibrogym`` package (its ``reference_agents/`` are the bundled agents).
PACKAGE_DIR = Path(__file__).resolve().parents[1]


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
    from vibrogym.agents.saved_agent import MAX_AGENT_FILE_BYTES
    from vibrogym.untrusted import read_bytes

    p = Path(path)
    if not p.is_dir():
        return None
    h = hashlib.sha256()
    for f in sorted(q for q in p.iterdir() if q.is_file()):  # is_file: no FIFO, no device
        data = read_bytes(f, max_bytes=MAX_AGENT_FILE_BYTES, root=p, what="agent file")
        h.update(f"{f.name}\0{len(data)}\0".encode("utf-8", "surrogateescape"))
        h.update(data)
    return h.hexdigest()[:32]
