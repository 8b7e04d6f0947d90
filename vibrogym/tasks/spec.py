"""Benchmark tasks: named, versioned YAML files validated into a frozen :class:`Task`.

A task fixes everything a benchmark result depends on (see ``docs/protocol.md``): the env
and its keyword arguments, the training distribution, validation and held-out test
scenarios, the primary score, the training budgets, and the *declared prior*: what a
designer of a classical controller may assume (the nominal design model and the parameter
ranges) -- never the simulator's matrices at the test values.

File format (``vibrogym/configs/tasks/<name>.yaml``, shipped as package data)
----------------------------------------------------------------------------------
.. code-block:: yaml

    name: inverted_l_payload          # must equal the file name
    version: 2                        # bump on any change that alters scores
    training_versions: [1, 2]         # versions with this same training + validation
    description: one line
    env: {id: vibrogym/InvertedL-v1, kwargs: {tip_mass: 0.002}}
    episode_length_s: 10.24           # training, validation and test episodes
    primary_score: cost_ratio         # see PRIMARY_SCORES
    reference: lqg                    # nominal classical design (tuned): P(improvement) is over it
    equal_prior: [lqg_robust, mpc_robust]   # classical designs from the declared prior only
    bounds: [bound_clairvoyant_lqg, bound_lqr]   # oracle rows, shown as bounds
    normalise_by: bound_clairvoyant_lqg          # the bound that scores 1 (open loop: 0)
    budgets: [1.0e5, 1.0e6]           # env steps a learner may use
    observation: {}                   # env kwargs a learner may add (the sensors classical rows read)
    prior:
      design_model: {tip_mass: 0.002} # env.design_model(**this)
      parameters: {tip_mass: [[0.002, 0.008], [0.012, 0.020]]}  # inside the training support
    training:
      parameters: {tip_mass: [[0.002, 0.008], [0.012, 0.020]]}  # union of intervals
      fixed: {}                        # scenario keys passed unchanged
      events:
        payload_changes: {count: [1, 3], time: [0.5, 9.5],
                          fields: {tip_mass: [[0.002, 0.008], [0.012, 0.020]]}}
        excitation: {count: [2, 5], time: [0.05, 9.5], fixed: {kind: impulse},
                     fields: {amplitude: [[-2.0e-3, -0.5e-3], [0.5e-3, 2.0e-3]]}}
    tuning:                            # classical knobs, selected on validation (tasks.tuning)
      lqg: {control_weight_scale: [0.03125, 0.25, 1.0], sensor_std: [0.3, 1.0]}
    validation: {seeds: [100, 101], samples: 6, sample_seed: 2024}
    test:
      seeds: [1000, 1001, 1002, 1003, 1004]
      scenarios:                       # as in a suite: name -> {options, description}
        jump_2_to_10g: {held_out: interpolation, options: {...}}
        jump_2_to_10g_3mNs: {held_out: extrapolation, options: {...}}
    controllers: ["*"]                # as in a suite; default: every applicable baseline

Rules checked on load (each error names the dotted field, the value and what is allowed):
test scenarios spell their options out (no ``name``), use only keys the training
distribution sets and lie outside the training distribution on at least one value
(:meth:`~vibrogym.tasks.distribution.TrainingDistribution.violations`); each declares
``held_out: interpolation`` (every held-out value in a gap inside the training range) or
``extrapolation`` (a value beyond the range's hull, or of a kind training never produces),
checked, and at least one is an extrapolation; every prior interval lies inside the
training support (protocol v2: a designer knows what a learner knows, so no held-out value
is in the prior); validation and test seeds are disjoint; event times lie within the
episode; a tuning grid has at most :data:`MAX_GRID_POINTS` points and never tunes a bound.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vibrogym.errors import ParameterError, did_you_mean
from vibrogym.evaluation import suites as S
from vibrogym.safe_yaml import YAMLInputError, load_yaml
from vibrogym.schema import (
    ENV_ID,
    LABEL,
    SchemaError,
    as_json_data,
    as_mapping,
    as_number,
    as_seeds,
    as_text,
    bundled_file,
    canonical_json,
    check_keys,
    fail,
)
from vibrogym.tasks.distribution import EventSpec, Support, TrainingDistribution

__all__ = [
    "PRIMARY_SCORES",
    "TASKS_DIR",
    "Prior",
    "Split",
    "Task",
    "TaskError",
    "available_tasks",
    "load_task",
    "task_from_dict",
]

#: Directory of the bundled tasks (shipped as package data).
TASKS_DIR = Path(__file__).resolve().parents[1] / "configs" / "tasks"
#: Primary scores a task may name -> (description, lower is better).
PRIMARY_SCORES = {
    "cost_ratio": ("LQ cost over the open loop's on the same scenario and seed", True),
    "lq_cost": ("LQ cost (negative episode return)", True),
}
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_TOP_KEYS = (
    "name",
    "version",
    "description",
    "env",
    "episode_length_s",
    "primary_score",
    "reference",
    "equal_prior",
    "bounds",
    "normalise_by",
    "budgets",
    "prior",
    "training",
    "validation",
    "test",
    "controllers",
    "observation",
    "training_versions",
    "tuning",
)
#: How a test scenario holds out (``held_out:``): a value in a gap *inside* the training
#: support's range, or *beyond* it (or of a kind training never produces).
HELD_OUT = ("interpolation", "extrapolation")
#: Most grid points one baseline's tuning grid may have (each costs a validation run set).
MAX_GRID_POINTS = 64
_REQUIRED = (
    "version",
    "env",
    "episode_length_s",
    "primary_score",
    "budgets",
    "prior",
    "training",
    "validation",
    "test",
)


#: The evaluation splits of a task (:meth:`Task.suite`).
SPLITS = ("test", "validation")


class TaskError(ParameterError):
    """A task file is malformed; the message starts with the field's dotted path."""


