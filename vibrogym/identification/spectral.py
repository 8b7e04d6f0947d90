"""Natural-frequency estimation from the power spectral density of measured signals.

Kumar, Singh & Chandrawat (inverted-L paper, sec. 4 and 5.2) classify the structure online by
its first two natural frequencies, read from the power spectral density (PSD) of a sensor
signal over the last ``R`` samples. This module does that step:

1. PSD by Welch's method (:func:`scipy.signal.welch`, Hann window, 50 % overlap,
   zero-padded to ``nfft``), summed over the selected channels;
2. peak picking with :func:`scipy.signal.find_peaks` inside a frequency range, keeping the
   ``n_peaks`` most prominent peaks, reported in increasing frequency;
3. sub-bin refinement by fitting a parabola through the log-PSD at the peak bin and its two
   neighbours (the vertex of the parabola; exact for a Gaussian-shaped peak, and the
   standard estimator for a Hann-windowed spectral line, error well below a bin).

A sampled signal only shows frequencies up to the Nyquist frequency ``fs / 2``; a mode above
it appears folded (:func:`apparent_frequency`). The inverted-L at 200 Hz has such modes
(the third mode always, the second for the shortest limbs with light payloads), so the
offline tables are built on apparent frequencies too.

:func:`schroeder_multisine` builds the low-crest-factor identification excitation of the
paper (sec. 5.1: a multisine of about +-20 V "with minimum crest factor"), with Schroeder's
phases (Schroeder, IEEE Trans. Inf. Theory 16, 1970).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from vibrogym.errors import ParameterError, ShapeError, check_range

__all__ = [
    "PeakEstimate",
    "apparent_frequency",
    "estimate_natural_frequencies",
    "schroeder_multisine",
]


@dataclass(frozen=True)
class PeakEstimate:
    """Result of :func:`estimate_natural_frequencies`.

    Attributes
    ----------
    frequencies : (n_peaks,) estimated natural frequencies (Hz), increasing; NaN where
        fewer peaks were found.
    prominence : (n_peaks,) peak height over the median PSD in the search range (ratio),
        a signal-to-noise measure; NaN where no peak.
    f, psd : the PSD (Hz, unit^2/Hz summed over channels) the peaks were read from.
    """

    frequencies: np.ndarray
    prominence: np.ndarray
    f: np.ndarray
    psd: np.ndarray

    @property
    def found(self) -> bool:
        """True when all requested peaks were found."""
        return bool(np.all(np.isfinite(self.frequencies)))


def apparent_frequency(f, fs):
    """Frequency (Hz) at which a sinusoid of frequency ``f`` shows in samples taken at ``fs``.

    Folding about multiples of the Nyquist frequency: ``|f - fs * round(f / fs)|``.

    Parameters
    ----------
    f : float or array
        The true frequency (Hz).
    fs : float
        The sampling rate (Hz).

    Returns
    -------
    float or ndarray
        In ``[0, fs / 2]`` (Hz).
    """
    f = np.asarray(f, dtype=float)
    fs = check_range("fs", fs, 1e-12, np.inf, "Hz")
    return np.abs(f - fs * np.round(f / fs))


def _parabolic_vertex(logp: np.ndarray, i: int) -> float:
    """Offset (bins, in [-0.5, 0.5]) of the vertex of the parabola through logp[i-1:i+2]."""
    if i <= 0 or i >= logp.size - 1:
        return 0.0
    a, b, c = logp[i - 1], logp[i], logp[i + 1]
    den = a - 2 * b + c
    if den >= 0 or not np.isfinite(den):
        return 0.0
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))


def estimate_natural_frequencies(
    y,
    fs,
    n_peaks: int = 2,
    f_range=None,
    *,
    channels=None,
    nperseg: int | None = None,
    nfft: int | None = None,
    min_separation_hz: float = 2.0,
) -> PeakEstimate:
    """Estimate the ``n_peaks`` dominant natural frequencies from the PSD of ``y``.

    Parameters
    ----------
    y : array_like, shape (T,) or (T, p)
        Sampled response (any unit), at least 16 samples.
    fs : float
        Sample rate (Hz).
    n_peaks : int
        Number of frequencies to return (the most prominent peaks), >= 1.
    f_range : (f_low, f_high), optional
        Search range (Hz), within (0, fs/2]; default (0, fs/2).
    channels : sequence of int, optional
        Columns of ``y`` whose PSDs are summed (default: all).
    nperseg : int, optional
        Welch segment length (default: ``T``, one Hann-windowed segment, the finest
        resolution; a shorter segment averages more and resolves less).
    nfft : int, optional
        FFT length, >= nperseg (default ``4 * nperseg``: zero padding for peak picking).
    min_separation_hz : float
        Smallest distance between two reported peaks (Hz).

    Returns
    -------
    PeakEstimate
    """
    a = np.asarray(y, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 16:
        raise ShapeError(f"y must have shape (T,) or (T, p) with T >= 16, got {np.shape(y)}")
    if not np.all(np.isfinite(a)):
        raise ParameterError("y contains NaN or inf")
    fs = check_range("fs", fs, 1e-12, np.inf, "Hz")
    n_peaks = int(check_range("n_peaks", n_peaks, 1, 64))
    if channels is not None:
        cols = np.atleast_1d(np.asarray(channels, dtype=int))
        if cols.size == 0 or cols.min() < 0 or cols.max() >= a.shape[1]:
            raise ParameterError(f"channels = {channels!r} must index columns 0..{a.shape[1] - 1}")
        a = a[:, cols]
    T = a.shape[0]
    nperseg = T if nperseg is None else int(check_range("nperseg", nperseg, 16, T))
    nfft = 4 * nperseg if nfft is None else int(check_range("nfft", nfft, nperseg, 2**22))
    f, P = scipy.signal.welch(
        a, fs, window="hann", nperseg=nperseg, nfft=nfft, detrend="constant", axis=0
    )
    psd = P.sum(axis=1)
    lo, hi = (0.0, fs / 2) if f_range is None else (float(f_range[0]), float(f_range[1]))
    check_range("f_range[0]", lo, 0.0, fs / 2, "Hz")
    check_range("f_range[1]", hi, lo, fs / 2, "Hz")
    sel = np.flatnonzero((f >= lo) & (f <= hi))
    freqs = np.full(n_peaks, np.nan)
    prom = np.full(n_peaks, np.nan)
    if sel.size >= 3 and np.any(psd[sel] > 0):
        df = f[1] - f[0]
        floor = max(float(np.median(psd[sel])), np.finfo(float).tiny)
        distance = max(
            1, int(round(check_range("min_separation_hz", min_separation_hz, 0.0, fs, "Hz") / df))
        )
        peaks, props = scipy.signal.find_peaks(psd[sel], distance=distance, prominence=0.0)
        if peaks.size:
            order = np.argsort(props["prominences"])[::-1][:n_peaks]
            best = np.sort(peaks[order])
            logp = np.log(np.maximum(psd, np.finfo(float).tiny))
            k = best.size
            for j, i in enumerate(best):
                idx = sel[i]
                freqs[j] = f[idx] + _parabolic_vertex(logp, idx) * df
                prom[j] = psd[idx] / floor
            freqs[k:], prom[k:] = np.nan, np.nan
    return PeakEstimate(freqs, prom, f, psd)


def schroeder_multisine(
    n_samples: int,
    fs: float,
    f_band,
    amplitude: float,
    n_channels: int = 1,
    period: int | None = None,
) -> np.ndarray:
    """Periodic multisine with Schroeder phases, scaled to peak ``amplitude``.

    Equal-amplitude lines at ``k fs / period`` for all ``k`` with frequencies inside
    ``f_band`` (Hz), phases ``phi_k = -pi k (k - 1) / K`` (low crest factor). Channel ``c``
    uses the same lines with its sequence shifted by ``c * period / n_channels`` samples, so
    the channels are uncorrelated over a period.

    Parameters
    ----------
    n_samples : int
        Length (the period repeats).
    fs : float
        Sampling rate (Hz).
    f_band : (float, float)
        Lowest and highest line frequency (Hz), the highest at most ``fs / 2``.
    amplitude : float
        Peak value of each channel.
    n_channels : int
        Number of channels.
    period : int, optional
        Samples per period (default 256): the line spacing is ``fs / period``.

    Returns
    -------
    ndarray, shape (n_samples, n_channels)
    """
    n_samples = int(check_range("n_samples", n_samples, 1, 10**9))
    fs = check_range("fs", fs, 1e-12, np.inf, "Hz")
    period = 256 if period is None else int(check_range("period", period, 8, 10**7))
    lo, hi = float(f_band[0]), float(f_band[1])
    check_range("f_band[1]", hi, lo, fs / 2, "Hz")
    amplitude = check_range("amplitude", amplitude, 0.0, np.inf)
    n_channels = int(check_range("n_channels", n_channels, 1, 1024))
    k = np.arange(1, period // 2)
    k = k[(k * fs / period >= lo) & (k * fs / period <= hi)]
    if k.size == 0:
        raise ParameterError(f"f_band = {f_band!r} Hz holds no line of spacing {fs / period:g} Hz")
    phases = -np.pi * np.arange(1, k.size + 1) * np.arange(k.size) / k.size
    t = np.arange(period)
    one = np.cos(2 * np.pi * np.outer(t, k) / period + phases).sum(axis=1)
    one *= amplitude / max(np.abs(one).max(), np.finfo(float).tiny)
    out = np.empty((n_samples, n_channels))
    idx = np.arange(n_samples)
    for c in range(n_channels):
        out[:, c] = one[(idx + c * period // max(n_channels, 1)) % period]
    return out
