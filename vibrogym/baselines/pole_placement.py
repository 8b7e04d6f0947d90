"""Pole placement for multiple-input systems: the parameterization of Norlander (thesis 5.1).

For a controllable pair ``(A, B)`` with ``n`` states and ``m`` inputs and a desired monic pole
polynomial ``p(s) = s^n + p_1 s^(n-1) + ... + p_n``, every state-feedback gain ``L`` with

.. math::

    \\det(sI - A + B L) = p(s) \\qquad (u = -L x)

can, when ``p(s)`` and ``det(sI - A)`` are coprime, be written as (thesis eqs. 5.3-5.5)

.. math::

    L = [e_n^T \\otimes I_m]\\, \\Gamma\\, (\\mathcal{C}\\, \\Gamma)^{-1} p(A), \\qquad
    \\Gamma = [\\Pi \\otimes I_m]
    \\begin{bmatrix} G_0 \\\\ G_0 M \\\\ \\vdots \\\\ G_0 M^{n-1} \\end{bmatrix}

with ``Ctrb = [B, AB, ..., A^(n-1) B]``, ``Pi`` the Hankel matrix of ``p`` (first row
``[p_(n-1), ..., p_1, 1]``, each next row shifted left, zeros filling), ``M`` any ``n x n``
matrix with ``det(sI - M) = p(s)`` (the closed loop ``A - B L`` is similar to ``M``) and
``G0`` an arbitrary ``m x n`` matrix, the free design parameter. For ``m = 1`` the formula
reduces to Ackermann's, ``L = e_n^T Ctrb^-1 p(A)``. The formula is purely algebraic, so it
places discrete-time poles (``z``-plane) just as well; observer gains follow by duality.

The design use of the thesis's case study: fix ``M``, then minimise an LQ cost over ``G0``;
:func:`optimal_pole_placement` does that with :func:`scipy.optimize.minimize`, the cost being
the expected LQ cost ``trace(P X0)`` for an initial-state covariance ``X0``, with ``P`` from a
(continuous or discrete) Lyapunov equation of the closed loop.

References
----------
H. Norlander, "Parameterization of state feedback gains for pole assignment", Licentiate
thesis, Uppsala University, 2001; H. Norlander, PhD thesis, Uppsala University, 2014, ch. 5.1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from vibrogym.baselines.lqg import ObserverController
from vibrogym.errors import ParameterError, ShapeError, as_matrix

__all__ = [
    "pole_polynomial",
    "hankel_matrix",
    "real_jordan_matrix",
    "gamma_matrix",
    "parameterized_gain",
    "ackermann_gain",
    "reference_gain",
    "observer_gain",
    "lq_cost",
    "optimal_pole_placement",
    "PolePlacementResult",
    "PolePlacementController",
]


def _check_pair(A, B, name_b="B"):
    A = as_matrix("A", A, None, None)
    n = A.shape[0]
    if A.shape[1] != n:
        raise ShapeError(f"A must be square, got shape {A.shape}")
    B = as_matrix(name_b, B, n, None)
    return A, B


def _check_poles(poles, n: int) -> np.ndarray:
    poles = np.atleast_1d(np.asarray(poles, dtype=complex))
    if poles.shape != (n,):
        raise ShapeError(f"poles must have {n} entries (one per state), got {poles.size}")
    # Complex poles must come in conjugate pairs for a real gain.
    if not np.allclose(
        np.sort_complex(poles), np.sort_complex(poles.conj()), atol=1e-9 * (1 + np.abs(poles).max())
    ):
        raise ParameterError("poles: complex poles must appear in conjugate pairs")
    return poles


def pole_polynomial(poles) -> np.ndarray:
    """Real coefficients ``[1, p_1, ..., p_n]`` of ``prod (s - pole)``."""
    poles = np.atleast_1d(np.asarray(poles, dtype=complex))
    return np.real(np.poly(poles))


def hankel_matrix(coeffs) -> np.ndarray:
    """The ``n x n`` Hankel matrix ``Pi`` of ``p(s)`` given its coefficients ``[1, p_1, ..., p_n]``.

    ``Pi[i, j] = a_(i+j+1)`` (0-based) where ``a_k`` is the coefficient of ``s^k``
    (``a_n = 1``) and zero for ``i + j + 1 > n``: first row ``[p_(n-1), ..., p_1, 1]``.
    """
    c = np.asarray(coeffs, dtype=float)
    n = c.size - 1
    a = c[::-1]  # a[k] = coefficient of s^k
    Pi = np.zeros((n, n))
    for i in range(n):
        for j in range(n - i):
            Pi[i, j] = a[i + j + 1]
    return Pi


def real_jordan_matrix(poles) -> np.ndarray:
    """A real ``n x n`` matrix ``M`` with eigenvalues ``poles`` (``det(sI - M) = p(s)``).

    Real poles give diagonal entries, a complex pair ``a +- jb`` the block ``[[a, b], [-b, a]]``;
    repeated poles are chained into one Jordan block (ones on the super-diagonal) so that ``M``
    is cyclic and ``(G0, M)`` is observable for a generic ``G0`` whatever the number of inputs.
    A companion matrix would also do, but is badly conditioned for ``n`` beyond a few.
    """
    poles = np.atleast_1d(np.asarray(poles, dtype=complex))
    n = poles.size
    tol = 1e-9 * (1.0 + np.abs(poles).max(initial=0.0))
    reals = np.sort(poles[np.abs(poles.imag) <= tol].real)
    uppers = poles[poles.imag > tol]
    uppers = uppers[np.lexsort((uppers.imag, uppers.real))]
    M = np.zeros((n, n))
    k = 0
    prev = None
    for r in reals:
        M[k, k] = r
        if prev is not None and abs(r - prev) <= tol:
            M[k - 1, k] = 1.0
        prev, k = r, k + 1
    prev = None
    for c in uppers:
        M[k : k + 2, k : k + 2] = [[c.real, c.imag], [-c.imag, c.real]]
        if prev is not None and abs(c - prev) <= tol:
            M[k - 2 : k, k : k + 2] = np.eye(2)
        prev, k = c, k + 2
    if k != n:
        raise ParameterError("poles: complex poles must appear in conjugate pairs")
    return M


def gamma_matrix(G0, M, coeffs) -> np.ndarray:
    """``Gamma = [Pi (x) I_m] [G0; G0 M; ...; G0 M^(n-1)]`` (shape ``(n m, n)``), thesis eq. 5.3."""
    n = M.shape[0]
    m = G0.shape[0]
    blocks = [G0]
    for _ in range(n - 1):
        blocks.append(blocks[-1] @ M)
    obs = np.vstack(blocks)
    return np.kron(hankel_matrix(coeffs), np.eye(m)) @ obs


def _ctrb(A, B):
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    return np.hstack(blocks)


def _poly_of_matrix(coeffs, A):
    P = np.zeros_like(A)
    for c in coeffs:  # Horner
        P = P @ A + c * np.eye(A.shape[0])
    return P


def _check_m(M, poles, n):
    if M is None:
        return real_jordan_matrix(poles)
    M = as_matrix("M", M, n, n)
    target = pole_polynomial(poles)
    got = np.real(np.poly(M))
    scale = np.abs(target).max()
    if not np.allclose(got, target, rtol=1e-6, atol=1e-8 * scale):
        raise ParameterError(
            "M: det(sI - M) must equal the desired pole polynomial p(s); "
            f"eigenvalues of M are {np.sort_complex(np.linalg.eigvals(M))}, "
            f"requested poles are {np.sort_complex(poles)}"
        )
    return M


def parameterized_gain(A, B, poles, G0, M=None, *, rcond: float = 1e-12) -> np.ndarray:
    """State-feedback gain ``L`` from the parameterization (thesis eq. 5.5).

    Parameters
    ----------
    A : (n, n) array; B : (n, m) array
        Continuous- or discrete-time model (the formula is the same).
    poles : (n,) array_like
        Desired closed-loop eigenvalues of ``A - B L`` (conjugate pairs).
    G0 : (m, n) array
        Free design parameter.
    M : (n, n) array, optional
        Any matrix with ``det(sI - M) = p(s)``; default :func:`real_jordan_matrix`.
    rcond : float
        ``Ctrb Gamma`` is declared singular when its reciprocal condition number is below this.

    Returns
    -------
    L : (m, n) ndarray with ``eig(A - B L) = poles`` (``u = -L x``).

    Raises
    ------
    ParameterError
        When ``(G0, M)`` is unobservable or ``Ctrb Gamma`` is singular (e.g. ``(A, B)``
        uncontrollable, or a requested pole equals an open-loop pole).
    """
    A, B = _check_pair(A, B)
    n, m = B.shape
    poles = _check_poles(poles, n)
    G0 = as_matrix("G0", G0, m, n)
    M = _check_m(M, poles, n)
    obs = np.vstack([G0 @ np.linalg.matrix_power(M, k) for k in range(n)])
    if np.linalg.matrix_rank(obs) < n:
        raise ParameterError(
            "G0: the pair (G0, M) is unobservable, so Ctrb*Gamma is singular; "
            "choose another G0 (a random one is observable generically)"
        )
    coeffs = pole_polynomial(poles)
    Gamma = gamma_matrix(G0, M, coeffs)
    CG = _ctrb(A, B) @ Gamma
    rc = 1.0 / np.linalg.cond(CG)
    if not np.isfinite(rc) or rc < rcond:
        raise ParameterError(
            f"Ctrb*Gamma is singular (reciprocal condition {rc:.2e} < rcond = {rcond:g}): "
            "(A, B) uncontrollable, p(s) not coprime with det(sI - A), or an unlucky G0"
        )
    Gm = Gamma[(n - 1) * m :, :]  # [e_n^T (x) I_m] Gamma
    return Gm @ np.linalg.solve(CG, _poly_of_matrix(coeffs, A))


def ackermann_gain(A, b, poles) -> np.ndarray:
    """Ackermann's formula ``L = e_n^T Ctrb^-1 p(A)`` for one input (thesis eq. 4.27), ``(1, n)``."""
    A, b = _check_pair(A, b, "b")
    n, m = b.shape
    if m != 1:
        raise ShapeError(f"ackermann_gain needs one input, b has {m} columns")
    poles = _check_poles(poles, n)
    Ct = _ctrb(A, b)
    if np.linalg.matrix_rank(Ct) < n:
        raise ParameterError("(A, b) is not controllable: the controllability matrix is singular")
    e_n = np.zeros((1, n))
    e_n[0, -1] = 1.0
    return e_n @ np.linalg.solve(Ct, _poly_of_matrix(pole_polynomial(poles), A))


