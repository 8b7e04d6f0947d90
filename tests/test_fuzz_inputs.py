"""Bad env input is refused with a named error, never reinterpreted.

Every case of issue #14 (config values of the wrong type, garbage actions, malformed
``reset`` arguments, stepping after the episode ended), tried on every registered env of
:mod:`vibrogym.envs.catalog` (single and native vector form). The config cases of an env
come from its frozen config (:mod:`vibrogym.envs.config`): each field gets the wrong-typed
values of its declared kind, and the keywords of the other envs' configs that it lacks
are refused as unknown; so a new plant is fuzzed on every keyword it declares. A case
passes when the env raises one of the project's error classes (:mod:`vibrogym.errors`;
unknown keys: ``TypeError`` as for unknown keyword arguments) whose message names the
field; a raw Python error (``AttributeError``, ``KeyError`` ...) or a silently accepted
value fails it. ``test_summary`` prints the counts (tried / refused clearly / accepted or
raw).
"""

from __future__ import annotations

import dataclasses
import importlib

import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401
from catalog_cases import IDS, config_class
from vibrogym.errors import ActionError, EnvStateError, OptionError, ParameterError, ShapeError

SHORT = {"episode_length_s": 0.05}
CLEAR = (ParameterError, ActionError, ShapeError, EnvStateError, TypeError)

#: (case id, config kwargs, field named in the message) -- gym.make(...) must refuse, on
#: every env: the downstream-checked scenario and an unknown keyword.
CONFIGS = [
    ("scenario=5", {"scenario": 5}, "scenario"),
    ("scenario=[1]", {"scenario": [1]}, "scenario"),
    ("unknown kwarg", {"no_such_option": 1}, "no_such_option"),
]
#: Wrong-typed values per field kind of :func:`vibrogym.envs.config.param`.
BAD_BY_KIND = {
    "bool": [("no", "'no'"), (1, "1"), (None, "None")],
    "integer": [(2.5, "2.5"), (True, "True"), ("3", "'3'")],
    "optional_integer": [(2.5, "2.5"), (True, "True")],
    "number": [("x", "'x'"), (float("nan"), "nan")],
    "choice": [(5, "5"), ("no_such_choice", "'no_such_choice'")],
    "plant": [(5, "5"), ([1, 2], "[1, 2]"), ("x", "'x'")],
}


def _fields(env_id):
    return {f.name: f for f in dataclasses.fields(config_class(env_id))}


def config_cases(env_id):
    """(case id, kwargs, field) of ``env_id``'s config: the wrong types of each field's kind,
    ``obs_actions`` with the state observation where the env has both, and every keyword of
    another env that this one lacks (unknown here: refused, named)."""
    own = _fields(env_id)
    for name, f in own.items():
        for value, text in BAD_BY_KIND.get(f.metadata["kind"], ()):
            yield f"{name}={text}", {name: value}, name
    if "obs_actions" in own:
        yield "obs_actions with state", {"obs_actions": True, "observation": "state"}, "obs_actions"
    others = sorted(
        {name for other in IDS if other != env_id for name in _fields(other)} - set(own)
    )
    for name in others:
        yield f"{name} (another env's keyword)", {name: True}, name


def _takes_excitation(env_id) -> bool:
    """Whether the env's scenarios have an ``excitation`` key (an empty list: no events)."""
    try:
        gym.make(env_id, **SHORT).reset(options={"excitation": []})
    except OptionError as exc:
        assert "excitation" in str(exc)
        return False
    return True


def bad_actions(shape):
    """(case id, action, field): actions that must raise ActionError/ShapeError."""
    n = int(np.prod(shape))
    ones = [0.5] * n
    return [
        ("strings", ["0.5"] * n, "action"),
        ("bool scalar", True, "action"),
        ("bool array", np.ones(shape, dtype=bool), "action"),
        ("complex", np.full(shape, 0.5 + 0.5j), "action"),
        ("complex real", np.full(shape, 0.5 + 0j), "action"),
        ("dict", {"a": 0.5}, "action"),
        ("ragged", [ones, ones + [0.5]], "action"),
        ("None", None, "action"),
        ("object", object(), "action"),
        ("nan", np.full(shape, np.nan), "action"),
        ("inf", np.full(shape, np.inf), "action"),
        ("wrong shape", np.zeros(n + 1), "action"),
        ("string scalar", "0.5", "action"),
        ("bytes", b"\x00" * n, "action"),
    ]


