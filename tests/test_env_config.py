"""The frozen env configs (:mod:`vibrogym.envs.config`): one per registered env, every field
validated with the field, value and range named, shared names with the old keywords as
aliases giving bit-identical episodes (where the catalog declares an old keyword)."""

import dataclasses
import importlib
import pickle
import re

import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401  (registers the envs)
from catalog_cases import IDS
from catalog_cases import config_class as _config_class
from vibrogym.envs import catalog
from vibrogym.envs.config import EnvConfig
from vibrogym.errors import OptionError, ParameterError

#: The envs whose catalog entry declares an old sensor-noise keyword.
WITH_ALIAS = [e.id for e in catalog.ENVS if e.sensor_noise_kwarg is not None]


def _episode(env_id, **kwargs):
    env = gym.make(env_id, episode_length_s=0.2, **kwargs)
    obs, _ = env.reset(seed=3)
    out, rng = [obs], np.random.default_rng(0)
    for _ in range(20):
        obs, r, *_ = env.step(rng.uniform(-0.5, 0.5, env.action_space.shape))
        out.append(np.append(obs, r))
    return np.concatenate([np.ravel(o) for o in out])


@pytest.mark.parametrize("env_id", IDS)
def test_the_core_keeps_its_frozen_config(env_id):
    cls = _config_class(env_id)
    assert issubclass(cls, EnvConfig) and cls.ENV == env_id.split("/")[1]
    core = gym.make(env_id, obs_window=2).unwrapped.core
    assert type(core.config) is cls and core.config.obs_window == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        core.config.obs_window = 3
    assert pickle.loads(pickle.dumps(core.config)) == core.config
    assert core.config == cls.from_kwargs(obs_window=2)
    assert core.sensor_noise_std == core.config.sensor_noise_std  # the design interface's value


@pytest.mark.parametrize("env_id", IDS)
def test_every_field_is_documented_and_checked_against_its_range(env_id):
    cls = _config_class(env_id)
    doc = importlib.import_module(catalog.entry(env_id).entry_point.split(":")[0]).__doc__
    for f in dataclasses.fields(cls):
        m = f.metadata
        assert m["doc"] and f"``{f.name}``" in doc, f.name  # the env docstring names it
        if m["kind"] not in ("number", "integer") or callable(m["high"]) or callable(m["low"]):
            continue
        low, high = m["low"], m["high"]
        assert getattr(cls.from_kwargs(**{f.name: low}), f.name) == low  # bounds included
        bad = high + max(abs(high), 1) if m["kind"] == "number" else high + 1
        unit = f" {m['unit']}" if m["unit"] else ""
        expected = (
            f"{f.name} = {bad!r}{unit} is outside the allowed range [{low:g}, {high:g}]{unit}"
        )
        with pytest.raises(ParameterError, match="^" + re.escape(expected) + "$"):
            cls.from_kwargs(**{f.name: bad})
        with pytest.raises(ParameterError, match=f"^{f.name}"):
            cls.from_kwargs(**{f.name: "1"})  # strings are not numbers
    with pytest.raises(OptionError, match="unknown key.*'sensor_noize'"):
        cls.from_kwargs(sensor_noize=0.1)
    with pytest.raises(TypeError):  # what an unknown keyword of a Python function raises
        gym.make(env_id, sensor_noize=0.1)


def test_ranges_that_depend_on_another_field():
    cls = _config_class("vibrogym/InvertedL-v1")
    assert cls.from_kwargs(sim_modes=4, design_modes=4).design_modes == 4
    with pytest.raises(
        ParameterError, match=r"design_modes = 5 is outside the allowed range \[1, 4\]"
    ):
        cls.from_kwargs(sim_modes=4, design_modes=5)
    with pytest.raises(
        ParameterError,
        match=r"episode_length_s = 0.001 s is outside the allowed "
        r"range \[0.005, 3600\] s",
    ):
        cls.from_kwargs(control_rate_hz=200.0, episode_length_s=0.001)
    amb = _config_class("vibrogym/AMBSpindle-v1")
    assert amb.from_kwargs().substeps is None and amb.from_kwargs(substeps=3).substeps == 3
    with pytest.raises(
        ParameterError, match=r"substeps = 65 is outside the allowed range \[1, 64\]"
    ):
        amb.from_kwargs(substeps=65)
    with pytest.raises(OptionError, match=r"plant: unknown key\(s\) \['mass'\]"):
        amb.from_kwargs(plant={"mass": 1.0})


@pytest.mark.parametrize("env_id", IDS)
def test_aliases_are_the_declared_old_keyword_only(env_id):
    """A config's aliases are the old sensor-noise keyword its catalog entry declares, or
    none (a new plant has the shared names only)."""
    old = catalog.entry(env_id).sensor_noise_kwarg
    assert _config_class(env_id).ALIASES == ({} if old is None else {old: "sensor_noise_std"})


@pytest.mark.parametrize("env_id", WITH_ALIAS)
def test_sensor_noise_has_one_name_and_the_old_one_as_alias(env_id):
    """``sensor_noise_std`` and the plant's old keyword (the catalog's ``sensor_noise_kwarg``)
    are the same field: same config, bit-identical episodes; both at once are refused."""
    old = catalog.entry(env_id).sensor_noise_kwarg
    cls = _config_class(env_id)
    default = next(f.default for f in dataclasses.fields(cls) if f.name == "sensor_noise_std")
    value = 2.0 * default  # inside the range, and not the default
    assert cls.from_kwargs(**{old: value}) == cls.from_kwargs(sensor_noise_std=value)
    np.testing.assert_array_equal(
        _episode(env_id, **{old: value}), _episode(env_id, sensor_noise_std=value)
    )
    assert not np.array_equal(_episode(env_id, **{old: value}), _episode(env_id))  # it matters
    with pytest.raises(OptionError, match="name the same field"):
        cls.from_kwargs(**{old: value, "sensor_noise_std": value})
    with pytest.raises(ParameterError, match=rf"^{old} = -1\.0 "):  # the caller's own keyword
        gym.make(env_id, **{old: -1.0})
    with pytest.raises(ParameterError, match=r"^sensor_noise_std = -1\.0 "):
        gym.make(env_id, sensor_noise_std=-1.0)
