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
frozen :class:`InvertedLConfig` (``env.unwrapped.config``).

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
The plant is declared as :data:`SPEC` (a :class:`~vibrogym.envs.linear_spec.LinearPlantSpec`)
and run by the generic :class:`~vibrogym.envs.spec_core.LinearSpecCore` for both envs.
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

from vibrogym.envs.adapters import CoreEnv, CoreVectorEnv
from vibrogym.envs.config import EnvConfig, one_step, param
from vibrogym.envs.contracts import DesignPrior, PriorRange
from vibrogym.envs.linear_spec import (
    LinearPlantSpec,
    NoiseSpec,
    PlantParameter,
    RewardWeights,
    Scoring,
    Signal,
)
from vibrogym.envs.rendering import draw_inverted_l
from vibrogym.envs.spec_core import LinearSpecCore
from vibrogym.plants import inverted_l as plant

VOLTAGE_LIMIT_V = 220.0

#: Named scenarios; the payload-change ones are the paper's experiment (digest section 2):
#: designed for 2 g, the payload becomes 10 g (or 20 g), excited, and excited again after
#: the 512-sample identification window.
SCENARIOS: dict[str, dict] = {
    "impulse": {"excitation": {"kind": "impulse", "time": 0.05, "amplitude": 0.001}},
    "initial_deflection": {"excitation": {"kind": "initial_deflection", "amplitude": 0.001}},
    "random": {"excitation": {"kind": "random", "std": 0.005, "cutoff_hz": 80.0}},
    "payload_change_10g": {
        "tip_mass": 0.002,
        "payload_changes": [{"time": 0.5, "tip_mass": 0.010}],
        "excitation": [
            {"kind": "impulse", "time": 1.0, "amplitude": 0.001},
            {"kind": "impulse", "time": 3.6, "amplitude": 0.001},
        ],
    },
    "payload_change_20g": {
        "tip_mass": 0.002,
        "payload_changes": [{"time": 0.5, "tip_mass": 0.020}],
        "excitation": [
            {"kind": "impulse", "time": 1.0, "amplitude": 0.001},
            {"kind": "impulse", "time": 3.6, "amplitude": 0.001},
        ],
    },
}
MAX_AMPLITUDE = {"impulse": 0.05, "initial_deflection": 0.005, "random": 1.0}
#: Declared scale of each sensor voltage (V): the sensor observation is ``V_s / 8 V`` (a power
#: of two, :mod:`vibrogym.envs.observation`).
SENSOR_SCALE_V = 8.0
RENDER_AMPLIFICATION = 50.0

#: Factor on the reward's control weight ``R`` in ``design_weights()`` (the spec's
#: ``design_control_weight``).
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

    vertical_length: float = param(
        0.100, "number", "nominal vertical limb length", "m", *plant.VERTICAL_RANGE_M
    )
    horizontal_length: float = param(
        0.100, "number", "nominal horizontal limb length", "m", *plant.HORIZONTAL_RANGE_M
    )
    tip_mass: float = param(0.002, "number", "nominal tip payload", "kg", *plant.TIP_MASS_RANGE_KG)
    sim_modes: int = param(6, "integer", "modes of the simulated plant", "", 2, 12)
    design_modes: int = param(
        2, "integer", "modes of the published design model", "", 1, lambda c: c.sim_modes
    )
    control_rate_hz: float = param(200.0, "number", "control (sampling) rate", "Hz", 20.0, 20000.0)
    episode_length_s: float = param(
        10.0, "number", "episode length (rounded to whole steps)", "s", one_step, 3600.0
    )
    sensor_noise_std: float = param(
        0.02, "number", "sensor noise standard deviation", "V", 0.0, 100.0
    )
    sensor_ref_v: float = param(5.0, "number", "sensor voltage of unit cost", "V", 1e-9, 1e6)
    control_weight: float = param(
        1.0, "number", "factor on the reward's control cost", "", 0.0, 1e6
    )
    obs_window: int = param(1, "integer", "observations stacked per step", "", 1, 64)
    obs_actions: bool = param(
        False, "bool", "append the last obs_window applied actions to the observation"
    )
    expose_state: bool = param(False, "bool", "add the simulation state to info")
    antialias_order: int = param(
        plant.DEFAULT_ANTIALIAS.order,
        "integer",
        "order of the sensors' anti-aliasing filter (0: none)",
        "",
        0,
        8,
    )
    antialias_cutoff_hz: float = param(
        plant.DEFAULT_ANTIALIAS.cutoff_hz, "number", "anti-aliasing filter cut-off", "Hz", 1.0, 1e5
    )
    scenario: Any = param("impulse", "downstream", "default scenario (a name or a dict)")
    observation: str = param("sensors", "downstream", "observation mode")
    dtype: str = param("float64", "downstream", "precision of the simulation")