def reference_gain(A, B, poles) -> np.ndarray:
    """Reference gain from :func:`control.place` (Tits-Yang robust assignment), ``u = -L x``."""
    import control

    A, B = _check_pair(A, B)
    return np.asarray(control.place(A, B, _check_poles(poles, A.shape[0])))


def observer_gain(A, C, poles, G0=None, M=None, *, method: str = "parameterized") -> np.ndarray:
    """Observer gain ``K`` with ``eig(A - K C) = poles``, by duality (``K^T`` places ``(A^T, C^T)``).

    Parameters
    ----------
    A : (n, n) array; C : (p, n) array
    poles : desired observer eigenvalues.
    G0 : (p, n) array, optional
        Free parameter of the dual parameterization (default: a fixed, seeded random matrix).
    M : (n, n) array, optional
    method : ``"parameterized"`` (default), ``"ackermann"`` (``p = 1``) or ``"place"``.

    Returns
    -------
    K : (n, p) ndarray.
    """
    A = as_matrix("A", A, None, None)
    C = as_matrix("C", C, None, A.shape[0])
    if method == "parameterized":
        if G0 is None:
            G0 = np.random.default_rng(0).standard_normal((C.shape[0], A.shape[0]))
        Lt = parameterized_gain(A.T, C.T, poles, G0, M)
    elif method == "ackermann":
        Lt = ackermann_gain(A.T, C.T, poles)
    elif method == "place":
        Lt = reference_gain(A.T, C.T, poles)
    else:
        raise ParameterError(
            f"method = {method!r} is not one of ['ackermann', 'parameterized', 'place']"
        )
    return Lt.T


