"""Sweep plans: which agents to train on which tasks, and the hyper-parameter search first.

A plan (YAML, e.g. the bundled ``vibrogym/configs/sweeps/reference.yaml``) is read by
:func:`load_plan` and run by :func:`vibrogym.tasks.sweep.run_sweep`
(``vibrogym train --sweep PLAN``). The hyper-parameter *defaults* stay in the agent configs
(``vibrogym/configs/agents/*.yml``, the rl-baselines3-zoo convention); a plan only names a
config and declares, per family, the Optuna search space around it:

.. code-block:: yaml

    version: 1
    output: training/reference-v2          # relative to the working directory (--output wins)
    defaults:                          # merged under every run (search: key by key)
      seeds: [1, 2, 3, 4, 5]
      search: {seed: 0}
    families:
      ppo_linear:
        algo: ppo
        config: ppo_linear.yml         # a bundled config, or a path relative to this file
        search:                        # optional: without it the config is trained as is
          trials: 16                   # Optuna trials per (task, family)
          startup_trials: 5            # random trials before TPE (default 5)
          parallel: 1                  # trials of one study in flight at once (default 1)
          space:
            learning_rate: {type: float, low: 1.0e-4, high: 3.0e-3, log: true, schedule: linear}
            n_epochs: {type: int, low: 5, high: 20}
            batch_size: {type: categorical, choices: [64, 128, 256]}
            policy_kwargs.net_arch: {type: categorical,
                                     choices: {small: [32, 32], medium: [64, 64]}}
    runs:
      - {task: inverted_l_payload, family: ppo_linear, budget: 1.0e+5, eval_freq: 16384,
         search: {budget: 5.0e+4}, overrides: {n_envs: 8}}

A run entry trains every seed at ``budget`` env steps (``eval_freq``: env steps between
validations, default budget/5), after the family's search: ``search.trials`` trials of the
space, each trained once at ``search.budget`` (default: ``budget``) with the fixed seed
``search.seed`` (which must not be one of the reported seeds), scored by the task's
validation score. ``overrides`` change config keys for this run (never a searched key, nor
``n_timesteps``: that is ``budget``). Parameter names are the config's keys: an algorithm
argument, ``n_envs``, or ``policy_kwargs.<key>``. ``type: float`` / ``int`` take ``low``,
``high``, ``log`` (and ``step`` for ints); ``schedule: linear`` writes a float as rl-zoo3's
``lin_<x>``; ``type: categorical`` takes a list of scalars or a mapping label -> value (for
lists such as ``net_arch``; Optuna sees the labels). Every bound and choice is checked
against the config validator (:func:`vibrogym.agents.hyperparams.from_dict`) on load, on the
env of each task that uses the family, and errors name the dotted field
(``families.ppo.search.space.n_steps.low``).

Nothing here reads a task's test split.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from vibrogym.agents.hyperparams import (
    ALGO_KWARGS,
    APG_POLICY_KWARGS,
    CONFIG_DIR,
    POLICY_KWARGS,
    check_algo,
    from_dict,
    load_config,
)
from vibrogym.errors import ParameterError, did_you_mean
from vibrogym.safe_yaml import YAMLInputError, load_yaml
from vibrogym.schema import (
    SchemaError,
    as_mapping,
    as_number,
    as_seeds,
    as_text,
    bundled_file,
    check_keys,
    fail,
)
from vibrogym.tasks.spec import TASKS_DIR, TaskError, available_tasks

__all__ = [
    "PLAN_VERSION",
    "SWEEPS_DIR",
    "Entry",
    "Family",
    "Param",
    "PlanError",
    "Search",
    "SweepPlan",
    "available_plans",
    "load_plan",
    "plan_from_dict",
]

#: The plan format this module reads (``version:`` in the file).
PLAN_VERSION = 1
#: The bundled plans (package data).
SWEEPS_DIR = Path(__file__).resolve().parents[1] / "configs" / "sweeps"
PARAM_TYPES = ("float", "int", "categorical")
SCHEDULES = ("linear",)
#: A family name (it names the directories ``<family>.s<seed>`` and ``search/<family>``).
_FAMILY = re.compile(r"^[A-Za-z][A-Za-z0-9_-]*$")
#: Most trials one study may declare, and most seeds one run entry.
MAX_TRIALS, MAX_SEEDS = 10_000, 1000


class PlanError(ParameterError):
    """A sweep plan is malformed; the message starts with the field's dotted path."""


