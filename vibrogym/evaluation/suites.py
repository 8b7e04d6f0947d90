"""Benchmark suites: typed, validated scenario configs and their expansion into jobs.

A suite is a YAML file (``vibrogym/configs/suites/<name>.yaml``) that names envs, scenarios,
controllers, seeds and episode lengths. :func:`load_suite` reads and validates it into a
:class:`Suite`; :func:`expand` turns it into the list of :class:`Job` s a runner plays, each
with a stable :attr:`Job.key` under which the results store (:mod:`.store`) files it.

File format
-----------
.. code-block:: yaml

    name: quick                      # optional; defaults to the file name
    description: one line
    defaults:                        # optional; any entry key below except env/scenarios
      seeds: [0, 1]
      episode_length_s: 2.0
      controllers: [open_loop, lqg]
    jobs:                            # one entry per env (an env may appear several times)
      - env: vibrogym/InvertedL-v1
        env_kwargs: {sensor_noise_v: 0.02}   # gymnasium.make keyword arguments
        scenarios:                   # name -> scenario
          impulse:
            options: {name: impulse}         # passed as env.reset(options=...)
            episode_length_s: 5.12           # optional, overrides the entry's
        controllers:                 # baseline names, agent directories, or mappings
          - lqg
          - {baseline: lqg, label: lqg_r0.1, options: {control_weight: 0.1}}
          - {agent: agents/ppo-invl, label: ppo}
          - agents/sac-invl          # a string with "/" is an agent directory
          - "*"                      # every baseline that applies to the env
        seeds: [0, 1, 2]
        episode_length_s: 5.12

Only the structure is validated here: scenario ``options`` and ``env_kwargs`` are plain
dicts that the envs validate on ``reset``/``make``; ``options`` of a baseline go to
``vibrogym.baselines.make(name, env, **options)``. Relative agent paths are relative to the
working directory of the runner, or else to the installed package (the bundled
``reference_agents/...``, :func:`vibrogym.agents.directory.resolve_agent_path`). Errors name
the field, the value and what is allowed, e.g. ``suites.quick.jobs[2].seeds: 'abc' is not a list of integers``.

Identity
--------
A job's :attr:`Job.key` hashes its whole configuration: env id and keyword arguments,
scenario name and options, episode length, seed, suite name and the controller (baseline
name and options, or agent path *and* :func:`~vibrogym.agents.directory.agent_digest`, a
SHA-256 of the agent directory's files, so a retrained agent in the same directory is a new
job). :func:`expand`
also stamps every job with :attr:`Job.suite_version`, a hash of the sorted keys of all the
suite's jobs: the results store records which jobs belong to the latest definition of a
suite, so jobs of an edited suite are recognised as stale (:mod:`.store`).

Safety: suites are read by :func:`vibrogym.safe_yaml.load_yaml` (size, alias, node and
depth caps; never code); a bundled suite name is a plain name, never a path.

YAML 1.1 (PyYAML) reads ``1e6`` as a string; the loader resolves it as a float, and
number fields also accept such strings, so ``1e-3`` means 0.001 everywhere.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from vibrogym.agents.directory import agent_digest, resolve_agent_path
from vibrogym.envs import catalog
from vibrogym.errors import ParameterError, did_you_mean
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
    canonical_json,
    check_keys,
    fail,
)

__all__ = [
    "ALL_BASELINES",
    "KNOWN_ENV_IDS",
    "SUITES_DIR",
    "ControllerSpec",
    "Job",
    "Scenario",
    "Suite",
    "SuiteEntry",
    "SuiteError",
    "available_suites",
    "expand",
    "job_key",
    "load_suite",
    "parse_controller",
    "parse_scenario",
    "suite_from_dict",
]

#: Env ids a suite may name unless the caller passes its own list (the registry's ids,
#: :func:`vibrogym.envs.catalog.env_ids`).
KNOWN_ENV_IDS = catalog.env_ids()
#: Directory of the bundled suites (``vibrogym/configs/suites``, shipped as package data).
SUITES_DIR = Path(__file__).resolve().parents[1] / "configs" / "suites"
#: Controller entry meaning "every baseline that applies to the env" (see :func:`expand`).
ALL_BASELINES = "*"
#: Version of the job-key recipe; bump it (and say so) if :meth:`Job.config` changes.
#: 2: an agent controller's config carries the ``digest`` of its files.
KEY_SCHEMA = 2


class SuiteError(SchemaError):
    """A suite file is malformed; the message starts with the field's dotted path."""


