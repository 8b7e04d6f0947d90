"""Discrete-time LQG: LQR gain, steady-state Kalman gains, the current-estimator controller.

Plant (the design model an env publishes, zero-order-hold discretized at the env's sample
time ``dt``)::

    x[k+1] = Ad x[k] + Bd u[k] + G w[k]            w ~ N(0, W)   process noise
    y[k]   = C x[k]  + D u[k]  + H w[k] + v[k]     v ~ N(0, V)   measurement noise

with ``u`` the physical command (V, A ...). ``G, H`` default to ``(Ed, F)`` of a
:class:`~vibrogym.plants.linear.DiscreteModel` (the disturbance channel held over a sample,
``W`` then the covariance of the held disturbance samples) or to ``(I, 0)``. The cost is the
env's reward, in physical units, on the noise-free output ``z = C x + D u``:

.. math::

    J = E\\,[z^T Q z + u^T R u] = E\\,[x^T C^T Q C x + 2 x^T C^T Q D u + u^T (R + D^T Q D) u]

so the feedthrough gives the cross term ``N = C^T Q D`` of :func:`control.dlqr`, and a
disturbance that enters both ``x`` and ``y`` (``H != 0``) gives the cross covariance
``S = G W H^T`` of the Kalman filter.

The controller is the *current estimator* form (Franklin, Powell & Workman, "Digital Control
of Dynamic Systems", 3rd ed., sec. 8.2): at step ``k`` the newest measurement updates the
estimate before the command is computed, ``u[k] = -K x_hat[k|k]``::

    e         = y[k] - C xbar[k] - D u[k]              innovation (xbar = x_hat[k|k-1])
    x_hat     = xbar + Mx e                            measurement update
    xbar[k+1] = Ad x_hat + Bd u[k] + Mw e              time update (Mw = 0 without S)

With ``D != 0`` the first two lines and ``u = -K x_hat`` form a linear algebraic loop, solved
exactly. The command is clipped like the amplifier and the *clipped* command enters the
estimator. The predictor gain ``Ad Mx + Mw`` equals the steady-state Kalman predictor gain,
so the closed-loop eigenvalues are ``eig(Ad - Bd K)`` and ``eig(Ad - (Ad Mx + Mw) C)``.

Optional integral action integrates selected measured outputs, ``q[k+1] = q[k] + dt y_r[k]``
(frozen while the command saturates: clamping anti-windup), with weight ``Q_i`` on ``q`` in
an augmented LQR design.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from vibrogym.baselines.base import BaseController, CopyState, counts
from vibrogym.errors import ParameterError, as_matrix

__all__ = [
    "output_weights",
    "discrete_lqr",
    "KalmanGains",
    "kalman_gains",
    "ObserverController",
    "LQGController",
]


def output_weights(C, D, Q, R):
    """State, input and cross weights of ``z'Qz + u'Ru`` with ``z = C x + D u``.

    Returns
    -------
    Qx : ``C^T Q C``; Ru : ``R + D^T Q D``; N : ``C^T Q D`` (the cost is
    ``x'Qx x + 2 x'N u + u'Ru u``).
    """
    C = as_matrix("C", C, None, None)
    p, n = C.shape
    D = as_matrix("D", D, p, None)
    Q = as_matrix("Q", Q, p, p)
    R = as_matrix("R", R, D.shape[1], D.shape[1])
    Qx, Ru = C.T @ Q @ C, R + D.T @ Q @ D
    # symmetrise: the products are symmetric only to rounding, and python-control's
    # Riccati solvers reject a matrix that is not symmetric to machine precision
    return (Qx + Qx.T) / 2, (Ru + Ru.T) / 2, C.T @ Q @ D


def discrete_lqr(Ad, Bd, Qx, Ru, N=None):
    """Discrete LQR ``u = -K x`` minimising ``sum x'Qx x + 2 x'N u + u'Ru u`` (:func:`control.dlqr`).

    Returns
    -------
    K : (m, n) gain; S : (n, n) Riccati solution; eig : closed-loop eigenvalues.
    """
    import control

    Ad = as_matrix("Ad", Ad, None, None)
    n = Ad.shape[0]
    Bd = as_matrix("Bd", Bd, n, None)
    m = Bd.shape[1]
    Qx = as_matrix("Qx", Qx, n, n)
    Ru = as_matrix("Ru", Ru, m, m)
    N = np.zeros((n, m)) if N is None else as_matrix("N", N, n, m)
    if np.any(np.linalg.eigvalsh((Ru + Ru.T) / 2) <= 0):
        raise ParameterError("R (+ D'QD) must be positive definite for the LQR problem")
    # scipy's solver balances the symplectic pencil; slycot's sg02ad reports poor scaling on
    # modal models in physical units (states ~1e-5, sensor gains ~1e4)
    K, S, E = control.dlqr(Ad, Bd, (Qx + Qx.T) / 2, Ru, N, method="scipy")
    return np.asarray(K), np.asarray(S), np.asarray(E)


@dataclass(frozen=True)
class KalmanGains:
    """Steady-state Kalman gains (see :func:`kalman_gains`).

    Attributes
    ----------
    Mx : (n, p) filter (measurement-update) gain; Mw : (n, p) process-noise estimate gain;
    Kp : (n, p) predictor gain ``Ad Mx + Mw``; P : (n, n) prior error covariance
    ``x - x_hat[k|k-1]``; Pf : (n, n) filtered error covariance ``x - x_hat[k|k]``.
    """

    Mx: np.ndarray
    Mw: np.ndarray
    Kp: np.ndarray
    P: np.ndarray
    Pf: np.ndarray


def kalman_gains(Ad, C, G, W, V, H=None) -> KalmanGains:
    """Steady-state Kalman predictor and filter for ``x+ = Ad x + G w``, ``y = C x + H w + v``.

    Solves the filter DARE with :func:`scipy.linalg.solve_discrete_are` (which takes the
    cross covariance ``S = G W H^T``; ``control.dlqe`` does not).

    Parameters
    ----------
    Ad : (n, n); C : (p, n); G : (n, q) noise input; W : (q, q) process-noise covariance;
    V : (p, p) measurement-noise covariance; H : (p, q) noise feedthrough (default zero).
    """
    Ad = as_matrix("Ad", Ad, None, None)
    n = Ad.shape[0]
    C = as_matrix("C", C, None, n)
    p = C.shape[0]
    G = as_matrix("G", G, n, None)
    q = G.shape[1]
    W = as_matrix("W (process noise covariance)", W, q, q)
    V = as_matrix("V (measurement noise covariance)", V, p, p)
    H = np.zeros((p, q)) if H is None else as_matrix("H", H, p, q)
    Qn, Rn, S = G @ W @ G.T, H @ W @ H.T + V, G @ W @ H.T
    if np.any(np.linalg.eigvalsh((Rn + Rn.T) / 2) <= 0):
        raise ParameterError("measurement noise covariance V (+ H W H') must be positive definite")
    P = scipy.linalg.solve_discrete_are(Ad.T, C.T, Qn, Rn, s=S)
    Se = C @ P @ C.T + Rn
    Mx = np.linalg.solve(Se.T, (P @ C.T).T).T
    Mw = np.linalg.solve(Se.T, S.T).T
    Pf = P - Mx @ Se @ Mx.T
    return KalmanGains(Mx=Mx, Mw=Mw, Kp=Ad @ Mx + Mw, P=P, Pf=(Pf + Pf.T) / 2)


def _action_scale(value, m: int) -> np.ndarray:
    s = np.broadcast_to(np.asarray(value, dtype=float), (m,)).copy()
    if np.any(~np.isfinite(s)) or np.any(s <= 0):
        raise ParameterError(
            f"action_scale = {value!r} must be positive (physical units per unit action)"
        )
    return s


class ObserverController(CopyState, BaseController):
    """Observer-based state feedback in current-estimator form (see the module docstring).

    Parameters
    ----------
    Ad, Bd, C, D : discrete design model (``D`` may be ``None``).
    K : (m, n) state-feedback gain, ``u = -K x_hat[k|k] - Ki q``.
    Mx : (n, p) measurement-update gain; Mw : (n, p), optional (zero).
    action_scale : scalar or (m,), physical units per unit action (e.g. 220 V).
    Ki : (m, r) gain on the output integrals ``q`` (optional); integral_rows : the ``r``
    integrated output indices; dt : sample time (s), needed with integral action.
    name : leaderboard identifier.
    """

    name = "observer_feedback"
    supports_batch = True

    def __init__(
        self,
        Ad,
        Bd,
        C,
        D,
        K,
        Mx,
        Mw=None,
        *,
        action_scale=1.0,
        Ki=None,
        integral_rows=None,
        dt=None,
        name=None,
    ):
        Ad = as_matrix("Ad", Ad, None, None)
        n = Ad.shape[0]
        Bd = as_matrix("Bd", Bd, n, None)
        m = Bd.shape[1]
        C = as_matrix("C", C, None, n)
        p = C.shape[0]
        D = np.zeros((p, m)) if D is None else as_matrix("D", D, p, m)
        super().__init__((m,))
        self.Ad, self.Bd, self.C, self.D = Ad, Bd, C, D
        self.K = as_matrix("K", K, m, n)
        self.Mx = as_matrix("Mx", Mx, n, p)
        self.Mw = np.zeros((n, p)) if Mw is None else as_matrix("Mw", Mw, n, p)
        self.scale = _action_scale(action_scale, m)
        self.rows = np.asarray([] if integral_rows is None else integral_rows, dtype=int)
        r = self.rows.size
        if r and (dt is None or not dt > 0):
            raise ParameterError("dt (s) must be given and positive with integral action")
        if r and (self.rows.min() < 0 or self.rows.max() >= p):
            raise ParameterError(f"integral_rows = {integral_rows!r} must index outputs 0..{p - 1}")
        self.Ki = np.zeros((m, r)) if Ki is None else as_matrix("Ki", Ki, m, r)
        self.dt = None if dt is None else float(dt)
        if name is not None:
            self.name = name
        # Solve the algebraic loop u = -K x_hat - Ki q, x_hat = xbar + Mx (y - C xbar - D u).
        Phi = np.linalg.inv(np.eye(n) - self.Mx @ D @ self.K)
        self._Hx = Phi @ np.hstack([np.eye(n) - self.Mx @ C, self.Mx @ D @ self.Ki])
        self._Hy = Phi @ self.Mx
        self.reset()

    @property
    def n_states(self) -> int:
        return self.Ad.shape[0]

    # the per-copy states of initial_state(), set by reset_states() (base.CopyState)
    _xbar: np.ndarray
    _q: np.ndarray
    _x_hat: np.ndarray
    _saturated: np.ndarray
    _steps: np.ndarray

    def initial_state(self) -> dict[str, np.ndarray]:
        """Prior estimate, output integrals, last estimate and counters: all zero."""
        n = self.n_states
        return {
            "_xbar": np.zeros(n),
            "_q": np.zeros(self.rows.size),
            "_x_hat": np.zeros(n),
            "_saturated": np.zeros(()),
            "_steps": np.zeros(()),
        }

    def reset(self, seed: int | None = None, mask=None) -> None:
        """Zero the prior estimate and the integrators (of the ``mask`` copies)."""
        self.reset_states(mask)

    def _measurement(self, observation) -> np.ndarray:
        """The observation as the measurement vector ``y`` (``(p,)`` or ``(n, p)``); wrong
        shapes and NaN refused."""
        return self.lead(np.asarray(observation, dtype=float), self.C.shape[0])

    def _estimate(self, y: np.ndarray, u: np.ndarray) -> None:
        """Measurement and time update with the applied (clipped) physical command ``u``."""
        e = y - self._xbar @ self.C.T - u @ self.D.T
        self._x_hat = self._xbar + e @ self.Mx.T
        self._xbar = self._x_hat @ self.Ad.T + u @ self.Bd.T + e @ self.Mw.T

    def act(self, observation) -> np.ndarray:
        y = self._measurement(observation)
        xi = np.concatenate([self._xbar, self._q], axis=-1)
        x_hat = xi @ self._Hx.T + y @ self._Hy.T
        u = -(x_hat @ self.K.T) - self._q @ self.Ki.T
        action = np.clip(u / self.scale, -1.0, 1.0)
        sat = np.any(np.abs(u / self.scale) > 1.0, axis=-1)
        u = action * self.scale
        self._estimate(y, u)
        if self.rows.size:
            self._q = self._q + np.where(sat[..., None], 0.0, self.dt * y[..., self.rows])
        self._saturated = self._saturated + sat
        self._steps = self._steps + 1
        return action

    def episode_info(self) -> dict[str, Any]:
        return {
            "x_hat": self._x_hat.copy(),
            "saturated_steps": counts(self._saturated),
            "steps": counts(self._steps),
        }

    def realization(self):
        """Matrices ``(Ac, Bc, Cc, Dc)`` of the unsaturated controller ``y -> u`` (physical).

        The state is ``[xbar; q]`` (prior estimate, output integrals).
        """
        n, r = self.n_states, self.rows.size
        Cc = -self.K @ self._Hx - np.hstack([np.zeros((self.K.shape[0], n)), self.Ki])
        Dc = -self.K @ self._Hy
        # xbar+ = Ad x_hat + Bd u + Mw (y - C xbar - D u)
        Sel = np.hstack([np.eye(n), np.zeros((n, r))])
        Ax = self.Ad @ self._Hx + (self.Bd - self.Mw @ self.D) @ Cc - self.Mw @ self.C @ Sel
        Bx = self.Ad @ self._Hy + (self.Bd - self.Mw @ self.D) @ Dc + self.Mw
        p = self.C.shape[0]
        Er = np.eye(p)[self.rows] if r else np.zeros((0, p))
        Ac = np.vstack([Ax, np.hstack([np.zeros((r, n)), np.eye(r)])])
        Bc = np.vstack([Bx, (self.dt or 0.0) * Er])
        return Ac, Bc, Cc, Dc

    def as_statespace(self, dt=None):
        """The controller as a discrete :class:`control.StateSpace` from ``y`` to physical ``u``.

        Positive-feedback convention: ``u = K_ss y``, so the loop with the plant ``P`` is
        ``control.feedback(P, K_ss, sign=+1)``; margins follow from the loop ``-K_ss P``.
        ``dt`` defaults to the controller's sample time (``True``, unspecified, without one).
        """
        import control

        Ac, Bc, Cc, Dc = self.realization()
        dt = dt if dt is not None else (self.dt if self.dt is not None else True)
        return control.ss(Ac, Bc, Cc, Dc, dt)


class LQGController(ObserverController):
    """LQG controller designed from a discrete model, a quadratic cost and noise covariances.

    Parameters
    ----------
    Ad, Bd, C, D : discrete design model (``D`` may be ``None``).
    Q : (p, p) output weight (``(pz, pz)`` with ``Cz``); R : (m, m) weight on the physical
    command (the cost ``z'Qz + u'Ru``; use the env's reward weights).
    W : (q, q) process-noise covariance (of ``w`` entering through ``G``).
    V : (p, p) measurement-noise covariance.
    G : (n, q) process-noise input (default identity: ``W`` is then a state covariance).
    H : (p, q) noise feedthrough into ``y`` (default zero).
    action_scale : physical units per unit action.
    integral_rows : output indices to integrate (optional); Qi : (r, r) weight on the
    integrals (default identity); dt : sample time (s), needed with integral action.
    Cz, Dz : (pz, n), (pz, m) performance output ``z = Cz x + Dz u`` that the cost weighs
    (default ``C, D``: the measurement itself). The Kalman filter always uses ``C, D``; only
    the LQR weights change (:func:`output_weights` on ``Cz, Dz``). Used by the beam, whose
    score is the tip deflection while the sensor is a strain gauge.

    Attributes
    ----------
    K, Ki : feedback gains; kalman : :class:`KalmanGains`; S : LQR Riccati solution.
    """

    name = "lqg"

    def __init__(
        self,
        Ad,
        Bd,
        C,
        D,
        Q,
        R,
        W,
        V,
        *,
        G=None,
        H=None,
        action_scale=1.0,
        integral_rows=None,
        Qi=None,
        dt=None,
        name=None,
        Cz=None,
        Dz=None,
    ):
        Ad = as_matrix("Ad", Ad, None, None)
        n = Ad.shape[0]
        Bd = as_matrix("Bd", Bd, n, None)
        m = Bd.shape[1]
        C = as_matrix("C", C, None, n)
        p = C.shape[0]
        D = np.zeros((p, m)) if D is None else as_matrix("D", D, p, m)
        G = np.eye(n) if G is None else G
        if Cz is None:
            Cz, Dz = C, D
        else:
            Cz = as_matrix("Cz", Cz, None, n)
            Dz = np.zeros((Cz.shape[0], m)) if Dz is None else as_matrix("Dz", Dz, Cz.shape[0], m)
        Qx, Ru, N = output_weights(Cz, Dz, Q, R)
        rows = np.asarray([] if integral_rows is None else integral_rows, dtype=int)
        r = rows.size
        if r:
            if dt is None or not dt > 0:
                raise ParameterError("dt (s) must be given and positive with integral action")
            Qi = np.eye(r) if Qi is None else as_matrix("Qi", Qi, r, r)
            Aa = np.block([[Ad, np.zeros((n, r))], [dt * C[rows], np.eye(r)]])
            Ba = np.vstack([Bd, dt * D[rows]])
            Qa = scipy.linalg.block_diag(Qx, Qi)
            Na = np.vstack([N, np.zeros((r, m))])
            Ka, S, _ = discrete_lqr(Aa, Ba, Qa, Ru, Na)
            K, Ki = Ka[:, :n], Ka[:, n:]
        else:
            K, S, _ = discrete_lqr(Ad, Bd, Qx, Ru, N)
            Ki = None
        self.S = S
        self.kalman = kalman_gains(Ad, C, G, W, V, H)
        G = as_matrix("G", G, n, None)
        self._GWG = G @ as_matrix("W", W, G.shape[1], G.shape[1]) @ G.T
        self._Ru = Ru
        super().__init__(
            Ad,
            Bd,
            C,
            D,
            K,
            self.kalman.Mx,
            self.kalman.Mw,
            action_scale=action_scale,
            Ki=Ki,
            integral_rows=rows,
            dt=dt,
            name=name,
        )

    @classmethod
    def from_model(cls, model, Q, R, W, V, **kwargs) -> "LQGController":
        """Design from a :class:`~vibrogym.plants.linear.DiscreteModel` (noise through ``Ed, F``)."""
        if model.Ed.shape[1] == 0 and "G" not in kwargs:
            G, H = None, None
        else:
            G, H = kwargs.pop("G", model.Ed), kwargs.pop("H", model.F)
        kwargs.setdefault("dt", model.dt)
        return cls(model.Ad, model.Bd, model.C, model.D, Q, R, W, V, G=G, H=H, **kwargs)

    def predicted_cost(self) -> float:
        """Riccati prediction of the stationary cost ``E[z'Qz + u'Ru]`` per step (no saturation).

        ``J = tr(S G W G') + tr(Lambda K Pf K')``, ``Lambda = Bd' S Bd + R + D'QD``: completion
        of squares with the LQR solution ``S`` plus the cost of the filtered estimation error.
        Valid without integral action and for ``H = 0`` (process and measurement noise
        uncorrelated); raises :class:`ParameterError` otherwise.
        """
        if self.rows.size or np.any(self.kalman.Mw):
            raise ParameterError("predicted_cost needs no integral action and H = 0")
        Lam = self.Bd.T @ self.S @ self.Bd + self._Ru
        return float(
            np.trace(self.S @ self._GWG) + np.trace(Lam @ self.K @ self.kalman.Pf @ self.K.T)
        )