@dataclass(frozen=True)
class Param:
    """One dimension of a search space (an Optuna distribution and how its value lands in
    the config).

    ``name`` is the config key (``learning_rate``, ``policy_kwargs.log_std_init``);
    ``kind`` one of :data:`PARAM_TYPES`. For a categorical parameter ``choices`` are what
    Optuna samples (scalars, or the labels of ``values``: label -> config value).
    """

    name: str
    kind: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: int | None = None
    schedule: str | None = None
    choices: tuple = ()
    values: dict | None = field(default=None, hash=False)

    def distribution(self):
        """The ``optuna.distributions`` object of this parameter (imports optuna)."""
        from optuna import distributions as D

        if self.kind in ("float", "int"):
            if self.low is None or self.high is None:
                raise PlanError(
                    f"parameter {self.name}: a {self.kind} parameter without low and high"
                )
            if self.kind == "float":
                return D.FloatDistribution(self.low, self.high, log=self.log)
            return D.IntDistribution(
                int(self.low), int(self.high), log=self.log, step=self.step or 1
            )
        return D.CategoricalDistribution(list(self.choices))

    def value(self, sampled):
        """The config value of a sampled value (a label mapped, a schedule written)."""
        if self.values is not None:
            return self.values[sampled]
        if self.kind == "int":
            return int(sampled)
        if self.kind == "float":
            return f"lin_{float(sampled):.6g}" if self.schedule == "linear" else float(sampled)
        return sampled

    def candidates(self) -> list:
        """Sampled values that together exercise every bound and choice (for checks)."""
        return [self.low, self.high] if self.kind != "categorical" else list(self.choices)

    def as_dict(self) -> dict:
        """The declaration as plain data (stored with the study, compared on resume)."""
        d: dict[str, object] = {"name": self.name, "type": self.kind}
        if self.kind == "categorical":
            d["choices"] = dict(self.values) if self.values is not None else list(self.choices)
        else:
            d.update(low=self.low, high=self.high, log=self.log)
            if self.step is not None:
                d["step"] = self.step
            if self.schedule is not None:
                d["schedule"] = self.schedule
        return d


@dataclass(frozen=True)
class Search:
    """A family's declared search: ``trials`` Optuna trials of ``space`` per task (TPE,
    ``startup_trials`` random ones first, ``parallel`` in flight per study)."""

    trials: int
    space: tuple[Param, ...]
    startup_trials: int = 5
    parallel: int = 1


@dataclass(frozen=True)
class Family:
    """An agent family of the plan: the algorithm, its config file and its search."""

    name: str
    algo: str
    config: Path
    search: Search | None = None


@dataclass(frozen=True)
class Entry:
    """One (task, family) of the plan, resolved: the task (``task_ref``: a bundled name or a
    file path; ``task_name`` its name, used in output paths), the config ``block`` (the
    agent config's block for the task's env with ``overrides`` applied, before any searched
    value), the final runs (``seeds`` at ``budget`` env steps) and the search run settings."""

    task_ref: str
    task_name: str
    env_id: str
    family: str
    algo: str
    config: Path
    block: dict = field(hash=False)
    budget: int
    eval_freq: int | None
    seeds: tuple[int, ...]
    overrides: dict = field(hash=False)
    search_budget: int
    search_eval_freq: int | None
    search_seed: int

    @property
    def key(self) -> str:
        """``<task>/<family>``: the entry's name in progress lines and study names."""
        return f"{self.task_name}/{self.family}"


@dataclass(frozen=True)
class SweepPlan:
    """A validated plan (see the module docstring)."""

    name: str
    output: Path
    families: dict = field(hash=False)
    runs: tuple[Entry, ...]
    source: str | None = None

    def search_of(self, entry: Entry) -> Search | None:
        """The search of ``entry``'s family (None: trained with its config as is)."""
        return self.families[entry.family].search

    def select(self, names) -> SweepPlan:
        """The plan restricted to the entries whose task, family or ``task/family`` is in
        ``names`` (``--only``); an unknown name is a :class:`PlanError`."""
        names = list(names or [])
        if not names:
            return self
        known = (
            {e.task_name for e in self.runs}
            | {e.family for e in self.runs}
            | {e.key for e in self.runs}
        )
        for n in names:
            if n not in known:
                hint = did_you_mean(n, sorted(known))
                raise PlanError(
                    f"--only {n!r} names no task, family or task/family of the "
                    f"plan{hint}; it has {sorted(known)}"
                )
        keep = tuple(e for e in self.runs if {e.task_name, e.family, e.key} & set(names))
        return dataclasses.replace(self, runs=keep)


