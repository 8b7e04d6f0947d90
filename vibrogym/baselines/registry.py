"""Names of the classical baselines and how each is designed for an env.

``make(name, env, **options)`` designs a controller from what the env publishes (its design
model, sample time, action scale, reward weights and nominal noise levels), never from the
simulator's hidden state. ``available(env)`` lists the names that apply to an env.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Callable

import numpy as np

from vibrogym.baselines.base import BaseController, ControllerWrapper
from vibrogym.errors import ParameterError


@dataclass(frozen=True)
class BaselineSpec:
    """One registered baseline: its builder ``builder(env_unwrapped, **options)``, a one-line
    description and the env ids it applies to (``None``: every env)."""

    name: str
    builder: Callable
    description: str
    env_ids: tuple[str, ...] | None = None


_REGISTRY: dict[str, BaselineSpec] = {}


def register(name: str, description: str, env_ids=None):
    """Decorator registering a baseline builder under ``name``."""
    def wrap(builder):
        _REGISTRY[name] = BaselineSpec(name, builder, description,
                                       None if env_ids is None else tuple(env_ids))
        return builder
    return wrap


def _env_id(env) -> str | None:
    spec = getattr(env, "spec", None) or getattr(getattr(env, "unwrapped", None), "spec", None)
    return getattr(spec, "id", None)


def available(env=None) -> list[str]:
    """Registered baseline names (those that apply to ``env`` when given: an env or an id)."""
    _load_builtin()
    env_id = env if isinstance(env, str) or env is None else _env_id(env)
    return sorted(name for name, spec in _REGISTRY.items()
                  if env is None or spec.env_ids is None or env_id in spec.env_ids)


def describe() -> dict[str, BaselineSpec]:
    """All registered baselines with their descriptions."""
    _load_builtin()
    return dict(_REGISTRY)


def make(name: str, env, **options) -> BaseController:
    """Design the baseline ``name`` for ``env`` (a Gymnasium env made with ``gymnasium.make``).

    Raises :class:`~vibrogym.errors.ParameterError` for an unknown name (with close matches)
    or a baseline that does not apply to the env; unknown options raise ``TypeError``.
    """
    _load_builtin()
    if isinstance(env, str):
        raise TypeError(f"env must be an env instance, e.g. gymnasium.make({env!r}), not a string")
    if name not in _REGISTRY:
        close = difflib.get_close_matches(name, list(_REGISTRY), n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise ParameterError(f"baseline {name!r} is not one of {sorted(_REGISTRY)}{hint}")
    spec = _REGISTRY[name]
    env_id = _env_id(env)
    if spec.env_ids is not None and env_id not in spec.env_ids:
        raise ParameterError(f"baseline {name!r} applies to {list(spec.env_ids)}, not {env_id!r}")
    controller = spec.builder(env.unwrapped, **options)
    return controller


class LatestSample(ControllerWrapper):
    """Feeds a controller only the newest ``p`` measurements of a windowed observation."""

    def __init__(self, inner: BaseController, p: int):
        super().__init__(inner)
        self.p = int(p)

    def act(self, observation):
        return self.inner.act(np.asarray(observation)[-self.p:])


def windowed(env, controller: BaseController, n_outputs: int) -> BaseController:
    """Wrap ``controller`` in :class:`LatestSample` when the env observes a window."""
    if env.observation_space.shape[-1] != n_outputs:
        return LatestSample(controller, n_outputs)
    return controller


_LOADED = False


def _load_builtin():
    """Import the modules that register the built-in baselines (once)."""
    global _LOADED
    if not _LOADED:
        _LOADED = True
        from vibrogym.baselines import adaptive, amb, structural  # noqa: F401