# --------------------------------------------------------------------------- typed config
@dataclass(frozen=True)
class ControllerSpec:
    """One controller of a suite entry: a baseline (by name) or a saved agent (by path).

    ``label`` is its leaderboard name, unique within an entry (default: the baseline name,
    or the agent directory's name). ``digest`` (agents only) is the
    :func:`~vibrogym.agents.directory.agent_digest` of the directory's files, filled in by
    :func:`expand`; it is part of the job key. ``plugin`` (a plugin's controller only) is its
    :func:`~vibrogym.baselines.registry.provenance`, ``{"name", "version"}``, filled in by
    :func:`expand` and part of the job key too (a new plugin version gives new jobs; a
    built-in baseline's key has no such entry, unchanged).
    """

    label: str
    baseline: str | None = None
    agent: str | None = None
    options: dict = field(default_factory=dict, hash=False)
    digest: str | None = None
    plugin: dict | None = field(default=None, hash=False)

    @property
    def kind(self) -> str:
        """``"baseline"`` or ``"agent"``."""
        return "baseline" if self.baseline is not None else "agent"

    @property
    def baseline_name(self) -> str:
        """:attr:`baseline`, for a baseline's spec (:class:`SuiteError` for an agent's)."""
        if self.baseline is None:
            raise SuiteError(f"controller {self.label!r} is an agent, not a baseline")
        return self.baseline

    @property
    def agent_path(self) -> str:
        """:attr:`agent` (the directory as given), for an agent's spec (:class:`SuiteError`
        for a spec that names no agent)."""
        if self.agent is None:
            raise SuiteError(f"controller {self.label!r} names no agent directory")
        return self.agent

    def config(self) -> dict:
        out = {
            "label": self.label,
            "baseline": self.baseline,
            "agent": self.agent,
            "options": self.options,
        }
        if self.kind == "agent":
            out["digest"] = self.digest
        if self.plugin is not None:
            out["plugin"] = self.plugin
        return out

    def with_provenance(self) -> ControllerSpec:
        """This spec with what identifies its code: an agent's ``digest``
        (:meth:`with_digest`), a plugin controller's ``plugin``
        (:func:`~vibrogym.baselines.registry.provenance`); a built-in baseline unchanged."""
        if self.kind == "agent":
            return self.with_digest()
        from vibrogym.baselines.registry import provenance

        found = provenance(self.baseline_name)
        return self if found is None else dataclasses.replace(self, plugin=found)

    def with_digest(self) -> ControllerSpec:
        """This spec with ``digest`` set from the agent directory's files (agents only)."""
        if self.kind != "agent":
            return self
        return dataclasses.replace(self, digest=agent_digest(resolve_agent_path(self.agent_path)))


@dataclass(frozen=True)
class Scenario:
    """A named scenario: ``options`` go to ``env.reset(options=...)`` unchanged."""

    name: str
    options: dict = field(default_factory=dict, hash=False)
    episode_length_s: float | None = None
    description: str = ""


@dataclass(frozen=True)
class SuiteEntry:
    """One env of a suite with its scenarios, controllers, seeds and episode length."""

    env_id: str
    scenarios: tuple[Scenario, ...]
    controllers: tuple[ControllerSpec, ...]
    seeds: tuple[int, ...]
    episode_length_s: float | None = None
    env_kwargs: dict = field(default_factory=dict, hash=False)


@dataclass(frozen=True)
class Suite:
    """A validated suite (see the module docstring for the file format)."""

    name: str
    entries: tuple[SuiteEntry, ...]
    description: str = ""
    source: str | None = None


