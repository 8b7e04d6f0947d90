"""The one definition of the AMB spindle's control period, written against the array API.

Every backend steps the spindle with these functions: numpy (the single and the vector env's
numpy path, :class:`~vibrogym.plants.amb.simulate.AMBSimulator`), torch (the differentiable
vector env :mod:`vibrogym.envs.amb_torch` and the functional API
:mod:`vibrogym.envs.amb_functional`), through ``array_api_compat.array_namespace``. The
compiled kernel :mod:`vibrogym.envs.amb_kernel` is the same arithmetic fused into one numba
loop, held equal to these functions by ``tests/test_fast_kernels.py``.

Pieces (all batched over copies; the sub-step arrays are feature-major, ``(signals, n)``, so
that numpy runs every elementwise operation over a contiguous row of copies and its products
are the BLAS calls the seeded numpy trajectories were made with):

* :func:`pd_step`: the rig's internal PD(+notch) (:class:`~vibrogym.plants.amb.DecentralizedPD`),
  a discrete state-space filter per bearing axis;
* :func:`magnet_residual`: the exact force of each opposing pair (the Hammerstein
  nonlinearity of current and gap, :func:`~vibrogym.plants.amb.magnet.pair_force`) minus its
  linearisation at the equilibrium;
* :func:`advance`: one control period of ETD2 sub-steps (see :mod:`.simulate` for the
  scheme) with saturated held currents, external and unbalance forces, touchdown freezing
  and detection;
* :func:`env_step`: the env's control period around it: action + PD, saturation flags,
  process-force noise, measurement noise, reward.

No operation writes into its inputs (torch autograd records every step); saturation is
``clip`` (gradient 1 inside the limits, 0 outside), touchdown a ``where`` (a frozen copy's
state no longer depends on later actions).
"""

from __future__ import annotations

from typing import Any, NamedTuple, TypeAlias

import array_api_compat
import numpy as np

from vibrogym.plants.amb.layout import AXIS, MAGNET, NOISE, STATE, SUBSTEP
from vibrogym.plants.amb.rotor import N_STATES

#: An array of whichever array-API namespace the step runs on (numpy or torch): the array
#: API has no static type, so the fields below are typed for what they hold, not checked.
Array: TypeAlias = Any


def namespace(*arrays):
    """The array-API namespace of ``arrays`` (numpy or torch, via array-api-compat)."""
    return array_api_compat.array_namespace(*arrays)


def _rows(xp, a):
    """``a.T`` as a C-contiguous array on numpy (the layout the BLAS products are made on)."""
    if array_api_compat.is_numpy_namespace(xp):
        return np.ascontiguousarray(a.T)
    return a.T


class Propagators(NamedTuple):
    """Sub-step matrices of :func:`advance` (:meth:`AMBSimulator._propagators`).

    Shared speed: ``MzT`` (16, 26), ``GuT`` (16, 4), ``g`` (16,); per-copy speeds: ``Mz``
    (n, 26, 16), ``Gu`` (n, 4, 16), ``g`` (n, 16) and ``MzT = GuT = None``.
    """

    PT: Array  # (20, 16) state -> [sqrt(k) i, -sqrt(k) i, x_b, -x_b, k_i i + K_x x_b]
    MzT: Array
    GuT: Array
    g: Array
    Mz: Array
    Gu: Array


class Magnet(NamedTuple):
    """Constants of the exact magnet law in :func:`magnet_residual`: ``num0 = sqrt(k) i0``
    (sqrt(N) m), ``g0`` the nominal gap (m); ``k`` enters also through ``PT``'s current rows."""

    num0: Array
    g0: Array


def pd_step(X, y, AT, BT, C, D):
    """The internal PD of every axis: ``u = X C + D y``, ``X' = X A' + y B'``.

    ``X`` (4n, o) filter states (one row per copy and axis), ``y`` (4n,) gaps (m); ``AT``
    (o, o), ``BT`` (o,), ``C`` (o,), ``D`` scalar: the Tustin-discretised controller of
    :class:`~vibrogym.plants.amb.DecentralizedPD`. Returns ``(u (4n,) A, X' (4n, o))``.
    """
    return X @ C + D * y, X @ AT + y[:, None] * BT


