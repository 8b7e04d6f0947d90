"""Reading files that anyone may have written: agent directories, result stores' side files,
suites, tasks, configs.

Every reader of such a file goes through :func:`read_bytes` / :func:`read_json`, so each
read is bounded before it starts: the path must be a *regular* file (a FIFO would block, a
device such as ``/dev/zero`` never ends), inside its directory when one is given (a symlink
pointing out of an agent directory is refused, not followed), and no larger than a cap
(checked on the file's size before reading, so an 8 GB sparse file is refused without a
read). Parsed JSON is refused past :data:`MAX_DEPTH` levels of nesting (deep nesting
otherwise ends in a ``RecursionError`` somewhere downstream). Every refusal is one
:class:`UntrustedFileError` line naming the file and the limit.
"""

from __future__ import annotations

import json
import os
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from vibrogym.errors import InputFileError

__all__ = [
    "MAX_DEPTH",
    "UntrustedFileError",
    "check_depth",
    "parse_json",
    "read_bytes",
    "read_json",
    "regular_file",
]

#: Deepest nesting of lists / mappings accepted in JSON or YAML data (the project's own
#: files nest at most 6 levels).
MAX_DEPTH = 64


class UntrustedFileError(InputFileError):
    """A file refused before (or while) reading it: not a regular file, outside its
    directory, over its size cap, nested too deep or not parseable."""


def regular_file(
    path: str | Path, *, max_bytes: int, root: str | Path | None = None, what: str = "file"
) -> Path:
    """``path`` if it is a regular file of at most ``max_bytes`` bytes (inside ``root``
    after resolving symlinks, when given), else :class:`UntrustedFileError`."""
    p = Path(path)
    if root is not None:
        base = Path(root).resolve()
        real = p.resolve()
        if real != base and base not in real.parents:
            raise UntrustedFileError(
                f"{what} {str(p)!r} points outside {str(root)!r} "
                f"(a symlink out of the directory is not followed)"
            )
    try:
        st = p.stat()
    except OSError as exc:
        raise UntrustedFileError(f"{what} {str(p)!r} cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise UntrustedFileError(
            f"{what} {str(p)!r} is not a regular file (a FIFO, device or directory is not read)"
        )
    if st.st_size > max_bytes:
        raise UntrustedFileError(
            f"{what} {str(p)!r} is {st.st_size} bytes, more than the {max_bytes} allowed"
        )
    return p


def read_bytes(
    path: str | Path, *, max_bytes: int, root: str | Path | None = None, what: str = "file"
) -> bytes:
    """The bytes of a :func:`regular_file` (never more than ``max_bytes``: a file that
    grows while it is read is refused)."""
    p = regular_file(path, max_bytes=max_bytes, root=root, what=what)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)  # a FIFO swapped in never blocks
    try:
        fd = os.open(p, flags)
    except OSError as exc:
        raise UntrustedFileError(f"{what} {str(p)!r} cannot be read ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            raise UntrustedFileError(f"{what} {str(p)!r} is not a regular file")
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise UntrustedFileError(f"{what} {str(p)!r} is larger than {max_bytes} bytes")
    return data


def check_depth(value: Any, what: str, max_depth: int = MAX_DEPTH) -> Any:
    """``value`` if its lists / tuples / mappings nest at most ``max_depth`` levels
    (walked without recursion), else :class:`UntrustedFileError`."""
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        children: Iterable[Any]
        if isinstance(item, dict):
            children = item.values()
        elif isinstance(item, (list, tuple)):
            children = item
        else:
            continue
        if depth > max_depth:
            raise UntrustedFileError(f"{what} nests deeper than {max_depth} levels")
        stack.extend((c, depth + 1) for c in children)
    return value


def parse_json(text: str | bytes, what: str, max_depth: int = MAX_DEPTH) -> Any:
    """Parse JSON text; invalid text and nesting past ``max_depth`` are refused with one
    :class:`UntrustedFileError` line (``what`` names the source in it)."""
    try:
        value = json.loads(text)
    except RecursionError:
        raise UntrustedFileError(f"{what} nests deeper than {max_depth} levels") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise UntrustedFileError(f"{what} is not valid JSON ({exc})") from None
    return check_depth(value, what, max_depth)


def read_json(
    path: str | Path,
    *,
    max_bytes: int,
    root: str | Path | None = None,
    what: str = "file",
    max_depth: int = MAX_DEPTH,
) -> Any:
    """:func:`read_bytes` then :func:`parse_json`."""
    data = read_bytes(path, max_bytes=max_bytes, root=root, what=what)
    return parse_json(data, f"{what} {str(path)!r}", max_depth)