@dataclass(frozen=True, eq=False)
class Job:
    """One (suite, env, scenario, controller, seed) episode to run.

    The runner makes the env with ``gymnasium.make(env_id, **env_kwargs)`` plus
    ``episode_length_s`` when it is not None, designs/loads the controller from
    ``controller_spec``, and plays one episode from ``env.reset(seed=seed,
    options=scenario_options)``.

    :attr:`key` is the first 32 hex digits of the SHA-256 of :meth:`config` serialised as
    canonical JSON (sorted keys, no spaces, ASCII): equal configs give equal keys on any
    machine and Python version, and any change (a scenario option, a controller option,
    the suite name, an agent's files) gives a new key, so stale results are never reused.
    Jobs compare and hash by key.

    ``suite_version`` (set by :func:`expand`; not part of the key) names the definition of
    the suite the job was planned from, so the store can tell current jobs from stale ones.
    """

    suite: str
    env_id: str
    scenario: str
    controller: str
    seed: int
    scenario_options: dict = field(default_factory=dict)
    # None (the default) stands for the baseline named ``controller``, set by __post_init__:
    # always a ControllerSpec after construction, which a dataclass field cannot declare
    controller_spec: ControllerSpec = None  # type: ignore[assignment]  # (see above)
    episode_length_s: float | None = None
    env_kwargs: dict = field(default_factory=dict)
    suite_version: str | None = None
    key: str = field(init=False)

    def __post_init__(self):
        if self.controller_spec is None:
            object.__setattr__(
                self,
                "controller_spec",
                ControllerSpec(label=self.controller, baseline=self.controller),
            )
        object.__setattr__(self, "key", job_key(self.config()))

    def config(self) -> dict:
        """The job's full configuration as JSON-compatible data (what the key hashes)."""
        return {
            "schema": KEY_SCHEMA,
            "suite": self.suite,
            "env_id": self.env_id,
            "env_kwargs": self.env_kwargs,
            "scenario": {"name": self.scenario, "options": self.scenario_options},
            "controller": self.controller_spec.config(),
            "seed": self.seed,
            "episode_length_s": self.episode_length_s,
        }

    @classmethod
    def from_config(cls, config: Mapping, suite_version: str | None = None) -> Job:
        """The job whose :meth:`config` is ``config`` (a stored row's, read back to re-run
        it); :class:`SuiteError` when it is not one (a field missing or of the wrong kind).
        The env id is checked against the registry by the runner before anything is made."""
        try:
            if config.get("schema") != KEY_SCHEMA:
                raise KeyError("schema")
            scenario, ctrl = config["scenario"], dict(config["controller"])
            job = cls(
                suite=str(config["suite"]),
                env_id=str(config["env_id"]),
                scenario=str(scenario["name"]),
                controller=str(ctrl["label"]),
                seed=int(config["seed"]),
                scenario_options=dict(scenario["options"]),
                controller_spec=ControllerSpec(**ctrl),
                episode_length_s=config["episode_length_s"],
                env_kwargs=dict(config["env_kwargs"]),
                suite_version=suite_version,
            )
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise SuiteError(
                f"a stored job config is not a vibrogym job of key schema "
                f"{KEY_SCHEMA} ({type(exc).__name__}: {exc})"
            ) from None
        if job.config() != dict(config):
            raise SuiteError("a stored job config does not read back as the same job")
        return job

    def __eq__(self, other):
        return isinstance(other, Job) and other.key == self.key

    def __repr__(self):
        return (
            f"Job({self.suite}: {self.env_id} / {self.scenario} / {self.controller} / "
            f"seed {self.seed}, key={self.key})"
        )

    def __hash__(self):
        return hash(self.key)


def job_key(config: Mapping | list) -> str:
    """Stable key of a job configuration: SHA-256 of its canonical JSON, 32 hex digits
    (also of a list: a suite's version is the key of its jobs' sorted keys)."""
    try:
        text = canonical_json(config)
    except (TypeError, ValueError) as exc:
        raise SuiteError(f"job config is not JSON-serialisable ({exc}): {config!r}") from None
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:32]


