"""Project exception classes.

Every input check raises one of these (never ``assert``, which vanishes under ``python -O``).
All derive from :class:`VibrogymError` (the errors a user can fix: a bad name, an
out-of-range value, an unreadable file) *and* from the built-in exception a caller would
expect, so ``except ValueError`` works. The command line (:mod:`vibrogym.cli`) prints a
:class:`VibrogymError` as one line and exits with status 2; any other exception is a bug
and keeps its traceback.
"""

from __future__ import annotations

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


def check_range(name: str, value, low: float, high: float, unit: str = "") -> float:
    """Return ``value`` as float if ``low <= value <= high``, else raise :class:`ParameterError`.

    The message names the parameter, the value and the allowed range, e.g.
    ``tip_mass_kg = 0.5 kg is outside the allowed range [0.002, 0.02] kg``.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v < low or v > high:
        u = f" {unit}" if unit else ""
        raise ParameterError(
            f"{name} = {value!r}{u} is outside the allowed range [{low:g}, {high:g}]{u}"
        )
    return v


def check_choice(name: str, value, allowed) -> str:
    """Raise :class:`ParameterError` unless ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise ParameterError(f"{name} = {value!r} is not one of {sorted(allowed)}")
    return value


def check_keys(name: str, mapping: dict, allowed) -> None:
    """Raise :class:`OptionError` (a ``TypeError``, like unknown kwargs) naming unknown keys
    of ``mapping``."""
    unknown = set(mapping) - set(allowed)
    if unknown:
        raise OptionError(
            f"{name}: unknown key(s) {sorted(unknown)}; allowed keys are {sorted(allowed)}"
        )
