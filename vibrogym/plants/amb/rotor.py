"""Rotor dynamics of the AMB spindle and its linearisation at the levitated equilibrium.

What the model includes
-----------------------
* Rigid body in both planes: translation of the centre of mass ``(x_c, y_c)`` and the slopes
  ``(beta_x, beta_y)`` of the spin axis, so the displacement at axial position ``z`` is
  ``x_c + z beta_x + phi(z) q_x`` (small angles).
* Gyroscopic coupling of the tilts, proportional to the speed ``Omega`` (rad/s):
  ``J_t beta_x'' + J_p Omega beta_y' = M_x`` and ``J_t beta_y'' - J_p Omega beta_x' = M_y``
  (angular momentum ``J_t omega_perp + J_p Omega e_axis`` of a symmetric rotor), which splits
  each tilt mode into a forward and a backward whirl as the speed rises.
* The first free-free bending mode in each plane, ``q_x, q_y``, with the uniform-beam mode
  shape (:meth:`AMBParams.mode_shape`), modal mass = rotor mass, natural frequency and damping
  from the parameters; gyroscopic effects on the bending mode are neglected (its modal polar
  inertia is small) and so is the speed dependence of its frequency.
* A first-order current amplifier per coil pair (4 states) whose command saturates at the
  current limit; ideal sensors (noise is added by the task) at ``+-sensor_position``.
* Forces: the exact pair force of :mod:`.magnet` at each bearing axis, gravity (-y), the
  synchronous unbalance force and external forces at the bearings (:mod:`.simulate`).

Not included: eddy currents and magnetic saturation, cross-coupling between the x and y
magnets, sensor dynamics, axial motion, higher bending modes (the issue-4 study found a second
bending mode unidentifiable at 1.67 kHz).

State (16): ``s = [q (6), q' (6), i (4)]`` with ``q = [x_c, beta_x, q_x, y_c, beta_y, q_y]``
and ``i`` the coil control currents (A; the vertical ones include the weight current) in the
axis order :data:`~vibrogym.plants.amb.params.AXES`. Per plane and at standstill the linear
model has order 8 (rigid 4 + bending 2 + amplifiers 2), the order identified in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vibrogym.errors import ParameterError, check_choice, check_range
from vibrogym.plants.amb.magnet import force_derivatives
from vibrogym.plants.amb.params import AXES, AMBParams
from vibrogym.plants.linear import LinearModel

N_POS = 6
N_STATES = 16
MAX_SPEED_RPM = 10000.0
#: Position coordinates of each plane inside ``q``.
PLANE_POS = {"x": np.array([0, 1, 2]), "y": np.array([3, 4, 5])}
#: Axis (current / gap) indices of each plane.
PLANE_AXES = {"x": np.array([0, 1]), "y": np.array([2, 3])}
STATE_NAMES = (
    "x_c",
    "beta_x",
    "q_x",
    "y_c",
    "beta_y",
    "q_y",
    "v_x_c",
    "v_beta_x",
    "v_q_x",
    "v_y_c",
    "v_beta_y",
    "v_q_y",
    "i_x_left",
    "i_x_right",
    "i_y_left",
    "i_y_right",
)


def rpm_to_rad_s(speed_rpm) -> np.ndarray:
    """Rotation speed in rad/s from rpm."""
    return np.asarray(speed_rpm, dtype=float) * (2.0 * np.pi / 60.0)


def axial_map(params: AMBParams, z) -> np.ndarray:
    """``(4, 6)`` map from ``q`` to the displacements ``[x(zl), x(zr), y(zl), y(zr)]``.

    ``z`` holds the two axial positions (left, right) in m.
    """
    z = np.asarray(z, dtype=float)
    phi = params.mode_shape(z)
    T = np.zeros((4, N_POS))
    for plane, rows in PLANE_AXES.items():
        cols = PLANE_POS[plane]
        T[rows[:, None], cols[None, :]] = np.column_stack([np.ones(2), z, phi])
    return T


@dataclass(frozen=True)
class RotorMatrices:
    """Second-order matrices ``M q'' + (C + Omega G) q' + K q = T_b' F_b + Q`` (SI units)."""

    M: np.ndarray  # (6, 6) mass
    C: np.ndarray  # (6, 6) structural damping (bending mode)
    K: np.ndarray  # (6, 6) structural stiffness (bending mode)
    G: np.ndarray  # (6, 6) gyroscopic, skew, multiplied by Omega (rad/s)
    Tb: np.ndarray  # (4, 6) q -> bearing displacements
    Ts: np.ndarray  # (4, 6) q -> sensor displacements
    gravity_force: np.ndarray  # (6,) generalised gravity force


def rotor_matrices(params: AMBParams) -> RotorMatrices:
    """Assemble :class:`RotorMatrices` for ``params``."""
    m, jt, jp = params.rotor_mass, params.transverse_inertia, params.polar_inertia
    wb = 2.0 * np.pi * params.bending_frequency_hz
    mb = m  # modal mass of the mean-square-1 mode shape of a uniform rotor
    M = np.diag([m, jt, mb, m, jt, mb])
    K = np.diag([0.0, 0.0, mb * wb**2, 0.0, 0.0, mb * wb**2])
    C = np.diag([0.0, 0.0, 2 * params.bending_damping * wb * mb] * 2)
    G = np.zeros((N_POS, N_POS))
    G[1, 4], G[4, 1] = jp, -jp
    grav = np.zeros(N_POS)
    grav[3] = -m * params.gravity  # the mode is orthogonal to a uniform load
    return RotorMatrices(
        M, C, K, G, axial_map(params, params.bearing_z), axial_map(params, params.sensor_z), grav
    )


def equilibrium(params: AMBParams) -> tuple[np.ndarray, np.ndarray]:
    """Levitated equilibrium ``(state (16,), coil currents (4,))`` with zero control action.

    The vertical coils carry the weight current ``i_w`` (:attr:`AMBParams.weight_current`);
    at zero bearing displacement each pair then gives exactly ``k_i i_w = m g / 2``. The
    bearing forces bend the shaft statically: ``m_b w_b^2 q_y = phi(z_b) m g`` (the uniform
    weight has no modal component), and the rigid translation ``y_c = -phi(z_b) q_y`` keeps
    the bearing displacement zero, so the rotor hangs in force and moment balance
    (closed form, the bearings being symmetric about the centre of mass).
    """
    mats = rotor_matrices(params)
    s = np.zeros(N_STATES)
    i_eq = np.array([0.0, 0.0, params.weight_current, params.weight_current])
    phib = params.mode_shape(params.bearing_position)
    qy = phib * params.rotor_mass * params.gravity / mats.K[5, 5]
    s[5] = qy
    s[3] = -phib * qy
    s[12:] = i_eq
    return s, i_eq


def _check_speed(speed_rpm) -> float:
    return check_range("speed_rpm", speed_rpm, 0.0, MAX_SPEED_RPM, "rpm")


def state_matrices(params: AMBParams, speed_rpm: float = 0.0):
    """Matrices of the 16-state model linear in everything but the magnet residual.

    ``s' = A s + B i_cmd + Bq Q`` with ``Q`` the generalised forces (6) other than the
    linearised magnet force ``k_i i + K_x x_b`` (which ``A`` contains, with ``K_x`` from
    :func:`force_derivatives` at the equilibrium currents). With an ideal amplifier the current
    rows of ``A`` and ``B`` are zero (the currents are set to the command, then held).

    Returns ``(A (16, 16), B (16, 4), Bq (16, 6), kx (4,))``.
    """
    omega = rpm_to_rad_s(_check_speed(speed_rpm))
    mats = rotor_matrices(params)
    s_eq, i_eq = equilibrium(params)
    ki, kx = force_derivatives(
        i_eq, mats.Tb @ s_eq[:N_POS], params.force_constant, params.bias_current, params.air_gap
    )
    Minv = np.linalg.inv(mats.M)
    p, v, c = slice(0, N_POS), slice(N_POS, 2 * N_POS), slice(2 * N_POS, N_STATES)
    A = np.zeros((N_STATES, N_STATES))
    A[p, v] = np.eye(N_POS)
    A[v, p] = -Minv @ (mats.K - mats.Tb.T @ np.diag(kx) @ mats.Tb)
    A[v, v] = -Minv @ (mats.C + omega * mats.G)
    A[v, c] = Minv @ mats.Tb.T @ np.diag(ki)
    B = np.zeros((N_STATES, 4))
    tau = params.amplifier_time_constant
    if tau > 0:
        A[c, c] = -np.eye(4) / tau
        B[c] = np.eye(4) / tau
    Bq = np.zeros((N_STATES, N_POS))
    Bq[v] = Minv
    return A, B, Bq, kx


def linear_model(speed_rpm: float = 0.0, params: AMBParams | None = None) -> LinearModel:
    """Linearisation at the levitated equilibrium, as a :class:`~vibrogym.plants.linear.LinearModel`.

    Inputs ``u`` (4): control-current commands (A) about the operating currents, axis order
    :data:`AXES`; disturbances ``d`` (4): external forces (N) at the bearings, same order;
    outputs (4): sensor gaps (m) about their equilibrium readings. State as in the module
    docstring (16; 12 with an ideal amplifier, whose currents then equal the commands).
    The magnet stiffness and current gain come from :func:`force_derivatives` at the operating
    currents (so the vertical negative stiffness includes the weight current).
    """
    params = AMBParams() if params is None else params
    A16, B16, Bq, _ = state_matrices(params, speed_rpm)
    mats = rotor_matrices(params)
    E16 = Bq @ mats.Tb.T
    if params.amplifier_time_constant > 0:
        A, B, E, n = A16, B16, E16, N_STATES
    else:  # currents are inputs
        n = 2 * N_POS
        A, B, E = A16[:n, :n], A16[:n, n:], E16[:n]
    Cm = np.zeros((4, n))
    Cm[:, :N_POS] = mats.Ts
    return LinearModel(
        A,
        B,
        Cm,
        E=E,
        input_names=tuple(f"i_{a}" for a in AXES),
        disturbance_names=tuple(f"f_{a}" for a in AXES),
        output_names=tuple(f"gap_{a}" for a in AXES),
        state_names=STATE_NAMES[:n],
    )


def linearized_model(speed_rpm: float = 0.0, params: AMBParams | None = None):
    """``control.StateSpace`` of the linearisation: 4 current commands (A) in, 4 gaps (m) out.

    Open-loop unstable (the magnets' negative stiffness). See :func:`linear_model` for the
    operating point and the state; at speed the two planes couple through the gyroscopic term.
    """
    return linear_model(speed_rpm, params).to_control(inputs="u")


def plane_linear_model(plane: str, params: AMBParams | None = None) -> LinearModel:
    """Per-plane 2x2 model at standstill (the paper's decoupled planes), order 8.

    ``plane`` is ``"x"`` (horizontal) or ``"y"`` (vertical); inputs the two currents and
    outputs the two gaps of that plane (left, right); disturbances the two bearing forces.
    At standstill the planes are exactly decoupled, so this is a restriction of
    :func:`linear_model` (no approximation).
    """
    check_choice("plane", plane, ("x", "y"))
    full = linear_model(0.0, params)
    pos = PLANE_POS[plane]
    axes = PLANE_AXES[plane]
    states = np.concatenate([pos, pos + N_POS] + ([axes + 2 * N_POS] if full.n_states > 12 else []))
    sub = np.ix_(states, states)
    return LinearModel(
        full.A[sub],
        full.B[np.ix_(states, axes)],
        full.C[np.ix_(axes, states)],
        E=full.E[np.ix_(states, axes)],
        input_names=tuple(full.input_names[a] for a in axes),
        disturbance_names=tuple(full.disturbance_names[a] for a in axes),
        output_names=tuple(full.output_names[a] for a in axes),
        state_names=tuple(full.state_names[s] for s in states),
    )


def plane_model(plane: str, params: AMBParams | None = None):
    """``control.StateSpace`` of :func:`plane_linear_model` (2 currents in, 2 gaps out)."""
    return plane_linear_model(plane, params).to_control(inputs="u")


def whirl_frequencies(
    speed_rpm: float, params: AMBParams | None = None, stiffness: float | None = None
) -> np.ndarray:
    """Tilt whirl frequencies (rad/s) of the rotor on isotropic springs at speed ``speed_rpm``.

    Independent closed form used to check the gyroscopic model: a rigid rotor on bearings of
    stiffness ``k`` (N/m) each at ``+-a`` has the tilt whirl frequencies
    ``w = (J_p Omega +- sqrt((J_p Omega)^2 + 4 J_t k_t)) / (2 J_t)`` with ``k_t = 2 k a^2``
    (forward and backward whirl; e.g. Genta, *Dynamics of Rotating Systems*, 2005, ch. 4).
    Returns ``[backward, forward]`` magnitudes.
    """
    params = AMBParams() if params is None else params
    if stiffness is None or stiffness <= 0:
        raise ParameterError(f"stiffness = {stiffness!r} N/m must be positive")
    om = rpm_to_rad_s(_check_speed(speed_rpm))
    jt, jp = params.transverse_inertia, params.polar_inertia
    kt = 2.0 * stiffness * params.bearing_position**2
    root = np.sqrt((jp * om) ** 2 + 4 * jt * kt)
    return np.array([(root - jp * om) / (2 * jt), (root + jp * om) / (2 * jt)])