@dataclass(frozen=True)
class Prior:
    """What a classical designer may know (the task's declared prior).

    Attributes
    ----------
    design_model : dict
        Keyword arguments of the env's ``design_model`` (the nominal design model).
    parameters : dict
        Parameter name -> tuple of ``(low, high)`` intervals (a union, SI units): the values
        a designer may assume. Protocol v2: a subset of the training support (the same
        information a learner gets), so no held-out test value lies in it.
    """

    design_model: dict = field(default_factory=dict, hash=False)
    parameters: dict = field(default_factory=dict, hash=False)

    def as_dict(self) -> dict:
        """``{"design_model": {...}, "parameters": {name: [low, high] or [[low, high], ...]}}``
        (one interval as a pair, a union as a list of pairs), as the equal-prior baselines
        take it (their ``prior`` option)."""
        return {
            "design_model": dict(self.design_model),
            "parameters": {
                k: list(v[0]) if len(v) == 1 else [list(iv) for iv in v]
                for k, v in self.parameters.items()
            },
        }


@dataclass(frozen=True)
class Split:
    """Evaluation seeds and scenarios of a validation or test split.

    Attributes
    ----------
    seeds : tuple of int
        The evaluation seeds (``reset(seed=...)``).
    scenarios : tuple of :class:`~vibrogym.evaluation.suites.Scenario`
        The scenarios, each played with every seed.
    """

    seeds: tuple[int, ...]
    scenarios: tuple[S.Scenario, ...]