def lq_cost(A, B, L, Q, R, X0=None, *, discrete: bool = False) -> float:
    """Expected LQ cost of ``u = -L x`` from a random initial state with covariance ``X0``.

    .. math::

        J = E \\int_0^\\infty x^T Q x + u^T R u \\, dt = \\operatorname{tr}(P X_0),
        \\quad (A - BL)^T P + P (A - BL) + Q + L^T R L = 0

    (discrete: ``J = E sum_k ...`` with ``P = (A-BL)^T P (A-BL) + Q + L^T R L``).
    Returns ``inf`` when the closed loop is not asymptotically stable.
    """
    A, B = _check_pair(A, B)
    n, m = B.shape
    L = as_matrix("L", L, m, n)
    Q = as_matrix("Q", Q, n, n)
    R = as_matrix("R", R, m, m)
    X0 = np.eye(n) if X0 is None else as_matrix("X0", X0, n, n)
    Acl = A - B @ L
    ev = np.linalg.eigvals(Acl)
    stable = np.all(np.abs(ev) < 1.0) if discrete else np.all(ev.real < 0.0)
    if not stable:
        return float("inf")
    W = Q + L.T @ R @ L
    if discrete:
        P = scipy.linalg.solve_discrete_lyapunov(Acl.T, W)
    else:
        P = scipy.linalg.solve_continuous_lyapunov(Acl.T, -W)
    return float(np.trace(P @ X0))


