"""Reference (exact) beam model: closed-form checks in the elastic limit, material, peaks.

Sources: static cantilever deflection ``w(L) = d L^3 / (3 EI)`` and, for the stepped beam,
the unit-load integrals ``int (L - x)^2 / EI(x) dx`` (tip force) and ``int_{x1}^{x2} (L - x)
kappa dx`` (constant patch curvature ``kappa = Theta u / EI_2``); uniform cantilever
frequencies from ``1 + cos(bL) cosh(bL) = 0`` (thesis eq. 5.33); peak layout from the thesis'
Fig. 5.6 (three peaks below about 300 rad/s).
"""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from vibrogym.errors import ParameterError
from vibrogym.plants.beam import (
    DEFAULT_PARAMS,
    BeamParams,
    fem_frequency_response,
    reference_frequency_response,
    reference_response,
    resonance_peaks,
)
from vibrogym.plants.beam.reduced import cantilever_roots
from vibrogym.plants.beam.reference import condition_numbers


def test_static_uniform_elastic_cantilever():
    # uniform elastic beam (patch thickness 0): w(L) = d L^3 / (3 EI), exact to round-off
    p = BeamParams(patch_thickness=0.0).elastic()
    EI = p.modulus_relaxed * p.host_inertia
    H = reference_frequency_response([0.0], p)[0]
    assert H[2, 1].real == pytest.approx(p.length**3 / (3 * EI), rel=1e-10)
    x = p.xs
    assert H[1, 1].real == pytest.approx(x**2 * (3 * p.length - x) / (6 * EI), rel=1e-10)
    assert abs(H[2, 1].imag) < 1e-12 * abs(H[2, 1].real)


def test_static_stepped_beam_matches_unit_load_integrals():
    p = DEFAULT_PARAMS.elastic()
    EI1, EI2, _ = p.bending_stiffness(0.0)[0].real
    L, x1, x2, xs = p.length, p.patch_start, p.patch_end, p.xs
    EIx = lambda x: EI2 if x1 <= x <= x2 else EI1  # noqa: E731
    tip_d = sum(
        quad(lambda x: (L - x) ** 2 / EIx(x), a, b)[0] for a, b in ((0, x1), (x1, x2), (x2, L))
    )
    kappa = p.actuator_moment / EI2
    tip_u = kappa * quad(lambda x: L - x, x1, x2)[0]
    H = reference_frequency_response([0.0], p)[0].real
    hs = p.surface_half_thickness(xs)
    assert H[2, 1] == pytest.approx(tip_d, rel=1e-10)
    assert H[2, 0] == pytest.approx(tip_u, rel=1e-10)
    assert H[0, 0] == pytest.approx(-hs * kappa, rel=1e-10)  # strain from the voltage
    assert H[0, 1] == pytest.approx(-hs * (L - xs) / EI2, rel=1e-10)  # from the tip force


def test_viscoelastic_static_limit_is_relaxed_elastic_beam():
    # At omega -> 0 the GSLS modulus relaxes to E_inf: same static gains as the elastic beam.
    H = reference_frequency_response([1e-9])[0]
    He = reference_frequency_response([0.0], DEFAULT_PARAMS.elastic())[0]
    np.testing.assert_allclose(H, He, rtol=1e-8)


@pytest.mark.parametrize("mode", [1, 2, 3, 4, 5, 15, 16, 17])
def test_uniform_elastic_resonances_match_frequency_equation(mode):
    # Undamped uniform beam: the tip receptance is real and 1/H crosses zero at each
    # resonance. Modes 15-17 lie at 7.3e3-9.2e3 rad/s: this also checks conditioning.
    p = BeamParams(patch_thickness=0.0).elastic()
    bl = cantilever_roots(mode)[-1]
    w_n = bl**2 / p.length**2 * np.sqrt(p.modulus_relaxed * p.host_inertia / p.mass_per_length()[0])
    inv = lambda w: 1.0 / reference_frequency_response([w], p)[0, 2, 1].real  # noqa: E731
    root = brentq(inv, 0.995 * w_n, 1.005 * w_n, xtol=1e-10 * w_n)
    assert root == pytest.approx(w_n, rel=1e-7)


def test_cantilever_roots_published_values():
    # Blevins, Formulas for Natural Frequency and Mode Shape (1979), table 8-1.
    np.testing.assert_allclose(
        cantilever_roots(4), [1.87510, 4.69409, 7.85476, 10.99554], atol=1e-5
    )


def test_gsls_material_is_pmma_like():
    # Issue 3: E' about 3.3-3.8 GPa and loss factor about 0.05 over 10-1000 rad/s.
    E = DEFAULT_PARAMS.host_modulus(np.geomspace(10, 1000, 50))
    assert np.all((E.real > 3.25e9) & (E.real < 3.8e9))
    eta = E.imag / E.real
    assert np.all((eta > 0.04) & (eta < 0.06))


def test_three_peaks_below_300_rad_s():
    # Thesis Fig. 5.6: the first three resonance peaks lie below about 300 rad/s.
    peaks = resonance_peaks(n_peaks=4)
    assert np.all(peaks[:3] < 300.0) and peaks[3] > 300.0
    # values of the default beam (0.2 mm patches on [5, 155] mm), cross-checked with an
    # independent 80-element FE solution (fem_frequency_response, 0.07 % grid): 18.08,
    # 106.47, 276.60 rad/s
    np.testing.assert_allclose(peaks[:3], [18.09, 106.49, 276.67], rtol=5e-3)


def test_well_conditioned_and_accurate_to_1e4_rad_s():
    w = np.geomspace(0.1, 1e4, 400)
    assert condition_numbers(w).max() < 1e6  # equilibrated; peaks ~2e4 at resonances
    # independent check at high frequency: a 200-element FE solution (complex modulus)
    wh = np.array([1500.0, 3300.0, 6100.0, 9900.0])
    R = reference_frequency_response(wh)
    F = fem_frequency_response(wh, n_elements=200)
    np.testing.assert_allclose(F, R, rtol=1e-2)


def test_public_api_and_errors():
    w = np.array([1.0, 15.0, 100.0])
    Gu, Gd = reference_response(w)
    H = reference_frequency_response(w)
    np.testing.assert_array_equal(Gu, H[:, 0, 0])
    np.testing.assert_array_equal(Gd, H[:, 0, 1])
    Hu, Hd = reference_response(w, output="deflection_tip")
    np.testing.assert_array_equal(Hd, H[:, 2, 1])
    with pytest.raises(ParameterError, match="output"):
        reference_response(w, output="velocity")
    with pytest.raises(ParameterError, match="omega"):
        reference_response([-1.0])
    with pytest.raises(ParameterError, match="patch_end"):
        BeamParams(patch_end=0.9)
    with pytest.raises(ParameterError, match="relaxation_times"):
        BeamParams(relaxation_times=(1.0,))
