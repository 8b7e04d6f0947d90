"""Submission identity of a saved agent: who a board row belongs to.

A board row of learned agents aggregates the training seeds of one *submission*: the
agent's ``name`` (``agent.json``; ``vibrogym train --name``) and its :func:`recipe_digest`,
a content hash of everything that made the agent except its seed (algorithm, policy,
hyper-parameters of ``config.yml``, env id, version and keyword arguments, the
observation scaling, the task and evaluation settings, the budget). Two recipes under one
name are two rows; five seeds of one recipe are one row.

The bundled reference agents (:data:`REFERENCE_AGENTS`, ``vibrogym list agents``) live in
a namespace of their own: their board labels stay ``<family>.s<seed>`` (:func:`label`,
the job keys of every committed result unchanged), while every other agent's label
carries its recipe, ``<name>+<recipe>.s<seed>``. A user's row therefore never extends a
bundled one, whatever its name or seed; ``vibrogym train`` also refuses a bundled family
name (:func:`check_name`).

A *submission directory* (``vibrogym train --name NAME`` writes ``runs/NAME/s<seed>``)
holds one agent directory per seed; :func:`agent_dirs` opens it into its agents wherever
an ``--agent DIR`` is taken.
"""

from __future__ import annotations

import functools
import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

from vibrogym.agents.directory import agent_metadata, cached, resolve_agent_path
from vibrogym.errors import InputFileError, ParameterError

__all__ = [
    "REFERENCE_AGENTS",
    "Submission",
    "SubmissionError",
    "agent_dirs",
    "agent_label",
    "agent_row",
    "bundled_names",
    "check_name",
    "clean_family",
    "default_name",
    "is_bundled",
    "recipe_digest",
    "split_label",
    "submission",
]

#: The committed reference agents (package data): the bundled namespace.
REFERENCE_AGENTS = Path(__file__).resolve().parents[1] / "reference_agents"
#: A submission name: a letter, then letters, digits, ``_ . -`` (no ``+``: it separates
#: the name from the recipe in a label), at most 64 characters.
NAME_PATTERN = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]{0,63}$")
#: Hex digits of the recipe digest shown in a label.
RECIPE_DIGITS = 8
#: ``agent.json`` fields that are part of the recipe (with ``config.yml``).
RECIPE_FIELDS = (
    "algo",
    "policy",
    "env_id",
    "env_version",
    "env_kwargs",
    "normalize",
    "observation_scaled",
    "evaluation",
)
#: A job label with a training seed: ``<family>.s<seed>``.
_SEEDED = re.compile(r"^(?P<family>.+)\.s(?P<seed>\d+)$")


class SubmissionError(ParameterError):
    """A submission name that may not be used (malformed or a bundled family's)."""


def clean_family(family: str) -> str:
    """``family`` as a label part: characters outside ``[A-Za-z0-9_.+-]`` become ``_``,
    and ``agent_`` is prefixed when it does not start with a letter."""
    family = re.sub(r"[^A-Za-z0-9_.+-]", "_", str(family))
    return family if family[:1].isalpha() else "agent_" + family


def agent_label(family: str, seed: int | None) -> str:
    """``<family>.s<seed>`` (or the family alone when the seed is unknown), with characters
    outside ``[A-Za-z0-9_.+-]`` replaced by ``_`` (:func:`clean_family`)."""
    family = clean_family(family)
    return family if seed is None else f"{family}.s{int(seed)}"


def split_label(label: str) -> tuple[str, int | None]:
    """``("ppo", 3)`` for ``"ppo.s3"``; ``(label, None)`` for a label without a seed."""
    m = _SEEDED.match(label)
    return (m["family"], int(m["seed"])) if m else (label, None)


def agent_row(label: str, path: str) -> tuple[str, int | None]:
    """``(board row, training seed)`` of a stored agent job: its label's family and seed
    (:func:`split_label`). A label without a recipe (``ppo.s7``, as stores written before
    submissions had identities label every agent) belongs to a bundled row only if its
    directory is a bundled reference agent; any other gets its recipe (``ppo+<recipe>``,
    :func:`recipe_digest`), so it never extends a bundled row. A stored path of another
    installation counts as bundled when it names a bundled agent by its place
    (``.../vibrogym/reference_agents/<dir>`` with ``<dir>`` shipped here): a store moved
    between machines keeps its bundled rows. The task boards and the HTML learning curves
    group agents by it."""
    family, tseed = split_label(label)
    where = Path(resolve_agent_path(path))
    shipped = (
        where.parent.name == REFERENCE_AGENTS.name
        and where.parent.parent.name == REFERENCE_AGENTS.parent.name
        and (REFERENCE_AGENTS / where.name).is_dir()
    )
    if "+" not in family and not (is_bundled(where) or shipped):
        family = f"{family}+{recipe_digest(where)}"
    return family, tseed


def is_bundled(path) -> bool:
    """Whether the agent directory ``path`` is one of the bundled reference agents."""
    try:
        return Path(path).resolve().parent == REFERENCE_AGENTS
    except OSError:
        return False


@functools.lru_cache(maxsize=1)
def bundled_names() -> frozenset:
    """The family names of the bundled reference agents (their ``agent.json`` ``name``,
    else algorithm; e.g. ``ppo``, ``ppo_1e5``, ``sac``), which no submission may take."""
    if not REFERENCE_AGENTS.is_dir():
        return frozenset()
    out = set()
    for d in REFERENCE_AGENTS.iterdir():
        meta = agent_metadata(d)
        family = meta.get("name") or meta.get("algo")
        if isinstance(family, str):
            out.add(family)
    return frozenset(out)


