"""Validation-based checkpoint selection, the at-rest and long-horizon checks of shipped
agents, their flags on the task board and the learning-curve bands (issue 18).

Fast: tiny networks, a few hundred env steps, synthetic policies with set weights.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np
import pytest
import yaml

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym.agents.checks import (
    GROWTH_LIMIT,
    REST_TOLERANCE,
    SUSTAIN_FACTOR,
    check_agent,
    fold_rest_bias,
    long_horizon,
    reference_outputs,
    rest_action,
)
from vibrogym.agents.hyperparams import from_dict, load_config
from vibrogym.tasks import load_task

ENV = "vibrogym/InvertedL-v1"


@pytest.fixture(scope="module")
def sb3():
    return pytest.importorskip("stable_baselines3")


def _model(algo, obs_window=1, **kw):
    """An untrained SB3 model on the inverted-L (2 sensors x window, 2 actions)."""
    import stable_baselines3 as sb3

    env = gym.make(ENV, obs_window=obs_window, episode_length_s=0.5)
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]
    extra = {"n_steps": 64, "batch_size": 64} if algo == "ppo" else {"learning_starts": 10}
    return cls("MlpPolicy", env, device="cpu", seed=0, **extra, **kw)


def _last_layer(policy):
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    if isinstance(policy, SACPolicy):
        return policy.actor.mu
    if isinstance(policy, TD3Policy):
        return policy.actor.mu[-2]
    return policy.action_net


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_rest_action_and_its_fold_on_a_synthetic_policy(sb3, algo):
    """A policy whose last layer has zero weights and bias b outputs b at rest (PPO) or
    tanh(b) (SAC / TD3 squash their output): one over the 2 % tolerance fails, and folding
    its rest output leaves exactly zero there (also with observation normalisation)."""
    import torch

    from vibrogym.agents.saved_agent import AgentController, ObsNormalization

    model = _model(algo, policy_kwargs={"net_arch": [8]})
    layer = _last_layer(model.policy)
    b = np.array([0.3, -0.1])
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.copy_(torch.as_tensor(b))
    expected = b if algo == "ppo" else np.tanh(b)  # the policy's squashing, in closed form
    ctl = AgentController(model.policy)
    a = rest_action(ctl, model.observation_space.shape)
    np.testing.assert_allclose(a, expected, rtol=1e-6)
    assert np.max(np.abs(a)) > REST_TOLERANCE
    # a non-zero weight with a normalisation whose mean is not zero: rest != bias
    with torch.no_grad():
        layer.weight.normal_(0.0, 0.5)
    norm = ObsNormalization(
        True,
        False,
        np.array([0.4, -0.2]),
        np.array([2.0, 0.5]),
        10.0,
        np.zeros(()),
        np.ones(()),
        1.0,
        10.0,
        10.0,
        1e-8,
        0.99,
    )
    before = rest_action(AgentController(model.policy, norm), model.observation_space.shape)
    removed = fold_rest_bias(model.policy, norm)
    after = rest_action(AgentController(model.policy, norm), model.observation_space.shape)
    np.testing.assert_allclose(after, 0.0, atol=1e-6)
    squash = (lambda x: x) if algo == "ppo" else np.tanh
    np.testing.assert_allclose(squash(removed), before, rtol=1e-5)


class _GrowingSine:
    """A synthetic 'policy' that destabilises: a sine at the first mode whose amplitude
    grows linearly over the episode (a loop that amplifies its own response would do the
    same to the outputs)."""

    supports_batch = False

    def __init__(self, env):
        self.w = 2 * np.pi * env.unwrapped.evaluation_hints().mode_freqs_hz[0]
        self.dt, self.n = env.unwrapped.dt, env.unwrapped.core.episode_steps
        self.k = 0

    def reset(self, seed=None):
        self.k = 0

    def act(self, obs):
        self.k += 1
        return np.full(2, 0.5 * self.k / self.n * np.sin(self.w * self.k * self.dt))

    def episode_info(self):
        return {}


def test_long_horizon_passes_a_decaying_loop_and_flags_a_growing_one():
    from vibrogym import baselines
    from vibrogym.baselines.structural import OpenLoop

    def factory(**kw):
        return gym.make(ENV, **kw)

    ok = long_horizon(factory, lambda env: OpenLoop(env.action_space.shape), 0.5, seed=0)
    assert ok.length_s == pytest.approx(5.0) and ok.steps == ok.expected_steps == 1000
    assert ok.stable and ok.growth < 1.0, ok  # the damped structure after its impulse
    ref = reference_outputs(factory, "lqg", 5.0, 0, None)  # the nominal LQG, same episode
    bad = long_horizon(factory, _GrowingSine, 0.5, seed=0, reference=ref)
    assert not bad.stable and bad.growth > GROWTH_LIMIT, bad
    assert bad.verdict().startswith("destabilises")
    # the LQG's noise floor under the same sensor noise: the sine stays far above it
    assert bad.sustained and bad.rms_last > SUSTAIN_FACTOR * bad.reference_rms_last
    same = long_horizon(factory, lambda env: baselines.make("lqg", env), 0.5, seed=0, reference=ref)
    assert same.reference_rms_last == pytest.approx(same.rms_last, rel=1e-12)  # same loop
    assert same.stable and not same.sustained


def test_long_horizon_growth_under_late_forcing_is_judged_against_the_reference():
    """On the AMB the first validation draw steps its forces at 0.41 s, late in the first
    tenth (0-0.5 s) of the 5 s long-horizon episode: the stable PD alone grows 2.0x there by
    last/first tenth. Against the nominal LQG on the same episode (which grows the same
    way) it is stable; without a reference the growth alone decides (destabilises), and a
    loop ending well above the reference still destabilises."""
    from dataclasses import replace

    from vibrogym.baselines.structural import OpenLoop

    amb = "vibrogym/AMBSpindle-v1"
    options = {
        "speed_rpm": 7483.0,
        "unbalance_kg_m": 3.4e-6,
        "unbalance_phase": 2.79,
        "start_offset_std": 5e-6,
        "force_steps": [
            {"time": 0.4126, "force": [-0.33, 0.08, 0.55, 0.49]},
            {"time": 0.4183, "force": [0.42, -0.39, 0.53, -0.14]},
        ],
    }

    def factory(**kw):
        return gym.make(amb, **kw)

    ref = reference_outputs(factory, "lqg_amb", 5.0, 0, options)
    pd = long_horizon(
        factory,
        lambda env: OpenLoop(env.action_space.shape),
        0.5,
        seed=0,
        options=options,
        reference=ref,
    )
    assert pd.growth > 1.5 * GROWTH_LIMIT and not pd.terminated, pd
    assert pd.rms_last <= GROWTH_LIMIT * pd.reference_rms_last
    assert pd.stable and pd.verdict().startswith("stable"), pd.verdict()
    assert not replace(pd, reference_rms_last=None).stable  # growth alone
    assert not replace(pd, reference_rms_last=pd.rms_last / (1.01 * GROWTH_LIMIT)).stable


def _tiny_task_config(tmp_path, algo="ppo"):
    block = {
        **load_config(algo, ENV).to_dict(),
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 2,
        "n_envs": 2,
        "policy_kwargs": {"net_arch": [8]},
        "env_kwargs": {"obs_window": 3},
    }
    cfg = tmp_path / f"{algo}.yml"
    cfg.write_text(yaml.safe_dump({ENV: block}))
    return cfg


@pytest.fixture(scope="module")
def selected(sb3, tmp_path_factory):
    """A tiny PPO trained on inverted_l_impulse through the CLI, evaluated every rollout."""
    from vibrogym.commands import train as cmd

    tmp = tmp_path_factory.mktemp("sel")
    parser = argparse.ArgumentParser()
    cmd.add_parser(parser.add_subparsers())
    out = tmp / "agent"
    args = parser.parse_args(
        [
            "train",
            "--algo",
            "ppo",
            "--task",
            "inverted_l_impulse",
            "--config",
            str(_tiny_task_config(tmp)),
            "--total-steps",
            "384",
            "--seed",
            "4",
            "--output",
            str(out),
            "--no-progress",
            "--checkpoint-freq",
            "0",
            "--eval-freq",
            "128",
        ]
    )
    assert cmd.run(args) == 0
    return out


def test_selection_ships_the_best_validation_checkpoint(selected):
    """learning_curve.json has one point per evaluation; the selected step is the lowest
    validation score (the earliest on ties); the shipped agent replays that score on the
    validation runs, and its open-loop references equal the bench runner's costs."""
    from vibrogym.agents.saved_agent import SavedAgent
    from vibrogym.agents.validation import ValidationSet, validation_runs
    from vibrogym.evaluation.runner import run_job
    from vibrogym.evaluation.suites import ControllerSpec, Job

    task = load_task("inverted_l_impulse")
    curve = json.loads((selected / "learning_curve.json").read_text())
    steps = [p["step"] for p in curve["points"]]
    scores = [p["validation_score"] for p in curve["points"]]
    assert steps == [128, 256, 384]
    assert curve["selected_step"] == steps[int(np.argmin(scores))]  # argmin: first on ties
    assert [tuple(r) for r in curve["runs"]] == [(n, s) for n, _, s in validation_runs(task)]
    assert len(curve["runs"]) == len(task.validation.scenarios) * len(task.validation.seeds)
    agent = SavedAgent.load(selected)
    sel = agent.metadata["selection"]
    assert sel["step"] == curve["selected_step"] and sel["score"] == min(scores)
    assert sel["total_steps"] == 384 and agent.num_timesteps == 384
    vs = ValidationSet(task, agent.env_kwargs)
    try:
        score, per_run = vs.score(agent.controller())
    finally:
        vs.close()
    assert score == pytest.approx(sel["score"], rel=1e-9)
    assert np.mean(per_run) == pytest.approx(score, rel=1e-12)
    name, options, seed = vs.runs[3]
    job = Job(
        suite="t",
        env_id=ENV,
        scenario=name,
        controller="open_loop",
        seed=seed,
        scenario_options=options,
        controller_spec=ControllerSpec(label="open_loop", baseline="open_loop"),
        episode_length_s=task.episode_length_s,
        env_kwargs=task.env_kwargs,
    )
    assert run_job(job)[0]["lq_cost"] == pytest.approx(curve["open_loop_cost"][3], rel=1e-5)
    # folded: the deployed policy commands nothing at rest
    env = agent.make_env()
    assert np.max(np.abs(rest_action(agent.controller(env), env.observation_space.shape))) < 1e-6


