"""Order-6 design models of the beam against the reference model.

Thesis ch. 5.3.2: Model 1 (Method 1) "shows a very high accuracy for frequencies up to
300 rad/s"; Model 2 (Method 2) fits worse, its first resonance is exact by construction and
"the second and third resonance peaks are slightly misplaced"; ch. 5.3.1: the subspace model
shows "a good fit", the ad-hoc fit being better. Tolerances below are those measured for the
default beam with some margin (docs/beam.md holds the table).
"""

import numpy as np
import pytest

from vibrogym.errors import ParameterError
from vibrogym.plants.beam import (
    DESIGN_MODELS,
    design_model,
    fit_errors,
    reference_frequency_response,
    resonance_peaks,
)


@pytest.fixture(scope="module")
def errors():
    return {name: fit_errors(design_model(name)) for name in DESIGN_MODELS}


@pytest.mark.parametrize("name", DESIGN_MODELS)
def test_structure(name):
    m = design_model(name)
    assert m.n_states == 6 and m.n_inputs == 1 and m.n_disturbances == 1
    assert m.output_names[0] == "strain" and m.n_outputs == 3
    assert np.all(m.poles().real < 0)
    wn, zeta = m.natural_frequencies()
    assert np.count_nonzero((zeta > 0) & (zeta < 0.1)) == 3  # three lightly damped modes
    assert abs(m.D[0, 0]) > 1e-7  # the voltage-to-strain feedthrough is kept
    sys = m.to_control()
    assert sys.ninputs == 2 and sys.noutputs == 3


def test_method1_high_accuracy_up_to_300(errors):
    e = errors["method1"]
    assert e["G_u"]["rel_l2"] < 0.03 and e["G_d"]["rel_l2"] < 0.03
    # measured 2.25 dB, at the deep G_u anti-resonance next to the second peak (124 rad/s,
    # -17 dB re static; the order-6 fit places it 1 % off); 0.3 dB at the three peaks
    assert e["G_u"]["max_db"] < 2.5
    assert np.all(np.abs(e["peak_error_pct"]) < 0.5)


def test_method1_more_accurate_than_method2(errors):
    for channel in ("G_u", "G_d"):
        assert errors["method1"][channel]["rel_l2"] < 0.5 * errors["method2"][channel]["rel_l2"]


def test_method2_first_peak_exact_higher_peaks_misplaced(errors):
    e = np.abs(errors["method2"]["peak_error_pct"])
    assert e[0] < 0.05
    # measured 6.5 and 14.7 %: the 150 mm stiff patch pair makes the beam far from
    # homogeneous (the thesis: "slightly misplaced"; docs/beam.md discusses the difference)
    assert 3.0 < e[1] < 10.0 and 8.0 < e[2] < 20.0


def test_method2_static_gains_match_reference():
    m = design_model("method2")
    G0 = np.hstack([m.D, m.F]) - m.C @ np.linalg.solve(m.A, np.hstack([m.B, m.E]))
    R0 = reference_frequency_response([0.0])[0].real
    np.testing.assert_allclose(G0[0], R0[0], rtol=1e-9)  # strain: matched exactly


def test_subspace_good_fit(errors):
    e = errors["subspace"]
    assert np.all(np.abs(e["peak_error_pct"]) < 1.0)
    # measured 0.45 and 0.22: the unweighted fit (up to its 350 rad/s Nyquist frequency, all
    # six channels at once) misses the deep G_u anti-resonances (124 and 316 rad/s) and is
    # 8.6 dB off on G_u near the third peak; G_d within 2.5 dB
    assert e["G_u"]["rel_l2"] < 0.5 and e["G_d"]["rel_l2"] < 0.3
    assert e["G_d"]["max_db"] < 3.0
    assert errors["method1"]["G_d"]["rel_l2"] < e["G_d"]["rel_l2"]  # ad-hoc fit is better


def test_deflection_outputs_follow_the_reference():
    # the deflection outputs share poles and inputs with the strain fit. At the first
    # resonance (where the deflection lives), measured [w(xs), tip] errors: Method 1 0.15 /
    # 0.01 dB; Method 2 2.0 / 0.7 dB (its homogeneous mode shape is off near the stiff
    # patches); subspace 1.0 / 0.9 dB.
    w1 = resonance_peaks(n_peaks=1)
    R = reference_frequency_response(w1)[0, 1:, 1]
    limits = {"method1": (0.5, 0.5), "method2": (3.0, 1.0), "subspace": (2.5, 2.5)}
    err = {}
    for name in DESIGN_MODELS:
        H = design_model(name).frequency_response(w1, "d")[0, 1:, 0]
        err[name] = np.abs(20 * np.log10(np.abs(H / R)))
        assert np.all(err[name] < limits[name]), name
    # the homogeneous-beam shape misses the deflection at xs, the fitted model does not
    assert err["method2"][0] > 1.5 > err["method1"][0]


def test_unknown_name():
    with pytest.raises(ParameterError, match="name"):
        design_model("method3")
