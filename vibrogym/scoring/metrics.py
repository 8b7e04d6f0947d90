"""Performance metrics of one episode, computed from sampled signals.

Every function takes plain arrays and the sample rate ``fs`` (Hz) and knows nothing about
envs or controllers, so the same definitions score classical baselines, learned agents and
measured laboratory data. Conventions shared by all functions:

* A signal ``y`` has shape ``(T,)`` (one channel) or ``(T, p)`` (``p`` channels, time along
  axis 0). Sample ``k`` is taken at time ``t_k = k / fs`` (the first sample at t = 0).
* ``start_time`` (s) is the end of the excitation: analysis starts at the first sample with
  ``t_k >= start_time``.
* A diverged episode (samples that are inf or NaN) never raises: settling time is
  ``math.inf`` ("did not settle") and spectral metrics of that channel are NaN.

Definitions (the digest's section 4 and the inverted-L paper's reporting, made precise):

settling time
    Time after the excitation ends until the response envelope stays within ``band`` times
    its initial peak; see :func:`settling_time`. ``math.inf`` means "did not settle".
modal amplitude
    ``20 log10`` of the sinusoidal amplitude equivalent to the largest spectral peak within
    ``rel_band`` of a natural frequency; see :func:`modal_amplitude_db`.
modal attenuation
    Open-loop minus closed-loop modal amplitude (dB), from the same excitation and noise
    seed; positive means the controller reduces the mode; see :func:`modal_attenuation`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import TypedDict

import numpy as np
import scipy.fft
import scipy.signal

from vibrogym.errors import ParameterError, ShapeError, check_choice, check_range

__all__ = [
    "actuator_stats",
    "closed_loop_stable",
    "envelope",
    "episode_metrics",
    "lq_cost",
    "modal_amplitude_db",
    "modal_attenuation",
    "peak",
    "rms",
    "settling_time",
    "stability_margins",
]


# --------------------------------------------------------------------------- helpers
def _as_signal(name: str, y, allow_nonfinite: bool = True) -> np.ndarray:
    """Return ``y`` as a float array of shape (T, p); raise ShapeError otherwise."""
    a = np.asarray(y, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ShapeError(f"{name} must have shape (T,) or (T, p) with T >= 1, got {np.shape(y)}")
    if not allow_nonfinite and not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} contains NaN or inf")
    return a


def _check_fs(fs) -> float:
    return check_range("fs", fs, 1e-12, math.inf, "Hz")


def _start_index(start_time: float, fs: float, n: int) -> int:
    start_time = check_range("start_time", start_time, 0.0, math.inf, "s")
    k0 = int(math.ceil(start_time * fs - 1e-9))
    if k0 >= n:
        raise ParameterError(
            f"start_time = {start_time!r} s is at or after the end of the signal "
            f"({n} samples at fs = {fs:g} Hz, last sample at {(n - 1) / fs:g} s)"
        )
    return k0


# --------------------------------------------------------------------------- settling time
def _node_amplitudes(x: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Amplitude of the local damped sinusoid at each peak sample of ``x``.

    Four samples ``x_-1, x_0, x_1, x_2`` of one damped sinusoid ``Re(c lambda^n)`` obey the
    recursion ``x_{n+1} = a x_n - b x_{n-1}`` (Prony's method), so ``a = 2 Re(lambda)`` and
    ``b = |lambda|^2`` follow from two linear equations, and the amplitude at the node is
    ``|c| = sqrt(x_0^2 + ((x_0 Re(lambda) - x_1) / Im(lambda))^2)``: exact for any damping
    (Prony 1795; e.g. S. M. Kay, *Modern Spectral Estimation*, 1988, ch. 11), so the
    envelope does not lose the part of a crest that falls between two samples.
    Where the fit fails (noise, several modes in the window, a node at either end of the
    record) or gives a value outside ``[|x_0|, |x_0| / max(cos(arg lambda), 0.1)]`` (the
    nearest sample lies within about half a sample of the crest), the node keeps ``|x_0|``.
    """
    amp = np.abs(x[nodes]).astype(float)
    inner = (nodes > 0) & (nodes < x.size - 2)
    i = nodes[inner]
    xm, x0, x1, x2 = x[i - 1], x[i], x[i + 1], x[i + 2]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        det = xm * x1 - x0 * x0  # solve [x0 -xm; x1 -x0] [a; b] = [x1; x2]
        a = (-x1 * x0 + xm * x2) / det
        b = (x0 * x2 - x1 * x1) / det
        re = a / 2
        im = np.sqrt(b - re * re)
        fit = np.sqrt(x0 * x0 + ((x0 * re - x1) / im) ** 2)
        cos_d = re / np.sqrt(b)
        hi = np.abs(x0) / np.maximum(cos_d, 0.1)
        ok = np.isfinite(fit) & (b > 0) & (b > re * re) & (fit >= np.abs(x0)) & (fit <= hi)
    amp[inner] = np.where(ok, fit, amp[inner])
    return amp


