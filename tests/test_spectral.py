"""Tests of natural-frequency estimation from the PSD (vibrogym.identification.spectral)."""

import numpy as np
import pytest

from vibrogym.errors import ParameterError
from vibrogym.identification.spectral import (
    apparent_frequency,
    estimate_natural_frequencies,
    schroeder_multisine,
)
from vibrogym.plants import inverted_l as plant


def _simulate(params, n, seed, noise_v=0.02, dt=0.005, impulse=True):
    """The 2-mode modal model (eq. 4) after a tip impulse (1e-3 N s at sample 10, as in the
    env's scenarios) or driven by a random tip force (0.05 N), with sensor noise."""
    dm = plant.linear_model(params, 2).discretize(dt)
    rng = np.random.default_rng(seed)
    x = np.zeros(dm.Ad.shape[0])
    y = np.empty((n, 2))
    for k in range(n):
        y[k] = dm.C @ x + noise_v * rng.standard_normal(2)
        f = (1e-3 / dt if k == 10 else 0.0) if impulse else 0.05 * rng.standard_normal()
        x = dm.Ad @ x + dm.Ed[:, 0] * f
    return y


@pytest.mark.parametrize("tip_mass", [0.002, 0.010, 0.020])
def test_first_two_modes_within_2_percent_from_noisy_data(tip_mass):
    """Issue 6: f1, f2 from the PSD within 2 % of the model's natural frequencies
    (reference: modal_analysis of the same plant, an independent eigenvalue computation)."""
    p = plant.InvertedLParams(tip_mass=tip_mass)
    true = plant.modal_analysis(p, 2).omega / (2 * np.pi)
    for seed in range(3):
        est = estimate_natural_frequencies(_simulate(p, 512, seed), 200.0, 2, (5.0, 100.0))
        assert est.found
        np.testing.assert_allclose(est.frequencies, true, rtol=0.02)
        assert np.all(est.prominence > 20.0)


def test_random_excitation_with_welch_averaging():
    """Stationary random forcing: 4096 samples, Welch segments of 1024 (7 averages)."""
    p = plant.InvertedLParams(tip_mass=0.010)
    true = plant.modal_analysis(p, 2).omega / (2 * np.pi)
    est = estimate_natural_frequencies(
        _simulate(p, 4096, 0, impulse=False), 200.0, 2, (5.0, 100.0), nperseg=1024
    )
    np.testing.assert_allclose(est.frequencies, true, rtol=0.02)


def test_pure_tone_interpolation_beats_the_bin_spacing():
    """A sinusoid between bins: the parabolic vertex lands within 0.1 bin (bin = fs/nfft)."""
    fs, n = 200.0, 512
    t = np.arange(n) / fs
    f0 = 23.37
    y = np.sin(2 * np.pi * f0 * t) + 0.5 * np.sin(2 * np.pi * 61.9 * t)
    est = estimate_natural_frequencies(y, fs, 2, nfft=n)
    assert est.frequencies[0] == pytest.approx(f0, abs=0.1 * fs / n)
    assert est.frequencies[1] == pytest.approx(61.9, abs=0.1 * fs / n)


def test_apparent_frequency_folds_about_nyquist():
    # 327.6 Hz sampled at 200 Hz shows at 400 - 327.6 = 72.4 Hz; 108 Hz at 92 Hz.
    np.testing.assert_allclose(apparent_frequency([27.2, 108.0, 327.6], 200.0), [27.2, 92.0, 72.4])


def test_noise_only_has_low_prominence_and_errors_name_the_parameter():
    rng = np.random.default_rng(1)
    est = estimate_natural_frequencies(rng.standard_normal((512, 2)), 200.0, 2)
    assert np.max(est.prominence) < 20.0
    with pytest.raises(ParameterError, match="f_range"):
        estimate_natural_frequencies(rng.standard_normal(512), 200.0, 2, (10.0, 150.0))


def test_schroeder_multisine_low_crest_factor_and_peak():
    u = schroeder_multisine(1024, 200.0, (2.0, 99.0), 20.0, 2, period=1024)
    assert np.abs(u).max() == pytest.approx(20.0)
    crest = np.abs(u[:, 0]).max() / np.sqrt(np.mean(u[:, 0] ** 2))
    assert crest < 2.0  # Schroeder phases: ~1.4-1.7; random phases typically 3-4