# --------------------------------------------------------------------------- parsing
def _int(path, value, low, high, unit="") -> int:
    x = as_number(path, value, low, high, unit)
    if x != int(x):
        fail(path, value, "a whole number")
    return int(x)


def _bool(path, value) -> bool:
    if not isinstance(value, bool):
        fail(path, value, "true or false")
    return value


def _scalar(value) -> bool:
    return value is None or isinstance(value, (bool, int, float, str))


def _param(path, name, value, algo) -> Param:
    m = as_mapping(path, value)
    kind = m.get("type")
    if kind not in PARAM_TYPES:
        fail(f"{path}.type", kind, f"one of {list(PARAM_TYPES)}")
    top, _, sub = name.partition(".")
    allowed = sorted(ALGO_KWARGS[algo] | {"n_envs"})
    if sub:
        kwargs = APG_POLICY_KWARGS if algo == "apg" else POLICY_KWARGS
        if top != "policy_kwargs" or sub not in kwargs or "." in sub:
            fail(
                path,
                name,
                f"a searchable key of {algo}: one of {allowed} or "
                f"policy_kwargs.<one of {sorted(kwargs)}>",
            )
    elif name not in allowed:
        hint = did_you_mean(name, allowed)
        raise PlanError(
            f"{path}: {name!r} is not a searchable key of {algo}{hint}; "
            f"allowed are {allowed} and policy_kwargs.<key>"
        )
    if kind == "categorical":
        check_keys(path, m, ("type", "choices"), required=("choices",))
        choices = m["choices"]
        if isinstance(choices, dict):
            if not choices or not all(isinstance(k, str) and k for k in choices):
                fail(
                    f"{path}.choices",
                    choices,
                    "a non-empty mapping label -> value (labels non-empty strings)",
                )
            return Param(name, kind, choices=tuple(choices), values=dict(choices))
        if not isinstance(choices, list) or not choices or not all(map(_scalar, choices)):
            fail(
                f"{path}.choices",
                choices,
                "a non-empty list of numbers, strings or booleans (or a mapping label -> value)",
            )
        if len({repr(c) for c in choices}) != len(choices):
            fail(f"{path}.choices", choices, "a list of distinct values")
        return Param(name, kind, choices=tuple(choices))
    check_keys(
        path, m, ("type", "low", "high", "log", "step", "schedule"), required=("low", "high")
    )
    log = _bool(f"{path}.log", m.get("log", False))
    if kind == "int":
        if "schedule" in m:
            raise PlanError(f"{path}.schedule: only a float parameter may be a schedule")
        ilow = _int(f"{path}.low", m["low"], 1 if log else -(2**62), 2**62)
        ihigh = _int(f"{path}.high", m["high"], ilow, 2**62, f"(at least low = {ilow})")
        step = None
        if "step" in m:
            if log:
                raise PlanError(f"{path}.step: a log-scaled int parameter has no step")
            step = _int(f"{path}.step", m["step"], 1, max(ihigh - ilow, 1))
        return Param(name, kind, low=ilow, high=ihigh, log=log, step=step)
    if "step" in m:
        raise PlanError(f"{path}.step: only an int parameter has a step")
    low = as_number(
        f"{path}.low",
        m["low"],
        math.ulp(0.0) if log else -1e300,
        1e300,
        "(log scale: above 0)" if log else "",
    )
    high = as_number(
        f"{path}.high", m["high"], math.nextafter(low, math.inf), 1e300, f"(above low = {low:g})"
    )
    schedule = m.get("schedule")
    if schedule is not None and schedule not in SCHEDULES:
        fail(f"{path}.schedule", schedule, f"one of {list(SCHEDULES)}")
    return Param(name, kind, low=low, high=high, log=log, schedule=schedule)


def _search(path, value, algo) -> Search:
    m = as_mapping(path, value)
    check_keys(
        path, m, ("trials", "startup_trials", "parallel", "space"), required=("trials", "space")
    )
    trials = _int(f"{path}.trials", m["trials"], 1, MAX_TRIALS, "trials")
    startup = _int(f"{path}.startup_trials", m.get("startup_trials", 5), 0, MAX_TRIALS)
    parallel = _int(f"{path}.parallel", m.get("parallel", 1), 1, 1024)
    space = as_mapping(f"{path}.space", m["space"])
    if not space:
        fail(f"{path}.space", m["space"], "a non-empty mapping parameter -> distribution")
    params = tuple(_param(f"{path}.space.{k}", k, v, algo) for k, v in space.items())
    return Search(trials, params, startup, parallel)