@dataclass(frozen=True)
class Task:
    """A validated task (see the module docstring for the file format and its rules).

    Attributes
    ----------
    name : str
        The task's name (its file name).
    version : int
        Bumped on any change that alters scores.
    description : str
        One line.
    env_id : str
        The registered env.
    env_kwargs : dict
        Its keyword arguments (``gymnasium.make(env_id, **env_kwargs)``).
    episode_length_s : float
        Length of training, validation and test episodes (s).
    primary_score : str
        One of :data:`PRIMARY_SCORES`.
    reference : str
        The nominal classical design that P(improvement) is measured against.
    equal_prior : str or None
        The (first) classical design from the declared prior only.
    bounds : tuple of str
        Oracle rows, shown as bounds.
    normalise_by : str or None
        The bound that scores 1 (the open loop scores 0).
    budgets : tuple of int
        Env steps a learner may use.
    prior : Prior
        What a classical designer may know.
    training : TrainingDistribution
        The per-episode scenario distribution of training.
    validation, test : Split
        The validation and held-out test splits.
    controllers : tuple of :class:`~vibrogym.evaluation.suites.ControllerSpec`
        The controllers its board plays (default: every applicable baseline).
    equal_prior_baselines : tuple of str
        Every equal-prior design of the task (``equal_prior:`` a name or a list; e.g. the
        equal-prior LQG and MPC): each gets the declared prior as its ``prior`` option.
    held_out : dict
        Test scenario name -> one of :data:`HELD_OUT` (checked against the training
        support on load).
    observation : dict
        Env keyword arguments a learner's env may set beyond :attr:`env_kwargs` (the
        sensors the classical rows read: the AMB's tachometer, the beam's own past
        commands); ``vibrogym train --task`` applies them.
    training_versions : tuple of int
        The versions of this task whose env, episode length, training distribution and
        validation split equal this one's: agents trained on any of them are this
        version's agents (the current version is always included).
    tuning : dict
        Baseline name -> ``{option: (values, ...)}``: the grid its options are selected
        from on the validation split (:mod:`vibrogym.tasks.tuning`).
    source : str or None
        The file it was read from.
    """

    name: str
    version: int
    description: str
    env_id: str
    env_kwargs: dict = field(hash=False)
    episode_length_s: float
    primary_score: str
    reference: str
    equal_prior: str | None
    bounds: tuple[str, ...]
    normalise_by: str | None
    budgets: tuple[int, ...]
    prior: Prior
    training: TrainingDistribution
    validation: Split
    test: Split
    controllers: tuple[S.ControllerSpec, ...]
    equal_prior_baselines: tuple[str, ...] = ()
    held_out: dict = field(default_factory=dict, hash=False)
    observation: dict = field(default_factory=dict, hash=False)
    training_versions: tuple[int, ...] = ()
    tuning: dict = field(default_factory=dict, hash=False)
    source: str | None = None

    @property
    def suite_name(self) -> str:
        """Name under which the test split's jobs are stored (``<name>-v<version>``)."""
        return f"{self.name}-v{self.version}"

    @property
    def lower_is_better(self) -> bool:
        return PRIMARY_SCORES[self.primary_score][1]

    def split(self, name: str) -> Split:
        """The split ``name`` (one of :data:`SPLITS`: ``"test"`` or ``"validation"``);
        :class:`TaskError` for another name."""
        if name not in SPLITS:
            raise TaskError(f"split = {name!r} is not one of {list(SPLITS)}")
        return self.test if name == "test" else self.validation

    def suite(self, split: str = "test", controllers=None) -> S.Suite:
        """The split as a one-entry :class:`~vibrogym.evaluation.suites.Suite`.

        ``controllers`` (specs) replace the task's own list; the suite is named
        :attr:`suite_name` (``-validation`` appended for the validation split).
        """
        sp = self.split(split)
        entry = S.SuiteEntry(
            env_id=self.env_id,
            scenarios=sp.scenarios,
            controllers=tuple(controllers or self.controllers),
            seeds=sp.seeds,
            episode_length_s=self.episode_length_s,
            env_kwargs=self.env_kwargs,
        )
        name = self.suite_name + ("" if split == "test" else "-validation")
        return S.Suite(
            name=name, entries=(entry,), description=self.description, source=self.source
        )

    @property
    def training_suite_names(self) -> tuple[str, ...]:
        """``<name>-v<k>`` for every :attr:`training_versions` entry: the task names an agent
        trained on this task's distribution may record (``agent.json["evaluation"]["task"]``)."""
        return tuple(f"{self.name}-v{k}" for k in self.training_versions)

    def tuning_grid(self, baseline: str) -> list[dict]:
        """The option sets of ``baseline``'s tuning grid, in declaration order (the last
        option varies fastest); ``[]`` when the task tunes nothing of it."""
        grid = self.tuning.get(baseline, {})
        return (
            [dict(zip(grid, values)) for values in itertools.product(*grid.values())]
            if grid
            else []
        )

    def sample_training_scenario(self, rng: np.random.Generator) -> dict:
        """One training episode's ``reset(options=...)`` (:meth:`TrainingDistribution.sample`)."""
        return self.training.sample(rng)

    def learner_env_kwargs(
        self, agent_env_kwargs: dict, where: str = "the agent config's env_kwargs"
    ) -> dict:
        """The env keyword arguments of an agent trained on this task: the agent's own
        (``agent_env_kwargs``, e.g. its ``obs_window``) under the task's
        (:func:`~vibrogym.tasks.training.training_env_kwargs`: the task's env kwargs, declared
        observation and episode length win), after
        :func:`~vibrogym.tasks.training.check_learner_kwargs`.

        A method of the task, so that the trainers (:func:`vibrogym.agents.train.train`,
        :func:`vibrogym.agents.apg.train`), which sit below ``tasks``, ask the task object
        they are given instead of importing this package.

        Parameters
        ----------
        agent_env_kwargs : dict
        where : str
            How an error names ``agent_env_kwargs``.

        Returns
        -------
        dict
            What the agent trains, validates and is saved with (its ``env_kwargs``).

        Raises
        ------
        ParameterError
            ``agent_env_kwargs`` contradicts the declared observation.
        """
        from vibrogym.tasks.training import check_learner_kwargs, training_env_kwargs

        check_learner_kwargs(self, agent_env_kwargs, where)
        return {**agent_env_kwargs, **training_env_kwargs(self)}

    @property
    def primary_score_description(self) -> str:
        """What :attr:`primary_score` measures (:data:`PRIMARY_SCORES`), for board headers."""
        return PRIMARY_SCORES[self.primary_score][0]

    def training_note(self, label: str, trained_on: str | None) -> str | None:
        """The one-line board note for an agent ``label`` whose training task
        (``agent.json["evaluation"]["task"]``, ``trained_on``) is not this one; None when it
        trained on one of :attr:`training_suite_names`."""
        if trained_on in self.training_suite_names:
            return None
        where = (
            "on no task (its env's default scenario)"
            if trained_on is None
            else f"on task {trained_on!r}"
        )
        return (
            f"{label}: trained {where}, not on this board's task {self.suite_name!r}: "
            f"scored here out of its training distribution"
        )