def pair_residual(num0, g0, i_pos, i_neg, x_pos, x_neg, linear):
    """Exact force of opposing magnet pairs minus its linearisation (N), elementwise.

    ``q_+- = (num0 + i_pos|neg) / (g0 - x_pos|neg)`` and ``F = q_+^2 - q_-^2 =
    k [(i0 + i)^2 / (g0 - x)^2 - (i0 - i)^2 / (g0 + x)^2]`` (:mod:`.magnet`; the arguments
    are the :class:`~.layout.MagnetCoordinates` rows), less ``linear`` = ``k_i i + K_x x``.
    Arithmetic operators only, so the same function runs on numpy arrays and torch
    tensors (:func:`magnet_residual`) and, compiled, on the scalars of the fused kernel
    :mod:`vibrogym.envs.amb_kernel`: the magnet law is written once for every backend.
    """
    qp = (num0 + i_pos) / (g0 - x_pos)
    qm = (num0 + i_neg) / (g0 - x_neg)
    return (qp * qp - qm * qm) - linear


def magnet_residual(t, magnet: Magnet):
    """Exact pair forces minus their linearisation, ``(4, n)`` N, from ``t = P' s`` (20, n)
    (rows :data:`~.layout.MAGNET`; :func:`pair_residual` of each axis)."""
    return pair_residual(
        magnet.num0,
        magnet.g0,
        t[MAGNET.i_pos.cols],
        t[MAGNET.i_neg.cols],
        t[MAGNET.x_pos.cols],
        t[MAGNET.x_neg.cols],
        t[MAGNET.linear.cols],
    )


def advance(
    sT,
    r_prev,
    cmd,
    f,
    theta,
    omega,
    unb_amp,
    touchdown,
    prop: Propagators,
    magnet: Magnet,
    mid,
    limit,
    clear2,
    TbT,
    ideal_amplifier: bool = False,
):
    """One control period of all copies (ETD2 sub-steps, :mod:`.simulate`), feature-major.

    Parameters
    ----------
    sT : (16, n) states; r_prev : (4, n) magnet residual of the last sub-step (N).
    cmd : (n, 4) total current commands (A), saturated here at ``limit``.
    f : (n, 4) external bearing forces (N), held.
    theta, omega, unb_amp : (n,) unbalance angle at the start (rad), speed (rad/s),
        unbalance force amplitude ``U Omega^2`` (N).
    touchdown : (n,) bool, copies already down (frozen: state and residual unchanged).
    prop, magnet : :class:`Propagators`, :class:`Magnet`.
    mid : sequence of the sub-step midpoints (s); its length is the number of sub-steps.
    clear2 : squared touchdown clearance (m^2); TbT : (6, 4) position -> bearing map.

    Returns ``(sT', r_prev', touchdown')``: the new states, residuals and touchdown flags
    (copies whose radial bearing displacement reached the clearance at the end).
    """
    xp = namespace(sT)
    cmd = xp.clip(cmd, -limit, limit)
    s0, r0 = sT, r_prev
    if ideal_amplifier:
        sT = xp.concat([sT[: STATE.current.start], _rows(xp, cmd)], axis=0)
    if prop.MzT is not None:
        heldT = prop.GuT @ cmd.T + prop.g[:, None]
    else:
        heldT = (prop.g + xp.matmul(cmd[:, None, :], prop.Gu)[:, 0]).T
    fT = _rows(xp, f)
    zeros = xp.zeros((SUBSTEP.unbalance.width, sT.shape[1]), dtype=sT.dtype)
    for h in mid:
        r = magnet_residual(prop.PT @ sT, magnet)
        if unb_amp is None:
            zu = zeros
        else:
            ang = theta + h * omega
            zu = xp.stack([unb_amp * xp.cos(ang), unb_amp * xp.sin(ang)], axis=0)
        zT = SUBSTEP.concat(xp, state=sT, force=r + fT, unbalance=zu, residual_step=r - r_prev)
        r_prev = r
        if prop.MzT is not None:
            sT = prop.MzT @ zT + heldT
        else:
            sT = xp.matmul(zT.T[:, None, :], prop.Mz)[:, 0].T + heldT
    sT = xp.where(touchdown[None, :], s0, sT)
    r_prev = xp.where(touchdown[None, :], r0, r_prev)
    x = TbT.T @ sT[STATE.position.cols]
    x = x * x
    reached = (
        xp.maximum(x[AXIS.x_left] + x[AXIS.y_left], x[AXIS.x_right] + x[AXIS.y_right]) >= clear2
    )
    return sT, r_prev, touchdown | reached


