"""LVQ classification switching LQG (Kumar, Singh & Chandrawat, sec. 4; digest section 2).

Offline (:func:`build_table`, cached on disk)
---------------------------------------------
1. For every member of the grid (default the paper's 160 systems) compute its first two
   natural frequencies and its *simulation model* (``check_modes`` modes with the static
   correction: the model the env simulates), ZOH-discretized at ``dt``.
2. Class formation loop (the paper's Fig. 4), ``N = n_start, n_start + 1, ...``:
   cluster the members' (f1, f2) into N classes by competitive learning
   (:func:`~vibrogym.identification.lvq.competitive_clustering`); for each class build the
   class model of eq. 4 from the class centre frequencies (the least-squares optimum = the
   members' mean) with the mode shapes (modal input/output coefficients) and damping of the
   member nearest the centre (the paper says only that the shapes barely change); design an
   LQG (LQR with the env's weights ``(Q, rho0 R)`` + steady-state Kalman filter); close the
   loop of *every member's own simulation model* with its class's output-feedback
   controller and require all closed-loop eigenvalues inside ``|z| < stability_radius``
   (the paper's criterion) **and** its tip-impulse cost (:func:`_impulse_costs`, design
   weights, no noise) within ``1 + cost_tolerance`` of the cost with the member's own
   matched design. If any member fails, ``N -> N + 1``. With stability alone a single
   class covers our 160 systems (our LQG is far more tolerant of frequency mismatch than the
   paper's LQR); the cost criterion splits the grid as finely as the controller's
   sensitivity demands: tolerance 0.2 / 0.1 / 0.05 / 0.02 gives 5 / 6 / 11 / 36 classes
   (default 0.02: 36, the paper 32; built in about 70 s, cached).
3. Per class, re-weight until every member meets one common closed-loop specification (the
   source's sec. 4.1, "uniform CL performance"): the region (:class:`~vibrogym.baselines.
   pole_region.PoleRegion`) of decay rate ``>= region_decay_rate`` (1/s) and damping ratio
   ``>= region_damping``; by default (``None``) the decay rate the nominal design
   (``TableConfig.nominal``, the 2 g configuration, weight ``rho0``) achieves on its own
   simulation model (7.7 1/s on 100/100 mm limbs: its first closed-loop mode). The weight is
   the largest ``rho0 * rho_factor^k`` that puts every member's closed-loop poles in the
   region (:func:`~vibrogym.baselines.pole_region.weight_into_region`): heavier, slower
   classes get more control, lighter, faster ones less. ``reweight=False`` keeps ``rho0``
   for every class (table v2, where the disc ``|z| <= 0.997`` never bound).
4. Train an LVQ1 network (one prototype per class) on the members' (f1, f2) -> class.

Frequencies are *apparent* frequencies at the control rate
(:func:`~vibrogym.identification.spectral.apparent_frequency`), what the online spectral
estimate can see; a class model is built from its members' mean *true* frequencies.

Online (:class:`LVQSwitchingController`)
----------------------------------------
Every ``window`` samples (the paper's R = 512 or 256) estimate f1, f2 from the PSD of the
last ``window`` measured samples, classify with the LVQ network and, if the class changed,
switch the model, LQR gain and Kalman gain. A window whose spectral peaks stand less than
``min_prominence`` above the PSD's median (no vibration to read) keeps the current class.

State hand-over at a switch: the prior estimate is mapped so that the new model predicts
the same outputs for the next two samples as the old one, ``O_new xbar_new = O_old
xbar_old`` with ``O = [C; C Ad]`` (least squares if ``O_new`` is not square). Optionally a
known Schroeder multisine (``excitation_v``, the paper's +-20 V identification signal) is
added to the command and fed to the estimator.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vibrogym.baselines.base import BaseController
from vibrogym.baselines.lqg import LQGController, ObserverController
from vibrogym.baselines.pole_region import PoleRegion, decay_and_damping, weight_into_region
from vibrogym.errors import ParameterError, ShapeError, check_range
from vibrogym.identification.lvq import LVQ1, competitive_clustering
from vibrogym.identification.spectral import (
    apparent_frequency,
    estimate_natural_frequencies,
    schroeder_multisine,
)
from vibrogym.envs.inverted_l import DESIGN_CONTROL_WEIGHT
from vibrogym.plants import inverted_l as plant
from vibrogym.plants.linear import LinearModel, filter_outputs, modal_model

__all__ = [
    "TableConfig",
    "SwitchingTable",
    "antialias_filter",
    "build_table",
    "cache_dir",
    "closed_loop_matrix",
    "closed_loop_poles",
    "closed_loop_radii",
    "design_class",
    "design_lqg",
    "member_models",
    "region_weight",
    "table_region",
    "SwitchedObserver",
    "LVQSwitchingController",
]

#: Bump when the algorithm of :func:`build_table` changes (part of the cache key).
TABLE_VERSION = 3


def cache_dir(path=None) -> Path:
    """Cache folder: ``path``, else ``$VIBROGYM_CACHE``, else ``~/.cache/vibrogym``."""
    if path is not None:
        return Path(path)
    env = os.environ.get("VIBROGYM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "vibrogym"


# ----------------------------------------------------------------------------- design tools
def design_lqg(
    model: LinearModel,
    dt: float,
    Q,
    R,
    W,
    V,
    *,
    action_scale=220.0,
    name: str = "lqg",
    antialias: plant.AntiAliasFilter | None = None,
) -> LQGController:
    """LQG for a continuous modal model (ZOH at ``dt``), designed in scaled coordinates.

    The modal states of the inverted-L are in sqrt(kg) m (1e-5 ... 1e-4) while its sensor
    gains are ~1e5 V per unit, which makes the Riccati equations badly scaled (python-control's
    DARE refuses them). A diagonal change of state ``x = T z`` with ``T`` from the output
    gains of each mode (positions by ``1/|c_k|``, velocities by ``w_k/|c_k|``) fixes that; the
    controller's input-output behaviour does not depend on the state coordinates.
    ``W`` is the covariance of the disturbance input ``E`` (held over a sample), ``V`` of
    the sensor noise. ``antialias``: the acquisition filter, put in series with the sensors
    (:func:`~vibrogym.plants.linear.filter_outputs`); its states (of the order of volts)
    are not scaled.
    """
    full = model if antialias is None else filter_outputs(model, antialias.model())
    dm = full.discretize(dt)
    n = model.n_states
    s = np.ones(dm.Ad.shape[0])
    cols = np.abs(model.C).max(axis=0)
    omega = np.sqrt(np.maximum(-np.diag(model.A, -1)[0::2], 0.0)) if n % 2 == 0 else None
    for i in range(0, n - 1, 2):
        c = cols[i] if cols[i] > 0 else 1.0
        s[i] = 1.0 / c
        s[i + 1] = (omega[i // 2] if omega is not None and omega[i // 2] > 0 else 1.0) / c
    Ti, T = np.diag(1.0 / s), np.diag(s)
    return LQGController(
        Ti @ dm.Ad @ T,
        Ti @ dm.Bd,
        dm.C @ T,
        dm.D,
        Q,
        R,
        W,
        V,
        G=Ti @ dm.Ed,
        H=dm.F,
        action_scale=action_scale,
        dt=dt,
        name=name,
    )


def closed_loop_matrix(Ap, Bp, Cp, Dp, Ac, Bc, Cc, Dc) -> np.ndarray:
    """Closed-loop state matrix of the plant ``(Ap, Bp, Cp, Dp)`` with the controller
    ``xc+ = Ac xc + Bc y``, ``u = Cc xc + Dc y`` (the algebraic loop through ``Dc Dp`` solved)."""
    m = Bp.shape[1]
    M = np.linalg.inv(np.eye(m) - Dc @ Dp)
    Ku = M @ Dc @ Cp  # u = Ku x + Kc xc
    Kc = M @ Cc
    top = np.hstack([Ap + Bp @ Ku, Bp @ Kc])
    bot = np.hstack([Bc @ (Cp + Dp @ Ku), Ac + Bc @ Dp @ Kc])
    return np.vstack([top, bot])


def _spectral_radius(A) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A))))


class SwitchedObserver(ObserverController):
    """:class:`ObserverController` whose model and gains can be replaced mid-episode.

    Adds ``switch(...)`` (new matrices, the prior estimate handed over) and an optional
    known additive command ``offset`` (physical units) in :meth:`act`, which the estimator
    sees like the rest of the (clipped) command.
    """

    supports_batch = False  # one observation at a time (batches: baselines.batch.PerCopy)

    def switch(self, Ad, Bd, C, D, K, Mx, Mw=None, xbar=None) -> None:
        counters = (self._saturated, self._steps)
        ObserverController.__init__(
            self, Ad, Bd, C, D, K, Mx, Mw, action_scale=self.scale, name=self.name
        )
        self._saturated, self._steps = counters
        if xbar is not None:
            xbar = np.asarray(xbar, dtype=float)
            if xbar.shape != (self.n_states,):
                raise ShapeError(f"xbar has shape {xbar.shape}, expected ({self.n_states},)")
            self._xbar = xbar.copy()

    @property
    def prior_estimate(self) -> np.ndarray:
        """``x_hat[k|k-1]`` for the next measurement."""
        return self._xbar.copy()

    def act(self, observation, offset=None) -> np.ndarray:
        if offset is None:
            return super().act(observation)
        y = np.asarray(observation, dtype=float)
        if y.shape != (self.C.shape[0],) or not np.all(np.isfinite(y)):
            raise ShapeError(
                f"observation must be finite with shape ({self.C.shape[0]},), got {y.shape}"
            )
        off = np.zeros(self.K.shape[0]) if offset is None else np.asarray(offset, dtype=float)
        x_hat = self._Hx @ np.concatenate([self._xbar, self._q]) + self._Hy @ y
        # with D != 0 the offset also enters the measurement update (y - D u)
        x_hat = x_hat + np.linalg.solve(
            np.eye(self.n_states) - self.Mx @ self.D @ self.K, -self.Mx @ self.D @ off
        )
        u = -self.K @ x_hat + off
        action = np.clip(u / self.scale, -1.0, 1.0)
        self._saturated += bool(np.any(np.abs(u / self.scale) > 1.0))
        u = action * self.scale
        e = y - self.C @ self._xbar - self.D @ u
        self._x_hat = self._xbar + self.Mx @ e
        self._xbar = self.Ad @ self._x_hat + self.Bd @ u + self.Mw @ e
        self._steps += 1
        return action


# ----------------------------------------------------------------------------- offline table
@dataclass(frozen=True)
class TableConfig:
    """Everything the offline table depends on (with the members' models, the cache key).

    Weights ``Q`` (1/V^2) and ``R`` (1/V^2) are the env's ``design_weights()``; ``process_noise_n``
    is the std of the tip force per sample (N) for the Kalman filters, ``sensor_noise_v`` the
    (fictitious) sensor noise std (V); defaults = the env's ``design_noise()``.

    Step 3's region: ``region_decay_rate`` (1/s) and ``region_damping`` (-), ``None`` = the
    value the design of ``nominal`` ((vertical, horizontal, tip mass) in m, m, kg) with
    weight ``rho0`` achieves on its own simulation model. The damping default is 0 (off):
    the apparent damping of a pole near the Nyquist frequency is bounded whatever the
    weight (the 74/95 mm, 2 g member's f2 = 99.6 Hz reaches 0.019 at most, the nominal's
    minimum is 0.020). ``reweight=False``: every class keeps ``rho0``.
    """

    grid: tuple = field(default_factory=lambda: tuple(plant.paper_grid()))
    dt: float = 0.005
    check_modes: int = 6
    design_modes: int = 2
    Q: tuple = ((0.04, 0.0), (0.0, 0.04))
    R: tuple = ((DESIGN_CONTROL_WEIGHT / 220.0**2, 0.0), (0.0, DESIGN_CONTROL_WEIGHT / 220.0**2))
    process_noise_n: float = 0.01
    sensor_noise_v: float = 1.0
    rho0: float = 1.0
    cost_tolerance: float = 0.02
    rho_factor: float = 2**0.25
    rho_min: float = 1e-4
    rho_max: float = 1e8
    antialias_order: int = plant.DEFAULT_ANTIALIAS.order
    antialias_cutoff_hz: float = plant.DEFAULT_ANTIALIAS.cutoff_hz
    stability_radius: float = 0.9999
    nominal: tuple = (0.100, 0.100, 0.002)
    region_decay_rate: float | None = None
    region_damping: float | None = 0.0
    reweight: bool = True
    n_start: int = 1
    seed: int = 0
    cluster_epochs: int = 30
    lvq_epochs: int = 200
    lvq_learning_rate: float = 0.02
    action_scale: float = 220.0

    def to_json(self) -> str:
        d = asdict(self)
        d["grid"] = [list(map(float, g)) for g in self.grid]
        return json.dumps(d, sort_keys=True)


@dataclass
class SwitchingTable:
    """The offline result: classes, their models and gains, the trained LVQ network."""

    key: str
    config: TableConfig
    member_features: np.ndarray  # (n, 2) apparent f1, f2 (Hz)
    member_labels: np.ndarray  # (n,)
    member_radius: np.ndarray  # (n,) closed-loop spectral radius with the final class gains
    member_decay: np.ndarray  # (n,) slowest closed-loop decay rate (1/s), final class gains
    region: np.ndarray  # (2,) the step-3 region: min decay rate (1/s), min damping ratio
    centres: np.ndarray  # (N, 2) class centres in feature space (Hz)
    class_freqs: np.ndarray  # (N, 2) true centre frequencies of the class models (Hz)
    rho: np.ndarray  # (N,) control-weight multiplier per class
    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    D: np.ndarray
    K: np.ndarray
    Mx: np.ndarray
    Mw: np.ndarray
    prototypes: np.ndarray
    prototype_labels: np.ndarray
    classes_tried: np.ndarray  # the N values of the formation loop
    loaded_from_cache: bool = False

    @property
    def n_classes(self) -> int:
        return self.centres.shape[0]

    def lvq(self) -> LVQ1:
        return LVQ1(self.n_classes).set_weights(self.prototypes, self.prototype_labels)

    def classify(self, freqs) -> np.ndarray:
        """Class index of each (f1, f2) row (apparent frequencies, Hz)."""
        return self.lvq().predict(np.atleast_2d(freqs))

    def gains(self, c: int):
        """``(Ad, Bd, C, D, K, Mx, Mw)`` of class ``c``."""
        return tuple(getattr(self, k)[c] for k in ("Ad", "Bd", "C", "D", "K", "Mx", "Mw"))

    def member_closed_loop_radius(self, model, c: int) -> float:
        """Closed-loop spectral radius of a discrete plant model with class ``c``'s controller."""
        ctrl = ObserverController(*self.gains(c), action_scale=self.config.action_scale)
        return _spectral_radius(
            closed_loop_matrix(model.Ad, model.Bd, model.C, model.D, *ctrl.realization())
        )


def antialias_filter(cfg: TableConfig) -> plant.AntiAliasFilter | None:
    """The acquisition filter of the config (``antialias_order = 0``: none)."""
    if cfg.antialias_order == 0:
        return None
    return plant.AntiAliasFilter(int(cfg.antialias_order), float(cfg.antialias_cutoff_hz))


def member_models(cfg: TableConfig, vertical: float, horizontal: float, tip_mass: float):
    """One configuration's table inputs: apparent and true (f1, f2) (Hz), its simulation
    model (``check_modes`` modes, static correction, filter; ZOH at ``dt``) and its
    ``design_modes`` design model. Lengths in m, mass in kg."""
    p = plant.InvertedLParams(
        vertical_length=vertical, horizontal_length=horizontal, tip_mass=tip_mass
    )
    sim = plant.linear_model(
        p, cfg.check_modes, static_correction=True, antialias=antialias_filter(cfg)
    ).discretize(cfg.dt)
    f = plant.modal_analysis(p, max(cfg.check_modes, cfg.design_modes)).omega[:2] / (2 * np.pi)
    return apparent_frequency(f, 1.0 / cfg.dt), f, sim, plant.linear_model(p, cfg.design_modes)


def _member_data(cfg: TableConfig):
    feats, freqs, sims, designs = zip(*(member_models(cfg, *g) for g in cfg.grid))
    return np.array(feats), np.array(freqs), list(sims), list(designs)


def _key(cfg: TableConfig, sims) -> str:
    h = hashlib.sha256()
    h.update(f"lvq_switching table v{TABLE_VERSION}".encode())
    h.update(cfg.to_json().encode())
    for s in sims:  # the plant itself: any change of the physics changes the key
        for a in (s.Ad, s.Bd, s.C, s.D):
            h.update(np.ascontiguousarray(np.round(a, 12)).tobytes())
    return h.hexdigest()


def _class_model(design: LinearModel, freqs_hz) -> LinearModel:
    """Eq. 4 with the class centre frequencies and a member's shapes and damping."""
    r = design.n_states // 2
    w = np.sqrt(-np.diag(design.A, -1)[0::2])
    zeta = -design.A[1::2, 1::2].diagonal() / (2 * w)
    omega = np.asarray(freqs_hz, dtype=float)[:r] * 2 * np.pi
    return modal_model(
        omega, zeta, design.B[1::2], design.C[:, 0::2], disturbance_shapes=design.E[1::2]
    )


def design_class(cfg, design_member, freqs, rho):
    """The LQG of one class: the class model of ``design_member`` ((vertical, horizontal,
    tip mass) in m, m, kg) at the class's natural frequencies ``freqs`` (Hz), control weight
    ``rho * R``, the table's noise levels and acquisition filter (``cfg``: :class:`TableConfig`)."""
    W = np.array([[cfg.process_noise_n**2]])
    V = cfg.sensor_noise_v**2 * np.eye(2)
    return design_lqg(
        _class_model(design_member, freqs),
        cfg.dt,
        np.array(cfg.Q),
        rho * np.array(cfg.R),
        W,
        V,
        action_scale=cfg.action_scale,
        antialias=antialias_filter(cfg),
    )


def _impulse_costs(ctrl, sims, members, cfg) -> np.ndarray:
    """Cost ``sum_k z'Qz + u'Ru`` (design weights ``Q``, ``R``; no saturation, no noise) of
    each member's tip-impulse response (1 N s) in closed loop with ``ctrl`` (unsaturated).

    From the discrete Lyapunov equation of the closed loop of the member's simulation model
    and the controller's realization (:func:`closed_loop_matrix`); the impulse puts the
    member's state at ``Ed / dt`` times ``dt`` (a 1 N s force held over one sample).
    """
    import scipy.linalg

    Ac, Bc, Cc, Dc = ctrl.realization()
    Q, R = np.array(cfg.Q), np.array(cfg.R)
    out = []
    for i in members:
        s = sims[i]
        Acl = closed_loop_matrix(s.Ad, s.Bd, s.C, s.D, Ac, Bc, Cc, Dc)
        m = s.Bd.shape[1]
        M = np.linalg.inv(np.eye(m) - Dc @ s.D)
        U = M @ np.hstack([Dc @ s.C, Cc])  # u = U [x; xc]
        Z = np.hstack([s.C, np.zeros((s.C.shape[0], Ac.shape[0]))]) + s.D @ U
        W = Z.T @ Q @ Z + U.T @ R @ U
        P = scipy.linalg.solve_discrete_lyapunov(Acl.T, (W + W.T) / 2)
        x0 = np.concatenate([s.Ed[:, 0] / s.dt, np.zeros(Ac.shape[0])])
        out.append(float(x0 @ P @ x0))
    return np.array(out)


def closed_loop_poles(ctrl, sims, members) -> list[np.ndarray]:
    """Closed-loop eigenvalues of controller ``ctrl`` with each simulation model ``sims[i]``
    (:class:`~vibrogym.plants.linear.DiscreteModel`), ``i`` in ``members``."""
    real = ctrl.realization()
    return [
        np.linalg.eigvals(closed_loop_matrix(sims[i].Ad, sims[i].Bd, sims[i].C, sims[i].D, *real))
        for i in members
    ]


def closed_loop_radii(ctrl, sims, members) -> np.ndarray:
    """Spectral radius of the closed loop of ``ctrl`` with each ``sims[i]``, ``i`` in ``members``."""
    return np.array([np.abs(z).max() for z in closed_loop_poles(ctrl, sims, members)])


def table_region(cfg: TableConfig) -> PoleRegion:
    """Step 3's region: ``cfg.region_decay_rate`` / ``cfg.region_damping``, each ``None``
    replaced by what the ``rho0`` design of ``cfg.nominal`` achieves on its own simulation
    model."""
    _, f, sim, design = member_models(cfg, *cfg.nominal)
    ctrl = design_class(cfg, design, f, cfg.rho0)
    got = PoleRegion.achieved_by(closed_loop_poles(ctrl, [sim], [0])[0], cfg.dt)
    return PoleRegion(
        got.min_decay_rate if cfg.region_decay_rate is None else float(cfg.region_decay_rate),
        got.min_damping if cfg.region_damping is None else float(cfg.region_damping),
    )


def region_weight(cfg: TableConfig, region: PoleRegion, design, freqs, sims, members):
    """Step 3 for one class: ``(rho, ctrl)``, the largest weight (a power of
    ``cfg.rho_factor`` times ``rho0``) whose design (:func:`design_class` of the model
    ``design`` at ``freqs``, Hz) puts every member's closed-loop poles in ``region``."""
    return weight_into_region(
        lambda r: design_class(cfg, design, freqs, r),
        lambda c: closed_loop_poles(c, sims, members),
        region,
        cfg.dt,
        rho0=cfg.rho0,
        factor=cfg.rho_factor,
        rho_min=cfg.rho_min,
        rho_max=cfg.rho_max,
    )


def build_table(
    cfg: TableConfig | None = None,
    *,
    cache: str | os.PathLike | None = None,
    use_cache: bool = True,
) -> SwitchingTable:
    """Run the offline class formation (see the module docstring), cached on disk.

    The cache file ``lvq_table_<key>.npz`` in :func:`cache_dir` is keyed by a SHA-256 of
    the config, :data:`TABLE_VERSION` and every member's simulation model, so any change of
    the plant, the grid or a design parameter builds a new table.
    """
    cfg = TableConfig() if cfg is None else cfg
    check_range("stability_radius", cfg.stability_radius, 0.0, 1.0)
    check_range("rho_factor", cfg.rho_factor, 1.0 + 1e-9, 1e3)
    check_range("rho_min", cfg.rho_min, 1e-12, cfg.rho0)
    feats, freqs, sims, designs = _member_data(cfg)
    key = _key(cfg, sims)
    path = cache_dir(cache) / f"lvq_table_{key[:24]}.npz"
    if use_cache and path.exists():
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) == key:
                data = {k: z[k] for k in z.files if k != "key"}
                return SwitchingTable(key=key, config=cfg, loaded_from_cache=True, **data)
    n = len(cfg.grid)
    own = (
        np.array(
            [
                _impulse_costs(design_class(cfg, designs[i], freqs[i], cfg.rho0), sims, [i], cfg)[0]
                for i in range(n)
            ]
        )
        if np.isfinite(cfg.cost_tolerance)
        else None
    )
    for N in range(int(cfg.n_start), n + 1):
        centres, labels = competitive_clustering(feats, N, seed=cfg.seed, epochs=cfg.cluster_epochs)
        classes, ok = [], True
        for c in range(N):
            members = np.flatnonzero(labels == c)
            true_centre = freqs[members].mean(axis=0)
            medoid = members[np.argmin(((freqs[members] - true_centre) ** 2).sum(axis=1))]
            try:
                ctrl = design_class(cfg, designs[medoid], true_centre, cfg.rho0)
                stable = bool(np.all(closed_loop_radii(ctrl, sims, members) < cfg.stability_radius))
                if stable and own is not None:  # (a finite cost_tolerance)
                    cost = _impulse_costs(ctrl, sims, members, cfg)
                    stable = bool(np.all(cost <= (1.0 + cfg.cost_tolerance) * own[members]))
            except (ValueError, ArithmeticError, np.linalg.LinAlgError, Warning):
                stable = False
            if not stable:
                ok = False
                break
            classes.append((members, medoid, true_centre))
        if ok:
            break
    else:
        raise ParameterError(
            "class formation did not converge: some member is unstable with "
            "every class design (raise rho0 or stability_radius)"
        )
    tried = np.arange(int(cfg.n_start), N + 1)
    mats: dict[str, list[np.ndarray]] = {k: [] for k in ("Ad", "Bd", "C", "D", "K", "Mx", "Mw")}
    rho = np.empty(N)
    radius = np.empty(n)
    region = table_region(cfg)
    decay = np.empty(n)
    for c, (members, medoid, true_centre) in enumerate(classes):
        if cfg.reweight:
            r, ctrl = region_weight(cfg, region, designs[medoid], true_centre, sims, members)
        else:
            r, ctrl = cfg.rho0, design_class(cfg, designs[medoid], true_centre, cfg.rho0)
        poles = closed_loop_poles(ctrl, sims, members)
        rho[c] = r
        radius[members] = [np.abs(z).max() for z in poles]
        decay[members] = [decay_and_damping(z, cfg.dt)[0].min() for z in poles]
        for k, v in zip(mats, (ctrl.Ad, ctrl.Bd, ctrl.C, ctrl.D, ctrl.K, ctrl.Mx, ctrl.Mw)):
            mats[k].append(v)
    net = LVQ1(N).fit(
        feats, labels, epochs=cfg.lvq_epochs, learning_rate=cfg.lvq_learning_rate, seed=cfg.seed
    )
    data = dict(
        member_features=feats,
        member_labels=labels,
        member_radius=radius,
        member_decay=decay,
        region=np.array([region.min_decay_rate, region.min_damping]),
        centres=centres,
        class_freqs=np.array([t for _, _, t in classes]),
        rho=rho,
        prototypes=net.prototypes,
        prototype_labels=net.prototype_labels,
        classes_tried=tried,
        **{k: np.array(v) for k, v in mats.items()},
    )
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, key=np.array(key), **data)
        os.replace(tmp, path)
    return SwitchingTable(key=key, config=cfg, **data)


