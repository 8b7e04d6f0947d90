"""``vibrogym list``: the registered envs and their named scenarios."""

from __future__ import annotations

import importlib

import gymnasium as gym

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym.envs import ENV_IDS


def add_parser(sub):
    p = sub.add_parser("list", help="list envs, scenarios, baselines and suites",
                       description="List the registered envs and their named scenarios.")
    return p


def run(args) -> int:
    print("envs:")
    for env_id, (entry, _) in ENV_IDS.items():
        module = importlib.import_module(entry.split(":")[0])
        scenarios = ", ".join(sorted(getattr(module, "SCENARIOS", {})))
        print(f"  {env_id:32s} scenarios: {scenarios}")
    return 0
