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

Batched form
------------
A controller with ``supports_batch = True`` also plays ``n`` independent copies at once
(the copies of a native vector env): ``act`` takes ``(n, *shape)`` and returns
``(n, *action_shape)``, the first batched call fixing ``n`` until the next full reset;
``reset(seed, mask=None)`` restarts every copy, or only the copies where the boolean
``mask`` ``(n,)`` is true (the others keep their state); ``seed`` may be one seed or one per
copy. ``episode_infos()`` returns one ``episode_info`` dict per copy. Copy ``i`` acts as
the same controller playing copy ``i``'s observations alone (up to the rounding of a block
product; ``tests/test_batched_controllers.py``). Controllers written for one observation at
a time play batches through :class:`vibrogym.baselines.batch.PerCopy`.
"""

from __future__ import annotations

from typing import Any, Protocol, cast, runtime_checkable

import numpy as np

from vibrogym.errors import ShapeError


@runtime_checkable
class Controller(Protocol):
    """Structural type of a controller (see the module docstring)."""

    name: str

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, observation: np.ndarray) -> np.ndarray: ...

    def episode_info(self) -> dict[str, Any]: ...


class BatchController(Protocol):
    """The reset of a controller's batched form (``supports_batch = True``; module
    docstring): every copy, or only those where ``mask`` is true."""

    def reset(self, seed=None, mask=None) -> None: ...


class BaseController:
    """Convenience base class: stores ``name`` and the action shape, default no-op hooks.

    Parameters
    ----------
    action_shape : tuple of int
        Shape of one action (the env's ``action_space.shape``).
    """

    name = "controller"
    supports_batch = False
    #: Whether the batched form agrees with playing each copy alone to float64 rounding
    #: (False for float32 networks: a block product rounds each row at float32 level, see
    #: :func:`vibrogym.baselines.batch.for_batch`).
    batch_exact = True

    def __init__(self, action_shape: tuple[int, ...]):
        self.action_shape = tuple(action_shape)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset by default."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        raise NotImplementedError("subclasses implement act()")  # abstract

    def episode_info(self) -> dict[str, Any]:
        return {}

    def episode_infos(self) -> list[dict[str, Any]]:
        """One :meth:`episode_info` per copy of the batch being played (batched form): its
        values carry the copy axis first (:class:`CopyState` controllers) and are split
        here; a controller without copy states gives the same dict to every copy."""
        info = self.episode_info()
        n = getattr(self, "num_copies", None)
        if n is None:
            return [info]
        return [{k: _item(np.asarray(v)[i]) for k, v in info.items()} for i in range(n)]


def counts(value: np.ndarray):
    """A per-copy counter state as integers: a NumPy integer for one env, ``(n,)`` for a
    batch (what ``episode_info`` reports)."""
    return np.asarray(value).astype(np.int64)[()]


def _item(value):
    """A 0-d array as a Python scalar, anything else unchanged."""
    return value.item() if isinstance(value, np.ndarray) and value.ndim == 0 else value


class CopyState:
    """Per-copy state arrays of a batch-capable controller (see "Batched form" above).

    A controller keeps each state as an array whose leading axes are the copies': ``()``
    while it plays one env, ``(n,)`` once it has acted on a batch of ``n``. It declares its
    states' initial values in :meth:`initial_state` (a dict of name -> array of the single
    shape), calls :meth:`reset_states` from ``reset`` and :meth:`lead` at the start of
    ``act``; the states are then plain attributes (``self._xbar`` ...), updated by ordinary
    array expressions on the last axis, so one implementation serves one copy and many.
    """

    #: Copies of the batch being played (None: one env, single shapes).
    num_copies: int | None = None

    def initial_state(self) -> dict[str, np.ndarray]:
        raise NotImplementedError  # abstract: the classes using CopyState define it

    def reset_states(self, mask=None) -> None:
        """Initial states for every copy (``mask`` None: back to the single shapes until the
        next ``act``) or only for the copies where ``mask`` is true."""
        init = self.initial_state()
        if mask is None or self.num_copies is None:
            self.num_copies = None
            for name, value in init.items():
                setattr(self, name, np.array(value, dtype=float))
            return
        mask = np.asarray(mask)
        if mask.dtype != bool or mask.shape != (self.num_copies,):
            raise ShapeError(
                f"mask must be booleans of shape ({self.num_copies},), "
                f"got {mask.dtype} {mask.shape}"
            )
        for name, value in init.items():
            getattr(self, name)[mask] = value

    def lead(self, y: np.ndarray, width: int) -> np.ndarray:
        """``y`` checked as ``(width,)`` or ``(n, width)`` and finite; on the first batched
        call the states are broadcast to ``n`` copies."""
        if y.shape[-1:] != (width,) or y.ndim > 2:
            raise ShapeError(
                f"observation has shape {y.shape}, expected ({width},) or (n, {width})"
            )
        if not np.all(np.isfinite(y)):
            raise ValueError("observation contains NaN or inf")
        n = None if y.ndim == 1 else y.shape[0]
        if n != self.num_copies:
            if self.num_copies is not None or n is None:
                raise ShapeError(
                    f"observation has {n or 'no'} copies, the controller plays "
                    f"{self.num_copies or 'one env'}: reset() it first"
                )
            self.num_copies = n
            for name in self.initial_state():
                value = getattr(self, name)
                setattr(self, name, np.broadcast_to(value, (n,) + value.shape).copy())
        return y


class ControllerWrapper(BaseController):
    """A controller that transforms what ``inner`` sees or returns (subclasses override
    ``act``). It keeps ``inner``'s name, forwards ``reset`` and ``episode_info``, and exposes
    ``inner``'s designed quantities (gains, realizations, ``num_copies``) as its own
    attributes. It plays batches when ``inner`` does and the subclass declares
    ``wraps_batches = True`` (its ``act`` works on ``(n, *shape)`` too)."""

    wraps_batches = False

    def __init__(self, inner: BaseController):
        super().__init__(inner.action_shape)
        self.inner = inner
        self.name = inner.name
        self.supports_batch = self.wraps_batches and getattr(inner, "supports_batch", False)

    def reset(self, seed: int | None = None, mask=None) -> None:
        if mask is None:
            self.inner.reset(seed)
        else:  # a batch's masked reset: inner plays batches (supports_batch), so takes mask
            cast(BatchController, self.inner).reset(seed, mask=mask)

    def episode_info(self) -> dict[str, Any]:
        return self.inner.episode_info()

    def __getattr__(self, item):
        if item == "inner":  # not set yet (e.g. during unpickling)
            raise AttributeError(item)
        return getattr(self.inner, item)