def _params(values: dict) -> plant.InvertedLParams:
    return plant.InvertedLParams(**values)


def _antialias(c: InvertedLConfig) -> plant.AntiAliasFilter | None:
    """The acquisition's anti-aliasing filter of the config (None: ``antialias_order=0``)."""
    return (
        None
        if c.antialias_order == 0
        else plant.AntiAliasFilter(c.antialias_order, c.antialias_cutoff_hz)
    )


def _model(c: InvertedLConfig, values: dict):
    """The simulation model: ``sim_modes`` modes, the static correction of the truncated
    modes, the acquisition filter (:func:`vibrogym.plants.inverted_l.linear_model`)."""
    return plant.linear_model(
        _params(values), c.sim_modes, static_correction=True, antialias=_antialias(c)
    )


def _modal_data(c: InvertedLConfig, values: dict) -> plant.ModalData:
    """The modal analysis behind :func:`_model` (mode shapes and the finite elements)."""
    return plant.modal_analysis(_params(values), c.sim_modes)


def _initial_state(c: InvertedLConfig, entry, tip_deflection: float) -> np.ndarray:
    """State of the static deflection with the tip displaced by ``tip_deflection`` (m):
    modal displacements of the static shape, and the anti-aliasing filters settled at the
    static sensor voltages (the structure was held there long enough)."""
    nx, nm = entry.AdT.shape[0], 2 * c.sim_modes  # modal states first, then the filter states
    x0 = np.zeros(nx)
    if tip_deflection:
        md = entry.data
        q = np.linalg.solve(md.fe.K, md.fe.Bd[:, 0])
        q *= tip_deflection / q[md.fe.tip_dof]
        x0[:nm:2] = md.Phi.T @ (md.fe.M @ q)
        if nx > nm:
            Ad = entry.AdT.T
            # filter states at rest: the fixed point of x = Ad x with the modal part fixed
            r = slice(nm, None)
            x0[r] = np.linalg.solve(np.eye(nx - nm) - Ad[r, r], Ad[r, :nm] @ x0[:nm])
    return x0


def _carry_state(c: InvertedLConfig, old, new, x: np.ndarray) -> np.ndarray:
    """Re-project a copy's modal state at a payload change (module docstring), in place; the
    filter states (after the modal ones) are continuous. Returns the map applied."""
    nm = 2 * c.sim_modes
    T = new.data.Phi.T @ new.data.fe.M @ old.data.Phi  # (r, r) modal map, same mesh
    x[:nm:2] = T @ x[:nm:2]
    x[1:nm:2] = T @ x[1:nm:2]
    S = np.eye(x.shape[0])
    S[:nm, :nm] = np.kron(T, np.eye(2))
    return S


def _reward(c: InvertedLConfig) -> RewardWeights:
    return RewardWeights(
        (0, 1), np.eye(2) / c.sensor_ref_v**2, c.control_weight * np.eye(2) / VOLTAGE_LIMIT_V**2
    )


def design_model(
    c: InvertedLConfig,
    tip_mass: float | None = None,
    vertical_length: float | None = None,
    horizontal_length: float | None = None,
    n_modes: int | None = None,
    static_correction: bool = True,
    antialias: bool = True,
):
    """Nominal continuous-time design model (:func:`vibrogym.plants.inverted_l.linear_model`)
    for a chosen configuration (default: the env's nominal one), ``n_modes`` default
    ``design_modes``. Inputs: actuator volts; disturbance: tip force (N); outputs: sensor
    volts. ``static_correction`` (default True) includes the truncated modes' static
    feedthrough; without it (the paper's eq. 4) every cheap-control LQG design is
    destabilised by that 0.02 V/V actuator-to-sensor feedthrough of the simulation.
    ``antialias`` (default True) includes the env's acquisition filter in the measurement
    path (the filter is published: it is part of the rig, not of the unknown structure);
    the state is then ``[modal states, filter states]``."""
    p = plant.InvertedLParams(
        vertical_length=c.vertical_length if vertical_length is None else vertical_length,
        horizontal_length=c.horizontal_length if horizontal_length is None else horizontal_length,
        tip_mass=c.tip_mass if tip_mass is None else tip_mass,
    )
    return plant.linear_model(
        p,
        c.design_modes if n_modes is None else int(n_modes),
        static_correction=static_correction,
        antialias=_antialias(c) if antialias else None,
    )