# --------------------------------------------------------------------------- validation
def parse_controller(path: str, value, known) -> ControllerSpec:
    """One controller entry (a baseline name, an agent path -- a string with ``/`` or
    starting with ``.`` / ``~`` --, ``"*"``, or a mapping with exactly one of ``baseline``
    and ``agent``, and ``label`` / ``options``) as a :class:`ControllerSpec`.

    ``known``: the baseline names allowed (None: any well-formed name). Errors name
    ``path`` (:class:`SuiteError`, or :class:`~vibrogym.schema.SchemaError` from a field
    validator).
    """
    if value == ALL_BASELINES:
        return ControllerSpec(label=ALL_BASELINES, baseline=ALL_BASELINES)
    if isinstance(value, str):
        if "/" in value or value.startswith((".", "~")):
            value = {"agent": value}
        else:
            value = {"baseline": value}
    m = as_mapping(path, value, "a baseline name, an agent path or a mapping")
    check_keys(path, m, ("baseline", "agent", "label", "options"))
    if ("baseline" in m) == ("agent" in m):
        raise SuiteError(f"{path}: {value!r} must have exactly one of 'baseline' or 'agent'")
    options = as_json_data(f"{path}.options", as_mapping(f"{path}.options", m.get("options")))
    if "baseline" in m:
        name = as_text(
            f"{path}.baseline", m["baseline"], LABEL, "a baseline name (letters, digits, _ . + -)"
        )
        if known is not None and name not in known:
            hint = did_you_mean(name, sorted(known), n=3)
            raise SuiteError(f"{path}.baseline: {name!r} is not one of {sorted(known)}{hint}")
        default_label, agent = name, None
    else:
        if options:
            raise SuiteError(f"{path}.options: an agent takes no options, got {options!r}")
        agent = as_text(f"{path}.agent", m["agent"], allowed="an agent directory path")
        default_label, name = Path(agent.rstrip("/")).name or agent, None
    label = as_text(
        f"{path}.label",
        m.get("label", default_label),
        LABEL,
        "a label (letters, digits, _ . + -, starting with a letter)",
    )
    return ControllerSpec(label=label, baseline=name, agent=agent, options=options)


def parse_scenario(path: str, name: str, value) -> Scenario:
    """Scenario ``name`` (a label) of a ``scenarios`` mapping, its value a mapping with
    ``options`` (plain data for ``env.reset(options=...)``), optionally
    ``episode_length_s`` (s, in [1e-6, 1e5]) and ``description``, as a :class:`Scenario`."""
    as_text(path, name, LABEL, "a scenario name (letters, digits, _ . + -)")
    m = as_mapping(path, value, "a mapping with 'options' (and optionally 'episode_length_s')")
    check_keys(path, m, ("options", "episode_length_s", "description"))
    options = as_json_data(f"{path}.options", as_mapping(f"{path}.options", m.get("options")))
    length = m.get("episode_length_s")
    if length is not None:
        length = as_number(f"{path}.episode_length_s", length, 1e-6, 1e5, "s")
    desc = m.get("description", "")
    if not isinstance(desc, str):
        fail(f"{path}.description", desc, "a string")
    return Scenario(name=name, options=options, episode_length_s=length, description=desc)


_ENTRY_KEYS = ("env", "env_kwargs", "scenarios", "controllers", "seeds", "episode_length_s")


def _entry(path, value, defaults: dict, env_ids, known) -> SuiteEntry:
    m = as_mapping(path, value, "a mapping (one env's jobs)")
    check_keys(path, m, _ENTRY_KEYS, required=("env", "scenarios"))
    m = {**defaults, **m}
    env_id = as_text(f"{path}.env", m["env"], ENV_ID, "an env id like 'vibrogym/InvertedL-v1'")
    if env_ids is not None and env_id not in env_ids:
        hint = did_you_mean(env_id, env_ids)
        raise SuiteError(f"{path}.env: {env_id!r} is not one of {sorted(env_ids)}{hint}")
    try:  # any id (env_ids None) must still be registered and never 'module:Name'
        catalog.check_env_id(env_id, field=f"{path}.env")
    except ParameterError as exc:
        raise SuiteError(str(exc)) from None
    scen = as_mapping(f"{path}.scenarios", m["scenarios"], "a mapping of scenario name -> scenario")
    if not scen:
        fail(f"{path}.scenarios", m["scenarios"], "a non-empty mapping")
    scenarios = tuple(parse_scenario(f"{path}.scenarios.{k}", k, v) for k, v in scen.items())
    ctrls = m.get("controllers")
    if not isinstance(ctrls, list) or not ctrls:
        fail(f"{path}.controllers", ctrls, "a non-empty list of controllers")
    controllers = tuple(
        parse_controller(f"{path}.controllers[{i}]", c, known) for i, c in enumerate(ctrls)
    )
    labels = [c.label for c in controllers]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise SuiteError(
            f"{path}.controllers: labels {dup} appear more than once; give each a distinct 'label'"
        )
    if "seeds" not in m:
        raise SuiteError(f"{path}: missing required key 'seeds' (here or in 'defaults')")
    seeds = as_seeds(f"{path}.seeds", m["seeds"])
    length = m.get("episode_length_s")
    if length is not None:
        length = as_number(f"{path}.episode_length_s", length, 1e-6, 1e5, "s")
    kwargs = as_json_data(
        f"{path}.env_kwargs", as_mapping(f"{path}.env_kwargs", m.get("env_kwargs"))
    )
    return SuiteEntry(
        env_id=env_id,
        scenarios=scenarios,
        controllers=controllers,
        seeds=seeds,
        episode_length_s=length,
        env_kwargs=kwargs,
    )


