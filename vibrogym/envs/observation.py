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
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from gymnasium import spaces

from vibrogym.errors import ParameterError, check_choice

#: Values of the ``observation`` keyword.
OBSERVATION_MODES = ("sensors", "state")


def check_observation(mode, obs_window: int) -> str:
    """The checked observation mode; ``"state"`` needs ``obs_window == 1``."""
    mode = check_choice("observation", mode, OBSERVATION_MODES)
    if mode == "state" and obs_window != 1:
        raise ParameterError(f"obs_window = {obs_window} must be 1 with observation='state' "
                             "(the state already holds the whole history)")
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


class ObservationMap:
    """What an env observes, given its mode and declared scales.

    Parameters
    ----------
    mode : ``"sensors"`` or ``"state"`` (see the module docstring).
    sensor_scale : (p,) physical units per unit observation of each measured output.
    state_scale : (nx,) physical units per unit observation of each state (both rounded to
        the nearest power of two, :func:`power_of_two`).
    obs_window : samples per sensor observation.

    Attributes
    ----------
    space : the single observation space (``Box(-inf, inf, (dim,), float32)``).
    scale : (dim,) float64, physical units per unit of each observation entry (the
        sensor scale tiled over the window, or the state scale).
    """

    def __init__(self, mode: str, sensor_scale, state_scale, obs_window: int):
        self.mode = check_observation(mode, obs_window)
        sensor_scale, state_scale = (np.asarray(v, dtype=float) for v in (sensor_scale, state_scale))
        if not (np.all(sensor_scale > 0) and np.all(state_scale > 0)):
            raise ParameterError("observation scales must be positive")
        self.sensor_scale, self.state_scale = power_of_two(sensor_scale), power_of_two(state_scale)
        self.scale = (np.tile(self.sensor_scale, obs_window) if self.mode == "sensors"
                      else self.state_scale.copy())
        self.scale.flags.writeable = False
        self._scale32 = self.scale.astype(np.float32)
        self.space = spaces.Box(-np.inf, np.inf, (self.scale.size,), np.float32)

    @property
    def is_state(self) -> bool:
        return self.mode == "state"

    def __call__(self, window_obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        """``(n, dim)`` float32 observations (a new array) from the ``(n, window * p)``
        float32 sensor window or the ``(n, nx)`` state."""
        if self.is_state:
            return (state / self.state_scale).astype(np.float32)
        return np.divide(window_obs, self._scale32)
