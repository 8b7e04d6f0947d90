"""The one interface every controller shares: classical baselines and trained agents.

A controller closes the loop on an env's *observation* (the measured, noisy sensor signals,
as a real controller sees them) and returns an *action* in the env's normalised action space
([-1, 1] per actuator). It is designed from the design model that the env publishes, at
the env's sample time, never from the simulator's hidden state.

Protocol
--------
``reset(seed=None)``
    Start a new episode (clear estimator states, integrators, adaptation).
``act(observation) -> action``
    One control step. ``observation`` has the env's single observation shape (or a batch
    ``(n, *shape)`` for controllers with ``supports_batch = True``).
``episode_info() -> dict``
    Optional per-episode diagnostics (internal estimates, switch counts ...).
``name``
    A short identifier used on the leaderboard.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """Structural type of a controller (see the module docstring)."""

    name: str

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, observation: np.ndarray) -> np.ndarray: ...

    def episode_info(self) -> dict[str, Any]: ...


class BaseController:
    """Convenience base class: stores ``name`` and the action shape, default no-op hooks.

    Parameters
    ----------
    action_shape : tuple of int
        Shape of one action (the env's ``action_space.shape``).
    """

    name = "controller"
    supports_batch = False

    def __init__(self, action_shape: tuple[int, ...]):
        self.action_shape = tuple(action_shape)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset by default."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        raise NotImplementedError("subclasses implement act()")  # abstract

    def episode_info(self) -> dict[str, Any]:
        return {}


class ControllerWrapper(BaseController):
    """A controller that transforms what ``inner`` sees or returns (subclasses override
    ``act``). It keeps ``inner``'s name, forwards ``reset`` and ``episode_info``, and exposes
    ``inner``'s designed quantities (gains, realizations) as its own attributes."""

    def __init__(self, inner: BaseController):
        super().__init__(inner.action_shape)
        self.inner = inner
        self.name = inner.name

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed)

    def episode_info(self) -> dict[str, Any]:
        return self.inner.episode_info()

    def __getattr__(self, item):
        if item == "inner":  # not set yet (e.g. during unpickling)
            raise AttributeError(item)
        return getattr(self.inner, item)