def test_evaluate_plays_an_agent_in_its_trained_observation_setting(selected, capsys):
    """The agent was trained with obs_window 3; `evaluate --env` with the env's default
    window 1 still plays it with 3 (a window-1 env would not fit its policy)."""
    from vibrogym.cli import main

    assert main(["evaluate", "--env", ENV, "--controller", str(selected)]) == 0
    out = capsys.readouterr().out
    # as trained on the v2 task: its window, sensors, and the declared past commands
    assert "{'obs_window': 3, 'observation': 'sensors', 'obs_actions': True}" in out


def test_evaluate_finds_a_bundled_agent_by_its_suite_name(tmp_path, monkeypatch, capsys):
    """`reference_agents/ppo_1e5-inverted_l_impulse-s1` (the name the suites use) resolves
    from any working directory, and replays the LQ cost stored in its agent.json at training
    time on its evaluation scenario (a validation draw of its task, passed as scenario
    options) and episode length."""
    pytest.importorskip("stable_baselines3")
    from vibrogym.agents.saved_agent import SavedAgent
    from vibrogym.cli import main
    from vibrogym.agents.directory import resolve_agent_path

    monkeypatch.chdir(tmp_path)
    name = "reference_agents/ppo_1e5-inverted_l_impulse-s1"
    agent = SavedAgent.load(resolve_agent_path(name))
    stored, ev = agent.metrics["lq_cost"], agent.metadata["evaluation"]
    options = [
        a for k, v in ev["scenario"].items() for a in ("--scenario-option", f"{k}={json.dumps(v)}")
    ]
    assert (
        main(
            [
                "evaluate",
                "--env",
                ENV,
                "--controller",
                name,
                *options,
                "--seeds",
                str(ev["seed"]),
                "--episode-length-s",
                str(agent.env_kwargs["episode_length_s"]),
            ]
        )
        == 0
    )
    row = capsys.readouterr().out.strip().splitlines()[-1].split()
    assert float(row[2]) == pytest.approx(stored, rel=1e-3)  # printed with 4 digits


