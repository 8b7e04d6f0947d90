"""``vibrogym/InvertedL-v1``: the inverted-L smart structure with a varying payload.

## Description
A steel inverted-L frame (vertical limb clamped at the base, horizontal limb joined at its
top, a payload at the free end) with two PZT actuators and two PZT sensors (Kumar, Singh,
Chandrawat; plant in :mod:`vibrogym.plants.inverted_l`). The task is to suppress the
vibration excited at the tip while the payload may change abruptly mid-episode (the
paper's "quickly varying parameters"). The simulation uses ``sim_modes`` (default 6) modes
of the finite-element model; the published design model has ``design_modes`` (default 2),
so controllers face spill-over.

## Action Space
``Box(-1, 1, (2,), float32)``: the two actuator voltages normalised to +-220 V (the
amplifier). Values outside [-1, 1] saturate like the amplifier and are flagged in
``info["saturated"]``; NaN/inf or a wrong shape raise :class:`~vibrogym.errors.ActionError`.

## Observation Space
``observation="sensors"`` (default): ``Box(-inf, inf, (2 * obs_window,), float32)``, the
measured sensor voltages of the last ``obs_window`` samples, oldest first, each divided by
the declared scale of 8 V (:data:`SENSOR_SCALE_V`; a power of two, so ``obs *
env.unwrapped.observation_scale`` is the measured float32 voltage exactly).

| index | observation | unit | scale (1 =) |
|---|---|---|---|
| 2k | sensor 1 voltage (vertical limb), sample t - (obs_window-1-k) | V | 8 V |
| 2k+1 | sensor 2 voltage (horizontal limb), same sample | V | 8 V |
| 2 obs_window + 2k | with ``obs_actions=True``: applied (clipped) action 1 of step t - (obs_window-1-k), in [-1, 1] | normalised voltage | 220 V |
| 2 obs_window + 2k+1 | with ``obs_actions=True``: applied action 2 of the same step | normalised voltage | 220 V |

``obs_actions=True`` appends the controller's own past commands (bounds [-1, 1], the other
entries unbounded): after the step that applied action ``a_t`` (clipped to [-1, 1], rounded
to float32) the newest action pair is ``a_t``, the newest sensor pair what that step
produced; entries older than the episode are zeros (after ``reset`` all are). With them a
linear policy can act as an observer-based controller (ARX: past outputs *and* inputs), as
the classical rows do (docs/inverted_l.md). Its ``observation_scale`` entries are
``action_scale`` (V per unit action).

``observation="state"`` (**oracle setting, an upper bound**: no real controller measures
it; ``obs_window`` must be 1): ``Box(-inf, inf, (2 * sim_modes + 2 * antialias_order,),
float32)``, the simulation state: the modal state ``[eta_1, deta_1/dt, eta_2, ...]``
(mass-normalised modal coordinates, sqrt(kg) m and its rate) of the *current* payload's
modes, then the anti-aliasing filter states of sensor 1 and sensor 2, each divided by its open-loop
stationary standard deviation under the design's 0.01 N white tip force at the nominal
configuration, rounded to a power of two (``env.unwrapped.observation_scale``).

Each sample is ``V_s = H_aa * (Gamma (theta_2 - theta_1)) + v``: the sensor voltage through
the acquisition's anti-aliasing filter ``H_aa`` (analog Butterworth, ``antialias_order``
default 2, ``antialias_cutoff_hz`` default 80 Hz, :data:`~vibrogym.plants.inverted_l.DEFAULT_ANTIALIAS`;
``antialias_order=0``: none), with white Gaussian noise ``v`` of standard deviation
``sensor_noise_std`` (default 0.02 V); the simulation model adds the static contribution of
the truncated modes as a feedthrough (see :func:`vibrogym.plants.inverted_l.linear_model`).

## Rewards
``r_k = -reward_scale * (y_k' Q y_k + u_k' R u_k)`` with ``y_k`` the noise-free sensor
voltages after the step (V), ``u_k`` the applied actuator voltages (V),
``Q = I / sensor_ref_v^2``, ``R = control_weight * I / 220^2`` and ``reward_scale = dt``
(so the return is the time integral of the normalised cost). Defaults ``sensor_ref_v = 5``,
``control_weight = 1``: after the default impulse the open loop returns
about -4.2 over 10 s, the LQG baseline about -1.14. ``env.cost_weights()`` returns ``(Q, R)``;
the baselines design with ``env.design_weights()`` = ``(Q, DESIGN_CONTROL_WEIGHT R)``
(factor 32, chosen so that the nominal LQG stays below 0.7 x 220 V on the default impulse:
an LQG with the reward's own ``R`` saturates the amplifier there).

## Starting State
At rest (or at the static deflection of an ``initial_deflection`` excitation). The default
scenario applies a tip impulse of 1e-3 N s at t = 0.05 s to a 2 g payload on 100/100 mm limbs.

## Episode End
Truncation at ``episode_length_s`` (default 10 s = 2000 steps at 200 Hz); the env truncates
itself. There is no physical failure, so ``terminated`` is always false.

## Arguments
``gymnasium.make("vibrogym/InvertedL-v1", **kwargs)`` with keyword arguments
``vertical_length`` (m, 0.074-0.100), ``horizontal_length`` (m, 0.084-0.100), ``tip_mass``
(kg, 0.002-0.020) (the nominal configuration: the design model and the default scenario),
``scenario`` (name or dict, the default for every reset), ``sim_modes`` (2-12),
``design_modes`` (1-sim_modes), ``control_rate_hz`` (default 200), ``episode_length_s``,
``sensor_noise_std`` (V; ``sensor_noise_v``, its old name, is an alias), ``sensor_ref_v``,
``control_weight``, ``obs_window`` (1-64), ``obs_actions`` (bool, default False: append the
last ``obs_window`` applied actions, see Observation Space; needs ``observation="sensors"``),
``observation`` (``"sensors"``, default, or ``"state"``: see Observation Space),
``expose_state`` (adds ``info["state"]``: the modal state, then the anti-aliasing filter
states of sensor 1 and sensor 2), ``antialias_order`` (0-8, default 2),
``antialias_cutoff_hz`` (Hz, default 80), ``dtype`` (``"float64"``, default, or
``"float32"``: the precision of the simulation, see :mod:`vibrogym.envs.stacked` and
``docs/backends.md``), ``render_mode`` (``"rgb_array"``). Units, defaults and ranges: the
frozen :class:`InvertedLConfig` (``env.unwrapped.core.config``).

Scenario keys (``reset(options=...)`` or ``scenario=``): ``name`` (one of
:data:`SCENARIOS`), ``vertical_length``, ``horizontal_length``, ``tip_mass`` (kg, at t = 0),
``payload_changes`` (list of ``{"time": s, "tip_mass": kg}``), ``excitation`` (see
:mod:`vibrogym.envs.scenario`; impulse up to 0.05 N s, tip deflection up to 5 mm, random
force std up to 1 N), ``sensor_noise_v``.

A payload change keeps the physical displacements and velocities continuous: the modal
state is mapped to nodal displacements and velocities with the old mode shapes and
projected onto the new mass-normalised modes, ``eta_new = Phi_new' M_new Phi_old eta_old``
(the mass-weighted least-squares fit within the retained modes).

``info`` keys: ``time`` (s), ``tip_mass`` (kg, the true payload), ``vertical_length``,
``horizontal_length`` (m), ``excitation_force`` (N, applied over the step just taken),
``voltage`` (V, applied), ``sensor_true`` (V, noise-free), ``saturated``, and ``state``
(modal state) when ``expose_state=True``.

## Vectorized environment
``gymnasium.make_vec("vibrogym/InvertedL-v1", num_envs=N)`` gives
:class:`InvertedLVectorEnv`: all copies stepped by array operations (copies sharing a
configuration share one stacked matrix product, :mod:`vibrogym.envs.stacked`); copy ``i``
seeded with ``seed + i`` reproduces the single env seeded with ``seed + i`` (to rounding:
with the ``fast`` extra the single env runs a compiled kernel, :mod:`vibrogym.envs.fast`).

Privileged interface (bounds only, :class:`~vibrogym.envs.adapters.OracleAccess`):
``oracle_params``, ``oracle_model``, ``oracle_state``, ``oracle_noise``, ``oracle_state_map``.

## Version History
* v1, later: ``obs_actions`` (the past applied actions in the observation) added, off by
  default: the default observation, space and every seeded trajectory are unchanged.
* v1: the acquisition's anti-aliasing filter in the measurement chain (2nd-order
  Butterworth, 80 Hz; ``antialias_order=0`` gives the v0 chain): every seeded trajectory
  changes. Observations divided by the declared 8 V, ``observation="sensors"|"state"``;
  ``design_weights()`` (the baselines' heavier control weight); invalid input is refused
  (strings, bools, non-integers, stepping after the end, impulses without amplitude).
* v0: initial release.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from vibrogym.envs.adapters import CoreEnv, CoreVectorEnv
from vibrogym.envs.config import EnvConfig, one_step, param
from vibrogym.envs.excitation import grow_columns
from vibrogym.envs.observation import stationary_std
from vibrogym.envs.rendering import draw_inverted_l
from vibrogym.envs.scenario import merge_scenario, parse_excitation, timed_events
from vibrogym.envs.functional import stacked_matrix
from vibrogym.envs.stacked import StackedLinearCore
from vibrogym.errors import check_keys, check_range
from vibrogym.plants import inverted_l as plant

VOLTAGE_LIMIT_V = 220.0

#: Named scenarios; the payload-change ones are the paper's experiment (digest section 2):
#: designed for 2 g, the payload becomes 10 g (or 20 g), excited, and excited again after
#: the 512-sample identification window.
SCENARIOS = {
    "impulse": {"excitation": {"kind": "impulse", "time": 0.05, "amplitude": 0.001}},
    "initial_deflection": {"excitation": {"kind": "initial_deflection", "amplitude": 0.001}},
    "random": {"excitation": {"kind": "random", "std": 0.005, "cutoff_hz": 80.0}},
    "payload_change_10g": {
        "tip_mass": 0.002,
        "payload_changes": [{"time": 0.5, "tip_mass": 0.010}],
        "excitation": [{"kind": "impulse", "time": 1.0, "amplitude": 0.001},
                       {"kind": "impulse", "time": 3.6, "amplitude": 0.001}],
    },
    "payload_change_20g": {
        "tip_mass": 0.002,
        "payload_changes": [{"time": 0.5, "tip_mass": 0.020}],
        "excitation": [{"kind": "impulse", "time": 1.0, "amplitude": 0.001},
                       {"kind": "impulse", "time": 3.6, "amplitude": 0.001}],
    },
}
SCENARIO_KEYS = {"name", "vertical_length", "horizontal_length", "tip_mass", "payload_changes",
                 "excitation", "sensor_noise_v"}
MAX_AMPLITUDE = {"impulse": 0.05, "initial_deflection": 0.005, "random": 1.0}
#: Declared scale of each sensor voltage (V): the sensor observation is ``V_s / 8 V`` (a power
#: of two, :mod:`vibrogym.envs.observation`).
SENSOR_SCALE_V = 8.0
RENDER_AMPLIFICATION = 50.0

#: Factor on the reward's control weight ``R`` in :meth:`InvertedLCore.design_weights`.
#: With the reward's own ``R`` the nominal LQG (and ALQG, LVQ switching, pole placement)
#: drives the amplifier into its +-220 V limit after the default 1e-3 N s impulse: the
#: board's "LQG" was then a bang-bang controller, not the linear LQG of the theory. Rule:
#: the smallest power of two for which the nominal LQG's peak voltage on the default
#: impulse is <= 0.7 * 220 V = 154 V (no saturation, 30 % margin for larger disturbances
#: and noise). Measured (seeds 0-4, 2nd-order 80 Hz anti-aliasing filter, the env's
#: ``design_noise``): factor 1: 220 V (saturated), cost 0.145 of the open loop; 16: 188 V,
#: 0.211; 32: 132 V, 0.270; 64: 88 V, 0.351. Asserted in ``tests/test_design_weights.py``.
DESIGN_CONTROL_WEIGHT = 32.0


@dataclass(frozen=True)
class InvertedLConfig(EnvConfig):
    """Keyword arguments of ``vibrogym/InvertedL-v1`` (see :mod:`vibrogym.envs.inverted_l`)."""

    ENV: ClassVar[str] = "InvertedL-v1"
    ALIASES: ClassVar[dict[str, str]] = {"sensor_noise_v": "sensor_noise_std"}

    vertical_length: float = param(0.100, "number", "nominal vertical limb length", "m",
                                   *plant.VERTICAL_RANGE_M)
    horizontal_length: float = param(0.100, "number", "nominal horizontal limb length", "m",
                                     *plant.HORIZONTAL_RANGE_M)
    tip_mass: float = param(0.002, "number", "nominal tip payload", "kg", *plant.TIP_MASS_RANGE_KG)
    sim_modes: int = param(6, "integer", "modes of the simulated plant", "", 2, 12)
    design_modes: int = param(2, "integer", "modes of the published design model", "", 1,
                              lambda c: c.sim_modes)
    control_rate_hz: float = param(200.0, "number", "control (sampling) rate", "Hz",
                                   20.0, 20000.0)
    episode_length_s: float = param(10.0, "number", "episode length (rounded to whole steps)",
                                    "s", one_step, 3600.0)
    sensor_noise_std: float = param(0.02, "number", "sensor noise standard deviation", "V",
                                    0.0, 100.0)
    sensor_ref_v: float = param(5.0, "number", "sensor voltage of unit cost", "V", 1e-9, 1e6)
    control_weight: float = param(1.0, "number", "factor on the reward's control cost", "",
                                  0.0, 1e6)
    obs_window: int = param(1, "integer", "observations stacked per step", "", 1, 64)
    obs_actions: bool = param(False, "bool", "append the last obs_window applied actions "
                              "to the observation")
    expose_state: bool = param(False, "bool", "add the simulation state to info")
    antialias_order: int = param(plant.DEFAULT_ANTIALIAS.order, "integer",
                                 "order of the sensors' anti-aliasing filter (0: none)", "", 0, 8)
    antialias_cutoff_hz: float = param(plant.DEFAULT_ANTIALIAS.cutoff_hz, "number",
                                       "anti-aliasing filter cut-off", "Hz", 1.0, 1e5)
    scenario: Any = param("impulse", "downstream", "default scenario (a name or a dict)")
    observation: str = param("sensors", "downstream", "observation mode")
    dtype: str = param("float64", "downstream", "precision of the simulation")


#: Discretized models shared by all cores of the process, keyed by (modes, dt, configuration):
#: building one (finite elements, modal analysis, matrix exponential) takes milliseconds, which
#: dominated ``gym.make`` and a ``SyncVectorEnv`` of many copies. The arrays are read-only.
_SHARED_MODELS: dict[tuple, tuple] = {}
_SHARED_MODELS_MAX = 4096


class _ModelBank:
    """Discretized simulation models keyed by configuration (vertical, horizontal, tip mass).

    ``models[i]`` is ``(Ad', Bd', Ed', C', modal data, D', F', M)`` (transposed for row-state
    products; ``M`` the stacked matrix of :func:`~vibrogym.envs.functional.stacked_matrix`);
    ``stacked[i]`` is that ``M`` alone (the list the core's hot path indexes).
    """

    def __init__(self, n_modes: int, dt: float, antialias: plant.AntiAliasFilter | None):
        self.n_modes, self.dt, self.antialias = n_modes, dt, antialias
        self.keys: dict[tuple, int] = {}
        self.models: list = []
        self.stacked: list = []

    def index(self, vertical: float, horizontal: float, tip_mass: float) -> int:
        key = (round(vertical, 9), round(horizontal, 9), round(tip_mass, 12))
        if key not in self.keys:
            shared = (self.n_modes, self.dt, self.antialias, key)
            if shared not in _SHARED_MODELS:
                params = plant.InvertedLParams(vertical_length=vertical, horizontal_length=horizontal,
                                               tip_mass=tip_mass)
                d = plant.linear_model(params, self.n_modes, static_correction=True,
                                       antialias=self.antialias).discretize(self.dt)
                mats = [m.T.copy() for m in (d.Ad, d.Bd, d.Ed, d.C, d.D, d.F)]
                for m in mats:
                    m.flags.writeable = False
                M = stacked_matrix(*mats, np.full(2, VOLTAGE_LIMIT_V))
                if len(_SHARED_MODELS) >= _SHARED_MODELS_MAX:
                    _SHARED_MODELS.pop(next(iter(_SHARED_MODELS)))
                _SHARED_MODELS[shared] = (*mats[:4], plant.modal_analysis(params, self.n_modes),
                                          *mats[4:], M)
            self.keys[key] = len(self.models)
            self.models.append(_SHARED_MODELS[shared])
            self.stacked.append(_SHARED_MODELS[shared][7])
        return self.keys[key]


class InvertedLCore(StackedLinearCore):
    """Batched physics and task of the inverted-L env (see the module docstring).

    The hot path is :meth:`StackedLinearCore.step` (one stacked product per step); this class
    adds the configuration, the scenarios and the payload changes (scheduled events).
    """

    render_fps = 50
    config_class = InvertedLConfig

    def __init__(self, num_envs: int, **config):
        c = self.config = InvertedLConfig.from_kwargs(**config)
        self.nominal = plant.InvertedLParams(vertical_length=c.vertical_length,
                                             horizontal_length=c.horizontal_length,
                                             tip_mass=c.tip_mass)
        self.sim_modes, self.design_modes = c.sim_modes, c.design_modes
        self.dt = 1.0 / c.control_rate_hz
        self.episode_steps = int(round(c.episode_length_s / self.dt))
        self.episode_length = self.episode_steps * self.dt
        self.sensor_noise_std = c.sensor_noise_std
        ref, rho = c.sensor_ref_v, c.control_weight
        self.obs_window = c.obs_window
        self.expose_state = c.expose_state
        order = c.antialias_order
        self.antialias = (None if order == 0 else
                          plant.AntiAliasFilter(order, c.antialias_cutoff_hz))
        self.Q = np.eye(2) / ref**2
        self.R = rho * np.eye(2) / VOLTAGE_LIMIT_V**2
        self.reward_scale = self.dt
        self.action_scale = np.full(2, VOLTAGE_LIMIT_V)
        self.default_scenario = self._resolve(c.scenario if isinstance(c.scenario, dict)
                                              else {"name": c.scenario})

        self.n_modal = 2 * self.sim_modes  # modal states first, then the filter states
        n, nx = int(num_envs), self.n_modal + 2 * order
        self.noise_dim = 3  # two sensor noises, one random-force innovation
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.bank = _ModelBank(self.sim_modes, self.dt, self.antialias)
        self.models = self.bank.stacked
        self.model_id = np.zeros(n, dtype=np.intp)
        self.geometry = np.tile([self.nominal.vertical_length, self.nominal.horizontal_length], (n, 1))
        self.tip_mass = np.full(n, self.nominal.tip_mass)
        self.noise_std = np.zeros((n, 1))
        self.change_mass = np.zeros((n, 0))
        self._info_cache: dict[int, tuple] = {}
        self._init_stacked(n, nx, 2, 2, 2, -self.reward_scale * np.concatenate(
            [np.diag(self.Q), np.diag(self.R)]), self.obs_window, c.dtype, c.obs_actions)
        self.bank.index(self.nominal.vertical_length, self.nominal.horizontal_length,
                        self.nominal.tip_mass)  # model 0: the nominal one, before any reset
        nominal = self.bank.models[0]
        self._init_observation(
            c.observation, np.full(2, SENSOR_SCALE_V),
            stationary_std(nominal[0].T, nominal[2].T, self.design_noise()["disturbance_std"]))
        self._regroup()

    # -- scenarios -----------------------------------------------------------------------
    def _resolve(self, options: dict | None) -> dict:
        s = merge_scenario({"vertical_length": self.nominal.vertical_length,
                            "horizontal_length": self.nominal.horizontal_length,
                            "tip_mass": self.nominal.tip_mass, "payload_changes": [],
                            "excitation": SCENARIOS["impulse"]["excitation"],
                            "sensor_noise_v": self.sensor_noise_std},
                           SCENARIOS, options, SCENARIO_KEYS)
        r = {"vertical_length": check_range("scenario.vertical_length", s["vertical_length"],
                                            *plant.VERTICAL_RANGE_M, "m"),
             "horizontal_length": check_range("scenario.horizontal_length", s["horizontal_length"],
                                              *plant.HORIZONTAL_RANGE_M, "m"),
             "tip_mass": check_range("scenario.tip_mass", s["tip_mass"], *plant.TIP_MASS_RANGE_KG, "kg"),
             "sensor_noise_v": check_range("scenario.sensor_noise_v", s["sensor_noise_v"], 0.0, 100.0, "V"),
             "excitation": parse_excitation(s["excitation"], self.episode_length, MAX_AMPLITUDE)}
        changes = []
        for where, ch in timed_events("payload_changes", s["payload_changes"], {"time", "tip_mass"},
                                      "{'time': s, 'tip_mass': kg}"):
            changes.append((check_range(f"{where}.time", ch.get("time"), self.dt, self.episode_length, "s"),
                            check_range(f"{where}.tip_mass", ch.get("tip_mass"), *plant.TIP_MASS_RANGE_KG, "kg")))
        r["payload_changes"] = sorted(changes)
        return r

    def reset_copies(self, idx, rngs, options):
        sc = self.default_scenario if options is None else self._resolve(options)
        exc = sc["excitation"]
        mid = self.bank.index(sc["vertical_length"], sc["horizontal_length"], sc["tip_mass"])
        self.model_id[idx] = mid
        self.geometry[idx] = (sc["vertical_length"], sc["horizontal_length"])
        self.tip_mass[idx] = sc["tip_mass"]
        self.noise_std[idx] = sc["sensor_noise_v"]
        self.excitation.reset(idx, exc)
        # a payload change at step c acts at the end of the step that starts at c - 1
        self.schedule.set("payload", idx, [int(round(t / self.dt)) - 1 for t, _ in sc["payload_changes"]])
        self.change_mass = grow_columns(self.change_mass, len(sc["payload_changes"]), 0.0)
        for j, (_, m) in enumerate(sc["payload_changes"]):
            self.change_mass[idx, j] = m
        x0 = self._initial_state(mid, exc.initial_deflection)
        self._info_cache.clear()
        self._start(idx, x0, x0 @ self.bank.models[mid][3])

    @property
    def change_step(self) -> np.ndarray:
        """``(n, e)`` steps at whose end the payloads change (``-1``: none)."""
        t = self.schedule.table("payload")
        return np.where(t >= 0, t + 1, -1)

    def _initial_state(self, mid: int, tip_deflection: float) -> np.ndarray:
        """State of the static deflection with the tip displaced by ``tip_deflection`` (m):
        modal displacements of the static shape, and the anti-aliasing filters settled at
        the static sensor voltages (the structure was held there long enough)."""
        x0 = np.zeros(self.nx)
        if tip_deflection:
            md = self.bank.models[mid][4]
            q = np.linalg.solve(md.fe.K, md.fe.Bd[:, 0])
            q *= tip_deflection / q[md.fe.tip_dof]
            x0[:self.n_modal:2] = md.Phi.T @ (md.fe.M @ q)
            if self.antialias is not None:
                Ad = self.bank.models[mid][0].T
                # filter states at rest: the fixed point of x = Ad x with the modal part fixed
                r, nm = slice(self.n_modal, None), self.n_modal
                x0[r] = np.linalg.solve(np.eye(self.nx - nm) - Ad[r, r], Ad[r, :nm] @ x0[:nm])
        return x0

    # -- payload changes (scheduled events of the hot path) ------------------------------
    def _on_event(self):
        """Re-project the state of copies whose payload changes now (see module docstring)
        and recompute their outputs with the new model; returns the maps applied
        (:meth:`StackedLinearCore._on_event`)."""
        hit = self.schedule.due("payload", self.k - 1)
        if not hit.any():
            return None
        x, y, u, f = self.x, self.y_true, self.input, self.force
        nm = self.n_modal  # the filter states (after the modal ones) are continuous
        maps = {"cols": [], "S": [], "C": [], "D": [], "F": []}
        for i, j in zip(*np.nonzero(hit)):  # only at change events, a few copies at a time
            old = self.bank.models[self.model_id[i]][4]
            mass = self.change_mass[i, j]
            mid = self.bank.index(*self.geometry[i], mass)
            new = self.bank.models[mid]
            T = new[4].Phi.T @ new[4].fe.M @ old.Phi  # (r, r) modal map, same mesh
            x[i, :nm:2] = T @ x[i, :nm:2]
            x[i, 1:nm:2] = T @ x[i, 1:nm:2]
            y[i] = x[i] @ new[3] + u[i] @ new[5] + f[i] * new[6][0]
            self.model_id[i] = mid
            self.tip_mass[i] = mass
            S = np.eye(self.nx)
            S[:nm, :nm] = np.kron(T, np.eye(2))
            for key, value in zip(("cols", "S", "C", "D", "F"), (i, S, new[3].T, new[5].T, new[6][0])):
                maps[key].append(value)
        self._info_cache.clear()
        self._regroup()
        return {k: np.array(v) for k, v in maps.items()}

    def discrete_matrices(self, model: int) -> dict:
        """See :meth:`StackedLinearCore.discrete_matrices` (physical units: V, N, V)."""
        mats = self.bank.models[model]
        return dict(zip(("Ad", "Bd", "Ed", "C", "D", "F"),
                        (mats[k].T for k in (0, 1, 2, 3, 5, 6))))

    def _info_from(self, x, y, u, f, time, copy):
        out = {"time": time, "tip_mass": copy(self.tip_mass),
               "vertical_length": copy(self.geometry[:, 0]),
               "horizontal_length": copy(self.geometry[:, 1]),
               "excitation_force": copy(f), "voltage": copy(u), "sensor_true": copy(y)}
        if self.expose_state:
            out["state"] = copy(x)
        return out

    def info_copy(self, i):
        """:meth:`info` of copy ``i`` alone, without building the batch arrays (single env);
        the configuration entries (numpy scalars, immutable) are cached between events."""
        static = self._info_cache.get(i)
        if static is None:
            static = self._info_cache[i] = (self.tip_mass[i], self.geometry[i, 0],
                                            self.geometry[i, 1])
        row = self._row(i)  # [sensor_true (2), voltage (2)], a new array
        time, force = self._time_force(i)
        out = {"time": time, "tip_mass": static[0], "vertical_length": static[1],
               "horizontal_length": static[2], "excitation_force": force, "voltage": row[2:],
               "sensor_true": row[:2]}
        if self.expose_state:
            out["state"] = self.x[i].copy()
        return out

    def render_copy(self, i):
        md = self.bank.models[self.model_id[i]][4]
        q = md.Phi @ self.x[i, :self.n_modal:2]
        disp = np.vstack([np.zeros(2), q.reshape(-1, 3)[:, :2]])
        return draw_inverted_l(md.fe.nodes, disp, RENDER_AMPLIFICATION, md.fe.patch_nodes,
                               self.input[i], self.tip_mass[i], self.k[i] * self.dt)

    # -- design interface ----------------------------------------------------------------
    def design_model(self, tip_mass: float | None = None, vertical_length: float | None = None,
                     horizontal_length: float | None = None, n_modes: int | None = None,
                     static_correction: bool = True, antialias: bool = True):
        """Nominal continuous-time design model (:func:`vibrogym.plants.inverted_l.linear_model`)
        for a chosen configuration (default: the env's nominal one), ``n_modes`` default
        ``design_modes``. Inputs: actuator volts; disturbance: tip force (N); outputs:
        sensor volts. ``static_correction`` (default True) includes the truncated modes'
        static feedthrough; without it (the paper's eq. 4) every cheap-control LQG design is
        destabilised by that 0.02 V/V actuator-to-sensor feedthrough of the simulation.
        ``antialias`` (default True) includes the env's acquisition filter in the
        measurement path (the filter is published: it is part of the rig, not of the
        unknown structure); the state is then ``[modal states, filter states]``."""
        p = plant.InvertedLParams(
            vertical_length=self.nominal.vertical_length if vertical_length is None else vertical_length,
            horizontal_length=self.nominal.horizontal_length if horizontal_length is None else horizontal_length,
            tip_mass=self.nominal.tip_mass if tip_mass is None else tip_mass)
        return plant.linear_model(p, self.design_modes if n_modes is None else int(n_modes),
                                  static_correction=static_correction,
                                  antialias=self.antialias if antialias else None)

    def cost_weights(self):
        return self.Q.copy(), self.R.copy()

    def design_weights(self):
        """``(Q, DESIGN_CONTROL_WEIGHT * R)``: the weights of every model-based baseline
        (LQG, pole placement's LQ cost, ALQG, LVQ switching's class designs); see
        :data:`DESIGN_CONTROL_WEIGHT` for how the factor was chosen."""
        return self.Q.copy(), DESIGN_CONTROL_WEIGHT * self.R

    # -- privileged interface (bounds only: see vibrogym.envs.adapters.OracleAccess) -----
    def oracle_params(self, i: int = 0) -> dict:
        """PRIVILEGED. Copy ``i``'s true configuration now (m, m, kg)."""
        return {"vertical_length": float(self.geometry[i, 0]),
                "horizontal_length": float(self.geometry[i, 1]),
                "tip_mass": float(self.tip_mass[i])}

    def _params(self, i: int, params: dict) -> plant.InvertedLParams:
        check_keys("oracle parameters", params, {"vertical_length", "horizontal_length", "tip_mass"})
        return plant.InvertedLParams(**{**self.oracle_params(i), **params})

    def oracle_model(self, i: int = 0, **params):
        """PRIVILEGED. The simulation's discrete model (all ``sim_modes`` modes, the static
        correction, exact ZOH at ``dt``; physical units) at copy ``i``'s true configuration
        or at ``params`` (``tip_mass`` ...). The env samples it as
        :meth:`~vibrogym.plants.linear.DiscreteModel.sampled`."""
        p = self._params(i, params)
        return plant.linear_model(p, self.sim_modes, static_correction=True,
                                  antialias=self.antialias).discretize(self.dt)

    def oracle_state_map(self, old: dict, new: dict) -> np.ndarray:
        """PRIVILEGED. ``(nx, nx)`` map of the modal state at a payload change from the
        configuration ``old`` to ``new`` (dicts as :meth:`oracle_params`), the map the
        simulation applies (module docstring)."""
        a = plant.modal_analysis(self._params(0, old), self.sim_modes)
        b = plant.modal_analysis(self._params(0, new), self.sim_modes)
        T = np.eye(self.x.shape[1])  # the filter states (after the modal ones) carry over
        T[:self.n_modal, :self.n_modal] = np.kron(b.Phi.T @ b.fe.M @ a.Phi, np.eye(2))
        return T


    def evaluation_hints(self, i: int = 0) -> dict:
        """See :meth:`BatchedCore.evaluation_hints`; modes: the first two (the paper's)."""
        ends = [self.excitation.end_time(i)]
        changes = self.change_step[i]
        if changes.size:
            ends.append(max(changes.max(), 0) * self.dt)
        omega = self.bank.models[self.model_id[i]][4].omega[:2]
        return {"output_key": "sensor_true", "command_key": "voltage",
                "command_limit": self.action_scale.copy(),
                "output_names": ["sensor1", "sensor2"], "output_units": ["V", "V"], "command_names": ["actuator1", "actuator2"],
                "excitation_end_s": float(max(ends)), "mode_freqs_hz": omega / (2 * np.pi)}

    def design_parameters(self) -> dict:
        """``nominal`` (:class:`~vibrogym.plants.inverted_l.InvertedLParams`, the nominal
        limbs and tip mass), ``sim_modes`` / ``design_modes`` (modes of the simulation and of
        the design model) and ``antialias`` (the acquisition filter, or None)."""
        return {"nominal": self.nominal, "sim_modes": self.sim_modes,
                "design_modes": self.design_modes, "antialias": self.antialias}

    def design_noise(self) -> dict:
        """Noise intensities for model-based designs: ``disturbance_std`` (N, of the ZOH-held
        tip force, 0.01 N) and ``sensor_std`` (V): a *fictitious* measurement noise of 1 V
        (the device of Norlander's thesis for its beam LQG designs, ch. 5.3, "R2"; not a
        value of the inverted-L paper), not the env's true 0.02 V. Without the anti-aliasing
        filter and with the reward's weights, the true level made the Kalman filter so fast
        that the aliased third mode (328 Hz sampled at 200 Hz) and the truncated modes
        destabilised the loop (closed-loop spectral radius 1.8-2.1 for control weights
        0.1-10; 0.93 with 1 V). With the filter and the design weights both levels are
        stable (0.9621 true, 0.9622 with 1 V; docs/inverted_l.md); 1 V is kept as the
        robust default."""
        return {"disturbance_std": np.array([0.01]), "sensor_std": np.full(2, 1.0)}


class InvertedLEnv(CoreEnv):
    __doc__ = __doc__
    core_class = InvertedLCore


class InvertedLVectorEnv(CoreVectorEnv):
    """Native vector version of :class:`InvertedLEnv` (see the module docstring)."""

    core_class = InvertedLCore