def table_config_from_env(env, grid=None, **overrides) -> TableConfig:
    """:class:`TableConfig` with the env's sample time, weights, noise and model orders."""
    u = env.unwrapped
    Q, R = u.design_weights()
    noise = u.design_noise()
    facts = u.design_parameters()
    kw: dict[str, Any] = dict(
        dt=float(u.dt),
        Q=tuple(map(tuple, np.asarray(Q, float))),
        R=tuple(map(tuple, np.asarray(R, float))),
        check_modes=int(facts["sim_modes"]),
        design_modes=int(facts["design_modes"]),
        process_noise_n=float(np.max(noise["disturbance_std"])),
        sensor_noise_v=float(np.max(noise["sensor_std"])),
        action_scale=float(np.asarray(u.action_scale).ravel()[0]),
    )
    nom = facts["nominal"]
    kw["nominal"] = (float(nom.vertical_length), float(nom.horizontal_length), float(nom.tip_mass))
    filt = facts["antialias"]
    kw.update(
        antialias_order=0 if filt is None else int(filt.order),
        antialias_cutoff_hz=plant.DEFAULT_ANTIALIAS.cutoff_hz
        if filt is None
        else float(filt.cutoff_hz),
    )
    if grid is not None:
        kw["grid"] = tuple(tuple(map(float, g)) for g in grid)
    kw.update(overrides)
    return TableConfig(**kw)