# --------------------------------------------------------------------------- parsing
def _support(path: str, value) -> Support:
    """``[lo, hi]`` or ``[[lo, hi], ...]`` -> :class:`Support` (sorted, lo <= hi)."""
    if isinstance(value, list) and len(value) == 2 and not isinstance(value[0], list):
        value = [value]
    if (
        not isinstance(value, list)
        or not value
        or not all(isinstance(iv, list) and len(iv) == 2 for iv in value)
    ):
        fail(path, value, "an interval [low, high] or a list of intervals")
    out = []
    for j, (a, b) in enumerate(value):
        a = as_number(f"{path}[{j}][0]", a, -1e12, 1e12, "")
        b = as_number(f"{path}[{j}][1]", b, -1e12, 1e12, "")
        if a > b:
            fail(f"{path}[{j}]", [a, b], "an interval with low <= high")
        out.append((a, b))
    return Support(tuple(sorted(out)))


def _int_range(path: str, value, low: int, high: int) -> tuple[int, int]:
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        and low <= value[0] <= value[1] <= high
    )
    if not ok:
        fail(path, value, f"[min, max] integers with {low} <= min <= max <= {high}")
    return int(value[0]), int(value[1])


def _event_spec(path: str, value, length: float) -> EventSpec:
    m = as_mapping(path, value, "a mapping with 'count', 'time', 'fields'")
    check_keys(path, m, ("count", "time", "fields", "fixed"), required=("count", "time"))
    count = _int_range(f"{path}.count", m["count"], 0, 1000)
    time = _support(f"{path}.time", m["time"])
    if len(time.intervals) != 1 or time.low < 0 or time.high > length:
        fail(f"{path}.time", m["time"], f"one interval within the episode [0, {length:g}] s")
    fields: dict[str, Support | tuple[int, Support]] = {}  # or (size, Support): a vector
    for name, spec in as_mapping(f"{path}.fields", m.get("fields")).items():
        where = f"{path}.fields.{name}"
        if isinstance(spec, dict):
            check_keys(where, spec, ("size", "support"), required=("size", "support"))
            size = _int_range(f"{where}.size", [spec["size"], spec["size"]], 1, 64)[0]
            fields[name] = (size, _support(f"{where}.support", spec["support"]))
        else:
            fields[name] = _support(where, spec)
    fixed = as_json_data(f"{path}.fixed", as_mapping(f"{path}.fixed", m.get("fixed")))
    both = (set(fields) & set(fixed)) | ({"time"} & (set(fields) | set(fixed)))
    if both:
        raise TaskError(f"{path}: keys {sorted(both)} are given twice (time, fields, fixed)")
    return EventSpec(count=count, time=time.intervals[0], fields=fields, fixed=fixed)


