"""Synchronous (unbalance) compensation and speed-scheduled linear controllers for the AMB.

A rotor with mass unbalance ``U`` (kg m) at speed ``W`` (rad/s) feels a force ``U W^2``
rotating at the speed: a sinusoid of *known* frequency (the rig measures its speed) and
unknown amplitude and phase. The classical cure (Herzog, Buehler, Gaehler & Larsonneur,
"Unbalance compensation using generalized notch filters in the multivariable feedback of
magnetic bearings", IEEE Trans. Control Syst. Technol. 4(5), 1996; Shafai et al.,
"Magnetic bearing control systems and adaptive forced balancing", IEEE Control Syst. Mag.
14(2), 1994; Balini et al.'s LPV synchronous attenuation, DSCC 2008, cited by the AMB seed)
adds to any stabilising controller a feed-forward current ``u_ff = Re(c e^{j W t})`` whose
complex amplitude ``c`` (one per axis) is adapted from the synchronous part of the gaps:

.. math::

    c_{k+1} = c_k - 2 \\mu\\, T(e^{j\\theta})^{-1}\\, y_k\\, e^{-j \\theta k},
    \\qquad \\theta = W\\,dt,

with ``T(z) = (I - G(z) K(z))^{-1} G(z)`` the closed loop's response from an added
command to the gaps (plant ``G``, base controller ``K``, positive-feedback convention
``u = K y + u_ff``), evaluated at the rotation frequency. Averaged over a revolution the
synchronous gap amplitude then obeys ``Y_{k+1} = (1 - mu) Y_k``: it is driven to zero
with time constant ``dt / mu`` (default ``mu = 0.01``: 40 ms at 2.5 kHz), whatever the
unbalance, because ``T^{-1}`` undoes the closed loop's gain and phase at that frequency
(Herzog's choice of the notch's phase matrix). The bearings then carry the unbalance force
and the rotor is centred at the sensors (the reward weights the gaps, not the currents, at
these amplitudes: 1 um costs as much as 0.05 A).

With the modulated state ``c~_k = c_k e^{j theta k}`` the compensator is linear and time
invariant, ``c~_{k+1} = e^{j theta} (c~_k - 2 mu T^{-1} y_k)``, ``u_ff = Re c~_k``
(:func:`synchronous_compensator`, 8 real states; at standstill, ``theta = 0``, it is the
integrator ``c_{k+1} = c_k - mu T(1)^{-1} y_k``: integral action). So the base controller
plus the compensator is one discrete LTI controller at each speed, and its closed loop with
the design model is checked by its poles like any other (``tests/test_unbalance.py``).

The speed comes from the env's tachometer (``AMBSpindleEnv.tachometer_rpm()``, public:
the rig's speed sensor), read on the first step after each reset;
:class:`SpeedScheduled` designs (and caches) the controller for that speed.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from vibrogym.baselines.base import BaseController
from vibrogym.baselines.hinf import LinearController
from vibrogym.errors import ParameterError, check_range

__all__ = [
    "frequency_response",
    "input_sensitivity",
    "loop_radius",
    "synchronous_compensator",
    "design_compensator",
    "SpeedScheduled",
]


def frequency_response(sys, z: complex) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` of a discrete :class:`control.StateSpace` at ``z`` (complex)."""
    A, B = np.asarray(sys.A), np.asarray(sys.B)
    C, D = np.asarray(sys.C), np.asarray(sys.D)
    if A.shape[0] == 0:
        return D.astype(complex)
    return C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D


def input_sensitivity(plant, controller, theta: float) -> np.ndarray:
    """``T = (I - G K)^-1 G`` at ``z = e^{j theta}``: added command (A) -> gaps (m).

    ``plant`` (gaps from currents) and ``controller`` (currents from gaps, ``u = K y``) are
    discrete :class:`control.StateSpace` at the same sample time.
    """
    z = np.exp(1j * theta)
    G = frequency_response(plant, z)
    K = frequency_response(controller, z)
    return np.linalg.solve(np.eye(G.shape[0]) - G @ K, G)


