"""Excitation signals and down-sampling for identification experiments (scipy.signal).

* :func:`filtered_prbs`: a maximum-length pseudo-random binary sequence
  (``scipy.signal.max_len_seq``) passed through a Butterworth low-pass
  (``scipy.signal.butter``/``sosfilt``), as in Balini et al. 2010, sec. IV (PRBS low-passed at
  800 Hz at a 10 kHz sampling rate).
* :func:`fir_decimate`: a causal linear-phase FIR low-pass (``scipy.signal.firwin``) followed
  by keeping every ``factor``-th sample, in one polyphase pass (``scipy.signal.upfirdn``).
  Apply it to *both* inputs and outputs: the same causal filter on both keeps the
  input-output relation (it only delays both by ``(numtaps - 1) / 2`` fast samples), while
  plain sub-sampling aliases the response above the new Nyquist frequency (the issue-4 study
  found the rigid poles then come out complex).
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from vibrogym.errors import ParameterError, check_range

__all__ = ["filtered_prbs", "fir_decimate"]


def filtered_prbs(
    n_samples: int,
    fs: float,
    cutoff_hz: float,
    amplitude: float = 1.0,
    n_channels: int = 1,
    order: int = 4,
    seed: int = 0,
    nbits: int = 16,
) -> np.ndarray:
    """Low-pass filtered PRBS, ``(n_samples, n_channels)``.

    Parameters
    ----------
    n_samples : int, length.
    fs : float, sampling rate (Hz); one PRBS bit per sample.
    cutoff_hz : float, Butterworth corner (Hz), below ``fs / 2``.
    amplitude : float, the PRBS levels are ``+-amplitude`` before filtering.
    n_channels : int, independent channels (each a different cyclic shift of the sequence,
        with a random sign, both from ``seed``: mutually nearly uncorrelated).
    order : int, Butterworth order.
    seed : int, seeds the shifts, signs and the register state.
    nbits : int, shift-register length (period ``2**nbits - 1`` samples).

    Returns
    -------
    ndarray, shape (n_samples, n_channels)
    """
    if not isinstance(n_samples, (int, np.integer)) or n_samples < 1:
        raise ParameterError(f"n_samples = {n_samples!r} must be a positive integer")
    check_range("fs", fs, 1e-3, 1e9, "Hz")
    check_range("cutoff_hz", cutoff_hz, 1e-6, 0.4999 * fs, "Hz")
    if not isinstance(nbits, (int, np.integer)) or not 4 <= nbits <= 32:
        raise ParameterError(f"nbits = {nbits!r} must be an integer in [4, 32]")
    rng = np.random.default_rng(seed)
    state = rng.integers(0, 2, nbits)
    state[rng.integers(nbits)] = 1  # the register state must not be all zeros
    seq = scipy.signal.max_len_seq(nbits, state=state)[0].astype(float) * 2.0 - 1.0
    period = seq.size
    reps = int(np.ceil((n_samples + period) / period))
    long = np.tile(seq, reps)
    shifts = rng.integers(0, period, n_channels)
    signs = rng.choice([-1.0, 1.0], n_channels)
    raw = np.stack(
        [signs[c] * long[shifts[c] : shifts[c] + n_samples] for c in range(n_channels)], axis=1
    )
    sos = scipy.signal.butter(order, cutoff_hz, fs=fs, output="sos")
    return amplitude * scipy.signal.sosfilt(sos, raw, axis=0)


def fir_decimate(x, factor: int, numtaps: int | None = None, cutoff: float = 1.0) -> np.ndarray:
    """Causal FIR low-pass and down-sampling by ``factor`` along axis 0.

    Parameters
    ----------
    x : array_like, ``(N, ...)`` samples at the fast rate.
    factor : int, keep every ``factor``-th sample (>= 1).
    numtaps : int, FIR length (default ``20 factor + 1``, odd: linear phase).
    cutoff : float, pass-band edge as a fraction of the *new* Nyquist frequency (0-1).

    Returns
    -------
    ``(ceil(N / factor), ...)`` array; output sample ``j`` is the filtered signal at fast
    sample ``j * factor`` (the first ``numtaps // factor`` samples hold the filter's start-up
    transient: discard them).
    """
    if not isinstance(factor, (int, np.integer)) or factor < 1:
        raise ParameterError(f"factor = {factor!r} must be a positive integer")
    check_range("cutoff", cutoff, 0.05, 1.0)
    x = np.asarray(x, dtype=float)
    if factor == 1:
        return x.copy()
    numtaps = 20 * factor + 1 if numtaps is None else int(numtaps)
    if numtaps < 3:
        raise ParameterError(f"numtaps = {numtaps!r} must be >= 3")
    taps = scipy.signal.firwin(numtaps, cutoff / factor)
    y = scipy.signal.upfirdn(taps, x, up=1, down=factor, axis=0)
    return y[: -(-x.shape[0] // factor)]
