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
      - env: vibrogym/InvertedL-v0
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
``reference_agents/...``, :func:`vibrogym.evaluation.runner.resolve_agent_path`). Errors name the field, the value and what is allowed, e.g.
``suites.quick.jobs[2].seeds: 'abc' is not a list of integers``.

YAML 1.1 (PyYAML) reads ``1e6`` as a string; :func:`load_yaml` resolves it as a float, and
number fields also accept such strings, so ``1e-3`` means 0.001 everywhere.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from vibrogym.errors import ParameterError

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
    "canonical_json",
    "expand",
    "job_key",
    "load_suite",
    "load_yaml",
    "suite_from_dict",
]

#: Env ids a suite may name unless the caller passes its own list (the registry's ids).
KNOWN_ENV_IDS = ("vibrogym/InvertedL-v0", "vibrogym/ViscoelasticBeam-v0",
                 "vibrogym/AMBSpindle-v0")
#: Directory of the bundled suites (``vibrogym/configs/suites``, shipped as package data).
SUITES_DIR = Path(__file__).resolve().parents[1] / "configs" / "suites"
#: Controller entry meaning "every baseline that applies to the env" (see :func:`expand`).
ALL_BASELINES = "*"
#: Version of the job-key recipe; bump it (and say so) if :meth:`Job.config` changes.
KEY_SCHEMA = 1

_NUMBER = re.compile(r"^[-+]?(?:\d[\d_]*(?:\.[\d_]*)?|\.\d[\d_]*)(?:[eE][-+]?\d+)?$")
_LABEL = re.compile(r"^[A-Za-z][A-Za-z0-9_.+-]*$")
_ENV_ID = re.compile(r"^[A-Za-z0-9_.-]+/[A-Za-z0-9_.-]+-v\d+$")


class SuiteError(ParameterError):
    """A suite file is malformed; the message starts with the field's dotted path."""


# --------------------------------------------------------------------------- YAML
class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e6`` as a float and rejects duplicate mapping keys."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise SuiteError(f"duplicate key {key!r} at line {key_node.start_mark.line + 1}")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\d[\d_]*)[eE][-+]?\d+$"),  # 1e6, -2E-3: YAML 1.1 needs a dot
    list("-+0123456789"),
)


def load_yaml(path_or_text) -> Any:
    """Parse YAML safely (a :class:`~pathlib.Path` is read, a ``str`` is the text itself)."""
    text = Path(path_or_text).read_text() if isinstance(path_or_text, Path) else path_or_text
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (SafeLoader subclass)
    except yaml.YAMLError as exc:
        raise SuiteError(f"not valid YAML: {exc}") from None


# --------------------------------------------------------------------------- typed config
@dataclass(frozen=True)
class ControllerSpec:
    """One controller of a suite entry: a baseline (by name) or a saved agent (by path).

    ``label`` is its leaderboard name, unique within an entry (default: the baseline name,
    or the agent directory's name).
    """

    label: str
    baseline: str | None = None
    agent: str | None = None
    options: dict = field(default_factory=dict, hash=False)

    @property
    def kind(self) -> str:
        """``"baseline"`` or ``"agent"``."""
        return "baseline" if self.baseline is not None else "agent"

    def config(self) -> dict:
        return {"label": self.label, "baseline": self.baseline, "agent": self.agent,
                "options": self.options}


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
    the suite name) gives a new key, so stale results are never reused. Jobs compare and
    hash by key.
    """

    suite: str
    env_id: str
    scenario: str
    controller: str
    seed: int
    scenario_options: dict = field(default_factory=dict)
    controller_spec: ControllerSpec | None = None
    episode_length_s: float | None = None
    env_kwargs: dict = field(default_factory=dict)
    key: str = field(init=False)

    def __post_init__(self):
        if self.controller_spec is None:
            object.__setattr__(self, "controller_spec", ControllerSpec(label=self.controller,
                                                                       baseline=self.controller))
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

    def __eq__(self, other):
        return isinstance(other, Job) and other.key == self.key

    def __repr__(self):
        return (f"Job({self.suite}: {self.env_id} / {self.scenario} / {self.controller} / "
                f"seed {self.seed}, key={self.key})")

    def __hash__(self):
        return hash(self.key)


def canonical_json(data) -> str:
    """Canonical JSON text of ``data`` (sorted keys, no whitespace, ASCII, no NaN/inf)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)


