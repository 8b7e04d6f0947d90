"""Parameters of the MBC500-like AMB spindle (SI units), with their sources or reasons.

Sources
-------
* Balini, Houtzager, Witte, Scherer, "Subspace identification and robust control of an AMB
  system", ACC 2010 (``shared/seeds/balini2010...``): the rig (MBC500: horizontal spindle on two
  radial magnetic bearings, 4 currents in, 4 gap sensors out), the per-plane order 8, the
  identification protocol (PRBS low-passed at 800 Hz, 10 kHz sampling, down-sampling by 6),
  the 2.5 kHz control rate and the decentralized internal controllers without integral
  action. The paper gives no physical numbers.
* The MBC500 manual is not available here, so the numbers below are the consistent set of
  issue 4 (chosen to be plausible for a 0.3 m bench rotor) and are documented as choices:

=========================  ==========  =========================================================
parameter                  value       reason
=========================  ==========  =========================================================
rotor mass                 0.75 kg     issue 4 set; a 0.3 m steel shaft of about 26 mm diameter
rotor length               0.30 m      issue 4 set; sets the free-free bending mode shape
transverse inertia         6.5e-3      issue 4 set (a uniform cylinder gives 5.8e-3 kg m^2; the
                           kg m^2      laminations at the bearings add)
polar inertia              2.5e-4      issue 4 set (m r^2 / 2 with r = 26 mm)
                           kg m^2
bearings at                +-0.10 m    issue 4 set, axial positions from the centre of mass
sensors at                 +-0.12 m    issue 4 set (sensors outboard of the bearings, as usual)
nominal air gap g0         0.4 mm      issue 4 set; typical 0.3-0.5 mm for radial AMBs
bias current i0            0.5 A       issue 4 set
turns per magnet N         200         issue 4 set
pole area A_pole           1.5 cm^2    issue 4 set
pole half-angle            22.5 deg    8-pole radial bearing: each horseshoe's two poles sit at
                                       +-22.5 deg from its axis, so the force along the axis is
                                       cos(22.5 deg) of the pole force (Schweitzer & Maslen,
                                       *Magnetic Bearings*, 2009, ch. 2). This factor gives the
                                       issue's k_i = 21.8 N/A and k_x = 2.72e4 N/m.
current limit              0.5 A       = i0, so neither coil current of a pair goes negative
amplifier bandwidth        400 Hz      first-order current loop; at most about 400 Hz keeps the
                                       amplifier poles below the 833 Hz Nyquist frequency of
                                       the paper's 1.67 kHz identification rate (issue 4 study)
first bending mode         500 Hz      issue 4 set ("near 500 Hz")
bending damping ratio      0.005       lightly damped steel shaft (0.2-1 % typical)
touchdown clearance        0.2 mm      issue 4 set (half the gap: backup bearings)
speed range                0-10000 rpm issue 4 set
=========================  ==========  =========================================================

Weight: the spindle is horizontal, so gravity acts in the vertical (y) plane. The vertical
amplifiers carry a static weight-compensation current (as the rig's amplifiers/internal
controllers do), chosen so that the centred rotor is an equilibrium of the rigid body; the
small static bending sag it leaves is solved for by :func:`vibrogym.plants.amb.rotor.equilibrium`.
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np
from scipy.optimize import brentq

from vibrogym.errors import ParameterError, check_range

MU0 = 4e-7 * np.pi  # H/m, vacuum permeability
GRAVITY = 9.80665  # m/s^2

#: Axis order used everywhere: horizontal left, horizontal right, vertical left, vertical right.
AXES = ("x_left", "x_right", "y_left", "y_right")


def _free_free_first_mode():
    """First free-free bending mode of a uniform Euler-Bernoulli beam (unit length).

    Returns ``beta L`` (root of cos(bL) cosh(bL) = 1, 4.7300) and ``sigma``; the mode shape is
    ``phi(xi) = cosh(bL xi) + cos(bL xi) - sigma (sinh(bL xi) + sin(bL xi))``, ``xi in [0, 1]``
    from one end, normalised so that its mean square over the length is 1 (ends at 2).
    """
    bl = brentq(lambda b: np.cos(b) * np.cosh(b) - 1.0, 4.0, 5.0, xtol=1e-14)
    sigma = (np.cosh(bl) - np.cos(bl)) / (np.sinh(bl) - np.sin(bl))
    return bl, sigma


_BL, _SIGMA = _free_free_first_mode()


@dataclass(frozen=True)
class AMBParams:
    """Physical parameters of the AMB spindle; see the module docstring for the sources."""

    rotor_mass: float = 0.75  # kg
    rotor_length: float = 0.30  # m
    transverse_inertia: float = 6.5e-3  # kg m^2, about a diameter through the centre of mass
    polar_inertia: float = 2.5e-4  # kg m^2
    bearing_position: float = 0.10  # m, bearings at -+ this from the centre of mass
    sensor_position: float = 0.12  # m, sensors at -+ this
    air_gap: float = 0.4e-3  # m, nominal gap g0
    bias_current: float = 0.5  # A, i0
    turns: int = 200
    pole_area: float = 1.5e-4  # m^2
    pole_half_angle_deg: float = 22.5  # deg
    current_limit: float = 0.5  # A, |control current| (incl. weight compensation)
    amplifier_bandwidth_hz: float = 400.0  # Hz, first-order lag; 0 = ideal amplifier
    bending_frequency_hz: float = 500.0  # Hz, first free-free bending mode (non-rotating)
    bending_damping: float = 0.005
    touchdown_clearance: float = 0.2e-3  # m, at the bearings
    gravity: float = GRAVITY  # m/s^2, acts in -y; 0 for a vertical-shaft study

    def __post_init__(self):
        check_range("rotor_mass", self.rotor_mass, 0.05, 50.0, "kg")
        check_range("rotor_length", self.rotor_length, 0.05, 2.0, "m")
        check_range("transverse_inertia", self.transverse_inertia, 1e-6, 10.0, "kg m^2")
        check_range(
            "polar_inertia", self.polar_inertia, 0.0, self.transverse_inertia * 2.0, "kg m^2"
        )
        half = 0.5 * self.rotor_length
        check_range("bearing_position", self.bearing_position, 0.01, half, "m")
        check_range("sensor_position", self.sensor_position, 0.0, half, "m")
        check_range("air_gap", self.air_gap, 5e-5, 5e-3, "m")
        check_range("bias_current", self.bias_current, 0.01, 20.0, "A")
        if not isinstance(self.turns, (int, np.integer)) or not 1 <= self.turns <= 10000:
            raise ParameterError(f"turns = {self.turns!r} must be an integer in [1, 10000]")
        check_range("pole_area", self.pole_area, 1e-6, 1e-2, "m^2")
        check_range("pole_half_angle_deg", self.pole_half_angle_deg, 0.0, 60.0, "deg")
        check_range("current_limit", self.current_limit, 0.01, self.bias_current, "A")
        check_range("amplifier_bandwidth_hz", self.amplifier_bandwidth_hz, 0.0, 1e5, "Hz")
        if 0.0 < self.amplifier_bandwidth_hz < 10.0:
            raise ParameterError(
                f"amplifier_bandwidth_hz = {self.amplifier_bandwidth_hz!r} Hz "
                "must be 0 (ideal amplifier) or in [10, 1e5] Hz"
            )
        check_range("bending_frequency_hz", self.bending_frequency_hz, 50.0, 20000.0, "Hz")
        check_range("bending_damping", self.bending_damping, 0.0, 0.5)
        check_range("touchdown_clearance", self.touchdown_clearance, 1e-6, 0.95 * self.air_gap, "m")
        check_range("gravity", self.gravity, 0.0, 20.0, "m/s^2")
        if self.weight_current > 0.8 * self.current_limit:
            raise ParameterError(
                f"the weight-compensation current {self.weight_current:.3g} A exceeds 80 % of "
                f"current_limit = {self.current_limit!r} A: raise bias_current/current_limit "
                "or lower rotor_mass"
            )

    # -- electromagnet --------------------------------------------------------------------
    @property
    def force_constant(self) -> float:
        """``k = mu0 N^2 A_pole cos(alpha) / 4`` (N m^2 / A^2) of the force law."""
        return (
            MU0
            * self.turns**2
            * self.pole_area
            / 4.0
            * np.cos(np.deg2rad(self.pole_half_angle_deg))
        )

    @property
    def current_gain(self) -> float:
        """``k_i = 4 k i0 / g0^2`` (N/A) at the centred rotor."""
        return 4.0 * self.force_constant * self.bias_current / self.air_gap**2

    @property
    def position_stiffness(self) -> float:
        """``k_x = 4 k i0^2 / g0^3`` (N/m, destabilising) at the centred rotor, zero current."""
        return 4.0 * self.force_constant * self.bias_current**2 / self.air_gap**3

    @property
    def weight_current(self) -> float:
        """Static current (A) each vertical bearing carries for half the weight (x = 0).

        At the centred rotor the force of a pair is exactly ``k_i i`` (the squares cancel), and
        the bearings are symmetric about the centre of mass, so each carries ``m g / 2``.
        """
        return self.rotor_mass * self.gravity / (2.0 * self.current_gain)

    # -- geometry -------------------------------------------------------------------------
    @property
    def bearing_z(self) -> np.ndarray:
        """Axial positions (m) of the left and right bearings."""
        return np.array([-self.bearing_position, self.bearing_position])

    @property
    def sensor_z(self) -> np.ndarray:
        """Axial positions (m) of the left and right sensors."""
        return np.array([-self.sensor_position, self.sensor_position])

    def mode_shape(self, z) -> np.ndarray:
        """First free-free bending mode shape at axial positions ``z`` (m from the centre).

        Uniform-beam shape (mean square 1 over the length, so the modal mass equals the rotor
        mass); the end values are 2, the nodes lie at +-0.276 L.
        """
        xi = (np.asarray(z, dtype=float) + 0.5 * self.rotor_length) / self.rotor_length
        b = _BL * xi
        return np.cosh(b) + np.cos(b) - _SIGMA * (np.sinh(b) + np.sin(b))

    @property
    def amplifier_time_constant(self) -> float:
        """First-order amplifier time constant (s); 0 for an ideal amplifier."""
        bw = self.amplifier_bandwidth_hz
        return 0.0 if bw == 0.0 else 1.0 / (2.0 * np.pi * bw)
