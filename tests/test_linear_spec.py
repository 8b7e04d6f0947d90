"""A throwaway fourth plant from a spec alone (issue 32): a 2-DOF mass-spring-damper.

The plant below is the whole of what ``docs/contributing.md`` asks of a new linear plant's
code: one spec module (:data:`SPEC_SOURCE`, written into a temporary directory, never into
the package) and one catalog entry, registered for the test only
(:func:`vibrogym.envs.catalog.temporary`). It then runs through ``gymnasium.make``,
``gymnasium.make_vec``, the LQG and equal-prior LQG baselines on its design interface and a
one-job suite through the evaluation runner, and leaves nothing registered behind.
"""

import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import vibrogym
from vibrogym import baselines
from vibrogym.baselines.robust import spectral_radius
from vibrogym.envs import catalog
from vibrogym.errors import ParameterError
from vibrogym.evaluation import batched, runner, suites

ENV_ID = "vibrogym/TwoMassTest-v0"
MODULE = "vibrogym_test_two_mass"
#: The plant's numbers (SI), repeated here for the independent checks.
M1, M2, K1, K2, BETA = 1.0, 0.5, 1000.0, 500.0, 1e-3

SPEC_SOURCE = '''
"""``vibrogym/TwoMassTest-v0``: a 2-DOF mass-spring-damper (a test's throwaway plant).

## Description
Mass ``m1`` on spring ``k1`` to the ground, mass ``m2`` on spring ``k2`` to ``m1``, damping
``C = beta K`` (stiffness-proportional, 1.1 % and 2.2 % modal damping). A force actuator
acts on ``m1``, a displacement sensor reads ``x2``; the excitation force acts on ``m2``.
State ``[x1, x2, v1, v2]`` (m, m/s).

## Action Space
``Box(-1, 1, (1,), float32)``: the actuator force normalised to +-20 N.

## Observation Space
``Box(-inf, inf, (obs_window,), float32)``: ``x2`` (m) plus noise, divided by 2^-7 m.

## Rewards
``-dt (x2^2 / deflection_ref^2 + control_weight u^2 / 20^2)``.

## Episode End
Truncation at ``episode_length_s``; never terminated.

## Arguments
``mass2`` (kg, nominal, 0.2-2), ``deflection_ref`` (m), the shared keywords.
"""

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from vibrogym.envs.adapters import CoreEnv, CoreVectorEnv
from vibrogym.envs.config import EnvConfig, one_step, param
from vibrogym.envs.contracts import DesignPrior, PriorRange
from vibrogym.envs.linear_spec import (LinearPlantSpec, NoiseSpec, PlantParameter,
                                       RewardWeights, Scoring, Signal)
from vibrogym.envs.spec_core import LinearSpecCore
from vibrogym.plants.linear import LinearModel

M1, K1, K2, BETA, FORCE_LIMIT_N = 1.0, 1000.0, 500.0, 1e-3, 20.0
MASS2_RANGE_KG = (0.2, 2.0)
SCENARIOS = {
    "impulse": {"excitation": {"kind": "impulse", "time": 0.05, "amplitude": 0.05}},
    "random": {"excitation": {"kind": "random", "std": 0.5, "cutoff_hz": 20.0}},
    "mass_change": {"mass_changes": [{"time": 0.5, "mass2": 1.5}],
                    "excitation": {"kind": "impulse", "time": 0.05, "amplitude": 0.05}},
}


@dataclass(frozen=True)
class TwoMassConfig(EnvConfig):
    """Keyword arguments of ``vibrogym/TwoMassTest-v0``."""

    ENV: ClassVar[str] = "TwoMassTest-v0"
    ALIASES: ClassVar[dict[str, str]] = {"sensor_noise_m": "sensor_noise_std"}

    mass2: float = param(0.5, "number", "nominal mass 2", "kg", *MASS2_RANGE_KG)
    control_rate_hz: float = param(200.0, "number", "control rate", "Hz", 50.0, 5000.0)
    episode_length_s: float = param(2.0, "number", "episode length", "s", one_step, 3600.0)
    sensor_noise_std: float = param(1e-5, "number", "sensor noise", "m", 0.0, 1.0)
    deflection_ref: float = param(0.001, "number", "x2 of unit cost", "m", 1e-9, 1.0)
    control_weight: float = param(1.0, "number", "factor on the control cost", "", 0.0, 1e6)
    obs_window: int = param(1, "integer", "observations stacked per step", "", 1, 64)
    obs_actions: bool = param(False, "bool", "append the applied actions")
    expose_state: bool = param(False, "bool", "add the state to info")
    scenario: Any = param("impulse", "downstream", "default scenario")
    observation: str = param("sensors", "downstream", "observation mode")
    dtype: str = param("float64", "downstream", "precision of the simulation")


def model(c, values=None, mass2=None) -> LinearModel:
    """``[x1, x2, v1, v2]``; input force on m1 (N), disturbance force on m2 (N); outputs
    ``[x2, x1]`` (m)."""
    m2 = (values or {}).get("mass2", c.mass2) if mass2 is None else mass2
    Minv = np.diag([1 / M1, 1 / m2])
    K = np.array([[K1 + K2, -K2], [-K2, K2]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ K, -BETA * Minv @ K]])
    B = np.vstack([np.zeros((2, 1)), Minv @ [[1.0], [0.0]]])
    E = np.vstack([np.zeros((2, 1)), Minv @ [[0.0], [1.0]]])
    C = np.array([[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    return LinearModel(A, B, C, E=E, input_names=("force",), disturbance_names=("force2",),
                       output_names=("x2", "x1"))


def design_model(c, mass2: float | None = None) -> LinearModel:
    """The model itself at ``mass2`` (default the nominal), the sensor ``x2`` only."""
    return model(c, mass2=mass2).output_subset([0])


SPEC = LinearPlantSpec(
    env=TwoMassConfig.ENV, config_class=TwoMassConfig, model=model,
    actuator_limit=(FORCE_LIMIT_N,), measured=1, sensor_scale=(2.0**-7,),
    noise=NoiseSpec("sensor_noise_m", 1.0, "m", design_disturbance_std=(0.1,),
                    design_sensor_std=(1e-4,)),
    reward=lambda c: RewardWeights((0,), np.array([[1 / c.deflection_ref**2]]),
                                   np.array([[c.control_weight / FORCE_LIMIT_N**2]])),
    parameters=(PlantParameter("mass2", *MASS2_RANGE_KG, "kg", changeable=True),),
    changes="mass_changes", scenarios=SCENARIOS,
    max_amplitude={"impulse": 1.0, "initial_deflection": 0.05, "random": 10.0},
    info=(Signal("force", "u", 0), Signal("x2_true", "y", 0), Signal("x1_true", "y", 1)),
    command_key="force",
    scoring=Scoring(keys=("x2_true",), names=("x2",), units=("m",), command_names=("force",)),
    mode_freqs_hz=lambda c, entry: entry.continuous.natural_frequencies()[0] / (2 * np.pi),
    design_model=design_model,
    design_prior=DesignPrior(ranges=(PriorRange("mass2", *MASS2_RANGE_KG, "kg"),),
                             n_candidates=5, n_grid=4))


class TwoMassCore(LinearSpecCore):
    spec = SPEC


class TwoMassEnv(CoreEnv):
    __doc__ = __doc__
    core_class = TwoMassCore


class TwoMassVectorEnv(CoreVectorEnv):
    core_class = TwoMassCore
'''