class EnvConstants(NamedTuple):
    """The env's part of :func:`env_step` (:class:`~vibrogym.envs.amb.AMBSpindleCore`)."""

    action_scale: object  # (4,) A per unit action
    i_eq: object  # (4,) weight currents (A)
    pd: tuple | None  # (AT, BT, C, D) of pd_step, or None without the internal controller
    TsT: object  # (6, 4) position -> sensor map
    qd: object  # (4,) gap weights (1/m^2)
    rd: object  # (4,) command weights (1/A^2)
    reward_scale: float
    touchdown_penalty: float
    force_noise: float  # N, std of the process force per bearing axis and step


def env_step(
    s,
    r_prev,
    pd_state,
    y_meas,
    force,
    theta,
    omega,
    unb_amp,
    touchdown,
    std,
    action,
    noise,
    env: EnvConstants,
    prop: Propagators,
    magnet: Magnet,
    mid,
    limit,
    clear2,
    TbT,
    ideal_amplifier: bool = False,
):
    """One control period of the env (:mod:`vibrogym.envs.amb`): the whole task around
    :func:`advance`.

    ``s`` (n, 16) states (rows), ``pd_state`` (4n, o) or None, ``y_meas`` (n, 4) the last
    measured gaps (the PD's input), ``force`` (n, 4) held external forces, ``std`` (n, 1)
    sensor noise std (m), ``action`` (n, 4) normalised action (clipped by the caller),
    ``noise`` (n, w) standard normals (w = 0, 4 or 8: sensor noise, then process force).

    Returns a dict: ``s``, ``r_prev``, ``pd_state``, ``touchdown`` (the new state), ``command``
    (n, 4) A about the weight current, ``saturated`` (n, 4) bool, ``y_true`` / ``y_meas``
    (n, 4) m, ``reward`` (n,), ``theta`` (n,).
    """
    xp = namespace(s)
    n = s.shape[0]
    w = noise.shape[1]
    u = action * env.action_scale
    pd_next = None
    if env.pd is not None:
        AT, BT, C, D = env.pd
        du, pd_next = pd_step(pd_state, xp.reshape(y_meas, (-1,)), AT, BT, C, D)
        u = u + xp.reshape(du, (n, 4))
    saturated = xp.abs(u + env.i_eq) > limit
    f = force
    if env.force_noise > 0 and w > NOISE.force.start:
        f = f + env.force_noise * noise[:, NOISE.force.cols]
    sT, r_new, td = advance(
        _rows(xp, s),
        _rows(xp, r_prev),
        u + env.i_eq,
        f,
        theta,
        omega,
        unb_amp,
        touchdown,
        prop,
        magnet,
        mid,
        limit,
        clear2,
        TbT,
        ideal_amplifier,
    )
    s_new = sT.T
    y = s_new[:, STATE.position.cols] @ env.TsT
    y_meas = y + std * noise[:, NOISE.sensor.cols] if w else y
    cost = (y * y) @ env.qd + (u * u) @ env.rd
    new = xp.astype(td & ~touchdown, cost.dtype)
    reward = -env.reward_scale * cost - env.touchdown_penalty * new
    return {
        "s": s_new,
        "r_prev": r_new.T,
        "pd_state": pd_next,
        "touchdown": td,
        "command": u,
        "saturated": saturated,
        "y_true": y,
        "y_meas": y_meas,
        "reward": reward,
    }


__all__ = [
    "EnvConstants",
    "Magnet",
    "N_STATES",
    "Propagators",
    "advance",
    "env_step",
    "magnet_residual",
    "namespace",
    "pair_residual",
    "pd_step",
]