def suite_from_dict(
    data,
    name: str,
    *,
    env_ids: Iterable[str] | None = KNOWN_ENV_IDS,
    controllers: Iterable[str] | None = None,
    source: str | None = None,
) -> Suite:
    """Validate parsed suite data into a :class:`Suite`.

    Parameters
    ----------
    data : mapping
        The parsed YAML (see the module docstring).
    name : str
        The suite name used when ``data`` has none (the file name).
    env_ids : iterable of str or None
        Env ids allowed (default :data:`KNOWN_ENV_IDS`); None accepts any well-formed id.
    controllers : iterable of str or None
        Baseline names allowed (e.g. ``vibrogym.baselines.available()``); None skips the check.
    source : str, optional
        Where the data came from (for messages and :attr:`Suite.source`).

    Raises
    ------
    SuiteError
        With a message ``suites.<name>.<field path>: <value> is not <what is allowed>``.
    """
    try:
        return _suite(data, name, env_ids, controllers, source)
    except SuiteError:
        raise
    except SchemaError as exc:  # a field validator's (vibrogym.schema)
        raise SuiteError(str(exc)) from None


def _suite(data, name, env_ids, controllers, source) -> Suite:
    root = f"suites.{name}"
    if not isinstance(data, Mapping) or "jobs" not in data:
        # the type only: a file that is not a suite (passed by mistake) is never quoted
        got = "a mapping" if isinstance(data, Mapping) else f"a {type(data).__name__}"
        raise SuiteError(
            f"{root}: missing required key 'jobs' (a suite is a mapping with 'jobs'; got {got})"
        )
    m = as_mapping(root, data, "a mapping with 'jobs'")
    check_keys(root, m, ("name", "description", "defaults", "jobs"), required=("jobs",))
    if "name" in m:
        name = as_text(f"{root}.name", m["name"], LABEL, "a suite name (letters, digits, _ . + -)")
        root = f"suites.{name}"
    desc = m.get("description", "")
    if not isinstance(desc, str):
        fail(f"{root}.description", desc, "a string")
    defaults = as_mapping(f"{root}.defaults", m.get("defaults"))
    check_keys(
        f"{root}.defaults", defaults, ("env_kwargs", "controllers", "seeds", "episode_length_s")
    )
    jobs = m["jobs"]
    if not isinstance(jobs, list) or not jobs:
        fail(f"{root}.jobs", jobs, "a non-empty list of env entries")
    known = None if controllers is None else set(controllers)
    ids = None if env_ids is None else tuple(env_ids)
    entries = tuple(
        _entry(f"{root}.jobs[{i}]", e, defaults, ids, known) for i, e in enumerate(jobs)
    )
    return Suite(name=name, entries=entries, description=desc, source=source)


def available_suites(directory: Path | str = SUITES_DIR) -> list[str]:
    """Names of the suites in ``directory`` (default: the bundled ``vibrogym/configs/suites``)."""
    return sorted(p.stem for p in Path(directory).glob("*.yaml"))


def load_suite(
    name_or_path,
    *,
    env_ids: Iterable[str] | None = KNOWN_ENV_IDS,
    controllers: Iterable[str] | None = None,
) -> Suite:
    """Load and validate a suite by bundled name (``"quick"``) or by file path.

    See :func:`suite_from_dict` for ``env_ids`` and ``controllers``. A bundled name is a
    plain name (letters, digits, ``_ . + -``, no ``/``): it never climbs out of
    :data:`SUITES_DIR`. A path must name a ``.yaml``/``.yml``/``.json`` file. An unknown
    name raises :class:`SuiteError` listing the bundled suites with the closest match;
    errors never quote a file's content (see :func:`load_yaml`).

    Parameters
    ----------
    name_or_path : str or path-like
        A bundled suite's name, or the path of a suite file.
    env_ids : iterable of str or None
        Env ids allowed (default :data:`KNOWN_ENV_IDS`); None accepts any well-formed id.
    controllers : iterable of str or None
        Baseline names allowed; None (default) skips the check.

    Returns
    -------
    Suite

    Raises
    ------
    SuiteError
        An unknown name, a path that is not a suite file, or a malformed suite.
    """
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        name = str(name_or_path)
        names = available_suites()
        if not LABEL.match(name) or name not in names:
            hint = did_you_mean(name, names)
            raise SuiteError(
                f"suite {name!r} is not one of {names}{hint}; or pass a path to a .yaml file"
            )
        path = SUITES_DIR / f"{name}.yaml"
    if path.suffix.lower() not in (".yaml", ".yml", ".json"):
        raise SuiteError(f"suite file {str(path)!r} is not a .yaml, .yml or .json file")
    if not path.is_file():
        raise SuiteError(f"suite file {str(path)!r} does not exist or is not a file")
    try:
        data = load_yaml(path)
    except YAMLInputError as exc:
        raise SuiteError(f"suites.{path.stem} ({path}): {exc}") from None
    return suite_from_dict(
        data, path.stem, env_ids=env_ids, controllers=controllers, source=str(path)
    )


