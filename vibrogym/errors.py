"""Project exception classes.

Every input check raises one of these (never ``assert``, which vanishes under ``python -O``).
All derive from :class:`VibrogymError` (the errors a user can fix: a bad name, an
out-of-range value, an unreadable file) *and* from the built-in exception a caller would
expect, so ``except ValueError`` works. The command line (:mod:`vibrogym.cli`) prints a
:class:`VibrogymError` as one line and exits with status 2; any other exception is a bug
and keeps its traceback.
"""

from __future__ import annotations

import difflib
import numbers
from collections.abc import Iterable, Mapping

import numpy as np


class VibrogymError(Exception):
    """Base of the errors a user can fix; the CLI shows them as one line (exit status 2)."""


class ParameterError(VibrogymError, ValueError):
    """A physical or configuration parameter is outside its allowed range."""


class ActionError(VibrogymError, ValueError):
    """An action has the wrong shape or contains NaN/inf."""


class ShapeError(VibrogymError, ValueError):
    """A matrix or signal has the wrong dimensions."""


class OptionError(VibrogymError, TypeError):
    """Unknown keyword arguments or options (a ``TypeError``, like an unknown kwarg)."""


class InputFileError(VibrogymError, OSError):
    """A file or directory a user named is missing, unreadable or of the wrong kind."""


class MissingDependencyError(VibrogymError, ModuleNotFoundError):
    """An optional dependency (an extra such as ``rl`` or ``ray``) is not installed."""


class EnvStateError(VibrogymError, RuntimeError):
    """An env method was called in the wrong state (``step`` before ``reset``, or after the
    episode ended without a new ``reset``)."""


def _is_number(value) -> bool:
    """A real number (int, float, numpy scalar or 0-d array), never a bool or a string."""
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def check_range(name: str, value, low: float, high: float, unit: str = "") -> float:
    """Return ``value`` as float if ``low <= value <= high``, else raise :class:`ParameterError`.

    The message names the parameter, the value and the allowed range, e.g.
    ``tip_mass_kg = 0.5 kg is outside the allowed range [0.002, 0.02] kg``. Strings and
    booleans are refused (``"3"`` or ``True`` are not numbers here).
    """
    if not _is_number(value):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not np.isfinite(v) or v < low or v > high:
        u = f" {unit}" if unit else ""
        raise ParameterError(
            f"{name} = {value!r}{u} is outside the allowed range [{low:g}, {high:g}]{u}"
        )
    return v


def check_int(name: str, value, low: int, high: int) -> int:
    """Return ``value`` as int if it is an integer (not a bool, not 2.5) in [low, high]."""
    is_int = isinstance(value, (numbers.Integral, np.integer)) and not isinstance(
        value, (bool, np.bool_)
    )
    if not is_int:
        raise ParameterError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
    if not low <= int(value) <= high:
        raise ParameterError(f"{name} = {value!r} is outside the allowed range [{low}, {high}]")
    return int(value)


def check_bool(name: str, value) -> bool:
    """Return ``value`` if it is a bool (``True``/``False``, numpy bools); ``"no"``, 0 or
    None are refused, never read as truth values."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_seed(name: str, value) -> int | None:
    """Return a seed: None or an integer >= 0 (numpy integers included; not a bool)."""
    if value is None:
        return None
    return check_int(name, value, 0, 2**63 - 1)


def check_mapping(name: str, value, what: str = "a dict") -> dict:
    """Return ``dict(value)`` for a mapping with string keys; None gives ``{}``."""
    if value is None:
        return {}
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise ParameterError(f"{name} must be {what} or None, got {value!r}")
    return dict(value)


def did_you_mean(word, choices: Iterable, n: int = 1, cutoff: float = 0.6) -> str:
    """The hint appended to an error about an unknown name.

    Parameters
    ----------
    word : str
        The unknown name (anything else gives no hint).
    choices : iterable of str
        The known names (non-strings among them are ignored).
    n : int
        At most this many suggestions, closest first.
    cutoff : float
        Similarity in [0, 1] a suggestion needs (:func:`difflib.get_close_matches`).

    Returns
    -------
    str
        ``" (did you mean 'a' or 'b'?)"``, or ``""`` when no known name is close.
    """
    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(
        word, [c for c in choices if isinstance(c, str)], n=n, cutoff=cutoff
    )
    return f" (did you mean {' or '.join(map(repr, close))}?)" if close else ""


def check_choice(name: str, value, allowed) -> str:
    """Raise :class:`ParameterError` unless ``value`` is one of ``allowed`` (the message
    lists them, with a :func:`did_you_mean` hint)."""
    if value not in allowed:
        raise ParameterError(
            f"{name} = {value!r} is not one of {sorted(allowed)}{did_you_mean(value, allowed)}"
        )
    return value


def as_matrix(name: str, value, rows: int | None, cols: int | None) -> np.ndarray:
    """``value`` as a float 2-D matrix, checked against ``(rows, cols)`` (None: any);
    raises :class:`~vibrogym.errors.ShapeError` naming ``name``."""
    m = np.atleast_2d(np.asarray(value, dtype=float))
    if m.ndim != 2:
        raise ShapeError(f"{name} must be a 2-D matrix, got shape {m.shape}")
    if (rows is not None and m.shape[0] != rows) or (cols is not None and m.shape[1] != cols):
        raise ShapeError(f"{name} has shape {m.shape}, expected ({rows}, {cols})")
    return m


def check_keys(name: str, mapping: dict, allowed) -> None:
    """Raise :class:`OptionError` (a ``TypeError``, like unknown kwargs) naming unknown keys
    of ``mapping``."""
    unknown = set(mapping) - set(allowed)
    if unknown:
        raise OptionError(
            f"{name}: unknown key(s) {sorted(unknown)}; allowed keys are {sorted(allowed)}"
        )