# ----------------------------------------------------------------------------- online
class LVQSwitchingController(BaseController):
    """Online classification switching (see the module docstring).

    Parameters
    ----------
    table : :class:`SwitchingTable`.
    window : R, samples between identifications (the paper: 512 or 256).
    initial_class : class used until the first switch (e.g. that of the 2 g design).
    channels : sensor columns whose PSDs are summed (default both).
    min_prominence : smallest peak-to-median PSD ratio of both peaks for a switch.
    excitation_v : peak of the known multisine added to the command (V; 0 = off).
    """

    name = "lvq_switching"

    def __init__(
        self,
        table: SwitchingTable,
        *,
        window: int = 512,
        initial_class: int = 0,
        channels=None,
        min_prominence: float = 20.0,
        excitation_v: float = 0.0,
    ):
        super().__init__((2,))
        self.table = table
        self.window = int(check_range("window", window, 32, 10**6))
        self.initial_class = int(
            check_range("initial_class", initial_class, 0, table.n_classes - 1)
        )
        self.channels = channels
        self.min_prominence = check_range("min_prominence", min_prominence, 0.0, np.inf)
        self.excitation_v = check_range(
            "excitation_v", excitation_v, 0.0, table.config.action_scale
        )
        self._lvq = table.lvq()
        fs = 1.0 / table.config.dt
        f = table.member_features
        self.f_range = (max(0.5 * f[:, 0].min(), 1.0), fs / 2)
        self._excitation = (
            schroeder_multisine(1024, fs, (2.0, fs / 2 - 1.0), self.excitation_v, 2, period=1024)
            if self.excitation_v
            else None
        )
        self.observer = SwitchedObserver(
            *table.gains(self.initial_class), action_scale=table.config.action_scale, name=self.name
        )
        # the episode (reset()): samples since the last identification, and each accepted
        # identification's (step, f1 (Hz), f2 (Hz), class)
        self._buffer: list[np.ndarray]
        self.history: list[tuple[int, float, float, int]]
        self.reset()

    @classmethod
    def from_env(
        cls,
        env,
        window: int = 512,
        *,
        grid=None,
        cache=None,
        initial_tip_mass=None,
        table_overrides: dict | None = None,
        **kwargs,
    ) -> "LVQSwitchingController":
        """Build (or load) the table for ``env`` and start in the class of its nominal
        configuration (or of ``initial_tip_mass``, kg, on the nominal limbs)."""
        cfg = table_config_from_env(env, grid, **(table_overrides or {}))
        table = build_table(cfg, cache=cache)
        nom = env.unwrapped.design_parameters()["nominal"]
        mass = nom.tip_mass if initial_tip_mass is None else initial_tip_mass
        f0 = plant.natural_frequencies(nom.vertical_length, nom.horizontal_length, mass, 2)
        c0 = int(table.classify(apparent_frequency(f0, 1.0 / cfg.dt))[0])
        return cls(table, window=window, initial_class=c0, **kwargs)

    def reset(self, seed: int | None = None) -> None:
        self.current = self.initial_class
        Ad, Bd, C, D, K, Mx, Mw = self.table.gains(self.current)
        self.observer.switch(Ad, Bd, C, D, K, Mx, Mw)
        self.observer.reset()
        self._buffer = []
        self._k = 0
        self.switches = 0
        self.identifications = 0
        self.rejected = 0
        self.history = []  # (step, f1, f2, class)

    def _classify_window(self) -> None:
        y = np.asarray(self._buffer)
        self._buffer = []
        self.identifications += 1
        est = estimate_natural_frequencies(
            y, 1.0 / self.table.config.dt, 2, self.f_range, channels=self.channels
        )
        if not est.found or np.min(est.prominence) < self.min_prominence:
            self.rejected += 1
            return
        c = int(self._lvq.predict(est.frequencies[None, :])[0])
        self.history.append((self._k, float(est.frequencies[0]), float(est.frequencies[1]), c))
        if c != self.current:
            old = self.observer
            O_old = np.vstack([old.C, old.C @ old.Ad])
            Ad, Bd, C, D, K, Mx, Mw = self.table.gains(c)
            O_new = np.vstack([C, C @ Ad])
            xbar = np.linalg.lstsq(O_new, O_old @ old.prior_estimate, rcond=None)[0]
            self.observer.switch(Ad, Bd, C, D, K, Mx, Mw, xbar=xbar)
            self.current = c
            self.switches += 1

    def act(self, observation) -> np.ndarray:
        y = np.asarray(observation, dtype=float).reshape(-1)
        self._buffer.append(y)
        if len(self._buffer) >= self.window:
            self._classify_window()
        off = (
            None
            if self._excitation is None
            else self._excitation[self._k % self._excitation.shape[0]]
        )
        self._k += 1
        return self.observer.act(y, offset=off)

    def episode_info(self) -> dict[str, Any]:
        return {
            "class": self.current,
            "switches": self.switches,
            "identifications": self.identifications,
            "rejected_windows": self.rejected,
            "history": list(self.history),
            "n_classes": self.table.n_classes,
            **self.observer.episode_info(),
        }