def test_check_agent_takes_the_task_its_agent_trained_on():
    """The long-horizon check plays the agent's training task's reference design: the caller
    passes that task (agents sit below tasks); a missing or another task is refused before
    anything is played."""
    from vibrogym.agents.directory import resolve_agent_path
    from vibrogym.errors import ParameterError

    d = resolve_agent_path("reference_agents/ppo_1e5-inverted_l_impulse-s1")
    with pytest.raises(
        ParameterError,
        match=r"trained on task 'inverted_l_impulse-v\d+', the "
        r"task given is none",
    ):
        check_agent(d)
    with pytest.raises(ParameterError, match=r"the task given is beam_impulse-v\d+"):
        check_agent(d, task=load_task("beam_impulse"))


def test_check_agent_refuses_a_biased_agent_and_the_board_flags_it(sb3, tmp_path):
    """A saved agent with a constant 0.3 at rest fails the check (written to checks.json)
    and gets a flag on the task board; an agent without checks.json gets a note only."""
    import torch

    from vibrogym.agents.saved_agent import save_agent
    from vibrogym.evaluation import task_board

    model = _model("ppo", policy_kwargs={"net_arch": {"pi": [], "vf": [8]}})
    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.copy_(torch.tensor([0.3, 0.0]))
    config = from_dict("ppo", ENV, {"env_kwargs": {"episode_length_s": 0.5}})
    save_agent(tmp_path / "biased", model, config, seed=1, evaluation={"scenario": None, "seed": 0})
    res = check_agent(tmp_path / "biased", write=True)
    np.testing.assert_allclose(res["rest_action"], [0.3, 0.0], atol=1e-7)
    assert not res["rest_ok"] and not res["ok"]
    assert "exceeds 2% of the action range" in res["reasons"][0]
    assert res["long_horizon"]["length_s"] == pytest.approx(5.0)
    (tmp_path / "unchecked").mkdir()
    flags, unchecked = task_board.agent_flags(
        {"ppo.s1": str(tmp_path / "biased"), "ppo.s2": str(tmp_path / "unchecked")}
    )
    assert len(flags) == 1 and flags[0].startswith("ppo.s1 at-rest action [0.3, 0.0]")
    assert unchecked == ["ppo.s2: no checks.json (at-rest action and long horizon not checked)"]
    from vibrogym.evaluation import statistics as st

    score = st.aggregate({"a": [1.0, 2.0]}, n_resamples=100)
    row = task_board.Row("ppo", "agent", (1, 2), score=score, flags=flags)
    assert task_board.cells(None, row)[1:3] == ["ppo", "agent (flagged)"]
    row.flags = []
    assert task_board.cells(None, row)[2] == "agent"


