"""A linear plant as data: :class:`LinearPlantSpec`, read by one generic core.

A linear env is a frozen :class:`LinearPlantSpec` (gymnax's ``EnvParams`` idea: the plant
as data, apart from the per-copy state) run by :class:`~vibrogym.envs.spec_core.LinearSpecCore`
on top of :class:`~vibrogym.envs.stacked.StackedLinearCore` (the stacked product per step)
and the :class:`~vibrogym.envs.adapters.CoreEnv` / ``CoreVectorEnv`` adapters. The spec
declares:

* **models by parameter**: ``model(config, values)``, the continuous-time simulation model
  (:class:`~vibrogym.plants.linear.LinearModel`: control inputs the actuators in physical
  units, *one* disturbance column, the excitation force in N; outputs ``[measured (p),
  further outputs]``) at the plant parameters ``values`` (:class:`PlantParameter`, whose
  nominal values are the config fields of the same names); the core discretizes it exactly
  (ZOH) at the control period and keeps the models it meets in its bank
  (:class:`ModelEntry`);
* **the noise** (:class:`NoiseSpec`): the per-reset sensor-noise option and the design
  noise levels;
* **the reward** (``reward(config)`` -> :class:`RewardWeights`): the outputs the cost
  weighs and its diagonal weights ``Q``, ``R``;
* **events and scenarios**: the named scenarios, the excitation limits, the parameters a
  scenario sets and, with ``changes``, the scenario key of mid-episode parameter changes
  (the state carried over by ``carry_state``);
* **evaluation hints** (:class:`Scoring`): the scored ``info`` keys, names and units;
* **the design interface**: ``design_model`` (and ``performance_model``,
  ``design_parameters``), the design-weight factor and the :class:`~vibrogym.envs.contracts.DesignPrior`.

Hooks a plant may leave at their defaults: ``initial_state`` (default: the relaxed static
state under the excitation force, scaled so that output ``deflection_output`` has the
requested ``initial_deflection``), ``carry_state`` (default: the state is carried over
unchanged at a parameter change, right for physical coordinates), ``model_data`` (extra
plant data per model, for the hooks), ``mode_freqs_hz``, ``render`` (default: bars of the
outputs and commands). A new linear plant is a spec, its config class and three short
classes (``docs/contributing.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Callable, Generic, Mapping, TypeVar

import numpy as np

from vibrogym.envs.config import EnvConfig
from vibrogym.envs.contracts import DesignPrior
from vibrogym.errors import ParameterError, ShapeError
from vibrogym.plants.linear import DiscreteModel, LinearModel

__all__ = [
    "LinearPlantSpec",
    "ModelEntry",
    "NoiseSpec",
    "PlantParameter",
    "RewardWeights",
    "Scoring",
    "Signal",
]

#: Config fields the generic core reads (the shared names of :mod:`vibrogym.envs.config`).
SHARED_FIELDS = (
    "scenario",
    "control_rate_hz",
    "episode_length_s",
    "sensor_noise_std",
    "obs_window",
    "obs_actions",
    "observation",
    "expose_state",
    "dtype",
)

#: The env's config class (what the spec's ``model`` and ``reward`` receive).
ConfigT = TypeVar("ConfigT", bound=EnvConfig)


@dataclass(frozen=True)
class PlantParameter:
    """A physical parameter of the plant that a scenario may set for an episode.

    Attributes
    ----------
    name : str
        Its name everywhere: the config field of its nominal value, the scenario key, the
        ``info`` key of its true value, the keyword of ``oracle_model``/``oracle_params``
        and of ``model(config, values)``.
    low, high : float
        The allowed range, in ``unit``.
    unit : str
        Its unit (``"kg"``, ``"m"``).
    changeable : bool
        Whether the spec's ``changes`` scenario key may change it mid-episode.
    """

    name: str
    low: float
    high: float
    unit: str
    changeable: bool = False


@dataclass(frozen=True)
class Signal:
    """An ``info`` entry of the step: the noise-free outputs (``source="y"``) or the applied
    physical inputs (``source="u"``) at ``index`` (an int: one column, reported as a scalar
    per copy; a slice: several)."""

    key: str
    source: str
    index: int | slice

    def __post_init__(self):
        if self.source not in ("y", "u"):
            raise ParameterError(f"Signal {self.key!r}: source = {self.source!r} is not 'y' or 'u'")


@dataclass(frozen=True, eq=False)
class RewardWeights:
    """The reward's cost ``z'Qz + u'Ru`` (``reward = -dt (z'Qz + u'Ru)``).

    Attributes
    ----------
    rows : tuple of int
        The simulation outputs ``z`` the cost weighs (the performance outputs; the measured
        ones are the first ``measured``).
    Q : (len(rows), len(rows)) diagonal array, per squared output unit.
    R : (m, m) diagonal array, per squared actuator unit (V^2).
    """

    rows: tuple[int, ...]
    Q: np.ndarray
    R: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "rows", tuple(int(r) for r in self.rows))
        for name in ("Q", "R"):
            M = np.asarray(getattr(self, name), dtype=float)
            if M.ndim != 2 or M.shape[0] != M.shape[1] or np.any(M != np.diag(np.diag(M))):
                raise ShapeError(
                    f"reward weight {name} must be a square diagonal matrix, got shape {M.shape}"
                )
            object.__setattr__(self, name, M)
        if self.Q.shape[0] != len(self.rows):
            raise ShapeError(
                f"Q is {self.Q.shape}, expected one row per weighed output {self.rows}"
            )


@dataclass(frozen=True)
class NoiseSpec:
    """Sensor noise and design noise of a linear plant.

    Attributes
    ----------
    scenario_key : str
        The per-reset scenario option of the sensor noise standard deviation (the plant's
        old keyword, e.g. ``"sensor_noise_v"``; the env keyword is ``sensor_noise_std``).
    high : float
        Its largest allowed value, in ``unit`` (the measured outputs' unit).
    unit : str
    design_disturbance_std : tuple of float
        The design's disturbance level (N, per disturbance input of the design model).
    design_sensor_std : tuple of float
        The design's sensor noise level (per measured output, ``unit``; may be fictitious,
        as the env documents).
    """

    scenario_key: str
    high: float
    unit: str
    design_disturbance_std: tuple[float, ...]
    design_sensor_std: tuple[float, ...]


@dataclass(frozen=True)
class Scoring:
    """The static part of the env's :class:`~vibrogym.envs.contracts.EvaluationHints`.

    ``keys``: the scored ``info`` keys (:class:`Signal` keys of noise-free outputs);
    ``names``/``units``: one per scored column; ``command_names``: one per actuator;
    ``settling_floor``: see :class:`~vibrogym.envs.contracts.EvaluationHints`. The command
    key is the spec's ``command_key``; the limits are its actuator limits.
    """

    keys: tuple[str, ...]
    names: tuple[str, ...]
    units: tuple[str, ...]
    command_names: tuple[str, ...]
    settling_floor: float = 0.0


@dataclass(frozen=True, eq=False)
class ModelEntry:
    """One model of a core's bank: the plant at one set of parameter values.

    Attributes
    ----------
    values : tuple of float
        The parameter values (in the spec's ``parameters`` order).
    continuous : LinearModel
        The spec's continuous-time simulation model at them.
    AdT, BdT, EdT, CT, DT, FT : array
        Its ZOH discretization at the control period, transposed for row-state products
        (C-contiguous, read-only): ``x' = x Ad' + u Bd' + f Ed'``, ``y = x' C' + u D' + f F'``.
    stacked : array
        The stacked matrix of :func:`~vibrogym.envs.functional.stacked_matrix`.
    data : object
        The spec's ``model_data(config, values)`` (e.g. the inverted-L's modal analysis), or
        None.
    """

    values: tuple[float, ...]
    continuous: LinearModel
    AdT: np.ndarray
    BdT: np.ndarray
    EdT: np.ndarray
    CT: np.ndarray
    DT: np.ndarray
    FT: np.ndarray
    stacked: np.ndarray
    data: Any = None

    def discrete(self, dt: float, rows=slice(None)) -> DiscreteModel:
        """The discrete model (new arrays) with the outputs ``rows``."""
        return DiscreteModel(
            self.AdT.T.copy(),
            self.BdT.T.copy(),
            self.EdT.T.copy(),
            self.CT.T[rows].copy(),
            self.DT.T[rows].copy(),
            self.FT.T[rows].copy(),
            float(dt),
        )


@dataclass(frozen=True, eq=False)
class LinearPlantSpec(Generic[ConfigT]):
    """A linear plant and its task, declared (see the module docstring).

    Attributes
    ----------
    env : str
        The env's name in messages (``"InvertedL-v1"``).
    config_class : type of EnvConfig
        The env's keyword arguments; it must have the shared fields :data:`SHARED_FIELDS`
        and one field per :class:`PlantParameter` (its nominal value).
    model : callable
        ``model(config, values) -> LinearModel``: the continuous simulation model at the
        parameter values ``values`` (a dict by parameter name); see the module docstring
        for its inputs and outputs. ``model_options`` lists the config fields it reads
        (the process-wide model cache is keyed by them).
    actuator_limit : tuple of float
        Physical units per unit of normalised action (the amplifier limits, V).
    measured : int
        The first ``measured`` outputs of the model are the sensors.
    sensor_scale : tuple of float
        Declared observation scale of each sensor (a power of two, its unit;
        :mod:`vibrogym.envs.observation`).
    noise : NoiseSpec
    reward : callable
        ``reward(config) -> RewardWeights``.
    info : tuple of Signal
        The step's signal ``info`` entries (after ``time``, the parameters and
        ``excitation_force``).
    command_key : str
        The ``info`` key (a ``"u"`` :class:`Signal`) of the applied commands.
    scoring : Scoring
    scenarios : mapping
        Named scenarios (``{"impulse": {"excitation": {...}}, ...}``; the module-level
        ``SCENARIOS`` of the env, which ``vibrogym list`` shows).
    max_amplitude : mapping
        Largest excitation per kind (:func:`~vibrogym.envs.scenario.parse_excitation`).
    design_model : callable
        ``design_model(config, **options) -> LinearModel``: the published design model
        (its keyword options are the env's ``design_options()``).
    parameters : tuple of PlantParameter
    changes : str or None
        The scenario key of mid-episode changes of the ``changeable`` parameters (a list of
        ``{"time": s, <name>: value, ...}``); None: no changes.
    model_options, model_data : see ``model`` and :class:`ModelEntry`.
    base_scenario : str
        The named scenario whose excitation applies when a scenario gives none.
    deflection_output : int
        The output whose static value an ``initial_deflection`` sets (default hook).
    initial_state : callable or None
        ``initial_state(config, entry, deflection) -> x0`` (see the module docstring).
    carry_state : callable or None
        ``carry_state(config, old_entry, new_entry, x) -> S``: map one copy's state ``x``
        (nx,) in place at a parameter change and return the (nx, nx) map applied.
    design_control_weight : float
        Factor on ``R`` in ``design_weights()`` (what the env documents; default 1).
    performance_model, design_parameters : callable or None
        ``performance_model(config, **options)`` (the reward's outputs on the design
        model's states; None: the measured outputs) and ``design_parameters(config)``.
    design_prior : DesignPrior or None
        What a multi-model design may grid (:mod:`vibrogym.baselines.robust`).
    mode_freqs_hz : callable or None
        ``mode_freqs_hz(config, entry)``: the natural frequencies (Hz) the scores report.
    render : callable or None
        ``render(core, i) -> (H, W, 3) uint8``.
    render_fps : int
    """

    env: str
    config_class: type[ConfigT]
    model: Callable[[ConfigT, dict], LinearModel]
    actuator_limit: tuple[float, ...]
    measured: int
    sensor_scale: tuple[float, ...]
    noise: NoiseSpec
    reward: Callable[[ConfigT], RewardWeights]
    info: tuple[Signal, ...]
    command_key: str
    scoring: Scoring
    scenarios: Mapping[str, dict]
    max_amplitude: Mapping[str, float]
    design_model: Callable[..., LinearModel]
    parameters: tuple[PlantParameter, ...] = ()
    changes: str | None = None
    model_options: tuple[str, ...] = ()
    model_data: Callable | None = None
    base_scenario: str = "impulse"
    deflection_output: int = 0
    initial_state: Callable | None = None
    carry_state: Callable | None = None
    design_control_weight: float = 1.0
    performance_model: Callable | None = None
    design_parameters: Callable | None = None
    design_prior: DesignPrior | None = None
    mode_freqs_hz: Callable | None = None
    render: Callable | None = None
    render_fps: int = 50

    def __post_init__(self):
        where = f"LinearPlantSpec {self.env!r}"
        names = {f.name for f in fields(self.config_class)}
        missing = [
            n
            for n in (*SHARED_FIELDS, *(p.name for p in self.parameters), *self.model_options)
            if n not in names
        ]
        if missing:
            raise ParameterError(
                f"{where}: {self.config_class.__name__} lacks the fields {missing}"
            )
        if not (self.measured >= 1 and all(v > 0 for v in self.actuator_limit)):
            raise ParameterError(
                f"{where}: measured = {self.measured!r} must be >= 1 and the "
                f"actuator limits {self.actuator_limit!r} positive"
            )
        sc = self.scoring
        if len(sc.names) != len(sc.units) or len(sc.command_names) != len(self.actuator_limit):
            raise ShapeError(
                f"{where}: scoring needs one unit per scored name and one command name per actuator"
            )
        if (
            len(self.sensor_scale) != self.measured
            or len(self.noise.design_sensor_std) != self.measured
        ):
            raise ShapeError(
                f"{where}: sensor_scale and noise.design_sensor_std need one entry "
                f"per measured output ({self.measured})"
            )
        keys = [s.key for s in self.info]
        if len(set(keys)) != len(keys):
            raise ParameterError(f"{where}: info keys {keys} repeat")
        command = [s for s in self.info if s.key == self.command_key and s.source == "u"]
        if not command:
            raise ParameterError(
                f"{where}: command_key = {self.command_key!r} is not a 'u' signal of info {keys}"
            )
        unknown = [k for k in self.scoring.keys if k not in keys]
        if unknown:
            raise ParameterError(f"{where}: scored keys {unknown} are not info keys {keys}")
        if (self.changes is None) == any(p.changeable for p in self.parameters):
            raise ParameterError(
                f"{where}: 'changes' names the scenario key of the changeable "
                f"parameters: give both or neither"
            )
        if self.base_scenario not in self.scenarios:
            raise ParameterError(
                f"{where}: base_scenario = {self.base_scenario!r} is not one "
                f"of {sorted(self.scenarios)}"
            )

    @property
    def changeable(self) -> tuple[PlantParameter, ...]:
        """The parameters the ``changes`` key may change."""
        return tuple(p for p in self.parameters if p.changeable)

    @property
    def scenario_keys(self) -> set[str]:
        """Keys a scenario dict may hold."""
        return {
            "name",
            "excitation",
            self.noise.scenario_key,
            *(p.name for p in self.parameters),
            *((self.changes,) if self.changes else ()),
        }