def _training(path: str, value, length: float) -> TrainingDistribution:
    m = as_mapping(path, value, "a mapping with 'parameters', 'fixed', 'events'")
    check_keys(path, m, ("parameters", "fixed", "events"))
    params = {
        k: _support(f"{path}.parameters.{k}", v)
        for k, v in as_mapping(f"{path}.parameters", m.get("parameters")).items()
    }
    fixed = as_json_data(f"{path}.fixed", as_mapping(f"{path}.fixed", m.get("fixed")))
    events = {
        k: _event_spec(f"{path}.events.{k}", v, length)
        for k, v in as_mapping(f"{path}.events", m.get("events")).items()
    }
    keys = [*params, *fixed, *events]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise TaskError(
            f"{path}: scenario keys {dup} appear in more than one of parameters / fixed / events"
        )
    if not keys:
        raise TaskError(f"{path}: the training distribution sets no scenario key")
    return TrainingDistribution(parameters=params, fixed=fixed, events=events)


def _prior(path: str, value) -> Prior:
    m = as_mapping(path, value, "a mapping with 'design_model' and 'parameters'")
    check_keys(path, m, ("design_model", "parameters"), required=("parameters",))
    design = as_json_data(
        f"{path}.design_model", as_mapping(f"{path}.design_model", m.get("design_model"))
    )
    params = {
        k: _support(f"{path}.parameters.{k}", v).intervals
        for k, v in as_mapping(f"{path}.parameters", m["parameters"]).items()
    }
    return Prior(design_model=design, parameters=params)


def _training_supports(training: TrainingDistribution) -> dict[str, list[Support]]:
    """Parameter / event-field name -> the training supports it is drawn from."""
    out: dict[str, list[Support]] = {}
    for k, sup in training.parameters.items():
        out.setdefault(k, []).append(sup)
    for spec in training.events.values():
        for k, f in spec.fields.items():
            out.setdefault(k, []).append(f if isinstance(f, Support) else f[1])
    return out


def _check_prior_in_training(path: str, prior: Prior, training: TrainingDistribution):
    """Every prior interval must lie inside one training interval of the same name: the
    designer knows what the learner knows, and never a held-out value."""
    supports = _training_supports(training)
    for k, intervals in prior.parameters.items():
        if k not in supports:
            raise TaskError(
                f"{path}.parameters: {k!r} is not varied by the training "
                f"distribution (parameters or event fields)"
            )
        allowed = [iv for sup in supports[k] for iv in sup.intervals]
        for j, (lo, hi) in enumerate(intervals):
            if not any(a <= lo and hi <= b for a, b in allowed):
                fail(
                    f"{path}.parameters.{k}[{j}]",
                    [lo, hi],
                    f"an interval inside the training support "
                    f"{' u '.join(dict.fromkeys(str(s) for s in supports[k]))} (protocol "
                    f"v2: a designer knows what a learner knows)",
                )


