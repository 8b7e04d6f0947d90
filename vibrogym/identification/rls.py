"""Multivariable ARX identification by recursive least squares, and ARX <-> state space.

The difference equation of the inverted-L paper (Kumar, Singh & Chandrawat, eq. 14), with
``p`` outputs, ``m`` inputs and order ``n``::

    y(t) + A_1 y(t-1) + ... + A_n y(t-n) = B_1 u(t-1) + ... + B_n u(t-n) + e(t)

(the paper's ``P_i`` are ``A_i``, ``P_0 = I``; its ``Q_i`` are ``B_i``; ``e`` the equation
error). Every output shares one regressor ``phi(t) = [-y(t-1); ...; -y(t-n); u(t-1); ...;
u(t-n)]`` (length ``n (p + m)``), so ``y(t)' = phi(t)' Theta + e(t)'`` with ``Theta =
[A_1'; ...; A_n'; B_1'; ...; B_n']`` and one covariance matrix serves all outputs
(Ljung, *System Identification*, 2nd ed., sec. 11.2, the multivariable RLS).

RLS with forgetting factor ``lam`` (Ljung eq. 11.44)::

    e     = y - Theta' phi                          (a-priori prediction error)
    g     = P phi / (lam + phi' P phi)
    Theta = Theta + g e'
    P     = (P - g phi' P) / lam

Dead zone (the paper's eq. 24, digest section 2): ``lambda_t = 0`` if ``omega_t^2 <= delta^2``
else ``1``; with ``lambda_t = 0`` neither ``Theta`` nor ``P`` changes (no forgetting either,
so ``P`` does not wind up while the signals carry no information). The paper does not define
the scheduling variable ``omega_t``; here it is the exponentially smoothed mean-square
a-priori prediction error per output, ``omega_t^2 = (1 - a) omega_{t-1}^2 + a |e_t|^2 / p``
(``a = dead_zone_smoothing``), so single noise spikes do not switch adaptation on.

:func:`arx_to_state_space` gives the block observable canonical form (a realization with
``n p`` states; for a generic 2-input 2-output second-order system it has the 4 states of the
paper's Guidorzi form, Appendix A.2, and the same input-output behaviour).
:func:`state_space_to_arx` is the inverse for a model whose observability indices all equal
``n`` (then the ARX is exact and unique): it gives the "true ARX" of a plant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vibrogym.errors import ParameterError, ShapeError, as_matrix, check_range

__all__ = ["ARXModel", "MultivariableRLS", "arx_to_state_space", "state_space_to_arx"]


@dataclass(frozen=True)
class ARXModel:
    """ARX model ``y(t) + sum_i A[i-1] y(t-i) = sum_i B[i-1] u(t-i)``.

    Attributes
    ----------
    A : (n, p, p) ndarray
        Output coefficients (``n`` the order, ``p`` outputs).
    B : (n, p, m) ndarray
        Input coefficients (``m`` inputs).
    """

    A: np.ndarray
    B: np.ndarray

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def theta(self) -> np.ndarray:
        """Parameter matrix ``Theta`` (n (p + m), p) of the shared-regressor form."""
        return np.vstack([*(a.T for a in self.A), *(b.T for b in self.B)])

    @classmethod
    def from_theta(cls, theta, order: int, n_outputs: int, n_inputs: int) -> "ARXModel":
        n, p, m = order, n_outputs, n_inputs
        theta = as_matrix("theta", theta, n * (p + m), p)
        A = np.stack([theta[i * p : (i + 1) * p].T for i in range(n)])
        B = np.stack([theta[n * p + i * m : n * p + (i + 1) * m].T for i in range(n)])
        return cls(A, B)


def arx_to_state_space(model: ARXModel):
    """Block observable canonical form ``(Ad, Bd, C)`` of an ARX model.

    State ``x = [x_1; ...; x_n]`` (blocks of ``p``) with ``y = x_1`` and
    ``x_i(t+1) = -A_i x_1(t) + x_{i+1}(t) + B_i u(t)`` (``x_{n+1} = 0``). Eliminating the
    states gives back the difference equation, so the realization is exact.

    Parameters
    ----------
    model : ARXModel

    Returns
    -------
    Ad : (n p, n p); Bd : (n p, m); C : (p, n p); Ke : (n p, p) the equation-error input
    (``x(t+1) = Ad x + Bd u + Ke e``, ``y = C x + e``): the innovations form of the ARX
    predictor, with ``Ad - Ke C`` nilpotent (a deadbeat observer).
    """
    n, p, m = model.A.shape[0], model.A.shape[1], model.B.shape[2]
    N = n * p
    Ad = np.zeros((N, N))
    for i in range(n):
        Ad[i * p : (i + 1) * p, :p] = -model.A[i]
        if i + 1 < n:
            Ad[i * p : (i + 1) * p, (i + 1) * p : (i + 2) * p] = np.eye(p)
    Bd = np.vstack(list(model.B)).reshape(N, m)
    C = np.zeros((p, N))
    C[:, :p] = np.eye(p)
    Ke = -np.vstack(list(model.A)).reshape(N, p)
    return Ad, Bd, C, Ke


def state_space_to_arx(Ad, Bd, C, order: int) -> ARXModel:
    """The exact ARX model of order ``order`` of ``x+ = Ad x + Bd u``, ``y = C x``.

    Requires ``n_states = order * n_outputs`` and an invertible observability matrix
    ``O = [C; C Ad; ...; C Ad^(order-1)]``. Then ``C Ad^n = -sum_i A_i C Ad^(n-i)`` gives
    ``[A_n, ..., A_1] = -C Ad^n O^-1`` and matching Markov parameters gives
    ``B_i = sum_{j=0}^{i-1} A_j C Ad^(i-1-j) Bd`` (``A_0 = I``).

    Parameters
    ----------
    Ad, Bd, C : array
        The discrete model (``(n, n)``, ``(n, m)``, ``(p, n)``).
    order : int
        The ARX order.

    Returns
    -------
    ARXModel
    """
    Ad = as_matrix("Ad", Ad, None, None)
    N = Ad.shape[0]
    Bd = as_matrix("Bd", Bd, N, None)
    C = as_matrix("C", C, None, N)
    p = C.shape[0]
    n = int(order)
    if n * p != N:
        raise ParameterError(f"order = {order} times {p} outputs must equal the {N} states")
    O = np.vstack([C @ np.linalg.matrix_power(Ad, i) for i in range(n)])
    if np.linalg.cond(O) > 1e12:
        raise ParameterError("the observability matrix is singular: no exact ARX of this order")
    coeff = -C @ np.linalg.matrix_power(Ad, n) @ np.linalg.inv(O)  # [A_n, ..., A_1]
    A = np.stack([coeff[:, (n - i) * p : (n - i + 1) * p] for i in range(1, n + 1)])
    Aj = [np.eye(p)] + list(A)
    B = np.stack(
        [
            sum(Aj[j] @ C @ np.linalg.matrix_power(Ad, i - 1 - j) @ Bd for j in range(i))
            for i in range(1, n + 1)
        ]
    )
    return ARXModel(A, B)


class MultivariableRLS:
    """Recursive least squares for the multivariable ARX model (see the module docstring).

    Parameters
    ----------
    n_outputs, n_inputs : p, m.
    order : n (>= 1).
    forgetting : lam in (0, 1].
    dead_zone : delta (unit of y) of eq. 24; 0 disables the dead zone.
    dead_zone_smoothing : a in (0, 1], smoothing of the scheduling variable omega^2.
    p0 : initial covariance ``P = p0 I`` (large: little trust in the initial estimate).
    initial : initial :class:`ARXModel` (default zero).
    """

    def __init__(
        self,
        n_outputs: int,
        n_inputs: int,
        order: int = 2,
        *,
        forgetting: float = 0.99,
        dead_zone: float = 0.0,
        dead_zone_smoothing: float = 0.05,
        p0: float = 1e3,
        initial: ARXModel | None = None,
    ):
        self.p = int(check_range("n_outputs", n_outputs, 1, 64))
        self.m = int(check_range("n_inputs", n_inputs, 1, 64))
        self.n = int(check_range("order", order, 1, 32))
        self.lam = check_range("forgetting", forgetting, 1e-3, 1.0)
        self.delta = check_range("dead_zone", dead_zone, 0.0, np.inf)
        self.alpha = check_range("dead_zone_smoothing", dead_zone_smoothing, 1e-6, 1.0)
        self.p0 = check_range("p0", p0, 1e-12, 1e12)
        if initial is not None and (
            initial.A.shape != (self.n, self.p, self.p)
            or initial.B.shape != (self.n, self.p, self.m)
        ):
            raise ShapeError(
                f"initial ARX model has A {initial.A.shape}, B {initial.B.shape}; "
                f"expected ({self.n}, {self.p}, {self.p}), ({self.n}, {self.p}, {self.m})"
            )
        self.initial = initial
        self.reset()

    @property
    def n_params(self) -> int:
        return self.n * (self.p + self.m)

    def reset(self) -> None:
        """Initial estimate, ``P = p0 I``, empty regressor, counters zero."""
        d = self.n_params
        self.theta = np.zeros((d, self.p)) if self.initial is None else self.initial.theta.copy()
        self.P = self.p0 * np.eye(d)
        self._ypast = np.zeros((self.n, self.p))  # row i: y(t-1-i)
        self._upast = np.zeros((self.n, self.m))
        self.omega2 = 0.0
        self.samples = 0
        self.updates = 0
        self.frozen = 0
        self.last_error = np.zeros(self.p)
        self.error_cov = np.zeros((self.p, self.p))

    def regressor(self) -> np.ndarray:
        """``phi(t)`` from the stored past samples."""
        return np.concatenate([-self._ypast.ravel(), self._upast.ravel()])

    @property
    def model(self) -> ARXModel:
        return ARXModel.from_theta(self.theta, self.n, self.p, self.m)

    def predict(self) -> np.ndarray:
        """One-step prediction ``Theta' phi(t)`` of the next output."""
        return self.theta.T @ self.regressor()

    def update(self, y, u_prev) -> bool:
        """Take the new output ``y(t)`` and the input ``u(t-1)`` applied before it.

        Returns True when the estimate was adapted (outside the dead zone). The first ``n``
        samples only fill the regressor.
        """
        y = np.asarray(y, dtype=float).reshape(self.p)
        u_prev = np.asarray(u_prev, dtype=float).reshape(self.m)
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(u_prev))):
            raise ParameterError("RLS update got NaN or inf in y or u")
        self._upast = np.vstack([u_prev, self._upast[:-1]])
        adapted = False
        if self.samples >= self.n:
            phi = self.regressor()
            e = y - self.theta.T @ phi
            self.last_error = e
            self.omega2 = (1 - self.alpha) * self.omega2 + self.alpha * float(e @ e) / self.p
            if self.delta == 0.0 or self.omega2 > self.delta**2:
                Pphi = self.P @ phi
                g = Pphi / (self.lam + phi @ Pphi)
                self.theta = self.theta + np.outer(g, e)
                self.P = (self.P - np.outer(g, Pphi)) / self.lam
                self.P = 0.5 * (self.P + self.P.T)
                self.updates += 1
                adapted = True
            else:
                self.frozen += 1
            self.error_cov = (1 - self.alpha) * self.error_cov + self.alpha * np.outer(e, e)
        self._ypast = np.vstack([y, self._ypast[:-1]])
        self.samples += 1
        return adapted
