"""Learned agents: stable-baselines3 / sb3-contrib training, configs and saved agents.

Importing this package needs neither torch nor SB3: the names below are loaded on first
use (``from vibrogym.agents import train`` imports SB3 then). Only
:mod:`vibrogym.agents.hyperparams` works without the ``rl`` extra.

* :func:`load_config`, :class:`AgentConfig` (:mod:`.hyperparams`): YAML hyper-parameters.
* :class:`VibroVecEnv`, :func:`make_sb3_vec_env` (:mod:`.sb3_vec_env`): the SB3 adapter.
* :func:`train_agent` (= :func:`vibrogym.agents.train.train`; the name ``train`` is the
  submodule), :class:`EvalSettings`, :class:`TrainResult` (:mod:`.train`).
* :class:`SavedAgent`, :class:`AgentController`, :func:`is_agent_dir`, :func:`save_agent`
  (:mod:`.saved_agent`; loading a model unpickles code: trusted agents only).
"""

from __future__ import annotations

import importlib

_LAZY = {
    "AgentConfig": "hyperparams",
    "load_config": "hyperparams",
    "ALGOS": "hyperparams",
    "VibroVecEnv": "sb3_vec_env",
    "make_sb3_vec_env": "sb3_vec_env",
    "train_agent": "train",
    "EvalSettings": "train",
    "TrainResult": "train",
    "default_metrics": "train",
    "algo_class": "train",
    "SavedAgent": "saved_agent",
    "AgentController": "saved_agent",
    "AgentFormatError": "saved_agent",
    "is_agent_dir": "saved_agent",
    "save_agent": "saved_agent",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'vibrogym.agents' has no attribute {name!r}")
    attr = "train" if name == "train_agent" else name
    value = getattr(importlib.import_module(f"vibrogym.agents.{module}"), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
