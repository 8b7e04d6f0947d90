"""Explicit adaptive LQG (ALQG) for the inverted-L (Kumar, Singh & Chandrawat, sec. 3.3).

Each control step:

1. Recursive least squares on the multivariable ARX difference equation of the measured
   outputs (:class:`~vibrogym.identification.rls.MultivariableRLS`, order and forgetting
   factor as parameters), with the dead zone of eq. 24 (adaptation frozen while the smoothed
   prediction-error measure ``omega^2 <= delta^2``).
2. Every ``redesign_every`` steps, if the estimate adapted since the last design: convert it
   to state space (block observable canonical form,
   :func:`~vibrogym.identification.rls.arx_to_state_space`) and redesign the LQG with the
   fixed weights ``(Q, rho R)``. The ARX equation error enters the canonical form as the
   innovation (``x+ = Ad x + Bd u + Ke e``, ``y = C x + e``), so the Kalman filter uses
   ``G = Ke``, ``H = I`` and ``W`` = the RLS's running estimate of the equation-error
   covariance (floored at ``noise_floor_v^2``): the ARX noise model of eq. 17 with ``S = 0``.
3. Guard: a redesign that raises (an unstabilizable or undetectable estimate: the Riccati
   solvers fail), returns non-finite gains, or whose nominal closed loop (``Ad - Bd K`` or
   ``Ad - Kp C``) is not strictly stable keeps the last good controller and is counted in
   ``episode_info()["redesign_failures"]``.

State hand-over at a redesign: the canonical state is a function of past data,
``x_i(t) = sum_{j>=i} (-A_j y(t-1-j+i) + B_j u(t-1-j+i))``, so the new controller's prior
estimate is recomputed from the stored last ``order`` outputs and commands with the new
coefficients (exact for the new model).

The polynomial (spectral factorisation) route of the paper's eqs. 20-23 and the state-space
route give the same LQG controller for the same model and weights; the state-space route
reuses :mod:`vibrogym.baselines.lqg`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vibrogym.baselines.base import BaseController
from vibrogym.baselines.lqg import LQGController
from vibrogym.baselines.lvq_switching import SwitchedObserver
from vibrogym.errors import ParameterError, check_range
from vibrogym.identification.rls import (
    ARXModel,
    MultivariableRLS,
    arx_to_state_space,
    state_space_to_arx,
)

__all__ = ["ALQGController", "initial_arx"]


def initial_arx(model, order: int, *, seed: int = 0, n_samples: int = 2000) -> ARXModel:
    """ARX of a discrete model (``Ad, Bd, C``): exact when ``n_states = order * p``, else a
    least-squares fit to its noise-free response to white-noise inputs."""
    p, m = model.C.shape[0], model.Bd.shape[1]
    if model.Ad.shape[0] == order * p:
        return state_space_to_arx(model.Ad, model.Bd, model.C, order)
    rng = np.random.default_rng(seed)
    rls = MultivariableRLS(p, m, order, forgetting=1.0, p0=1e6)
    x = np.zeros(model.Ad.shape[0])
    u_prev = np.zeros(m)
    for _ in range(n_samples):
        rls.update(model.C @ x, u_prev)
        u = rng.standard_normal(m)
        x = model.Ad @ x + model.Bd @ u
        u_prev = u
    return rls.model


class ALQGController(BaseController):
    """Explicit adaptive LQG (see the module docstring).

    Parameters
    ----------
    initial : :class:`~vibrogym.identification.rls.ARXModel`, the starting estimate.
    Q : (p, p) output weight (1/V^2); R : (m, m) command weight (1/V^2); rho multiplies R.
    forgetting, dead_zone (V), dead_zone_smoothing, p0 : RLS settings.
    redesign_every : steps between redesigns (1 = every step).
    noise_floor_v : floor (V) of the equation-error std used as the Kalman ``W``.
    action_scale : V per unit action.
    """

    name = "alqg"

    def __init__(
        self,
        initial: ARXModel,
        Q,
        R,
        *,
        rho: float = 1.0,
        forgetting: float = 0.98,
        dead_zone: float = 0.1,
        dead_zone_smoothing: float = 0.05,
        p0: float = 1e-2,
        redesign_every: int = 20,
        noise_floor_v: float = 0.05,
        action_scale: float = 220.0,
    ):
        p, m = initial.A.shape[1], initial.B.shape[2]
        super().__init__((m,))
        self.initial = initial
        self.Q = np.asarray(Q, dtype=float)
        self.R = check_range("rho", rho, 1e-12, 1e12) * np.asarray(R, dtype=float)
        self.redesign_every = int(check_range("redesign_every", redesign_every, 1, 10**6))
        self.noise_floor = check_range("noise_floor_v", noise_floor_v, 1e-9, 1e3, "V")
        self.action_scale = check_range("action_scale", action_scale, 1e-12, 1e9)
        self.rls = MultivariableRLS(
            p,
            m,
            initial.order,
            forgetting=forgetting,
            dead_zone=dead_zone,
            dead_zone_smoothing=dead_zone_smoothing,
            p0=p0,
            initial=initial,
        )
        first = self._design(initial, self.noise_floor**2 * np.eye(p))
        if first is None:
            raise ParameterError("the initial ARX model gives no stabilizing LQG design")
        self.observer: SwitchedObserver = first
        self._first = first
        self.reset()

    @classmethod
    def from_env(cls, env, *, order: int = 4, tip_mass=None, **kwargs) -> "ALQGController":
        """Start from the env's design model (at ``tip_mass``, default nominal: the 2 g
        design of the paper's experiment) and its ``design_weights()``.

        ``order`` 4 (default): the 2x2 ARX of order 4 has the 8 states of the design model
        (2 modes + the two 2nd-order anti-aliasing filters), so it represents it exactly. The
        paper's order 2 (4 states) cannot represent the filtered sensors: measured on
        ``payload_change_10g`` (seed 0), cost after the second impulse 0.95 (order 2) vs
        0.80 (order 4); the fixed 2 g LQG 1.01 (docs/adaptive.md)."""
        u = env.unwrapped
        dm = u.design_model(tip_mass=tip_mass, coordinates="model").discretize(u.dt)
        Q, R = u.design_weights()
        kwargs.setdefault("action_scale", float(np.asarray(u.action_scale).ravel()[0]))
        kwargs.setdefault("noise_floor_v", max(float(u.sensor_noise_std), 1e-6))
        return cls(initial_arx(dm, order), Q, R, **kwargs)

    def _design(self, model: ARXModel, W) -> SwitchedObserver | None:
        """LQG for an ARX estimate, or None when the design fails the guard."""
        try:
            Ad, Bd, C, Ke = arx_to_state_space(model)
            p = C.shape[0]
            lqg = LQGController(
                Ad,
                Bd,
                C,
                None,
                self.Q,
                self.R,
                W,
                1e-9 * np.eye(p),
                G=Ke,
                H=np.eye(p),
                action_scale=self.action_scale,
            )
            K, Kp = lqg.K, lqg.kalman.Kp
            if not (np.all(np.isfinite(K)) and np.all(np.isfinite(Kp))):
                return None
            if (
                np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K))) >= 1.0
                or np.max(np.abs(np.linalg.eigvals(Ad - Kp @ C))) >= 1.0
            ):
                return None
            return SwitchedObserver(
                Ad,
                Bd,
                C,
                None,
                K,
                lqg.kalman.Mx,
                lqg.kalman.Mw,
                action_scale=self.action_scale,
                name=self.name,
            )
        except (ValueError, ArithmeticError, np.linalg.LinAlgError, Warning):
            return None

    def reset(self, seed: int | None = None) -> None:
        self.rls.reset()
        self.observer = self._first
        self.observer.reset()
        self._model = self.initial
        p, m = self.initial.A.shape[1], self.initial.B.shape[2]
        n = self.initial.order
        self._y = np.zeros((n, p))  # row j: y(t-1-j)
        self._u = np.zeros((n, m))
        self._u_last = np.zeros(m)
        self._k = 0
        self._adapted_since = False
        self.redesigns = 0
        self.redesign_failures = 0

    def _handover(self, model: ARXModel) -> np.ndarray:
        """Prior canonical state of ``model`` for the current step, from past data."""
        n, p = model.order, model.A.shape[1]
        x = np.zeros(n * p)
        for i in range(1, n + 1):
            xi = np.zeros(p)
            for j in range(i, n + 1):
                lag = j - i  # uses y(t-1-lag), u(t-1-lag)
                xi += -model.A[j - 1] @ self._y[lag] + model.B[j - 1] @ self._u[lag]
            x[(i - 1) * p : i * p] = xi
        return x

    def act(self, observation) -> np.ndarray:
        y = np.asarray(observation, dtype=float).reshape(-1)
        self._adapted_since |= self.rls.update(y, self._u_last)
        self._k += 1
        if self._adapted_since and self._k % self.redesign_every == 0:
            model = self.rls.model
            W = self.rls.error_cov + self.noise_floor**2 * np.eye(y.size)
            new = self._design(model, W)
            self._adapted_since = False
            if new is None:
                self.redesign_failures += 1
            else:
                new.switch(
                    new.Ad, new.Bd, new.C, new.D, new.K, new.Mx, new.Mw, xbar=self._handover(model)
                )
                new._saturated, new._steps = self.observer._saturated, self.observer._steps
                self.observer = new
                self._model = model
                self.redesigns += 1
        action = self.observer.act(y)
        u = action * self.action_scale
        self._y = np.vstack([y, self._y[:-1]])
        self._u = np.vstack([u, self._u[:-1]])
        self._u_last = u
        return action

    @property
    def model(self) -> ARXModel:
        """The ARX model the current controller was designed from."""
        return self._model

    def episode_info(self) -> dict[str, Any]:
        return {
            "redesigns": self.redesigns,
            "redesign_failures": self.redesign_failures,
            "adaptation_steps": self.rls.updates,
            "frozen_steps": self.rls.frozen,
            "omega2": self.rls.omega2,
            **self.observer.episode_info(),
        }
