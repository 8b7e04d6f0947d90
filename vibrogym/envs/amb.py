"""``vibrogym/AMBSpindle-v1``: a spindle levitated by two radial active magnetic bearings.

## Description
An MBC500-like horizontal rotor on two radial magnetic bearings (Balini et al. 2010; plant in
:mod:`vibrogym.plants.amb`): rigid-body translation and tilt in both planes with gyroscopic
coupling, the first bending mode (500 Hz), a first-order current amplifier per coil pair,
and the exact nonlinear force of each opposing electromagnet pair (a Hammerstein input
nonlinearity that also depends on the gap). The open loop is unstable. The task: keep the
rotor centred against start offsets, unbalance at speed and force steps, with little current.

With ``internal_controller=True`` (default) the rig's decentralized PD (no integral action,
:class:`~vibrogym.plants.amb.DecentralizedPD`) runs inside the env on the measured gaps and
the action is *added* to its output: the closed-loop identification set-up of the paper and
an easier RL task. With ``internal_controller=False`` the action alone drives the coils and
the rotor falls onto its backup bearings within about 30 ms unless the policy stabilises it.

## Action Space
``Box(-1, 1, (4,), float32)``: control-current commands of the four bearing axes
``[x_left, x_right, y_left, y_right]`` normalised to the current limit (0.5 A). The total
command (weight current + internal controller + action) saturates at +-0.5 A in the
amplifier (``info["current_saturated"]``); actions outside [-1, 1] are clipped and flagged in
``info["saturated"]``; NaN/inf or a wrong shape raise :class:`~vibrogym.errors.ActionError`.

## Observation Space
``observation="sensors"`` (default): ``Box(-inf, inf, (4 * obs_window,), float32)``, the
measured gaps of the last ``obs_window`` samples, oldest first, each divided by the declared
scale 2^-17 m = 7.63 um (:data:`GAP_SCALE_M`; a power of two near the reward's 10 um, so
``obs * env.unwrapped.observation_scale`` is the measured float32 gap in m exactly; the
0.2 mm touchdown clearance is 26.2).

| index | observation | unit | scale (1 =) |
|---|---|---|---|
| 4k + 0 | horizontal displacement at the left sensor (z = -0.12 m) | m | 7.63 um |
| 4k + 1 | horizontal displacement at the right sensor (z = +0.12 m) | m | 7.63 um |
| 4k + 2 | vertical displacement at the left sensor | m | 7.63 um |
| 4k + 3 | vertical displacement at the right sensor | m | 7.63 um |
| 4 obs_window | with ``obs_speed=True``: the tachometer reading ``tachometer_rpm()``, in [0, 1] | rpm | 10000 rpm |

``obs_speed=True`` appends one entry, the rotor speed of the running episode as the rig's
tachometer reads it (``env.unwrapped.tachometer_rpm()``, the input of the synchronous
baselines), divided by :data:`~vibrogym.envs.observation.SPEED_SCALE_RPM` = 10000 rpm (the
scenarios' speed range onto [0, 1], the entry's bounds; float32). It is not windowed: the
speed is constant over an episode, so one entry per step carries all of it. It follows the
gaps with ``observation="state"`` too (the state does not hold the speed). Without it a
learner with an 8-sample window sees 3.2 ms of gaps (a quarter revolution at 4500 rpm) and
must infer the speed that the classical rows read directly (docs/amb.md).

``observation="state"`` (**oracle setting, an upper bound**; ``obs_window`` must be 1):
``Box(-inf, inf, (16,), float32)``, the simulation state
(:data:`~vibrogym.plants.amb.rotor.STATE_NAMES`), divided by declared physical scales
rounded to powers of two: translations by 7.63 um, tilts and the bending coordinate by what
moves the farther bearing by 7.63 um, velocities by those times 2 pi 50 Hz
(:data:`STATE_SCALE_BANDWIDTH_HZ`), coil currents by the 0.5 A limit.

Each sample is the true displacement plus white Gaussian noise of ``sensor_noise_std``
(default 0.2 um).

## Rewards
``r_k = -reward_scale * (y' Q y + u' R u) - touchdown_penalty * touchdown`` with ``y`` the
noise-free gaps after the step (m), ``u`` the total current command about the weight current
(A), ``Q = I / gap_ref_m^2`` (default 10 um), ``R = control_weight * I / 0.5^2`` and
``reward_scale = dt``; ``touchdown_penalty`` (default 100) on the step that touches down.
``env.cost_weights()`` returns ``(Q, R)``.

## Starting State
The levitated equilibrium (weight current in the vertical coils, static bending sag) plus a
rigid start offset at the bearings (``start_offset`` m, plus a random part of std
``start_offset_std``), at rest, at ``speed_rpm`` with the unbalance of the scenario.

## Episode End
``terminated`` when the radial displacement at a bearing reaches the 0.2 mm touchdown
clearance (``info["termination_reason"] == "touchdown"``); truncation at
``episode_length_s`` (default 1 s = 2500 steps at 2.5 kHz); the env truncates itself.

## Arguments
``gymnasium.make("vibrogym/AMBSpindle-v1", **kwargs)``: ``scenario`` (name in
:data:`SCENARIOS` or dict), ``internal_controller`` (bool, default True), ``control_rate_hz``
(default 2500), ``substeps`` (default: a 10 kHz sub-step rate), ``episode_length_s``,
``sensor_noise_std`` (m; ``sensor_noise_m``, its old name, is an alias), ``force_noise_n``
(white process force at each bearing axis, std per control period, default 0),
``gap_ref_m``, ``control_weight``, ``touchdown_penalty``, ``obs_window`` (1-64),
``obs_speed`` (bool, default False: append the tachometer reading, see Observation Space),
``observation`` (``"sensors"``, default, or ``"state"``: see Observation Space),
``expose_state`` (adds ``info["state"]``), ``plant`` (dict of
:class:`~vibrogym.plants.amb.AMBParams` fields), ``render_mode`` (``"rgb_array"``). Units,
defaults and ranges: the frozen :class:`AMBSpindleConfig`
(``env.unwrapped.config``).

Scenario keys (``reset(options=...)`` or ``scenario=``): ``name``, ``start_offset`` (4 bearing
displacements, m, each within 0.7 clearance), ``start_offset_std`` (m), ``speed_rpm``
(0-10 000), ``unbalance_kg_m`` (0-1e-4), ``unbalance_phase`` (rad), ``force_steps`` (list of
``{"time": s, "force": [4 N values]}``: the external bearing forces from that time on, each
component within 5 N), ``sensor_noise_m``.

``info`` keys: ``time`` (s), ``gap_true`` (m), ``current_command`` (A, about the weight
current, before saturation), ``coil_current`` (A, amplifier output incl. weight current),
``current_saturated``, ``external_force`` (N), ``speed_rpm``, ``touchdown`` (bool),
``termination_reason`` (``"touchdown"`` or ``""``), ``saturated``, and ``state`` (16) when
``expose_state=True``. ``env.unwrapped.tachometer_rpm()`` reads the rotor speed (the rig's
speed sensor) for controllers; the observation carries it only with ``obs_speed=True``.

## Vectorized environment
``gymnasium.make_vec("vibrogym/AMBSpindle-v1", num_envs=N)`` gives :class:`AMBSpindleVectorEnv`;
all copies are stepped by the one definition of the step (:mod:`vibrogym.plants.amb.dynamics`,
batched numpy) or, with the ``fast`` extra, by its compiled form, one numba kernel over all
copies (:mod:`vibrogym.envs.amb_kernel`); copy ``i`` seeded with ``seed + i`` reproduces the
single env seeded with ``seed + i`` (bit for bit with the kernel, to rounding without it).
``backend="torch"`` gives the differentiable :class:`~vibrogym.envs.amb_torch.AMBTorchVectorEnv`
(``docs/backends.md``).

Privileged interface (bounds only, :class:`~vibrogym.envs.adapters.OracleAccess`):
``oracle_params`` (the speed), ``oracle_state`` and ``oracle_disturbances`` (the true
unbalance, its angle and input map, the external force).

## Version History
* v1, later: ``obs_speed`` (the tachometer reading in the observation) added, off by
  default: the default observation, space and every seeded trajectory are unchanged.
* v1: observations divided by the declared 2^-17 m (~7.6 um) per gap,
  ``observation="sensors"|"state"``, ``tachometer_rpm()``; invalid input is refused. The
  dynamics and noise are those of v0 (the observation values change by the scale only).
* v0: initial release.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from vibrogym.envs import amb_kernel, fast
from vibrogym.envs.adapters import CoreEnv, CoreVectorEnv
from vibrogym.envs.batched import BatchedCore
from vibrogym.envs.config import EnvConfig, one_step, param
from vibrogym.envs.contracts import EvaluationHints
from vibrogym.envs.excitation import EventSchedule, ObservationWindow, grow_columns
from vibrogym.envs.functional import shift_window
from vibrogym.envs.observation import SPEED_SCALE_RPM, ObservationMap, ObservationPart
from vibrogym.envs.rendering import figure_to_rgb, new_figure
from vibrogym.envs.scenario import merge_scenario, timed_events
from vibrogym.errors import ParameterError, check_range
from vibrogym.plants.amb import AMBParams, AMBSimulator, DecentralizedPD, dynamics, linear_model
from vibrogym.plants.amb.layout import (
    CONSTANTS,
    N_AXES,
    NOISE,
    RIGID_COORDS,
    ROW,
    STATE,
    AMBLayout,
    Block,
)
from vibrogym.plants.amb.rotor import N_STATES, PLANE_POS

SCENARIOS: dict[str, dict] = {
    "levitate": {"start_offset_std": 20e-6},
    "offset": {"start_offset": [50e-6, 50e-6, 100e-6, 100e-6]},
    "unbalance": {"speed_rpm": 6000.0, "unbalance_kg_m": 2e-6, "start_offset_std": 5e-6},
    "force_step": {"force_steps": [{"time": 0.1, "force": [0.0, 0.0, -1.0, -1.0]}]},
}
SCENARIO_KEYS = {
    "name",
    "start_offset",
    "start_offset_std",
    "speed_rpm",
    "unbalance_kg_m",
    "unbalance_phase",
    "force_steps",
    "sensor_noise_m",
}
#: Declared scale of the gaps (m): the sensor observation is ``gap / 2^-17 m`` (7.63 um, a power
#: of two near the reward's 10 um, :mod:`vibrogym.envs.observation`; touchdown at 26).
GAP_SCALE_M = 2.0**-17
#: Declared bandwidth of the state scale (Hz): velocity scale = position scale x 2 pi x this.
STATE_SCALE_BANDWIDTH_HZ = 50.0
MAX_FORCE_N = 5.0
SUBSTEP_RATE_HZ = 10000.0


@dataclass(frozen=True)
class AMBSpindleConfig(EnvConfig):
    """Keyword arguments of ``vibrogym/AMBSpindle-v1`` (see :mod:`vibrogym.envs.amb`)."""

    ENV: ClassVar[str] = "AMBSpindle-v1"
    ALIASES: ClassVar[dict[str, str]] = {"sensor_noise_m": "sensor_noise_std"}

    plant: Any = param(
        None,
        "plant",
        "AMBParams fields overriding the defaults",
        choices=tuple(f.name for f in fields(AMBParams)),
        what="a dict of AMBParams fields",
    )
    control_rate_hz: float = param(
        2500.0, "number", "control (sampling) rate", "Hz", 500.0, 20000.0
    )
    substeps: int | None = param(
        None,
        "optional_integer",
        "integration sub-steps per control step (None: about 10 kHz)",
        "",
        1,
        64,
    )
    episode_length_s: float = param(
        1.0, "number", "episode length (rounded to whole steps)", "s", one_step, 3600.0
    )
    sensor_noise_std: float = param(
        0.2e-6, "number", "gap sensor noise standard deviation", "m", 0.0, 1e-4
    )
    force_noise_n: float = param(
        0.0, "number", "random process force standard deviation", "N", 0.0, 10.0
    )
    gap_ref_m: float = param(10e-6, "number", "gap of unit cost", "m", 1e-9, 1e-3)
    control_weight: float = param(
        1.0, "number", "factor on the reward's control cost", "", 0.0, 1e6
    )
    touchdown_penalty: float = param(100.0, "number", "reward penalty at touchdown", "", 0.0, 1e9)
    obs_window: int = param(1, "integer", "observations stacked per step", "", 1, 64)
    obs_speed: bool = param(
        False, "bool", "append the tachometer reading (rpm / 10000) to the observation"
    )
    expose_state: bool = param(False, "bool", "add the simulation state to info")
    internal_controller: bool = param(
        True, "bool", "the decentralised PD closes the loop (the agent adds to its commands)"
    )
    scenario: Any = param("levitate", "downstream", "default scenario (a name or a dict)")
    observation: str = param("sensors", "downstream", "observation mode")


def _column(block: Block, doc: str) -> property:
    """A read-only property: the packed column block ``block`` of all copies (a view)."""
    return property(lambda self: self.sim.packed[:, block.cols], doc=doc)


class AMBSpindleCore(BatchedCore):
    """Batched physics and task of the AMB spindle env (see the module docstring)."""

    render_fps = 25
    config_class = AMBSpindleConfig

    def __init__(self, num_envs: int, **config):
        c = self.config = AMBSpindleConfig.from_kwargs(**config)
        self.params = AMBParams(**(c.plant or {}))
        self.dt = 1.0 / c.control_rate_hz
        sub = (
            c.substeps
            if c.substeps is not None
            else max(1, int(round(SUBSTEP_RATE_HZ / c.control_rate_hz)))
        )
        self.episode_steps = int(round(c.episode_length_s / self.dt))
        self.episode_length = self.episode_steps * self.dt
        self.sensor_noise_std = c.sensor_noise_std
        self.force_noise = c.force_noise_n
        ref, rho = c.gap_ref_m, c.control_weight
        self.touchdown_penalty = c.touchdown_penalty
        self.obs_window = c.obs_window
        self.expose_state = c.expose_state
        self.internal_controller = c.internal_controller
        limit = self.params.current_limit
        self.Q = np.eye(4) / ref**2
        self.R = rho * np.eye(4) / limit**2
        self._qd, self._rd = np.diag(self.Q).copy(), np.diag(self.R).copy()
        self.reward_scale = self.dt
        self.action_scale = np.full(4, limit)

        n = int(num_envs)
        self.num_envs = n
        self.state_dim = N_STATES
        self.noise_dim = NOISE.width  # 4 sensor noises, 4 process forces
        self.single_action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.obs_speed = c.obs_speed
        parts = (ObservationPart("speed", [SPEED_SCALE_RPM], 0.0, 1.0),) if self.obs_speed else ()
        self.obs_map = ObservationMap(
            c.observation, np.full(4, GAP_SCALE_M), self._state_scale(), self.obs_window, parts
        )
        # obs_speed: each copy's tachometer reading / SPEED_SCALE_RPM, set at its reset
        self._speed_obs = np.zeros((n, 1), dtype=np.float32)
        self.single_observation_space = self.obs_map.space
        self.pd = DecentralizedPD(self.dt, num_copies=n) if self.internal_controller else None
        o = self.pd.order if self.pd is not None else 1
        self.layout = AMBLayout.for_env(o, sub)  # the packed row and kernel constants
        row = self.layout.row
        extra = row.width - row.simulator_width  # type: ignore[attr-defined]  # added by packed_layout
        self.sim = AMBSimulator(self.params, n, self.dt, sub, extra_columns=extra)
        self.i_eq = self.sim.i_eq
        self.default_scenario = self._resolve(
            c.scenario if isinstance(c.scenario, dict) else {"name": c.scenario}
        )
        self._t = 0
        self._t0 = np.zeros(n, dtype=np.int64)
        self.schedule = EventSchedule(n)
        self.event_force = np.zeros((n, 0, 4))
        self.window = ObservationWindow(n, self.obs_window, 4)
        self._env_constants = self.env_constants()
        # kernel constants and (propagators, float and int matrices), rebuilt at reset
        self._const: np.ndarray | None = None
        self._mats: tuple[tuple[np.ndarray, ...], np.ndarray, np.ndarray] | None = None
        self._use_kernel = self._kernel_ready = False
        self._reward1 = np.empty(1)
        # bearing offsets (4) -> the rigid coordinates: translation and tilt of both planes
        self._rigid = list(RIGID_COORDS)
        self._offset_map = np.linalg.inv(self.sim.Tb[:, self._rigid]).T
        self._eq_saturated = np.abs(self.i_eq) > self.params.current_limit
        if self.pd is not None:  # the PD's steady state per unit input, (I - A)^-1 B
            self._pd_gain = np.linalg.solve(np.eye(o) - self.pd._AT.T, self.pd._BT)

    # -- packed per-copy columns (views of sim.packed, shared with the compiled step) ----
    def _col(self, block: Block) -> np.ndarray:
        """The packed columns ``block`` (a :class:`~vibrogym.plants.amb.layout.RowLayout`
        block) of all copies (a view)."""
        return self.sim.packed[:, block.cols]

    @property
    def k(self) -> np.ndarray:
        """``(n,)`` steps since each copy's reset (a new array)."""
        return self._t - self._t0

    command = _column(
        ROW.command,
        "``(n, 4)`` current commands about the weight current of the step just taken (A).",
    )
    y_true = _column(ROW.y_true, "``(n, 4)`` noise-free gaps after the step just taken (m).")
    noise_std = _column(ROW.std, "``(n, 1)`` sensor noise std of each copy's scenario (m).")
    force = _column(ROW.force, "``(n, 4)`` external bearing forces held over the step (N).")

    def _pd_state(self) -> np.ndarray:
        """The PD states as a ``(n, 4, o)`` view of the packed rows."""
        return self._col(self.layout.row.pd).reshape(self.num_envs, N_AXES, -1)

    def _kernel_constants(self) -> np.ndarray:
        """Constants of :func:`vibrogym.envs.amb_kernel.amb_step`
        (:class:`~vibrogym.plants.amb.layout.ConstantsLayout`)."""
        sim = self.sim
        return self.layout.constants.pack(  # type: ignore[attr-defined]  # added by packed_layout
            num0=sim._num0,
            g0=sim._g0,
            limit=sim._limit,
            clear2=sim._clear2,
            dt=self.dt,
            touchdown_penalty=self.touchdown_penalty,
            reward_scale=self.reward_scale,
            force_noise=self.force_noise,
            substeps=sim.substeps,
            has_pd=float(self.pd is not None),
            has_unbalance=float(sim._has_unbalance),
            pd_order=self.layout.pd_order,
            i_eq=self.i_eq,
            action_scale=self.action_scale,
            qd=self._qd,
            rd=self._rd,
            mid=sim._mid,
        )

    def __getstate__(self):
        state = dict(self.__dict__)
        if self.pd is not None:  # python-control systems do not pickle: rebuilt on load
            state["pd"] = ("DecentralizedPD", self.dt, self.num_envs)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        if isinstance(self.pd, tuple):
            self.pd = DecentralizedPD(self.pd[1], num_copies=self.pd[2])
            self.pd.xc = self._pd_state()

    # -- scenarios -----------------------------------------------------------------------
    def _resolve(self, options: dict | None) -> dict:
        s = merge_scenario(
            {
                "start_offset": [0.0] * 4,
                "start_offset_std": 0.0,
                "speed_rpm": 0.0,
                "unbalance_kg_m": 0.0,
                "unbalance_phase": 0.0,
                "force_steps": [],
                "sensor_noise_m": self.sensor_noise_std,
            },
            SCENARIOS,
            options,
            SCENARIO_KEYS,
        )
        lim = 0.7 * self.params.touchdown_clearance
        off = np.asarray(s["start_offset"], dtype=float)
        if off.shape != (4,):
            raise ParameterError(f"scenario.start_offset must have 4 entries (m), got {off!r}")
        for j, v in enumerate(off):
            check_range(f"scenario.start_offset[{j}]", v, -lim, lim, "m")
        steps = []
        for where, ev in timed_events(
            "force_steps", s["force_steps"], {"time", "force"}, "{'time': s, 'force': [4 N]}"
        ):
            t = check_range(f"{where}.time", ev.get("time"), 0.0, self.episode_length, "s")
            f = np.asarray(ev.get("force"), dtype=float)
            if f.shape != (4,):
                raise ParameterError(f"{where}.force must have 4 entries (N), got {f!r}")
            for i, v in enumerate(f):
                check_range(f"{where}.force[{i}]", v, -MAX_FORCE_N, MAX_FORCE_N, "N")
            steps.append((t, f))
        return {
            "start_offset": off,
            "start_offset_std": check_range(
                "scenario.start_offset_std", s["start_offset_std"], 0.0, lim / 3, "m"
            ),
            "speed_rpm": check_range("scenario.speed_rpm", s["speed_rpm"], 0.0, 10000.0, "rpm"),
            "unbalance_kg_m": check_range(
                "scenario.unbalance_kg_m", s["unbalance_kg_m"], 0.0, 1e-4, "kg m"
            ),
            "unbalance_phase": check_range(
                "scenario.unbalance_phase", s["unbalance_phase"], -10.0, 10.0, "rad"
            ),
            "force_steps": sorted(steps, key=lambda e: e[0]),
            "sensor_noise_m": check_range(
                "scenario.sensor_noise_m", s["sensor_noise_m"], 0.0, 1e-4, "m"
            ),
        }

    def reset_copies(self, idx, rngs, options):
        """Restart copies ``idx`` (see the module docstring). Lean on purpose: a policy that
        touches down resets every few tens of steps, so everything that depends on the
        copies' rows only is computed for those rows, and the kernel constants only when the
        unbalance switches on or off."""
        sc = self.default_scenario if options is None else self._resolve(options)
        idx = np.asarray(idx, dtype=np.intp)
        sim = self.sim
        offsets = sc["start_offset"][None]
        if sc["start_offset_std"] > 0:  # per copy: its own generator (reset only)
            lim = 0.7 * self.params.touchdown_clearance
            draws = np.array([rng.standard_normal(4) for rng in rngs])
            offsets = np.minimum(np.maximum(offsets + sc["start_offset_std"] * draws, -lim), lim)
        states = np.repeat(sim.s_eq[None], idx.size, axis=0)
        states[:, self._rigid] += offsets @ self._offset_map  # rigid motion, at rest
        sim.reset(idx, states, sc["speed_rpm"], sc["unbalance_kg_m"], sc["unbalance_phase"])
        self._speed_obs[idx, 0] = sim.speed_rpm[idx] / SPEED_SCALE_RPM
        gaps = states[:, STATE.position.cols] @ sim._TsT
        if self.pd is not None:  # as if levitated at the start offset (no derivative kick)
            self.pd.xc = self._pd_state()  # the PD works on the packed rows in place
            self.pd.xc[idx] = gaps[..., None] * self._pd_gain  # DecentralizedPD.reset(idx, gaps)
        self._t0[idx] = self._t
        row = self.sim.packed
        row[idx, ROW.std.cols] = sc["sensor_noise_m"]
        steps = [(int(round(t / self.dt)), f) for t, f in sc["force_steps"]]
        row[idx, ROW.force.cols] = 0.0
        for step, f in steps:
            if step == 0:
                row[idx, ROW.force.cols] = f
        later = [(step, f) for step, f in steps if step > 0]
        if later or self.event_force.shape[1]:
            self.schedule.set("force_step", idx, [step for step, _ in later])
            self.event_force = grow_columns(self.event_force, len(later), 0.0)
            self.event_force[idx] = 0.0
            for j, (_, f) in enumerate(later):
                self.event_force[idx, j] = f
        row[idx, ROW.command.cols] = 0.0
        row[idx, ROW.saturated.cols] = self._eq_saturated
        row[idx, ROW.y_true.cols] = gaps
        row[idx, ROW.y_meas.cols] = gaps  # noise enters from the first step on
        self.window.buf[idx] = gaps[:, None, :]
        self.schedule.recount(self.k)
        if self._const is None or self._const[CONSTANTS.has_unbalance.start] != float(
            sim._has_unbalance
        ):
            self._const = self._kernel_constants()
        if sim._shared is not None and (self._mats is None or self._mats[0] is not sim._shared):
            Mz, Gu, g = sim._shared
            self._mats = (
                sim._shared,
                *amb_kernel.amb_matrices(
                    sim._P, Mz, Gu, g, sim._TbT, sim._TsT, self._env_constants.pd
                ),
            )
        self._use_kernel = fast.HAVE_NUMBA and sim._tau != 0
        self._kernel_ready = (
            self._use_kernel
            and self.obs_window == 1
            and self.num_envs == 1
            and sim._shared is not None
            and self._mats is not None
            and self._mats[0] is sim._shared
        )

    def noise_widths(self, idx):
        """Normals per step of copies ``idx``: all 8 (4 sensor, 4 process-force) if the copy's
        scenario has sensor noise or the env a process force, none if neither (the
        trajectory then does not depend on them; the seeded streams of noisy copies are
        unchanged)."""
        idx = np.atleast_1d(idx)
        noisy = (self.noise_std[idx, 0] > 0) | (self.force_noise > 0)
        return np.where(noisy, self.noise_dim, 0).astype(np.intp)

    # -- dynamics ------------------------------------------------------------------------
    def events(self) -> bool:
        """The schedule's part of a step, before the dynamics: on event steps the force steps
        due now set :attr:`force`. Returns whether this is an event step (pass it to
        :meth:`tick` after the dynamics)."""
        sched = self.schedule
        if sched.quiet:
            sched.quiet -= 1
            return False
        hit = sched.due("force_step", self.k)
        for i, j in zip(*np.nonzero(hit)):  # only on event steps
            self.force[i] = self.event_force[i, j]
        return True

    def tick(self, event: bool) -> None:
        """Count the step taken (after :meth:`events` and the dynamics)."""
        self._t += 1
        if event:
            self.schedule.recount(self.k)

    def step(self, action, noise):
        event = self.events()
        shift_window(self.window.buf)
        if (
            self._use_kernel
            and self.sim._shared is not None
            and self._mats is not None
            and self._mats[0] is self.sim._shared
        ):
            reward = np.empty(self.num_envs)
            amb_kernel.amb_step(
                action,
                noise,
                self.sim.packed,
                self._const,
                self._mats[1],
                self._mats[2],
                self.window.last,
                reward,
            )
        else:
            reward = self._step_numpy(action, noise)
        self.tick(event)
        return reward, self.sim.touchdown

    def step_one(self, action, noise):
        """Single-copy step through the compiled kernel (None: use :meth:`step`)."""
        sched = self.schedule
        if not (self._kernel_ready and sched.quiet):
            return None
        mats = self._mats
        if mats is None:  # (_kernel_ready is only set with the matrices built)
            raise RuntimeError("AMB kernel matrices missing: reset_copies() builds them")
        sched.quiet -= 1
        reward = amb_kernel.amb_step_one(
            action.reshape(1, 4),
            noise,
            self.sim.packed,
            self._const,
            mats[1],
            mats[2],
            self.window.last,
            self._reward1,
        )
        self._t += 1
        return reward, bool(self.sim.packed[0, ROW.touchdown.start])

    def env_constants(self) -> dynamics.EnvConstants:
        """The env's constants of :func:`vibrogym.plants.amb.dynamics.env_step` (numpy)."""
        pd = None if self.pd is None else (self.pd._AT, self.pd._BT, self.pd._C, self.pd._D)
        return dynamics.EnvConstants(
            self.action_scale,
            self.i_eq,
            pd,
            self.sim._TsT,
            self._qd,
            self._rd,
            self.reward_scale,
            self.touchdown_penalty,
            self.force_noise,
        )

    def _step_numpy(self, action, noise):
        """The step of :meth:`step` by the definition :func:`~vibrogym.plants.amb.dynamics.env_step`
        (batched numpy; any number of copies and speeds)."""
        sim, n = self.sim, self.num_envs
        pd = self._col(self.layout.row.pd)
        X = None if self.pd is None else np.ascontiguousarray(pd).reshape(N_AXES * n, -1)
        y_meas = self._col(ROW.y_meas)
        out = dynamics.env_step(
            sim.state,
            sim._r_prev,
            X,
            y_meas,
            self.force,
            sim.theta,
            sim.omega,
            sim.unb_amp if sim._has_unbalance else None,
            sim.touchdown,
            self._col(ROW.std),
            action,
            noise,
            self._env_constants,
            sim.propagators(),
            sim.magnet,
            sim._mid,
            sim._limit,
            sim._clear2,
            sim._TbT,
            sim._tau == 0,
        )
        sim.commit(out["s"], out["r_prev"], out["touchdown"])
        if X is not None:
            pd[:] = out["pd_state"].reshape(n, -1)
        self.command[:] = out["command"]
        self._col(ROW.saturated)[:] = out["saturated"]
        self.y_true[:] = out["y_true"]
        y_meas[:] = out["y_meas"]
        self.window.last[:] = y_meas
        return out["reward"]

    def observe(self):
        """The observation of :attr:`obs_map` (:mod:`vibrogym.envs.observation`; a new array):
        the gap window (or the state), then the tachometer entry with ``obs_speed``."""
        return self.obs_map(
            self.window.obs, self.sim.state, (self._speed_obs,) if self.obs_speed else ()
        )

    def _state_scale(self) -> np.ndarray:
        """Declared state scale (module docstring): positions that move the rotor by
        :data:`GAP_SCALE_M` at the farther bearing, velocities that do so at
        :data:`STATE_SCALE_BANDWIDTH_HZ`, coil currents by the current limit."""
        zb = np.max(np.abs(self.params.bearing_z))
        phi = np.max(np.abs(self.params.mode_shape(np.asarray(self.params.bearing_z))))
        pos = GAP_SCALE_M / np.array([1.0, zb, phi, 1.0, zb, phi])
        vel = pos * (2 * np.pi * STATE_SCALE_BANDWIDTH_HZ)
        return np.concatenate([pos, vel, np.full(4, self.params.current_limit)])

    def info(self):
        sim = self.sim
        td = sim.touchdown
        out = {
            "time": self.k * self.dt,
            "gap_true": self.y_true.copy(),
            "current_command": self.command.copy(),
            "coil_current": sim.currents(),
            "current_saturated": self._col(ROW.saturated) != 0.0,
            "external_force": self.force.copy(),
            "speed_rpm": sim.speed_rpm.copy(),
            "touchdown": td,
            "termination_reason": np.where(td, "touchdown", ""),
        }
        if self.expose_state:
            out["state"] = sim.state.copy()
        return out

    def info_copy(self, i):
        row = self.sim.packed[i].copy()  # one copy; the array entries are views of it
        td = row[ROW.touchdown.start] != 0.0  # numpy scalars: the types of info()[key][i]
        state = row[ROW.state.cols]
        out = {
            "time": np.float64((self._t - int(self._t0[i])) * self.dt),
            "gap_true": row[ROW.y_true.cols],
            "current_command": row[ROW.command.cols],
            "coil_current": state[STATE.current.cols],
            "current_saturated": row[ROW.saturated.cols] != 0.0,
            "external_force": row[ROW.force.cols],
            "speed_rpm": self.sim.speed_rpm[i],
            "touchdown": td,
            "termination_reason": np.str_("touchdown" if td else ""),
        }
        if self.expose_state:
            out["state"] = state
        return out

    def render_copy(self, i):
        p = self.params
        fig = new_figure(480, 360)
        z = np.linspace(-p.rotor_length / 2, p.rotor_length / 2, 41)
        q = self.sim.state[i, STATE.position.cols]
        phi = p.mode_shape(z)
        for row, (plane, cols) in enumerate(
            (("horizontal x", PLANE_POS["x"]), ("vertical y", PLANE_POS["y"]))
        ):
            ax = fig.add_subplot(2, 1, row + 1)
            disp = q[cols[0]] + z * q[cols[1]] + phi * q[cols[2]]
            ax.plot(z * 1e3, disp * 1e6, "k", lw=3)
            for zb in p.bearing_z:
                ax.plot(
                    [zb * 1e3] * 2,
                    [-p.touchdown_clearance * 1e6, p.touchdown_clearance * 1e6],
                    color="tab:red",
                    lw=1,
                )
            ax.axhline(0.0, color="0.7", lw=1)
            ax.set_ylim(-1.1 * p.touchdown_clearance * 1e6, 1.1 * p.touchdown_clearance * 1e6)
            ax.set_ylabel(f"{plane} (um)")
            if row == 0:
                ax.set_title(
                    f"t = {self.k[i] * self.dt:.3f} s, {self.sim.speed_rpm[i]:.0f} rpm"
                    + ("  TOUCHDOWN" if self.sim.touchdown[i] else "")
                )
        ax.set_xlabel("axial position (mm)")
        return figure_to_rgb(fig)

    # -- design interface ----------------------------------------------------------------
    def design_model(self, speed_rpm: float = 0.0):
        """Linearised plant (:func:`vibrogym.plants.amb.linear_model`) at ``speed_rpm``:
        inputs the 4 current commands (A) about the weight current, disturbances the 4
        bearing forces (N), outputs the 4 gaps (m) about their equilibrium readings. It is the
        plant alone: with ``internal_controller=True`` the env closes the loop with
        :attr:`pd` (``DecentralizedPD(dt)``) and the action adds to its output."""
        return linear_model(speed_rpm, self.params)

    def cost_weights(self):
        return self.Q.copy(), self.R.copy()

    # -- privileged interface (bounds only: see vibrogym.envs.adapters.OracleAccess) -----
    def oracle_params(self, i: int = 0) -> dict:
        """PRIVILEGED. Copy ``i``'s true operating point: ``speed_rpm``."""
        return {"speed_rpm": float(self.sim.speed_rpm[i])}

    def oracle_state(self, i: int = 0) -> np.ndarray:
        """PRIVILEGED. Copy ``i``'s simulation state (16, :data:`~vibrogym.plants.amb.rotor.STATE_NAMES`)."""
        return np.array(self.sim.state[i], dtype=float)

    def oracle_disturbances(self, i: int = 0) -> dict:
        """PRIVILEGED. Copy ``i``'s exogenous forces now (what no rig controller knows):

        * ``unbalance_kg_m``, ``unbalance_angle`` (rad): the unbalance and the angle
          ``theta`` of its force ``U Omega^2 [cos theta, sin theta]`` (N, x and y) at the
          start of the coming step; ``speed_rad_s``: ``Omega``;
        * ``unbalance_input``: ``(16, 2)``, how that force (x, y) enters the state derivative
          of :meth:`design_model` (``E_u``, at the unbalance's axial position);
        * ``external_force``: ``(4,)`` the external bearing forces (N) held over the last
          step (a force step shows one step late).
        """
        sim = self.sim
        return {
            "unbalance_kg_m": float(sim.unbalance[i]),
            "unbalance_angle": float(sim.theta[i]),
            "speed_rad_s": float(sim.omega[i]),
            "unbalance_input": self._force_input() @ sim._Tu.T,
            "external_force": self.force[i].copy(),
        }

    def _force_input(self) -> np.ndarray:
        """``(16, 6)``: generalised forces -> state derivative of :meth:`design_model` (the
        standstill ``state_matrices``' input map), computed once (a bound reads it every step)."""
        if getattr(self, "_Bq", None) is None:
            from vibrogym.plants.amb.rotor import state_matrices

            self._Bq = state_matrices(self.params, 0.0)[2]
        return self._Bq

    def design_parameters(self) -> dict:
        """``params`` (:class:`~vibrogym.plants.amb.AMBParams`), ``internal_controller``
        (bool), ``pd`` (the rig's :class:`~vibrogym.plants.amb.DecentralizedPD`, or None
        without the internal controller) and ``i_eq`` ((4,) A, the bias/equilibrium currents)."""
        return {
            "params": self.params,
            "internal_controller": self.internal_controller,
            "pd": self.pd,
            "i_eq": self.i_eq,
        }

    def design_noise(self) -> dict:
        """``disturbance_std`` (N per bearing axis: the process force, at least 0.01 N) and
        ``sensor_std`` (m: the sensor noise, at least 0.01 um)."""
        return {
            "disturbance_std": np.full(4, max(self.force_noise, 0.01)),
            "sensor_std": np.full(4, max(self.sensor_noise_std, 1e-8)),
        }

    def evaluation_hints(self, i: int = 0) -> EvaluationHints:
        """See :meth:`BatchedCore.evaluation_hints`; mode: the rotor's first bending mode."""
        table = self.schedule.table("force_step")[i]
        ev = table[table >= 0]
        return EvaluationHints(
            output_keys=("gap_true",),
            command_key="current_command",
            command_limit=self.action_scale,
            output_names=("x_left", "x_right", "y_left", "y_right"),
            output_units=("m", "m", "m", "m"),
            command_names=("i_x_left", "i_x_right", "i_y_left", "i_y_right"),
            excitation_end_s=float(ev.max() * self.dt) if ev.size else 0.0,
            mode_freqs_hz=np.array([self.params.bending_frequency_hz]),
            # settled within 1 um (0.5 % of the clearance, 5 x the sensor noise): the
            # noise-driven gap motion, 0.5 um peak, is not a transient to settle
            settling_floor=1e-6,
        )


class _Tachometer:
    """The rig's speed sensor, on the single and the vector env."""

    core: AMBSpindleCore

    def tachometer_rpm(self, i: int = 0) -> float:
        """Rotor speed (rpm) of copy ``i``'s running episode, as the rig's speed sensor
        reads it.

        A rig knows its spindle speed (the drive sets it, a once-per-revolution sensor
        measures it); the gap observation does not contain it. Public input of speed-
        scheduled and synchronous (unbalance) controllers (:mod:`vibrogym.baselines.unbalance`);
        0 before the first reset."""
        return float(self.core.sim.speed_rpm[i])


class AMBSpindleEnv(_Tachometer, CoreEnv):
    __doc__ = __doc__
    core_class = AMBSpindleCore
    core: AMBSpindleCore


class AMBSpindleVectorEnv(_Tachometer, CoreVectorEnv):
    """Native vector version of :class:`AMBSpindleEnv` (see the module docstring)."""

    core_class = AMBSpindleCore
    core: AMBSpindleCore