def _test_split(
    path: str, value, training: TrainingDistribution, length: float
) -> tuple[Split, dict]:
    m = as_mapping(path, value, "a mapping with 'seeds' and 'scenarios'")
    check_keys(path, m, ("seeds", "scenarios"), required=("seeds", "scenarios"))
    seeds = as_seeds(f"{path}.seeds", m["seeds"])
    scen = as_mapping(f"{path}.scenarios", m["scenarios"], "a mapping name -> scenario")
    if not scen:
        fail(f"{path}.scenarios", m["scenarios"], "a non-empty mapping")
    scenarios, held_out = [], {}
    for name, sv in scen.items():
        where = f"{path}.scenarios.{name}"
        sv = dict(as_mapping(where, sv, "a mapping with 'options' and 'held_out'"))
        kind = sv.pop("held_out", None)
        if kind not in HELD_OUT:
            fail(f"{where}.held_out", kind, f"one of {list(HELD_OUT)}")
        sc = S.parse_scenario(where, name, sv)
        if sc.episode_length_s is not None and sc.episode_length_s != length:
            fail(
                f"{where}.episode_length_s",
                sc.episode_length_s,
                f"the task's episode_length_s ({length:g} s): one length per task",
            )
        for key in sc.options:
            if key not in training.keys:
                hint = (
                    "spell the scenario out instead of naming it"
                    if key == "name"
                    else "add it to training.parameters, .fixed or .events"
                )
                raise TaskError(
                    f"{where}.options.{key}: the training distribution does not "
                    f"set {key!r}, so held-out cannot be checked; {hint}"
                )
        outside = [v for v in training.violations(sc.options) if v.on_value]
        if not outside:
            raise TaskError(
                f"{where}.options: {sc.options!r} lies inside the training "
                f"distribution; a test scenario needs a held-out value"
            )
        held_out[name] = _held_out_kind(where, kind, outside)
        for key, spec in training.events.items():
            evs = sc.options.get(key, [])
            for j, ev in enumerate(evs if isinstance(evs, list) else [evs]):
                t = ev.get("time") if isinstance(ev, dict) else None
                if t is not None and not 0 <= t <= length:
                    fail(
                        f"{where}.options.{key}[{j}].time",
                        t,
                        f"within the episode [0, {length:g}] s",
                    )
        scenarios.append(sc)
    if "extrapolation" not in held_out.values():
        raise TaskError(
            f"{path}.scenarios: no scenario has held_out: extrapolation; protocol "
            f"v2 asks for at least one beyond the training range"
        )
    return Split(seeds=seeds, scenarios=tuple(scenarios)), held_out


def _held_out_kind(where: str, kind: str, outside: list) -> str:
    """Check a test scenario's declared ``held_out`` kind against its held-out values."""
    beyond = [str(v) for v in outside if v.beyond]
    if kind == "extrapolation" and not beyond:
        raise TaskError(
            f"{where}.held_out: 'extrapolation', but every held-out value lies "
            f"inside the training range ({'; '.join(map(str, outside))}); declare "
            f"'interpolation'"
        )
    if kind == "interpolation" and beyond:
        raise TaskError(
            f"{where}.held_out: 'interpolation', but {'; '.join(beyond)} lies "
            f"beyond the training range; declare 'extrapolation'"
        )
    return kind


def _validation_split(path: str, value, training: TrainingDistribution) -> Split:
    """Validation scenarios: ``samples`` fixed draws from the training distribution
    (generator seeded with ``sample_seed``), so selection never looks at the test split."""
    m = as_mapping(path, value, "a mapping with 'seeds', 'samples', 'sample_seed'")
    check_keys(
        path, m, ("seeds", "samples", "sample_seed"), required=("seeds", "samples", "sample_seed")
    )
    seeds = as_seeds(f"{path}.seeds", m["seeds"])
    n = _int_range(f"{path}.samples", [m["samples"], m["samples"]], 1, 1000)[0]
    seed = as_seeds(f"{path}.sample_seed", [m["sample_seed"]])[0]
    rng = np.random.default_rng(seed)
    scenarios = tuple(
        S.Scenario(
            name=f"val{k:02d}",
            options=training.sample(rng),
            description="draw from the training distribution",
        )
        for k in range(n)
    )
    return Split(seeds=seeds, scenarios=scenarios)


def _name_list(path: str, value) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(v, str) and LABEL.match(v) for v in value):
        fail(path, value, "a list of baseline names")
    return tuple(value)


