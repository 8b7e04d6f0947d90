"""GSLS finite-element model: convergence to the reference, residualization, sampling.

Issue 3 tolerance: with the default mesh (20 Hermite elements, nodes at 0, x1, x2, L), the
first five resonance peaks within 2 % of the reference's and the magnitude within 1 dB on
1-500 rad/s away from anti-resonances (frequencies within 3 % of a local minimum of the
reference magnitude are excluded).
"""

import numpy as np
import pytest
from scipy.signal import argrelmin, find_peaks

from vibrogym.errors import ParameterError
from vibrogym.plants.beam import (
    fem_frequency_response,
    fem_model,
    reference_frequency_response,
    simulation_model,
)
from vibrogym.plants.beam.fem import mesh, residualize
from vibrogym.plants.beam.params import DEFAULT_PARAMS

W_BAND = np.geomspace(1.0, 500.0, 300)
W_PEAKS = np.geomspace(5.0, 1200.0, 2500)  # 0.2 % grid


@pytest.fixture(scope="module")
def ref_band():
    return reference_frequency_response(W_BAND)


@pytest.fixture(scope="module")
def ref_peaks():
    return reference_frequency_response(W_PEAKS)


def _peaks(H):
    return W_PEAKS[find_peaks(np.abs(H[:, 0, 1]))[0][:5]]


def _db_error_away_from_antiresonances(H, R, rel=0.03):
    worst = 0.0
    for o in range(R.shape[1]):
        for j in range(R.shape[2]):
            keep = np.ones(W_BAND.size, bool)
            for i in argrelmin(np.abs(R[:, o, j]))[0]:
                keep &= np.abs(W_BAND / W_BAND[i] - 1) > rel
            e = np.abs(20 * np.log10(np.abs(H[keep, o, j] / R[keep, o, j])))
            worst = max(worst, e.max())
    return worst


def test_default_mesh_converged(ref_band, ref_peaks):
    ref = _peaks(ref_peaks)
    assert ref.size == 5
    np.testing.assert_allclose(_peaks(fem_frequency_response(W_PEAKS)), ref, rtol=0.02)
    assert _db_error_away_from_antiresonances(fem_frequency_response(W_BAND), ref_band) < 1.0


def test_refinement_converges(ref_band):
    errs = [
        np.abs(fem_frequency_response(W_BAND, n_elements=n) / ref_band - 1).max()
        for n in (10, 20, 40)
    ]
    assert errs[0] > errs[1] > errs[2]  # monotone, ~ h^4
    assert errs[2] < 2e-3


def test_internal_variable_state_space_equals_complex_modulus_fe():
    # eliminating the GSLS internal fields at each frequency gives the complex-modulus FE
    w = np.array([0.5, 14.9, 95.0, 300.0, 2000.0])
    H = fem_model(n_elements=10).frequency_response(w, "all")
    np.testing.assert_allclose(H, fem_frequency_response(w, n_elements=10), rtol=1e-6)


def test_full_model_is_stiff_and_nearly_undamped_at_high_frequency():
    wn, zeta = fem_model(n_elements=10).natural_frequencies()
    osc = zeta < 0.5
    assert wn[osc].max() > 1e5
    assert zeta[osc & (wn > 1e5)].max() < 0.002  # branches relaxed: almost undamped


def test_simulation_model_matches_reference(ref_band, ref_peaks):
    sim = simulation_model()
    assert sim.n_states == 20
    np.testing.assert_allclose(
        _peaks(sim.frequency_response(W_PEAKS, "all")), _peaks(ref_peaks), rtol=0.02
    )
    assert _db_error_away_from_antiresonances(sim.frequency_response(W_BAND, "all"), ref_band) < 1.0
    # DC gain kept (static residualization and matchdc balanced residualization)
    G0 = sim.D - sim.C @ np.linalg.solve(sim.A, sim.B)
    F0 = sim.F - sim.C @ np.linalg.solve(sim.A, sim.E)
    R0 = reference_frequency_response([0.0])[0].real
    np.testing.assert_allclose(np.hstack([G0, F0]), R0, rtol=1e-6)
    assert np.all(sim.poles().real < 0)


def test_sampled_simulation_model_does_not_alias(ref_band):
    # At 1 kHz the residualized model keeps every oscillatory mode below Nyquist and its
    # ZOH-sampled strain response stays within 1 dB; the full model's stiff modes alias.
    dt = 1e-3
    sim = simulation_model()
    assert np.abs(sim.poles().imag).max() < np.pi / dt

    def sampled_strain(model, omega=W_BAND):
        d = model.discretize(dt)
        n = d.Ad.shape[0]
        Bd = np.hstack([d.Bd, d.Ed])
        Dd = np.hstack([d.D, d.F])[:1]
        return np.stack(
            [
                d.C[:1] @ np.linalg.solve(np.exp(1j * w * dt) * np.eye(n) - d.Ad, Bd) + Dd
                for w in omega
            ]
        )

    assert _db_error_away_from_antiresonances(sampled_strain(sim), ref_band[:, :1]) < 1.0
    # the full default model sampled as it is: its stiff modes alias into the band
    upper = W_BAND > 300.0
    err = 20 * np.log10(
        np.abs(sampled_strain(fem_model(), W_BAND[upper])[:, 0, 0] / ref_band[upper, 0, 0])
    )
    assert np.abs(err).max() > 2.0


def test_residualize_keeps_dc_and_slow_modes():
    full = fem_model(n_elements=10)
    red = residualize(full, 2500.0)
    assert np.abs(red.poles()).max() < 2500.0
    slow = full.poles()[np.abs(full.poles()) < 2500.0]
    kept = red.poles()
    assert kept.size == slow.size
    dist = np.abs(kept[:, None] - slow[None, :]).min(axis=1)
    assert np.all(dist < 2e-4 * np.abs(kept))  # eigvals of the stiff full A: ~eps ||A||
    dc = lambda m: (  # noqa: E731
        np.hstack([m.D, m.F]) - m.C @ np.linalg.solve(m.A, np.hstack([m.B, m.E]))
    )
    np.testing.assert_allclose(dc(red), dc(full), rtol=1e-8)


def test_to_control_inputs_and_outputs():
    sys = simulation_model().to_control()
    assert sys.ninputs == 2 and sys.noutputs == 3
    assert sys.input_labels == ["voltage", "tip_force"]
    assert sys.output_labels[0] == "strain"


def test_mesh_and_errors():
    nodes = mesh(DEFAULT_PARAMS, 20)
    assert nodes.size == 21
    for x in DEFAULT_PARAMS.breakpoints:
        assert np.min(np.abs(nodes - x)) < 1e-15
    with pytest.raises(ParameterError, match="n_elements"):
        mesh(DEFAULT_PARAMS, 2)
    with pytest.raises(ParameterError, match="omega_cut"):
        residualize(fem_model(n_elements=4), -1.0)
    with pytest.raises(ParameterError, match="order"):
        simulation_model(order=1)
