"""Finite-element time-domain model of the viscoelastic beam (what the env simulates).

Discretization
--------------
* Cubic Hermite Euler-Bernoulli elements (2 DOF per node: ``w``, ``w'``), consistent mass;
  the element matrices are those of :func:`vibrogym.plants.frame_fem.element_matrices`
  (bending block). Nodes at ``0, x1, x2, L``; elements spread over the three segments in
  proportion to their length (at least one in ``[0, x1]`` and two on the patches). The
  clamp removes the two DOF at ``x = 0``.
* GSLS material in the time domain with internal variables (e.g. Johnson, Tessler & Dambach,
  *J. Eng. Mater. Technol.* 1997, "anelastic displacement fields"): branch ``k`` of the
  host (spring ``dE_k`` in series with a dashpot ``dE_k tau_k``) carries the stress
  ``dE_k (eps - eps_k)`` with ``tau_k d(eps_k)/dt + eps_k = eps``. The internal strain field
  ``eps_k = -z w_k''`` is discretized with the same shape functions, one internal nodal
  vector ``q_k`` per branch, giving

  .. math::

      M \\ddot q + K_\\infty q + \\sum_k K_k (q - q_k) = b_u u + b_d d, \\qquad
      \\tau_k \\dot q_k = q - q_k,

  with ``K_inf`` the stiffness of ``E_inf I_host`` plus the elastic patches and ``K_k`` that
  of ``dE_k I_host``. Eliminating ``q_k`` at frequency ``omega`` gives exactly the FE
  discretization of the complex-modulus problem of :mod:`~vibrogym.plants.beam.reference`,
  so the model converges to the reference response as the mesh is refined.
* Inputs: the patch moment ``Theta u`` enters as equal and opposite nodal moments at ``x1``
  and ``x2``; the tip force ``d`` on the tip displacement. Outputs: strain ``-(h/2) w''``
  at ``xs`` (from the curvature of the element holding ``xs``), ``w(xs)`` and ``w(L)``.

State ``x = [q, dq/dt, q_1, ..., q_K]``: ``(2 + K) * 2 * n_elements`` states (200 for the
default 20 elements and three branches).

Stiff modes and sampling
------------------------
The full model has element modes up to ~7e5 rad/s that are almost undamped, since all GSLS
branches act elastically far above their relaxation rates (the modulus saturates at
``E_inf + sum dE_k``): an artefact of the discretized material model. Sampled at 1 kHz they
alias into the control band. :func:`residualize` therefore splits the dynamics with an ordered real Schur
form and a Sylvester equation into the part with ``|lambda| < omega_cut`` and the rest, and
replaces the fast part by its DC gain (a feedthrough: static residualization, so the static
gains are kept exactly). :func:`simulation_model` then applies a balanced residualization
(python-control ``balred(..., method="matchdc")``) on input/output-scaled channels down to
a small order; see ``docs/beam.md`` for the numbers.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.linalg

from vibrogym.errors import ParameterError
from vibrogym.plants.beam.params import DEFAULT_PARAMS, BeamParams
from vibrogym.plants.beam.reference import INPUT_NAMES, OUTPUT_NAMES
from vibrogym.plants.frame_fem import element_matrices
from vibrogym.plants.linear import LinearModel

_BEND = [1, 2, 4, 5]  # bending DOF of a frame element


def mesh(params: BeamParams, n_elements: int) -> np.ndarray:
    """Node coordinates (m): nodes at ``0, x1, x2, L``, ``n_elements`` elements in all."""
    if not isinstance(n_elements, (int, np.integer)) or not 4 <= n_elements <= 2000:
        raise ParameterError(f"n_elements = {n_elements!r} must be an integer in [4, 2000]")
    edges = params.breakpoints
    lengths = np.diff(edges)
    counts = np.maximum(np.round(n_elements * lengths / params.length).astype(int), [1, 2, 1])
    counts[2] = n_elements - counts[0] - counts[1]
    if counts[2] < 1:
        raise ParameterError(f"n_elements = {n_elements} is too small for this patch layout")
    parts = [np.linspace(edges[j], edges[j + 1], counts[j] + 1)[:-1] for j in range(3)]
    return np.concatenate(parts + [edges[3:]])


def _shape(xi: float, le: float, n_deriv: int) -> np.ndarray:
    """Hermite shape functions (or their 2nd derivative) at local ``xi`` in [0, le]."""
    s = xi / le
    if n_deriv == 0:
        return np.array(
            [
                1 - 3 * s**2 + 2 * s**3,
                le * (s - 2 * s**2 + s**3),
                3 * s**2 - 2 * s**3,
                le * (-(s**2) + s**3),
            ]
        )
    return np.array([-6 + 12 * s, le * (-4 + 6 * s), 6 - 12 * s, le * (-2 + 6 * s)]) / le**2


@lru_cache(maxsize=32)
def fem_matrices(params: BeamParams = DEFAULT_PARAMS, n_elements: int = 20) -> dict:
    """Assembled FE matrices (clamp DOF removed).

    Returns
    -------
    dict with ``M`` (mass), ``K_host`` (host stiffness per unit modulus, m^4 scale:
    ``int I_host N''^T N''``), ``K_patch`` (elastic patch stiffness), ``b_u`` (nodal load per
    volt), ``b_d`` (per newton of tip force), ``c`` ((3, ndof) output rows: strain,
    ``w(xs)``, ``w(L)``) and ``nodes``.
    """
    nodes = mesh(params, n_elements)
    ndof = 2 * nodes.size
    M = np.zeros((ndof, ndof))
    Kh = np.zeros((ndof, ndof))
    Kp = np.zeros((ndof, ndof))
    rhoA = params.mass_per_length()
    x1, x2 = params.patch_start, params.patch_end
    for e in range(nodes.size - 1):
        le = nodes[e + 1] - nodes[e]
        on_patch = x1 - 1e-12 <= 0.5 * (nodes[e] + nodes[e + 1]) <= x2 + 1e-12
        dofs = slice(2 * e, 2 * e + 4)
        kh, me = element_matrices(le, 0.0, params.host_inertia, rhoA[1 if on_patch else 0], 0.0)
        M[dofs, dofs] += me[np.ix_(_BEND, _BEND)]
        Kh[dofs, dofs] += kh[np.ix_(_BEND, _BEND)]
        if on_patch:
            kp, _ = element_matrices(le, 0.0, params.patch_stiffness, 0.0, 0.0)
            Kp[dofs, dofs] += kp[np.ix_(_BEND, _BEND)]
    i1 = int(np.argmin(np.abs(nodes - x1)))
    i2 = int(np.argmin(np.abs(nodes - x2)))
    b_u = np.zeros(ndof)
    b_u[2 * i2 + 1] += params.actuator_moment
    b_u[2 * i1 + 1] -= params.actuator_moment
    b_d = np.zeros(ndof)
    b_d[2 * (nodes.size - 1)] = 1.0
    xs = params.xs
    e = min(int(np.searchsorted(nodes, xs, side="right")) - 1, nodes.size - 2)
    le = nodes[e + 1] - nodes[e]
    c = np.zeros((3, ndof))
    c[0, 2 * e : 2 * e + 4] = -params.surface_half_thickness(xs) * _shape(xs - nodes[e], le, 2)
    c[1, 2 * e : 2 * e + 4] = _shape(xs - nodes[e], le, 0)
    c[2, 2 * (nodes.size - 1)] = 1.0
    keep = slice(2, ndof)
    out = dict(
        M=M[keep, keep],
        K_host=Kh[keep, keep],
        K_patch=Kp[keep, keep],
        b_u=b_u[keep],
        b_d=b_d[keep],
        c=c[:, keep],
        nodes=nodes,
    )
    for v in out.values():
        v.setflags(write=False)
    return out


def fem_frequency_response(
    omega, params: BeamParams | None = None, n_elements: int = 20
) -> np.ndarray:
    """FE response with the complex modulus, by direct solves: shape ``(k, 3, 2)``.

    Solves ``(E(i w) K_host + K_patch - w^2 M) q = [b_u, b_d]`` at each frequency (the
    frequency-domain form of the state-space model of :func:`fem_model`).
    """
    p = DEFAULT_PARAMS if params is None else params
    m = fem_matrices(p, n_elements)
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    E = np.atleast_1d(p.host_modulus(w))
    Z = (E[:, None, None] * m["K_host"] + m["K_patch"]) - (w**2)[:, None, None] * m["M"]
    q = np.linalg.solve(Z, np.stack([m["b_u"], m["b_d"]], axis=1)[None])
    return np.einsum("on,knm->kom", m["c"], q)


def fem_model(params: BeamParams | None = None, n_elements: int = 20) -> LinearModel:
    """Full GSLS finite-element state-space model (see the module docstring).

    Returns
    -------
    LinearModel
        Input ``u`` (V), disturbance ``d`` (N), outputs ``[strain, w(xs), w(L)]``.
    """
    p = DEFAULT_PARAMS if params is None else params
    m = fem_matrices(p, n_elements)
    n = m["M"].shape[0]
    nb = len(p.modulus_increments)
    Minv = np.linalg.inv(m["M"])
    Kinf = p.modulus_relaxed * m["K_host"] + m["K_patch"]
    Ksum = Kinf + sum(p.modulus_increments) * m["K_host"]
    N = (2 + nb) * n
    A = np.zeros((N, N))
    A[:n, n : 2 * n] = np.eye(n)
    A[n : 2 * n, :n] = -Minv @ Ksum
    for k, (dE, tau) in enumerate(zip(p.modulus_increments, p.relaxation_times)):
        blk = slice((2 + k) * n, (3 + k) * n)
        A[n : 2 * n, blk] = dE * Minv @ m["K_host"]
        A[blk, :n] = np.eye(n) / tau
        A[blk, blk] = -np.eye(n) / tau
    B = np.zeros((N, 1))
    B[n : 2 * n, 0] = Minv @ m["b_u"]
    E = np.zeros((N, 1))
    E[n : 2 * n, 0] = Minv @ m["b_d"]
    C = np.zeros((3, N))
    C[:, :n] = m["c"]
    return LinearModel(
        A,
        B,
        C,
        E=E,
        input_names=INPUT_NAMES[:1],
        disturbance_names=INPUT_NAMES[1:],
        output_names=OUTPUT_NAMES,
    )


def residualize(model: LinearModel, omega_cut: float) -> LinearModel:
    """Replace the modes with ``|lambda| >= omega_cut`` (rad/s) by their static gain.

    After a diagonal balancing of ``A`` (``scipy.linalg.matrix_balance``), an ordered real
    Schur form puts the slow eigenvalues first, a Sylvester equation
    decouples the two blocks, and the fast block ``(A_f, B_f, C_f)`` becomes the feedthrough
    ``-C_f A_f^{-1} B_f``, so the DC gain is kept exactly (singular perturbation).
    """
    if not np.isfinite(omega_cut) or omega_cut <= 0:
        raise ParameterError(f"omega_cut = {omega_cut!r} rad/s must be positive")
    # diagonal balancing first: the raw A spans 1e0..1e13 (stiffness / mass), and without
    # it the Schur/Sylvester steps lose ~1e-3 of the DC gain
    _, (scale, _) = scipy.linalg.matrix_balance(model.A, permute=False, separate=True)
    A = model.A * scale[None, :] / scale[:, None]
    Bfull = np.hstack([model.B, model.E]) / scale[:, None]
    Cb = model.C * scale[None, :]
    Dfull = np.hstack([model.D, model.F])
    T, Z, ns = scipy.linalg.schur(
        A, output="real", sort=lambda re, im: np.hypot(re, im) < omega_cut
    )
    T11, T12, T22 = T[:ns, :ns], T[:ns, ns:], T[ns:, ns:]
    X = scipy.linalg.solve_sylvester(T11, -T22, -T12)
    Bt = Z.T @ Bfull
    Ct = Cb @ Z
    Bs = Bt[:ns] - X @ Bt[ns:]
    Bf = Bt[ns:]
    Cs = Ct[:, :ns]
    Cf = Ct[:, :ns] @ X + Ct[:, ns:]
    Dnew = Dfull - Cf @ np.linalg.solve(T22, Bf)
    m = model.n_inputs
    return LinearModel(
        T11,
        Bs[:, :m],
        Cs,
        Dnew[:, :m],
        Bs[:, m:],
        Dnew[:, m:],
        model.input_names,
        model.disturbance_names,
        model.output_names,
    )


def balanced_residualization(model: LinearModel, order: int) -> LinearModel:
    """Balanced residualization (DC gain kept) to ``order`` states.

    python-control ``balred(..., method="matchdc")`` (SLICOT ``ab09nd``) on the channels
    scaled to unit static gain (each output row and input column), so that strain (1e-7) and
    deflections (1e-2) weigh alike; the scaling is undone afterwards.
    """
    import control

    Bfull = np.hstack([model.B, model.E])
    Dfull = np.hstack([model.D, model.F])
    G0 = np.abs(Dfull - model.C @ np.linalg.solve(model.A, Bfull))
    si = 1.0 / G0.max(axis=0)
    so = 1.0 / (G0 * si).max(axis=1)
    scaled = control.ss(model.A, Bfull * si, model.C * so[:, None], Dfull * so[:, None] * si)
    red = control.balred(scaled, order, method="matchdc")
    B = red.B / si
    C = red.C / so[:, None]
    D = red.D / so[:, None] / si
    m = model.n_inputs
    return LinearModel(
        red.A,
        B[:, :m],
        C,
        D[:, :m],
        B[:, m:],
        D[:, m:],
        model.input_names,
        model.disturbance_names,
        model.output_names,
    )


@lru_cache(maxsize=8)
def _simulation_model(
    params: BeamParams, n_elements: int, omega_cut: float, order: int | None
) -> LinearModel:
    model = residualize(fem_model(params, n_elements), omega_cut)
    if order is not None and order < model.n_states:
        model = balanced_residualization(model, order)
    for name in ("A", "B", "C", "D", "E", "F"):
        getattr(model, name).setflags(write=False)
    return model


def simulation_model(
    params: BeamParams | None = None,
    n_elements: int = 20,
    omega_cut: float = 2500.0,
    order: int | None = 20,
) -> LinearModel:
    """The converged time-domain model the env simulates.

    The GSLS finite-element model (:func:`fem_model`, ``n_elements`` elements), its modes
    with ``|lambda| >= omega_cut`` residualized into a feedthrough (:func:`residualize`;
    2500 rad/s keeps every oscillatory mode below the 3142 rad/s Nyquist frequency of a
    1 kHz control rate, so sampling aliases nothing), then a balanced residualization to
    ``order`` states (``None`` skips it). Cached; the arrays are read-only.

    Returns
    -------
    LinearModel
        Input ``u`` (V), disturbance ``d`` (N, tip force), outputs ``[strain, w(xs) (m),
        w(L) (m)]``. ``.to_control()`` gives a ``control.StateSpace`` with inputs
        ``[u, d]``.
    """
    p = DEFAULT_PARAMS if params is None else params
    if order is not None and (not isinstance(order, (int, np.integer)) or order < 2):
        raise ParameterError(f"order = {order!r} must be an integer >= 2 or None")
    return _simulation_model(p, int(n_elements), float(omega_cut), order)