def _peak_envelope(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Peak-interpolated envelope of one finite channel and its node indices."""
    ax = np.abs(x)
    nodes = scipy.signal.find_peaks(ax)[0]
    if x.size == 1 or ax[0] >= ax[1]:
        nodes = np.concatenate([[0], nodes])
    if nodes.size == 0:  # |x| rises monotonically over the whole record
        return ax.copy(), nodes
    amp = _node_amplitudes(x, nodes)
    t = np.arange(x.size)
    env = np.exp(np.interp(t, nodes, np.log(amp)))  # constant before the first node
    last = int(nodes[-1])
    env[last + 1 :] = ax[last + 1 :]  # non-oscillating tail: |x| is its own envelope
    return env, nodes


def envelope(y, method: str = "peaks") -> np.ndarray:
    """Amplitude envelope of each channel of ``y``.

    Parameters
    ----------
    y : array_like, shape (T,) or (T, p)
        Finite signal (any unit).
    method : {"peaks", "max"}
        ``"peaks"`` (default): the local maxima of ``|y|`` (and the first sample when
        ``|y_0| >= |y_1|``) are the nodes; each interior node's value is the amplitude of
        the damped sinusoid through four samples around it (Prony's method, see
        ``_node_amplitudes``), which removes the loss of a crest that falls between
        samples; between nodes the envelope is interpolated geometrically (linear in
        ``log``, exact for an exponential decay); before the first node it is the first
        node's value; after the last node (a tail that no longer oscillates) it is
        ``|y|``. For ``e^{-sigma t} cos(w_d t)`` it is ``e^{-sigma t}`` at the nodes
        (exactly, up to rounding).
        ``"max"``: the running maximum of ``|y|`` from the end backwards,
        ``e_k = max_{j >= k} |y_j|``, the classical step-response definition; it follows
        the crests, so its settling time is early by up to half a period (it ends at the
        last crest outside the band, not where the decay envelope enters it).

    Returns
    -------
    ndarray, shape (T, p)
        The envelope (unit of ``y``), always 2-D.

    Notes
    -----
    A Hilbert-transform envelope (``|scipy.signal.hilbert(y)|``) was tried and rejected: the
    analytic signal of a causal transient has a tail decaying only like ``1/(pi w t)``,
    which at the 2 % level biases the settling time of a 10 Hz, 2 % damped mode by
    30 ms, far more than one sample.
    """
    a = _as_signal("y", y, allow_nonfinite=False)
    check_choice("method", method, ("peaks", "max"))
    if method == "max":
        return np.maximum.accumulate(np.abs(a)[::-1], axis=0)[::-1]
    return np.stack([_peak_envelope(a[:, j])[0] for j in range(a.shape[1])], axis=1)


def _settling_samples(
    x: np.ndarray, band: float, method: str, min_hold: float, reference: str, floor: float
) -> float:
    """Samples from the first sample of ``x`` until it settles; ``inf`` if it does not."""
    if not np.all(np.isfinite(x)):
        return math.inf
    hold_n = max(math.ceil(min_hold * x.size), 1)
    if reference != "zero":
        final = float(np.mean(x[-hold_n:]))
        if reference == "final" or abs(final) > band * np.abs(x).max():
            x = x - final
    if not np.any(x):
        return 0.0
    if method == "max":
        env, nodes = np.maximum.accumulate(np.abs(x)[::-1])[::-1], np.arange(x.size)
    else:
        env, nodes = _peak_envelope(x)
    outside = np.flatnonzero(env > max(band * env.max(), floor))
    if outside.size == 0:
        return 0.0
    k_star = int(outside[-1]) + 1
    before = nodes[nodes <= outside[-1]]
    descent = k_star - int(before[-1]) if before.size else 0
    hold = max(math.ceil(min_hold * x.size), descent, 1)
    if x.size - k_star < hold:
        return math.inf
    return float(k_star)


def settling_time(
    y,
    fs,
    band: float = 0.02,
    start_time: float = 0.0,
    method: str = "peaks",
    min_hold: float = 0.05,
    per_channel: bool = False,
    reference: str = "auto",
    floor=0.0,
):
    """Time after the excitation until the response envelope stays within a band.

    Definition: let ``x_k = y_k - y_ss`` be the deviation from the steady state ``y_ss``
    (see ``reference``) of the record from the first sample at or after ``start_time``,
    ``e_k`` its envelope (:func:`envelope`) and ``e_max`` the envelope's largest value (the
    initial peak of the free response, or the step's size). The settling time is
    ``t_s = t_{k*} - start_time``, with ``k*`` the first sample from which
    ``e_k <= max(band * e_max, floor)`` holds to the end of the record. For ``p`` channels
    each is judged against its own peak and the worst (largest) is returned.

    Steady state (``reference``): ``"zero"``: ``y_ss = 0`` (a free response, regulation);
    ``"final"``: the mean over the last hold window (``min_hold`` of the record, at least
    one sample), the new steady state after a step disturbance (a controller without
    integral action ends offset: the rig PD holds a 1 N step at 44 um); ``"auto"``
    (default): ``"final"`` when that mean lies outside the band around zero
    (``|y_ss| > band * max|y|``), else ``"zero"``, so responses that return to zero are
    judged exactly as with ``"zero"``. For the step response of ``w_n^2 / (s^2 + 2 zeta
    w_n s + w_n^2)`` this gives ``ln(1 / band) / (zeta w_n)`` (the crests of ``|y - 1|``
    are exactly ``e^{-zeta w_n t}``; ``tests/test_metrics.py``, within two samples).

    ``floor`` (unit of ``y``, scalar or per channel): an absolute tolerance under which a
    deviation counts as settled whatever its peak, e.g. the noise-driven motion of a loop
    that the excitation does not reach (the horizontal gaps under a vertical force step of
    the AMB, 0.5 um peak from 0.2 um sensor noise, never settle into 2 % of their own peak).

    "Did not settle" is ``math.inf``: when the envelope is not seen inside the band for
    long enough, i.e. for fewer samples after ``k*`` than the larger of ``min_hold`` times
    the analysed record and the descent from the last crest outside the band to ``k*``
    (this rejects an undamped oscillation cut off at a zero crossing and noise that dips
    under the band by chance at the end of the record); causes are a record too short, a
    loop unstable or undamped, or noise above ``band * e_max`` (measurement noise counts:
    pass noise-free outputs to judge the plant alone). A record with inf/NaN (a diverged
    episode) did not settle either. ``math.inf`` sorts after every finite time and makes a
    mean over seeds infinite, so "did not settle" cannot pass for a good number. A channel
    that is identically zero after ``start_time`` settles at once (0.0 s).

    Parameters
    ----------
    y : array_like, shape (T,) or (T, p)
        Response sampled at ``fs`` (any unit).
    fs : float
        Sample rate (Hz).
    band : float
        Band half-width as a fraction of the initial peak, in (0, 1); 0.02 is the 2 % band.
    start_time : float
        End of the excitation (s), measured from the first sample.
    method : {"peaks", "max"}
        Envelope, see :func:`envelope`. With "peaks" the free response
        ``e^{-zeta w t} cos(w_d t)`` settles at ``ln(1/band) / (zeta w)`` to within one
        sample.
    min_hold : float
        Fraction of the analysed record (from ``start_time`` to the end), in [0, 1), for
        which the envelope must be seen inside the band (see above).
    per_channel : bool
        Return the per-channel settling times, shape (p,), instead of the worst.
    reference : {"auto", "zero", "final"}
        Steady state the response settles to (see above).
    floor : float or array_like of shape (p,)
        Absolute settling tolerance (unit of ``y``, >= 0; see above).

    Returns
    -------
    float or ndarray of shape (p,)
        Settling time (s); ``math.inf`` for "did not settle".
    """
    fs = _check_fs(fs)
    band = check_range("band", band, 1e-12, 1.0 - 1e-12)
    check_choice("method", method, ("peaks", "max"))
    check_choice("reference", reference, ("auto", "zero", "final"))
    min_hold = check_range("min_hold", min_hold, 0.0, 1.0 - 1e-12)
    a = _as_signal("y", y)
    floors = (
        np.broadcast_to(np.asarray(floor, dtype=float), (a.shape[1],))
        if np.ndim(floor) == 0
        else np.asarray(floor, dtype=float)
    )
    if floors.shape != (a.shape[1],) or not np.all(np.isfinite(floors) & (floors >= 0)):
        raise ParameterError(f"floor = {floor!r} must be >= 0, a scalar or {a.shape[1]} values")
    k0 = _start_index(start_time, fs, a.shape[0])
    out = np.array(
        [
            _settling_samples(a[k0:, j], band, method, min_hold, reference, float(floors[j]))
            for j in range(a.shape[1])
        ]
    )
    out = np.maximum((k0 + out) / fs - start_time, 0.0)
    return out if per_channel else float(out.max())


# --------------------------------------------------------------------------- spectra
def _power_spectrum(a: np.ndarray, fs: float, window, nperseg, nfft_factor: int, scaling: str):
    """One-sided spectrum of each column: (f, P) with P shape (n_f, p)."""
    n = a.shape[0]
    sc = "spectrum" if scaling == "amplitude" else "density"
    if nperseg is None or nperseg >= n:
        return scipy.signal.periodogram(
            a, fs, window=window, nfft=nfft_factor * n, detrend="constant", scaling=sc, axis=0
        )
    nperseg = int(check_range("nperseg", nperseg, 8, n))
    return scipy.signal.welch(
        a,
        fs,
        window=window,
        nperseg=nperseg,
        nfft=nfft_factor * nperseg,
        detrend="constant",
        scaling=sc,
        axis=0,
    )


def modal_amplitude_db(
    y,
    fs,
    mode_freqs,
    rel_band: float = 0.1,
    *,
    start_time: float = 0.0,
    window="boxcar",
    nperseg: int | None = None,
    nfft_factor: int = 8,
    scaling: str = "amplitude",
) -> np.ndarray:
    """Spectral peak of each channel near each natural frequency, in dB.

    Definition: the one-sided spectrum ``P(f)`` of the record from ``start_time`` on (mean
    removed) is computed by :func:`scipy.signal.periodogram` (``nperseg=None``: one
    segment, the finest resolution) or by Welch's method (:func:`scipy.signal.welch`,
    segments of ``nperseg`` samples, 50 % overlap, averaged: lower variance for noisy
    stationary responses), zero-padded by ``nfft_factor`` so that the peak is read off an
    interpolated spectrum (scalloping loss < 0.06 dB for the rectangular window). For mode
    ``k`` with natural frequency ``f_k`` the peak is ``P_k = max P(f)`` over
    ``|f - f_k| <= rel_band * f_k``.

    * ``scaling="amplitude"`` (default): ``P`` is the power spectrum (unit^2, scipy's
      ``scaling="spectrum"``) and the result is ``20 log10(sqrt(2 P_k))``, dB re one unit of
      the signal: a sinusoid ``A sin(2 pi f_k t)`` gives ``20 log10(A)``. For a decaying
      transient the value depends on the record length, so compare records of equal length
      (:func:`modal_attenuation` checks this).
    * ``scaling="psd"``: ``P`` is the power spectral density (unit^2/Hz) and the result
      ``10 log10(P_k)``, dB re 1 unit^2/Hz.

    The rectangular window (default) suits free responses that decay within the record
    (no leakage from a truncated tail); use ``window="hann"`` or ``"flattop"`` with
    ``nperseg`` for stationary (noise, unbalance) responses.

    Parameters
    ----------
    y : array_like, shape (T,) or (T, p)
        Response sampled at ``fs`` (any unit).
    fs : float
        Sample rate (Hz).
    mode_freqs : sequence of float
        Natural frequencies (Hz), each in (0, fs/2).
    rel_band : float
        Half-width of the search band relative to each frequency, in (0, 1).
    start_time, window, nperseg, nfft_factor, scaling
        See above; ``window`` is any window :func:`scipy.signal.get_window` accepts.

    Returns
    -------
    ndarray, shape (n_modes, p)
        Modal amplitude (dB); NaN for a channel with inf/NaN samples.
    """
    fs = _check_fs(fs)
    check_choice("scaling", scaling, ("amplitude", "psd"))
    rel_band = check_range("rel_band", rel_band, 1e-9, 1.0 - 1e-9)
    nfft_factor = int(check_range("nfft_factor", nfft_factor, 1, 64))
    freqs = np.atleast_1d(np.asarray(mode_freqs, dtype=float))
    if freqs.ndim != 1 or freqs.size == 0:
        raise ShapeError(f"mode_freqs must be a non-empty 1-D sequence, got {mode_freqs!r}")
    for i, f in enumerate(freqs):
        check_range(f"mode_freqs[{i}]", f, 1e-12, fs / 2, "Hz")
    a = _as_signal("y", y)
    a = a[_start_index(start_time, fs, a.shape[0]) :]
    if a.shape[0] < 2:
        raise ShapeError("y needs at least 2 samples after start_time for a spectrum")
    finite = np.all(np.isfinite(a), axis=0)
    f, P = _power_spectrum(np.where(finite, a, 0.0), fs, window, nperseg, nfft_factor, scaling)
    out = np.empty((freqs.size, a.shape[1]))
    for k, fk in enumerate(freqs):
        sel = np.abs(f - fk) <= rel_band * fk
        if not np.any(sel):
            raise ParameterError(
                f"mode_freqs[{k}] = {fk:g} Hz: no spectral line within rel_band = {rel_band:g} "
                f"(resolution {f[1] - f[0]:g} Hz); use a longer record or a wider rel_band"
            )
        pk = np.maximum(P[sel].max(axis=0), np.finfo(float).tiny)
        out[k] = 10 * np.log10(2 * pk) if scaling == "amplitude" else 10 * np.log10(pk)
    out[:, ~finite] = np.nan
    return out


def modal_attenuation(
    y_open, y_closed, fs, mode_freqs, rel_band: float = 0.1, **spectrum
) -> np.ndarray:
    """Modal attenuation (dB) of each mode and sensor: open-loop over closed-loop peak.

    ``modal_amplitude_db(y_open) - modal_amplitude_db(y_closed)`` with identical spectral
    settings, i.e. ``20 log10(A_open / A_closed)`` per mode and sensor. Positive values
    mean the controller attenuates the mode. Both records must come from the same
    excitation and noise seed and have the same shape.

    Parameters
    ----------
    y_open, y_closed : array_like, shape (T,) or (T, p)
        Open-loop and closed-loop responses.
    fs, mode_freqs, rel_band, **spectrum
        As in :func:`modal_amplitude_db` (``start_time``, ``window``, ``nperseg``,
        ``nfft_factor``, ``scaling``).

    Returns
    -------
    ndarray, shape (n_modes, p)
        Attenuation (dB).
    """
    yo, yc = _as_signal("y_open", y_open), _as_signal("y_closed", y_closed)
    if yo.shape != yc.shape:
        raise ShapeError(f"y_open {yo.shape} and y_closed {yc.shape} must have the same shape")
    return modal_amplitude_db(yo, fs, mode_freqs, rel_band, **spectrum) - modal_amplitude_db(
        yc, fs, mode_freqs, rel_band, **spectrum
    )


# --------------------------------------------------------------------------- amplitudes
def rms(y) -> np.ndarray:
    """Root mean square of each channel, ``sqrt(mean_k y_k^2)``, shape (p,) (unit of y)."""
    a = _as_signal("y", y)
    return np.sqrt(np.mean(a * a, axis=0))


def peak(y) -> np.ndarray:
    """Peak magnitude of each channel, ``max_k |y_k|``, shape (p,) (unit of y)."""
    return np.max(np.abs(_as_signal("y", y)), axis=0)


class ActuatorStats(TypedDict):
    """What :func:`actuator_stats` returns (a plain dict at run time)."""

    peak: np.ndarray
    rms: np.ndarray
    saturated_fraction: np.ndarray
    saturated_fraction_any: float


def actuator_stats(u, limit, rtol: float = 1e-9) -> ActuatorStats:
    """Peak, RMS and saturation of actuator commands.

    Parameters
    ----------
    u : array_like, shape (T,) or (T, m)
        Actuator commands, in the unit of ``limit`` (e.g. volts, or the env's normalised
        action with ``limit=1``). Pass the commands as applied (clipped) for the physical
        peak voltage, or as requested to see how far a controller asks beyond the limit.
    limit : float or array_like of shape (m,)
        Saturation limit per actuator (> 0), symmetric: ``|u| <= limit``.
    rtol : float
        A sample counts as saturated when ``|u| >= limit * (1 - rtol)``.

    Returns
    -------
    dict
        ``peak`` (m,), ``rms`` (m,), ``saturated_fraction`` (m,): fraction of samples at
        or beyond the limit per actuator; ``saturated_fraction_any`` (float): fraction of
        samples with at least one actuator saturated.
    """
    a = _as_signal("u", u)
    lim = (
        np.broadcast_to(np.asarray(limit, dtype=float), (a.shape[1],))
        if np.ndim(limit) == 0
        else np.asarray(limit, dtype=float)
    )
    if lim.shape != (a.shape[1],):
        raise ShapeError(f"limit must be a scalar or have shape ({a.shape[1]},), got {lim.shape}")
    if not np.all(np.isfinite(lim) & (lim > 0)):
        raise ParameterError(f"limit = {limit!r} must be finite and > 0")
    sat = np.abs(a) >= lim * (1.0 - rtol)
    return {
        "peak": peak(a),
        "rms": rms(a),
        "saturated_fraction": sat.mean(axis=0),
        "saturated_fraction_any": float(np.any(sat, axis=1).mean()),
    }


def lq_cost(rewards) -> float:
    """LQ cost of an episode: the negative undiscounted return, ``-sum_k r_k``.

    The envs' reward is the negative (scaled) quadratic cost ``y'Q y + u'R u`` per step, so
    this is the cost that LQG minimises, summed over the episode (lower is better).
    """
    r = np.asarray(rewards, dtype=float).ravel()
    return float(-r.sum())


# --------------------------------------------------------------------------- linear loops
def closed_loop_stable(poles, dt=None, margin: float = 0.0) -> bool:
    """Whether all closed-loop poles are stable.

    Parameters
    ----------
    poles : array_like of complex, or a python-control LTI system
        Closed-loop poles; a system contributes ``sys.poles()`` and its own time base.
    dt : float or None
        ``None`` or 0: continuous time, stable iff ``Re(p) < -margin`` (margin in 1/s).
        ``dt > 0``: discrete time, stable iff ``|p| < 1 - margin``.
    margin : float
        Required distance from the stability boundary (>= 0).

    Returns
    -------
    bool
    """
    if hasattr(poles, "poles") and callable(poles.poles):
        sys = poles
        poles = sys.poles()
        dt = sys.dt if sys.isdtime() else None
        if dt is True:  # python-control's "discrete, unspecified sampling time"
            dt = 1.0
    p = np.atleast_1d(np.asarray(poles, dtype=complex))
    if p.size == 0:
        return True
    if dt:
        return bool(np.all(np.abs(p) < 1.0 - margin))
    return bool(np.all(p.real < -margin))


def _siso_margins(loop) -> dict[str, float]:
    import control

    gm, pm, sm, wpc, wgc, _ = control.stability_margins(loop)
    gm = float(gm)
    return {
        "gain_margin_db": 20 * math.log10(gm) if gm > 0 and math.isfinite(gm) else math.inf,
        "phase_margin_deg": float(pm),
        "stability_margin": float(sm),
        "phase_crossover_rad_s": float(wpc),
        "gain_crossover_rad_s": float(wgc),
    }


def _frequency_grid(loop, n: int = 2000) -> np.ndarray:
    """Log grid (rad/s) spanning the loop's dynamics: 2 decades beyond its poles and zeros."""
    roots = np.concatenate([loop.poles(), loop.zeros()]) if loop.nstates else np.array([1.0])
    if loop.isdtime():
        dt = 1.0 if loop.dt is True else float(loop.dt)
        nz = roots[np.abs(roots) > 0]
        mags = np.abs(np.log(nz)) / dt if nz.size else np.array([1.0])
        hi = math.pi / dt
    else:
        mags = np.abs(roots)
        hi = None
    mags = mags[mags > 0]
    lo = (mags.min() if mags.size else 1.0) / 100
    hi = hi if hi is not None else (mags.max() if mags.size else 1.0) * 100
    return np.logspace(math.log10(lo), math.log10(hi), n)


