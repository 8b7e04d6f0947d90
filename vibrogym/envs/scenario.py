"""Validation of scenario dicts (the ``reset(options=...)`` of the structural envs).

A scenario says what happens in an episode: the excitation events and parameter
schedules. Each env lists its own keys; this module checks the shared excitation format:

``excitation``: one event dict or a list of them, each with ``kind`` and

* ``"impulse"``: ``time`` (s, default 0), ``amplitude`` (N s, required): a force pulse of
  ``amplitude / dt`` held over one control period starting at ``time``;
* ``"initial_deflection"``: ``amplitude`` (m, required): the static deflection of the
  disturbance point under a force there, released at t = 0 from rest;
* ``"random"``: ``start``/``stop`` (s), ``std`` (N), ``cutoff_hz`` (Hz): Gaussian force,
  first-order low-pass filtered (unit variance after the filter, scaled by ``std``), held
  over each control period;
* ``"none"``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from vibrogym.errors import ParameterError, check_keys, check_mapping, check_range

EVENT_KEYS = {
    "impulse": {"kind", "time", "amplitude"},
    "initial_deflection": {"kind", "amplitude"},
    "random": {"kind", "start", "stop", "std", "cutoff_hz"},
    "none": {"kind"},
}


@dataclass
class Excitation:
    """The validated excitation of one episode (times in s, forces in N)."""

    impulses: list = field(default_factory=list)  # [(time_s, amplitude_Ns)]
    initial_deflection: float = 0.0  # m
    random: tuple | None = None  # (start_s, stop_s, std_N, cutoff_hz)

    @property
    def end_time(self) -> float:
        """Time (s) after which no more excitation is applied (0 for initial conditions)."""
        t = [time for time, _ in self.impulses]
        if self.random is not None:
            t.append(self.random[1])
        return max(t, default=0.0)


def parse_excitation(
    value, episode_length: float, max_amplitude: Mapping[str, float]
) -> Excitation:
    """Validate the ``excitation`` entry of a scenario.

    ``max_amplitude`` maps kinds to the largest allowed |amplitude| (``random``: std).
    """
    events = value if isinstance(value, (list, tuple)) else [value]
    exc = Excitation()
    for k, ev in enumerate(events):
        where = f"excitation[{k}]"
        if not isinstance(ev, dict) or "kind" not in ev:
            raise ParameterError(
                f"{where} must be a dict with a 'kind' in {sorted(EVENT_KEYS)}, got {ev!r}"
            )
        kind = ev["kind"]
        if kind not in EVENT_KEYS:
            raise ParameterError(f"{where}.kind = {kind!r} is not one of {sorted(EVENT_KEYS)}")
        check_keys(where, ev, EVENT_KEYS[kind])
        if kind == "impulse":
            lim = max_amplitude["impulse"]
            _require_amplitude(where, ev, lim, "N s")
            exc.impulses.append(
                (
                    check_range(f"{where}.time", ev.get("time", 0.0), 0.0, episode_length, "s"),
                    check_range(f"{where}.amplitude", ev["amplitude"], -lim, lim, "N s"),
                )
            )
        elif kind == "initial_deflection":
            lim = max_amplitude["initial_deflection"]
            _require_amplitude(where, ev, lim, "m")
            exc.initial_deflection = check_range(
                f"{where}.amplitude", ev["amplitude"], -lim, lim, "m"
            )
        elif kind == "random":
            if exc.random is not None:
                raise ParameterError(f"{where}: only one 'random' excitation per episode")
            start = check_range(f"{where}.start", ev.get("start", 0.0), 0.0, episode_length, "s")
            stop = check_range(
                f"{where}.stop", ev.get("stop", episode_length), start, episode_length, "s"
            )
            std = check_range(
                f"{where}.std",
                ev.get("std", max_amplitude["random"] / 10),
                0.0,
                max_amplitude["random"],
                "N",
            )
            cutoff = check_range(f"{where}.cutoff_hz", ev.get("cutoff_hz", 50.0), 0.1, 1e5, "Hz")
            exc.random = (start, stop, std, cutoff)
    return exc


def _require_amplitude(where: str, event: dict, limit: float, unit: str) -> None:
    """An impulse or initial deflection must say how large it is (no silent default)."""
    if "amplitude" not in event:
        raise ParameterError(
            f"{where}.amplitude is missing: give the {event['kind']} "
            f"amplitude in [{-limit:g}, {limit:g}] {unit}"
        )


def merge_scenario(
    defaults: dict, named: Mapping[str, dict], options: dict | None, allowed
) -> dict:
    """Resolve ``options`` into a full scenario: a ``name`` picks a named scenario, the other
    keys override it; unknown keys raise ``TypeError`` naming them."""
    options = check_mapping(
        "reset options (a scenario)",
        options,
        f"a dict of scenario keys {sorted(set(allowed) | {'name'})}",
    )
    name = options.pop("name", None)
    base = dict(defaults)
    if name is not None:
        if not isinstance(name, str) or name not in named:
            raise ParameterError(f"scenario name = {name!r} is not one of {sorted(named)}")
        base.update(named[name])
    check_keys("scenario", options, allowed)
    base.update(options)
    return base


def timed_events(name: str, value, keys: set, example: str):
    """Validate a scenario list of event dicts (``payload_changes``, ``force_steps``, ...):
    yields ``(where, event)`` with ``where`` the name for error messages, after checking
    that ``value`` is a list of dicts with keys in ``keys`` (``example`` describes one)."""
    if not isinstance(value, (list, tuple)):
        raise ParameterError(f"scenario.{name} must be a list of {example}, got {value!r}")
    for j, ev in enumerate(value):
        where = f"scenario.{name}[{j}]"
        if not isinstance(ev, dict):
            raise ParameterError(f"{where} must be a dict {example}, got {ev!r}")
        check_keys(where, ev, keys)
        yield where, ev


def lowpass_coefficient(cutoff_hz: float, dt: float) -> float:
    """Pole ``a = exp(-2 pi f_c dt)`` of the discrete first-order low-pass of the random force."""
    return float(np.exp(-2 * np.pi * cutoff_hz * dt))
