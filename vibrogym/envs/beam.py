"""``vibrogym/ViscoelasticBeam-v1``: active damping of a viscoelastic piezo-laminated beam.

## Description
A PMMA cantilever (0.80 m x 30 mm x 5 mm) with a pair of PZT patches near the clamp and a
strain gauge on the upper patch (Norlander 2014 thesis, ch. 5.3; plant in
:mod:`vibrogym.plants.beam`). A force at the free end excites it; the controller drives the
patch voltage from the measured strain to damp the vibration. The beam is a distributed
(infinite-dimensional) system with a viscoelastic (GSLS) material: the env simulates a
converged finite-element model (:func:`vibrogym.plants.beam.simulation_model`: 20 GSLS
elements, modes above 2500 rad/s residualized, balanced residualization to 20 states,
within 0.2 dB of the exact response on 1-500 rad/s away from anti-resonances), while
controllers get order-6 reduced models (:meth:`design_model`). Both strain responses are
resonant below 300 rad/s (peaks at 18, 106, 277 rad/s; tip-force-to-strain 4-29 dB over
its static gain, voltage-to-strain 11-13 dB, with deep anti-resonances), the fourth mode
(514 rad/s) lies outside every reduced model, and about half of the voltage-to-strain static
gain is the patch's own local strain. The task is to damp the beam, scored on the tip
deflection, while the controller sees only the gauge: what makes the problem hard.

## Action Space
``Box(-1, 1, (1,), float32)``: the patch voltage normalised to the amplifier limit of
+-100 V. Values outside [-1, 1] saturate like the amplifier and are flagged in
``info["saturated"]``; NaN/inf or a wrong shape raise :class:`~vibrogym.errors.ActionError`.

## Observation Space
``observation="sensors"`` (default): ``Box(-inf, inf, (obs_window,), float32)``, the
measured strain of the last ``obs_window`` samples, oldest first, divided by the declared
scale of 8 microstrain (:data:`STRAIN_SCALE`; a power of two, so ``obs *
env.unwrapped.observation_scale`` is the measured float32 strain exactly).

| index | observation | unit | scale (1 =) |
|---|---|---|---|
| k | strain on top of the upper patch at xs = 77.5 mm, sample t - (obs_window-1-k) | microstrain (1e-6 m/m) | 8 microstrain |
| obs_window + k | with ``obs_actions=True``: the applied (clipped) action of step t - (obs_window-1-k), in [-1, 1] | normalised voltage | 100 V |

``obs_actions=True`` appends the controller's own past commands (bounds [-1, 1], the other
entries unbounded): after the step that applied action ``a_t`` (clipped to [-1, 1], rounded
to float32) the newest action entry is ``a_t`` and the newest strain sample what that step
produced; entries older than the episode are zeros (after ``reset`` all are). A linear
controller needs its past inputs as well as its past outputs to act as an observer (an ARX
law ``u_t = sum b_k y_{t-k} + sum c_k u_{t-k}``, what a Kalman filter plus LQ gain is);
the classical rows have them by construction, so this gives a learner the same sensors
(docs/beam.md). Its ``observation_scale`` entries are ``action_scale`` (V per unit action).

``observation="state"`` (**oracle setting, an upper bound**; ``obs_window`` must be 1):
``Box(-inf, inf, (20,), float32)``, the state of the balanced 20-state simulation model,
each entry divided by its open-loop stationary standard deviation under the design's
0.05 N white tip force, rounded to a power of two (``env.unwrapped.observation_scale``).

Each sample is the model strain plus white Gaussian noise of standard deviation
``sensor_noise_std`` (default 0.02 microstrain, a foil gauge on a bridge amplifier at 1 kHz
bandwidth). The design models and ``cost_weights`` use the same unit (microstrain).

## Rewards
``r_k = -reward_scale * (Q z_k^2 + R u_k^2)`` with ``z_k`` the *performance output* after
the step, ``u_k`` the applied voltage (V), ``R = control_weight / 100^2`` and
``reward_scale = dt``, so the return is the time integral of the normalised cost. The
performance output is separate from the measurement (``cost_output``):

* ``"tip"`` (default): the tip deflection ``info["deflection_tip"]`` (m), ``Q = 1 /
  deflection_ref^2`` (default 10 mm): the reward measures how much the beam vibrates.
* ``"strain"``: the measured strain (microstrain), ``Q = 1 / strain_ref^2`` (default 1
  microstrain): the thesis's task (eq. 5.23, ``V = E[Q1 y^2 + Q2 u^2]``), named as such.
  The gauge sits on the actuator, so a controller can lower this cost by cancelling the
  patch's local strain rather than by damping the beam (docs/beam.md).

``env.cost_weights()`` returns ``(Q, R)`` and ``env.performance_model()`` the output ``z`` on
the states of the design model, so a model-based design minimises the reward's cost while
estimating from the strain. Default LQG (Method 1, tip cost) after the impulse: tip RMS 1.99
-> 0.88 mm (-7.1 dB), peak 33 V, return -0.197 -> -0.053.

## Starting State
At rest, or for an ``initial_deflection`` excitation at the fully relaxed static shape under
a tip force that gives the requested tip deflection, released at t = 0. The default scenario
is a tip impulse of 0.003 N s at t = 0.05 s (about 5 mm of first-mode tip amplitude).

## Episode End
Truncation at ``episode_length_s`` (default 5 s = 5000 steps at 1 kHz); the env truncates
itself. There is no physical failure, so ``terminated`` is always false.

## Arguments
``gymnasium.make("vibrogym/ViscoelasticBeam-v1", **kwargs)`` with keyword arguments
``scenario`` (name in :data:`SCENARIOS` or dict, the default for every reset),
``control_rate_hz`` (default 1000, range 800-5000: the simulation model's fastest mode, 2500
rad/s, must lie below the Nyquist frequency; at 1 kHz the zero-order-hold lag at the third
peak is 7.9 degrees), ``episode_length_s``, ``sensor_noise_std`` (microstrain;
``sensor_noise``, its old name, is an alias), ``cost_output`` (``"tip"`` or ``"strain"``),
``deflection_ref`` (m), ``strain_ref`` (microstrain), ``control_weight``, ``obs_window``
(1-64), ``obs_actions`` (bool, default False: append the last ``obs_window`` applied actions,
see Observation Space; needs ``observation="sensors"``), ``observation`` (``"sensors"``,
default, or ``"state"``: see Observation Space),
``design_model`` (the default name for :meth:`design_model`: ``"method1"``),
``expose_state`` (research option: adds ``info["state"]``, the simulation state), ``dtype``
(``"float64"``, default, or ``"float32"``: the precision of the simulation, see
:mod:`vibrogym.envs.stacked` and ``docs/backends.md``), ``render_mode`` (``"rgb_array"``).
Units, defaults and ranges: the frozen :class:`ViscoelasticBeamConfig`
(``env.unwrapped.config``).

Scenario keys (``reset(options=...)`` or ``scenario=``): ``name``, ``excitation`` (see
:mod:`vibrogym.envs.scenario`: ``impulse`` up to 0.05 N s, ``initial_deflection`` up to
0.05 m at the tip, ``random`` tip force std up to 1 N), ``sensor_noise``.

``info`` keys: ``time`` (s), ``excitation_force`` (N, tip force over the step just taken),
``voltage`` (V, applied), ``strain_true`` (microstrain, noise-free), ``deflection_sensor``
and ``deflection_tip`` (m), ``saturated``, and ``state`` with ``expose_state=True``.

Design interface: ``design_model(model="method1" | "method2" | "subspace",
all_outputs=False)`` (:func:`vibrogym.plants.beam.design_model`, strain in microstrain;
``all_outputs`` adds the deflections in m), ``performance_model(model=...)``,
``cost_weights()``, ``design_noise()``, ``dt``, ``action_scale``.

## Vectorized environment
The plant is declared as :data:`SPEC` (a :class:`~vibrogym.envs.linear_spec.LinearPlantSpec`)
and run by the generic :class:`~vibrogym.envs.spec_core.LinearSpecCore` for both envs.
``gymnasium.make_vec("vibrogym/ViscoelasticBeam-v1", num_envs=N)`` gives
:class:`ViscoelasticBeamVectorEnv`: all copies stepped by one matrix product; copy ``i``
seeded with ``seed + i`` reproduces the single env seeded with ``seed + i`` (to rounding; see
:mod:`vibrogym.envs.stacked` and :mod:`vibrogym.envs.fast`).

Privileged interface (bounds only, :class:`~vibrogym.envs.adapters.OracleAccess`):
``oracle_params`` (empty), ``oracle_model``, ``oracle_state``, ``oracle_noise``.

## Version History
* v1, later: ``obs_actions`` (the past applied actions in the observation) added, off by
  default: the default observation, space and every seeded trajectory are unchanged.
* v1: 0.2 mm PZT pair on [5, 155] mm and a +-100 V amplifier (was 0.5 mm on [5, 55] mm,
  +-200 V), reward on the tip deflection by default (``cost_output="tip"``; ``"strain"`` is
  the thesis's gauge cost): every seeded trajectory and reward changes. Observations divided
  by the declared 8 microstrain, ``observation="sensors"|"state"``, ``performance_model()``;
  invalid input is refused.
* v0: initial release.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, ClassVar

import numpy as np

from vibrogym.envs.adapters import CoreEnv, CoreVectorEnv
from vibrogym.envs.config import EnvConfig, one_step, param
from vibrogym.envs.contracts import DesignPrior
from vibrogym.envs.linear_spec import LinearPlantSpec, NoiseSpec, RewardWeights, Scoring, Signal
from vibrogym.envs.rendering import figure_to_rgb, new_figure
from vibrogym.envs.spec_core import LinearSpecCore
from vibrogym.plants import beam as plant
from vibrogym.plants.linear import LinearModel

PARAMS = plant.DEFAULT_PARAMS
VOLTAGE_LIMIT_V = PARAMS.voltage_limit
MICROSTRAIN = 1e6  # observation unit per unit strain

SCENARIOS = {
    "impulse": {"excitation": {"kind": "impulse", "time": 0.05, "amplitude": 0.003}},
    "initial_deflection": {"excitation": {"kind": "initial_deflection", "amplitude": 0.01}},
    "random": {"excitation": {"kind": "random", "std": 0.05, "cutoff_hz": 50.0}},
}
#: Values of ``cost_output``: the output the reward weighs, with its row in
#: ``design_model(all_outputs=True)`` (and in the simulation model's outputs).
COST_OUTPUTS = {"tip": 2, "strain": 0}
MAX_AMPLITUDE = {"impulse": 0.05, "initial_deflection": 0.05, "random": 1.0}
#: Declared scale of the strain (microstrain): the sensor observation is ``strain / 8`` (a
#: power of two, :mod:`vibrogym.envs.observation`).
STRAIN_SCALE = 8.0
RENDER_AMPLIFICATION = 5.0


@dataclass(frozen=True)
class ViscoelasticBeamConfig(EnvConfig):
    """Keyword arguments of ``vibrogym/ViscoelasticBeam-v1`` (see :mod:`vibrogym.envs.beam`)."""

    ENV: ClassVar[str] = "ViscoelasticBeam-v1"
    ALIASES: ClassVar[dict[str, str]] = {"sensor_noise": "sensor_noise_std"}

    control_rate_hz: float = param(1000.0, "number", "control (sampling) rate", "Hz", 800.0, 5000.0)
    episode_length_s: float = param(
        5.0, "number", "episode length (rounded to whole steps)", "s", one_step, 3600.0
    )
    sensor_noise_std: float = param(
        0.02, "number", "strain sensor noise standard deviation", "microstrain", 0.0, 1e3
    )
    strain_ref: float = param(
        1.0, "number", "strain of unit cost (cost_output='strain')", "microstrain", 1e-6, 1e6
    )
    deflection_ref: float = param(
        0.01, "number", "tip deflection of unit cost (cost_output='tip')", "m", 1e-9, 10.0
    )
    cost_output: str = param(
        "tip", "choice", "the output the reward weighs", choices=tuple(COST_OUTPUTS)
    )
    control_weight: float = param(
        1.0, "number", "factor on the reward's control cost", "", 0.0, 1e6
    )
    obs_window: int = param(1, "integer", "observations stacked per step", "", 1, 64)
    obs_actions: bool = param(
        False, "bool", "append the last obs_window applied actions to the observation"
    )
    design_model: str = param(
        "method1", "choice", "the reduced model published for design", choices=plant.DESIGN_MODELS
    )
    expose_state: bool = param(False, "bool", "add the simulation state to info")
    scenario: Any = param("impulse", "downstream", "default scenario (a name or a dict)")
    observation: str = param("sensors", "downstream", "observation mode")
    dtype: str = param("float64", "downstream", "precision of the simulation")


@lru_cache(maxsize=1)
def _reference_peaks_hz() -> np.ndarray:
    """First three resonance peaks of the reference tip-force-to-strain response (Hz)."""
    return plant.resonance_peaks(PARAMS, 3) / (2 * np.pi)


def _mode_freqs_hz(c: ViscoelasticBeamConfig, entry) -> np.ndarray:
    return _reference_peaks_hz()


def _in_microstrain(m: LinearModel) -> LinearModel:
    """``m`` with its outputs ``[strain, w(xs), w(L)]`` in [microstrain, m, m]."""
    scale = np.array([MICROSTRAIN, 1.0, 1.0])[:, None]
    return LinearModel(
        m.A,
        m.B,
        m.C * scale,
        m.D * scale,
        m.E,
        m.F * scale,
        m.input_names,
        m.disturbance_names,
        m.output_names,
    )


def _model(c: ViscoelasticBeamConfig, values: dict) -> LinearModel:
    """The converged simulation model (:func:`vibrogym.plants.beam.simulation_model`, 20
    states), outputs in [microstrain, m, m]."""
    return _in_microstrain(plant.simulation_model(PARAMS))


def _reward(c: ViscoelasticBeamConfig) -> RewardWeights:
    ref = c.deflection_ref if c.cost_output == "tip" else c.strain_ref
    return RewardWeights(
        (COST_OUTPUTS[c.cost_output],),
        np.array([[1.0 / ref**2]]),
        np.array([[c.control_weight / VOLTAGE_LIMIT_V**2]]),
    )


def design_model(
    c: ViscoelasticBeamConfig, model: str | None = None, all_outputs: bool = False
) -> LinearModel:
    """An order-6 design model (:func:`vibrogym.plants.beam.design_model`), fitted to the
    exact reference response, never the simulation model. Input: voltage (V); disturbance:
    tip force (N); output: strain in microstrain (the observation's unit), plus the
    deflections at xs and the tip (m) with ``all_outputs``."""
    out = _in_microstrain(plant.design_model(c.design_model if model is None else model, PARAMS))
    return out if all_outputs else out.output_subset([0])


def performance_model(c: ViscoelasticBeamConfig, model: str | None = None) -> LinearModel:
    """The output the reward weighs, ``z``, on the states of :func:`design_model` (same model
    name, same realization): the tip deflection (m) by default, the strain (microstrain)
    with ``cost_output="strain"``. A design minimises ``z'Qz + u'Ru`` with ``cost_weights``
    and estimates the state from the measured strain."""
    return design_model(c, model, all_outputs=True).output_subset([COST_OUTPUTS[c.cost_output]])


def _render(core, i: int) -> np.ndarray:
    """Side view: a sketch of the deflected beam (cubic through the clamp conditions and the
    simulated deflections at xs and the tip, x ``RENDER_AMPLIFICATION``), the patches
    coloured by their voltage, the tip force as an arrow."""
    L, xs = PARAMS.length, PARAMS.xs
    ws, wl = core.y_true[i, 1], core.y_true[i, 2]
    a, b = np.linalg.solve([[xs**2, xs**3], [L**2, L**3]], [ws, wl])
    x = np.linspace(0.0, L, 81)
    w = RENDER_AMPLIFICATION * (a * x**2 + b * x**3)
    fig = new_figure(640, 320)
    ax = fig.add_axes([0.1, 0.15, 0.85, 0.72])
    ax.plot([0, L * 1e3], [0, 0], color="0.8", lw=2)
    ax.plot(x * 1e3, w * 1e3, color="k", lw=2)
    on = (x >= PARAMS.patch_start) & (x <= PARAMS.patch_end)
    u = core.input[i, 0]
    colour = "tab:red" if u >= 0 else "tab:blue"
    ax.plot(x[on] * 1e3, w[on] * 1e3, color=colour, lw=7, alpha=0.7)
    ax.axvline(0, color="0.3", lw=4)
    f = core.force[i]
    if f:
        ax.annotate(
            "",
            (L * 1e3, w[-1] * 1e3),
            (L * 1e3, w[-1] * 1e3 - 40 * np.sign(f)),
            arrowprops={"arrowstyle": "->", "color": "tab:orange"},
        )
    ax.set_title(
        f"t = {core.k[i] * core.dt:5.2f} s   u = {u:+6.1f} V   "
        f"tip {wl * 1e3:+6.2f} mm (x{RENDER_AMPLIFICATION:g})",
        fontsize=10,
    )
    ax.set_xlim(-20, L * 1e3 + 20)
    ax.set_ylim(-150, 150)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("deflection (mm, amplified)")
    return figure_to_rgb(fig)


#: The plant as data, run by :class:`~vibrogym.envs.spec_core.LinearSpecCore`. Initial
#: deflection: the fully relaxed static state under a tip force, scaled to the requested tip
#: deflection (output 2). Design noise: ``disturbance_std`` 0.05 N (the default random tip
#: force) and a *fictitious* ``sensor_std`` of 10 microstrain, the thesis's R2 = 1 (its LQG
#: studies add a fictitious measurement noise, ch. 5.3.1; ``vibrogym beam-study`` scales R2
#: by it). With 1 microstrain the strain-cost LQG on Method 1 and on the subspace model and
#: the tip-cost LQG on Method 2 are unstable on the simulation model (loop radii 1.002,
#: 1.006, 1.011: modes the order-6 models lack or misplace); with 10 microstrain all six
#: designs are stable and the default LQG lowers the tip RMS by 7.1 dB (docs/beam.md).
#: Scored: the strain *and* the tip deflection (what the default reward weighs), so the
#: board shows whether a controller damps the beam or only quiets the gauge. Design prior:
#: the three published reduced models (the worst case over them by default).
SPEC = LinearPlantSpec(
    env=ViscoelasticBeamConfig.ENV,
    config_class=ViscoelasticBeamConfig,
    model=_model,
    actuator_limit=(VOLTAGE_LIMIT_V,),
    measured=1,
    sensor_scale=(STRAIN_SCALE,),
    noise=NoiseSpec(
        "sensor_noise",
        1e3,
        "microstrain",
        design_disturbance_std=(0.05,),
        design_sensor_std=(10.0,),
    ),
    reward=_reward,
    scenarios=SCENARIOS,
    max_amplitude=MAX_AMPLITUDE,
    deflection_output=2,
    info=(
        Signal("voltage", "u", 0),
        Signal("strain_true", "y", 0),
        Signal("deflection_sensor", "y", 1),
        Signal("deflection_tip", "y", 2),
    ),
    command_key="voltage",
    scoring=Scoring(
        keys=("strain_true", "deflection_tip"),
        names=("strain", "tip_deflection"),
        units=("microstrain", "m"),
        command_names=("voltage",),
    ),
    mode_freqs_hz=_mode_freqs_hz,
    design_model=design_model,
    performance_model=performance_model,
    design_prior=DesignPrior(models=plant.DESIGN_MODELS, model_keyword="model", criterion="worst"),
    render=_render,
)


class ViscoelasticBeamCore(LinearSpecCore):
    """Batched physics and task of the beam env: :data:`SPEC` on the generic core."""

    spec = SPEC


class ViscoelasticBeamEnv(CoreEnv):
    __doc__ = __doc__
    core_class = ViscoelasticBeamCore


class ViscoelasticBeamVectorEnv(CoreVectorEnv):
    """Native vector version of :class:`ViscoelasticBeamEnv` (see the module docstring)."""

    core_class = ViscoelasticBeamCore
