"""Field validators of the config files, and the canonical JSON that identifies their data.

The suites (:mod:`vibrogym.evaluation.suites`), the protocol tasks (:mod:`vibrogym.tasks.spec`)
and the sweep plans (:mod:`vibrogym.tasks.sweep_plan`) are YAML files read by
:func:`vibrogym.safe_yaml.load_yaml` into plain data, then validated field by field with the
functions here: each takes the field's dotted ``path`` (``tasks.beam_impulse.test.seeds``),
the value, and what is allowed, and raises :class:`SchemaError` with the message
``<path>: <value> is not <what is allowed>`` (:func:`fail`). Each loader turns that into its
own error class (``SuiteError``, ``TaskError``, ``PlanError``) with the same message.

:func:`canonical_json` is the one serialisation that job keys, design caches, sweep
records and the long-horizon check's reference cache hash: equal data gives equal text on
any machine and Python version.

This module sits below every layer that reads config data (``agents``, ``evaluation``,
``tasks``; see ``docs/contributing.md``) and imports nothing of the package but
:mod:`vibrogym.errors`.

YAML 1.1 (PyYAML) reads ``1e6`` as a string; :func:`as_number` accepts such strings, so
``1e-3`` means 0.001 in every file.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import NoReturn

from vibrogym.errors import ParameterError, did_you_mean

__all__ = [
    "ENV_ID",
    "LABEL",
    "NUMBER",
    "SchemaError",
    "as_json_data",
    "as_mapping",
    "as_number",
    "as_seeds",
    "as_text",
    "bundled_file",
    "canonical_json",
    "check_keys",
    "fail",
    "valid_label",
]

#: A number written as text (YAML 1.1 leaves ``1e6`` and ``1_000`` strings): optional sign,
#: digits with ``_`` grouping, optional fraction and exponent.
NUMBER = re.compile(r"^[-+]?(?:\d[\d_]*(?:\.[\d_]*)?|\.\d[\d_]*)(?:[eE][-+]?\d+)?$")
#: A label (controller, scenario, suite, baseline name): a letter, then letters, digits,
#: ``_ . + -``.
LABEL = re.compile(r"^[A-Za-z][A-Za-z0-9_.+-]*$")
#: The form of a Gymnasium env id, ``namespace/Name-v<k>`` (whether it is registered is
#: :func:`vibrogym.envs.catalog.check_env_id`'s question).
ENV_ID = re.compile(r"^[A-Za-z0-9_.-]+/[A-Za-z0-9_.-]+-v\d+$")


class SchemaError(ParameterError):
    """A field of a config file is malformed; the message starts with its dotted path."""


def fail(path: str, value, allowed: str) -> NoReturn:
    """Raise :class:`SchemaError` ``<path>: <value!r> is not <allowed>``."""
    raise SchemaError(f"{path}: {value!r} is not {allowed}")


def check_keys(path: str, mapping: Mapping, allowed: Iterable[str], required=()) -> None:
    """Refuse a key of ``mapping`` outside ``allowed`` (with the closest allowed key as a
    hint) and a missing ``required`` key; :class:`SchemaError` naming ``path``."""
    allowed = sorted(allowed)
    for k in mapping:
        if k not in allowed:
            hint = did_you_mean(str(k), allowed)
            raise SchemaError(f"{path}: unknown key {k!r}{hint}; allowed keys are {allowed}")
    for k in required:
        if k not in mapping:
            raise SchemaError(f"{path}: missing required key {k!r}")


def as_mapping(path: str, value, allowed: str = "a mapping") -> dict:
    """``value`` as a dict with string keys (``{}`` for None, an absent optional block);
    :class:`SchemaError` saying ``allowed`` when it is not a mapping."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        fail(path, value, allowed)
    for k in value:
        if not isinstance(k, str):
            raise SchemaError(f"{path}: key {k!r} is not a string")
    return dict(value)


def as_text(
    path: str, value, pattern: re.Pattern | None = None, allowed: str = "a non-empty string"
) -> str:
    """``value`` if it is a non-empty string (matching ``pattern`` when given), else
    :class:`SchemaError` saying ``allowed``."""
    if not isinstance(value, str) or not value or (pattern and not pattern.match(value)):
        fail(path, value, allowed)
    return value


def as_number(path: str, value, low: float, high: float, unit: str) -> float:
    """``value`` as a finite float in ``[low, high]`` (``unit``, e.g. ``"s"``, is named in
    the message); a string in :data:`NUMBER` form counts as its number, a bool never does."""
    if isinstance(value, str) and NUMBER.match(value.strip()):
        value = float(value.replace("_", ""))
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        fail(path, value, f"a number in [{low:g}, {high:g}] {unit}".rstrip())
    if not low <= value <= high:
        fail(path, value, f"in the allowed range [{low:g}, {high:g}] {unit}".rstrip())
    return float(value)


def as_seeds(path: str, value) -> tuple[int, ...]:
    """``value`` as a tuple of distinct seeds: a non-empty list of integers in
    ``[0, 2**32)`` (what ``numpy.random.SeedSequence`` and ``reset(seed=...)`` take)."""
    ok = (
        isinstance(value, list)
        and value
        and all(isinstance(s, int) and not isinstance(s, bool) for s in value)
    )
    if not ok:
        fail(path, value, "a list of integers")
    if any(s < 0 or s >= 2**32 for s in value):
        fail(path, value, "a list of integers in [0, 2**32)")
    if len(set(value)) != len(value):
        fail(path, value, "a list of distinct integers")
    return tuple(value)


def as_json_data(path: str, value):
    """``value`` unchanged if :func:`canonical_json` can serialise it (a job key can hash
    it), else :class:`SchemaError` (non-string keys, NaN, infinities, objects)."""
    try:
        canonical_json(value)
    except (TypeError, ValueError) as exc:
        raise SchemaError(f"{path}: {value!r} is not plain data ({exc})") from None
    return value


def valid_label(text) -> bool:
    """Whether ``text`` can be a controller or scenario label (:data:`LABEL`: letters,
    digits, ``_ . + -``, starting with a letter)."""
    return isinstance(text, str) and bool(LABEL.match(text))


def canonical_json(data) -> str:
    """Canonical JSON text of ``data`` (sorted keys, no whitespace, ASCII, no NaN/inf).

    Raises ``TypeError`` / ``ValueError`` (from :func:`json.dumps`) for data that is not
    plain JSON data.
    """
    return json.dumps(
        data, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False
    )


def bundled_file(name_or_path, directory: Path, names, what: str, error=None) -> Path:
    """The YAML file a bundled-name-or-path argument names (``--task``, ``--sweep``).

    ``name_or_path`` without a ``.yaml`` / ``.yml`` suffix must be one of ``names`` (a
    bundled file of ``directory``; names only, so a lookup never climbs out of it), else it
    is a path. Errors (``error``, default :class:`SchemaError`) say ``what`` was asked for,
    list the bundled names with the closest match, and never quote a file's content.
    """
    error = SchemaError if error is None else error
    text = str(name_or_path)
    path = Path(text)
    if path.suffix not in (".yaml", ".yml"):
        names = list(names)
        if text not in names:
            raise error(
                f"{what} {text!r} is not one of {names}{did_you_mean(text, names)}; "
                f"or pass a path to a .yaml file"
            )
        path = Path(directory) / f"{text}.yaml"
    if not path.is_file():
        raise error(f"{what} file {str(path)!r} does not exist")
    return path
