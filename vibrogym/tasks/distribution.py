"""A task's training distribution: per-episode scenarios drawn from a seeded generator.

A :class:`TrainingDistribution` turns a generator into one ``reset(options=...)`` dict per
episode. It holds three kinds of entries (all scenario keys of the task's env):

* ``parameters``: a scalar key drawn uniformly from a :class:`Support` (a union of closed
  intervals, e.g. ``tip_mass`` in [2, 8] g or [12, 20] g);
* ``fixed``: keys passed unchanged (``start_offset_std``);
* ``events``: a list-valued key (``excitation``, ``payload_changes``, ``force_steps``)
  drawn as :class:`EventSpec`: a random number of events, each at a uniform random time,
  with its own fields drawn from their supports (e.g. impulse amplitudes) and fixed fields
  (``kind: impulse``). Times are sorted; two events may fall on one step (they add).

Copies are never in lockstep: each episode's draw is independent, and per-copy generators
come from :func:`episode_generators` (``numpy.random.SeedSequence(seed).spawn``), so the
scenarios of copy ``i`` do not depend on how many copies run.

:meth:`TrainingDistribution.violations` is the other direction: the places where a given
scenario lies outside everything the distribution can produce. A task's test scenarios
must have at least one such place on a value (not only on a count); the tests hold every
bundled task to it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

__all__ = ["EventSpec", "Support", "TrainingDistribution", "Violation", "episode_generators"]


@dataclass(frozen=True)
class Support:
    """A union of closed intervals ``[(low, high), ...]`` (SI units), sorted by ``low``.

    :meth:`sample` draws uniformly over the union (an interval is picked with probability
    proportional to its length; if every interval is a point, each point equally often).

    Attributes
    ----------
    intervals : tuple of (float, float)
        The intervals ``(low, high)``, ``low <= high``, sorted by ``low``.
    """

    intervals: tuple[tuple[float, float], ...]

    def sample(self, rng: np.random.Generator) -> float:
        """One uniform draw from the union of the intervals."""
        lows = np.array([a for a, _ in self.intervals])
        widths = np.array([b - a for a, b in self.intervals])
        total = widths.sum()
        p = widths / total if total > 0 else np.full(len(widths), 1.0 / len(widths))
        j = int(rng.choice(len(widths), p=p))
        return float(lows[j] + widths[j] * rng.random())

    def contains(self, value: float) -> bool:
        """True if ``value`` lies in one of the closed intervals."""
        return any(a <= value <= b for a, b in self.intervals)

    @property
    def low(self) -> float:
        return self.intervals[0][0]

    @property
    def high(self) -> float:
        return max(b for _, b in self.intervals)

    def __str__(self) -> str:
        return " u ".join(f"[{a:g}, {b:g}]" for a, b in self.intervals)


@dataclass(frozen=True)
class EventSpec:
    """How one list-valued scenario key (``payload_changes``, ``excitation`` ...) is drawn.

    Attributes
    ----------
    count : (int, int)
        Inclusive range of the number of events.
    time : (float, float)
        Range of the event times (s), drawn uniformly.
    fields : dict
        Name -> :class:`Support`, or ``(size, Support)`` for a vector such as a 4-axis
        force: the drawn entries of each event.
    fixed : dict
        Entries every event gets unchanged (``{"kind": "impulse"}``).
    """

    count: tuple[int, int]
    time: tuple[float, float]
    fields: dict = field(default_factory=dict, hash=False)
    fixed: dict = field(default_factory=dict, hash=False)

    def sample(self, rng: np.random.Generator) -> list[dict]:
        n = int(rng.integers(self.count[0], self.count[1] + 1))
        times = np.sort(rng.uniform(self.time[0], self.time[1], size=n))
        events = []
        for t in times:
            ev = {**self.fixed, "time": float(t)}
            for name, spec in self.fields.items():
                if isinstance(spec, Support):
                    ev[name] = spec.sample(rng)
                else:
                    size, support = spec
                    ev[name] = [support.sample(rng) for _ in range(size)]
            events.append(ev)
        return events


class Violation(NamedTuple):
    """One place where a scenario lies outside a training distribution.

    Attributes
    ----------
    field : str
        The dotted scenario path (``tip_mass``, ``excitation[0].amplitude``,
        ``excitation.count``).
    value : object
        What the scenario has.
    support : str
        What training can produce (as text).
    beyond : bool
        The value lies beyond the training *range*: outside the hull ``[low, high]`` of
        its support, or of a kind training never produces (a fixed entry changed, a field
        training never sets). False for a value in a gap inside the range, an event time or
        an event count.
    """

    field: str
    value: object
    support: str
    beyond: bool = False

    @property
    def on_value(self) -> bool:
        """True unless it is only about how many events there are."""
        return not self.field.endswith(".count")

    def __str__(self) -> str:
        return f"{self.field} = {self.value!r} (training: {self.support})"


@dataclass(frozen=True)
class TrainingDistribution:
    """Per-episode scenario sampler of a task (see the module docstring).

    Attributes
    ----------
    parameters : dict
        Scalar scenario key -> :class:`Support` it is drawn from.
    fixed : dict
        Scenario keys passed unchanged.
    events : dict
        List-valued scenario key -> :class:`EventSpec`."""

    parameters: dict = field(default_factory=dict, hash=False)  # key -> Support
    fixed: dict = field(default_factory=dict, hash=False)  # key -> value
    events: dict = field(default_factory=dict, hash=False)  # key -> EventSpec

    @property
    def keys(self) -> set[str]:
        """Every scenario key the distribution sets."""
        return set(self.parameters) | set(self.fixed) | set(self.events)

    def sample(self, rng: np.random.Generator) -> dict:
        """One episode's ``reset(options=...)`` dict (plain floats, lists and dicts).

        Parameters
        ----------
        rng : numpy.random.Generator
            The only source of randomness (parameters first, in the order declared, then
            the events).
        """
        out = {k: _copy(v) for k, v in self.fixed.items()}
        for key, support in self.parameters.items():
            out[key] = support.sample(rng)
        for key, spec in self.events.items():
            out[key] = spec.sample(rng)
        return out

    def violations(self, options: dict) -> list[Violation]:
        """Where ``options`` (a scenario dict) lies outside what :meth:`sample` produces.

        Keys the distribution does not set are not compared (a task refuses them in its
        test scenarios, see :mod:`vibrogym.tasks.spec`). Empty list: the scenario could
        have been drawn in training.
        """
        out = []
        for key, value in options.items():
            if key in self.parameters:
                support = self.parameters[key]
                if not _is_number(value) or not support.contains(float(value)):
                    out.append(Violation(key, value, str(support), _beyond([value], support)))
            elif key in self.fixed:
                if value != self.fixed[key]:
                    out.append(Violation(key, value, f"always {self.fixed[key]!r}", True))
            elif key in self.events:
                out += _event_violations(key, value, self.events[key])
        return out


def _event_violations(key: str, value, spec: EventSpec) -> list[Violation]:
    events = value if isinstance(value, list) else [value]
    out = []
    if not spec.count[0] <= len(events) <= spec.count[1]:
        out.append(Violation(f"{key}.count", len(events), f"{spec.count[0]}..{spec.count[1]}"))
    lo, hi = spec.time
    for j, ev in enumerate(events):
        where = f"{key}[{j}]"
        if not isinstance(ev, dict):
            out.append(Violation(where, ev, "a dict"))
            continue
        for name, v in ev.items():
            if name == "time":
                if not _is_number(v) or not lo <= float(v) <= hi:
                    out.append(Violation(f"{where}.time", v, f"[{lo:g}, {hi:g}] s"))
            elif name in spec.fixed:
                if v != spec.fixed[name]:
                    out.append(
                        Violation(f"{where}.{name}", v, f"always {spec.fixed[name]!r}", True)
                    )
            elif name in spec.fields:
                f = spec.fields[name]
                size, support = (None, f) if isinstance(f, Support) else f
                vals = [v] if size is None else (v if isinstance(v, list) else [v])
                ok = (size is None or len(vals) == size) and all(
                    _is_number(x) and support.contains(float(x)) for x in vals
                )
                if not ok:
                    out.append(
                        Violation(
                            f"{where}.{name}",
                            v,
                            str(support) + ("" if size is None else f" x {size}"),
                            size is not None and len(vals) != size or _beyond(vals, support),
                        )
                    )
            else:
                out.append(Violation(f"{where}.{name}", v, "never set in training", True))
        if "time" not in ev:
            out.append(Violation(f"{where}.time", None, f"[{lo:g}, {hi:g}] s"))
    return out


def _beyond(values, support: Support) -> bool:
    """Whether any of ``values`` is not a number in the hull ``[low, high]`` of ``support``."""
    return any(not _is_number(x) or not support.low <= float(x) <= support.high for x in values)


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _copy(v):
    if isinstance(v, dict):
        return {k: _copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_copy(x) for x in v]
    return v


def episode_generators(seed: int, n: int) -> list[np.random.Generator]:
    """``n`` independent generators (one per env copy) from one seed.

    ``SeedSequence(seed).spawn(n)``: copy ``i``'s stream does not depend on ``n``.

    Parameters
    ----------
    seed : int
        The root seed.
    n : int
        Number of generators.

    Returns
    -------
    list of numpy.random.Generator"""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(int(n))]