def job_key(config: Mapping) -> str:
    """Stable key of a job configuration: SHA-256 of its canonical JSON, 32 hex digits."""
    try:
        text = canonical_json(config)
    except (TypeError, ValueError) as exc:
        raise SuiteError(f"job config is not JSON-serialisable ({exc}): {config!r}") from None
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:32]


# --------------------------------------------------------------------------- validation
def _fail(path: str, value, allowed: str):
    raise SuiteError(f"{path}: {value!r} is not {allowed}")


def _check_keys(path: str, mapping: Mapping, allowed: Iterable[str], required=()):
    allowed = sorted(allowed)
    for k in mapping:
        if k not in allowed:
            close = difflib.get_close_matches(str(k), allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SuiteError(f"{path}: unknown key {k!r}{hint}; allowed keys are {allowed}")
    for k in required:
        if k not in mapping:
            raise SuiteError(f"{path}: missing required key {k!r}")


def _mapping(path, value, allowed: str = "a mapping") -> dict:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        _fail(path, value, allowed)
    for k in value:
        if not isinstance(k, str):
            raise SuiteError(f"{path}: key {k!r} is not a string")
    return dict(value)


def _text(path, value, pattern: re.Pattern | None = None, allowed="a non-empty string") -> str:
    if not isinstance(value, str) or not value or (pattern and not pattern.match(value)):
        _fail(path, value, allowed)
    return value


def _number(path, value, low: float, high: float, unit: str) -> float:
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        value = float(value.replace("_", ""))
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        _fail(path, value, f"a number in [{low:g}, {high:g}] {unit}".rstrip())
    if not low <= value <= high:
        _fail(path, value, f"in the allowed range [{low:g}, {high:g}] {unit}".rstrip())
    return float(value)


def _seeds(path, value) -> tuple[int, ...]:
    ok = isinstance(value, list) and value and all(
        isinstance(s, int) and not isinstance(s, bool) for s in value)
    if not ok:
        _fail(path, value, "a list of integers")
    if any(s < 0 or s >= 2**32 for s in value):
        _fail(path, value, "a list of integers in [0, 2**32)")
    if len(set(value)) != len(value):
        _fail(path, value, "a list of distinct integers")
    return tuple(value)


def _json_data(path, value):
    """Reject values a job key cannot hash (non-string keys, NaN, objects)."""
    try:
        canonical_json(value)
    except (TypeError, ValueError) as exc:
        raise SuiteError(f"{path}: {value!r} is not plain data ({exc})") from None
    return value


def _controller(path, value, known) -> ControllerSpec:
    if value == ALL_BASELINES:
        return ControllerSpec(label=ALL_BASELINES, baseline=ALL_BASELINES)
    if isinstance(value, str):
        if "/" in value or value.startswith((".", "~")):
            value = {"agent": value}
        else:
            value = {"baseline": value}
    m = _mapping(path, value, "a baseline name, an agent path or a mapping")
    _check_keys(path, m, ("baseline", "agent", "label", "options"))
    if ("baseline" in m) == ("agent" in m):
        raise SuiteError(f"{path}: {value!r} must have exactly one of 'baseline' or 'agent'")
    options = _json_data(f"{path}.options", _mapping(f"{path}.options", m.get("options")))
    if "baseline" in m:
        name = _text(f"{path}.baseline", m["baseline"], _LABEL,
                     "a baseline name (letters, digits, _ . + -)")
        if known is not None and name not in known:
            close = difflib.get_close_matches(name, sorted(known), n=3)
            hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
            raise SuiteError(f"{path}.baseline: {name!r} is not one of {sorted(known)}{hint}")
        default_label, agent = name, None
    else:
        if options:
            raise SuiteError(f"{path}.options: an agent takes no options, got {options!r}")
        agent = _text(f"{path}.agent", m["agent"], allowed="an agent directory path")
        default_label, name = Path(agent.rstrip("/")).name or agent, None
    label = _text(f"{path}.label", m.get("label", default_label), _LABEL,
                  "a label (letters, digits, _ . + -, starting with a letter)")
    return ControllerSpec(label=label, baseline=name, agent=agent, options=options)


def _scenario(path, name, value) -> Scenario:
    _text(path, name, _LABEL, "a scenario name (letters, digits, _ . + -)")
    m = _mapping(path, value, "a mapping with 'options' (and optionally 'episode_length_s')")
    _check_keys(path, m, ("options", "episode_length_s", "description"))
    options = _json_data(f"{path}.options", _mapping(f"{path}.options", m.get("options")))
    length = m.get("episode_length_s")
    if length is not None:
        length = _number(f"{path}.episode_length_s", length, 1e-6, 1e5, "s")
    desc = m.get("description", "")
    if not isinstance(desc, str):
        _fail(f"{path}.description", desc, "a string")
    return Scenario(name=name, options=options, episode_length_s=length, description=desc)


_ENTRY_KEYS = ("env", "env_kwargs", "scenarios", "controllers", "seeds", "episode_length_s")


def _entry(path, value, defaults: dict, env_ids, known) -> SuiteEntry:
    m = _mapping(path, value, "a mapping (one env's jobs)")
    _check_keys(path, m, _ENTRY_KEYS, required=("env", "scenarios"))
    m = {**defaults, **m}
    env_id = _text(f"{path}.env", m["env"], _ENV_ID, "an env id like 'vibrogym/InvertedL-v0'")
    if env_ids is not None and env_id not in env_ids:
        close = difflib.get_close_matches(env_id, list(env_ids), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise SuiteError(f"{path}.env: {env_id!r} is not one of {sorted(env_ids)}{hint}")
    scen = _mapping(f"{path}.scenarios", m["scenarios"], "a mapping of scenario name -> scenario")
    if not scen:
        _fail(f"{path}.scenarios", m["scenarios"], "a non-empty mapping")
    scenarios = tuple(_scenario(f"{path}.scenarios.{k}", k, v) for k, v in scen.items())
    ctrls = m.get("controllers")
    if not isinstance(ctrls, list) or not ctrls:
        _fail(f"{path}.controllers", ctrls, "a non-empty list of controllers")
    controllers = tuple(_controller(f"{path}.controllers[{i}]", c, known)
                        for i, c in enumerate(ctrls))
    labels = [c.label for c in controllers]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise SuiteError(f"{path}.controllers: labels {dup} appear more than once; "
                         f"give each a distinct 'label'")
    if "seeds" not in m:
        raise SuiteError(f"{path}: missing required key 'seeds' (here or in 'defaults')")
    seeds = _seeds(f"{path}.seeds", m["seeds"])
    length = m.get("episode_length_s")
    if length is not None:
        length = _number(f"{path}.episode_length_s", length, 1e-6, 1e5, "s")
    kwargs = _json_data(f"{path}.env_kwargs", _mapping(f"{path}.env_kwargs", m.get("env_kwargs")))
    return SuiteEntry(env_id=env_id, scenarios=scenarios, controllers=controllers, seeds=seeds,
                      episode_length_s=length, env_kwargs=kwargs)


def suite_from_dict(data, name: str, *, env_ids: Iterable[str] | None = KNOWN_ENV_IDS,
                    controllers: Iterable[str] | None = None, source: str | None = None) -> Suite:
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
    root = f"suites.{name}"
    m = _mapping(root, data, "a mapping with 'jobs'")
    _check_keys(root, m, ("name", "description", "defaults", "jobs"), required=("jobs",))
    if "name" in m:
        name = _text(f"{root}.name", m["name"], _LABEL, "a suite name (letters, digits, _ . + -)")
        root = f"suites.{name}"
    desc = m.get("description", "")
    if not isinstance(desc, str):
        _fail(f"{root}.description", desc, "a string")
    defaults = _mapping(f"{root}.defaults", m.get("defaults"))
    _check_keys(f"{root}.defaults", defaults,
                ("env_kwargs", "controllers", "seeds", "episode_length_s"))
    jobs = m["jobs"]
    if not isinstance(jobs, list) or not jobs:
        _fail(f"{root}.jobs", jobs, "a non-empty list of env entries")
    known = None if controllers is None else set(controllers)
    ids = None if env_ids is None else tuple(env_ids)
    entries = tuple(_entry(f"{root}.jobs[{i}]", e, defaults, ids, known)
                    for i, e in enumerate(jobs))
    return Suite(name=name, entries=entries, description=desc, source=source)


def available_suites(directory: Path | str = SUITES_DIR) -> list[str]:
    """Names of the suites in ``directory`` (default: the bundled ``vibrogym/configs/suites``)."""
    return sorted(p.stem for p in Path(directory).glob("*.yaml"))


def load_suite(name_or_path, *, env_ids: Iterable[str] | None = KNOWN_ENV_IDS,
               controllers: Iterable[str] | None = None) -> Suite:
    """Load and validate a suite by bundled name (``"quick"``) or by file path.

    See :func:`suite_from_dict` for ``env_ids`` and ``controllers``. An unknown name raises
    :class:`SuiteError` listing the bundled suites with the closest match.
    """
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        path = SUITES_DIR / f"{name_or_path}.yaml"
        if not path.exists():
            names = available_suites()
            close = difflib.get_close_matches(str(name_or_path), names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SuiteError(f"suite {str(name_or_path)!r} is not one of {names}{hint}; "
                             f"or pass a path to a .yaml file")
    if not path.is_file():
        raise SuiteError(f"suite file {str(path)!r} does not exist")
    try:
        data = load_yaml(path)
    except SuiteError as exc:
        raise SuiteError(f"suites.{path.stem} ({path}): {exc}") from None
    return suite_from_dict(data, path.stem, env_ids=env_ids, controllers=controllers,
                           source=str(path))


def _resolve_all(suite: Suite, index: int, entry: SuiteEntry, available):
    """The entry's controllers with ``"*"`` replaced by the env's baselines (sorted),
    skipping labels listed explicitly."""
    if not any(c.label == ALL_BASELINES for c in entry.controllers):
        return entry.controllers
    if available is None:
        raise SuiteError(f"suites.{suite.name}.jobs[{index}].controllers: '*' needs the "
                         f"baseline registry: call expand(suite, available=...)")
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
        which becomes those baselines (sorted, minus labels the entry lists itself).

    Returns
    -------
    list of Job
        Order: entries as written, then scenario, controller, seed (the seed varies
        fastest). A scenario's ``episode_length_s`` overrides its entry's.

    Raises
    ------
    SuiteError
        If two entries produce the same job (the same key), or ``"*"`` without ``available``.
    """
    jobs, seen = [], {}
    for i, e in enumerate(suite.entries):
        controllers = _resolve_all(suite, i, e, available)
        for sc, ctrl, seed in itertools.product(e.scenarios, controllers, e.seeds):
            job = Job(suite=suite.name, env_id=e.env_id, scenario=sc.name,
                      controller=ctrl.label, seed=seed, scenario_options=sc.options,
                      controller_spec=ctrl,
                      episode_length_s=sc.episode_length_s or e.episode_length_s,
                      env_kwargs=e.env_kwargs)
            if job.key in seen:
                raise SuiteError(f"suites.{suite.name}.jobs[{i}]: job {e.env_id} / {sc.name} / "
                                 f"{ctrl.label} / seed {seed} repeats jobs[{seen[job.key]}]")
            seen[job.key] = i
            jobs.append(job)
    return jobs