def stability_margins(loop) -> dict[str, float]:
    """Classical stability margins of a loop transfer function (negative feedback).

    ``loop`` is the loop transfer function ``L = K P`` (broken at the plant input) or
    ``P K`` (at the output) as a python-control LTI system, continuous or discrete. The
    closed loop is ``feedback(L, I)``.

    SISO: :func:`control.stability_margins` (the minimum margins): ``gain_margin_db``
    (``20 log10 gm``; negative for a lower gain margin of an open-loop unstable plant,
    ``inf`` when the phase never crosses -180 deg), ``phase_margin_deg``,
    ``stability_margin`` (``min_w |1 + L|``), ``phase_crossover_rad_s`` and
    ``gain_crossover_rad_s`` (NaN where absent).

    MIMO (square ``L``, p channels): loop-at-a-time margins, channel ``i`` broken with the
    others closed, ``L_i = [feedback(L, I - e_i e_i')]_{ii}``, reported per channel with the
    suffix ``_ch{i}`` (0-based) and as the worst channel (the gain margin closest to 0 dB,
    the smallest phase margin); plus ``return_difference_min_sv = min_w sigma_min(I + L)``,
    evaluated on a 2000-point log grid two decades beyond the loop's poles and zeros (up to
    Nyquist for discrete loops): the multivariable counterpart of ``stability_margin``.

    Every result also holds ``closed_loop_stable`` (1.0 or 0.0): margins only mean
    something when it is 1.

    Returns
    -------
    dict[str, float]
    """
    import control

    if not isinstance(loop, control.LTI):
        raise TypeError(f"loop must be a python-control LTI system, got {type(loop).__name__}")
    p, m = loop.noutputs, loop.ninputs
    if p != m:
        raise ShapeError(f"loop transfer function must be square, got {p} outputs x {m} inputs")
    stable = closed_loop_stable(control.feedback(loop, np.eye(p)))
    if p == 1:
        out = _siso_margins(loop)
    else:
        out = {}
        for i in range(p):
            others = np.eye(p)
            others[i, i] = 0.0
            li = control.feedback(loop, others)[i, i]
            for name, v in _siso_margins(li).items():
                out[f"{name}_ch{i}"] = v
        gms = [out[f"gain_margin_db_ch{i}"] for i in range(p)]
        out["gain_margin_db"] = min(gms, key=abs)
        out["phase_margin_deg"] = min(out[f"phase_margin_deg_ch{i}"] for i in range(p))
        w = _frequency_grid(loop)
        z = np.exp(1j * w * (1.0 if loop.dt is True else loop.dt)) if loop.isdtime() else 1j * w
        resp = np.moveaxis(np.asarray(loop(z)), -1, 0) + np.eye(p)
        out["return_difference_min_sv"] = float(np.linalg.svd(resp, compute_uv=False).min())
    out["closed_loop_stable"] = 1.0 if stable else 0.0
    return out