def synchronous_compensator(T: np.ndarray, theta: float, dt: float, mu: float = 0.01):
    """The generalised notch of the module docstring as a discrete ``control.StateSpace``.

    Parameters
    ----------
    T : (m, m) complex, the closed loop's response :func:`input_sensitivity` at ``theta``.
    theta : rotation angle per sample (rad), ``W dt``; 0 gives integral action.
    dt : sample time (s).
    mu : adaptation rate per sample, in (0, 0.5]: the synchronous gap decays like
        ``(1 - mu)^k``.

    Returns
    -------
    control.StateSpace
        Gaps (m) -> feed-forward currents (A), ``2 m`` states (``m`` at ``theta = 0``),
        strictly proper.
    """
    import control

    mu = check_range("mu", mu, 1e-6, 0.5)
    T = np.asarray(T, dtype=complex)
    m = T.shape[0]
    if T.shape != (m, m):
        raise ParameterError(f"T must be square, got shape {T.shape}")
    M = np.linalg.inv(T)
    if theta == 0.0:
        return control.ss(np.eye(m), -mu * M.real, np.eye(m), np.zeros((m, m)), dt)
    c, s = np.cos(theta), np.sin(theta)
    rot = np.block([[c * np.eye(m), -s * np.eye(m)], [s * np.eye(m), c * np.eye(m)]])
    B = -2 * mu * rot @ np.vstack([M.real, M.imag])
    C = np.hstack([np.eye(m), np.zeros((m, m))])
    return control.ss(rot, B, C, np.zeros((m, m)), dt)


def loop_radius(plant, controller) -> float:
    """Largest ``|z|`` of the sampled loop ``u = K y`` (positive feedback) with ``plant``."""
    import control

    return float(np.abs(control.feedback(plant, controller, sign=+1).poles()).max())


def design_compensator(
    plant, controller, speed_rpm: float, *, mu: float = 0.01, max_radius: float = 0.999
):
    """The synchronous compensator for ``controller`` at ``speed_rpm``, checked on ``plant``.

    The rate starts at ``mu`` and is halved (at most 6 times) until the loop of the design
    model ``plant`` with ``controller + compensator`` has its largest ``|z|`` at most
    ``max(max_radius, radius of the loop without compensator)``: the adaptation may not make
    the loop slower than the base loop or than ``max_radius`` (time constant
    ``dt / (1 - max_radius)``, 0.4 s at 2.5 kHz). Measured on the AMB with the rig PD:
    ``mu = 0.02`` leaves the loop unstable above 8000 rpm (``|z|`` 1.001-1.007), 0.01 is
    stable over 0-10 000 rpm.

    Returns ``(compensator, mu_used)``; raises :class:`~vibrogym.errors.ParameterError` when
    no rate down to ``mu / 64`` keeps the loop stable.
    """
    from vibrogym.plants.amb.rotor import rpm_to_rad_s

    dt = float(plant.dt)
    theta = float(rpm_to_rad_s(speed_rpm)) * dt
    T = input_sensitivity(plant, controller, theta)
    limit = max(max_radius, loop_radius(plant, controller))
    rate = float(mu)
    for _ in range(7):
        comp = synchronous_compensator(T, theta, dt, rate)
        if loop_radius(plant, controller + comp) <= limit:
            return comp, rate
        rate /= 2
    raise ParameterError(
        f"no stable synchronous compensator at speed_rpm = {speed_rpm!r} with mu <= {mu!r}"
    )


