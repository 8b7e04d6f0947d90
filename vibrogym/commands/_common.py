"""Helpers shared by the CLI subcommands: argument types, option parsing, output paths."""

from __future__ import annotations

import argparse
from pathlib import Path

from vibrogym.errors import InputFileError, ParameterError

#: Seeds are unsigned 32-bit integers (what ``numpy.random.SeedSequence`` and Gymnasium take).
SEED_MAX = 2**32 - 1


def seed(text: str) -> int:
    """argparse ``type`` of a seed: an integer in [0, 2**32 - 1]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer seed") from None
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(
            f"seed {value} is outside the allowed range [0, {SEED_MAX}]"
        )
    return value


def check_env_id(env_id: str) -> str:
    """``--env``: :func:`vibrogym.envs.catalog.check_env_id`."""
    from vibrogym.envs.catalog import check_env_id as check

    return check(env_id, field="--env")


def env_scenarios(env_id: str) -> list[str]:
    """The named scenarios of a registered env (its module's ``SCENARIOS``)."""
    import importlib

    from vibrogym.envs import ENV_IDS

    module = importlib.import_module(ENV_IDS[env_id][0].split(":")[0])
    return sorted(getattr(module, "SCENARIOS", {}))


def parse_options(pairs: list[str] | None, flag: str = "--option") -> dict:
    """``["key=value", ...]`` -> dict; each value parsed by the project's one YAML loader
    (:func:`vibrogym.safe_yaml.load_yaml`: numbers, booleans, lists, mappings; never
    code; alias, size and depth caps). Dashes in keys become underscores."""
    from vibrogym.safe_yaml import YAMLInputError, load_yaml

    out = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or not key.isidentifier():
            raise ParameterError(f"{flag} {pair!r} must look like key=value (key a name)")
        try:
            out[key] = load_yaml(value)
        except YAMLInputError as exc:
            raise ParameterError(f"{flag} {pair!r}: {exc}") from None
    return out


def default_store(suite: str) -> str:
    return f"results/{suite}.sqlite"


def output_file(path, flag: str = "--output") -> Path:
    """``path`` as a file to write: refuses a directory or a parent that is a file, creates
    missing parent directories."""
    p = Path(path)
    if p.is_dir():
        raise InputFileError(f"{flag} {str(path)!r} is a directory; name a file in it")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputFileError(
                    f"{flag} {str(path)!r}: {str(parent)!r} is a file, not a directory"
                )
            break
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def open_store(path, *, must_exist: bool, flag: str = "--store", readonly: bool = False):
    """A :class:`~vibrogym.evaluation.store.ResultStore` at ``path``, or an
    :class:`~vibrogym.errors.InputFileError` naming the flag (missing when ``must_exist``,
    a directory, a parent that is a file); a damaged or foreign file is the store's own
    :class:`~vibrogym.evaluation.store.StoreError`. ``readonly``: opened read-only
    (reading commands; nothing is written)."""
    from vibrogym.evaluation.store import ResultStore

    p = Path(path)
    if must_exist and not p.exists():
        raise InputFileError(f"{flag} {str(path)!r} does not exist (run `vibrogym bench` first)")
    return ResultStore(output_file(p, flag), readonly=readonly)


def named_tasks(name: str) -> list:
    """The tasks ``--task NAME`` names: every bundled task for ``"all"``, else the one task
    (a bundled name or a YAML path; :func:`vibrogym.tasks.load_task`)."""
    from vibrogym.tasks import available_tasks, load_task

    return [load_task(n) for n in (available_tasks() if name == "all" else [name])]


def task_boards(tasks, store) -> list:
    """The task leaderboards of ``tasks`` from ``store``
    (:func:`vibrogym.evaluation.task_board.build_board`), each showing its tuned baselines'
    selections as read back from the stored validation runs
    (:func:`vibrogym.tasks.tuning.select`; a note on the board when they are missing)."""
    from vibrogym.evaluation import task_board
    from vibrogym.tasks import TaskError
    from vibrogym.tasks.tuning import select

    boards = []
    for t in tasks:
        try:
            tuning, note = {b: s.as_row() for b, s in select(t, store).items()}, None
        except TaskError as exc:
            tuning, note = {}, f"selected options not shown: {exc}"
        board = task_board.build_board(store, t, tuning=tuning)
        if note:
            board.notes.append(note)
        boards.append(board)
    return boards