def _entry() -> catalog.EnvEntry:
    return catalog.EnvEntry(
        id=ENV_ID,
        entry_point=f"{MODULE}:TwoMassEnv",
        vector_entry_point=f"{MODULE}:TwoMassVectorEnv",
        families=("structure",),
        linear=True,
        sensor_noise_kwarg="sensor_noise_m",
        doc="docs/contributing.md",
        plant=MODULE,
        tests=("tests/test_linear_spec.py",),
    )


@pytest.fixture
def two_mass(tmp_path, monkeypatch):
    """The spec module in a temporary directory on ``sys.path``, registered under a temporary
    id for the test (the module, the path and every registration are removed afterwards)."""
    (tmp_path / f"{MODULE}.py").write_text(textwrap.dedent(SPEC_SOURCE))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, MODULE, raising=False)
    module = __import__(MODULE)
    monkeypatch.setitem(sys.modules, MODULE, module)  # removed again by monkeypatch
    with catalog.temporary(_entry()):
        yield module
    assert ENV_ID not in gym.registry and ENV_ID not in catalog.env_ids()


def _mass_stiffness(m2=M2):
    return np.diag([M1, m2]), np.array([[K1 + K2, -K2], [-K2, K2]])


def test_natural_frequencies_are_the_closed_form(two_mass):
    """The scores' mode frequencies equal ``sqrt(eig(M^-1 K)) / 2 pi`` computed here with numpy
    (stiffness-proportional damping keeps the undamped modes: ``|p| = omega``); tolerance
    1e-9 relative: the poles of the 4x4 state matrix against the 2x2 eigenproblem, both
    well conditioned (frequencies 3.56 and 7.12 Hz), agree to about 1e-14."""
    env = gym.make(ENV_ID)
    for m2, options in ((M2, None), (1.5, {"name": "mass_change"})):
        env.reset(seed=0, options=options)
        for _ in range(120):  # past the change at 0.5 s
            env.step(np.zeros(1))
        M, K = _mass_stiffness(m2)
        expected = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)) / (2 * np.pi)
        np.testing.assert_allclose(
            env.unwrapped.evaluation_hints().mode_freqs_hz, expected, rtol=1e-9
        )
        if m2 == M2:  # the nominal plant's closed form: omega^2 = 500 and 2000 (rad/s)^2
            np.testing.assert_allclose(expected, np.sqrt([500.0, 2000.0]) / (2 * np.pi), rtol=1e-12)