class SpeedScheduled(BaseController):
    """A discrete linear controller designed for the rotor speed of each episode.

    On the first :meth:`act` after :meth:`reset` it reads ``tachometer()`` (rpm), takes
    ``design(speed_rpm)`` (a discrete ``control.StateSpace``, gaps (m) -> currents (A),
    ``u = K y``; cached per speed) and runs it (:class:`~vibrogym.baselines.hinf.LinearController`:
    zero initial state, command clipped at ``action_scale``).

    Batched (``act`` on ``(n, 4)``): copy ``i`` reads ``tachometer(i)`` (the vector env's
    :meth:`~vibrogym.envs.amb.AMBSpindleVectorEnv.tachometer_rpm`), and the copies of one
    speed play one batched :class:`~vibrogym.baselines.hinf.LinearController`.

    Parameters
    ----------
    design : callable ``speed_rpm -> control.StateSpace``.
    tachometer : callable ``(i=0) -> float`` (rpm), e.g. ``env.tachometer_rpm``.
    action_scale : physical units per unit action.
    name : leaderboard identifier.
    """

    supports_batch = True

    def __init__(
        self,
        design: Callable,
        tachometer: Callable[..., float],
        action_scale,
        name: str,
        n_actions: int = 4,
    ):
        super().__init__((n_actions,))
        self.design_fn, self.tachometer = design, tachometer
        self.action_scale = action_scale
        self.name = name
        self._cache: dict[float, LinearController] = {}
        # the episode (reset(), then the first act()): [(copy indices or None (one env),
        # running controller)] and the speed read (rpm; per copy when batched)
        self._groups: list[tuple[np.ndarray | None, LinearController]] | None
        self.speed_rpm: float | np.ndarray | None
        self.num_copies: int | None
        self.reset()

    def controller_for(self, speed_rpm: float) -> LinearController:
        """The (cached) running controller for ``speed_rpm``."""
        key = float(speed_rpm)
        if key not in self._cache:
            self._cache[key] = LinearController(
                self.design_fn(key), action_scale=self.action_scale, name=self.name
            )
        return self._cache[key]

    def reset(self, seed: int | None = None, mask=None) -> None:
        if mask is not None and getattr(self, "_groups", None) is not None:
            raise ParameterError(
                f"{self.name}: a speed-scheduled batch restarts all its "
                f"copies together (reset without mask)"
            )
        self._groups = None  # [(copy indices or None (one env), running controller)]
        self.speed_rpm = None
        self.num_copies = None

    def _start(self, observation) -> list[tuple[np.ndarray | None, LinearController]]:
        """Read the tachometer of every copy and start one controller per speed (the
        groups, also kept as ``_groups``)."""
        obs = np.asarray(observation)
        groups: list[tuple[np.ndarray | None, float]]
        if obs.ndim == 1:
            speed = float(self.tachometer())
            self.speed_rpm = speed
            groups = [(None, speed)]
        else:
            self.num_copies = len(obs)
            speeds = np.array([float(self.tachometer(i)) for i in range(len(obs))])
            self.speed_rpm = speeds
            groups = [(np.flatnonzero(speeds == s), s) for s in np.unique(speeds)]
        self._groups = []
        for idx, speed in groups:
            ctrl = self.controller_for(speed)  # one per speed: groups never share one
            ctrl.reset()
            self._groups.append((idx, ctrl))
        return self._groups

    def act(self, observation):
        groups = self._start(observation) if self._groups is None else self._groups
        if groups[0][0] is None:
            return groups[0][1].act(observation)
        obs = np.asarray(observation)
        out = np.empty(obs.shape[:-1] + self.action_shape)
        for idx, ctrl in groups:
            out[idx] = ctrl.act(obs[idx])
        return out

    def episode_info(self):
        """The running controller's diagnostics and ``speed_rpm`` (batched: per copy)."""
        if self._groups is None:
            return {"speed_rpm": np.nan}
        if self._groups[0][0] is None:
            return {**self._groups[0][1].episode_info(), "speed_rpm": self.speed_rpm}
        # batched: every group has its copy indices, and the groups partition the copies
        groups = [(idx, ctrl) for idx, ctrl in self._groups if idx is not None]
        per_copy: list = [None] * sum(idx.size for idx, _ in groups)
        for idx, ctrl in groups:
            for k, info in zip(idx, ctrl.episode_infos()):
                per_copy[k] = info
        return {
            **{key: np.array([info[key] for info in per_copy]) for key in per_copy[0]},
            "speed_rpm": self.speed_rpm,
        }
