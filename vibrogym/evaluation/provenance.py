"""Where a stored result came from, and a signature only this machine's key can make.

A row's checksum (:mod:`.store`) detects *damage*: flipped bytes, a torn write. It proves
nothing about *origin*: it is an unkeyed SHA-256 that anyone editing the file can
recompute. Provenance is therefore separate. Each row written by a bench records

* ``machine``: host name, CPU model, the BLAS library and kernel, platform, Python and
  numpy versions (JSON, :func:`vibrogym.machine.describe`);
* ``code_hash``: a SHA-256 over the installed package's source and bundled configs
  (:func:`code_hash`; a pip install has no git commit, an edited checkout has one that
  does not describe it);
* ``signer`` and ``mac``: an HMAC-SHA256 (:mod:`hmac`, the standard library's) keyed by a
  secret that is kept *outside* the store, over the row checksum, the time-series
  checksum, the machine and the code hash.

The key is 32 random bytes (:mod:`secrets`) in a file: ``$VIBROGYM_SIGNING_KEY`` when set,
else ``$XDG_CONFIG_HOME/vibrogym/signing.key`` (``~/.config/...``), created with mode 0600
by the first bench. ``signer`` is a public fingerprint of the key (:func:`signer_id`), so
a reader tells "signed by me" from "signed by someone else" without the key itself.

A reader with the key calls a row *verified* when the fingerprint is its own and the MAC
matches, and *damaged* when the fingerprint is its own but the MAC does not match (edited
after signing: recomputed by bench like a checksum failure). Every other row (no
signature, another machine's key, no key on this machine) is *unverified*: shown as such
on the boards, recomputed by bench unless ``--keep-unverified``, and re-run on demand by
``vibrogym verify``. To share verification between machines (a cluster), point
``VIBROGYM_SIGNING_KEY`` at one key file on each.

An HMAC needs the same secret to verify as to sign; that is what this threat model wants
(a store edited by anyone but its owner is caught) and why no public-key library is
needed. It does not let a third party verify a store: that is what ``verify`` is for.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import json
import os
import secrets
from collections import Counter
from pathlib import Path

import vibrogym
from vibrogym.machine import describe
from vibrogym.untrusted import UntrustedFileError, read_bytes

__all__ = [
    "KEY_ENV",
    "code_hash",
    "key_path",
    "load_key",
    "machine",
    "mac",
    "signer_id",
    "unverified_note",
]

#: Environment variable naming the signing key file.
KEY_ENV = "VIBROGYM_SIGNING_KEY"
#: Bytes of a new key (256 bits, HMAC-SHA256's block-size-safe length).
KEY_BYTES = 32


def key_path() -> Path:
    """The signing key file (see the module docstring)."""
    if os.environ.get(KEY_ENV):
        return Path(os.environ[KEY_ENV]).expanduser()
    base = os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config"
    return Path(base) / "vibrogym" / "signing.key"


def load_key(create: bool = False) -> bytes | None:
    """This machine's signing key, or None when there is none (and ``create`` is False) or
    it cannot be created (a read-only home: rows are then written unsigned).

    The file holds the key as hex; one that is not at least :data:`KEY_BYTES` bytes of hex
    is refused with :class:`~vibrogym.untrusted.UntrustedFileError` (a truncated key would
    sign weakly).
    """
    path = key_path()
    if not path.exists() and create:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            pass  # another process made it first: read theirs
        except OSError:
            return None
        else:
            with os.fdopen(fd, "w") as f:
                f.write(secrets.token_hex(KEY_BYTES) + "\n")
    if not path.exists():
        return None
    text = read_bytes(path, max_bytes=4096, what="signing key").decode("ascii", "replace")
    try:
        key = bytes.fromhex(text.strip())
    except ValueError:
        key = b""
    if len(key) < KEY_BYTES:
        raise UntrustedFileError(
            f"signing key {str(path)!r} is not {KEY_BYTES} bytes of hex "
            f"(delete it to make a new one, or fix {KEY_ENV})"
        )
    return key


def signer_id(key: bytes) -> str:
    """Public fingerprint of a key (16 hex digits; reveals nothing usable about it)."""
    return hashlib.sha256(b"vibrogym signer\0" + key).hexdigest()[:16]


def mac(key: bytes, *fields: str) -> str:
    """HMAC-SHA256 (hex) of the fields, each length-prefixed so no two field lists
    give the same message."""
    msg = b"".join(f"{len(f.encode())}:".encode() + f.encode() for f in fields)
    return hmac.new(key, msg, hashlib.sha256).hexdigest()


@functools.lru_cache(maxsize=1)
def machine() -> str:
    """What this process computes on, as canonical JSON (:func:`vibrogym.machine.describe`:
    host, CPU, BLAS kernel, platform, versions)."""
    return json.dumps(describe(), sort_keys=True, separators=(",", ":"))


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """SHA-256 (32 hex digits) of the installed package's ``.py``, ``.yaml`` and ``.yml``
    files, names and bytes in sorted order (reference agents and data files excluded:
    an agent's own digest is part of its job key)."""
    root = Path(vibrogym.__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(
        p
        for ext in ("*.py", "*.yaml", "*.yml")
        for p in root.rglob(ext)
        if "reference_agents" not in p.parts
    ):
        data = f.read_bytes()
        h.update(f"{f.relative_to(root).as_posix()}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()[:32]


def unverified_note(rows) -> str | None:
    """One line saying how many of ``rows`` (store rows with ``verified`` and
    ``controller``) this machine cannot verify, by controller; None when all verify."""
    bad = Counter(r.controller for r in rows if not r.verified)
    if not bad:
        return None
    names = ", ".join(f"{c} ({n})" for c, n in sorted(bad.items())[:10])
    more = f", ... and {len(bad) - 10} more controllers" if len(bad) > 10 else ""
    return (
        f"{sum(bad.values())} of {len(rows)} rows unverified (not signed with this "
        f"machine's key {str(key_path())!r}: computed elsewhere, or edited since): "
        f"{names}{more}; `vibrogym verify STORE` re-runs a sample, `vibrogym bench` "
        f"recomputes them"
    )