def test_make_checks_and_mass_change(two_mass):
    env = gym.make(ENV_ID, expose_state=True, sensor_noise_m=0.0)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1, options={"name": "mass_change"})
    assert obs.shape == (1,) and info["mass2"] == 0.5
    states, masses = [], []
    for _ in range(150):
        _, _, terminated, truncated, info = env.step(np.array([0.1]))
        states.append(info["state"])
        masses.append(info["mass2"])
    assert not terminated and not truncated
    # the change acts at the end of the step that starts at t = 0.5 s - dt (step 99)
    assert masses[98] == 0.5 and masses[99] == 1.5
    # physical coordinates: the state is carried over unchanged (the default carry_state)
    np.testing.assert_array_equal(env.unwrapped.oracle_state_map({}, {"mass2": 1.5}), np.eye(4))
    steps = np.abs(np.diff(np.array(states), axis=0))
    assert steps[98].max() < 3 * steps[90:97].max()  # no jump at the change
    assert env.render() is None  # no render_mode
    frame = gym.make(ENV_ID, render_mode="rgb_array")
    frame.reset(seed=0)
    assert frame.render().shape[2] == 3


def test_make_vec_copies_equal_the_single_env(two_mass):
    """Copy ``i`` of ``make_vec`` seeded ``s`` is the single env seeded ``s + i`` (random
    force and sensor noise consume the per-copy streams; equal to rounding: the single env
    may run the compiled kernel)."""
    vec = gym.make_vec(
        ENV_ID,
        num_envs=3,
        vectorization_mode="vector_entry_point",
        scenario="random",
        episode_length_s=0.5,
    )
    actions = np.random.default_rng(0).uniform(-1.2, 1.2, (130, 3, 1))
    obs, _ = vec.reset(seed=7)
    out = [obs]
    for a in actions:
        out.append(vec.step(a)[0])
    out = np.array(out)
    for i in range(3):
        env = gym.make(ENV_ID, scenario="random", episode_length_s=0.5)
        single = [env.reset(seed=7 + i)[0]]
        for a in actions[:100, i]:
            single.append(env.step(a)[0])
        np.testing.assert_allclose(np.array(single), out[:101, i], rtol=1e-9, atol=1e-12)
    assert np.all(np.isfinite(out))  # across the autoreset at step 100