def design_parameters(c: InvertedLConfig) -> dict:
    """``nominal`` (:class:`~vibrogym.plants.inverted_l.InvertedLParams`, the nominal limbs
    and tip mass), ``sim_modes`` / ``design_modes`` (modes of the simulation and of the
    design model) and ``antialias`` (the acquisition filter, or None)."""
    nominal = plant.InvertedLParams(
        vertical_length=c.vertical_length,
        horizontal_length=c.horizontal_length,
        tip_mass=c.tip_mass,
    )
    return {
        "nominal": nominal,
        "sim_modes": c.sim_modes,
        "design_modes": c.design_modes,
        "antialias": _antialias(c),
    }


def _mode_freqs_hz(c: InvertedLConfig, entry) -> np.ndarray:
    """The first two natural frequencies (Hz) of the model (the paper's modes)."""
    return entry.data.omega[:2] / (2 * np.pi)


def _render(core, i: int) -> np.ndarray:
    md = core.entry(i).data
    q = md.Phi @ core.x[i, : 2 * core.config.sim_modes : 2]
    disp = np.vstack([np.zeros(2), q.reshape(-1, 3)[:, :2]])
    return draw_inverted_l(
        md.fe.nodes,
        disp,
        RENDER_AMPLIFICATION,
        md.fe.patch_nodes,
        core.input[i],
        core.oracle_params(i)["tip_mass"],
        core.k[i] * core.dt,
    )


#: The plant as data, run by :class:`~vibrogym.envs.spec_core.LinearSpecCore`. Design noise:
#: ``disturbance_std`` 0.01 N (the ZOH-held tip force) and a *fictitious* sensor noise of 1 V
#: (the device of Norlander's thesis for its beam LQG designs, ch. 5.3, "R2"; not a value of
#: the inverted-L paper), not the env's true 0.02 V. Without the anti-aliasing filter and
#: with the reward's weights, the true level made the Kalman filter so fast that the aliased
#: third mode (328 Hz sampled at 200 Hz) and the truncated modes destabilised the loop
#: (closed-loop spectral radius 1.8-2.1 for control weights 0.1-10; 0.93 with 1 V). With the
#: filter and the design weights both levels are stable (0.9621 true, 0.9622 with 1 V;
#: docs/inverted_l.md); 1 V is kept as the robust default. Scored: both sensors; modes: the
#: first two of the current payload (the paper's).
SPEC = LinearPlantSpec(
    env=InvertedLConfig.ENV,
    config_class=InvertedLConfig,
    model=_model,
    model_options=("sim_modes", "antialias_order", "antialias_cutoff_hz"),
    model_data=_modal_data,
    actuator_limit=(VOLTAGE_LIMIT_V, VOLTAGE_LIMIT_V),
    measured=2,
    sensor_scale=(SENSOR_SCALE_V, SENSOR_SCALE_V),
    noise=NoiseSpec(
        "sensor_noise_v", 100.0, "V", design_disturbance_std=(0.01,), design_sensor_std=(1.0, 1.0)
    ),
    reward=_reward,
    design_control_weight=DESIGN_CONTROL_WEIGHT,
    parameters=(
        PlantParameter("vertical_length", *plant.VERTICAL_RANGE_M, "m"),
        PlantParameter("horizontal_length", *plant.HORIZONTAL_RANGE_M, "m"),
        PlantParameter("tip_mass", *plant.TIP_MASS_RANGE_KG, "kg", changeable=True),
    ),
    changes="payload_changes",
    scenarios=SCENARIOS,
    max_amplitude=MAX_AMPLITUDE,
    initial_state=_initial_state,
    carry_state=_carry_state,
    info=(Signal("voltage", "u", slice(0, 2)), Signal("sensor_true", "y", slice(0, 2))),
    command_key="voltage",
    scoring=Scoring(
        keys=("sensor_true",),
        names=("sensor1", "sensor2"),
        units=("V", "V"),
        command_names=("actuator1", "actuator2"),
    ),
    mode_freqs_hz=_mode_freqs_hz,
    design_model=design_model,
    design_parameters=design_parameters,
    design_prior=DesignPrior(
        ranges=(PriorRange("tip_mass", *plant.TIP_MASS_RANGE_KG, "kg"),),
        criterion="mean",
        n_candidates=19,
        n_grid=10,
    ),
    render=_render,
)


class InvertedLCore(LinearSpecCore):
    """Batched physics and task of the inverted-L env: :data:`SPEC` on the generic core."""

    spec = SPEC


class InvertedLEnv(CoreEnv):
    __doc__ = __doc__
    core_class = InvertedLCore


class InvertedLVectorEnv(CoreVectorEnv):
    """Native vector version of :class:`InvertedLEnv` (see the module docstring)."""

    core_class = InvertedLCore