def _resolve_all(suite: Suite, index: int, entry: SuiteEntry, available):
    """The entry's controllers with ``"*"`` replaced by the env's baselines (sorted),
    skipping labels listed explicitly."""
    if not any(c.label == ALL_BASELINES for c in entry.controllers):
        return entry.controllers
    if available is None:
        raise SuiteError(
            f"suites.{suite.name}.jobs[{index}].controllers: '*' needs the "
            f"baseline registry: call expand(suite, available=...)"
        )
    explicit = {c.label for c in entry.controllers}
    out = []
    for c in entry.controllers:
        if c.label != ALL_BASELINES:
            out.append(c)
            continue
        for name in sorted(available(entry.env_id)):
            if name not in explicit:
                explicit.add(name)
                out.append(ControllerSpec(label=name, baseline=name))
    return tuple(out)


def expand(suite: Suite, available=None) -> list[Job]:
    """All jobs of a suite: per entry the product scenarios x controllers x seeds.

    Parameters
    ----------
    suite : Suite
    available : callable, optional
        ``available(env_id) -> iterable of baseline names`` that apply to the env (e.g.
        wrapping ``vibrogym.baselines.available``); required when an entry lists ``"*"``,
        which becomes those baselines (sorted, minus labels the entry lists itself). When
        given, an agent may not carry a baseline's name as its label.

    Returns
    -------
    list of Job
        Order: entries as written, then scenario, controller, seed (the seed varies
        fastest). A scenario's ``episode_length_s`` overrides its entry's. Agent specs
        carry their :func:`~vibrogym.agents.directory.agent_digest`, plugin controllers
        their provenance (:meth:`ControllerSpec.with_provenance`); every job carries the
        suite's version, the hash of the sorted keys of all its jobs
        (:attr:`Job.suite_version`).

    Raises
    ------
    SuiteError
        If two entries produce the same job (the same key), an agent's label is a
        baseline's name, or ``"*"`` without ``available``.
    """
    jobs: list[Job] = []
    seen: dict[str, int] = {}  # job key -> the index of its entry
    for i, e in enumerate(suite.entries):
        controllers = [c.with_provenance() for c in _resolve_all(suite, i, e, available)]
        if available is not None:
            names = set(available(e.env_id))
            for c in controllers:
                if c.kind == "agent" and c.label in names:
                    raise SuiteError(
                        f"suites.{suite.name}.jobs[{i}].controllers: the agent {c.agent!r} has "
                        f"the label {c.label!r}, which is the name of a baseline; give it "
                        f"another 'label' (its rows would be mistaken for the baseline's)"
                    )
        for sc, ctrl, seed in itertools.product(e.scenarios, controllers, e.seeds):
            job = Job(
                suite=suite.name,
                env_id=e.env_id,
                scenario=sc.name,
                controller=ctrl.label,
                seed=seed,
                scenario_options=sc.options,
                controller_spec=ctrl,
                episode_length_s=sc.episode_length_s or e.episode_length_s,
                env_kwargs=e.env_kwargs,
            )
            if job.key in seen:
                raise SuiteError(
                    f"suites.{suite.name}.jobs[{i}]: job {e.env_id} / {sc.name} / "
                    f"{ctrl.label} / seed {seed} repeats jobs[{seen[job.key]}]"
                )
            seen[job.key] = i
            jobs.append(job)
    version = job_key(sorted(seen))
    return [dataclasses.replace(j, suite_version=version) for j in jobs]