@dataclass(frozen=True)
class PolePlacementResult:
    """Outcome of :func:`optimal_pole_placement`.

    Attributes
    ----------
    L : (m, n) optimal gain (``u = -L x``); G0 : its parameter; M : the fixed similarity matrix;
    cost, initial_cost : LQ cost of ``L`` and of the initial guess; optimizer : the
    :class:`scipy.optimize.OptimizeResult`.
    """

    L: np.ndarray
    G0: np.ndarray
    M: np.ndarray
    cost: float
    initial_cost: float
    optimizer: object


def optimal_pole_placement(
    A,
    B,
    poles,
    Q,
    R,
    X0=None,
    *,
    G0_init=None,
    M=None,
    discrete: bool = False,
    maxiter: int = 200,
    seed: int = 0,
) -> PolePlacementResult:
    """Minimise the LQ cost :func:`lq_cost` over ``G0`` subject to ``eig(A - B L) = poles``.

    The pole constraint is built in by the parameterization, so the problem is unconstrained
    in ``G0`` (``m n`` variables); it is solved with BFGS (finite-difference gradient). Points
    where ``Ctrb Gamma`` is singular get a large penalty. As in the thesis's case study
    (ch. 5.1, the JAS Gripen example) this is only interesting when the LQ optimum for
    ``(Q, R)`` has other poles than the requested ones.

    Parameters
    ----------
    A, B : model; poles : desired closed-loop eigenvalues (must be stable, for a finite cost).
    Q : (n, n) state weight; R : (m, m) input weight; X0 : (n, n) initial-state covariance (I).
    G0_init : (m, n) initial guess (default seeded standard normal).
    M : fixed ``M`` (default :func:`real_jordan_matrix`).
    discrete : the model and poles are discrete-time.
    maxiter : BFGS iteration limit.
    seed : seed of the default ``G0_init``.
    """
    A, B = _check_pair(A, B)
    n, m = B.shape
    poles = _check_poles(poles, n)
    M = _check_m(M, poles, n)
    if G0_init is None:
        G0_init = np.random.default_rng(seed).standard_normal((m, n))
    G0_init = as_matrix("G0_init", G0_init, m, n)

    def gain(g):
        return parameterized_gain(A, B, poles, g.reshape(m, n), M)

    L0 = gain(G0_init.ravel())
    J0 = lq_cost(A, B, L0, Q, R, X0, discrete=discrete)
    if not np.isfinite(J0):
        raise ParameterError(
            "poles: the requested closed loop is unstable, the LQ cost is infinite"
        )
    big = 1e6 * J0

    def objective(g):
        try:
            J = lq_cost(A, B, gain(g), Q, R, X0, discrete=discrete)
        except (ParameterError, np.linalg.LinAlgError):
            return big
        # log scale: the cost spans decades between good and bad G0
        return np.log(J) if np.isfinite(J) else np.log(big)

    res = scipy.optimize.minimize(
        objective, G0_init.ravel(), method="BFGS", options={"maxiter": maxiter, "gtol": 1e-7}
    )
    G0 = res.x.reshape(m, n)
    L = gain(res.x)
    J = lq_cost(A, B, L, Q, R, X0, discrete=discrete)
    if J > J0:  # never return something worse than the start
        G0, L, J = G0_init, L0, J0
    return PolePlacementResult(L=L, G0=G0, M=M, cost=J, initial_cost=J0, optimizer=res)


