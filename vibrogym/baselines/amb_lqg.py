"""LQG for the AMB spindle, designed on the published linearisation at the rotor speed.

The design model is ``env.design_model(speed_rpm)`` (:func:`vibrogym.plants.amb.linear_model`):
rigid body with the gyroscopic coupling at that speed, first bending mode, 400 Hz
amplifiers, and the magnet law linearised at the levitated equilibrium, ``F ~ k_i i + k_x x``
with ``k_i = 4 k (i0 + i_w) / g0^2``-type derivatives of the exact force of each opposing
pair (the Jacobian of the Hammerstein nonlinearity at the operating currents, weight current
included: the vertical plane is stiffer negatively). Zero-order hold at ``dt``, cost the
env's reward ``y'Qy + u'Ru`` (``Q = I / (10 um)^2``, ``R = I / (0.5 A)^2``), noise the
env's design levels (0.01 N process force per bearing axis, 0.2 um sensor noise), solved by
:class:`~vibrogym.baselines.lqg.LQGController` (Riccati equations of scipy / python-control).

Scaling: in SI units the Kalman Riccati equation at 9000 rpm is too ill-conditioned for
scipy's QZ reordering (measured: ``ValueError`` "too far from generalized Schur form");
the design therefore runs with positions and velocities in micrometres (a similarity
transform with the gaps in um), and the controller is converted back to metres.
"""

from __future__ import annotations

import numpy as np

from vibrogym.baselines.lqg import LQGController
from vibrogym.plants.linear import DiscreteModel

__all__ = ["design_lqg"]

UM = 1e6


def design_lqg(model, dt: float, Q, R, W, V, control_weight_scale: float = 1.0):
    """Discrete LQG controller of the AMB design model, as a ``control.StateSpace``.

    Parameters
    ----------
    model : :class:`~vibrogym.plants.linear.LinearModel` (currents (A) in, bearing forces (N)
        as disturbances, gaps (m) out), e.g. ``env.design_model(speed_rpm=...)``.
    dt : sample time (s).
    Q, R : (4, 4) reward weights on the gaps (1/m^2) and currents (1/A^2).
    W : (4, 4) covariance of the process force per sample (N^2); V : (4, 4) sensor noise
        covariance (m^2).
    control_weight_scale : multiplies ``R``.

    Returns
    -------
    control.StateSpace
        Discrete controller gaps (m) -> currents (A), ``u = K y`` (positive feedback), the
        current-estimator LQG without saturation (:meth:`LQGController.as_statespace`).
    """
    import control

    d = model.discretize(dt)
    n = d.Ad.shape[0]
    s = np.ones(n)
    s[:12] = UM  # positions and velocities in um, um/s; currents in A
    Si = 1.0 / s
    scaled = DiscreteModel(
        Ad=s[:, None] * d.Ad * Si[None, :],
        Bd=s[:, None] * d.Bd,
        Ed=s[:, None] * d.Ed,
        C=UM * d.C * Si[None, :],
        D=UM * d.D,
        F=UM * d.F,
        dt=float(dt),
    )
    lqg = LQGController.from_model(
        scaled,
        np.asarray(Q) / UM**2,
        np.asarray(R) * control_weight_scale,
        np.asarray(W),
        np.asarray(V) * UM**2,
        action_scale=1.0,
    )
    K = lqg.as_statespace(dt)
    return control.ss(K.A, UM * np.asarray(K.B), K.C, UM * np.asarray(K.D), dt)