def test_validation_bands_are_median_and_iqr_over_seeds(tmp_path):
    """Four seeds scoring 1, 2, 3, 4 at every step: median 2.5, IQR 1.75-3.25 (numpy's
    linear percentiles); a seed without learning_curve.json is listed as missing."""
    from vibrogym.evaluation import html_report as H

    agents = {}
    for seed in (1, 2, 3, 4):
        d = tmp_path / f"s{seed}"
        d.mkdir()
        pts = [{"step": s, "validation_score": seed * (1.0 + s / 1000)} for s in (100, 200)]
        (d / "learning_curve.json").write_text(
            json.dumps({"points": pts, "selected_step": 100 * (1 + seed % 2)})
        )
        agents[f"mine+abcd1234.s{seed}"] = str(d)  # one submission's seeds (a user's)
    (tmp_path / "none").mkdir()
    agents["sac.s1"] = str(tmp_path / "none")
    bands, missing = H.validation_bands(agents)
    assert missing == ["sac.s1"] and list(bands) == ["mine+abcd1234"]
    b = bands["mine+abcd1234"]
    np.testing.assert_array_equal(b["steps"], [100, 200])
    np.testing.assert_allclose(b["median"], [2.5 * 1.1, 2.5 * 1.2])
    np.testing.assert_allclose(b["q25"], [1.75 * 1.1, 1.75 * 1.2])
    np.testing.assert_allclose(b["q75"], [3.25 * 1.1, 3.25 * 1.2])
    assert b["seeds"] == 4 and sorted(b["selected"]) == [100, 100, 200, 200]
    html = H.learning_section(agents)
    assert "alt='validation learning curves'" in html and "sac.s1" in html


def test_bundled_agents_of_a_task_are_those_trained_on_it(tmp_path, monkeypatch):
    """A task's board runs the bundled agents trained on that task where there are any, else
    those trained on no task; never another task's agents."""
    import shutil

    from vibrogym.agents.directory import resolve_agent_path
    from vibrogym.tasks import jobs

    src = resolve_agent_path("reference_agents/ppo_1e5-inverted_l_impulse-s1")
    for name, task in (("plain", None), ("payload", "inverted_l_payload-v1")):
        shutil.copytree(src, tmp_path / name)
        meta = json.loads((tmp_path / name / "agent.json").read_text())
        plain = {k: v for k, v in meta["evaluation"].items() if k != "task"}
        meta["evaluation"] = {**plain, **({"task": task} if task else {})}
        (tmp_path / name / "agent.json").write_text(json.dumps(meta))
    monkeypatch.setattr(jobs, "REFERENCE_AGENTS", tmp_path)
    assert jobs.bundled_agents(ENV, "inverted_l_payload-v1") == [tmp_path / "payload"]
    assert jobs.bundled_agents(ENV, "inverted_l_impulse-v1") == [tmp_path / "plain"]
    assert jobs.bundled_agents(ENV) == [tmp_path / "payload", tmp_path / "plain"]
    assert jobs.bundled_agents("vibrogym/AMBSpindle-v1", "amb_unbalance-v1") == []