class PolePlacementController(ObserverController):
    """Observer-based state feedback for a discrete model, both gains by pole placement.

    ``u = -L x_hat[k|k]`` in the current-estimator form of
    :class:`~vibrogym.baselines.lqg.ObserverController`; the filter gain ``Mx`` places
    ``eig(Ad - Mx C Ad) = observer_poles`` (the error dynamics of ``x_hat[k|k]``; the same
    spectrum as the predictor's ``Ad - Ad Mx C``), by duality on ``(Ad^T, (C Ad)^T)``.

    Parameters
    ----------
    Ad, Bd, C, D : discrete design model (``D`` may be ``None``).
    poles : (n,) desired eigenvalues of ``Ad - Bd L`` (``z``-plane).
    observer_poles : (n,) desired estimator eigenvalues (``z``-plane).
    method : ``"parameterized"`` (``G0``, ``M``), ``"optimal"`` (minimise the discrete LQ
        cost with weights ``Q`` (state) and ``R`` (physical input) over ``G0``),
        ``"place"`` (:func:`control.place`) or ``"ackermann"`` (one input).
    G0, M : parameters of the parameterization (``G0`` default: seeded random).
    Q, R : LQ weights for ``method="optimal"`` (state and physical-input units).
    action_scale : physical units per unit action.
    """

    name = "pole_placement"

    def __init__(
        self,
        Ad,
        Bd,
        C,
        D,
        poles,
        observer_poles,
        *,
        method="parameterized",
        G0=None,
        M=None,
        Q=None,
        R=None,
        action_scale=1.0,
        name=None,
    ):
        Ad, Bd = _check_pair(Ad, Bd, "Bd")
        n, m = Bd.shape
        C = as_matrix("C", C, None, n)
        if method == "parameterized":
            G0 = np.random.default_rng(0).standard_normal((m, n)) if G0 is None else G0
            L = parameterized_gain(Ad, Bd, poles, G0, M)
        elif method == "optimal":
            Q = np.eye(n) if Q is None else Q
            R = np.eye(m) if R is None else R
            res = optimal_pole_placement(Ad, Bd, poles, Q, R, G0_init=G0, M=M, discrete=True)
            L = res.L
            self.optimization = res
        elif method == "place":
            L = reference_gain(Ad, Bd, poles)
        elif method == "ackermann":
            L = ackermann_gain(Ad, Bd, poles)
        else:
            raise ParameterError(
                f"method = {method!r} is not one of "
                "['ackermann', 'optimal', 'parameterized', 'place']"
            )
        Mx = observer_gain(
            Ad, C @ Ad, observer_poles, method="place" if method == "place" else "parameterized"
        )
        super().__init__(Ad, Bd, C, D, L, Mx, action_scale=action_scale, name=name)