def _file(path, value, base: Path, bundled: Path, what: str) -> Path:
    """A bare file name -> ``bundled / name``; a path -> relative to the plan's folder."""
    text = as_text(path, value)
    p = Path(text)
    full = bundled / text if len(p.parts) == 1 else (p if p.is_absolute() else base / p)
    if not full.is_file():
        fail(path, value, f"an existing {what} (looked for {str(full)!r})")
    return full


def _family(path, name, value, base: Path) -> Family:
    m = as_mapping(path, value)
    check_keys(path, m, ("algo", "config", "search"), required=("algo",))
    try:
        algo = check_algo(m["algo"])
    except ParameterError as exc:
        raise PlanError(f"{path}.algo: {exc}") from None
    config = _file(
        f"{path}.config", m.get("config", f"{algo}.yml"), base, CONFIG_DIR, "agent config file"
    )
    search = _search(f"{path}.search", m["search"], algo) if "search" in m else None
    return Family(name, algo, config, search)


def set_value(block: dict, name: str, value) -> dict:
    """A copy of a config ``block`` with ``name`` (``key`` or ``policy_kwargs.key``) set."""
    out = dict(block)
    top, _, sub = name.partition(".")
    if sub:
        out[top] = {**(out.get(top) or {}), sub: value}
    else:
        out[top] = value
    return out


def _checked(path, algo, env_id, block, source) -> dict:
    """``block`` if the config validator accepts it, else a :class:`PlanError` at ``path``."""
    try:
        from_dict(algo, env_id, block, source)
    except ParameterError as exc:
        raise PlanError(f"{path}: {exc}") from None
    return block


def _task(path, value, base: Path):
    """``(reference, task)``: a bundled name, or a ``.yaml`` path relative to the plan."""
    from vibrogym.tasks.spec import load_task

    text = as_text(path, value)
    ref = text
    if Path(text).suffix in (".yaml", ".yml"):
        p = Path(text)
        ref = str(p if p.is_absolute() else (base / p).resolve())
    elif text not in available_tasks(TASKS_DIR):
        hint = did_you_mean(text, available_tasks())
        raise PlanError(
            f"{path}: task {text!r} is not one of {available_tasks()}{hint}; "
            f"or give a path to a .yaml file"
        )
    try:
        return ref, load_task(ref)
    except TaskError as exc:
        raise PlanError(f"{path}: {exc}") from None


_RUN_KEYS = ("task", "family", "config", "budget", "eval_freq", "seeds", "overrides", "search")
_RUN_SEARCH_KEYS = ("budget", "eval_freq", "seed")


def _entry(path, value, defaults, families, base: Path, root: str) -> Entry:
    m = as_mapping(path, value)
    check_keys(path, m, _RUN_KEYS, required=("task", "family"))
    m = {**defaults, **m, "search": {**defaults.get("search", {}), **(m.get("search") or {})}}
    fam = families.get(m["family"])
    if fam is None:
        fail(f"{path}.family", m["family"], f"a family of the plan (one of {sorted(families)})")
    ref, task = _task(f"{path}.task", m["task"], base)
    config = (
        _file(f"{path}.config", m["config"], base, CONFIG_DIR, "agent config file")
        if "config" in m
        else fam.config
    )
    try:
        cfg = load_config(fam.algo, task.env_id, config)
    except ParameterError as exc:
        raise PlanError(f"{path}.config: {exc}") from None
    if "budget" not in m:
        raise PlanError(f"{path}: missing required key 'budget' (env steps per final run)")
    budget = _int(f"{path}.budget", m["budget"], 1, 1e10, "env steps")
    eval_freq = (
        _int(f"{path}.eval_freq", m["eval_freq"], 0, 1e10, "env steps")
        if m.get("eval_freq") is not None
        else None
    )
    if "seeds" not in m:
        raise PlanError(f"{path}: missing required key 'seeds' (here or under defaults)")
    seeds = as_seeds(f"{path}.seeds", m["seeds"])
    if len(seeds) > MAX_SEEDS:
        fail(f"{path}.seeds", m["seeds"], f"at most {MAX_SEEDS} seeds")
    overrides = as_mapping(f"{path}.overrides", m.get("overrides"))
    if "n_timesteps" in overrides:
        raise PlanError(f"{path}.overrides.n_timesteps: the budget is the run's 'budget' key")
    sm = as_mapping(f"{path}.search", m["search"])
    check_keys(f"{path}.search", sm, _RUN_SEARCH_KEYS)
    search_budget = (
        _int(
            f"{path}.search.budget",
            sm["budget"],
            1,
            budget,
            f"env steps (at most budget = {budget})",
        )
        if "budget" in sm
        else budget
    )
    search_eval = (
        _int(f"{path}.search.eval_freq", sm["eval_freq"], 0, 1e10, "env steps")
        if sm.get("eval_freq") is not None
        else eval_freq
    )
    search_seed = _int(f"{path}.search.seed", sm.get("seed", 0), 0, 2**32 - 1)
    block = {**cfg.to_dict(), **overrides}
    _checked(f"{path}.overrides", fam.algo, task.env_id, block, str(config))
    if fam.search is not None:
        if search_seed in seeds:
            raise PlanError(
                f"{path}.search.seed: {search_seed} is also one of the seeds "
                f"{list(seeds)}; the tuning seed must not be a reported seed"
            )
        for p in fam.search.space:
            where = f"{root}.families.{fam.name}.search.space.{p.name}"
            if p.name in overrides or p.name.partition(".")[0] in overrides:
                raise PlanError(
                    f"{path}.overrides.{p.name.partition('.')[0]}: also searched "
                    f"({where}); drop one"
                )
            for c in p.candidates():
                _checked(
                    f"{where} (value {c!r}, on {task.name})",
                    fam.algo,
                    task.env_id,
                    set_value(block, p.name, p.value(c)),
                    str(config),
                )
    return Entry(
        task_ref=ref,
        task_name=task.name,
        env_id=task.env_id,
        family=fam.name,
        algo=fam.algo,
        config=config,
        block=block,
        budget=budget,
        eval_freq=eval_freq,
        seeds=seeds,
        overrides=overrides,
        search_budget=search_budget,
        search_eval_freq=search_eval,
        search_seed=search_seed,
    )


