"""Bad env input is refused with a named error, never reinterpreted.

Every case of issue #14 (config values of the wrong type, garbage actions, malformed
``reset`` arguments, stepping after the episode ended), tried on each of the three envs
(single and native vector form). A case passes when the env raises one of the project's
error classes (:mod:`vibrogym.errors`; unknown keys: ``TypeError`` as for unknown keyword
arguments) whose message names the field; a raw Python error (``AttributeError``,
``KeyError`` ...) or a silently accepted value fails it. ``test_summary`` prints the
counts (tried / refused clearly / accepted or raw).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401
from vibrogym.errors import ActionError, EnvStateError, ParameterError, ShapeError

ENVS = ("vibrogym/InvertedL-v1", "vibrogym/ViscoelasticBeam-v1", "vibrogym/AMBSpindle-v1")
SHORT = {"episode_length_s": 0.05}
CLEAR = (ParameterError, ActionError, ShapeError, EnvStateError, TypeError)

#: (case id, config kwargs, field named in the message) -- gym.make(...) must refuse.
CONFIGS = [
    ("expose_state=no", {"expose_state": "no"}, "expose_state"),
    ("expose_state=1", {"expose_state": 1}, "expose_state"),
    ("expose_state=None", {"expose_state": None}, "expose_state"),
    ("obs_window=2.5", {"obs_window": 2.5}, "obs_window"),
    ("obs_window=True", {"obs_window": True}, "obs_window"),
    ("obs_window='3'", {"obs_window": "3"}, "obs_window"),
    ("episode_length_s='x'", {"episode_length_s": "x"}, "episode_length_s"),
    ("episode_length_s=nan", {"episode_length_s": float("nan")}, "episode_length_s"),
    ("scenario=5", {"scenario": 5}, "scenario"),
    ("scenario=[1]", {"scenario": [1]}, "scenario"),
    ("unknown kwarg", {"no_such_option": 1}, "no_such_option"),
]
ENV_CONFIGS = {
    "vibrogym/InvertedL-v1": [
        ("sim_modes=2.7", {"sim_modes": 2.7}, "sim_modes"),
        ("sim_modes='6'", {"sim_modes": "6"}, "sim_modes"),
        ("design_modes=1.5", {"design_modes": 1.5}, "design_modes"),
        ("obs_actions='yes'", {"obs_actions": "yes"}, "obs_actions"),
        ("obs_actions=1", {"obs_actions": 1}, "obs_actions"),
        ("obs_actions with state", {"obs_actions": True, "observation": "state"}, "obs_actions"),
    ],
    "vibrogym/ViscoelasticBeam-v1": [
        ("obs_actions='yes'", {"obs_actions": "yes"}, "obs_actions"),
        ("obs_actions=None", {"obs_actions": None}, "obs_actions"),
        ("obs_actions with state", {"obs_actions": True, "observation": "state"}, "obs_actions"),
    ],
    "vibrogym/AMBSpindle-v1": [
        ("internal_controller=no", {"internal_controller": "no"}, "internal_controller"),
        ("internal_controller=0", {"internal_controller": 0}, "internal_controller"),
        ("substeps=2.5", {"substeps": 2.5}, "substeps"),
        ("substeps=True", {"substeps": True}, "substeps"),
        ("plant=5", {"plant": 5}, "plant"),
        ("plant=[1]", {"plant": [1, 2]}, "plant"),
        ("plant='x'", {"plant": "x"}, "plant"),
        ("obs_speed='yes'", {"obs_speed": "yes"}, "obs_speed"),
        ("obs_speed=1", {"obs_speed": 1}, "obs_speed"),
        ("obs_actions on the AMB", {"obs_actions": True}, "obs_actions"),
    ],
}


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
    ("impulse without amplitude", {"options": {"excitation": {"kind": "impulse", "time": 0.01}}},
     "amplitude"),
    ("impulse amplitude='x'", {"options": {"excitation": {"kind": "impulse", "time": 0.01,
                                                          "amplitude": "x"}}}, "amplitude"),
    ("impulse amplitude=True", {"options": {"excitation": {"kind": "impulse", "time": 0.01,
                                                           "amplitude": True}}}, "amplitude"),
    ("deflection without amplitude", {"options": {"excitation": {"kind": "initial_deflection"}}},
     "amplitude"),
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
    for env_id in ENVS:
        short = env_id.split("/")[1]
        for case, kw, field in CONFIGS + ENV_CONFIGS[env_id]:
            yield f"{short} make {case}", env_id, "make", kw, field
        for case, kw, field in RESETS:
            if short == "AMBSpindle-v1" and "excitation" in str(kw.get("options")):
                field = "excitation"  # the AMB has no excitation key: unknown key, named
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
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point",
                     **SHORT).reset(**arg)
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


def test_good_input_still_works():
    """The refusals above do not reject what is allowed (ints for floats, numpy ints,
    a float32 or list action, seeds as numpy ints, a named scenario)."""
    for env_id in ENVS:
        env = gym.make(env_id, episode_length_s=np.float64(0.05), obs_window=np.int64(2),
                       expose_state=np.bool_(True))
        obs, info = env.reset(seed=np.int64(3), options={"name": next(iter(
            type(env.unwrapped).__module__ and _scenario_names(env)))})
        assert "state" in info
        n = env.action_space.shape[0]
        env.step([0.1] * n)
        env.step(np.zeros(n, np.float32))
        env.step(np.zeros(n, np.int64))
        venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **SHORT)
        venv.reset(seed=[1, np.int64(2)])
        venv.step(np.zeros((2, n)))
    amb = gym.make("vibrogym/AMBSpindle-v1", internal_controller=False, substeps=np.int32(4),
                   plant={}, **SHORT)
    amb.reset(seed=0)
    inv = gym.make("vibrogym/InvertedL-v1", sim_modes=np.int64(4), **SHORT)
    inv.reset(seed=0, options={"excitation": {"kind": "impulse", "time": 0.01,
                                              "amplitude": 1e-3}})


def _scenario_names(env):
    import importlib

    return importlib.import_module(type(env.unwrapped).__module__).SCENARIOS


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
        print(f"\nfuzz inputs: {tried} tried, {clear} refused clearly, {accepted} accepted, "
              f"{tried - clear - accepted} raw or unclear errors")
    assert tried == len(CASES) and clear == tried, {k: v for k, v in RESULTS.items()
                                                    if v != "clear"}
