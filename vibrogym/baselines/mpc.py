"""Constrained linear MPC: a condensed box-constrained QP per step on the LQG's estimate.

The classical answer to actuator saturation (DESIGN.md, third round): the LQG of
:mod:`vibrogym.baselines.lqg` with its feedback law ``u = -K x_hat`` replaced by the first
move of a finite-horizon optimal control problem that knows the amplifier limit. Same
design model (the env's nominal one, sampled: :func:`~vibrogym.baselines.structural._design_setup`),
same steady-state Kalman filter in current-estimator form (its gains and its estimate,
:class:`~vibrogym.baselines.lqg.LQGController`), same cost: the reward's ``Q`` on the
output the reward weighs and the reward's ``R`` (``env.cost_weights()``, not the heavier
``design_weights()`` that keep the LQG off the limits: the constraint does that here).

At step ``k``, with ``x_0 = x_hat[k|k]`` and ``v_i = u_i / u_max`` the normalised commands
(``u_max = env.action_scale``), the controller solves

.. math::

    \\min_{v_0, \\dots, v_{N-1}} \\; \\sum_{i=0}^{N-1} \\left( z_i^T Q z_i + u_i^T R u_i
    \\right) + x_N^T P x_N
    \\quad \\text{s.t.} \\quad x_{i+1} = A_d x_i + B_d u_i, \\; z_i = C_z x_i + D_z u_i,
    \\; u_i = \\mathrm{diag}(u_{max}) v_i, \\; -1 \\le v_i \\le 1,

with ``P`` the LQR's discrete Riccati solution (:func:`~vibrogym.baselines.lqg.discrete_lqr`),
and applies ``u_0``. Condensed: the predictions ``[x_1; ...; x_N] = Phi x_0 + Gamma V`` are
eliminated at design time (:func:`condensed_qp`), leaving

.. math::

    \\min_V \\; \\tfrac12 V^T H V + (F x_0)^T V \\quad \\text{s.t.} \\quad -1 \\le V \\le 1,

``V = [v_0; ...; v_{N-1}]`` (``N m`` variables, ``2 N m`` bounds), so a step forms only the
linear term ``F x_0`` and calls the solver (:func:`qpsolvers.solve_problem`), warm-started
from the previous solution shifted by one step (its last move repeated). Sign convention as
the LQG's: the unconstrained minimiser's first move is ``u_0 = -K x_0`` *exactly* (the
terminal cost is the infinite-horizon cost-to-go of the LQR, Rawlings, Mayne & Diehl sec.
2.5), so while no bound is active MPC and the LQG with the same weights give the same
commands, and :meth:`realization` (inherited) is the unconstrained controller. The
prediction starts from the filtered estimate with the noise-free model (the LQR's
certainty equivalence). The solver's command is clipped to the limit (a solver's own
tolerance) and, clipped, enters the estimator's time update, as in the LQG.

If the solver reports no solution (``found`` false, a non-finite result or a
:class:`qpsolvers.exceptions.QPError`), the step falls back to the clipped LQR command
``clip(-K x_hat)`` and counts it: ``episode_info()["qp_failures"]`` (the runner records it
as ``info_qp_failures``); ``saturated_steps`` counts the steps whose applied first move
lies on a bound (within :data:`ON_BOUND`).

Default solver and horizon (measured: ``benchmarks/mpc_solve_time.py``, docs/performance.md
"MPC solve time per step", 2 shared cores, 2026-12-22). DAQP (``daqp``: a dual active-set
method in C for small dense QPs, Arnstrom, Bemporad & Axehill 2022) is the fastest of the
installed solvers on these sizes (40 variables on the inverted-L, 20 on the beam at the
default horizon): a QP call takes 57-65 us (median; DAQP's own share 17-23 us, the rest
is ``qpsolvers`` checking and converting the problem), ProxQP's dense backend (``proxqp``,
a proximal augmented Lagrangian method) 78-178 us (its own 38-134 us, growing with the
horizon), OSQP (``osqp``, ADMM on the sparse form) 850-1040 us, because ``qpsolvers`` sets
up and factorises a new OSQP problem at every call; all three give the same commands (OSQP
to 2.3e-8 of the limit, ProxQP to 1e-9 cold-started). An active-set method on a
strictly convex QP this small needs a few iterations, warm-started from the shifted
solution fewer where bounds stay active (the 5x impulse on the inverted-L: 65 us warm,
90 us cold), and its solution is exact for its active set, not a tolerance away. (ProxQP
warm-started with the primal guess ``qpsolvers`` passes stops up to 6.4e-5 of the limit
short of a bound on the beam: use it with ``warm_start=False``.)

No solver runs at most steps: the QP is strictly convex, so where its unconstrained
minimiser ``V* = -H^-1 F x_0`` (:attr:`MPCController.free_moves`, one matrix product, for
all copies of a batch at once) lies in the box it *is* the solution, and the step takes it
(equal to the solver's to rounding: DAQP's first iterate is the same minimiser, from its own
factorisation). Only the steps where ``V*`` leaves the box call the solver: 11 of 2000 on
the inverted-L at the default impulse, 56 at 5 times it; none of 5000 on the beam, 219 at
5 times (``episode_info()["qp_solves"]``). The whole ``act`` then costs 1.3-1.6 times the
LQG's (before this shortcut, with a solver call at every step: 2.6 times).

The default horizon :data:`DEFAULT_HORIZON` (20 steps: 0.1 s on the inverted-L, 20 ms on
the beam) is where the closed-loop cost stops improving on the scenario that saturates
longest, a 5x impulse on the inverted-L (cost over the open loop 0.33593, 0.33563, 0.33517
and 0.33498 at 5, 10, 20 and 30 steps: 30 gains 0.06 % for 20 % more solve time; at the
default impulse every horizon from 10 on gives the same cost, on the beam every horizon).

Not registered for the AMB (``vibrogym/AMBSpindle-v1``, levitation point, current limits):
out of scope for this round.

References
----------
J. B. Rawlings, D. Q. Mayne, M. M. Diehl, "Model Predictive Control: Theory, Computation,
and Design", 2nd ed., Nob Hill, 2017 (ch. 1: the infinite-horizon LQR; ch. 2: the LQR's
cost-to-go as terminal cost; ch. 8: condensing the dynamics into the QP). J. M.
Maciejowski, "Predictive Control with Constraints", Prentice Hall, 2002 (ch. 2 and 3: the
prediction matrices and the QP of the constrained problem).
D. Arnstrom, A. Bemporad, D. Axehill, "A dual active-set solver for embedded quadratic
programming using recursive LDL^T updates", IEEE TAC 67(8), 2022 (DAQP).
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np
import scipy.sparse

from vibrogym.baselines.base import counts
from vibrogym.baselines.lqg import LQGController, output_weights
from vibrogym.baselines.registry import DESIGN_MODEL, DESIGN_PRIOR, register, windowed
from vibrogym.baselines.robust import lqg_robust
from vibrogym.baselines.structural import STRUCTURES, _design_setup, performance_output
from vibrogym.envs import catalog
from vibrogym.errors import ParameterError, check_bool, check_choice, check_int, check_range

__all__ = ["DEFAULT_HORIZON", "DEFAULT_SOLVER", "SOLVER_SETTINGS", "MPCController", "condensed_qp"]

#: Steps of the prediction horizon (see the module docstring for how it was chosen).
DEFAULT_HORIZON = 20
#: Longest horizon accepted (the condensed Hessian is ``(N m)^2`` and dense).
MAX_HORIZON = 200
#: A move within this much of the limit (normalised; 0.2 mV of 220 V) counts as on the bound
#: in ``saturated_steps`` (the interior-point and ADMM solvers stop a tolerance short of it).
ON_BOUND = 1e-6
#: The QP solver (a :data:`qpsolvers.available_solvers` name; see the module docstring).
DEFAULT_SOLVER = "daqp"
#: Solvers this controller is set up for and the settings it passes them: OSQP and ProxQP
#: get tolerances far below the commands' resolution (their defaults, 1e-3 absolute on the
#: normalised QP, are 0.2 V of a 220 V limit), so the three give the same commands (see the
#: module docstring) and their times compare like with like; OSQP without its polishing
#: step (which osqp 1.1 announces on stdout at every solve, verbose or not) and with
#: ``raise_error`` False (a failure is reported through ``found``); ProxQP on its dense
#: backend; DAQP's defaults are tight already (an active-set solution is exact for its
#: active set). Tested with qpsolvers 4.13, daqp 0.11, osqp 1.1.3, proxsuite 0.8.0.
SOLVER_SETTINGS: dict[str, dict[str, Any]] = {
    "daqp": {},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": False, "raise_error": False},
    "proxqp": {"eps_abs": 1e-9, "backend": "dense"},
}


def condensed_qp(Ad, Bd, Qx, Ru, N, P, horizon: int):
    """The condensed Hessian and linear-term matrix of the finite-horizon LQ problem.

    For ``x_{i+1} = Ad x_i + Bd u_i`` and the cost
    ``sum_{i<horizon} (x_i'Qx x_i + 2 x_i'N u_i + u_i'Ru u_i) + x_h'P x_h``, with the
    predictions eliminated (Maciejowski ch. 2-3), the cost is
    ``U'H U + 2 (F x_0)'U + x_0'(...)x_0`` in ``U = [u_0; ...; u_{h-1}]``.

    Parameters
    ----------
    Ad : (n, n) array
        State matrix.
    Bd : (n, m) array
        Input matrix, any input scaling applied (``Bd diag(u_max)`` for normalised commands).
    Qx, Ru, N : (n, n), (m, m), (n, m) arrays
        State, input and cross weights (:func:`~vibrogym.baselines.lqg.output_weights`).
    P : (n, n) array
        Terminal weight.
    horizon : int
        The number of moves ``h``.

    Returns
    -------
    H : (h m, h m) array
        The Hessian, symmetric.
    F : (h m, n) array
        The linear term's matrix: the QP's linear term is ``F x_0``.
    """
    n, m = Bd.shape
    h = int(horizon)
    # Phi[i] = Ad^(i+1), Gamma[i, j] = Ad^(i-j) Bd for j <= i: block row i predicts x_{i+1}
    powers = [np.eye(n)]
    for _ in range(h):
        powers.append(Ad @ powers[-1])
    Phi = np.vstack(powers[1:])
    Gamma = np.zeros((h * n, h * m))
    for i in range(h):
        for j in range(i + 1):
            Gamma[i * n : (i + 1) * n, j * m : (j + 1) * m] = powers[i - j] @ Bd
    Qbar = np.kron(np.eye(h), Qx)
    Qbar[-n:, -n:] = P
    # cross terms 2 x_i'N u_i: x_0's is linear in U, those of x_1..x_{h-1} are in Gamma
    Nbar = np.zeros((h * n, h * m))
    for i in range(1, h):
        Nbar[(i - 1) * n : i * n, i * m : (i + 1) * m] = N
    H = Gamma.T @ Qbar @ Gamma + Gamma.T @ Nbar + Nbar.T @ Gamma + np.kron(np.eye(h), Ru)
    F = (Gamma.T @ Qbar + Nbar.T) @ Phi
    F[:m] += N.T
    return (H + H.T) / 2, F


class MPCController(LQGController):
    """Box-constrained linear MPC on a Kalman estimate (see the module docstring).

    Parameters
    ----------
    Ad, Bd, C, D : discrete design model; strictly proper (``D`` zero or ``None``: the
        sampled form the structural envs need), so the estimate does not depend on the
        command being computed.
    Q : (p, p) or (pz, pz) output weight; R : (m, m) weight on the physical command; the
        stage cost ``z'Qz + u'Ru`` with ``z = Cz x + Dz u`` (default ``C, D``).
    W, V, G, H : noise covariances and channels of the Kalman filter (as
        :class:`~vibrogym.baselines.lqg.LQGController`).
    action_scale : scalar or (m,), the limit ``u_max`` (physical units per unit action,
        e.g. 220 V): the box ``|u_i| <= u_max``.
    horizon : int, moves ``N`` in the QP (1 to :data:`MAX_HORIZON`).
    solver : a :data:`SOLVER_SETTINGS` solver installed for :mod:`qpsolvers`.
    warm_start : start each solve from the previous solution shifted by one step (default;
        False: the solver's cold start, for comparison).
    dt, name, Cz, Dz : as :class:`~vibrogym.baselines.lqg.LQGController`.

    Attributes
    ----------
    K, S, kalman : the LQR gain, its Riccati solution (the terminal weight ``P``) and the
        Kalman gains, from :class:`~vibrogym.baselines.lqg.LQGController`.
    qp_hessian : (N m, N m), qp_linear : (N m, n): ``H`` and ``F`` of the normalised QP
        (both divided by the mean of ``diag(H)``, which leaves the minimiser unchanged and
        puts the solvers' absolute tolerances on a unit scale).
    free_moves : (N m, n), ``-H^-1 F``: the unconstrained minimiser from an estimate.
    """

    supports_batch = True  # copies that need a QP solve it one at a time (see act)

    name = "mpc"

    def __init__(
        self,
        Ad,
        Bd,
        C,
        D,
        Q,
        R,
        W,
        V,
        *,
        G=None,
        H=None,
        action_scale=1.0,
        horizon: int = DEFAULT_HORIZON,
        solver: str = DEFAULT_SOLVER,
        warm_start: bool = True,
        dt=None,
        name=None,
        Cz=None,
        Dz=None,
    ):
        import qpsolvers

        # before the LQG's __init__, whose reset() reads the width of the move states
        self.horizon = check_int("horizon", horizon, 1, MAX_HORIZON)
        self._n_moves = self.horizon * np.shape(Bd)[1]
        super().__init__(
            Ad,
            Bd,
            C,
            D,
            Q,
            R,
            W,
            V,
            G=G,
            H=H,
            action_scale=action_scale,
            dt=dt,
            name=name,
            Cz=Cz,
            Dz=Dz,
        )
        if np.any(self.D):
            raise ParameterError(
                "MPC needs a strictly proper design model (D = 0), e.g. "
                "the sampled model of DiscreteModel.sampled()"
            )
        installed = [s for s in SOLVER_SETTINGS if s in qpsolvers.available_solvers]
        self.solver = check_choice("solver", solver, installed)
        self.warm_start = check_bool("warm_start", warm_start)
        m = self.Bd.shape[1]
        if Cz is None:  # the LQG's defaults: the cost weighs the measured outputs
            Cz, Dz = self.C, self.D
        elif Dz is None:
            Dz = np.zeros((np.shape(Cz)[0], m))
        Qx, Ru, N = output_weights(Cz, Dz, Q, R)
        s = self.scale  # normalised moves: u = diag(s) v
        Hq, Fq = condensed_qp(
            self.Ad, self.Bd * s, Qx, s[:, None] * Ru * s, N * s, self.S, self.horizon
        )
        c = np.mean(np.diag(Hq))
        self.qp_hessian, self.qp_linear = Hq / c, Fq / c
        self.free_moves = -np.linalg.solve(self.qp_hessian, self.qp_linear)
        self._solve, self._qp_error = qpsolvers.solve_problem, qpsolvers.exceptions.QPError
        # the sparse-only solvers (OSQP) get P as CSC once, not converted at every call
        P = (
            self.qp_hessian
            if self.solver in qpsolvers.dense_solvers
            else scipy.sparse.csc_matrix(self.qp_hessian)
        )
        ones = np.ones(self.horizon * m)
        self._problem = qpsolvers.Problem(P, 0 * ones, lb=-ones, ub=ones)

    # the per-copy states of initial_state(), set by reset_states() (base.CopyState)
    _warm: np.ndarray
    _has_warm: np.ndarray
    _failures: np.ndarray
    _qp_calls: np.ndarray

    def initial_state(self) -> dict[str, np.ndarray]:
        """The LQG's states, the warm start (the last moves shifted, and whether there is
        one) and the counters of failed and of solver-run QPs: all zero."""
        return {
            **super().initial_state(),
            "_warm": np.zeros(self._n_moves),
            "_has_warm": np.zeros(()),
            "_failures": np.zeros(()),
            "_qp_calls": np.zeros(()),
        }

    def solve(self, x0, warm=None) -> np.ndarray | None:
        """The QP's normalised moves ``V`` ((N, m), rows ``v_i``) from one estimate ``x0``
        (physical state of the design model); None if the solver finds none.

        When the unconstrained minimiser ``-H^-1 F x0`` (:attr:`free_moves`) lies in the box
        it is the QP's solution (the QP is strictly convex) and no solver runs: the usual
        case away from the limits. Otherwise the solver runs, started from ``warm`` (the
        flattened moves to start from; None: its cold start).
        """
        free = self.free_moves @ x0
        if np.all(np.abs(free) <= 1.0):
            return free.reshape(self.horizon, -1)
        moves = self._solve_qp(x0, warm)
        return None if moves is None else moves.reshape(self.horizon, -1)

    def _solve_qp(self, x0, warm) -> np.ndarray | None:
        """The solver's flattened moves from ``x0`` (clipped to the box), or None."""
        self._problem.q = self.qp_linear @ x0
        try:
            sol = self._solve(
                self._problem, self.solver, initvals=warm, **SOLVER_SETTINGS[self.solver]
            )
        except self._qp_error:
            return None
        if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
            return None
        return np.clip(sol.x, -1.0, 1.0)

    def act(self, observation) -> np.ndarray:
        """The first move of each copy's QP. The unconstrained minimisers of all copies are
        one matrix product; only the copies whose minimiser leaves the box run the solver
        (one call each, warm-started from their own shifted moves; :meth:`solve`)."""
        y = self._measurement(observation)
        x_hat = self._xbar @ self._Hx.T + y @ self._Hy.T  # the LQG's estimate (D = 0, no integrals)
        X, warm = np.atleast_2d(x_hat), np.atleast_2d(self._warm)
        has_warm = np.atleast_1d(self._has_warm)
        moves = X @ self.free_moves.T
        m = self.scale.size
        solved = np.abs(moves).max(axis=1) > 1.0
        failed = np.zeros(len(X), dtype=bool)
        for i in np.flatnonzero(solved):
            sol = self._solve_qp(X[i], warm[i] if has_warm[i] else None)
            if sol is None:
                failed[i] = True
                moves[i] = 0.0
                moves[i, :m] = np.clip(-self.K @ X[i] / self.scale, -1.0, 1.0)
            else:
                moves[i] = sol
        action = moves[:, :m].reshape(np.shape(x_hat)[:-1] + (m,))
        if self.warm_start:
            shifted = np.concatenate([moves[:, m:], moves[:, -m:]], axis=1)
            self._warm = shifted.reshape(np.shape(self._warm))
            self._has_warm = (~failed).astype(float).reshape(np.shape(self._has_warm))
        self._failures = self._failures + failed.reshape(np.shape(self._failures))
        self._qp_calls = self._qp_calls + solved.reshape(np.shape(self._qp_calls))
        self._estimate(y, action * self.scale)
        self._saturated = self._saturated + np.any(np.abs(action) >= 1.0 - ON_BOUND, axis=-1)
        self._steps = self._steps + 1
        return action

    def episode_info(self) -> dict[str, Any]:
        """The LQG's, with ``qp_failures`` (steps that fell back to the clipped LQR command)
        and ``qp_solves`` (steps whose unconstrained minimiser left the box, so the solver
        ran)."""
        return {
            **super().episode_info(),
            "qp_failures": counts(self._failures),
            "qp_solves": counts(self._qp_calls),
        }


def _mpc_design(
    env,
    model_options: dict,
    name: str,
    *,
    horizon: int = DEFAULT_HORIZON,
    control_weight_scale: float = 1.0,
    disturbance_std=None,
    sensor_std=None,
    solver: str = DEFAULT_SOLVER,
    warm_start: bool = True,
):
    """:class:`MPCController` on ``env.design_model(**model_options)`` (sampled) with the
    reward's weights (``env.cost_weights()``; ``control_weight_scale`` multiplies R: default
    1, no design weight the agents do not pay), ``horizon`` moves, ``solver``, ``warm_start``
    and the ``lqg`` noise model (``disturbance_std``, ``sensor_std``: ``_design_setup``)."""
    scale = check_range("control_weight_scale", control_weight_scale, 1e-9, 1e9)
    model, dmodel, W, V = _design_setup(env, model_options, disturbance_std, sensor_std)
    Q, R = env.cost_weights()
    ctrl = MPCController.from_model(
        dmodel,
        Q,
        R * scale,
        W,
        V,
        action_scale=env.action_scale,
        horizon=horizon,
        solver=solver,
        warm_start=warm_start,
        name=name,
        **performance_output(env, model_options),
    )
    return windowed(env, ctrl, model.n_outputs)


def _split(options: dict) -> tuple[dict, dict]:
    """``options`` split into the MPC's own (:func:`_mpc_design`'s keywords) and the rest."""
    names = inspect.signature(_mpc_design).parameters
    own = {k: v for k, v in options.items() if k in names}
    return own, {k: v for k, v in options.items() if k not in own}


@register(
    "mpc",
    "linear MPC: box-constrained QP at the amplifier limit per step (DAQP), "
    "Riccati terminal cost, Kalman estimate, the reward's weights",
    env_ids=STRUCTURES,
    forwards=(_mpc_design, DESIGN_MODEL),
)
def _mpc(env, **options):
    """MPC on the nominal design model: the options of :func:`_mpc_design`; the others go
    to ``env.design_model`` (payload, reduced-model name)."""
    own, model_options = _split(options)
    return _mpc_design(env, model_options, "mpc", **own)


@register(
    "mpc_robust",
    "equal-prior MPC: mpc on the payload lqg_robust's multi-model "
    "selection picks from the declared prior",
    env_ids=catalog.env_ids("kumar"),
    forwards=(_mpc_design, lqg_robust, DESIGN_PRIOR),
)
def _mpc_robust(env, **options):
    """``mpc`` on ``env.design_model(**chosen)``, ``chosen`` the design model that
    :func:`~vibrogym.baselines.robust.lqg_robust` selects with the remaining options
    (``prior``, ``tip_mass_range``, ``n_candidates``, ``n_grid``, ``criterion``);
    ``design_tip_mass`` (kg) records it."""
    own, selection = _split(options)
    chosen = lqg_robust(env, **selection).design["model"]
    ctrl = _mpc_design(env, chosen, "mpc_robust", **own)
    ctrl.design_tip_mass = chosen["tip_mass"]
    return ctrl