# --------------------------------------------------------------------------- one episode
def _names(prefix: str, given, n: int) -> list[str]:
    if given is None:
        return [f"{prefix}{i + 1}" for i in range(n)]
    names = [re.sub(r"[^0-9A-Za-z_]+", "_", str(s)) for s in given]
    if len(names) != n or len(set(names)) != n:
        raise ShapeError(f"need {n} distinct {prefix} names, got {list(given)!r}")
    return names


def episode_metrics(
    outputs,
    actions,
    rewards,
    fs,
    *,
    excitation_end_s: float = 0.0,
    mode_freqs: Sequence[float] | None = None,
    open_loop_outputs=None,
    action_limit=1.0,
    band: float = 0.02,
    rel_band: float = 0.1,
    output_names: Sequence[str] | None = None,
    action_names: Sequence[str] | None = None,
    spectrum: Mapping | None = None,
    settling_floor=0.0,
) -> dict[str, float]:
    """All metrics of one episode as a flat dict of named floats (one results-store row).

    Parameters
    ----------
    outputs : array_like, shape (T, p)
        Sensor outputs (observations) sampled at ``fs``.
    actions : array_like, shape (T_u, m)
        Actuator commands in the unit of ``action_limit``.
    rewards : array_like, shape (T_r,)
        Per-step rewards.
    fs : float
        Control / sample rate (Hz).
    excitation_end_s : float
        End of the excitation (s): start of the settling-time analysis.
    mode_freqs : sequence of float, optional
        Natural frequencies (Hz) for modal amplitudes.
    open_loop_outputs : array_like, shape (T, p), optional
        Open-loop outputs of the same scenario and seed: adds modal attenuations.
    action_limit : float or array_like (m,)
        Actuator limit for the saturation statistics.
    band, rel_band : float
        Settling band and modal search band, see :func:`settling_time`,
        :func:`modal_amplitude_db`.
    settling_floor : float or array_like (p,)
        Absolute settling tolerance per output (``floor`` of :func:`settling_time`; the
        steady state is its ``"auto"`` reference).
    output_names, action_names : sequence of str, optional
        Names used in the keys (default ``y1..yp``, ``u1..um``; non-alphanumerics -> ``_``).
    spectrum : mapping, optional
        Extra keyword arguments for :func:`modal_amplitude_db` (``window``, ``nperseg``,
        ``start_time``, ``scaling``, ``nfft_factor``).

    Returns
    -------
    dict[str, float]
        ``duration_s``, ``n_steps``, ``lq_cost``; ``settling_time_s`` (worst output,
        ``inf`` = did not settle, ``nan`` = not applicable: the excitation lasts to the end
        of the record) and ``settling_time_s_<y>``; ``rms_<y>``, ``peak_<y>``;
        ``u_peak``, ``u_peak_<u>``, ``u_rms_<u>``, ``u_saturated_fraction`` (any actuator)
        and ``u_saturated_fraction_<u>``; with ``mode_freqs``: ``mode<k>_amplitude_db_<y>``
        (k from 1), and with ``open_loop_outputs`` also ``mode<k>_attenuation_db_<y>``.
    """
    y = _as_signal("outputs", outputs)
    u = _as_signal("actions", actions)
    ynames = _names("y", output_names, y.shape[1])
    unames = _names("u", action_names, u.shape[1])
    fs = _check_fs(fs)
    r = np.asarray(rewards, dtype=float).ravel()
    out: dict[str, float] = {
        "duration_s": y.shape[0] / fs,
        "n_steps": float(r.size),
        "lq_cost": lq_cost(r),
    }
    if excitation_end_s * fs > y.shape[0] - 1:
        # the excitation lasts to the end of the record: no free response to settle
        ts = np.full(y.shape[1], math.nan)
    else:
        ts = settling_time(y, fs, band, excitation_end_s, per_channel=True, floor=settling_floor)
    out["settling_time_s"] = float(ts.max())
    out.update({f"settling_time_s_{n}": float(v) for n, v in zip(ynames, ts)})
    out.update({f"rms_{n}": float(v) for n, v in zip(ynames, rms(y))})
    out.update({f"peak_{n}": float(v) for n, v in zip(ynames, peak(y))})
    st = actuator_stats(u, action_limit)
    out["u_peak"] = float(st["peak"].max())
    out["u_saturated_fraction"] = st["saturated_fraction_any"]
    for i, n in enumerate(unames):
        out[f"u_peak_{n}"] = float(st["peak"][i])
        out[f"u_rms_{n}"] = float(st["rms"][i])
        out[f"u_saturated_fraction_{n}"] = float(st["saturated_fraction"][i])
    if mode_freqs is not None:
        kw = dict(spectrum or {})
        amp = modal_amplitude_db(y, fs, mode_freqs, rel_band, **kw)
        for k in range(amp.shape[0]):
            for j, n in enumerate(ynames):
                out[f"mode{k + 1}_amplitude_db_{n}"] = float(amp[k, j])
        if open_loop_outputs is not None:
            yo = _as_signal("open_loop_outputs", open_loop_outputs)
            if yo.shape != y.shape:
                raise ShapeError(f"open_loop_outputs {yo.shape} must match outputs {y.shape}")
            att = modal_amplitude_db(yo, fs, mode_freqs, rel_band, **kw) - amp
            for k in range(att.shape[0]):
                for j, n in enumerate(ynames):
                    out[f"mode{k + 1}_attenuation_db_{n}"] = float(att[k, j])
    return out
