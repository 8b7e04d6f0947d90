"""APG (vibrogym.agents.apg): back-propagation through the differentiable torch backend.

The fast tests train on a short version of the payload task (1.28 s episodes, 4 copies,
32-step windows, a few updates: seconds); the acceptance trainings on the bundled tasks are
``slow`` (``-m slow``; their numbers are in docs/agents.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from vibrogym.errors import ParameterError

torch = pytest.importorskip("torch")

from vibrogym.agents import apg  # noqa: E402  (needs torch)
from vibrogym.agents.validation import ValidationSet  # noqa: E402  (needs torch)
from vibrogym.agents.hyperparams import from_dict, load_config  # noqa: E402
from vibrogym.agents.saved_agent import SavedAgent  # noqa: E402
from vibrogym.tasks import task_from_dict  # noqa: E402

ENV = "vibrogym/InvertedL-v1"
#: The payload task shortened to 256-step episodes: payload jumps and impulses within 1.28 s,
#: a held-out 10 g payload (and a 3 mN s impulse beyond the trained 2 mN s).
SHORT_TASK = {
    "name": "short_payload",
    "version": 1,
    "episode_length_s": 1.28,
    "env": {"id": ENV, "kwargs": {"tip_mass": 0.002}},
    "primary_score": "cost_ratio",
    "reference": "lqg",
    "budgets": [1.0e5],
    "prior": {
        "design_model": {"tip_mass": 0.002},
        "parameters": {"tip_mass": [[0.002, 0.008], [0.012, 0.020]]},
    },
    "training": {
        "parameters": {"tip_mass": [[0.002, 0.008], [0.012, 0.020]]},
        "events": {
            "payload_changes": {
                "count": [0, 1],
                "time": [0.2, 1.0],
                "fields": {"tip_mass": [[0.002, 0.008], [0.012, 0.020]]},
            },
            "excitation": {
                "count": [1, 2],
                "time": [0.05, 0.8],
                "fixed": {"kind": "impulse"},
                "fields": {"amplitude": [[-2.0e-3, -0.5e-3], [0.5e-3, 2.0e-3]]},
            },
        },
    },
    "validation": {"seeds": [100], "samples": 3, "sample_seed": 5},
    "test": {
        "seeds": [1000],
        "scenarios": {
            "jump_to_10g": {
                "held_out": "interpolation",
                "options": {
                    "tip_mass": 0.002,
                    "payload_changes": [{"time": 0.3, "tip_mass": 0.010}],
                    "excitation": [{"kind": "impulse", "time": 0.05, "amplitude": 1.0e-3}],
                },
            },
            "jump_to_10g_3mNs": {
                "held_out": "extrapolation",
                "options": {
                    "tip_mass": 0.002,
                    "payload_changes": [{"time": 0.3, "tip_mass": 0.010}],
                    "excitation": [{"kind": "impulse", "time": 0.05, "amplitude": 3.0e-3}],
                },
            },
        },
    },
    "controllers": ["open_loop"],
}
TINY = {
    "policy": "linear",
    "n_envs": 4,
    "n_timesteps": 4 * 32 * 24,
    "learning_rate": 1e-2,
    "horizon": 32,
    "max_grad_norm": 1.0,
    "policy_kwargs": {"action_window": 2},
    "env_kwargs": {"obs_window": 4},
}


@pytest.fixture(scope="module")
def task():
    return task_from_dict(SHORT_TASK, "short_payload")


@pytest.fixture(scope="module")
def trained(task, tmp_path_factory):
    out = tmp_path_factory.mktemp("apg") / "agent"
    return apg.train(
        from_dict("apg", ENV, TINY), out, task=task, seed=3, eval_freq=0, verbose=False
    )


def window_cost(policy, task, seed: int, steps: int = 128) -> float:
    """Mean cost per step and copy (the training loss, no gradient) of ``policy`` over the
    first ``steps`` steps of 4 training-distribution episodes seeded ``seed``."""
    from vibrogym.tasks import training_env_kwargs

    env = gym.make_vec(
        ENV,
        num_envs=4,
        vectorization_mode="vector_entry_point",
        backend="torch",
        scenario_sampler=task.training,
        **training_env_kwargs(task, obs_window=4),
    )
    obs, _ = env.reset(seed=seed)
    state, cost = policy.initial_state(4), 0.0
    with torch.no_grad():
        for _ in range(steps):
            action, state = policy(obs, state)
            obs, reward, *_ = env.step(action)
            cost -= float(reward.sum())
    env.close()
    return cost / (steps * 4)


def test_training_lowers_the_loss_and_the_validation_cost(trained, task):
    """On the same held-aside episodes (seed 77, never trained on), the trained policy's
    loss is below the initial one's (the zero policy: the open loop), and the validation
    score falls from exactly 1 (the initial policy *is* the open loop: cost ratio 1)."""
    initial = apg.make_policy(
        from_dict("apg", ENV, TINY),
        *(lambda e: (e.observation_space, e.action_space))(gym.make(ENV, obs_window=4)),
    )
    before, after = window_cost(initial, task, 77), window_cost(trained.policy, task, 77)
    assert after < 0.8 * before, (before, after)
    scores = [e["metrics"]["score"] for e in trained.evaluations]
    assert scores[0] == 1.0  # zero actions: the open loop's own cost, divided by itself
    assert scores[-1] < 0.8
    losses = json.loads((trained.agent.path / "logs" / "training.json").read_text())
    assert len(losses) == 24 and all(np.isfinite(r["loss"]) for r in losses)


def test_the_saved_checkpoint_is_the_best_validation_score(trained, task):
    """Selection rule: the lowest mean validation score (the earliest on ties) is saved, and the
    reloaded agent scores it again exactly (same policy, same validation episodes)."""
    hist = json.loads((trained.agent.path / "logs" / "evaluations.json").read_text())
    best = min(range(len(hist)), key=lambda i: (hist[i]["metrics"]["score"], i))
    meta = trained.agent.metadata
    assert meta["metrics"]["selected_step"] == hist[best]["step"]
    assert meta["metrics"]["validation_score"] == hist[best]["metrics"]["score"]
    assert meta["algo"] == "apg" and meta["evaluation"]["task"] == "short_payload-v1"
    policy = SavedAgent.load(trained.agent.path).load_policy()
    split = ValidationSet(task, meta["env_kwargs"])
    assert apg.validation_metrics(split, policy)["score"] == hist[best]["metrics"]["score"]
    split.close()


def test_saved_agent_round_trips_to_identical_actions(trained):
    """The agent directory holds no pickle (agent.json + safetensors), and the reloaded
    controller gives bit-identical actions to the trained policy along a whole episode
    (its past-action history included); a linear policy's action is also recomputed from
    the stored weights with numpy (float64 vs torch float32: 1e-5)."""
    from safetensors.numpy import load_file

    d = trained.agent.path
    assert sorted(p.name for p in d.iterdir() if p.is_file()) == [
        "agent.json",
        "config.yml",
        "learning_curve.json",
        "policy.safetensors",
    ]
    agent = SavedAgent.load(d)
    env = agent.make_env()
    controller = agent.controller(env)
    assert controller.recurrent  # action_window 2: the history is the controller's state
    W = load_file(str(d / "policy.safetensors"))["gain.weight"].astype(float)
    obs, _ = env.reset(
        seed=11, options={"excitation": {"kind": "impulse", "time": 0.05, "amplitude": 2e-3}}
    )
    controller.reset(11)
    state = trained.policy.initial_state(1)
    past = np.zeros(4)
    for _ in range(200):
        a = controller.act(obs)
        with torch.no_grad():
            ref, state = trained.policy(torch.as_tensor(obs[None]), state)
        np.testing.assert_array_equal(a, ref.numpy()[0].astype(np.float64))
        np.testing.assert_allclose(a, np.tanh(W @ np.concatenate([obs, past])), atol=1e-5)
        past = np.concatenate([past[2:], a])
        obs, *_ = env.step(a)
    assert np.abs(past).max() > 1e-3  # the policy acted


def test_the_runner_scores_it_like_any_agent(trained, task):
    """The benchmark runner's job for the agent (task_jobs, numpy env) gives the LQ cost of
    a plain rollout of the reloaded controller on the same scenario and seed (to rounding:
    the single env's compiled kernel, 1e-12 relative)."""
    from vibrogym.evaluation.runner import run_job
    from vibrogym.rollout import rollout
    from vibrogym.tasks.jobs import task_jobs

    job = next(
        j
        for j in task_jobs(task, [trained.agent.path], bundled=False)
        if j.controller_spec.agent is not None
    )
    metrics, _, _ = run_job(job)
    agent = SavedAgent.load(trained.agent.path)
    env = agent.make_env()
    ep = rollout(env, agent.controller(env), seed=job.seed, options=job.scenario_options)
    assert metrics["lq_cost"] == pytest.approx(-ep.rewards.sum(), rel=1e-12)


def test_mlp_policy_is_zero_at_rest_and_round_trips(tmp_path):
    """A bias-free MLP maps the all-zero history to exactly zero; saved and reloaded it
    acts identically on random observations."""
    from vibrogym.agents.saved_agent import save_agent

    c = from_dict(
        "apg",
        ENV,
        {
            **TINY,
            "policy": "mlp",
            "policy_kwargs": {"net_arch": [8, 8], "activation_fn": "relu", "action_window": 1},
        },
    )
    env = gym.make(ENV, obs_window=4)
    policy = apg.make_policy(c, env.observation_space, env.action_space)
    torch.manual_seed(0)
    for p in policy.parameters():
        p.data.normal_(0.0, 0.5)
    zero, _ = policy.predict(np.zeros((1, 8)))
    assert np.all(zero == 0.0)
    controller = save_agent(tmp_path, apg.ApgModel(policy, 10), c, seed=0).controller(env)
    obs = np.random.default_rng(1).normal(size=(50, 8)).astype(np.float32)
    ref, h = [], policy.initial_state(1)
    with torch.no_grad():
        for o in obs:
            a, h = policy(torch.as_tensor(o[None]), h)
            ref.append(a.numpy()[0])
    controller.reset()
    np.testing.assert_array_equal([controller.act(o) for o in obs], np.array(ref, np.float64))


def test_config_and_cli_errors(tmp_path):
    from vibrogym.commands import train as cmd

    c = load_config("apg", ENV)
    assert (c.policy, c.normalize, c.algo_kwargs["horizon"]) == ("linear", False, 64)
    with pytest.raises(ParameterError, match="apg trains on the env's scaled observations"):
        from_dict("apg", ENV, {"normalize": True})
    with pytest.raises(ParameterError, match=r"unknown key\(s\) \['n_steps'\]"):
        from_dict("apg", ENV, {"n_steps": 64})
    with pytest.raises(ParameterError, match="policy = 'MlpPolicy' is not one of"):
        from_dict("apg", ENV, {"policy": "MlpPolicy"})
    with pytest.raises(ParameterError, match="apply to policy 'mlp' only"):
        apg.make_policy(
            from_dict("apg", ENV, {"policy_kwargs": {"net_arch": [4]}}),
            *(lambda e: (e.observation_space, e.action_space))(gym.make(ENV)),
        )
    with pytest.raises(ParameterError, match="less than one apg update"):
        apg.check_budget(c.replace(n_timesteps=100), 2048)
    parser = argparse.ArgumentParser()
    cmd.add_parser(parser.add_subparsers())

    def run(*argv):
        return cmd.run(parser.parse_args(["train", *argv]))

    with pytest.raises(ParameterError, match="give --task NAME"):
        run("--algo", "apg", "--env", ENV)
    with pytest.raises(ParameterError, match="--resume: not available with --algo apg"):
        run("--algo", "apg", "--task", "inverted_l_payload", "--resume", str(tmp_path))
    with pytest.raises(ParameterError, match="--policy, --horizon: only with --algo apg"):
        run("--algo", "ppo", "--env", ENV, "--policy", "mlp", "--horizon", "8")
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--algo", "apg", "--policy", "lstm"])


def test_cli_trains_and_records(task, tmp_path, capsys):
    """``vibrogym train --algo apg`` on a task file: the flags reach the config."""
    from vibrogym.commands import train as cmd

    path = tmp_path / "short_payload.yaml"
    path.write_text(yaml.safe_dump(SHORT_TASK))
    parser = argparse.ArgumentParser()
    cmd.add_parser(parser.add_subparsers())
    args = parser.parse_args(
        [
            "train",
            "--algo",
            "apg",
            "--task",
            str(path),
            "--seed",
            "4",
            "--total-steps",
            "256",
            "--n-envs",
            "2",
            "--horizon",
            "16",
            "--policy",
            "mlp",
            "--eval-freq",
            "0",
            "--no-progress",
            "--output",
            str(tmp_path / "a"),
        ]
    )
    assert cmd.run(args) == 0
    out = capsys.readouterr().out
    assert "algo apg (mlp policy)" in out and "seed 4, 256 steps on 2 copies" in out
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["num_timesteps"] == 256 and summary["seed"] == 4
    config = yaml.safe_load((tmp_path / "a" / "config.yml").read_text())[ENV]
    assert (config["horizon"], config["policy"], config["n_envs"]) == (16, "mlp", 2)
    assert Path(summary["agent"]).name == "a"


@pytest.mark.slow  # the acceptance training: 1e5 env steps, about 1.5 min here
def test_default_training_on_the_payload_task_beats_the_equal_prior_lqg(tmp_path):
    """The shipped config on ``inverted_l_payload`` (seed 1) ends below the equal-prior
    LQG's test cost ratio (0.301, docs/leaderboard.md) on the *validation* split (measured
    0.161; docs/agents.md), without touchdown-like failures (the inverted-L has none)."""
    from vibrogym.tasks import load_task

    task = load_task("inverted_l_payload")
    result = apg.train(
        load_config("apg", task.env_id), tmp_path / "a", task=task, seed=1, verbose=False
    )
    assert result.metrics["validation_score"] < 0.25
    assert result.evaluations[0]["metrics"]["score"] == 1.0


def test_a_memoryless_apg_policy_plays_through_the_agent_controller():
    """``action_window = 0`` (no action history: not recurrent) goes through the policy's own
    ``predict`` too; it has no SB3 ``_predict`` (it used to fail on ``policy.device``)."""
    from vibrogym.agents.saved_agent import AgentController

    env = gym.make(ENV, obs_window=4)
    policy = apg.LinearPolicy(env.observation_space, env.action_space, action_window=0)
    torch.manual_seed(0)
    for p in policy.parameters():
        p.data.normal_(0.0, 0.5)
    obs = np.random.default_rng(2).normal(size=(20, 8)).astype(np.float32)
    controller = AgentController(policy)
    assert not controller.recurrent
    np.testing.assert_array_equal(controller.act(obs), policy.predict(obs)[0].astype(np.float64))
