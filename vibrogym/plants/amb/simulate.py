"""Batched nonlinear simulation of the AMB spindle (``(n, 16)`` state arrays, no copy loop).

Equations (state of :mod:`.rotor`): ``q' = v``,
``M v' = -K q - (C + Omega G) v + Tb' F(i, Tb q) + Q_g + Tb' f_ext + Tu' f_unb(t)``,
``i' = (sat(i_cmd) - i) / tau`` with ``F`` the exact pair force (:mod:`.magnet`), ``Q_g`` the
weight, ``f_ext`` external forces at the bearings and ``f_unb`` the synchronous unbalance force
``U Omega^2 [cos(theta), sin(theta)]``, ``theta = Omega t + theta_0``, at axial position
``unbalance_z``.

Integrator: exponential time differencing of second order (ETD2, Adams-Bashforth form).
``A s + B i_cmd`` holds everything linear, including the magnets' linearisation at the
equilibrium (:func:`~vibrogym.plants.amb.rotor.state_matrices`); over a sub-step ``h``
it is integrated exactly by the matrix exponential (per-copy propagators, because ``A``
depends on each copy's speed). The magnet residual ``F - k_i i - K_x x`` is extrapolated
linearly over the sub-step from its last two values (the ``int e^{A(h-t)} t dt`` slope
channel of the propagator); the weight and the external forces are held and the unbalance
is taken at the sub-step midpoint. The unstable rigid modes, the stiff amplifier lag and the 500 Hz bending mode
are therefore exact; only the slowly varying residual is approximated. Why hand-written:
scipy's ODE solvers are per-trajectory and adaptive (a Python loop over copies); this
scheme is one batched matrix product per sub-step. The sub-step choice is checked against
a tight ``scipy.integrate.solve_ivp`` (DOP853) reference in ``tests/test_amb_plant.py``
and in ``docs/amb.md``: default 4 sub-steps per 2.5 kHz control period (10 kHz).
:meth:`AMBSimulator.rhs` is the full nonlinear right-hand side, for the reference and for
an RK4 cross-check (:meth:`AMBSimulator.advance_rk4`).

One definition of the scheme: :func:`vibrogym.plants.amb.dynamics.advance` (array API:
numpy here and in the env's numpy path, torch in :mod:`vibrogym.envs.amb_torch`), in
feature-major arrays so that every elementwise operation runs over a row of all copies;
:meth:`AMBSimulator.advance` calls it on the simulator's arrays. The env's compiled fast
path :func:`vibrogym.envs.amb_kernel.amb_step` (numba, optional extra ``fast``) is the same
arithmetic fused over all copies, reading the simulator's packed per-copy rows
(:attr:`AMBSimulator.packed`); it agrees with the definition to rounding
(``tests/test_fast_kernels.py``), and the accuracy against the fine reference above holds
for both.

Touchdown: when the radial displacement at a bearing reaches the clearance (checked at the
end of every control period: at the 0.4 ms period a falling rotor moves a few tens of um at
most, far from the 0.4 mm gap where the force law is singular) the copy is flagged and
frozen (its state no longer changes) until it is reset.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from vibrogym.errors import ParameterError, ShapeError
from vibrogym.plants.amb import dynamics
from vibrogym.plants.amb.layout import AXIS, MAGNET, PROPAGATOR_INPUTS, ROW, STATE, SUBSTEP, Block
from vibrogym.plants.amb.magnet import pair_force
from vibrogym.plants.amb.params import AMBParams
from vibrogym.plants.amb.rotor import (
    MAX_SPEED_RPM,
    N_STATES,
    axial_map,
    equilibrium,
    rotor_matrices,
    rpm_to_rad_s,
    state_matrices,
)


def _packed(block: Block, doc: str) -> property:
    """A property over the packed column(s) ``block`` (a width-1 block as a 1-d column): a
    view; assignment writes into it."""
    cols = block.start if block.width == 1 else block.cols

    def get(self):
        return self.packed[:, cols]

    def put(self, value):
        self.packed[:, cols] = value

    return property(get, put, doc=doc)


class AMBSimulator:
    """``n`` copies of the nonlinear AMB spindle, advanced one control period at a time.

    Parameters
    ----------
    params : AMBParams, optional (defaults).
    num_copies : int, number of copies ``n``.
    dt : float, control period (s), default 1/2500.
    substeps : int, sub-steps per control period (default 4: 10 kHz at 2.5 kHz control).
    unbalance_z : float, axial position (m) of the unbalance mass, default 0 (static unbalance).
    extra_columns : int, columns appended to the packed per-copy row for the caller (the
        env keeps its controller and measurement there, for the compiled step of
        :mod:`vibrogym.envs.amb_kernel`).

    The per-copy arrays (:attr:`state`, :attr:`theta`, :attr:`omega`, :attr:`unb_amp`,
    :attr:`touchdown`, the magnet residual) are columns of one packed ``(n,
    ROW.simulator_width + extra_columns)`` array :attr:`packed` (the simulator's blocks of
    :class:`~vibrogym.plants.amb.layout.RowLayout`), so that a compiled step can take them
    as one argument; assigning to the attributes writes into it.
    """

    def __init__(
        self,
        params: AMBParams | None = None,
        num_copies: int = 1,
        dt: float = 1.0 / 2500.0,
        substeps: int = 4,
        unbalance_z: float = 0.0,
        extra_columns: int = 0,
    ):
        self.params = AMBParams() if params is None else params
        if not isinstance(num_copies, (int, np.integer)) or num_copies < 1:
            raise ParameterError(f"num_copies = {num_copies!r} must be a positive integer")
        if not isinstance(substeps, (int, np.integer)) or not 1 <= substeps <= 1000:
            raise ParameterError(f"substeps = {substeps!r} must be an integer in [1, 1000]")
        if not np.isfinite(dt) or not 1e-6 <= dt <= 1e-2:
            raise ParameterError(f"dt = {dt!r} s is outside the allowed range [1e-06, 0.01] s")
        if abs(unbalance_z) > 0.5 * self.params.rotor_length:
            raise ParameterError(
                f"unbalance_z = {unbalance_z!r} m lies outside the rotor "
                f"[-{0.5 * self.params.rotor_length}, "
                f"{0.5 * self.params.rotor_length}] m"
            )
        p = self.params
        self.n = int(num_copies)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        mats = rotor_matrices(p)
        self._mats = mats
        self.Tb, self.Ts = mats.Tb, mats.Ts
        self._TbT = np.ascontiguousarray(mats.Tb.T)
        self._TsT = np.ascontiguousarray(mats.Ts.T)
        self.s_eq, self.i_eq = equilibrium(p)
        _, _, Bq, kx = state_matrices(p, 0.0)
        self._kx = kx
        self._ki = p.current_gain
        self._k, self._i0, self._g0 = p.force_constant, p.bias_current, p.air_gap
        self._tau = p.amplifier_time_constant
        self._limit = p.current_limit
        self._Tu = axial_map(p, [unbalance_z, unbalance_z])[
            [AXIS.x_left, AXIS.y_left]
        ]  # (2, 6): x, y
        # generalised force inputs of the held part: [residual/ext at bearings (4), unbalance (2)]
        # (SUBSTEP's force and unbalance blocks)
        self._Wq = np.vstack([mats.Tb, self._Tu])  # (6, 6): Q = Wq' w
        self._grav = mats.gravity_force
        # the propagators at a speed (rpm) and, keyed ("T", speed), their transposes
        self._cache: dict[float | tuple[str, float], tuple[np.ndarray, ...]] = {}
        self.packed = np.zeros((self.n, ROW.simulator_width + int(extra_columns)))
        self.state = self.s_eq
        self.speed_rpm = np.zeros(self.n)
        self.unbalance = np.zeros(self.n)  # kg m
        self.time = np.zeros(self.n)
        # per-copy propagator rows for z = [s (16), residual + f_ext (4), unbalance (2),
        # residual increment (4)]: s_next = z @ Mz + i_cmd @ Gu + g
        self._Mz = np.zeros((self.n, SUBSTEP.width, N_STATES))
        self._Gu = np.zeros((self.n, 4, N_STATES))
        self._g0vec = np.zeros((self.n, N_STATES))
        # s @ P = the magnet coordinates (layout.MAGNET): sqrt(k) [i, -i], [x_b, -x_b],
        # linearised force k_i i + K_x x_b; the pair force is then a difference of squares
        # of (sqrt(k) i0 + P_i s) / (g0 - P_x s).
        pos, cur, eye = STATE.position.cols, STATE.current.cols, np.eye(STATE.current.width)
        L = np.zeros((MAGNET.linear.width, N_STATES))
        L[:, pos] = kx[:, None] * mats.Tb
        L[:, cur] = self._ki * eye
        rk = np.sqrt(self._k)
        P = np.zeros((N_STATES, MAGNET.width))
        P[cur, MAGNET.i_pos.cols], P[cur, MAGNET.i_neg.cols] = rk * eye, -rk * eye
        P[pos, MAGNET.x_pos.cols], P[pos, MAGNET.x_neg.cols] = self._TbT, -self._TbT
        P[:, MAGNET.linear.cols] = L.T
        self._P = P
        self._PT = np.ascontiguousarray(P.T)
        self._num0 = rk * self._i0
        self.magnet = dynamics.Magnet(self._num0, self._g0)
        self._clear2 = p.touchdown_clearance**2
        self._mid = (np.arange(self.substeps) + 0.5) * self.h  # sub-step midpoints (s)
        self._has_unbalance = False
        # the speed of all copies while they share one (rpm)
        self._shared_speed: float | None = None
        # set by set_speed: the shared speed's propagators (None: per-copy ones), their
        # transposes and the shared speed in rad/s
        self._shared: tuple[np.ndarray, ...] | None
        self._shared_T: tuple[np.ndarray, ...]
        self._shared_omega: float
        self.set_speed(np.arange(self.n), np.zeros(self.n))

    # -- packed per-copy arrays (views of `packed`; assignment writes into it) -------------
    state = _packed(ROW.state, "``(n, 16)`` states of all copies (a view).")
    _r_prev = _packed(ROW.r_prev, "``(n, 4)`` magnet residual at the last sub-step (a view).")
    theta = _packed(ROW.theta, "``(n,)`` unbalance angles (rad; a view).")
    omega = _packed(ROW.omega, "``(n,)`` rotation speeds (rad/s; a view).")
    unb_amp = _packed(
        ROW.unb_amp,
        "``(n,)`` unbalance force amplitudes ``U Omega^2`` (N; a "
        "view), set from :attr:`unbalance` and the speed at each reset.",
    )

    @property
    def touchdown(self) -> np.ndarray:
        """``(n,)`` bool: copies touched down (a new array)."""
        return self.packed[:, ROW.touchdown.start] != 0.0

    @touchdown.setter
    def touchdown(self, value):
        self.packed[:, ROW.touchdown.start] = value

    def _update_unbalance(self) -> None:
        amp = np.multiply(self.unbalance, np.square(self.omega), out=self.unb_amp)
        self._has_unbalance = bool(amp.any())

    # -- propagators -----------------------------------------------------------------------
    def _propagators(self, speed_rpm: float):
        key = float(speed_rpm)
        if key not in self._cache:
            A, B, Bq, _ = state_matrices(self.params, key)
            n, h = N_STATES, self.h
            # columns: layout.PROPAGATOR_INPUTS (command, force and unbalance: Wq's rows, gravity)
            G = np.hstack([B, Bq @ self._Wq.T, Bq @ self._grav[:, None]])  # (16, 4 + 6 + 1)
            Gr = Bq @ self._mats.Tb.T  # (16, 4): residual slope channel
            g, r = G.shape[1], Gr.shape[1]
            # expm of [[A, G, Gr, 0], [0, 0, 0, 0], [0, 0, 0, I], [0, 0, 0, 0]] h: the block
            # (0, 1) is int_0^h e^{A(h-t)} dt G and (0, 3) is int_0^h e^{A(h-t)} t dt Gr.
            big = np.zeros((n + g + 2 * r, n + g + 2 * r))
            big[:n, :n], big[:n, n : n + g], big[:n, n + g : n + g + r] = A, G, Gr
            big[n + g : n + g + r, n + g + r :] = np.eye(r)
            E = scipy.linalg.expm(big * h)
            Phi, Gam, Gam1 = E[:n, :n], E[:n, n : n + g], E[:n, n + g + r :] / h
            cols = PROPAGATOR_INPUTS
            Mz = SUBSTEP.concat(
                dynamics.namespace(Phi),
                state=Phi.T,
                force=Gam[:, cols.force.cols].T,
                unbalance=Gam[:, cols.unbalance.cols].T,
                residual_step=Gam1.T,
            )
            self._cache[key] = (
                Mz,
                Gam[:, cols.command.cols].T.copy(),
                Gam[:, cols.gravity.start].copy(),
            )
            self._cache[("T", key)] = tuple(np.ascontiguousarray(m.T) for m in self._cache[key])
        return self._cache[key]

    def set_speed(self, idx, speed_rpm, _unbalance: bool = True) -> None:
        """Set the rotation speed (rpm, 0-10000) of copies ``idx``."""
        idx = np.atleast_1d(np.asarray(idx, dtype=int))
        if isinstance(speed_rpm, (float, int)) and speed_rpm == self._shared_speed:
            # fast path (a reset at the speed all copies share, checked when it was set)
            self.speed_rpm[idx] = speed_rpm
            self.omega[idx] = self._shared_omega
        else:
            speed = np.broadcast_to(np.asarray(speed_rpm, dtype=float), idx.shape)
            if not np.all((speed >= 0) & (speed <= MAX_SPEED_RPM)):
                raise ParameterError(
                    f"speed_rpm = {speed.tolist()} rpm is outside the allowed "
                    f"range [0, {MAX_SPEED_RPM:g}] rpm"
                )
            self.speed_rpm[idx] = speed
            self.omega[idx] = rpm_to_rad_s(speed)
            first = float(self.speed_rpm[0])
            if np.all(self.speed_rpm == first):
                self._shared = self._propagators(first)
                self._shared_T = self._cache[("T", first)]
                self._shared_speed, self._shared_omega = first, float(rpm_to_rad_s(first))
            else:  # per-copy propagators (filled at reset only; cached per distinct speed)
                self._shared = None
                self._shared_speed = None
                for i, sp in enumerate(self.speed_rpm):
                    self._Mz[i], self._Gu[i], self._g0vec[i] = self._propagators(sp)
        if _unbalance:
            self._update_unbalance()

    def reset(self, idx, state=None, speed_rpm=0.0, unbalance_kg_m=0.0, phase=0.0) -> None:
        """Restart copies ``idx`` at ``state`` ((k, 16); default the equilibrium)."""
        idx = np.atleast_1d(np.asarray(idx, dtype=int))
        self.set_speed(idx, speed_rpm, _unbalance=False)
        if state is None:
            state = np.broadcast_to(self.s_eq, (idx.size, N_STATES))
        else:
            state = np.asarray(state, dtype=float)
            if state.shape[-1] != N_STATES:
                raise ShapeError(f"state has shape {state.shape}, expected (k, {N_STATES})")
        self.state[idx] = state
        self.unbalance[idx] = unbalance_kg_m
        self._update_unbalance()
        self.theta[idx] = phase
        self.time[idx] = 0.0
        self.packed[idx, ROW.touchdown.start] = 0.0
        self._r_prev[idx] = self._magnet_residual(state)

    # -- forces --------------------------------------------------------------------------
    def _magnet_residual(self, s: np.ndarray) -> np.ndarray:
        """Exact pair forces minus their linearisation ``k_i i + K_x x`` at the bearings (n, 4)."""
        x = s[:, STATE.position.cols] @ self._TbT
        lim = 0.95 * self._g0
        np.minimum(np.maximum(x, -lim, out=x), lim, out=x)  # (np.clip's wrapper costs more)
        i = s[:, STATE.current.cols]
        return pair_force(i, x, self._k, self._i0, self._g0) - self._ki * i - self._kx * x

    def _unbalance_force(self, omega, unbalance, theta) -> np.ndarray:
        amp = unbalance * omega**2
        return np.stack([amp * np.cos(theta), amp * np.sin(theta)], axis=-1)

    def saturate(self, i_cmd: np.ndarray) -> np.ndarray:
        """Amplifier saturation of the total current command (A) at the current limit."""
        return np.clip(i_cmd, -self._limit, self._limit)

    def rhs(self, s, i_cmd, f_ext, theta) -> np.ndarray:
        """Full nonlinear right-hand side ``s'`` (n, 16) (no touchdown handling).

        ``i_cmd`` (n, 4) total current command (A, saturated here), ``f_ext`` (n, 4) bearing
        forces (N), ``theta`` (n,) unbalance angle (rad) at this instant.
        """
        s = np.atleast_2d(s)
        m = self._mats
        q, v, i = s[:, STATE.position.cols], s[:, STATE.velocity.cols], s[:, STATE.current.cols]
        cmd = self.saturate(np.asarray(i_cmd, dtype=float))
        if self._tau == 0:
            i = np.broadcast_to(cmd, i.shape)
        x = q @ self._TbT
        F = pair_force(i, x, self._k, self._i0, self._g0) + f_ext
        Q = -q @ m.K.T - v @ m.C.T - self.omega[:, None] * (v @ m.G.T) + F @ self.Tb + self._grav
        Q = Q + self._unbalance_force(self.omega, self.unbalance, theta) @ self._Tu
        acc = np.linalg.solve(m.M, Q.T).T
        di = np.zeros_like(i) if self._tau == 0 else (cmd - i) / self._tau
        return np.hstack([v, acc, di])

    # -- stepping ------------------------------------------------------------------------
    def advance(self, i_cmd, f_ext=None) -> None:
        """Advance every copy one control period with the current commands held (ZOH).

        ``i_cmd`` (n, 4): total current commands (A; saturated at the current limit);
        ``f_ext`` (n, 4): external forces at the bearings (N), held, or None. Copies already
        touched down do not move; a copy whose radial bearing displacement has reached the
        clearance at the end of the period is flagged in :attr:`touchdown` and frozen.
        """
        f = np.zeros((self.n, 4)) if f_ext is None else np.asarray(f_ext, dtype=float)
        sT, r_prev, touchdown = dynamics.advance(
            np.ascontiguousarray(self.state.T),
            self._r_prev.T,
            i_cmd,
            f,
            self.theta,
            self.omega,
            self.unb_amp if self._has_unbalance else None,
            self.touchdown,
            self.propagators(),
            self.magnet,
            self._mid,
            self._limit,
            self._clear2,
            self._TbT,
            self._tau == 0,
        )
        self.commit(sT.T, r_prev.T, touchdown)

    def commit(self, state, r_prev, touchdown) -> None:
        """Store the result of a control period of every copy and advance the clocks
        (:func:`vibrogym.plants.amb.dynamics.advance` gives the arguments)."""
        self._r_prev = r_prev
        self.state = state
        self.touchdown = touchdown
        self.theta = self.theta + self.omega * self.dt
        self.time = self.time + self.dt

    def propagators(self) -> dynamics.Propagators:
        """The sub-step matrices of the copies' speeds (:class:`~.dynamics.Propagators`)."""
        if self._shared is not None:
            MzT, GuT, g = self._shared_T
            return dynamics.Propagators(self._PT, MzT, GuT, g, None, None)
        return dynamics.Propagators(self._PT, None, None, self._g0vec, self._Mz, self._Gu)

    def advance_rk4(self, i_cmd, f_ext=None, substeps: int | None = None) -> None:
        """Advance one control period by classical RK4 on :meth:`rhs` (cross-check only)."""
        cmd = np.asarray(i_cmd, dtype=float)
        f = np.zeros((self.n, 4)) if f_ext is None else np.asarray(f_ext, dtype=float)
        k = self.substeps if substeps is None else int(substeps)
        h = self.dt / k
        s = self.state
        for _ in range(k):
            th = self.theta
            k1 = self.rhs(s, cmd, f, th)
            k2 = self.rhs(s + 0.5 * h * k1, cmd, f, th + 0.5 * h * self.omega)
            k3 = self.rhs(s + 0.5 * h * k2, cmd, f, th + 0.5 * h * self.omega)
            k4 = self.rhs(s + h * k3, cmd, f, th + h * self.omega)
            s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            self.theta = th + h * self.omega
        self.state = s
        self.time = self.time + self.dt

    # -- measurements --------------------------------------------------------------------
    def gaps(self) -> np.ndarray:
        """Sensor displacements (m) of all copies, (n, 4), axis order :data:`AXES`."""
        return self.state[:, STATE.position.cols] @ self._TsT

    def bearing_displacements(self) -> np.ndarray:
        """Rotor displacements (m) at the bearing axes, (n, 4)."""
        return self.state[:, STATE.position.cols] @ self._TbT

    def radial_bearing_displacement(self) -> np.ndarray:
        """Radial displacement (m) at the left and right bearings, (n, 2)."""
        x = self.bearing_displacements()
        return np.hypot(x[:, [AXIS.x_left, AXIS.x_right]], x[:, [AXIS.y_left, AXIS.y_right]])

    def currents(self) -> np.ndarray:
        """Coil control currents (A), (n, 4)."""
        return self.state[:, STATE.current.cols].copy()
