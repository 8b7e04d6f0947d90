"""Frequency-domain subspace identification (McKelvey, Akcay & Ljung 1996, Algorithm 1).

T. McKelvey, H. Akcay, L. Ljung, "Subspace-based multivariable system identification from
frequency response data", *IEEE Trans. Automatic Control* 41(7), 960-979, 1996. Given the
frequency response ``G_k`` of a discrete-time system at the ``M + 1`` equidistant frequencies
``omega_k = pi k / M`` (``k = 0..M``, from 0 to the Nyquist frequency), the algorithm

1. extends the data to the full circle, ``G_{2M-k} = conj(G_k)``, and takes the inverse DFT,
   ``h_i = (1 / 2M) sum_k G_k exp(j 2 pi i k / 2M)`` (the Markov parameters ``C A^{i-1} B``
   aliased by ``(I - A^{2M})^{-1}``, which leaves the shift structure intact);
2. forms the ``q x r`` block Hankel matrix of ``h_1 .. h_{q+r-1}`` and its SVD; the ``n``
   leading left singular vectors ``U_s`` span the extended observability matrix;
3. takes ``C`` as the first block row of ``U_s`` and ``A`` from the shift equation
   ``(J_1 U_s) A = J_2 U_s`` by least squares;
4. with ``A, C`` fixed, finds the real ``B, D`` by linear least squares on
   ``G_k = D + C (e^{j omega_k} I - A)^{-1} B`` (real and imaginary parts stacked).

The method is consistent for noisy data and exact for noise-free data of an order-``n``
system with ``2M > q + r``. Hand-written (no maintained Python implementation exists;
``scipy`` and ``python-control`` have no frequency-domain subspace method).
:func:`inverse_zoh` and :func:`inverse_tustin` convert the result to continuous time.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from vibrogym.errors import ParameterError, ShapeError

__all__ = ["frequency_subspace", "inverse_tustin", "inverse_zoh"]


def frequency_subspace(
    G, order: int, block_rows: int | None = None, return_singular_values: bool = False
):
    """Identify a discrete-time state-space model from equidistant frequency samples.

    Parameters
    ----------
    G : array_like, complex, shape (M + 1, p, m)
        Frequency response at ``omega_k = pi k / M`` rad/sample, ``k = 0..M`` (DC to
        Nyquist). A (M + 1,) array is taken as SISO.
    order : int
        Model order ``n`` (1 <= n < block_rows * p).
    block_rows : int, optional
        Block rows ``q`` of the Hankel matrix (default ``min(M, max(2 n, 10))``); the
        Hankel matrix has ``r = min(2M - q, max(q, 4 n))`` block columns (``q + r <= 2M``).
    return_singular_values : bool
        Also return the singular values of the Hankel matrix (order selection).

    Returns
    -------
    A, B, C, D : ndarray
        Real matrices of ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``.
    sv : ndarray, optional
        Hankel singular values (with ``return_singular_values``).
    """
    G = np.asarray(G, dtype=complex)
    if G.ndim == 1:
        G = G[:, None, None]
    if G.ndim != 3:
        raise ShapeError(f"G must have shape (M + 1, p, m), got {G.shape}")
    M = G.shape[0] - 1
    p, m = G.shape[1:]
    if not isinstance(order, (int, np.integer)) or order < 1:
        raise ParameterError(f"order = {order!r} must be a positive integer")
    q = min(M, max(2 * order, 10)) if block_rows is None else int(block_rows)
    if q * p <= order or q < 2 or q > 2 * M - 1:
        raise ParameterError(
            f"block_rows = {q} gives q p = {q * p} Hankel rows; need q p > order = {order} "
            f"and 2 <= q < 2M = {2 * M}"
        )
    r = min(2 * M - q, max(q, 4 * order))
    if M < order:
        raise ParameterError(f"{M + 1} frequency samples are too few for order {order}")
    full = np.concatenate([G, np.conj(G[-2:0:-1])], axis=0)  # 2M samples on the circle
    h = np.fft.ifft(full, axis=0).real  # h_i, i = 0..2M-1 (ifft includes 1/2M)
    H = np.empty((q * p, r * m))
    for i in range(q):
        for j in range(r):
            H[i * p : (i + 1) * p, j * m : (j + 1) * m] = h[1 + i + j]
    U, sv, _ = np.linalg.svd(H, full_matrices=False)
    Us = U[:, :order]
    C = Us[:p]
    A = np.linalg.lstsq(Us[:-p], Us[p:], rcond=None)[0]
    B, D = _fit_bd(A, C, G, np.exp(1j * np.pi * np.arange(M + 1) / M))
    out = (A, B, C, D)
    return out + (sv,) if return_singular_values else out


def _fit_bd(A, C, G, z):
    """Real ``B, D`` minimising ``sum_k |G_k - D - C (z_k I - A)^{-1} B|^2``."""
    n, p, m = A.shape[0], C.shape[0], G.shape[2]
    eye = np.eye(n)
    # Phi[k] = C (z_k I - A)^{-1}, (K, p, n)
    Phi = np.stack([np.linalg.solve((zk * eye - A).T, C.T).T for zk in z])
    # vec over (p, m): G_k = Phi_k B + D ; unknowns B (n, m), D (p, m) column by column
    reg = np.concatenate([Phi, np.broadcast_to(np.eye(p), (z.size, p, p))], axis=2)
    reg = reg.reshape(-1, n + p)
    R = np.vstack([reg.real, reg.imag])
    rhs = G.reshape(-1, m)
    Y = np.vstack([rhs.real, rhs.imag])
    theta = np.linalg.lstsq(R, Y, rcond=None)[0]
    return theta[:n], theta[n:]


def inverse_zoh(A, B, dt: float):
    """Continuous ``(Ac, Bc)`` whose zero-order-hold sampling at ``dt`` gives ``(A, B)``.

    Principal matrix logarithm of ``[[A, B], [0, I]]``.

    Parameters
    ----------
    A : (n, n) array
        Discrete state matrix.
    B : (n, m) array
        Discrete input matrix.
    dt : float
        Sample time (s).

    Returns
    -------
    Ac : (n, n) ndarray
    Bc : (n, m) ndarray

    Raises
    ------
    ParameterError
        ``A`` has eigenvalues on the closed negative real axis (no real logarithm).
    """
    n, m = B.shape
    ev = np.linalg.eigvals(A)
    if np.any((np.abs(ev.imag) < 1e-12) & (ev.real <= 0)):
        raise ParameterError("A has an eigenvalue on the negative real axis: no inverse ZOH")
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A
    big[:n, n:] = B
    big[n:, n:] = np.eye(m)
    L = scipy.linalg.logm(big).real / dt
    return L[:n, :n], L[:n, n:]


def inverse_tustin(A, B, C, D, dt: float):
    """Continuous model whose bilinear (Tustin) discretization at ``dt`` is ``(A, B, C, D)``.

    With ``s = (2/dt) (z - 1)/(z + 1)`` the continuous response at ``w_c = (2/dt)
    tan(w dt / 2)`` equals the discrete one at ``w``.

    Parameters
    ----------
    A, B, C, D : array
        The discrete model (``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)``).
    dt : float
        Sample time (s).

    Returns
    -------
    Ac, Bc, Cc, Dc : ndarray
        The continuous model, same shapes.
    """
    n = A.shape[0]
    IpA = np.eye(n) + A
    if np.linalg.cond(IpA) > 1e12:
        raise ParameterError("A has an eigenvalue at z = -1: no inverse Tustin transform")
    inv = np.linalg.inv(IpA)
    Ac = (2.0 / dt) * inv @ (A - np.eye(n))
    Bc = (2.0 / np.sqrt(dt)) * inv @ B
    Cc = (2.0 / np.sqrt(dt)) * C @ inv
    Dc = D - C @ inv @ B
    return Ac, Bc, Cc, Dc
