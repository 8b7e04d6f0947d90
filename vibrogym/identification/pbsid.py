"""Predictor-based subspace identification (PBSID-opt) and an open-loop PO-MOESP baseline.

PBSID-opt (Chiuso 2007; Houtzager, van Wingerden, Verhaegen 2009), as used by Balini et al.
2010, sec. II (their eqs. 1-33), for the innovation model
``x[k+1] = A x[k] + B u[k] + K e[k]``, ``y[k] = C x[k] + D u[k] + e[k]``:

1. VARX Markov parameters ``Xi = [C K~, D]`` (``K~`` the predictor's extended
   controllability matrix, ``z = [u; y]``) from ``y[k] = Xi [z[k-p]; ...; z[k-1]; u[k]]``
   by Tikhonov-regularised least squares, the regularisation ``rho`` chosen by generalised
   cross-validation (computed from one SVD of the regressor, eq. 20).
2. ``Gamma K~`` built from the first block row ``C K~`` by shifting (eq. 27, ``A_K^p ~ 0``),
   SVD of ``(Gamma K~) Z`` (eq. 29), order ``n`` from the singular-value gap, state sequence
   ``X = Sigma_n^(1/2) V_n'`` (eq. 31).
3. ``[C, D]`` by least squares on the output equation (eq. 32), then ``[A, B, K]`` on the
   state equation with the residual ``E = Y - C X - D U`` (eq. 33).

Order rule (issue 19, :func:`stabilised_order`): the largest ``n <= n_max`` that is both a
*gap* of the singular values (``s_n / s_(n+1) > candidate_ratio``, default 1.5) and
*stabilised* across past horizons (the order-``n`` models identified with ``p`` and with
``0.6 p, 0.8 p, 1.2 p`` have the same poles: every pole of the ``p`` model lies within
``max_spread`` (default 0.15) of a pole of each other model, distances relative to
``max(|1 - z|, 0.05)``): a stabilisation diagram over ``p``. The plain gap rule of issue 4
(``rule="gap"``: largest ``n`` with ``s_n / s_(n+1) > gap_ratio = 2``) is kept; on the AMB it
loses the weakly excited amplifier pair (``s8 / s9`` 1.7-1.9 with 0.03 A white excitation:
order 6 in 8 of 8 runs) and, with ``p = 10``, once picked 19 from a chance gap in the noise
tail; the failure-rate table is in ``docs/amb.md``.

Closed loop: the regression uses only past ``z`` (and ``u[k]`` when ``D`` is estimated), so
it stays consistent with feedback as long as the loop has a delay or ``D = 0`` is assumed;
with a controller with direct feed-through (``u[k]`` depends on ``y[k]``, as the rig's
sampled PD) use ``feedthrough=False`` (the default: a current command does not reach the
gap instantly, so the sampled plant has ``D = 0``).

Scaling: each input and output channel is divided by its standard deviation before step 1
(so ``rho`` acts on comparable columns); the returned model is in the original units.

:func:`moesp` is the PO-MOESP open-loop method (Verhaegen 1994: LQ factorisation of
``[U_f; W_p; Y_f]``, past inputs and outputs as instruments, ``A`` from the shift invariance
of the observability matrix); with feedback its future inputs correlate with the noise and
the estimates are biased: the comparison in ``docs/amb.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, overload

import numpy as np
import scipy.linalg
import scipy.optimize

from vibrogym.errors import ParameterError, ShapeError, check_choice

__all__ = [
    "IdentifiedModel",
    "gcv_ridge",
    "horizons",
    "moesp",
    "pbsid_opt",
    "pole_spread",
    "select_order",
    "stabilised_order",
]


@dataclass(frozen=True)
class IdentifiedModel:
    """Discrete-time innovation model identified from data.

    ``x+ = A x + B u + K e``, ``y = C x + D u + e``.

    Attributes
    ----------
    A, B, C, D : ndarray
        The model matrices (in the data's units).
    K : ndarray or None
        The Kalman (innovation) gain; None when the method gives none (MOESP).
    dt : float
        Sample time (s).
    singular_values : ndarray
        The singular values the order was read from.
    order : int
        The model order.
    rho : float
        The ridge parameter chosen by generalised cross-validation (0: none).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    K: np.ndarray | None
    dt: float
    singular_values: np.ndarray
    order: int
    rho: float = 0.0

    def poles(self) -> np.ndarray:
        """Discrete poles (eigenvalues of ``A``)."""
        return np.linalg.eigvals(self.A)

    def continuous_poles(self) -> np.ndarray:
        """Continuous-time equivalents ``log(z) / dt`` (rad/s; complex log for negative z)."""
        return np.log(self.poles().astype(complex)) / self.dt

    def to_control(self):
        """``control.StateSpace`` (discrete, ``dt``) from ``u`` to ``y``."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, self.dt)


def _check_data(u, y) -> tuple[np.ndarray, np.ndarray]:
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    if y.ndim == 1:
        y = y[:, None]
    if u.ndim != 2 or y.ndim != 2 or u.shape[0] != y.shape[0]:
        raise ShapeError(
            f"u and y must be (N, r) and (N, l) with the same N, got {u.shape} and {y.shape}"
        )
    if not (np.isfinite(u).all() and np.isfinite(y).all()):
        raise ParameterError("u and y must be finite (found NaN or inf)")
    return u, y


def _block_past(z: np.ndarray, p: int) -> np.ndarray:
    """``(p m, N - p)`` matrix whose column ``j`` is ``[z[j]; ...; z[j+p-1]]`` (oldest first).

    Column ``j`` is the past window of sample ``k = j + p`` (``z[N-1]`` is not used).
    """
    N, m = z.shape
    cols = N - p
    idx = np.arange(p)[:, None] + np.arange(cols)[None, :]
    return z[idx].transpose(0, 2, 1).reshape(p * m, cols)


@overload
def gcv_ridge(
    Phi: np.ndarray, Y: np.ndarray, rho_grid=None, return_r: Literal[False] = False
) -> tuple[np.ndarray, float]: ...


@overload
def gcv_ridge(
    Phi: np.ndarray, Y: np.ndarray, rho_grid=None, *, return_r: Literal[True]
) -> tuple[np.ndarray, float, np.ndarray]: ...


@overload
def gcv_ridge(
    Phi: np.ndarray, Y: np.ndarray, rho_grid=None, return_r: bool = False
) -> tuple[np.ndarray, float] | tuple[np.ndarray, float, np.ndarray]: ...


def gcv_ridge(
    Phi: np.ndarray, Y: np.ndarray, rho_grid=None, return_r: bool = False
) -> tuple[np.ndarray, float] | tuple[np.ndarray, float, np.ndarray]:
    """Tikhonov-regularised LS ``min ||Y - Xi Phi||^2 + rho^2 ||Xi||^2`` with GCV for ``rho``.

    With ``Phi = U S V'`` the solution is ``Xi = Y V diag(s / (s^2 + rho^2)) U'`` and the
    GCV function ``N ||Y - Xi Phi||^2 / (N - sum s^2/(s^2 + rho^2))^2`` is minimised over
    ``log rho`` (grid search, then a bounded scalar refinement).

    Parameters
    ----------
    Phi : (d, N) array
        Regressor.
    Y : (l, N) array
        Regressand.
    rho_grid : array, optional
        Values of ``rho`` for the grid search (default: 33 log-spaced values from
        ``1e-8 s_max`` to ``s_max``, ``s_max`` the largest singular value of ``Phi``).
    return_r : bool
        Also return the triangular factor ``R11`` of ``Phi' = Q1 R11``.

    Returns
    -------
    Xi : (l, d) ndarray
    rho : float
    R11 : (d, d) ndarray
        Only with ``return_r``.
    """
    # One thin QR of [Phi' Y'] = Q [[R11, R12], [0, R22]] (cheap for N >> d), then the small
    # SVD R11' = U S W': Phi = U S (Q1 W)', the coordinates of Y along V = Q1 W are R12' W and
    # ||Y||^2 = ||R12||^2 + ||R22||^2.
    d, N = Phi.shape
    R = _triangular_factor(np.hstack([Phi.T, Y.T]))
    U, s, Wt = np.linalg.svd(R[:d, :d].T)
    b = R[:d, d:].T @ Wt.T  # (l, d)
    yy = float(np.sum(R[:, d:] ** 2))
    b2 = np.sum(b * b, axis=0)

    def gcv(log_rho):
        r2 = np.exp(2.0 * log_rho)
        f = s**2 / (s**2 + r2)
        res = yy - np.sum((2 * f - f * f) * b2)
        return N * max(res, 0.0) / (N - f.sum()) ** 2

    if rho_grid is None:
        smax = s[0] if s.size else 1.0
        rho_grid = smax * np.logspace(-8, 0, 33)
    logs = np.log(np.asarray(rho_grid, dtype=float))
    vals = np.array([gcv(v) for v in logs])
    k = int(np.argmin(vals))
    lo, hi = logs[max(k - 1, 0)], logs[min(k + 1, logs.size - 1)]
    if hi > lo:
        opt = scipy.optimize.minimize_scalar(gcv, bounds=(lo, hi), method="bounded")
        log_rho = float(opt.x) if opt.fun <= vals[k] else float(logs[k])
    else:
        log_rho = float(logs[k])
    rho = float(np.exp(log_rho))
    Xi = (b * (s / (s**2 + rho**2))) @ U.T
    return (Xi, rho, R[:d, :d]) if return_r else (Xi, rho)


def _triangular_factor(a: np.ndarray) -> np.ndarray:
    """``R`` of the thin QR decomposition ``a = Q R`` (``np.linalg.qr(a, mode="r")``)."""
    # numpy's stubs (2.4) give every mode the QRResult (Q, R) pair; mode "r" returns R alone
    return np.linalg.qr(a, mode="r")  # type: ignore[return-value]


def select_order(sv: np.ndarray, gap_ratio: float = 2.0, n_max: int | None = None) -> int:
    """Largest ``n <= n_max`` with ``sv[n-1] / sv[n] > gap_ratio`` (1 if there is none).

    Parameters
    ----------
    sv : array
        Singular values, descending.
    gap_ratio : float
        The ratio a gap must exceed.
    n_max : int, optional
        Largest order considered (default ``len(sv) - 1``).

    Returns
    -------
    int
    """
    sv = np.asarray(sv, dtype=float)
    n_max = sv.size - 1 if n_max is None else min(int(n_max), sv.size - 1)
    ratios = sv[:n_max] / np.maximum(sv[1 : n_max + 1], np.finfo(float).tiny)
    hits = np.flatnonzero(ratios > gap_ratio)
    return int(hits[-1] + 1) if hits.size else 1


def _scale(u, y):
    su = u.std(axis=0)
    sy = y.std(axis=0)
    if np.any(su == 0) or np.any(sy == 0):
        raise ParameterError("every input and output channel must vary (zero std found)")
    return su, sy


def _factor(u, y, p: int, f: int, feedthrough: bool) -> dict:
    """Steps 1-2 of PBSID-opt up to the SVD (everything that does not depend on the order)."""
    N, r = u.shape
    ell = y.shape[1]
    su, sy = _scale(u, y)
    us, ys = u / su, y / sy
    m = r + ell
    z = np.hstack([us, ys])
    Zp = _block_past(z, p)  # columns k = p..N-1: [z[k-p]; ...; z[k-1]]
    Y = ys[p:].T
    U = us[p:].T
    Phi = np.vstack([Zp, U]) if feedthrough else Zp
    Xi, rho, R11 = gcv_ridge(Phi, Y, return_r=True)
    CK = Xi[:, : p * m]
    D = Xi[:, p * m :] if feedthrough else np.zeros((ell, r))
    # eq. 27: block row i is [0 (i blocks), CK(:, 0:(p-i) m)]
    GK = np.zeros((f * ell, p * m))
    for i in range(f):
        GK[i * ell : (i + 1) * ell, i * m :] = CK[:, : (p - i) * m]
    # SVD of (Gamma K~) Z through the triangular factor of Zp' (the leading block of R11,
    # Zp Zp' = Rz' Rz): same left singular vectors and values
    Rz = R11[: p * m, : p * m]
    Us, sv, _ = np.linalg.svd(GK @ Rz.T, full_matrices=False)
    return {
        "Us": Us,
        "sv": sv,
        "GKZ": GK @ Zp,
        "Y": Y,
        "U": U,
        "D": D,
        "su": su,
        "sy": sy,
        "rho": rho,
        "feedthrough": feedthrough,
        "r": r,
    }


def _model(fac: dict, n: int, dt: float) -> IdentifiedModel:
    """Step 3 of PBSID-opt for order ``n``: ``X = S_n^(-1/2) U_n' (Gamma K~) Z`` (eq. 31),
    then the two least-squares problems (eqs. 32-33), back in physical units."""
    Us, sv, Y, U, r = fac["Us"], fac["sv"], fac["Y"], fac["U"], fac["r"]
    if not 1 <= n <= sv.size:
        raise ParameterError(f"order = {n} must be in [1, {sv.size}]")
    X = (Us[:, :n].T / np.sqrt(sv[:n])[:, None]) @ fac["GKZ"]  # (n, N - p), k = p..N-1
    D = fac["D"]
    if fac["feedthrough"]:
        CD = np.linalg.lstsq(np.vstack([X, U]).T, Y.T, rcond=None)[0].T
        C, D = CD[:, :n], CD[:, n:]
    else:
        C = np.linalg.lstsq(X.T, Y.T, rcond=None)[0].T
    E = Y - C @ X - D @ U
    reg = np.vstack([X[:, :-1], U[:, :-1], E[:, :-1]])
    ABK = np.linalg.lstsq(reg.T, X[:, 1:].T, rcond=None)[0].T
    A, B, K = ABK[:, :n], ABK[:, n : n + r], ABK[:, n + r :]
    su, sy = fac["su"], fac["sy"]
    return IdentifiedModel(
        A,
        B / su[None, :],
        C * sy[:, None],
        D * sy[:, None] / su[None, :],
        K / sy[None, :],
        float(dt),
        sv,
        n,
        fac["rho"],
    )


def pole_spread(reference, others) -> float:
    """Largest distance from a pole of ``reference`` to the nearest pole of any of ``others``.

    Distances in the z-plane relative to ``max(|1 - z|, 0.05)`` (about the relative error of
    the continuous pole for slow poles; absolute near ``z = 0``). 0 when all agree.

    Parameters
    ----------
    reference : array
        Discrete poles.
    others : iterable of array
        Discrete poles of the models compared with it.

    Returns
    -------
    float
    """
    worst = 0.0
    for z in np.asarray(reference):
        scale = max(abs(1.0 - z), 0.05)
        for other in others:
            worst = max(worst, float(np.min(np.abs(np.asarray(other) - z))) / scale)
    return worst


def horizons(p: int) -> list[int]:
    """The past horizons of the stabilisation diagram: ``0.6 p, 0.8 p, p, 1.2 p`` (rounded,
    distinct, at least 2), ``p`` first.

    Parameters
    ----------
    p : int
        The main past horizon.

    Returns
    -------
    list of int"""
    out = [int(p)]
    for k in (0.6, 0.8, 1.2):
        q = max(2, int(round(k * p)))
        if q not in out:
            out.append(q)
    return out


def stabilised_order(
    factors: list[dict], n_max: int = 20, candidate_ratio: float = 1.5, max_spread: float = 0.15
) -> tuple[int, dict[int, float]]:
    """Order by a gap of the singular values that is stable across past horizons.

    ``factors[0]`` is the decomposition for the main horizon ``p``, the others for the
    horizons of :func:`horizons`. Candidates are the ``n <= n_max`` with ``s_n / s_(n+1) >
    candidate_ratio`` in ``factors[0]``, largest first; the first whose order-``n`` models
    agree across the horizons (:func:`pole_spread` ``<= max_spread``) is returned. Falls
    back to the gap rule (:func:`select_order` with ``candidate_ratio``) if none does.

    Parameters
    ----------
    factors : list of dict
        The decompositions, the main horizon first.
    n_max : int
        Largest order considered.
    candidate_ratio : float
        Gap ratio of a candidate order.
    max_spread : float
        Largest :func:`pole_spread` of an accepted order.

    Returns
    -------
    n : int
    spreads : dict
        Candidate order -> its pole spread.
    """
    sv = factors[0]["sv"]
    n_max = min(int(n_max), sv.size - 1, *(f["sv"].size for f in factors))
    ratios = sv[:n_max] / np.maximum(sv[1 : n_max + 1], np.finfo(float).tiny)
    spreads = {}
    for n in (np.flatnonzero(ratios > candidate_ratio) + 1)[::-1]:
        poles = [np.linalg.eigvals(_model(f, int(n), 1.0).A) for f in factors]
        spreads[int(n)] = pole_spread(poles[0], poles[1:])
        if spreads[int(n)] <= max_spread:
            return int(n), spreads
    return select_order(sv, candidate_ratio, n_max), spreads


def pbsid_opt(
    u,
    y,
    p: int = 20,
    f: int | None = None,
    order: int | None = None,
    dt: float = 1.0,
    feedthrough: bool = False,
    gap_ratio: float = 2.0,
    n_max: int = 20,
    rule: str = "stabilised",
    candidate_ratio: float = 1.5,
    max_spread: float = 0.15,
) -> IdentifiedModel:
    """PBSID-opt identification from (closed-loop) data.

    Parameters
    ----------
    u : (N, r) inputs (means are removed here).
    y : (N, l) outputs (means are removed here).
    p, f : past and future window lengths (``f <= p``; default ``f = p``).
    order : model order, or None to select it by ``rule``.
    dt : sample time (s) stored in the model.
    feedthrough : estimate ``D`` (False: ``D = 0``, required with a feed-through controller).
    rule : ``"stabilised"`` (default, :func:`stabilised_order` with ``candidate_ratio``,
        ``max_spread`` over the horizons :func:`horizons` of ``p``, each with future window
        ``min(f, p_j)``) or ``"gap"`` (:func:`select_order` with ``gap_ratio``).
    gap_ratio, n_max, candidate_ratio, max_spread : order rule parameters.

    Returns
    -------
    IdentifiedModel with ``K`` the Kalman (innovation) gain and the singular values of
    ``(Gamma K~) Z``.
    """
    u, y = _check_data(u, y)
    check_choice("rule", rule, ("stabilised", "gap"))
    f = p if f is None else int(f)
    if not (isinstance(p, (int, np.integer)) and p >= 1 and 1 <= f <= p):
        raise ParameterError(f"windows p = {p!r}, f = {f!r} must satisfy 1 <= f <= p")
    N, r = u.shape
    ell = y.shape[1]
    ps = horizons(p) if (order is None and rule == "stabilised") else [int(p)]
    if N < 4 * max(ps) * (r + ell):
        raise ParameterError(
            f"N = {N} samples is too short for p = {max(ps)}: need at least "
            f"{4 * max(ps) * (r + ell)}"
        )
    u = u - u.mean(axis=0)
    y = y - y.mean(axis=0)
    factors = [_factor(u, y, q, min(f, q), feedthrough) for q in ps]
    sv = factors[0]["sv"]
    if order is not None:
        n = int(order)
    elif rule == "gap":
        n = select_order(sv, gap_ratio, n_max)
    else:
        n = stabilised_order(factors, n_max, candidate_ratio, max_spread)[0]
    if not 1 <= n <= min(f * ell, sv.size):
        raise ParameterError(f"order = {n} must be in [1, {min(f * ell, sv.size)}]")
    return _model(factors[0], n, dt)


def moesp(
    u,
    y,
    f: int = 20,
    order: int | None = None,
    dt: float = 1.0,
    feedthrough: bool = False,
    gap_ratio: float = 2.0,
    n_max: int = 20,
) -> IdentifiedModel:
    """PO-MOESP (open-loop subspace method) with past inputs/outputs as instruments.

    ``f`` is both the past and the future block size. ``A, C`` come from the shift
    invariance of the estimated observability matrix; ``B, D`` (and the initial state) from
    linear least squares on the output equation. Consistent for open-loop data with white
    measurement noise; biased with feedback (the future inputs correlate with the noise).

    Parameters
    ----------
    u : (N, r) inputs (means are removed here).
    y : (N, l) outputs (means are removed here).
    f : past and future block size.
    order : model order, or None to select it with :func:`select_order`.
    dt : sample time (s) stored in the model.
    feedthrough : estimate ``D`` (False: ``D = 0``).
    gap_ratio, n_max : parameters of :func:`select_order`.

    Returns
    -------
    IdentifiedModel
        With ``K = None``.
    """
    u, y = _check_data(u, y)
    u = u - u.mean(axis=0)
    y = y - y.mean(axis=0)
    su, sy = _scale(u, y)
    us, ys = u / su, y / sy
    N, r = us.shape
    ell = ys.shape[1]
    cols = N - 2 * f + 1
    if cols < 4 * f * (r + ell):
        raise ParameterError(f"N = {N} samples is too short for f = {f}")

    def hank(x, start):
        idx = start + np.arange(f)[:, None] + np.arange(cols)[None, :]
        return x[idx].transpose(0, 2, 1).reshape(f * x.shape[1], cols)

    Up, Uf = hank(us, 0), hank(us, f)
    Yp, Yf = hank(ys, 0), hank(ys, f)
    H = np.vstack([Uf, Up, Yp, Yf]) / np.sqrt(cols)
    R = _triangular_factor(H.T).T  # lower-triangular L of H = L Q
    a, b = f * r, f * r + f * (r + ell)
    L32 = R[b:, a:b]
    Us, sv, _ = np.linalg.svd(L32, full_matrices=False)
    n = select_order(sv, gap_ratio, n_max) if order is None else int(order)
    G = Us[:, :n] * np.sqrt(sv[:n])
    C = G[:ell]
    A = np.linalg.lstsq(G[:-ell], G[ell:], rcond=None)[0]
    # B, D from the Toeplitz relation Gperp' L31 L11^-1 = Gperp' T_f (Verhaegen & Dewilde
    # 1992), linear in (B, D) once A and C are known; no simulation of the (unstable) model.
    Mperp = Us[:, n:].T
    q = Mperp.shape[0]
    RHS = Mperp @ R[b:, :a] @ np.linalg.inv(R[:a, :a])
    powers = [np.eye(n)]
    for _ in range(f):
        powers.append(A @ powers[-1])
    Mi = [Mperp[:, i * ell : (i + 1) * ell] for i in range(f)]
    rows_B, rows_D, rhs = [], [], []
    for j in range(f):
        Nj = sum((Mi[i] @ C @ powers[i - j - 1] for i in range(j + 1, f)), np.zeros((q, n)))
        rows_B.append(np.kron(np.eye(r), Nj))
        rows_D.append(np.kron(np.eye(r), Mi[j]))
        rhs.append(RHS[:, j * r : (j + 1) * r].reshape(-1, order="F"))
    regs = [np.vstack(rows_B)] + ([np.vstack(rows_D)] if feedthrough else [])
    theta = np.linalg.lstsq(np.hstack(regs), np.concatenate(rhs), rcond=None)[0]
    B = theta[: n * r].reshape(n, r, order="F")
    D = theta[n * r :].reshape(ell, r, order="F") if feedthrough else np.zeros((ell, r))
    B = B / su[None, :]
    C = C * sy[:, None]
    D = D * sy[:, None] / su[None, :]
    return IdentifiedModel(A, B, C, D, None, float(dt), sv, n, 0.0)
