"""Learned agents: hyper-parameter parsing, the SB3 vector-env adapter, training, saved agents.

Tests needing torch / stable-baselines3 skip cleanly without them (``pytest.importorskip``).
Smoke trainings are a few thousand steps on tiny networks with 0.5 s episodes (seconds);
full training runs are marked ``slow`` (opt in with ``-m slow``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import vibrogym
from vibrogym.agents.hyperparams import (
    ALL_ALGOS,
    CONFIG_DIR,
    LinearSchedule,
    from_dict,
    load_config,
    parse_number,
    parse_schedule,
)
from vibrogym.envs import ENV_IDS
from vibrogym.errors import ParameterError
from vibrogym.tasks import load_task

ROOT = Path(__file__).resolve().parents[1]
ENV = "vibrogym/InvertedL-v1"
ALGOS = ("ppo", "sac", "td3", "recurrent_ppo")
#: Tiny settings: 0.5 s episodes (100 steps), 16-unit networks, short rollouts.
TINY = {
    "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "policy_kwargs": {"net_arch": [16]}},
    "recurrent_ppo": {
        "n_steps": 64,
        "batch_size": 128,
        "n_epochs": 2,
        "policy_kwargs": {"net_arch": [16], "lstm_hidden_size": 8},
    },
    "sac": {
        "learning_starts": 200,
        "batch_size": 64,
        "gradient_steps": 1,
        "buffer_size": 5000,
        "policy_kwargs": {"net_arch": [16]},
    },
    "td3": {
        "learning_starts": 200,
        "batch_size": 64,
        "gradient_steps": 1,
        "buffer_size": 5000,
        "policy_kwargs": {"net_arch": [16]},
    },
}
SHORT = {"episode_length_s": 0.5}
SMOKE_STEPS = 2000


def tiny_config(algo, n_timesteps=SMOKE_STEPS, n_envs=4):
    block = {
        **load_config(algo, ENV).to_dict(),
        **TINY[algo],
        "n_envs": n_envs,
        "n_timesteps": n_timesteps,
        "env_kwargs": SHORT,
    }
    return from_dict(algo, ENV, block)


@pytest.fixture(scope="module")
def sb3():
    return pytest.importorskip("stable_baselines3")


@pytest.fixture(scope="module")
def trained(sb3, tmp_path_factory):
    """One smoke training per algorithm (2000 steps), shared by the tests below."""
    pytest.importorskip("sb3_contrib")
    from vibrogym.agents.train import EvalSettings, train

    out = {}
    root = tmp_path_factory.mktemp("agents")
    for algo in ALGOS:
        out[algo] = train(
            tiny_config(algo),
            root / algo,
            seed=3,
            progress=False,
            checkpoint_freq=1000,
            eval_settings=EvalSettings(seed=7, freq=1000),
        )
    return out


# ----------------------------------------------------------------------------- configs
def test_agents_package_imports_without_torch():
    code = (
        "import sys, vibrogym.agents as a; c = a.load_config('ppo', 'vibrogym/InvertedL-v1');"
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules, "
        "sorted(m for m in sys.modules if 'torch' in m)[:3]; print(c.n_envs)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "8"


def test_numbers_and_schedules():
    assert parse_number("n_timesteps", "1e6", integer=True) == 1_000_000  # PyYAML's string
    assert parse_number("n_timesteps", 2.0e5, integer=True) == 200_000
    with pytest.raises(ParameterError, match="n_envs = 2.5 must be a whole number"):
        parse_number("n_envs", 2.5, integer=True)
    with pytest.raises(ParameterError, match="n_envs must be a number"):
        parse_number("n_envs", True, integer=True)
    lin = parse_schedule("learning_rate", "lin_3e-4")
    assert lin == LinearSchedule(3e-4)
    assert lin(1.0) == pytest.approx(3e-4) and lin(0.5) == pytest.approx(1.5e-4) and lin(0.0) == 0.0
    assert parse_schedule("learning_rate", "1e-3") == pytest.approx(1e-3)
    with pytest.raises(
        ParameterError, match=r"learning_rate = .__import__.*is neither a number nor a schedule"
    ):
        parse_schedule("learning_rate", "__import__('os')")
    with pytest.raises(ParameterError, match="learning_rate must be a number"):
        parse_schedule("learning_rate", "lin_fast")


def test_yaml_default_merge_and_overrides(tmp_path):
    path = tmp_path / "ppo.yml"
    path.write_text(
        "default:\n  n_envs: 2\n  n_timesteps: 1e5\n  learning_rate: lin_1e-3\n"
        f"{ENV}:\n  n_envs: 6\n  normalize: {{norm_reward: false}}\n"
    )
    c = load_config("ppo", ENV, path)
    assert (c.n_envs, c.n_timesteps, c.policy) == (6, 100_000, "MlpPolicy")
    assert c.algo_kwargs["learning_rate"] == LinearSchedule(1e-3)
    assert c.normalize and c.normalize_kwargs == {"norm_reward": False}
    c2 = c.replace(n_timesteps="2e3", n_envs=3)
    assert (c2.n_timesteps, c2.n_envs) == (2000, 3)
    # the YAML written with an agent reads back to the same config
    again = from_dict("ppo", ENV, yaml.safe_load(yaml.safe_dump(c.to_dict())))
    assert again.to_dict() == c.to_dict()


def _algo_of(path: Path) -> str:
    """The algorithm of a shipped config file: its stem (``sac``) or the algorithm it is a
    variant of (``ppo_linear`` -> ``ppo``)."""
    return max((a for a in ALL_ALGOS if path.stem == a or path.stem.startswith(a + "_")), key=len)


SHIPPED = sorted(CONFIG_DIR.glob("*.yml"))


def test_every_agent_family_ships_a_config():
    assert {_algo_of(p) for p in SHIPPED} == set(ALL_ALGOS) and len(SHIPPED) >= 6


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_configs_are_valid_for_every_env(path):
    """Every registered env gets a valid config from every shipped file (its own block or
    the ``default`` one); the blocks a file names are registered envs, each complete (it
    repeats ``default`` through ``<<: *default``: rl-zoo3 does not merge)."""
    algo, data = _algo_of(path), yaml.safe_load(path.read_text())
    assert set(data) - {"default"} <= set(ENV_IDS), path.name
    for env_id in ENV_IDS:
        c = load_config(algo, env_id, path)
        assert c.n_timesteps >= 10_000 and c.n_envs >= 1
        if env_id in data:
            assert set(data["default"]) <= set(data[env_id]), (path.name, env_id)


def test_an_env_without_a_block_trains_with_the_default_block(tmp_path):
    """A plant the file does not name (here: the shipped ppo.yml without the AMB's block)
    gets the ``default`` block exactly, and its config says where it came from."""
    amb = "vibrogym/AMBSpindle-v1"
    data = yaml.safe_load((CONFIG_DIR / "ppo.yml").read_text())
    del data[amb]
    path = tmp_path / "ppo.yml"
    path.write_text(yaml.safe_dump(data))
    c = load_config("ppo", amb, path)
    assert c.to_dict() == from_dict("ppo", amb, data["default"]).to_dict()
    assert c.source == f"{path} (default block)" and "env_kwargs" not in c.to_dict()
    named = load_config("ppo", ENV, path)
    assert named.source == str(path) and named.env_kwargs == data[ENV]["env_kwargs"]


@pytest.mark.parametrize(
    "block, message",
    [
        ({"n_step": 64}, r"unknown key\(s\) \['n_step'\].*did you mean 'n_steps'"),
        (
            {"policy_kwargs": "dict(net_arch=[64])"},
            "policy_kwargs must be a YAML mapping.*not evaluated",
        ),
        ({"normalize": "{'norm_obs': True}"}, "normalize must be a YAML mapping"),
        ({"policy": "CnnPolicy"}, r"policy = 'CnnPolicy' is not one of \['MlpPolicy'\]"),
        (
            {"policy_kwargs": {"activation_fn": "nn.ReLU"}},
            "activation_fn = 'nn.ReLU' is not one of",
        ),
        ({"n_envs": 0}, r"n_envs = 0 is outside the allowed range \[1, 4096\]"),
        ({"use_sde": "yes"}, "use_sde = 'yes' must be true or false"),
    ],
)
def test_config_errors_name_field_value_and_allowed(block, message):
    with pytest.raises(ParameterError, match=message):
        from_dict("ppo", ENV, block)


def test_unknown_ids_suggest_close_matches(tmp_path):
    with pytest.raises(ParameterError, match="did you mean 'vibrogym/InvertedL-v1'"):
        load_config("ppo", "vibrogym/InvertedL-v9")
    with pytest.raises(ParameterError, match="did you mean 'recurrent_ppo'"):
        load_config("recurrent-ppo", ENV)
    empty = tmp_path / "x.yml"
    empty.write_text("other/Env-v0: {}\n")
    with pytest.raises(
        ParameterError, match="no block for 'vibrogym/InvertedL-v1' and no 'default'"
    ):
        load_config("ppo", ENV, empty)


# ----------------------------------------------------------------------------- adapter
def test_sb3_adapter_matches_single_envs_and_autoresets(sb3):
    from stable_baselines3.common.vec_env import VecEnv

    from vibrogym.agents.sb3_vec_env import VibroVecEnv, make_native_vec_env

    n, steps, kw = 3, 10, {"episode_length_s": 0.05}  # 10 steps at 200 Hz
    venv = VibroVecEnv(make_native_vec_env(ENV, n, kw))
    assert isinstance(venv, VecEnv) and venv.num_envs == n
    assert venv.observation_space.shape == (2,) and venv.action_space.shape == (2,)
    venv.seed(11)
    obs = venv.reset()
    singles = [gym.make(ENV, **kw) for _ in range(n)]
    single_obs = [e.reset(seed=11 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(single_obs))
    rng = np.random.default_rng(0)
    for k in range(steps):
        actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rewards, dones, infos = venv.step(actions)
        ref = [e.step(a) for e, a in zip(singles, actions)]
        assert rewards.dtype == np.float32 and dones.dtype == bool
        assert isinstance(infos, list) and len(infos) == n
        np.testing.assert_allclose(rewards, [r[1] for r in ref], rtol=1e-6)
        if k < steps - 1:
            assert not dones.any() and all("terminal_observation" not in i for i in infos)
            np.testing.assert_array_equal(obs, np.stack([r[0] for r in ref]))
    assert dones.all() and all(r[3] for r in ref)  # the time limit of the single envs too
    for i in range(n):
        np.testing.assert_array_equal(infos[i]["terminal_observation"], ref[i][0])
        assert infos[i]["TimeLimit.truncated"] is True
    np.testing.assert_array_equal(obs, 0.0)  # the reset observation: at rest, no noise yet
    # the same seed reproduces the first episode
    venv.seed(11)
    np.testing.assert_array_equal(venv.reset(), np.stack(single_obs))
    venv.close()


def test_sb3_adapter_attributes_and_methods(sb3):
    from stable_baselines3.common.monitor import Monitor

    from vibrogym.agents.sb3_vec_env import (
        VibroVecEnv,
        make_native_vec_env,
        make_sb3_vec_env,
    )

    venv = VibroVecEnv(make_native_vec_env(ENV, 3, SHORT), info_keys=("tip_mass",))
    assert venv.get_attr("dt") == [0.005] * 3 and venv.get_attr("dt", indices=[1]) == [0.005]
    assert venv.env_is_wrapped(Monitor) == [False, False, False]
    q = venv.env_method("cost_weights", indices=[0, 2])
    assert len(q) == 2 and np.allclose(q[0][0], np.eye(2) / 25.0)
    venv.set_attr("foo", 1.0)
    assert venv.get_attr("foo") == [1.0] * 3
    with pytest.raises(ValueError, match="subset of copies"):
        venv.set_attr("foo", 2.0, indices=[0])
    with pytest.raises(IndexError):
        venv.get_attr("dt", indices=[3])
    venv.reset()
    _, _, _, infos = venv.step(np.zeros((3, 2), np.float32))
    assert [i["tip_mass"] for i in infos] == [0.002] * 3
    with pytest.raises(ParameterError, match="SAME_STEP"):
        VibroVecEnv(gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point"))
    venv.close()
    monitored = make_sb3_vec_env(ENV, 2, seed=0, env_kwargs={"episode_length_s": 0.05})
    monitored.reset()
    for _ in range(10):
        _, _, dones, infos = monitored.step(np.zeros((2, 2), np.float32))
    assert dones.all() and infos[0]["episode"]["l"] == 10  # VecMonitor's episode statistics


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_envs_pass_sb3_check_env(sb3, env_id):
    from stable_baselines3.common.env_checker import check_env

    check_env(gym.make(env_id), warn=True, skip_render_check=True)


# ----------------------------------------------------------------------------- training
@pytest.mark.parametrize("algo", ALGOS)
def test_smoke_training_writes_an_agent(trained, algo):
    r = trained[algo]
    assert SMOKE_STEPS <= r.num_timesteps < SMOKE_STEPS + 4 * 64 * 2 and r.seed == 3
    d = r.agent.path
    for f in ("agent.json", "policy.safetensors", "vecnormalize.npz", "config.yml"):
        assert (d / f).is_file(), f
    assert not (d / "model.zip").exists()  # the safe format only: nothing to unpickle
    assert list((d / "logs" / "tb").rglob("events.out.tfevents.*"))
    assert (
        sorted(p.name for p in (d / "logs" / "checkpoints").glob("*.zip"))[0]
        == "model_1000_steps.zip"
    )
    assert [e["step"] for e in r.evaluations][-1] == r.num_timesteps and len(r.evaluations) >= 2
    meta = json.loads((d / "agent.json").read_text())
    assert (
        meta["env_id"] == ENV and meta["env_version"] == gym.spec(ENV).version and meta["seed"] == 3
    )
    assert meta["env_kwargs"] == SHORT and meta["versions"]["vibrogym"] == vibrogym.__version__
    assert np.isfinite(meta["metrics"]["return"]) and meta["metrics"]["n_steps"] == 100.0


@pytest.mark.parametrize("algo", ALGOS)
def test_save_load_round_trip_gives_identical_actions(trained, algo):
    from vibrogym.agents.saved_agent import (
        AgentController,
        ObsNormalization,
        SavedAgent,
    )

    r = trained[algo]
    live = AgentController(
        r.model, ObsNormalization.from_vec_normalize(r.model.get_vec_normalize_env())
    )
    loaded = SavedAgent.load(r.agent.path).controller(gym.make(ENV, **SHORT))
    obs = np.random.default_rng(1).normal(0.0, 3.0, (20, 2)).astype(np.float32)
    a_live = np.array([live.act(o) for o in obs])  # a sequence: recurrent state carried along
    a_loaded = np.array([loaded.act(o) for o in obs])
    np.testing.assert_array_equal(a_live, a_loaded)
    assert np.all(np.abs(a_loaded) <= 1.0)
    if algo != "recurrent_ppo":  # a batch gives the same actions as one at a time
        np.testing.assert_allclose(loaded.act(obs), a_live, rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    "name",
    [
        "ppo_1e5-beam_impulse-s1",
        "sac-inverted_l_impulse-s1",
        "td3-beam_impulse-s1",
        "recurrent_ppo-inverted_l_payload-s1",
    ],
)
def test_agent_controller_acts_as_sb3_predict_bit_for_bit(sb3, name):
    """``AgentController.act`` skips SB3's per-call checks, sets the eval mode once and keeps
    an LSTM's state as tensors; the actions must still be those of the policy's own
    ``predict(deterministic=True)`` bit for bit: over a closed-loop episode, on a batch of
    three observations, and after a ``reset`` (the LSTM state starts again from zero)."""
    from vibrogym.agents.saved_agent import SavedAgent

    agent = SavedAgent.load(ROOT / "vibrogym" / "reference_agents" / name)
    controller, env = agent.controller(), agent.make_env()
    policy = getattr(controller.model, "policy", controller.model)
    obs, _ = env.reset(seed=3)
    for episode in range(2):
        controller.reset()
        state = None
        for k in range(120):
            batch = np.stack([obs, 1.1 * obs, 0.9 * obs + 0.01])
            x = batch if controller.normalization is None else controller.normalization.apply(batch)
            x = x.astype(np.float32)
            if controller.recurrent:
                ref, state = policy.predict(
                    x, state=state, episode_start=np.full(3, k == 0), deterministic=True
                )
            else:
                ref, _ = policy.predict(x, deterministic=True)
            action = controller.act(batch)
            np.testing.assert_array_equal(action, np.clip(ref.astype(np.float64), -1, 1))
            obs, *_ = env.step(action[0])


def test_a_copied_agent_controller_acts_through_its_own_policy(sb3):
    """``deepcopy`` of a controller that has acted (the runner's design cache copies
    controllers) leaves out the cached head, a closure over the original's policy: the
    copy builds its own, acts the same, and changing the original's weights afterwards
    does not reach it."""
    import copy

    import torch

    from vibrogym.agents.saved_agent import SavedAgent

    agent = SavedAgent.load(ROOT / "vibrogym" / "reference_agents" / "ppo_1e5-beam_impulse-s1")
    controller = agent.controller()
    space = agent.make_env().observation_space  # (at rest the agents act 0: use an offset)
    obs = np.random.default_rng(0).normal(0.0, 1.0, space.shape).astype(np.float32)
    action = controller.act(obs)
    assert np.abs(action).max() > 1e-3
    twin = copy.deepcopy(controller)
    with torch.no_grad():
        for p in controller.model.parameters():
            p.mul_(0.0)
    np.testing.assert_array_equal(twin.act(obs), action)
    assert not np.array_equal(controller.act(obs), action)


def test_evaluation_of_a_saved_agent_is_deterministic(trained):
    from vibrogym.agents.saved_agent import SavedAgent
    from vibrogym.agents.train import default_metrics
    from vibrogym.rollout import rollout

    agent = SavedAgent.load(trained["ppo"].agent.path)
    env = agent.make_env()
    controller = agent.controller(env)
    runs = [rollout(env, controller, seed=7) for _ in range(2)]
    np.testing.assert_array_equal(runs[0].actions, runs[1].actions)
    np.testing.assert_array_equal(runs[0].rewards, runs[1].rewards)
    # equal to the metrics stored at save time (same scenario: default, seed 7)
    assert agent.metadata["evaluation"]["seed"] == 7
    assert default_metrics(runs[0], env)["return"] == agent.metrics["return"]
    other = rollout(env, controller, seed=8)
    assert not np.array_equal(other.rewards, runs[0].rewards)  # the seed matters (sensor noise)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_resume_continues_the_step_count(trained, tmp_path, algo):
    from vibrogym.agents.train import EvalSettings, train

    ckpt = trained[algo].agent.path / "logs" / "checkpoints" / "model_1000_steps.zip"
    r = train(
        tiny_config(algo, n_timesteps=3000),
        tmp_path / "resumed",
        seed=4,
        resume=ckpt,
        progress=False,
        checkpoint_freq=0,
        eval_settings=EvalSettings(seed=7),
        trust_resume=True,
    )  # our own checkpoint: a pickle, loaded with the opt-in
    assert 3000 <= r.num_timesteps < 3000 + 4 * 64 and r.agent.num_timesteps == r.num_timesteps
    # TensorBoard continues at the checkpoint's step count (no restart at 0)
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    runs = list((tmp_path / "resumed" / "logs" / "tb").iterdir())
    ea = EventAccumulator(str(runs[0]))
    ea.Reload()
    steps = [e.step for tag in ea.Tags()["scalars"] for e in ea.Scalars(tag)]
    assert min(steps) > 1000
    # resuming from an agent directory goes on from its step count
    r2 = train(
        tiny_config(algo, n_timesteps=r.num_timesteps + 500),
        tmp_path / "again",
        seed=4,
        resume=r.agent.path,
        progress=False,
        checkpoint_freq=0,
        eval_settings=EvalSettings(seed=7),
    )
    assert r2.num_timesteps >= r.num_timesteps + 500


def test_loading_a_non_agent_path_fails_clearly(trained, tmp_path):
    from vibrogym.agents.saved_agent import AgentFormatError, SavedAgent

    ckpt = trained["ppo"].agent.path / "logs" / "checkpoints" / "model_1000_steps.zip"
    with pytest.raises(AgentFormatError, match="is a file .*bare SB3 .zip"):
        SavedAgent.load(ckpt)
    with pytest.raises(AgentFormatError, match="does not exist"):
        SavedAgent.load(tmp_path / "nowhere")
    with pytest.raises(AgentFormatError, match="agent.json is missing"):
        SavedAgent.load(tmp_path)
    (tmp_path / "agent.json").write_text("{not json")
    with pytest.raises(AgentFormatError, match="not valid JSON"):
        SavedAgent.load(tmp_path)
    (tmp_path / "agent.json").write_text('{"algo": "ppo"}')
    with pytest.raises(AgentFormatError, match="marker"):
        SavedAgent.load(tmp_path)
    meta = json.loads((trained["ppo"].agent.path / "agent.json").read_text())
    (tmp_path / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(AgentFormatError, match="policy.safetensors is missing"):
        SavedAgent.load(tmp_path)
    agent = SavedAgent.load(trained["ppo"].agent.path)
    with pytest.raises(ValueError, match=r"expects observations \(2,\)"):
        agent.controller(gym.make(ENV, obs_window=3))


def test_cli_train_records_the_seed(sb3, tmp_path, capsys):
    from vibrogym.commands import train as cmd

    cfg = tmp_path / "ppo.yml"
    cfg.write_text(yaml.safe_dump({ENV: {**tiny_config("ppo").to_dict(), "n_envs": 8}}))
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    cmd.add_parser(sub)
    args = parser.parse_args(
        [
            "train",
            "--algo",
            "ppo",
            "--env",
            ENV,
            "--config",
            str(cfg),
            "--total-steps",
            "1e3",
            "--seed",
            "5",
            "--n-envs",
            "2",
            "--output",
            str(tmp_path / "a"),
            "--no-progress",
            "--checkpoint-freq",
            "0",
            "--eval-freq",
            "0",
        ]
    )
    assert args.progress is False
    assert cmd.run(args) == 0
    out = capsys.readouterr().out
    assert "seed 5" in out and "1000 steps on 2 copies" in out
    meta = json.loads((tmp_path / "a" / "agent.json").read_text())
    assert meta["seed"] == 5 and meta["num_timesteps"] >= 1000
    assert yaml.safe_load((tmp_path / "a" / "config.yml").read_text())[ENV]["n_envs"] == 2
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--algo", "a2c", "--env", ENV])
    bad = parser.parse_args(["train", "--algo", "ppo", "--env", "vibrogym/InvertedL"])
    with pytest.raises(ParameterError, match="did you mean"):
        cmd.run(bad)


def test_cli_train_on_a_task_uses_its_env_and_training_distribution(sb3, tmp_path, capsys):
    from vibrogym.commands import train as cmd

    cfg = tmp_path / "ppo.yml"
    block = tiny_config("ppo").to_dict()
    block["env_kwargs"] = {**block["env_kwargs"], "obs_window": 3}
    cfg.write_text(yaml.safe_dump({ENV: block}))
    parser = argparse.ArgumentParser()
    cmd.add_parser(parser.add_subparsers())
    args = parser.parse_args(
        [
            "train",
            "--algo",
            "ppo",
            "--task",
            "inverted_l_impulse",
            "--config",
            str(cfg),
            "--total-steps",
            "128",
            "--seed",
            "2",
            "--n-envs",
            "2",
            "--output",
            str(tmp_path / "a"),
            "--no-progress",
            "--checkpoint-freq",
            "0",
            "--eval-freq",
            "0",
        ]
    )
    assert cmd.run(args) == 0
    task = load_task("inverted_l_impulse")
    name = f"inverted_l_impulse-v{task.version}"
    assert f"task {name} (training distribution)" in capsys.readouterr().out
    meta = json.loads((tmp_path / "a" / "agent.json").read_text())
    assert meta["evaluation"]["task"] == name
    # what it was computed on, so a last-bits difference elsewhere names its cause
    assert meta["machine"]["cpu"] and "host" not in meta["machine"]
    assert all({"internal_api", "architecture"} <= set(b) for b in meta["machine"]["blas"])
    # the task's kwargs and episode length win over the config's (SHORT: 0.5 s episodes)
    assert meta["env_kwargs"]["episode_length_s"] == task.episode_length_s
    assert meta["env_kwargs"]["obs_window"] == 3  # the agent's own observation setting stays
    assert meta["evaluation"]["scenario"] == task.validation.scenarios[0].options
    bad = parser.parse_args(["train", "--algo", "ppo", "--task", "beam_impulse", "--env", ENV])
    with pytest.raises(ParameterError, match="differs from --task 'beam_impulse'"):
        cmd.run(bad)
    with pytest.raises(ParameterError, match="give --env ID or --task NAME"):
        cmd.run(parser.parse_args(["train", "--algo", "ppo"]))


@pytest.mark.slow  # rl-zoo3 alone takes ~6 s to import (optuna, huggingface_hub ...) here
def test_rl_zoo3_trains_a_vibrogym_env(sb3, tmp_path):
    pytest.importorskip("rl_zoo3")
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        ENV,
        "--gym-packages",
        "vibrogym",
        "-conf",
        str(CONFIG_DIR / "ppo.yml"),
        "-n",
        "2048",
        "--seed",
        "0",
        "--eval-freq",
        "-1",
        "--log-folder",
        str(tmp_path),
        "-params",
        "n_envs:2",
        "n_steps:512",
        "n_epochs:1",
        "--env-kwargs",
        "episode_length_s:0.5",
    ]
    r = subprocess.run(
        cmd,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"},
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    zips = list(tmp_path.rglob("*.zip"))
    assert zips, list(tmp_path.rglob("*"))
    # ... and the run reaches the board in one command (tests/test_zoo_import.py tests the
    # conversion on a zoo-layout run without rl-zoo3): its env kwargs are the command line's
    from vibrogym.agents.saved_agent import SavedAgent
    from vibrogym.cli import main

    run = tmp_path / "ppo" / f"{ENV.replace('/', '-')}_1"
    out = tmp_path / "agent"
    assert main(["convert", "--from-zoo", str(run), "--output", str(out), "--trust-agent"]) == 0
    agent = SavedAgent.load(out)
    assert agent.env_kwargs == {"episode_length_s": 0.5} and agent.seed == 0
    assert agent.metadata["normalize"] and agent.observation_scaled
    assert main(["evaluate", "--env", ENV, "--controller", str(out)]) == 0


# ----------------------------------------------------------------------------- reference runs
class _OpenLoop:
    name, supports_batch = "open_loop", False

    def reset(self, seed=None):
        pass

    def act(self, observation):
        return np.zeros(2)

    def episode_info(self):
        return {}


@pytest.mark.slow
@pytest.mark.parametrize("algo, steps, margin", [("ppo", 300_000, 1.0), ("sac", 100_000, 0.0)])
def test_reference_training_beats_the_open_loop(sb3, tmp_path, algo, steps, margin):
    """The documented reference budget (docs/agents.md): the shipped config, seed 1 (about
    1.5 and 5.5 min here). The deterministic policy's return on the default scenario (seed 0)
    must beat the open loop (-4.455) by ``margin``; the committed agents reached -2.54 (PPO)
    and -4.26 (SAC)."""
    from vibrogym.agents.train import train
    from vibrogym.rollout import rollout

    r = train(load_config(algo, ENV), tmp_path / algo, seed=1, total_steps=steps, progress=False)
    open_loop = rollout(gym.make(ENV), _OpenLoop(), seed=0).rewards.sum()
    assert r.metrics["return"] > open_loop + margin, (r.metrics["return"], open_loop)


_AGENT_DIRS = sorted(
    p.parent for p in (ROOT / "vibrogym" / "reference_agents").glob("*/agent.json")
)


def _trained_task(d: Path):
    """The task an agent was trained on (``agent.json["evaluation"]["task"]``), or None."""
    return (json.loads((d / "agent.json").read_text()).get("evaluation") or {}).get("task")


_TASK_AGENTS = [d for d in _AGENT_DIRS if _trained_task(d)]


def _algo_env(d: Path) -> tuple:
    meta = json.loads((d / "agent.json").read_text())
    return meta.get("algo"), meta.get("env_id")


def test_reference_agents_bundled():
    """Every bundled agent is a task agent (trained on a task's training distribution and
    selected on its validation split; the suites play seed 1 of them), none is left from
    the single-scenario suite agents, every task has PPO and recurrent-PPO agents and every
    task but the AMB SAC and TD3 ones (the AMB's touched down and were refused: docs/agents.md)."""
    from vibrogym.tasks import load_task

    assert _AGENT_DIRS and all(_trained_task(d) for d in _AGENT_DIRS), _AGENT_DIRS
    algos = {}
    for d in _AGENT_DIRS:
        name, version = _trained_task(d).rsplit("-v", 1)
        # trained on a version whose training distribution is the current task's
        assert int(version) in load_task(name).training_versions, d
        algos.setdefault(name, set()).add(_algo_env(d)[0])
    assert set(algos) == {
        "inverted_l_payload",
        "inverted_l_impulse",
        "beam_impulse",
        "amb_unbalance",
    }, algos
    for task, found in algos.items():
        assert {"ppo", "recurrent_ppo"} <= found, (task, found)
        assert ({"sac", "td3"} <= found) == (task != "amb_unbalance"), (task, found)


@pytest.mark.parametrize("d", _AGENT_DIRS, ids=[d.name for d in _AGENT_DIRS])
def test_reference_agent_is_trained_on_the_current_env(d):
    """Named after its algorithm and env (a task agent: its family, task and seed), trained
    on the env version now registered, on the scaled observations, and in the safe format."""
    from vibrogym.agents.saved_agent import SavedAgent

    agent = SavedAgent.load(d)
    task = _trained_task(d)
    if task:
        assert d.name == f"{agent.name}-{task.rsplit('-v', 1)[0]}-s{agent.seed}", d
    else:
        assert d.name == f"{agent.algo}-{agent.env_id.split('/')[1]}", d
    assert agent.env_version == gym.spec(agent.env_id).version, d
    assert agent.observation_scaled and not agent.is_legacy, d


@pytest.mark.parametrize("d", _TASK_AGENTS, ids=[d.name for d in _TASK_AGENTS])
def test_task_agents_ship_their_selection_curve_and_checks(d):
    """A shipped task agent holds its learning curve, was selected by it, passed the
    at-rest check when shipped (checks.json) and still does (recomputed here)."""
    pytest.importorskip("stable_baselines3")
    from vibrogym.agents.checks import REST_TOLERANCE, rest_action
    from vibrogym.agents.saved_agent import SavedAgent

    agent = SavedAgent.load(d)
    curve = json.loads((d / "learning_curve.json").read_text())
    checks = json.loads((d / "checks.json").read_text())
    best = min(curve["points"], key=lambda p: (p["validation_score"], p["step"]))
    assert agent.metadata["selection"]["step"] == curve["selected_step"] == best["step"]
    assert checks["rest_ok"]
    env = agent.make_env()
    rest = rest_action(agent.controller(env), env.observation_space.shape)
    assert np.max(np.abs(rest)) <= REST_TOLERANCE
    np.testing.assert_allclose(rest, checks["rest_action"], atol=1e-6)


@pytest.fixture
def one_torch_thread():
    """Torch with one intra-op thread (as in training), restored afterwards."""
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.mark.parametrize("d", _AGENT_DIRS, ids=[d.name for d in _AGENT_DIRS])
def test_committed_reference_agents_load_and_replay_their_metrics(d, one_torch_thread):
    """The bundled agents (vibrogym/reference_agents/) replay the return stored in their
    agent.json (computed at the end of training, with one torch thread).

    Replays are deterministic in one environment (two replays are equal bit for bit), but the
    stored returns were computed with the library versions of the training day: after a
    dependency update (numpy 2.4, a fresh venv) the v1 agents of the previous session replayed
    within rel 1.7e-9 to 7.1e-8, except the two AMB off-policy agents, whose bang-bang loops
    (currents saturated on 82-98 % of the steps) turn one ulp into 1.5e-4 and 5.1e-2 (a
    touchdown some steps earlier). Tolerances: rel 1e-6 for the loops that saturate on under
    half of the steps, 10 % for the saturating ones; agents trained in the current
    environment replay exactly."""
    pytest.importorskip("stable_baselines3")
    from vibrogym.agents.saved_agent import SavedAgent
    from vibrogym.agents.train import default_metrics
    from vibrogym.rollout import rollout

    agent = SavedAgent.load(d)
    ev = agent.metadata["evaluation"]
    if ev.get("split") == "validation":  # APG: scored on the validation split, no episode
        from vibrogym.agents.apg import validation_metrics
        from vibrogym.agents.validation import ValidationSet
        from vibrogym.tasks import load_task

        split = ValidationSet(load_task(ev["task"].rsplit("-v", 1)[0]), agent.env_kwargs)
        score = validation_metrics(split, agent.load_policy())["score"]
        split.close()
        # computed on the training machine: its float32 policy products round differently
        # on another CPU (on an AMD EPYC the five APG scores replay within rel 3.2e-8);
        # the linear policy never saturates on these runs, so rel 1e-6 as above
        assert score == pytest.approx(agent.metrics["validation_score"], rel=1e-6), d
        return
    env = agent.make_env()
    # the determinism check (two replays equal) once per algorithm and env: the first agent
    # of each in _AGENT_DIRS; the others replay once (the suite stays a few minutes)
    twice = d == next(o for o in _AGENT_DIRS if _algo_env(o) == _algo_env(d))
    returns = [
        default_metrics(
            rollout(env, agent.controller(env), seed=ev["seed"], options=ev["scenario"]), env
        )["return"]
        for _ in range(2 if twice else 1)
    ]
    assert returns[0] == returns[-1], d
    saturating = agent.metrics.get("u_saturated_fraction", 0.0) > 0.5
    rel = 0.1 if saturating else 1e-6
    assert returns[0] == pytest.approx(agent.metrics["return"], rel=rel), d
