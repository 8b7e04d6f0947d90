"""Physical parameters of the viscoelastic piezo-laminated cantilever beam.

Set-up (Norlander 2014 thesis, ch. 5.3, Fig. 5.5; digest section 1): a cantilever clamped at
``x = 0`` and free at ``x = L``; two piezoelectric patches, one on each face, between ``x1``
and ``x2``; voltage ``u`` over the patches; transversal force ``d`` at the tip; strain gauge on
top of the upper patch at ``xs = x2 / 2``.

Where the numbers come from
---------------------------
The thesis prints no beam data, and the original papers (Naucler et al. 2005; Norlander,
Uppsala tech. rep. 2011-013) and the measured GSLS parameters they cite were not available to
us. The values below are therefore *chosen*, each for the reason given, so that the plant
has the features the thesis describes: the first three resonance peaks of the strain
response lie below about 300 rad/s (Fig. 5.6), the beam is lightly damped by its material,
the patches change the structure markedly (sec. 5.3.3: "the piezoelectric actuators have a
significant impact on the structural properties"), and the voltage-to-strain response
``G_u`` is a *resonant* response that a three-mode model describes: the thesis fits it with
the modal structure (5.24) plus a direct term, scales Method 2's pure modal sum (5.31) to its
static gain and finds "the general shape ... very similar to that of the reference model",
and its Model-1 controllers "suppress the three first resonance peaks significantly". None
of that holds when ``G_u`` is mostly the patch's own local strain (a feedthrough).

* Host beam: PMMA, 0.80 m x 30 mm x 5 mm. With these dimensions the first three strain
  peaks lie near 18, 106 and 277 rad/s (a 0.5 m beam puts only two peaks below 300 rad/s).
  Density 1190 kg/m^3 (typical of cast PMMA, 1170-1200 kg/m^3).
* Material model: a three-term generalized standard linear solid (GSLS; thesis eq. 5.13 with
  a complex modulus)

  .. math:: E(i\\omega) = E_\\infty + \\sum_{k=1}^{3} \\Delta E_k
            \\frac{i\\omega\\tau_k}{1 + i\\omega\\tau_k}

  with relaxation rates ``1/tau_k`` = 3, 100, 3000 rad/s (one per 1.5 decades, bracketing the
  band 10-1000 rad/s) and ``E_inf, dE_k`` fitted by least squares (done once, offline) to a
  flat loss factor of 0.05 and a storage modulus of 3.5 GPa at 100 rad/s: typical values for
  PMMA at room temperature in the acoustic range (its beta relaxation gives a broad, nearly
  flat loss factor of 0.04-0.06). Result: E' = 3.30-3.72 GPa and loss factor 0.044-0.060
  over 10-1000 rad/s (asserted in ``tests/test_beam_reference.py``).
* Patches: PZT-5A-like ceramic (E = 61 GPa, rho = 7750 kg/m^3, |d31| = 171 pm/V; the values
  also used by the inverted-L plant), full beam width, taken as elastic.

  - Thickness 0.2 mm: a standard thickness of thin PZT plates and patch transducers (e.g.
    the 0.2 mm ceramic of PI's DuraAct P-876.A12 patch; its data sheet, as we recall it --
    not checked in this session -- gives -100 to +400 V). The earlier 0.5 mm pair stiffened
    the patch segment 14-fold and made ``G_u`` 95 % feedthrough (peak-to-static ratio
    1.21); at 0.2 mm the patch pair adds ``E_p I_p`` = 4.5 times the host's ``E I``.
  - Span [5, 155] mm (three 50 mm patches end to end per face, wired in parallel, modelled
    as one continuous patch). The patch length sets how much of ``G_u`` the modes carry:
    on [5, 55] mm the ``G_u`` peaks rise 3.9 / 3.6 / 4.5 dB over its static level, on
    [5, 105] mm 8.7 / 8.6 / 9.8 dB, on [5, 155] mm 13.2 / 12.9 / 10.8 dB, each followed by a
    deep anti-resonance (-14 to -22 dB). 150 mm also nearly cancels the actuation of the
    fourth mode (514 rad/s: its ``G_u`` peak is 1.9 dB *below* the static level, against
    +6.7 dB at 100 mm): the slope difference of its mode shape across the patch nearly
    vanishes, a spatial filter against spillover into the first mode that no order-6
    model has (Preumont, *Vibration Control of Active Structures*, 3rd ed., ch. 4 and 13
    on actuator placement and spillover). The numbers of this comparison are printed by
    ``vibrogym beam-study`` and asserted in ``tests/test_beam_study.py``.
* Actuation: the pair is driven in anti-phase (bimorph), so it produces a pure bending
  moment ``Theta * u`` with ``Theta = E_p d31 b (h + t_p)`` = 1.63e-3 N m/V (the resultant
  of the free piezoelectric stress ``E_p d31 u / t_p`` over both patches; standard laminate
  theory, e.g. Preumont, ch. 4), acting as equal and opposite moments at ``x1`` and ``x2``.
* Amplifier limit: +-100 V, i.e. +-500 V/mm on 0.2 mm: within the reverse-field rating of
  soft PZT patches (each patch of the anti-phase pair sees the negative field on one half
  cycle), as for the 0.2 mm DuraAct range quoted above. Used by the env to normalise the
  action.

Units: SI (m, kg, s, Pa, V, N); strain is dimensionless (m/m).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from vibrogym.errors import ParameterError, check_range


@dataclass(frozen=True)
class BeamParams:
    """Geometry and materials of the beam (SI units); defaults as in the module docstring.

    Parameters
    ----------
    length, width, thickness : float
        Host beam ``L``, ``b``, ``h`` (m).
    density : float
        Host density (kg/m^3).
    modulus_relaxed : float
        GSLS relaxed modulus ``E_inf`` (Pa).
    modulus_increments : tuple of float
        GSLS branch moduli ``dE_k`` (Pa); an empty tuple gives an elastic host.
    relaxation_times : tuple of float
        GSLS relaxation times ``tau_k`` (s), same length as ``modulus_increments``.
    patch_start, patch_end : float
        Patch span ``[x1, x2]`` (m); the sensor sits at ``sensor_position`` (default
        ``x2 / 2``, the thesis' choice).
    patch_thickness : float
        Thickness ``t_p`` of each patch (m); 0 gives a uniform beam (used in tests).
    patch_modulus, patch_density, patch_d31 : float
        Ceramic ``E_p`` (Pa), ``rho_p`` (kg/m^3), ``|d31|`` (m/V).
    voltage_limit : float
        Amplifier limit (V), used to normalise actions.
    """

    length: float = 0.80
    width: float = 0.030
    thickness: float = 0.005
    density: float = 1190.0
    modulus_relaxed: float = 2.76e9
    modulus_increments: tuple = (0.59e9, 0.31e9, 0.63e9)
    relaxation_times: tuple = (1.0 / 3.0, 1.0 / 100.0, 1.0 / 3000.0)
    patch_start: float = 0.005
    patch_end: float = 0.155
    patch_thickness: float = 0.0002
    patch_modulus: float = 61e9
    patch_density: float = 7750.0
    patch_d31: float = 171e-12
    sensor_position: float | None = None
    voltage_limit: float = 100.0

    def __post_init__(self):
        check_range("length", self.length, 0.05, 10.0, "m")
        check_range("width", self.width, 1e-4, 1.0, "m")
        check_range("thickness", self.thickness, 1e-5, 0.1, "m")
        check_range("density", self.density, 1.0, 3e4, "kg/m^3")
        check_range("modulus_relaxed", self.modulus_relaxed, 1e6, 1e12, "Pa")
        dE = tuple(float(v) for v in self.modulus_increments)
        tau = tuple(float(v) for v in self.relaxation_times)
        if len(dE) != len(tau):
            raise ParameterError(
                f"modulus_increments has {len(dE)} terms but relaxation_times has {len(tau)}"
            )
        for k, (e, t) in enumerate(zip(dE, tau)):
            check_range(f"modulus_increments[{k}]", e, 0.0, 1e12, "Pa")
            check_range(f"relaxation_times[{k}]", t, 1e-9, 1e6, "s")
        object.__setattr__(self, "modulus_increments", dE)
        object.__setattr__(self, "relaxation_times", tau)
        check_range("patch_start", self.patch_start, 1e-6, self.length, "m")
        check_range("patch_end", self.patch_end, self.patch_start + 1e-6, self.length - 1e-6, "m")
        check_range("patch_thickness", self.patch_thickness, 0.0, 0.05, "m")
        check_range("patch_modulus", self.patch_modulus, 0.0, 1e12, "Pa")
        check_range("patch_density", self.patch_density, 0.0, 3e4, "kg/m^3")
        check_range("patch_d31", self.patch_d31, 0.0, 1e-8, "m/V")
        if self.sensor_position is not None:
            check_range("sensor_position", self.sensor_position, 0.0, self.length, "m")
        check_range("voltage_limit", self.voltage_limit, 1e-3, 1e4, "V")

    # -- derived quantities --------------------------------------------------------------
    @property
    def xs(self) -> float:
        """Sensor position (m): ``x2 / 2`` unless ``sensor_position`` is given."""
        return 0.5 * self.patch_end if self.sensor_position is None else float(self.sensor_position)

    @property
    def breakpoints(self) -> np.ndarray:
        """``[0, x1, x2, L]`` (m): the three segments."""
        return np.array([0.0, self.patch_start, self.patch_end, self.length])

    def host_modulus(self, omega) -> np.ndarray:
        """GSLS complex modulus ``E(i omega)`` of the host (Pa) at ``omega`` (rad/s)."""
        s = 1j * np.asarray(omega, dtype=float)[..., None] * np.asarray(self.relaxation_times)
        dE = np.asarray(self.modulus_increments)
        return self.modulus_relaxed + (dE * s / (1.0 + s)).sum(axis=-1)

    @property
    def modulus_unrelaxed(self) -> float:
        """Instantaneous (glassy) modulus ``E_inf + sum dE_k`` (Pa)."""
        return self.modulus_relaxed + float(np.sum(self.modulus_increments))

    @property
    def host_inertia(self) -> float:
        """Second moment of area of the host ``b h^3 / 12`` (m^4)."""
        return self.width * self.thickness**3 / 12.0

    @property
    def patch_inertia(self) -> float:
        """Second moment of area of both patches about the mid-plane (m^4)."""
        a, c = 0.5 * self.thickness, 0.5 * self.thickness + self.patch_thickness
        return 2.0 * self.width * (c**3 - a**3) / 3.0

    @property
    def patch_stiffness(self) -> float:
        """Elastic bending stiffness added by the patch pair ``E_p I_p`` (N m^2)."""
        return self.patch_modulus * self.patch_inertia

    def mass_per_length(self) -> np.ndarray:
        """``rho A`` of the three segments (kg/m)."""
        host = self.density * self.width * self.thickness
        patch = host + self.patch_density * 2.0 * self.width * self.patch_thickness
        return np.array([host, patch, host])

    def bending_stiffness(self, omega) -> np.ndarray:
        """Complex ``E I`` of the three segments at ``omega`` (rad/s): shape ``(k, 3)``."""
        EI = self.host_modulus(omega) * self.host_inertia
        EI = np.atleast_1d(EI)
        return np.stack([EI, EI + self.patch_stiffness, EI], axis=-1)

    @property
    def actuator_moment(self) -> float:
        """Bending moment per volt of the patch pair ``Theta = E_p d31 b (h + t_p)`` (N m/V)."""
        return (
            self.patch_modulus
            * self.patch_d31
            * self.width
            * (self.thickness + self.patch_thickness)
        )

    def surface_half_thickness(self, x: float) -> float:
        """Distance from the mid-plane to the top surface at ``x`` (m): ``h(x) / 2``."""
        inside = self.patch_start <= x <= self.patch_end
        return 0.5 * self.thickness + (self.patch_thickness if inside else 0.0)

    def elastic(self, modulus: float | None = None) -> "BeamParams":
        """The same beam with an elastic host of modulus ``modulus`` (default ``E_inf``)."""
        return replace(
            self,
            modulus_relaxed=self.modulus_relaxed if modulus is None else modulus,
            modulus_increments=(),
            relaxation_times=(),
        )


DEFAULT_PARAMS = BeamParams()
