"""Typed contracts between the envs and the layers above them (no Gymnasium import).

Two frozen dataclasses replace the untyped dicts that used to carry plant knowledge upwards:

* :class:`EvaluationHints`: what the evaluation needs to score one copy's episode (the
  ``info`` keys of the scored noise-free outputs and of the applied commands, their names
  and units, the command limits, when the excitation ended, the natural frequencies, the
  settling floor). Every env publishes it (``env.unwrapped.evaluation_hints(i)``); the
  runner (:mod:`vibrogym.evaluation.runner`), the report pages and the training checks read
  its fields, never a dict key with a silent default.
* :class:`DesignPrior`: what a designer may know about the plant's uncertainty beyond the
  nominal design model: design-model keyword ranges to grid (the inverted-L's payload,
  2-20 g) and/or published alternative design models (the beam's three reduced models).
  The equal-prior designs (:mod:`vibrogym.baselines.robust`) design and score over it, so
  they need no env-specific branch; an env without one returns None from
  ``design_prior()``.

Both are exchanged through the public design interface
(:class:`vibrogym.envs.adapters._DesignAccess`); arrays in them are read-only copies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vibrogym.errors import ParameterError, ShapeError, check_choice, check_int

__all__ = ["CRITERIA", "DesignPrior", "EvaluationHints", "PriorRange"]

#: Selection rules of a multi-model design over a :class:`DesignPrior`: the candidate with
#: the smallest mean, or the smallest worst, cost ratio over the prior's models.
CRITERIA = ("mean", "worst")


def _frozen_array(name: str, value, ndim: int | None = 1) -> np.ndarray:
    """``value`` as a read-only float64 copy (``ndim``: the required dimension, None: any)."""
    a = np.array(value, dtype=float)
    if ndim is not None and a.ndim != ndim:
        raise ShapeError(f"{name} must be a {ndim}-d array, got shape {a.shape}")
    a.flags.writeable = False
    return a


def _names(name: str, value) -> tuple[str, ...]:
    """``value`` (a string or a sequence of strings) as a tuple of strings."""
    items = (value,) if isinstance(value, str) else tuple(value)
    if not all(isinstance(v, str) and v for v in items):
        raise ParameterError(f"{name} must be non-empty strings, got {value!r}")
    return items


@dataclass(frozen=True, eq=False)
class EvaluationHints:
    """What the evaluation needs to score one copy's episode (never shown to controllers).

    Read it when the copy's episode has ended, before the copy restarts: the excitation end
    and the natural frequencies depend on the episode's scenario.

    Attributes
    ----------
    output_keys : tuple of str
        ``info`` keys of the scored noise-free outputs, stacked as columns in this order
        (a key may hold several columns, e.g. the inverted-L's two sensor voltages).
    command_key : str
        ``info`` key of the applied physical commands (after saturation).
    command_limit : (m,) float array
        Physical limit of each command (the amplifier's saturation: V on the structures,
        A on the AMB).
    output_names : tuple of str
        One name per scored output column (metric names: ``rms_<name>``).
    output_units : tuple of str
        The physical unit of each scored output column (``"V"``, ``"microstrain"``,
        ``"m"``).
    command_names : tuple of str
        One name per command.
    excitation_end_s : float
        Time (s) after which the episode gets no more excitation and no parameter change;
        the settling time counts from it (0: an initial condition only).
    mode_freqs_hz : (k,) float array or None
        The plant's true natural frequencies (Hz) at the end of the episode (the bands of
        the modal attenuations); None for a plant without modes to report.
    settling_floor : float or (columns,) float array
        A band (in each scored output's unit) inside which an output counts as settled
        whatever its transient peak, for outputs whose noise-driven motion is not a
        transient to settle (the AMB: 1e-6 m, 5 x its sensor noise). Default 0: the band
        is relative to the peak only (:func:`vibrogym.scoring.metrics.settling_time`).
    """

    output_keys: tuple[str, ...]
    command_key: str
    command_limit: np.ndarray
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    command_names: tuple[str, ...]
    excitation_end_s: float = 0.0
    mode_freqs_hz: np.ndarray | None = None
    settling_floor: float | np.ndarray = 0.0

    def __post_init__(self):
        put = object.__setattr__
        put(self, "output_keys", _names("output_keys", self.output_keys))
        if not isinstance(self.command_key, str) or not self.command_key:
            raise ParameterError(
                f"command_key must be a non-empty string, got {self.command_key!r}"
            )
        put(self, "command_limit", _frozen_array("command_limit", self.command_limit))
        for name in ("output_names", "output_units", "command_names"):
            put(self, name, _names(name, getattr(self, name)))
        if len(self.output_units) != len(self.output_names):
            raise ShapeError(
                f"output_units has {len(self.output_units)} entries, output_names "
                f"{len(self.output_names)}: one unit per scored output"
            )
        if len(self.command_names) != self.command_limit.size:
            raise ShapeError(
                f"command_names has {len(self.command_names)} entries, "
                f"command_limit {self.command_limit.size}: one per command"
            )
        if not np.all(self.command_limit > 0):
            raise ParameterError(f"command_limit = {self.command_limit.tolist()} must be positive")
        end = float(self.excitation_end_s)
        if not (np.isfinite(end) and end >= 0):
            raise ParameterError(f"excitation_end_s = {self.excitation_end_s!r} s must be >= 0")
        put(self, "excitation_end_s", end)
        if self.mode_freqs_hz is not None:
            put(self, "mode_freqs_hz", _frozen_array("mode_freqs_hz", self.mode_freqs_hz))
        floor = (
            float(self.settling_floor)
            if np.ndim(self.settling_floor) == 0
            else _frozen_array("settling_floor", self.settling_floor)
        )
        if not np.all(np.asarray(floor) >= 0):
            raise ParameterError(f"settling_floor = {self.settling_floor!r} must be >= 0")
        put(self, "settling_floor", floor)


@dataclass(frozen=True)
class PriorRange:
    """A design-model keyword whose value a designer knows only as a range.

    Attributes
    ----------
    name : str
        The keyword of ``env.design_model`` (``"tip_mass"``); a design over the prior
        takes its range as the option ``<name>_range``, and a task prior's
        ``parameters[name]`` replaces it.
    low, high : float
        The declared range (the plant model's validity range), in ``unit``.
    unit : str
        Its unit (``"kg"``), shown in errors.
    """

    name: str
    low: float
    high: float
    unit: str = ""

    def __post_init__(self):
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise ParameterError(f"PriorRange name = {self.name!r} must be a keyword name")
        if not float(self.low) < float(self.high):
            raise ParameterError(
                f"PriorRange {self.name}: low = {self.low!r} must be below high = {self.high!r}"
            )


@dataclass(frozen=True)
class DesignPrior:
    """What a designer may know about the plant beyond its nominal design model.

    The design models a multi-model design uses are every combination of one published
    model (``models``; none: the default model) with one point of the grid over the
    ``ranges`` (the Cartesian product of one grid per range; none: no keyword).

    Attributes
    ----------
    ranges : tuple of PriorRange
        Design-model keywords known only as a range (the inverted-L: the payload,
        ``tip_mass`` 0.002-0.020 kg).
    models : tuple of str
        Published alternative design models, selected by ``design_model(**{model_keyword:
        name})`` (the beam: ``"method1"``, ``"method2"``, ``"subspace"``).
    model_keyword : str
        The ``design_model`` keyword that selects a published model (default ``"model"``).
    criterion : str
        The default selection rule over the prior's models, one of :data:`CRITERIA`
        (``"mean"``: the best average cost ratio; ``"worst"``: the best worst case).
    n_candidates, n_grid : int
        Default grid points per range for the candidate designs and for the evaluation
        models (unused without ranges).
    """

    ranges: tuple[PriorRange, ...] = ()
    models: tuple[str, ...] = ()
    model_keyword: str = "model"
    criterion: str = "mean"
    n_candidates: int = 19
    n_grid: int = 10

    def __post_init__(self):
        object.__setattr__(self, "ranges", tuple(self.ranges))
        object.__setattr__(self, "models", tuple(self.models))
        if not all(isinstance(r, PriorRange) for r in self.ranges):
            raise ParameterError(
                f"DesignPrior ranges must be PriorRange objects, got {self.ranges!r}"
            )
        if not self.ranges and not self.models:
            raise ParameterError(
                "a DesignPrior needs ranges or models (an env without "
                "uncertainty publishes none: design_prior() is None)"
            )
        if self.models:
            _names("DesignPrior models", self.models)
        check_choice("criterion", self.criterion, CRITERIA)
        check_int("n_candidates", self.n_candidates, 1, 100)
        check_int("n_grid", self.n_grid, 1, 100)

    @property
    def range_options(self) -> dict[str, tuple[float, float]]:
        """``{"<name>_range": (low, high)}``: the options a design over this prior takes."""
        return {f"{r.name}_range": (float(r.low), float(r.high)) for r in self.ranges}