def task_from_dict(data, name: str, *, env_ids=S.KNOWN_ENV_IDS, source: str | None = None) -> Task:
    """Validate parsed task data into a :class:`Task` (see the module docstring).

    Parameters
    ----------
    data : dict
        The parsed file (YAML or JSON).
    name : str
        The task's name (``data["name"]`` must equal it).
    env_ids : iterable of str
        The env ids the task may name (default: every registered env).
    source : str, optional
        Where the data came from (kept in :attr:`Task.source`).

    Returns
    -------
    Task

    Raises
    ------
    TaskError
        ``tasks.<name>.<dotted field>: <value> is not <what is allowed>``.
    """
    try:
        return _task(data, name, env_ids, source)
    except TaskError:
        raise
    except SchemaError as exc:
        raise TaskError(str(exc)) from None


def _task(data, name, env_ids, source) -> Task:
    root = f"tasks.{name}"
    m = as_mapping(root, data, "a mapping (a task)")
    check_keys(root, m, _TOP_KEYS, required=_REQUIRED)
    if m.get("name", name) != name:
        fail(f"{root}.name", m["name"], f"the file name {name!r}")
    as_text(root, name, _NAME, "a task name (lower case letters, digits, _)")
    version = m["version"]
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        fail(f"{root}.version", version, "a positive integer")
    desc = m.get("description", "")
    if not isinstance(desc, str):
        fail(f"{root}.description", desc, "a string")
    env = as_mapping(f"{root}.env", m["env"], "a mapping with 'id' and 'kwargs'")
    check_keys(f"{root}.env", env, ("id", "kwargs"), required=("id",))
    env_id = as_text(f"{root}.env.id", env["id"], ENV_ID, "an env id like 'vibrogym/InvertedL-v1'")
    if env_ids is not None and env_id not in env_ids:
        hint = did_you_mean(env_id, env_ids)
        raise TaskError(f"{root}.env.id: {env_id!r} is not one of {sorted(env_ids)}{hint}")
    kwargs = as_json_data(f"{root}.env.kwargs", as_mapping(f"{root}.env.kwargs", env.get("kwargs")))
    if "episode_length_s" in kwargs:
        raise TaskError(
            f"{root}.env.kwargs.episode_length_s: give it as the task's top-level episode_length_s"
        )
    length = as_number(f"{root}.episode_length_s", m["episode_length_s"], 1e-3, 1e4, "s")
    score = m["primary_score"]
    if score not in PRIMARY_SCORES:
        fail(f"{root}.primary_score", score, f"one of {sorted(PRIMARY_SCORES)}")
    reference = as_text(f"{root}.reference", m.get("reference", "lqg"), LABEL, "a baseline name")
    equal_prior = m.get("equal_prior")
    equal_prior = (
        []
        if equal_prior is None
        else ([equal_prior] if isinstance(equal_prior, str) else equal_prior)
    )
    equal_prior = _name_list(f"{root}.equal_prior", equal_prior)
    bounds = _name_list(f"{root}.bounds", m.get("bounds"))
    normalise_by = m.get("normalise_by")
    if normalise_by is not None and normalise_by not in bounds:
        fail(f"{root}.normalise_by", normalise_by, f"one of the task's bounds {list(bounds)}")
    budgets = m["budgets"]
    if not isinstance(budgets, list) or not budgets:
        fail(f"{root}.budgets", budgets, "a non-empty list of env-step counts")
    budgets = tuple(
        int(as_number(f"{root}.budgets[{i}]", b, 1, 1e12, "steps")) for i, b in enumerate(budgets)
    )
    if list(budgets) != sorted(set(budgets)):
        fail(f"{root}.budgets", list(budgets), "increasing distinct step counts")
    prior = _prior(f"{root}.prior", m["prior"])
    training = _training(f"{root}.training", m["training"], length)
    _check_prior_in_training(f"{root}.prior", prior, training)
    test, held_out = _test_split(f"{root}.test", m["test"], training, length)
    validation = _validation_split(f"{root}.validation", m["validation"], training)
    common = sorted(set(test.seeds) & set(validation.seeds))
    if common:
        raise TaskError(
            f"{root}.validation.seeds: {common} are also test seeds; "
            f"validation and test seeds must be disjoint"
        )
    ctrls = m.get("controllers", [S.ALL_BASELINES])
    if not isinstance(ctrls, list) or not ctrls:
        fail(f"{root}.controllers", ctrls, "a non-empty list of controllers")
    controllers = tuple(
        S.parse_controller(f"{root}.controllers[{i}]", c, None) for i, c in enumerate(ctrls)
    )
    observation = as_json_data(
        f"{root}.observation", as_mapping(f"{root}.observation", m.get("observation"))
    )
    both = sorted(set(observation) & set(kwargs))
    if both:
        raise TaskError(
            f"{root}.observation: {both} are already env.kwargs (the observation "
            f"lists what a learner may add)"
        )
    tv = m.get("training_versions", [version])
    if not (
        isinstance(tv, list)
        and tv
        and all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= version for v in tv)
        and version in tv
    ):
        fail(
            f"{root}.training_versions",
            tv,
            f"a list of versions 1..{version} that includes the current version {version}",
        )
    tuning = _tuning(f"{root}.tuning", m.get("tuning"), bounds)
    return Task(
        name=name,
        version=version,
        description=desc,
        env_id=env_id,
        env_kwargs=kwargs,
        episode_length_s=length,
        primary_score=score,
        reference=reference,
        equal_prior=equal_prior[0] if equal_prior else None,
        bounds=bounds,
        normalise_by=normalise_by,
        budgets=budgets,
        prior=prior,
        training=training,
        validation=validation,
        test=test,
        controllers=controllers,
        equal_prior_baselines=equal_prior,
        held_out=held_out,
        observation=observation,
        training_versions=tuple(sorted(set(tv))),
        tuning=tuning,
        source=source,
    )


