"""Rig-like decentralized stabiliser: one PD per bearing axis, no integral action.

The MBC500 comes with four decentralized SISO controllers that keep the spindle levitated
(Balini et al. 2010, sec. III; they have no integral action, so the displacements settle at
a non-zero offset under a static load). This module gives a comparable controller per axis,

.. math::

    K(s) = -\\left(k_p + \\frac{k_d s}{1 + s/\\omega_d}\\right)
    \\frac{s^2 + 2 \\zeta_z \\omega_n s + \\omega_n^2}{s^2 + 2 \\zeta_p \\omega_n s + \\omega_n^2},

a PD with a filtered derivative and a notch at the first bending frequency (without the notch
the phase lag of the amplifier and the sample-and-hold turns the derivative action into
negative damping of the lightly damped 500 Hz mode: with the defaults the bending pair has
|z| = 1.003 at 2.5 kHz). The notch leaves the bending mode at its open-loop damping, which is
also what makes it visible in closed-loop identification. It is discretised by Tustin's
method with pre-warping at the notch frequency (python-control ``sample_system``), and runs
batched on ``(n, 4)`` gap arrays: ``u[k]`` depends on ``y[k]`` (direct feed-through).

Default gains (designed on :func:`~vibrogym.plants.amb.rotor.plane_model`): ``k_p = 2500 A/m``
(static stiffness ``k_i k_p - k_x = 2.7e4 N/m`` per bearing), ``k_d = 5 A s/m``, derivative
filter 1.5 kHz, notch 500 Hz with ``zeta_z = 0.05``, ``zeta_p = 0.5``: closed-loop rigid modes
near 46 Hz (damping 0.33) and 64 Hz (0.35) at 2.5 kHz; stable at 2.5 and 10 kHz and at
0-10 000 rpm (checked in ``tests/test_amb_plant.py``).
"""

from __future__ import annotations

import numpy as np

from vibrogym.errors import ParameterError, check_range
from vibrogym.plants.amb.dynamics import pd_step


class DecentralizedPD:
    """Batched discrete decentralized PD(+notch) for the 4 bearing axes.

    Parameters
    ----------
    dt : float, sample time (s).
    kp : float, proportional gain (A/m).
    kd : float, derivative gain (A s/m).
    derivative_filter_hz : float, derivative low-pass corner (Hz).
    notch_hz : float or None, notch frequency (Hz); None for a plain PD.
    notch_zeta_zero, notch_zeta_pole : float, notch depth and width.
    num_copies : int, batch size ``n``.
    """

    def __init__(
        self,
        dt: float,
        kp: float = 2500.0,
        kd: float = 5.0,
        derivative_filter_hz: float = 1500.0,
        notch_hz: float | None = 500.0,
        notch_zeta_zero: float = 0.05,
        notch_zeta_pole: float = 0.5,
        num_copies: int = 1,
    ):
        import control

        check_range("dt", dt, 1e-6, 1e-2, "s")
        check_range("kp", kp, 0.0, 1e6, "A/m")
        check_range("kd", kd, 0.0, 1e4, "A s/m")
        check_range("derivative_filter_hz", derivative_filter_hz, 1.0, 1e5, "Hz")
        if notch_hz is not None:
            check_range("notch_hz", notch_hz, 1.0, 0.45 / dt, "Hz")
            check_range("notch_zeta_zero", notch_zeta_zero, 0.0, 1.0)
            check_range("notch_zeta_pole", notch_zeta_pole, 0.01, 2.0)
        if not isinstance(num_copies, (int, np.integer)) or num_copies < 1:
            raise ParameterError(f"num_copies = {num_copies!r} must be a positive integer")
        wd = 2 * np.pi * derivative_filter_hz
        K = control.tf([-(kp / wd + kd), -kp], [1.0 / wd, 1.0])
        prewarp = None
        if notch_hz is not None:
            wn = 2 * np.pi * notch_hz
            K = K * control.tf(
                [1.0, 2 * notch_zeta_zero * wn, wn**2], [1.0, 2 * notch_zeta_pole * wn, wn**2]
            )
            prewarp = wn
        self.continuous = K
        Kd = control.sample_system(control.ss(K), dt, method="tustin", prewarp_frequency=prewarp)
        self.discrete = Kd
        self.dt = float(dt)
        self._AT = np.ascontiguousarray(np.asarray(Kd.A).T)
        self._BT = np.asarray(Kd.B).ravel()
        self._C = np.asarray(Kd.C).ravel()
        self._D = float(np.asarray(Kd.D).ravel()[0])
        self.order = self._AT.shape[0]
        self.num_copies = int(num_copies)
        self.xc = np.zeros((self.num_copies, 4, self.order))

    def reset(self, idx=None, y0=None) -> None:
        """Reset the controller states of copies ``idx`` (all when None).

        With ``y0`` ((k, 4) gaps, m) the states start in the steady state of a constant
        input ``y0`` (as if the rotor had rested there): no derivative kick on the first
        sample. Without it they are zero.
        """
        idx = np.arange(self.num_copies) if idx is None else np.atleast_1d(idx)
        if y0 is None:
            self.xc[idx] = 0.0
        else:
            gain = np.linalg.solve(np.eye(self.order) - self._AT.T, self._BT)  # (I - A)^-1 B
            self.xc[idx] = np.asarray(y0, dtype=float)[..., None] * gain

    def __call__(self, y: np.ndarray) -> np.ndarray:
        """Current commands (A) ``(n, 4)`` from gaps ``y`` (m) ``(n, 4)``; advances the state."""
        n = self.xc.shape[0]
        u, X = pd_step(
            self.xc.reshape(4 * n, self.order),
            np.reshape(y, -1),
            self._AT,
            self._BT,
            self._C,
            self._D,
        )
        self.xc = X.reshape(n, 4, self.order)
        return u.reshape(n, 4)

    def linear_model(self):
        """Discrete ``control.StateSpace`` of the 4x4 diagonal controller (gaps in, A out)."""
        import control

        return control.append(*([self.discrete] * 4))
