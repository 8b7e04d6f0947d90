"""Helpers shared by the CLI subcommands."""

from __future__ import annotations

import difflib

import gymnasium as gym

from vibrogym.errors import ParameterError


def check_env_id(env_id: str) -> str:
    """The env id if registered, else a :class:`ParameterError` with close matches."""
    import vibrogym  # noqa: F401  (registers the envs)

    if env_id not in gym.registry:
        ours = [e for e in gym.registry if e.startswith("vibrogym/")]
        close = difflib.get_close_matches(env_id, ours, n=3, cutoff=0.4)
        hint = f"; did you mean {', '.join(close)}?" if close else f"; known: {', '.join(ours)}"
        raise ParameterError(f"--env {env_id!r} is not a registered env{hint}")
    return env_id


def parse_options(pairs: list[str] | None) -> dict:
    """``["key=value", ...]`` -> dict; values parsed as YAML scalars (numbers, booleans)."""
    import yaml

    out = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise ParameterError(f"--option {pair!r} must look like key=value")
        key, value = pair.split("=", 1)
        out[key.strip().replace("-", "_")] = yaml.safe_load(value)
    return out


def default_store(suite: str) -> str:
    return f"results/{suite}.sqlite"
