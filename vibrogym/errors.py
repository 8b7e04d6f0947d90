"""Project exception classes.

Every input check raises one of these (never ``assert``, which vanishes under ``python -O``).
They derive from the built-in exception a caller would expect, so ``except ValueError`` works.
"""

from __future__ import annotations

import numpy as np


class ParameterError(ValueError):
    """A physical or configuration parameter is outside its allowed range."""


class ActionError(ValueError):
    """An action has the wrong shape or contains NaN/inf."""


class ShapeError(ValueError):
    """A matrix or signal has the wrong dimensions."""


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
    """Raise :class:`TypeError` naming unknown keys of ``mapping`` (like unknown kwargs)."""
    unknown = set(mapping) - set(allowed)
    if unknown:
        raise TypeError(
            f"{name}: unknown key(s) {sorted(unknown)}; allowed keys are {sorted(allowed)}"
        )
