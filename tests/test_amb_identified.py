"""H-infinity on the PBSID-identified AMB model (vibrogym.baselines.amb_identified): the
identified model against the first-principles linearization, the balanced truncation against
an independent square-root truncation, gramians and its error bound, both designs on the full 16-state
linearization (python-control) and on the nonlinear env."""

import control
import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg

import vibrogym
from vibrogym import baselines
from vibrogym.baselines.amb_identified import design_identified_hinf, identified_plane, reduce_model
from vibrogym.plants.amb import AMBParams, linear_model, plane_linear_model

DT = 1 / 2500
CLEARANCE = AMBParams().touchdown_clearance


@pytest.fixture(scope="module")
def ident():
    return identified_plane(AMBParams())


def _unstable(poles):
    return np.sort(poles[poles.real > 0].real)


def test_identified_rigid_poles_match_the_linearization(ident):
    """PBSID-opt order 8 (6 000 samples): the two unstable rigid poles of each plane within
    0.5 % of the linearization's (docs/amb.md: 0.1-0.3 % with 10 000 samples; measured
    0.04-0.3 % here), the bending pair within 0.1 %."""
    for plane, G in ident.items():
        got = np.linalg.eigvals(np.asarray(G.A))
        true = np.linalg.eigvals(plane_linear_model(plane).A)
        np.testing.assert_allclose(_unstable(got), _unstable(true), rtol=5e-3)
        wb = lambda p: np.abs(p[np.argmax(p.imag)])  # noqa: E731
        assert wb(got) == pytest.approx(wb(true), rel=1e-3)


def _additive_split(G):
    """``G - D = G_s + G_u``: stable and unstable subsystems by an ordered real Schur form
    ``[[A11, A12], [0, A22]]`` and the Sylvester decoupling ``A11 X - X A22 + A12 = 0``
    (state map ``[[I, X], [0, I]]``: ``B_s = B1 - X B2``, ``C_u = C2 + C1 X``); computed here
    with scipy, independently of slycot's AB09MD. Returns ``((A, B, C) stable, (A, B, C)
    unstable)``."""
    A, B, C = (np.asarray(x) for x in (G.A, G.B, G.C))
    T, Z, ns = scipy.linalg.schur(A, output="real", sort="lhp")
    Bt, Ct = Z.T @ B, C @ Z
    A11, A12, A22 = T[:ns, :ns], T[:ns, ns:], T[ns:, ns:]
    X = scipy.linalg.solve_sylvester(A11, -A22, -A12)  # A11 X - X A22 = -A12
    return ((A11, Bt[:ns] - X @ Bt[ns:], Ct[:, :ns]), (A22, Bt[ns:], Ct[:, ns:] + Ct[:, :ns] @ X))


def _gramians(A, B, C):
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    Q = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
    return (P + P.T) / 2, (Q + Q.T) / 2


def _square_root_truncation(A, B, C, r):
    """Balanced truncation of a stable ``(A, B, C)`` to ``r`` states by the square-root
    method (Laub, Heath, Paige & Ward 1987): Cholesky factors ``P = Lp Lp'``, ``Q = Lq Lq'``,
    SVD ``Lq' Lp = U S V'``, projections ``W' = S_r^-1/2 U_r' Lq'``, ``V = Lp V_r S_r^-1/2``.
    Returns ``(Ar, Br, Cr, hankel singular values)``."""
    P, Q = _gramians(A, B, C)
    Lp, Lq = np.linalg.cholesky(P), np.linalg.cholesky(Q)
    U, s, Vt = np.linalg.svd(Lq.T @ Lp)
    S = np.diag(s[:r] ** -0.5)
    Wt, V = S @ U[:, :r].T @ Lq.T, Lp @ Vt[:r].T @ S
    return Wt @ A @ V, Wt @ B, C @ V, s


def _response(sys_, w):
    return np.array([sys_(1j * x) for x in w])


def test_balanced_truncation_equals_an_independent_square_root_truncation(ident):
    """Order 8 -> 4 (python-control ``balred``, ``method="truncate"``): equal to the
    square-root balanced truncation of the stable part (computed here with scipy) plus the
    unstable part kept as it is, on a 500-point grid 1-1e5 rad/s (relative to the peak
    response, 1e-9: both are exact algorithms on a 6-state stable part with well separated
    Hankel values; measured 6e-14). The additive split itself reproduces ``G`` (1e-10)."""
    w = np.geomspace(1.0, 1e5, 500)
    for G in ident.values():
        (As, Bs, Cs), (Au, Bu, Cu) = _additive_split(G)
        D = np.asarray(G.D)
        parts = control.parallel(control.ss(As, Bs, Cs, D), control.ss(Au, Bu, Cu, 0))
        full = _response(G, w)
        scale = np.abs(full).max()
        assert np.abs(_response(parts, w) - full).max() <= 1e-10 * scale
        Ar, Br, Cr, _ = _square_root_truncation(As, Bs, Cs, 4 - Au.shape[0])
        mine = control.parallel(control.ss(Ar, Br, Cr, D), control.ss(Au, Bu, Cu, 0))
        Gr = reduce_model(G, 4)
        got = _response(Gr, w)
        assert np.abs(got - _response(mine, w)).max() <= 1e-9 * np.abs(got).max()


