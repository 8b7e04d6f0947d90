"""The env registry (:mod:`vibrogym.envs.catalog`): every registered env provides what a
plant must provide, and every env-id list of the package derives from the registry."""

import ast
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import load_env_creator

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym import baselines
from vibrogym.envs import ENV_IDS, catalog
from vibrogym.envs.config import EnvConfig
from vibrogym.envs.contracts import DesignPrior, EvaluationHints
from vibrogym.envs.stacked import StackedLinearCore
from vibrogym.errors import ParameterError
from vibrogym.evaluation import suites
from vibrogym.tasks import available_tasks, load_task

ROOT = Path(__file__).resolve().parents[1]
IDS = [e.id for e in catalog.ENVS]


def test_registration_and_lists_derive_from_the_registry():
    assert list(ENV_IDS) == IDS
    assert all(env_id in gym.registry for env_id in IDS)
    assert suites.KNOWN_ENV_IDS == tuple(IDS)
    assert len(set(IDS)) == len(IDS)
    with pytest.raises(ParameterError, match="env_id = 'vibrogym/Nope-v1' is not one of"):
        catalog.entry("vibrogym/Nope-v1")
    with pytest.raises(ParameterError, match="family = 'rotor' is not one of"):
        catalog.env_ids("rotor")
    assert [catalog.id_of(e.name) for e in catalog.ENVS] == IDS
    with pytest.raises(ParameterError, match="env name = 'Beam' is not one of"):
        catalog.id_of("Beam")


def test_every_baseline_applies_to_registered_envs_only():
    for name, spec in baselines.describe().items():
        if spec.env_ids is not None:
            assert set(spec.env_ids) <= set(IDS), name
            # declared by family: exactly the envs of some family
            assert any(set(spec.env_ids) == set(catalog.env_ids(f)) for f in catalog.FAMILIES), name


@pytest.mark.parametrize("env_id", IDS)
def test_registered_env_provides_what_a_plant_must(env_id):
    e = catalog.entry(env_id)
    assert e.families and set(e.families) <= set(catalog.FAMILIES)
    # files: the doc page names the id, the tests exist, the plant imports
    doc = ROOT / e.doc
    assert doc.is_file() and env_id in doc.read_text(), e.doc
    for t in e.tests:
        assert (ROOT / t).is_file(), t
    __import__(e.plant)
    # the vector class is the declared one; linearity matches the core
    vec = load_env_creator(e.vector_entry_point)
    assert e.linear == issubclass(vec.core_class, StackedLinearCore)
    # one env module (place 2 of docs/contributing.md): both entry points, the core and its
    # frozen config live in it
    module = e.entry_point.split(":")[0]
    assert e.vector_entry_point.split(":")[0] == module
    assert load_env_creator(e.entry_point).core_class is vec.core_class
    assert vec.core_class.__module__ == module
    config = vec.core_class.config_class
    assert issubclass(config, EnvConfig) and config.__module__ == module
    if e.sensor_noise_kwarg is not None:  # a declared old keyword stays accepted
        assert config.ALIASES[e.sensor_noise_kwarg] == "sensor_noise_std"
    # the design interface
    noise_std = 2.5e-6  # inside every plant's range (V, microstrain, m)
    env = gym.make(env_id, sensor_noise_std=noise_std)
    u = env.unwrapped
    assert u.sensor_noise_std == noise_std
    assert u.dt > 0 and np.all(np.asarray(u.action_scale) > 0)
    model = u.design_model()
    Q, R = u.cost_weights()
    assert Q.shape[0] == Q.shape[1] and R.shape == (model.B.shape[1],) * 2
    noise = u.design_noise()
    assert set(noise) == {"disturbance_std", "sensor_std", "W", "V"}
    assert noise["sensor_std"].shape == (model.C.shape[0],)
    assert (
        noise["W"].shape == (model.E.shape[1],) * 2 and noise["V"].shape == (model.C.shape[0],) * 2
    )
    assert isinstance(u.design_parameters(), dict)
    hints = u.evaluation_hints()
    assert isinstance(hints, EvaluationHints)
    assert hints.command_limit.shape == (model.B.shape[1],)
    assert len(hints.output_names) == len(hints.output_units)
    prior = u.design_prior()
    assert prior is None or isinstance(prior, DesignPrior)
    # the public accessors of what code outside envs/ once read from the core
    assert isinstance(u.config, config) and u.config.sensor_noise_std == noise_std
    assert u.episode_steps == u.core.episode_steps
    # at least one designed baseline besides the open loop
    assert set(baselines.available(env)) - {"open_loop"}
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_the_torch_backend_gives_the_env_the_catalog_names(env_id):
    """``backend="torch"`` gives the entry's own torch env where it names one (the AMB),
    else the generic linear one, which refuses a nonlinear env."""
    pytest.importorskip("torch")
    from vibrogym.envs.torch_backend import TorchVectorEnv

    e = catalog.entry(env_id)
    want = (
        TorchVectorEnv
        if e.torch_vector_entry_point is None
        else load_env_creator(e.torch_vector_entry_point)
    )
    assert issubclass(want, TorchVectorEnv)
    venv = gym.make_vec(
        env_id, num_envs=2, vectorization_mode="vector_entry_point", backend="torch"
    )
    assert type(venv.unwrapped) is want
    venv.close()


def test_declared_tasks_are_the_bundled_tasks():
    declared = {t: e.id for e in catalog.ENVS for t in e.tasks}
    bundled = {name: load_task(name).env_id for name in available_tasks()}
    assert declared == bundled


def test_bundled_suites_name_registered_envs():
    for path in sorted(suites.SUITES_DIR.glob("*.yaml")):
        suite = suites.load_suite(path)  # checks env ids against KNOWN_ENV_IDS
        assert {entry.env_id for entry in suite.entries} <= set(IDS), path.name


def _string_constants(tree):
    """The string constants of a module that are not docstrings."""
    docs = {
        id(n.body[0].value)
        for n in ast.walk(tree)
        if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
        and n.body
        and isinstance(n.body[0], ast.Expr)
        and isinstance(n.body[0].value, ast.Constant)
    }
    return [
        n.value
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs
    ]


def test_no_env_id_list_outside_the_registry():
    """Adding a plant touches five places (docs/contributing.md) only if no module keeps its
    own list of env ids: outside the catalog a module's code (docstrings aside) may name
    one env (a study of that env, a help example), never several; the benchmarks too."""
    pattern = re.compile("|".join(map(re.escape, IDS)))
    lists = {}
    for path in sorted([*(ROOT / "vibrogym").rglob("*.py"), *(ROOT / "benchmarks").glob("*.py")]):
        named = {
            m
            for text in _string_constants(ast.parse(path.read_text()))
            for m in pattern.findall(text)
        }
        if len(named) > 1:
            lists[str(path.relative_to(ROOT))] = sorted(named)
    # the one exception: a study whose per-env settings (baseline, training scenario) are
    # its subject; a new env is simply not in that study
    assert lists == {
        "vibrogym/envs/catalog.py": sorted(IDS),
        "benchmarks/obs_window_fit.py": sorted(IDS),
    }
