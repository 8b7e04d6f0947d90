"""Order-6 (three-mode) design models of the beam, fitted to the reference model.

Thesis ch. 5.3.1-5.3.2 (eqs. 5.24-5.33), digest section 1. All three return a continuous-time
:class:`~vibrogym.plants.linear.LinearModel` with input ``u`` (V), disturbance ``d`` (N) and
outputs ``[strain, w(xs) (m), w(L) (m)]``, so a controller sees the same signals as in the
simulation model. Only the strain channels are the thesis' ``G_u, G_d``; the deflection
outputs share the poles and input vectors of the strain fit (a rank-one residue per mode,
which is what a 2-state-per-mode realization can hold).

* ``method1``: modal-structure fit (eqs. 5.24-5.30). Step 1 fits each resonance
  ``(omega_k, zeta_k)`` to ``G_d`` in a narrow band (+-10 %) around its peak; unlike eq. 5.28
  the band model has a complex constant besides the resonance term, to absorb the
  neighbouring modes (without it the third, weakly resonant mode is biased). Step 2 finds the
  numerators (and the direct term of ``G_u``) by linear least squares on 0.5-300 rad/s with
  the relative weighting ``1/|G|`` (errors in the sense of dB).
* ``method2``: modal analysis of a homogeneous cantilever (eqs. 5.31-5.33): frequencies from
  ``1 + cos(bL) cosh(bL) = 0`` with ``EI/rhoA`` tuned so the first equals the first peak of
  the reference, one damping ratio fitted to the first peak of ``G_d`` (log-magnitude least
  squares on +-20 %), numerators ``phi_k''(xs) [phi_k'(x2) - phi_k'(x1)]`` and
  ``phi_k''(xs) phi_k(L)`` scaled to the reference static gains (eq. 5.31-5.32, one scale
  factor per input). ``G_u`` is the exception: about half of its static gain is local patch
  strain (a feedthrough the modal sum does not have: Method 1's direct term is 47 % of
  ``G_u(0)``); scaling three modes up to it puts the first ``G_u`` peak 12 dB too high (and
  the homogeneous beam's own participation factor ``Theta / (rho A L)`` is worse still: the
  patch segment is 5.5 times stiffer than the host, so the homogeneous curvature at the patch
  is far too large). So, in the spirit of the method (every
  free constant tuned on the first mode), ``theta_u`` is fitted on the first peak of ``G_u``
  and a direct term matches its static gain (our reading; see ``docs/beam.md``).
* ``subspace``: frequency-domain subspace identification (McKelvey, Akcay & Ljung 1996,
  :mod:`vibrogym.identification.frequency_subspace`) on the reference response at equidistant
  frequencies 0, 1, ..., 350 rad/s (Nyquist frequency 350 rad/s, sample time pi/350 s), all
  six channels at once (each scaled to unit magnitude), then inverse zero-order hold to
  continuous time, as in the thesis. The band must end just above the third peak: the
  unweighted fit spends an order-6 model on everything below the Nyquist frequency, so with
  the fourth mode (514 rad/s) in band it fails, and a Tustin map (all modes squeezed below
  Nyquist) fails likewise. It misses the deep anti-resonances of ``G_u`` (124 and 316 rad/s),
  so its ``G_u`` is the least accurate of the three (docs/beam.md).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np
import scipy.optimize
from scipy.signal import find_peaks

from vibrogym.errors import check_choice
from vibrogym.identification.frequency_subspace import frequency_subspace, inverse_zoh
from vibrogym.plants.beam.params import DEFAULT_PARAMS, BeamParams
from vibrogym.plants.beam.reference import INPUT_NAMES, OUTPUT_NAMES, reference_frequency_response
from vibrogym.plants.linear import LinearModel, modal_model

DESIGN_MODELS = ("method1", "method2", "subspace")
FIT_BAND = (1.0, 300.0)  # rad/s, thesis: "frequencies up to 300 rad/s"


def resonance_peaks(
    params: BeamParams | None = None, n_peaks: int = 3, w_max: float = 2000.0
) -> np.ndarray:
    """Frequencies (rad/s) of the first peaks of ``|G_d|`` of the reference.

    Located on a 0.35 % log grid, then refined by a bounded scalar search (``xatol`` 1e-6
    relative).
    """
    w = np.geomspace(1.0, w_max, int(np.log(w_max) / 3.5e-3))
    mag = np.abs(reference_frequency_response(w, params)[:, 0, 1])
    out = []
    for i in find_peaks(mag)[0][:n_peaks]:
        res = scipy.optimize.minimize_scalar(
            lambda x: -np.abs(reference_frequency_response([x], params)[0, 0, 1]),
            bounds=(w[i - 1], w[i + 1]),
            method="bounded",
            options={"xatol": 1e-6 * w[i]},
        )
        out.append(res.x)
    return np.array(out)


def _model(omega, zeta, b, c, D) -> LinearModel:
    """Modal LinearModel with per-mode inputs ``b`` (r, 2) = [u, d], outputs ``c`` (3, r)."""
    mm = modal_model(omega, zeta, b[:, :1], c, disturbance_shapes=b[:, 1:])
    return LinearModel(
        mm.A, mm.B, mm.C, D[:, :1], mm.E, D[:, 1:], INPUT_NAMES[:1], INPUT_NAMES[1:], OUTPUT_NAMES
    )


def _modes(w, omega, zeta):
    """``1 / (omega_k^2 - w^2 + 2 i zeta_k omega_k w)``: shape (len(w), r)."""
    return 1.0 / (omega**2 - w[:, None] ** 2 + 2j * zeta * omega * w[:, None])


def _real_lstsq(X, y, weight):
    """Real ``theta`` minimising ``|weight (X theta - y)|`` for complex ``X, y``."""
    Xw, yw = X * weight[:, None], y * weight
    return np.linalg.lstsq(np.vstack([Xw.real, Xw.imag]), np.r_[yw.real, yw.imag], rcond=None)[0]


def method1_model(
    params: BeamParams | None = None, n_modes: int = 3, w_max: float = 300.0
) -> LinearModel:
    """Method 1 (modal-structure fit); see the module docstring."""
    p = DEFAULT_PARAMS if params is None else params
    omega_fit: list[float] = []
    zeta_fit: list[float] = []
    for wp in resonance_peaks(p, n_modes):
        w = np.linspace(0.9 * wp, 1.1 * wp, 81)
        g = reference_frequency_response(w, p)[:, 0, 1]
        scale = np.abs(g).max()
        gp = g[np.argmax(np.abs(g))]

        def residual(x):
            wk, zk, beta, cr, ci = x
            f = beta / (wk**2 - w**2 + 2j * zk * wk * w) + (cr + 1j * ci)
            d = (f - g) / scale
            return np.r_[d.real, d.imag]

        z0 = 0.025
        x0 = [wp, z0, -2 * z0 * wp**2 * gp.imag, 0.0, 0.0]
        x = scipy.optimize.least_squares(residual, x0, x_scale=[wp, z0, abs(x0[2]), scale, scale]).x
        omega_fit.append(x[0])
        zeta_fit.append(abs(x[1]))
    omega, zeta = np.array(omega_fit), np.array(zeta_fit)
    w = np.geomspace(0.5, w_max, 400)
    H = reference_frequency_response(w, p)
    Gam = _modes(w, omega, zeta)
    # strain channels define the per-mode input vectors b_k = [theta_u,k, theta_d,k]
    Xu = np.hstack([Gam, np.ones((w.size, 1))])
    tu = _real_lstsq(Xu, H[:, 0, 0], 1 / np.abs(H[:, 0, 0]))
    td = _real_lstsq(Gam, H[:, 0, 1], 1 / np.abs(H[:, 0, 1]))
    b = np.stack([tu[:n_modes], td], axis=1)
    c = np.zeros((3, n_modes))
    c[0] = 1.0
    D = np.zeros((3, 2))
    D[0, 0] = tu[n_modes]
    for o in (1, 2):  # deflections: c_ok with b fixed, one fit over both inputs
        X = np.vstack(
            [np.hstack([Gam * b[:, j], np.full((w.size, 1), float(j == 0))]) for j in (0, 1)]
        )
        y = np.r_[H[:, o, 0], H[:, o, 1]]
        wt = np.r_[1 / np.abs(H[:, o, 0]), 1 / np.abs(H[:, o, 1])]
        th = _real_lstsq(X, y, wt)
        c[o], D[o, 0] = th[:n_modes], th[n_modes]
    return _model(omega, zeta, b, c, D)


def cantilever_roots(n: int) -> np.ndarray:
    """First ``n`` roots ``b L`` of ``1 + cos(bL) cosh(bL) = 0`` (1.8751, 4.6941, ...)."""
    f = lambda z: 1.0 + np.cos(z) * np.cosh(z)  # noqa: E731
    return np.array(
        [
            scipy.optimize.brentq(f, (k + 0.5) * np.pi - 1.2, (k + 0.5) * np.pi + 1.2)
            for k in range(n)
        ]
    )


def cantilever_mode(bl: float, length: float, x, n_deriv: int = 0):
    """Uniform clamped-free mode shape (or a derivative) at ``x``; ``int phi^2 dx = L``."""
    b = bl / length
    sig = (np.cosh(bl) + np.cos(bl)) / (np.sinh(bl) + np.sin(bl))
    z = b * np.asarray(x, dtype=float)
    ch, c, sh, s = np.cosh(z), np.cos(z), np.sinh(z), np.sin(z)
    terms = [
        (ch - c) - sig * (sh - s),
        (sh + s) - sig * (ch - c),
        (ch + c) - sig * (sh + s),
        (sh - s) - sig * (ch + c),
    ]
    return b**n_deriv * terms[n_deriv]


def method2_model(params: BeamParams | None = None, n_modes: int = 3) -> LinearModel:
    """Method 2 (modal analysis of a homogeneous beam); see the module docstring."""
    p = DEFAULT_PARAMS if params is None else params
    L, x1, x2, xs = p.length, p.patch_start, p.patch_end, p.xs
    bl = cantilever_roots(n_modes)
    w1 = resonance_peaks(p, 1)[0]
    omega = w1 * (bl / bl[0]) ** 2  # EI / rhoA tuned so that omega_1 = first peak
    phi = lambda x, n: np.array([cantilever_mode(z, L, x, n) for z in bl])  # noqa: E731
    act = phi(x2, 1) - phi(x1, 1)
    G0 = reference_frequency_response([0.0], p)[0].real  # (3, 2) static gains
    # G_d: theta_d from the static gain; the damping ratio from the first peak of G_d
    sd = phi(xs, 2) * phi(L, 0)
    theta_d = G0[0, 1] / np.sum(sd / omega**2)
    band = np.linspace(0.8 * w1, 1.2 * w1, 81)
    ref_band = reference_frequency_response(band, p)[:, 0, :]

    def peak_misfit(z):
        g = np.abs(_modes(band, omega, z) @ (theta_d * sd))
        return np.sum(np.log(g / np.abs(ref_band[:, 1])) ** 2)

    zeta = scipy.optimize.minimize_scalar(peak_misfit, bounds=(1e-4, 0.3), method="bounded").x
    # G_u: static gain matched by a direct term; theta_u fitted on the first peak
    su = phi(xs, 2) * act
    S_u = np.sum(su / omega**2)
    X = _modes(band, np.asarray(omega), zeta) @ su - S_u
    theta_u = _real_lstsq(X[:, None], ref_band[:, 0] - G0[0, 0], 1 / np.abs(ref_band[:, 0]))[0]
    Du = G0[0, 0] - theta_u * S_u
    b = np.stack([theta_u * act, theta_d * phi(L, 0)], axis=1)
    c = np.zeros((3, n_modes))
    c[0] = phi(xs, 2)
    D = np.zeros((3, 2))
    D[0, 0] = Du
    for o, shape in ((1, phi(xs, 0)), (2, phi(L, 0))):  # one scale per deflection output
        static = np.array([np.sum(shape * b[:, j] / omega**2) for j in (0, 1)])
        gam = np.sum(static * G0[o] / G0[o] ** 2) / np.sum(static**2 / G0[o] ** 2)
        c[o] = gam * shape
    return _model(omega, np.full(n_modes, zeta), b, c, D)


def subspace_model(
    params: BeamParams | None = None, order: int = 6, w_nyquist: float = 350.0, n_freq: int = 351
) -> LinearModel:
    """Frequency-domain subspace model (McKelvey et al. 1996, Algorithm 1), inverse ZOH.

    Parameters
    ----------
    order : model order (6: three modes).
    w_nyquist : highest sampled frequency (rad/s); sample time ``dt = pi / w_nyquist``.
    n_freq : number ``M + 1`` of equidistant frequencies from 0 to ``w_nyquist``.
    """
    p = DEFAULT_PARAMS if params is None else params
    w = np.linspace(0.0, w_nyquist, n_freq)
    H = reference_frequency_response(w, p)
    # channel scaling: unit static strain gains, each output row of unit peak magnitude
    si = 1.0 / np.abs(H[0, 0, :])
    so = 1.0 / np.abs(H * si).max(axis=(0, 2))
    A, B, C, D = frequency_subspace(so[None, :, None] * H * si[None, None, :], order)
    dt = np.pi / w_nyquist
    Ac, Bc = inverse_zoh(A, B, dt)
    Bc, C, D = Bc / si, C / so[:, None], D / so[:, None] / si[None, :]
    return LinearModel(
        Ac,
        Bc[:, :1],
        C,
        D[:, :1],
        Bc[:, 1:],
        D[:, 1:],
        INPUT_NAMES[:1],
        INPUT_NAMES[1:],
        OUTPUT_NAMES,
    )


@lru_cache(maxsize=16)
def _design_model(name: str, params: BeamParams) -> LinearModel:
    build: dict[str, Callable[[BeamParams], LinearModel]] = {
        "method1": method1_model,
        "method2": method2_model,
        "subspace": subspace_model,
    }
    return build[name](params)


def design_model(name: str = "method1", params: BeamParams | None = None) -> LinearModel:
    """One of the order-6 design models by name: ``"method1"``, ``"method2"``, ``"subspace"``.

    Cached per ``(name, params)``; treat the returned model as read-only.
    """
    check_choice("name", name, DESIGN_MODELS)
    return _design_model(name, DEFAULT_PARAMS if params is None else params)


def fit_errors(
    model: LinearModel,
    params: BeamParams | None = None,
    band: tuple[float, float] = FIT_BAND,
    n_freq: int = 400,
) -> dict:
    """Fit of a model's strain channels against the reference on ``band`` (rad/s).

    Returns
    -------
    dict with, for ``"G_u"`` and ``"G_d"``: ``rel_l2`` (``||G - G_hat|| / ||G||`` on a
    log-spaced grid), ``max_db`` (largest magnitude error, dB); and ``peak_error_pct``: the
    relative errors (%) of the model's first three natural frequencies against the
    reference's resonance peaks.
    """
    w = np.geomspace(*band, n_freq)
    R = reference_frequency_response(w, params)[:, 0, :]
    Hm = model.frequency_response(w, "all")[:, 0, :]
    out = {}
    for j, name in enumerate(("G_u", "G_d")):
        e = Hm[:, j] - R[:, j]
        out[name] = dict(
            rel_l2=float(np.linalg.norm(e) / np.linalg.norm(R[:, j])),
            max_db=float(np.abs(20 * np.log10(np.abs(Hm[:, j] / R[:, j]))).max()),
        )
    wn, zeta = model.natural_frequencies()
    wn = wn[(zeta > 0) & (zeta < 0.5)][:3]
    ref = resonance_peaks(params, wn.size)
    out["peak_error_pct"] = (100 * (wn / ref - 1)).tolist()
    return out