#: (case id, reset kwargs, field): reset(...) must refuse.
RESETS = [
    ("options=[1,2]", {"options": [1, 2]}, "options"),
    ("options='impulse'", {"options": "impulse"}, "options"),
    ("options=5", {"options": 5}, "options"),
    ("options name=5", {"options": {"name": 5}}, "name"),
    ("options name=[x]", {"options": {"name": ["impulse"]}}, "name"),
    ("unknown option", {"options": {"bogus": 1}}, "bogus"),
    ("excitation='impulse'", {"options": {"excitation": "impulse"}}, "excitation"),
    (
        "impulse without amplitude",
        {"options": {"excitation": {"kind": "impulse", "time": 0.01}}},
        "amplitude",
    ),
    (
        "impulse amplitude='x'",
        {"options": {"excitation": {"kind": "impulse", "time": 0.01, "amplitude": "x"}}},
        "amplitude",
    ),
    (
        "impulse amplitude=True",
        {"options": {"excitation": {"kind": "impulse", "time": 0.01, "amplitude": True}}},
        "amplitude",
    ),
    (
        "deflection without amplitude",
        {"options": {"excitation": {"kind": "initial_deflection"}}},
        "amplitude",
    ),
    ("seed=1.5", {"seed": 1.5}, "seed"),
    ("seed='1'", {"seed": "1"}, "seed"),
    ("seed=-1", {"seed": -1}, "seed"),
]
VECTOR_RESETS = [
    ("vector seed=1.5", {"seed": 1.5}, "seed"),
    ("vector seed=[1.5, 2]", {"seed": [1.5, 2]}, "seed"),
    ("vector seed=[1]", {"seed": [1]}, "seed"),
    ("vector seed='x'", {"seed": "x"}, "seed"),
    ("vector options=[1,2]", {"options": [1, 2]}, "options"),
    ("vector options='impulse'", {"options": "impulse"}, "options"),
    ("vector reset_mask=[1,0]", {"options": {"reset_mask": [1, 0]}}, "reset_mask"),
    ("vector reset_mask=[True]", {"options": {"reset_mask": [True]}}, "reset_mask"),
]

RESULTS: dict[str, str] = {}  # case id -> "clear" / "raw: ..." / "accepted"


def _classify(case: str, field: str, fn) -> str:
    try:
        fn()
    except CLEAR as exc:
        out = "clear" if field in str(exc) else f"unclear: {type(exc).__name__}: {exc}"
    except Exception as exc:  # noqa: BLE001  (what the test is looking for)
        out = f"raw: {type(exc).__name__}: {exc}"
    else:
        out = "accepted"
    RESULTS[case] = out
    return out


def _cases():
    for env_id in IDS:
        short = env_id.split("/")[1]
        for case, kw, field in CONFIGS + list(config_cases(env_id)):
            yield f"{short} make {case}", env_id, "make", kw, field
        excitation = _takes_excitation(env_id)
        for case, kw, field in RESETS:
            if not excitation and "excitation" in str(kw.get("options")):
                field = "excitation"  # no excitation key here: an unknown key, named
            yield f"{short} reset {case}", env_id, "reset", kw, field
        for case, kw, field in VECTOR_RESETS:
            yield f"{short} {case}", env_id, "vreset", kw, field
        shape = gym.make(env_id, **SHORT).action_space.shape
        for case, action, field in bad_actions(shape):
            yield f"{short} step {case}", env_id, "step", action, field
            yield f"{short} vector step {case}", env_id, "vstep", action, field
        yield f"{short} step after terminal", env_id, "after_end", None, "reset"
        yield f"{short} step before reset", env_id, "before_reset", None, "reset"


