"""Observation modes and the declared observation scaling shared by every vibrogym env.

Every env takes the keyword ``observation``:

* ``"sensors"`` (default): the measured outputs (noisy) of the last ``obs_window`` samples,
  oldest first, each divided by its declared physical scale (``sensor_scale``, the unit of
  the signal that counts as 1; listed in each env's Observation Space table), so that the
  observations are O(1) for learned agents.
* ``"state"``: the full simulation state (noise-free), each entry divided by its declared
  ``state_scale``. **An oracle setting**: no real controller measures the state; scores
  obtained with it are upper bounds, not competitors (``obs_window`` must be 1).

Every scale is a power of two (declared ones are chosen so, computed ones are rounded to the
nearest, :func:`power_of_two`): dividing by it is exact in binary floating point, so
``obs * observation_scale`` gives back the float32 measurement (or state) bit for bit, and a
controller designed in physical units sees exactly the numbers it saw before the scaling.

The scales are published on the design interface (``env.observation_scale``, physical units
per unit observation, one entry per observation element) so that controllers designed in
physical units (every classical baseline) multiply them back
(:class:`vibrogym.baselines.registry.PhysicalObservation`).

**Extra sensors** (off by default; the learners' counterparts of what the classical rows read
through the design interface, protocol v2): an env may append :class:`ObservationPart` blocks
after the sensors (or the state), each with its own declared scale and bounds:

* ``obs_actions=True`` (linear envs, :mod:`vibrogym.envs.stacked`): the last ``obs_window``
  applied actions, normalised and clipped to [-1, 1] as the action space (their scale is the
  actuator's, ``action_scale``: V per unit, not a power of two; ``obs * observation_scale`` is
  the applied voltage to float32 rounding of the action);
* ``obs_speed=True`` (AMB spindle): the tachometer reading divided by
  :data:`SPEED_SCALE_RPM`, in [0, 1].

With every option off the observation, its space and its scale are those of v1 before the
options existed, bit for bit. :data:`OBSERVATION_KWARGS` lists the env keywords that change
only what a controller observes (a saved agent is scored with its own values of them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg
from gymnasium import spaces

from vibrogym.errors import ParameterError, check_choice

#: Values of the ``observation`` keyword.
OBSERVATION_MODES = ("sensors", "state")

#: Env keywords that change only what a controller observes, not the plant or the task (a
#: saved agent is replayed with the values it was trained with; the runner's
#: ``OBSERVATION_KWARGS`` should be this tuple).
OBSERVATION_KWARGS = ("obs_window", "observation", "obs_actions", "obs_speed")

#: The first version of every vibrogym env id whose observations are divided by the declared
#: scales (the envs' Version History: v1 introduced them; v0 observed physical units). An
#: agent trained on an id of this version or later saw scaled observations.
SCALED_SINCE_VERSION = 1

#: The tachometer scale of ``obs_speed`` (rpm per unit observation): the AMB's speed range
#: [0, 10000] rpm maps onto [0, 1].
SPEED_SCALE_RPM = 10000.0


def check_observation(mode, obs_window: int) -> str:
    """The checked observation mode; ``"state"`` needs ``obs_window == 1``."""
    mode = check_choice("observation", mode, OBSERVATION_MODES)
    if mode == "state" and obs_window != 1:
        raise ParameterError(
            f"obs_window = {obs_window} must be 1 with observation='state' "
            "(the state already holds the whole history)"
        )
    return mode


def power_of_two(x) -> np.ndarray:
    """``2 ** round(log2(x))`` elementwise (``x`` > 0): the nearest power of two."""
    return 2.0 ** np.round(np.log2(np.asarray(x, dtype=float)))


def stationary_std(Ad: np.ndarray, Ed: np.ndarray, d_std) -> np.ndarray:
    """Standard deviations of the states of ``x+ = Ad x + Ed d`` driven by white ``d`` of std
    ``d_std``: ``sqrt(diag(P))`` with ``P = Ad P Ad' + Ed diag(d_std^2) Ed'``
    (:func:`scipy.linalg.solve_discrete_lyapunov`; ``Ad`` must be stable). Entries the
    disturbance does not reach are set to the largest one (a scale must be positive)."""
    W = np.diag(np.broadcast_to(np.asarray(d_std, float), (Ed.shape[1],)) ** 2)
    P = scipy.linalg.solve_discrete_lyapunov(Ad, Ed @ W @ Ed.T)
    std = np.sqrt(np.maximum(np.diag(P), 0.0))
    return np.where(std > 1e-12 * std.max(), std, std.max())


@dataclass(frozen=True)
class ObservationPart:
    """A block of entries appended to the observation after the sensors (or the state).

    Attributes
    ----------
    name : what it holds (``"actions"``, ``"speed"``): its key in
        :attr:`ObservationMap.layout`.
    scale : (k,) physical units per unit observation of each entry (the block's values are
        handed to :class:`ObservationMap` already in observation units).
    low, high : the entries' bounds in observation units (scalars or (k,)).
    """

    name: str
    scale: npt.ArrayLike
    low: float | np.ndarray
    high: float | np.ndarray


class ObservationMap:
    """What an env observes, given its mode and declared scales.

    Parameters
    ----------
    mode : ``"sensors"`` or ``"state"`` (see the module docstring).
    sensor_scale : (p,) physical units per unit observation of each measured output.
    state_scale : (nx,) physical units per unit observation of each state (both rounded to
        the nearest power of two, :func:`power_of_two`).
    obs_window : samples per sensor observation.
    parts : :class:`ObservationPart` blocks appended in this order (default none).

    Attributes
    ----------
    space : the single observation space, ``Box(low, high, (dim,), float32)``: unbounded
        sensor or state entries, then each part's bounds.
    scale : (dim,) float64, physical units per unit of each observation entry (the
        sensor scale tiled over the window, or the state scale, then each part's scale).
    layout : ``{"sensors" | "state": slice, part name: slice, ...}``: where each block lies.
    """

    def __init__(self, mode: str, sensor_scale, state_scale, obs_window: int, parts=()):
        self.mode = check_observation(mode, obs_window)
        sensor_scale, state_scale = (
            np.asarray(v, dtype=float) for v in (sensor_scale, state_scale)
        )
        if not (np.all(sensor_scale > 0) and np.all(state_scale > 0)):
            raise ParameterError("observation scales must be positive")
        self.sensor_scale, self.state_scale = power_of_two(sensor_scale), power_of_two(state_scale)
        base = (
            np.tile(self.sensor_scale, obs_window)
            if self.mode == "sensors"
            else self.state_scale.copy()
        )
        self.base_dim = base.size
        self.parts = tuple(parts)
        self.layout = {self.mode: slice(0, base.size)}
        scales, lows, highs = [base], [np.full(base.size, -np.inf)], [np.full(base.size, np.inf)]
        start = base.size
        for part in self.parts:
            k = np.size(part.scale)
            scales.append(np.asarray(part.scale, dtype=float).reshape(k))
            lows.append(np.broadcast_to(np.asarray(part.low, dtype=float), (k,)))
            highs.append(np.broadcast_to(np.asarray(part.high, dtype=float), (k,)))
            self.layout[part.name] = slice(start, start + k)
            start += k
        self.scale = np.concatenate(scales)
        self.scale.flags.writeable = False
        self._scale32 = base.astype(np.float32)
        if self.parts:
            self.space = spaces.Box(
                np.concatenate(lows).astype(np.float32),
                np.concatenate(highs).astype(np.float32),
                dtype=np.float32,
            )
        else:  # exactly the space of the envs before the parts existed
            self.space = spaces.Box(-np.inf, np.inf, (self.scale.size,), np.float32)

    @property
    def is_state(self) -> bool:
        return self.mode == "state"

    def __call__(self, window_obs: np.ndarray, state: np.ndarray, extras=()) -> np.ndarray:
        """``(n, dim)`` float32 observations (a new array) from the ``(n, window * p)``
        float32 sensor window or the ``(n, nx)`` state, followed by ``extras``: one
        ``(n, k)`` array per part, in observation units (cast to float32)."""
        if self.is_state:
            base = (state / self.state_scale).astype(np.float32)
        else:
            base = np.divide(window_obs, self._scale32)
        if not extras:
            return base
        return np.concatenate([base, *extras], axis=1, dtype=np.float32)