def plan_from_dict(
    data, name: str, *, base: Path | str = ".", source: str | None = None
) -> SweepPlan:
    """Validate a parsed plan (see the module docstring); ``base``: the folder relative
    paths are read from (the plan file's).

    Raises
    ------
    PlanError
        Naming the dotted field, the value and what is allowed.
    """
    base = Path(base)
    try:
        m = as_mapping(name, data)
        check_keys(
            name,
            m,
            ("version", "output", "defaults", "families", "runs", "description"),
            required=("version", "families", "runs"),
        )
        if m["version"] != PLAN_VERSION:
            fail(f"{name}.version", m["version"], f"{PLAN_VERSION} (this vibrogym's plan format)")
        output = Path(as_text(f"{name}.output", m.get("output", f"runs/sweep-{name}")))
        defaults = as_mapping(f"{name}.defaults", m.get("defaults"))
        check_keys(f"{name}.defaults", defaults, ("seeds", "budget", "eval_freq", "search"))
        fams = as_mapping(f"{name}.families", m["families"])
        if not fams:
            fail(f"{name}.families", m["families"], "a non-empty mapping name -> family")
        families = {}
        for k, v in fams.items():
            as_text(
                f"{name}.families",
                k,
                _FAMILY,
                "a family name (a letter, then letters, digits, _ or -: it names directories)",
            )
            families[k] = _family(f"{name}.families.{k}", k, v, base)
        runs = m["runs"]
        if not isinstance(runs, list) or not runs:
            fail(f"{name}.runs", runs, "a non-empty list of run entries")
        entries: list[Entry] = []
        seen: dict[str, int] = {}  # entry key -> its index in runs
        for i, r in enumerate(runs):
            e = _entry(f"{name}.runs[{i}]", r, defaults, families, base, name)
            if e.key in seen:
                raise PlanError(
                    f"{name}.runs[{i}]: {e.key} is already runs[{seen[e.key]}] "
                    f"(one entry per task and family)"
                )
            seen[e.key] = i
            entries.append(e)
    except SchemaError as exc:
        raise PlanError(str(exc)) from None
    return SweepPlan(
        name=name, output=output, families=families, runs=tuple(entries), source=source
    )


def available_plans(directory: Path | str = SWEEPS_DIR) -> list[str]:
    """Names of the bundled plans (file names without ``.yaml``)."""
    return sorted(p.stem for p in Path(directory).glob("*.yaml"))


def load_plan(name_or_path) -> SweepPlan:
    """Load and validate a plan by bundled name (``"reference"``) or file path.

    Raises
    ------
    PlanError
        An unknown name (listing the bundled plans) or a malformed file.
    """
    path = bundled_file(name_or_path, SWEEPS_DIR, available_plans(), "sweep plan", PlanError)
    try:
        data = load_yaml(path)
    except YAMLInputError as exc:
        raise PlanError(f"sweep plan {str(path)!r}: {exc}") from None
    return plan_from_dict(data, path.stem, base=path.parent, source=str(path))