CASES = list(_cases())


def _attempt(env_id: str, what: str, arg) -> None:
    """Do the bad thing ``what`` with ``arg`` on a fresh env."""
    if what == "make":
        gym.make(env_id, **{**SHORT, **arg})
    elif what == "reset":
        gym.make(env_id, **SHORT).reset(**arg)
    elif what == "vreset":
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **SHORT).reset(
            **arg
        )
    elif what == "step":
        env = gym.make(env_id, **SHORT)
        env.reset(seed=0)
        env.step(arg)
    elif what == "vstep":
        env = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **SHORT)
        env.reset(seed=0)
        env.step(arg if not isinstance(arg, np.ndarray) else np.stack([arg, arg]))
    elif what == "after_end":
        env = gym.make(env_id, **SHORT)
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape, np.float32)
        for _ in range(10_000):
            _, _, terminated, truncated, _ = env.step(zero)
            if terminated or truncated:
                break
        else:
            raise AssertionError("the episode did not end")
        env.step(zero)
    elif what == "before_reset":
        env = gym.make(env_id, **SHORT).unwrapped
        env.step(np.zeros(env.action_space.shape, np.float32))


@pytest.mark.parametrize("case, env_id, what, arg, field", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused_clearly(case, env_id, what, arg, field):
    assert _classify(case, field, lambda: _attempt(env_id, what, arg)) == "clear"


def _numpy_defaults(env_id) -> dict:
    """Every field of ``env_id``'s config with a number, integer or bool kind, at its
    default but as a numpy scalar (np.float64 / np.int64 / np.bool_), plus an empty plant
    mapping: all of it allowed."""
    conv = {
        "number": np.float64,
        "integer": np.int64,
        "optional_integer": np.int32,
        "bool": np.bool_,
    }
    out = {}
    for name, f in _fields(env_id).items():
        kind = f.metadata["kind"]
        if kind == "plant":
            out[name] = {}
        elif kind in conv:  # an optional integer without default: its lowest value
            out[name] = conv[kind](f.metadata["low"] if f.default is None else f.default)
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_good_input_still_works(env_id):
    """The refusals above do not reject what is allowed (numpy scalars for every numeric
    and bool keyword, ints for floats, a float32 or list action, seeds as numpy ints, a named
    scenario)."""
    env = gym.make(env_id, **_numpy_defaults(env_id))
    env.reset(seed=0)
    env = gym.make(
        env_id,
        episode_length_s=np.float64(0.05),
        obs_window=np.int64(2),
        expose_state=np.bool_(True),
    )
    names = importlib.import_module(type(env.unwrapped).__module__).SCENARIOS
    obs, info = env.reset(seed=np.int64(3), options={"name": next(iter(names))})
    assert "state" in info
    n = env.action_space.shape[0]
    env.step([0.1] * n)
    env.step(np.zeros(n, np.float32))
    env.step(np.zeros(n, np.int64))
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **SHORT)
    venv.reset(seed=[1, np.int64(2)])
    venv.step(np.zeros((2, n)))
    if _takes_excitation(env_id):  # a valid excitation in the shared format is taken
        gym.make(env_id, **SHORT).reset(
            seed=0, options={"excitation": {"kind": "impulse", "time": 0.01, "amplitude": 1e-3}}
        )


def test_summary(capsys):
    """The counts for the issue note: every case (those not yet run by the parametrised
    test in this session are run here)."""
    for case, env_id, what, arg, field in CASES:
        if case not in RESULTS:
            _classify(case, field, lambda: _attempt(env_id, what, arg))
    tried = len(RESULTS)
    clear = sum(v == "clear" for v in RESULTS.values())
    accepted = sum(v == "accepted" for v in RESULTS.values())
    with capsys.disabled():
        print(
            f"\nfuzz inputs: {tried} tried, {clear} refused clearly, {accepted} accepted, "
            f"{tried - clear - accepted} raw or unclear errors"
        )
    assert tried == len(CASES) and clear == tried, {
        k: v for k, v in RESULTS.items() if v != "clear"
    }