def test_lqg_and_equal_prior_lqg_on_its_design_interface(two_mass):
    """The structure family's baselines apply to the temporary entry. The LQG designed from
    the design interface stabilises the simulation model (spectral radius < 1) and damps
    the impulse; the equal-prior LQG grids the declared mass range and is stable at every
    mass of it."""
    env = gym.make(ENV_ID)
    assert {"lqg", "lqg_robust", "mpc"} <= set(baselines.available(env))
    lqg = baselines.make("lqg", env)
    radius = spectral_radius(env.unwrapped.oracle_model().sampled(), lqg.inner)
    assert radius < 1.0
    free = vibrogym.rollout(env, baselines.make("open_loop", env), seed=0)
    closed = vibrogym.rollout(env, lqg, seed=0)
    assert closed.episode_return > 0.5 * free.episode_return  # less than half the cost
    robust = baselines.make("lqg_robust", env)
    assert 0.2 <= robust.design_mass2 <= 2.0 and robust.cost_ratios.shape == (5, 4)
    for m2 in np.linspace(0.2, 2.0, 7):
        plant = env.unwrapped.oracle_model(mass2=float(m2)).sampled()
        assert spectral_radius(plant, robust.inner) < 1.0, m2


def suite_dict_entry() -> dict:
    """The one suite entry of the throwaway plant: its impulse, the LQG, seed 0, 2 s."""
    return {
        "env": ENV_ID,
        "scenarios": {"impulse": {"options": {"name": "impulse"}}},
        "controllers": ["lqg"],
        "seeds": [0],
        "episode_length_s": 2.0,
    }


def test_one_job_suite_through_the_runner(two_mass):
    suite = suites.suite_from_dict({"jobs": [suite_dict_entry()]}, "two_mass", env_ids=None)
    (job,) = suites.expand(suite)
    metrics, series, _ = runner.run_job(job, save_series=True)
    assert metrics["n_steps"] == 400 and np.isfinite(metrics["return"])
    assert metrics["mode1_attenuation_db_x2"] > 3.0  # the LQG damps the first mode
    assert series["outputs"].shape == (400, 1)
    # and batched: two seeds as the copies of one native vector env, as bench plays them
    (job0, job1) = suites.expand(
        suites.suite_from_dict(
            {"jobs": [{**suite_dict_entry(), "seeds": [0, 1]}]}, "two_mass", env_ids=None
        )
    )
    (m0, _, _), (m1, _, _) = batched.run_batch([job0, job1])
    assert m0["return"] == pytest.approx(metrics["return"], rel=1e-9)
    assert m1["n_steps"] == 400 and m1["return"] != m0["return"]


def test_temporary_registration_is_refused_twice_and_undone(two_mass):
    with pytest.raises(ParameterError, match="already registered"):
        with catalog.temporary(_entry()):
            pass
    assert catalog.entry(ENV_ID).plant == MODULE  # the first registration is intact
    with pytest.raises(ParameterError, match="already registered"):
        with catalog.temporary(catalog.entry("vibrogym/InvertedL-v1")):
            pass


def test_nothing_stays_registered():
    assert ENV_ID not in gym.registry
    with pytest.raises(ParameterError):
        catalog.entry(ENV_ID)
    assert "lqg" not in baselines.available(ENV_ID)


def test_a_spec_that_does_not_fit_its_config_is_refused_by_name(two_mass):
    from dataclasses import replace

    from vibrogym.envs.linear_spec import PlantParameter

    with pytest.raises(ParameterError, match=r"TwoMassConfig lacks the fields \['mass3'\]"):
        replace(two_mass.SPEC, parameters=(PlantParameter("mass3", 0.1, 1.0, "kg"),))
    with pytest.raises(ParameterError, match="give both or neither"):
        replace(two_mass.SPEC, changes=None)
    with pytest.raises(ParameterError, match="command_key = 'voltage' is not a 'u' signal"):
        replace(two_mass.SPEC, command_key="voltage")
