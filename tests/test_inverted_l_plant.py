"""Inverted-L plant: calibration against the paper's natural frequencies and FE checks."""

import numpy as np
import pytest

from vibrogym.errors import ParameterError
from vibrogym.plants import inverted_l as il

# Kumar, Singh, Chandrawat, Table 3 / Table 4 (FE model of the paper), 100/100 mm limbs, Hz.
PAPER = {0.002: (29.14, 74.24, 362.04), 0.010: (16.70, 47.61, 266.85)}
# Required by the issue: within 15 %; our model meets 10 % (errors listed in the plant docs).
TOLERANCE = 0.10


@pytest.mark.parametrize("tip_mass", sorted(PAPER))
def test_natural_frequencies_match_paper(tip_mass):
    f = il.natural_frequencies(0.100, 0.100, tip_mass, n_modes=3)
    np.testing.assert_allclose(f, PAPER[tip_mass], rtol=TOLERANCE)


def test_mesh_converged_at_paper_mesh():
    coarse = il.modal_analysis(il.InvertedLParams(n_elements=12), 3).omega
    fine = il.modal_analysis(il.InvertedLParams(n_elements=60), 3).omega
    np.testing.assert_allclose(coarse, fine, rtol=1e-3)


def test_cantilever_limit_matches_euler_bernoulli():
    """Element check: a clamped steel strip of the paper's section, meshed with the same
    elements, gives the analytic first cantilever frequency (beta L = 1.8751)."""
    from vibrogym.plants.frame_fem import assemble

    L, n = 0.1, 20
    p = il.InvertedLParams()
    bare, _ = p.sections()
    nodes = np.column_stack([np.zeros(n + 1), np.linspace(0, L, n + 1)])
    K, M = assemble(nodes, [(i, i + 1) for i in range(n)], [bare] * n)
    w2 = np.linalg.eigvals(np.linalg.solve(M[3:, 3:], K[3:, 3:])).real
    f1 = np.sqrt(np.sort(w2)[0]) / (2 * np.pi)
    EA, EI, rhoA = bare
    exact = 1.8751**2 / L**2 * np.sqrt(EI / rhoA) / (2 * np.pi)
    assert f1 == pytest.approx(exact, rel=1e-4)


def test_payload_lowers_frequencies_monotonically():
    f = np.array([il.natural_frequencies(0.1, 0.1, m, 2) for m in il.GRID_TIP_MASS_KG])
    assert np.all(np.diff(f, axis=0) < 0)


def test_grid_has_160_systems_in_range():
    grid = il.paper_grid()
    assert len(grid) == 160 and len(set(grid)) == 160


def test_modal_model_orthonormal_and_gains():
    p = il.InvertedLParams()
    md = il.modal_analysis(p, 6)
    np.testing.assert_allclose(md.Phi.T @ md.fe.M @ md.Phi, np.eye(6), atol=1e-9)
    np.testing.assert_allclose(
        md.Phi.T @ md.fe.K @ md.Phi, np.diag(md.omega**2), rtol=1e-9, atol=1e-6 * md.omega[-1] ** 2
    )
    model = il.linear_model(p, 6)
    wn, zeta = model.natural_frequencies()
    np.testing.assert_allclose(wn, md.omega, rtol=1e-9)
    np.testing.assert_allclose(zeta, p.damping_ratio, rtol=1e-9)
    # A moment pair strains only its own span: the FE static actuator->sensor gain is zero
    # for these non-collocated patches. The static correction restores the FE static gains.
    static_fe = md.fe.Cs @ np.linalg.solve(md.fe.K, np.hstack([md.fe.Ba, md.fe.Bd]))
    np.testing.assert_allclose(static_fe[:, :2], 0.0, atol=1e-9)
    corrected = il.linear_model(p, 6, static_correction=True)
    np.testing.assert_allclose(
        corrected.frequency_response([0.0], "all")[0].real, static_fe, rtol=1e-8, atol=1e-9
    )


@pytest.mark.parametrize(
    "field,value", [("tip_mass", 0.5), ("vertical_length", 0.2), ("horizontal_length", 0.05)]
)
def test_invalid_parameters_name_field_and_range(field, value):
    with pytest.raises(ParameterError, match=rf"{field} = .* outside the allowed range"):
        il.InvertedLParams(**{field: value})


@pytest.mark.parametrize(
    "field, value", [("patch_gap", -0.001), ("pzt_poisson", 1.0), ("pzt_poisson", float("nan"))]
)
def test_inverted_l_params_reject_bad_gap_and_poisson(field, value):
    with pytest.raises(ParameterError, match=field):
        il.InvertedLParams(**{field: value})


def test_frequencies_fall_monotonically_with_either_limb_length():
    """Our Euler-Bernoulli frame: lengthening either limb lowers all three frequencies, at
    every payload of the grid (issue 19: the paper's Table 3 is reported non-monotonic in
    limb length, which this model cannot reproduce; see docs/inverted_l.md)."""
    for m in il.GRID_TIP_MASS_KG:
        F = np.array(
            [
                [il.natural_frequencies(v, h, m, 3) for h in il.GRID_HORIZONTAL_M]
                for v in il.GRID_VERTICAL_M
            ]
        )
        assert np.all(np.diff(F, axis=0) < 0) and np.all(np.diff(F, axis=1) < 0)
