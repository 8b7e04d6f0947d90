"""Floor baselines: decentralized discrete PID with derivative filter, collocated rate feedback.

**PID** (per channel ``i``, error ``e = r - y`` of the paired sensor; Astrom & Hagglund,
"Advanced PID Control", ISA 2006, sec. 13.1)::

    u = kp e + ki \\int e dt + kd s/(tf s + 1) e

discretized with a forward-Euler integral and a backward-difference filtered derivative
(stable for every ``tf >= 0``)::

    D[k]   = tf/(tf + dt) D[k-1] + kd/(tf + dt) (e[k] - e[k-1])
    u[k]   = kp e[k] + I[k] + D[k]
    I[k+1] = I[k] + ki dt e[k]      (skipped while clamped, see below)

Anti-windup by *clamping* (conditional integration): the integrator holds while the command
saturates and the error would drive it further into saturation. The first step takes
``e[-1] = e[0]`` (no derivative kick).

**Rate feedback** for collocated actuator/sensor pairs on structures: ``u = -G dy/dt`` with
the filtered differentiator ``s / (tf s + 1)`` (backward difference). For a mode
``x'' + 2 zeta w x' + w^2 x = b u``, ``y = c x`` it adds the damping ``g b c / (2 w)`` to the
damping ratio (for ``tf`` and ``dt`` small against ``1/w``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vibrogym.baselines.base import BaseController, CopyState, counts
from vibrogym.errors import ParameterError

__all__ = ["PIDController", "RateFeedbackController"]


def _per_channel(name, value, m, allow_zero=True):
    v = np.broadcast_to(np.asarray(value, dtype=float), (m,)).copy()
    if np.any(~np.isfinite(v)) or np.any(v < 0) or (not allow_zero and np.any(v == 0)):
        rng = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"{name} = {value!r} must be finite and {rng}")
    return v


def _check_dt(dt):
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt = {dt!r} s must be a positive sample time")
    return float(dt)


class _SensorController(CopyState, BaseController):
    """Shared observation handling: selection, shape and finiteness checks; per-copy states
    (one implementation for one env and a batch, :class:`~vibrogym.baselines.base.CopyState`)."""

    supports_batch = True

    def __init__(self, m, observation_index, action_scale, name):
        super().__init__((m,))
        self.index = None if observation_index is None else np.asarray(observation_index, dtype=int)
        self.scale = _per_channel("action_scale", action_scale, m, allow_zero=False)
        if name is not None:
            self.name = name

    def reset(self, seed: int | None = None, mask=None) -> None:
        """Initial states (of the ``mask`` copies): zero integrators and filters, and the
        first sample's rate taken as zero."""
        self.reset_states(mask)

    def _measure(self, observation, p):
        y = np.asarray(observation, dtype=float)
        if self.index is not None:
            y = y[..., self.index]
        return self.lead(y, p)


class PIDController(_SensorController):
    """Decentralized discrete PID, one loop per actuator (see the module docstring).

    Parameters
    ----------
    kp, ki, kd : scalar or (m,), physical command per unit error (per unit error*s, per
        unit error/s). Sign: ``u = kp e + ...`` with ``e = setpoint - y``.
    dt : sample time (s).
    tf : derivative filter time constant (s), scalar or (m,); default ``kd / (10 kp)``
        (``N = 10``), or ``5 dt`` when ``kp = 0``.
    setpoint : scalar or (m,), in sensor units.
    action_scale : scalar or (m,), physical units per unit action (the saturation limit).
    observation_index : (m,) observation entries paired with the actuators (default all).
    anti_windup : clamp the integrator while saturated (default True).
    n_channels : number of loops (default: inferred from the gains or observation_index).
    """

    name = "pid"

    def __init__(
        self,
        kp,
        ki=0.0,
        kd=0.0,
        *,
        dt,
        tf=None,
        setpoint=0.0,
        action_scale=1.0,
        observation_index=None,
        anti_windup=True,
        n_channels=None,
        name=None,
    ):
        sizes = [
            np.size(x) for x in (kp, ki, kd, tf if tf is not None else 0.0, setpoint, action_scale)
        ]
        m = n_channels or (len(observation_index) if observation_index is not None else max(sizes))
        super().__init__(m, observation_index, action_scale, name)
        self.dt = _check_dt(dt)
        self.kp = _per_channel("kp", kp, m)
        self.ki = _per_channel("ki", ki, m)
        self.kd = _per_channel("kd", kd, m)
        if tf is None:
            tf = np.where(
                self.kp > 0, self.kd / (10 * np.where(self.kp > 0, self.kp, 1.0)), 5 * self.dt
            )
        self.tf = _per_channel("tf", tf, m)
        self.setpoint = np.broadcast_to(np.asarray(setpoint, dtype=float), (m,)).copy()
        self.anti_windup = bool(anti_windup)
        self._a = self.tf / (self.tf + self.dt)
        self._b = self.kd / (self.tf + self.dt)
        self.reset()

    # the per-copy states of initial_state(), set by reset_states() (base.CopyState)
    _I: np.ndarray
    _D: np.ndarray
    _e_prev: np.ndarray
    _fresh: np.ndarray
    _saturated: np.ndarray

    def initial_state(self) -> dict[str, np.ndarray]:
        """Integrators, derivative filters, last error (``_fresh``: none yet), counter."""
        m = self.action_shape[0]
        return {
            "_I": np.zeros(m),
            "_D": np.zeros(m),
            "_e_prev": np.zeros(m),
            "_fresh": np.ones(()),
            "_saturated": np.zeros(()),
        }

    def act(self, observation) -> np.ndarray:
        y = self._measure(observation, self.action_shape[0])
        e = self.setpoint - y
        e_prev = np.where(self._fresh[..., None] > 0, e, self._e_prev)
        self._D = self._a * self._D + self._b * (e - e_prev)
        u = self.kp * e + self._I + self._D
        a = u / self.scale
        sat = np.abs(a) > 1.0
        integrate = ~(sat & (np.sign(e) == np.sign(u))) if self.anti_windup else np.ones_like(sat)
        self._I = self._I + np.where(integrate, self.ki * self.dt * e, 0.0)
        self._e_prev = e
        self._fresh = np.zeros_like(self._fresh)
        self._saturated = self._saturated + np.any(sat, axis=-1)
        return np.clip(a, -1.0, 1.0)

    def episode_info(self) -> dict[str, Any]:
        return {"integrator": self._I.copy(), "saturated_steps": counts(self._saturated)}

    def as_statespace(self):
        """The unsaturated controller as a discrete :class:`control.StateSpace` ``y -> u``.

        For ``setpoint = 0``; state per channel ``[I, D, e_prev]`` (starting at zero, i.e. the
        first-step convention ``e[-1] = e[0]`` holds when ``y[0] = 0``). Positive-feedback
        convention: close the loop with ``control.feedback(P, K_ss, sign=+1)``.
        """
        import control

        m, dt = self.action_shape[0], self.dt
        A, B, C, D = (
            np.zeros((3 * m, 3 * m)),
            np.zeros((3 * m, m)),
            np.zeros((m, 3 * m)),
            np.zeros((m, m)),
        )
        for i in range(m):
            a, b, s = self._a[i], self._b[i], 3 * i
            # e = -y;  u = I + a D - b e_prev + (kp + b) e
            A[s, s] = 1.0
            B[s, i] = -self.ki[i] * dt
            A[s + 1, s + 1], A[s + 1, s + 2], B[s + 1, i] = a, -b, -b
            B[s + 2, i] = -1.0
            C[i, s], C[i, s + 1], C[i, s + 2] = 1.0, a, -b
            D[i, i] = -(self.kp[i] + b)
        return control.ss(A, B, C, D, dt)