def test_balanced_truncation_keeps_the_unstable_poles_and_meets_its_error_bound(ident):
    """Order 8 -> 4: the unstable rigid poles are kept (rel. 1e-8), and the additive error
    obeys the balanced-truncation bound ||G - G_r||_inf <= 2 sum of the neglected Hankel
    singular values of the stable part (Glover 1984; Hankel values from the gramians solved
    here with scipy), checked on a 2 000-point grid; the Hankel values agree with
    python-control's hsvd of the stable part (rel. 1e-6)."""
    for G in ident.values():
        Gr = reduce_model(G, 4)
        assert Gr.nstates == 4
        np.testing.assert_allclose(
            _unstable(np.linalg.eigvals(np.asarray(Gr.A))),
            _unstable(np.linalg.eigvals(np.asarray(G.A))),
            rtol=1e-8,
        )
        (As, Bs, Cs), (Au, _, _) = _additive_split(G)
        P, Q = _gramians(As, Bs, Cs)
        hsv = np.sort(np.sqrt(np.abs(np.linalg.eigvals(P @ Q))))[::-1]
        np.testing.assert_allclose(hsv, control.hsvd(control.ss(As, Bs, Cs, 0)), rtol=1e-6)
        bound = 2 * hsv[4 - Au.shape[0] :].sum()
        w = np.geomspace(1.0, 1e5, 2000)
        err = np.array([np.linalg.svd(G(1j * x) - Gr(1j * x), compute_uv=False)[0] for x in w])
        assert err.max() <= bound * (1 + 1e-6)
        assert err.max() >= 0.05 * bound  # the bound is not vacuous here


@pytest.mark.parametrize("kind", ["full", "reduced"])
def test_design_on_the_identified_model_is_stable_on_the_rotor(ident, kind):
    """The discrete controller of each design with the full 16-state first-principles
    linearization (bending mode, amplifiers, gyroscopics; ZOH at 2.5 kHz; python-control
    feedback, u = K y): stable at 0 and 6000 rpm (measured |z| 0.99806 full, 0.99553
    reduced; the rigid-model design 0.99674). The robust-stability part ||W_u K S||_inf on
    the design model is below gamma (< 1 here), checked on a grid."""
    out = design_identified_hinf(AMBParams(), DT, kind)
    for speed in (0.0, 6000.0):
        d = linear_model(speed).discretize(DT)
        loop = control.feedback(control.ss(d.Ad, d.Bd, d.C, d.D, DT), out["K"], sign=+1)
        assert np.abs(loop.poles()).max() < 0.999
    w = np.geomspace(1.0, np.pi / DT, 800)
    for plane, design in out["designs"].items():
        assert design.gamma < 1.0
        G, Wu = out["models"][plane], out["weights"][plane]
        ks = []
        for x in w:
            Gw, Kw = G(1j * x), design.K(1j * x)
            ks.append(
                abs(Wu(1j * x))
                * np.linalg.svd(Kw @ np.linalg.inv(np.eye(2) + Gw @ Kw), compute_uv=False)[0]
            )
        assert max(ks) <= design.gamma * (1 + 1e-6)


@pytest.mark.parametrize("name", ["hinf_identified", "hinf_identified_reduced"])
def test_registered_designs_levitate_an_unbalance_episode(name):
    """1 s at 6000 rpm, internal controller off, seed 0: no touchdown, gaps well inside the
    clearance (measured 6.7 um full, 7.0 um reduced; ``hinf`` 8.1 um)."""
    env = gym.make("vibrogym/AMBSpindle-v1", internal_controller=False, scenario="unbalance")
    ep = vibrogym.rollout(env, baselines.make(name, env), seed=0)
    assert not ep.terminated and ep.lengths == 2500
    assert np.abs(ep.infos["gap_true"]).max() < 0.1 * CLEARANCE
    assert np.abs(ep.infos["current_command"]).max() < 0.5
