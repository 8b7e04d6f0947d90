"""Steel inverted-L frame with two surface-bonded PZT actuator/sensor pairs.

Source: Kumar, Singh, Chandrawat, "Adaptive vibration control of smart structures" (the
inverted-L paper in ``shared/seeds``), section 2 and Tables 1-2; digest section 2.

Model
-----
* Geometry: a vertical limb clamped at the base (0, 0) up to (0, Lv), and a horizontal limb
  rigidly joined at its top, from (0, Lv) to (Lh, Lv). A lumped tip mass (payload) sits at
  the free end of the horizontal limb (translational inertia only).
* Finite elements: 2-D Euler-Bernoulli frame elements, 3 DOF per node (u_x, u_y, theta_z),
  consistent mass (:mod:`vibrogym.plants.frame_fem`); 12 elements by default as in the paper,
  6 per limb, with nodes at every patch edge.
* Bending plane: the frame bends in the plane of the L about the weak axis of the
  10 mm x 1 mm cross-section (I = b t^3 / 12). This is the only reading that gives
  frequencies of the published order (the strong axis gives kHz).
* Materials: steel E = 210 GPa (Table 1 prints "210 MPa", a typo), rho = 7800 kg/m^3;
  PZT E = 64 GPa, rho = 7650 kg/m^3, d31 = d32 = 171 pm/V, nu = 0.28 (Table 2).

Patch sites (Table 1 gives x1 = 50, x2 = 10, x3 = 20, x4 = 5 mm without its figure)
-----------------------------------------------------------------------------------
Decision: four single-layer patches, 20 mm long (``x3``, Table 1's patch length), bonded on
one face; on each limb the actuator comes first and its sensor follows after a gap
``x4 = 5 mm``:

* vertical limb, from ``x2 = 10 mm`` above the clamp: actuator 1 on [10, 30] mm,
  sensor 1 on [35, 55] mm, where the first mode strains the limb most;
* horizontal limb, from ``x4 = 5 mm`` beyond the joint: actuator 2 on [5, 25] mm,
  sensor 2 on [30, 50] mm, so the patch group ends at ``x1 = 50 mm``.

This is the one reading of Table 1 in which every number has a role, all patches fit on
every limb length of the paper's grid (>= 74 mm), and it gives the published natural
frequencies within 10 % (the test ``tests/test_inverted_l_plant.py`` states the errors:
2 g: -6.5, -5.2, -9.5 %; 10 g: +7.9, +8.8, +7.5 %). A collocated reading (actuator and
sensor on opposite faces of one span) gives up to 15 % error. Each patch adds its stiffness
(transformed section about the laminate's neutral axis) and its mass over its span; the
bond layer is neglected.

Electromechanics (eqs. 6-8)
---------------------------
* Actuator: equal and opposite moments ``M_f = Psi V`` on the rotations of the patch-end
  nodes, with ``Psi = d31 b E_p E_s (t_p t_s + t_s^2) / (2 (E_p t_p + E_s t_s))`` (eq. 8;
  its ``t_b`` read as the steel thickness t_s).
* Sensor: ``V = Gamma (theta_2 - theta_1)`` (slopes at its own patch edges) with
  ``Gamma = [0.5 (t_s + t_p)(d31 + nu d32) E_p / (1 - nu^2) b] t_p / (eps A_p)`` (eqs. 6-7).
  Table 2's permittivity, 106e-12 F/m, is a PVDF value; for PZT with d31 = 171 pm/V the
  permittivity is about 1.5e-8 F/m (e.g. PZT-5A: eps_33^T = 1700 eps_0 = 1.5e-8 F/m), which
  we use. With 106e-12 the sensor voltages would be 140 times larger (kV for mm motion).

Damping: the paper obtains damping "by modal analysis" but gives no value; we take a modal
damping ratio of 1 % for every mode (typical of a steel frame with bonded patches; e.g.
Moheimani & Fleming, *Piezoelectric Transducers for Vibration Control and Damping*, 2006,
report 0.5-2 % for such beams). It is a parameter (``damping_ratio``).

Measurement chain (:class:`AntiAliasFilter`)
--------------------------------------------
The paper's rig samples the sensor voltages at 200 Hz through "a low pass filter ...
applied in the sensing process to avoid interference of higher modes" (sec. 5; order and
cut-off not given). Without one the third mode (328 Hz at 2 g, 287 Hz at 10 g) aliases
onto 72 Hz (87 Hz), next to the second mode. :func:`linear_model` with ``antialias=``
puts an analog Butterworth low-pass filter (:func:`vibrogym.plants.linear.butterworth_lowpass`)
in series with each sensor; its states follow the modal states, and the zero-order-hold
discretization of the whole chain is exact. Default of the env: :data:`DEFAULT_ANTIALIAS`
(see its docstring for how it was chosen).

Units: SI everywhere (m, kg, s, V, N); :func:`natural_frequencies` returns Hz.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg

from vibrogym.errors import ParameterError, check_range
from vibrogym.plants.frame_fem import assemble, segment_mesh
from vibrogym.plants.linear import LinearModel, butterworth_lowpass, filter_outputs, modal_model

VERTICAL_RANGE_M = (0.074, 0.100)
HORIZONTAL_RANGE_M = (0.084, 0.100)
TIP_MASS_RANGE_KG = (0.002, 0.020)

#: The paper's 160-system grid: vertical limb, horizontal limb (m), tip mass (kg).
GRID_VERTICAL_M = (0.074, 0.085, 0.095, 0.100)
GRID_HORIZONTAL_M = (0.084, 0.090, 0.095, 0.100)
GRID_TIP_MASS_KG = tuple(round(0.002 * k, 3) for k in range(1, 11))


@dataclass(frozen=True)
class InvertedLParams:
    """Physical parameters of the inverted-L structure (SI units); defaults from Tables 1-2."""

    vertical_length: float = 0.100  # m, 74-100 mm
    horizontal_length: float = 0.100  # m, 84-100 mm
    tip_mass: float = 0.002  # kg, 2-20 g
    width: float = 0.010  # m, steel and PZT (Table 1)
    steel_thickness: float = 0.001  # m
    steel_modulus: float = 210e9  # Pa (Table 1 prints MPa: typo)
    steel_density: float = 7800.0  # kg/m^3
    pzt_thickness: float = 0.001  # m
    pzt_modulus: float = 64e9  # Pa
    pzt_density: float = 7650.0  # kg/m^3
    pzt_d31: float = 171e-12  # m/V
    pzt_d32: float = 171e-12  # m/V
    pzt_poisson: float = 0.28
    pzt_permittivity: float = 1.5e-8  # F/m (see module docstring; Table 2's 106e-12 is PVDF)
    patch_length: float = 0.020  # m (Table 1, x3)
    patch_gap: float = 0.005  # m between an actuator and its sensor (Table 1, x4)
    vertical_patch_start: float = 0.010  # m above the clamp (Table 1, x2)
    horizontal_patch_start: float = 0.005  # m beyond the joint (Table 1, x4)
    n_elements: int = 12
    damping_ratio: float = 0.01

    def __post_init__(self):
        check_range("vertical_length", self.vertical_length, *VERTICAL_RANGE_M, unit="m")
        check_range("horizontal_length", self.horizontal_length, *HORIZONTAL_RANGE_M, unit="m")
        check_range("tip_mass", self.tip_mass, *TIP_MASS_RANGE_KG, unit="kg")
        check_range("damping_ratio", self.damping_ratio, 0.0, 0.5)
        if not isinstance(self.n_elements, (int, np.integer)) or self.n_elements < 6:
            raise ParameterError(f"n_elements = {self.n_elements!r} must be an integer >= 6")
        for name in (
            "width",
            "steel_thickness",
            "steel_modulus",
            "steel_density",
            "pzt_thickness",
            "pzt_modulus",
            "pzt_density",
            "pzt_permittivity",
            "patch_length",
        ):
            check_range(name, getattr(self, name), np.finfo(float).tiny, np.inf)
        check_range("patch_gap", self.patch_gap, 0.0, np.inf, unit="m")
        check_range("pzt_poisson", self.pzt_poisson, 0.0, 0.4999)
        for limb, start, length in (
            ("vertical", self.vertical_patch_start, self.vertical_length),
            ("horizontal", self.horizontal_patch_start, self.horizontal_length),
        ):
            end = start + 2 * self.patch_length + self.patch_gap
            if start < 0 or end > length:
                raise ParameterError(
                    f"{limb}_patch_start = {start!r} m puts the patches on [{start:g}, {end:g}] m, "
                    f"outside the {limb} limb [0, {length:g}] m"
                )

    # -- electromechanical coefficients ------------------------------------------------------
    @property
    def actuator_gain(self) -> float:
        """Psi (N m / V), eq. 8: moment at each patch edge per volt."""
        Ep, Es, tp, ts = (
            self.pzt_modulus,
            self.steel_modulus,
            self.pzt_thickness,
            self.steel_thickness,
        )
        return self.pzt_d31 * self.width * Ep * Es * (tp * ts + ts**2) / (2 * (Ep * tp + Es * ts))

    @property
    def sensor_gain(self) -> float:
        """Gamma (V / rad), eqs. 6-7: sensor voltage per slope difference across the patch."""
        tp, ts, nu = self.pzt_thickness, self.steel_thickness, self.pzt_poisson
        charge = (
            0.5
            * (ts + tp)
            * (self.pzt_d31 + nu * self.pzt_d32)
            * self.pzt_modulus
            / (1 - nu**2)
            * self.width
        )
        return charge * tp / (self.pzt_permittivity * self.width * self.patch_length)

    def sections(self):
        """(EA, EI, rhoA) of the bare steel limb and of the steel + one PZT layer laminate.

        The laminate's bending stiffness is taken about its own neutral axis (transformed
        section); its axial-bending coupling is neglected (it is second order for in-plane
        bending of a slender frame).
        """
        b, ts, tp = self.width, self.steel_thickness, self.pzt_thickness
        Es, Ep = self.steel_modulus, self.pzt_modulus
        bare = (Es * b * ts, Es * b * ts**3 / 12, self.steel_density * b * ts)
        z_na = (Es * ts * ts / 2 + Ep * tp * (ts + tp / 2)) / (Es * ts + Ep * tp)
        EI = Es * b * (ts**3 / 12 + ts * (ts / 2 - z_na) ** 2) + Ep * b * (
            tp**3 / 12 + tp * (ts + tp / 2 - z_na) ** 2
        )
        EA = Es * b * ts + Ep * b * tp
        rhoA = self.steel_density * b * ts + self.pzt_density * b * tp
        return bare, (EA, EI, rhoA)

    def patch_spans(self):
        """((limb, start, end) for actuator 1, sensor 1, actuator 2, sensor 2), in m."""
        spans = []
        for limb, start in (
            ("vertical", self.vertical_patch_start),
            ("horizontal", self.horizontal_patch_start),
        ):
            a_end = start + self.patch_length
            s_start = a_end + self.patch_gap
            spans += [(limb, start, a_end), (limb, s_start, s_start + self.patch_length)]
        return tuple(spans)


@dataclass(frozen=True)
class AntiAliasFilter:
    """Analog anti-aliasing filter of the acquisition, one per sensor channel.

    ``order`` (1-8) poles of a Butterworth low-pass with its -3 dB cut-off at
    ``cutoff_hz`` (Hz).
    """

    order: int = 2
    cutoff_hz: float = 80.0

    def __post_init__(self):
        if not isinstance(self.order, (int, np.integer)) or not 1 <= self.order <= 8:
            raise ParameterError(f"antialias order = {self.order!r} must be an integer in [1, 8]")
        check_range("antialias cutoff_hz", self.cutoff_hz, 1.0, 1e5, unit="Hz")

    def model(self) -> LinearModel:
        """The SISO filter as a :class:`~vibrogym.plants.linear.LinearModel` (V -> V)."""
        return butterworth_lowpass(int(self.order), float(self.cutoff_hz))


#: The env's default acquisition filter. Chosen (measured, docs/inverted_l.md "Measurement
#: chain"): a cut-off below the 100 Hz Nyquist frequency of the 200 Hz control rate and the
#: lowest order that attenuates the third mode (279-501 Hz over the paper's grid, 328 Hz at
#: the nominal 2 g) by >= 20 dB: second order, cut-off 80 Hz (-24.5 dB at 328 Hz; phase lag
#: 79 deg at the nominal second mode, 70 Hz, which the designs see in their model). A 4th
#: order at 80 Hz or a 2nd order at 60/100 Hz changed the nominal LQG's cost ratio by
#: < 0.01 of the open loop (docs/inverted_l.md).
DEFAULT_ANTIALIAS = AntiAliasFilter()


@dataclass(frozen=True)
class FEModel:
    """Assembled finite-element model with the base DOFs removed (SI units).

    ``M q'' + K q = Ba V + Bd f_tip``; sensor voltages ``Cs q``; tip vertical deflection
    ``tip_dof``. ``nodes`` are the coordinates of all nodes (the base node included, first).
    """

    K: np.ndarray
    M: np.ndarray
    Ba: np.ndarray  # (ndof, 2) actuator voltages -> nodal moments
    Bd: np.ndarray  # (ndof, 1) vertical tip force -> nodal force
    Cs: np.ndarray  # (2, ndof) nodal displacements -> sensor voltages
    nodes: np.ndarray
    tip_dof: int
    patch_nodes: tuple  # (edge node indices) of actuator 1, sensor 1, actuator 2, sensor 2


def _node_dof(node: int, component: int) -> int:
    """DOF index after removing the clamped base node 0 (components 0=u_x, 1=u_y, 2=theta)."""
    return 3 * (node - 1) + component


def build_fe(params: InvertedLParams) -> FEModel:
    """Assemble the frame model of :class:`InvertedLParams` (see the module docstring)."""
    p = params
    spans = p.patch_spans()
    limb_breaks = {"vertical": [0.0, p.vertical_length], "horizontal": [0.0, p.horizontal_length]}
    for limb, a, b in spans:
        limb_breaks[limb] += [a, b]
    nv = p.n_elements // 2
    yv = segment_mesh(sorted(limb_breaks["vertical"]), nv)
    xh = segment_mesh(sorted(limb_breaks["horizontal"]), p.n_elements - nv)
    nodes = np.vstack(
        [
            np.column_stack([np.zeros_like(yv), yv]),
            np.column_stack([xh[1:], np.full(xh.size - 1, p.vertical_length)]),
        ]
    )
    elements = [(i, i + 1) for i in range(len(nodes) - 1)]

    def edge_nodes(limb, a, b):
        coords, offset = (yv, 0) if limb == "vertical" else (xh, yv.size - 1)
        return (
            offset + int(np.argmin(np.abs(coords - a))),
            offset + int(np.argmin(np.abs(coords - b))),
        )

    patch_nodes = tuple(edge_nodes(*span) for span in spans)
    bare, laminate = p.sections()
    sections = [laminate if any(i <= e < j for i, j in patch_nodes) else bare for e, _ in elements]
    K, M = assemble(nodes, elements, sections)
    K, M = K[3:, 3:], M[3:, 3:]  # clamp the base node
    ndof = K.shape[0]
    tip = len(nodes) - 1
    tip_dof = _node_dof(tip, 1)
    for comp in (0, 1):  # lumped payload: translational inertia at the free end
        M[_node_dof(tip, comp), _node_dof(tip, comp)] += p.tip_mass
    Ba = np.zeros((ndof, 2))
    Cs = np.zeros((2, ndof))
    for k, (i, j) in enumerate(patch_nodes[0::2]):  # actuators: -M at edge 1, +M at edge 2
        Ba[_node_dof(i, 2), k] = -p.actuator_gain
        Ba[_node_dof(j, 2), k] = p.actuator_gain
    for k, (i, j) in enumerate(patch_nodes[1::2]):  # sensors: Gamma (theta_2 - theta_1)
        Cs[k, _node_dof(i, 2)] = -p.sensor_gain
        Cs[k, _node_dof(j, 2)] = p.sensor_gain
    Bd = np.zeros((ndof, 1))
    Bd[tip_dof, 0] = 1.0
    return FEModel(K, M, Ba, Bd, Cs, nodes, tip_dof, patch_nodes)


@dataclass(frozen=True)
class ModalData:
    """Mass-normalised modes of the FE model: ``Phi.T M Phi = I``, ``Phi.T K Phi = diag(w^2)``."""

    omega: np.ndarray  # (r,) rad/s
    Phi: np.ndarray  # (ndof, r)
    fe: FEModel


@lru_cache(maxsize=256)
def modal_analysis(params: InvertedLParams, n_modes: int = 6) -> ModalData:
    """The ``n_modes`` lowest modes of the frame (generalised symmetric eigenproblem)."""
    fe = build_fe(params)
    if not 1 <= n_modes <= fe.K.shape[0]:
        raise ParameterError(f"n_modes = {n_modes} must be in [1, {fe.K.shape[0]}]")
    w2, Phi = scipy.linalg.eigh(fe.K, fe.M, subset_by_index=[0, n_modes - 1])
    # A deterministic sign: the largest-magnitude entry of each mode shape is positive.
    signs = np.sign(Phi[np.argmax(np.abs(Phi), axis=0), np.arange(n_modes)])
    Phi = Phi * signs
    return ModalData(np.sqrt(w2), Phi, fe)


def linear_model(
    params: InvertedLParams,
    n_modes: int = 6,
    static_correction: bool = False,
    antialias: AntiAliasFilter | None = None,
) -> LinearModel:
    """Modal state-space model (eq. 4): inputs the 2 actuator voltages (V), disturbance the
    vertical tip force (N), outputs the 2 sensor voltages (V).

    State ``[eta_1, eta_1', ..., eta_r, eta_r']`` in mass-normalised modal coordinates
    (sqrt(kg) m). The paper's form (``static_correction=False``) has no feedthrough. With
    ``static_correction=True`` the static contribution of the truncated modes is added as a
    feedthrough ``D, F = G_FE(0) - G_modal(0)`` (the mode-acceleration correction), so the
    static gains equal the full FE model's; the env's simulation model uses it. (The
    actuator-to-sensor static gain is exactly zero, since a moment pair strains only its own
    patch span, while six truncated modes alone give 4 % of the first resonance peak.)

    ``antialias`` (an :class:`AntiAliasFilter`) puts the acquisition filter in series with
    both sensors (:func:`vibrogym.plants.linear.filter_outputs`): the state becomes
    ``[modal state (2 n_modes), filter states of sensor 1, of sensor 2]`` and the outputs
    are the filtered sensor voltages (then ``D = F = 0``).
    """
    md = modal_analysis(params, n_modes)
    fe = md.fe
    model = modal_model(
        md.omega,
        params.damping_ratio,
        md.Phi.T @ fe.Ba,
        fe.Cs @ md.Phi,
        disturbance_shapes=md.Phi.T @ fe.Bd,
    )
    D = F = None
    if static_correction:
        modal_static = -model.C @ np.linalg.solve(model.A, np.hstack([model.B, model.E]))
        fe_static = fe.Cs @ np.linalg.solve(fe.K, np.hstack([fe.Ba, fe.Bd]))
        D, F = np.hsplit(fe_static - modal_static, [2])
    out = LinearModel(
        model.A,
        model.B,
        model.C,
        D=D,
        E=model.E,
        F=F,
        input_names=("actuator_1_V", "actuator_2_V"),
        disturbance_names=("tip_force_N",),
        output_names=("sensor_1_V", "sensor_2_V"),
    )
    return out if antialias is None else filter_outputs(out, antialias.model())


def natural_frequencies(
    vertical_length: float, horizontal_length: float, tip_mass: float, n_modes: int = 3
) -> np.ndarray:
    """First ``n_modes`` natural frequencies (Hz) for limb lengths (m) and tip mass (kg)."""
    params = InvertedLParams(
        vertical_length=vertical_length, horizontal_length=horizontal_length, tip_mass=tip_mass
    )
    return modal_analysis(params, n_modes).omega / (2 * np.pi)


def paper_grid():
    """The paper's 160 configurations as a list of (vertical_m, horizontal_m, tip_mass_kg)."""
    return list(itertools.product(GRID_VERTICAL_M, GRID_HORIZONTAL_M, GRID_TIP_MASS_KG))