def check_name(name: str, flag: str = "--name") -> str:
    """``name`` if it can name a submission, else a :class:`SubmissionError` (one line):
    it must match :data:`NAME_PATTERN` and must not be a bundled family's name (compared
    case-insensitively)."""
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise SubmissionError(
            f"{flag} {name!r}: a name is a letter, then letters, digits, "
            f"'_', '.' or '-' (at most 64 characters)"
        )
    taken = {n.lower(): n for n in bundled_names()}
    if name.lower() in taken:
        raise SubmissionError(
            f"{flag} {name!r} is the name of a bundled reference agent "
            f"family (bundled: {', '.join(sorted(taken.values()))}); "
            f"choose another name"
        )
    return name


def _budget(steps: int) -> str:
    """``2e5`` for 200000 (one significant digit times a power of ten >= 1000), else
    the plain number."""
    text = str(int(steps))
    digits = text.rstrip("0")
    zeros = len(text) - len(digits)
    return f"{digits}e{zeros}" if len(digits) == 1 and zeros >= 3 else text


def default_name(algo: str, where: str, budget: int) -> str:
    """The submission name of a run without ``--name``: ``<algo>-<task or env>-<budget>``
    (``ppo-inverted_l_payload-2e5``), never a bundled family's name (those carry no
    ``-``)."""
    where = re.sub(r"[^A-Za-z0-9_.-]+", "-", where).strip("-") or "env"
    name = f"{algo}-{where}-{_budget(budget)}"[:64]
    return name if name.lower() not in {n.lower() for n in bundled_names()} else name + "-user"


def recipe_digest(path) -> str:
    """Content hash (:data:`RECIPE_DIGITS` hex digits of a SHA-256) of an agent's recipe:
    its ``config.yml`` (the hyper-parameters and budget as trained; an agent without one,
    e.g. converted, hashes its ``num_timesteps`` instead) and the ``agent.json`` fields
    :data:`RECIPE_FIELDS`. The seed, the weights and the metrics are not part of it: the
    training seeds of one recipe share it. Computed once per process while the directory
    is unchanged (:func:`vibrogym.agents.directory.cached`)."""
    return cached("recipe", path, _recipe_digest)


def _recipe_digest(p: Path) -> str:
    from vibrogym.agents.saved_agent import CONFIG_FILE
    from vibrogym.safe_yaml import load_yaml

    meta = agent_metadata(p)
    recipe = {k: meta.get(k) for k in RECIPE_FIELDS}
    config = p / CONFIG_FILE
    try:
        recipe["config"] = load_yaml(config) if config.is_file() else None
    except Exception as exc:  # an unreadable config still gets a (distinct) identity
        recipe["config"] = f"unreadable: {type(exc).__name__}"
    if recipe["config"] is None:
        recipe["num_timesteps"] = meta.get("num_timesteps")
    text = json.dumps(recipe, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=str)
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:RECIPE_DIGITS]


@dataclass(frozen=True)
class Submission:
    """The identity of one saved agent on a board.

    ``name``: the agent's ``name`` (else its algorithm); ``recipe``: its
    :func:`recipe_digest` (None for a bundled agent); ``seed``: its training seed;
    ``task``: the task it trained on (``agent.json["evaluation"]["task"]``) or None."""

    name: str
    recipe: str | None
    seed: int | None
    task: str | None = None

    @property
    def bundled(self) -> bool:
        """A bundled reference agent (its own namespace)."""
        return self.recipe is None

    @property
    def family(self) -> str:
        """The board row: ``name`` for a bundled agent, ``name+recipe`` for any other."""
        name = clean_family(self.name)
        return name if self.bundled else f"{name}+{self.recipe}"

    @property
    def label(self) -> str:
        """The job label: ``<family>.s<seed>`` (the family alone without a seed)."""
        return self.family if self.seed is None else f"{self.family}.s{int(self.seed)}"


def submission(path, metadata: dict | None = None, *, bundled: bool | None = None) -> Submission:
    """The :class:`Submission` of the agent directory ``path`` (``metadata``: its
    ``agent.json``, read when not given; ``bundled``: whether it is a reference agent,
    default :func:`is_bundled`)."""
    meta = agent_metadata(path) if metadata is None else metadata
    name = meta.get("name") or meta.get("algo") or Path(path).name
    seed = meta.get("seed")
    seed = seed if isinstance(seed, int) and not isinstance(seed, bool) else None
    task = (
        (meta.get("evaluation") or {}).get("task")
        if isinstance(meta.get("evaluation"), dict)
        else None
    )
    bundled = is_bundled(path) if bundled is None else bundled
    return Submission(
        str(name),
        None if bundled else recipe_digest(path),
        seed,
        task if isinstance(task, str) else None,
    )


def agent_dirs(path, flag: str = "--agent") -> list[Path]:
    """The agent directories ``path`` names: itself when it is one (has an
    ``agent.json``), else its sub-directories that are (a submission directory,
    ``runs/NAME/s<seed>``), sorted; an :class:`~vibrogym.errors.InputFileError` naming
    ``flag`` when it is neither or does not exist."""
    from vibrogym.agents.saved_agent import META_FILE, is_agent_dir

    p = Path(path)
    if not p.exists():
        raise InputFileError(f"{flag} {str(path)!r}: the agent directory does not exist")
    if not p.is_dir():
        raise InputFileError(f"{flag} {str(path)!r} is a file, not an agent directory")
    if is_agent_dir(p) or (p / "model.zip").is_file():
        return [p]
    found = sorted(d for d in p.iterdir() if is_agent_dir(d))
    if not found:
        raise InputFileError(
            f"{flag} {str(path)!r} holds no {META_FILE}, nor do its "
            f"sub-directories: not an agent or submission directory"
        )
    return found