class RateFeedbackController(_SensorController):
    """Collocated rate feedback ``u = -G * (s / (tf s + 1)) y`` (see the module docstring).

    Parameters
    ----------
    gain : scalar, (m,) (diagonal, sensor ``i`` to actuator ``i``) or (m, p) matrix ``G``,
        physical command per unit sensor rate (e.g. V per (m/m)/s).
    dt : sample time (s); tf : differentiator filter time constant (s), default ``2 dt``.
    action_scale : physical units per unit action.
    observation_index : (p,) sensor entries of the observation (default all).
    n_sensors : p (default inferred).
    """

    name = "rate_feedback"

    def __init__(
        self,
        gain,
        *,
        dt,
        tf=None,
        action_scale=1.0,
        observation_index=None,
        n_sensors=None,
        name=None,
    ):
        g = np.asarray(gain, dtype=float)
        if g.ndim == 2:
            G = g
        else:
            p = n_sensors or (
                len(observation_index)
                if observation_index is not None
                else max(np.size(g), np.size(action_scale))
            )
            G = np.diag(np.broadcast_to(g, (p,)))
        if not np.all(np.isfinite(G)):
            raise ParameterError(f"gain = {gain!r} must be finite")
        m, p = G.shape
        super().__init__(m, observation_index, action_scale, name)
        self.G = G
        self.dt = _check_dt(dt)
        self.tf = _per_channel("tf", 2 * self.dt if tf is None else tf, p)
        self._a = self.tf / (self.tf + self.dt)
        self._b = 1.0 / (self.tf + self.dt)
        self.reset()

    # the per-copy states of initial_state(), set by reset_states() (base.CopyState)
    _d: np.ndarray
    _y_prev: np.ndarray
    _fresh: np.ndarray
    _saturated: np.ndarray

    def initial_state(self) -> dict[str, np.ndarray]:
        """Differentiator states, last sample (``_fresh``: none yet), counter."""
        p = self.G.shape[1]
        return {
            "_d": np.zeros(p),
            "_y_prev": np.zeros(p),
            "_fresh": np.ones(()),
            "_saturated": np.zeros(()),
        }

    def act(self, observation) -> np.ndarray:
        y = self._measure(observation, self.G.shape[1])
        y_prev = np.where(self._fresh[..., None] > 0, y, self._y_prev)
        self._d = self._a * self._d + self._b * (y - y_prev)
        self._y_prev = y
        self._fresh = np.zeros_like(self._fresh)
        a = -(self._d @ self.G.T) / self.scale
        self._saturated = self._saturated + np.any(np.abs(a) > 1.0, axis=-1)
        return np.clip(a, -1.0, 1.0)

    def episode_info(self) -> dict[str, Any]:
        return {"rate_estimate": self._d.copy(), "saturated_steps": counts(self._saturated)}

    def as_statespace(self):
        """Unsaturated controller ``y -> u`` as a discrete StateSpace (state ``[d, y_prev]``)."""
        import control

        p = self.G.shape[1]
        a, b = np.diag(self._a), np.diag(self._b)
        A = np.block([[a, -b], [np.zeros((p, p)), np.zeros((p, p))]])
        B = np.vstack([b, np.eye(p)])
        C = np.hstack([-self.G @ a, self.G @ b])
        D = -self.G @ b
        return control.ss(A, B, C, D, self.dt)