def _tuning(path: str, value, bounds) -> dict:
    """``tuning: {baseline: {option: [values, ...]}}`` -> the same with tuples; a bound is
    never tuned (it is not a competitor), and a grid has at most :data:`MAX_GRID_POINTS`."""
    out = {}
    for name, grid in as_mapping(path, value, "a mapping baseline -> {option: [values]}").items():
        where = f"{path}.{name}"
        as_text(where, name, LABEL, "a baseline name")
        if name in bounds:
            raise TaskError(f"{where}: {name!r} is a bound of the task; bounds are not tuned")
        grid = as_mapping(where, grid, "a mapping option -> list of values")
        if not grid:
            fail(where, grid, "a non-empty mapping option -> list of values")
        opts, size = {}, 1
        for opt, values in grid.items():
            if not isinstance(values, list) or not values:
                fail(f"{where}.{opt}", values, "a non-empty list of option values")
            values = as_json_data(f"{where}.{opt}", values)
            if len({canonical_json(v) for v in values}) != len(values):
                fail(f"{where}.{opt}", values, "distinct values")
            opts[opt] = tuple(values)
            size *= len(values)
        if size > MAX_GRID_POINTS:
            fail(
                where,
                {k: list(v) for k, v in opts.items()},
                f"a grid of at most {MAX_GRID_POINTS} points (it has {size})",
            )
        out[name] = opts
    return out


def available_tasks(directory: Path | str = TASKS_DIR) -> list[str]:
    """Names of the tasks in a directory.

    Parameters
    ----------
    directory : path-like
        Where to look (default: the bundled ``configs/tasks``).

    Returns
    -------
    list of str
        The file names without ``.yaml``, sorted.
    """
    return sorted(p.stem for p in Path(directory).glob("*.yaml"))


def load_task(name_or_path, *, env_ids=S.KNOWN_ENV_IDS) -> Task:
    """Load and validate a task by bundled name (``"inverted_l_payload"``) or file path.

    Parameters
    ----------
    name_or_path : str or path-like
        A bundled task's name, or the path of a task file.
    env_ids : iterable of str
        The env ids the task may name (default: every registered env).

    Returns
    -------
    Task

    Raises
    ------
    TaskError
        An unknown name (listing the bundled tasks, closest first) or a malformed file.
    """
    path = bundled_file(name_or_path, TASKS_DIR, available_tasks(), "task", TaskError)
    try:
        data = load_yaml(path)
    except YAMLInputError as exc:
        raise TaskError(f"tasks.{path.stem} ({path}): {exc}") from None
    return task_from_dict(data, path.stem, env_ids=env_ids, source=str(path))
