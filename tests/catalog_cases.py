"""What the generic tests run on every registered env, read from the registry.

The contract, fuzz, config and torch tests take their env ids from
:mod:`vibrogym.envs.catalog` and their per-env data from what each env declares: its
frozen config class (the fields, kinds and ranges of :mod:`vibrogym.envs.config`) and the
``CONTRACT_CASE`` of its first test file (``docs/contributing.md``, "A plant", step 3). A
new :class:`~vibrogym.envs.catalog.EnvEntry` is therefore covered by all of them without a
line of these tests changing; an entry without a ``CONTRACT_CASE`` fails their collection.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from gymnasium.envs.registration import load_env_creator

from vibrogym.envs import catalog

#: Every registered env id, in registry order.
IDS = catalog.env_ids()
#: The linear envs (the torch backend's :class:`~vibrogym.envs.torch_backend.TorchVectorEnv`).
LINEAR = catalog.env_ids(linear=True)


def contract_case(env_id: str) -> tuple[dict, float, int]:
    """``CONTRACT_CASE`` of the env's first test file: (kwargs of a short episode with
    random excitation that crosses an autoreset, action amplitude, steps)."""
    return importlib.import_module(Path(catalog.entry(env_id).tests[0]).stem).CONTRACT_CASE


def config_class(env_id: str):
    """The env's frozen :class:`~vibrogym.envs.config.EnvConfig` subclass (its core's
    ``config_class``)."""
    return load_env_creator(catalog.entry(env_id).vector_entry_point).core_class.config_class
