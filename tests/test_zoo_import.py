"""rl-baselines3-zoo runs and SB3 archives reach the board: ``vibrogym convert --from-zoo``
and ``--from-sb3`` (:mod:`vibrogym.agents.zoo`).

The zoo run is built here in the zoo's own layout (``exp_manager.py``: ``<log>/<algo>/<env
name>_<id>/<env name>.zip``, ``<env name>/{args,config}.yml`` written by ``yaml.dump`` of an
``OrderedDict``, ``<env name>/vecnormalize.pkl`` by ``VecNormalize.save``) from a tiny SB3
PPO training, so the conversion is tested without rl_zoo3; the real ``rl_zoo3.train`` run, converted
and evaluated, is ``tests/test_agents.py::test_rl_zoo3_trains_a_vibrogym_env`` (``slow``,
skipped without rl_zoo3). Independent check: the converted
agent's actions equal SB3's own ``predict`` on the zoo's normalised observations
(``VecNormalize.normalize_obs``), step by step on a seeded episode.
"""

import json
import shutil
from collections import OrderedDict
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from vibrogym.cli import main

pytest.importorskip("stable_baselines3")
pytest.importorskip("safetensors")

ENV = "vibrogym/InvertedL-v1"
ENV_NAME = ENV.replace("/", "-")  # rl-zoo3's EnvironmentName (huggingface_sb3)
#: The env keywords of the run, given on the zoo's command line (``--env-kwargs``, kept in
#: ``args.yml``): a two-sample window, so a conversion that lost them fails on the shape.
ENV_KWARGS = {"obs_window": 2}


def _zoo_dump(path: Path, data: dict) -> None:
    """``yaml.dump`` of an ``OrderedDict`` with sorted keys, as rl-zoo3 writes both files
    (PyYAML's default Dumper: the ``!!python/object/apply:collections.OrderedDict`` tag)."""
    path.write_text(yaml.dump(OrderedDict(sorted(data.items()))), encoding="utf-8")


@pytest.fixture(scope="module")
def zoo_run(tmp_path_factory):
    """A finished zoo-layout PPO run (64 steps, normalised observations, seed 7) and its
    SB3 model and VecNormalize as trained."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    run = tmp_path_factory.mktemp("logs") / "ppo" / f"{ENV_NAME}_1"
    params = run / ENV_NAME
    params.mkdir(parents=True)
    venv = VecNormalize(
        make_vec_env(ENV, n_envs=1, seed=7, env_kwargs=ENV_KWARGS),
        norm_obs=True,
        norm_reward=False,
        gamma=0.99,
    )
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=64,
        batch_size=32,
        n_epochs=1,
        seed=7,
        policy_kwargs={"net_arch": [8, 8]},
        device="cpu",
    )
    model.learn(64)
    model.save(run / ENV_NAME)  # <env name>.zip
    venv.save(params / "vecnormalize.pkl")
    _zoo_dump(
        params / "config.yml",
        {
            "n_envs": 1,
            "n_timesteps": 64.0,
            "n_steps": 64,
            "batch_size": 32,
            "n_epochs": 1,
            "normalize": "{'norm_obs': True, 'norm_reward': False}",
            "policy": "MlpPolicy",
            "policy_kwargs": "dict(net_arch=[8, 8])",
        },
    )
    _zoo_dump(
        params / "args.yml",
        {
            "algo": "ppo",
            "env": ENV,
            "env_kwargs": dict(ENV_KWARGS),
            "seed": 7,
            "n_timesteps": -1,
            "log_folder": str(run.parents[1]),
            "hyperparams": None,
            "gym_packages": ["vibrogym"],
            "trained_agent": "",
            "vec_env": "dummy",
        },
    )
    (params / "command.txt").write_text("python -m rl_zoo3.train --algo ppo ...")
    return run, model, venv


def _copy(zoo_run, tmp_path) -> Path:
    run = tmp_path / "logs" / "ppo" / zoo_run[0].name
    shutil.copytree(zoo_run[0], run)
    return run


def test_zoo_files_carry_the_ordered_dict_tag(zoo_run):
    """The fixture writes what rl-zoo3 writes: a plain ``yaml.safe_load`` refuses it."""
    text = (zoo_run[0] / ENV_NAME / "args.yml").read_text()
    assert text.startswith("!!python/object/apply:collections.OrderedDict")
    with pytest.raises(yaml.YAMLError):
        yaml.safe_load(text)


def test_convert_from_zoo_needs_the_trust_opt_in(zoo_run, tmp_path, capsys):
    out = tmp_path / "agent"
    assert main(["convert", "--from-zoo", str(zoo_run[0]), "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert "is a pickle" in err or "are pickles" in err, err
    assert "--trust-agent" in err and not out.exists()


def test_zoo_run_converts_and_plays_as_sb3(zoo_run, tmp_path, capsys):
    """One command converts the run; the agent records the run's env kwargs, seed,
    normalisation and scaled observations, and acts as SB3's ``predict`` on the zoo's
    normalised observations (the same network: float32 rounding of the normalisation at
    most, measured 0 here)."""
    from vibrogym.agents.saved_agent import SavedAgent
    from vibrogym.rollout import rollout

    run, model, venv = zoo_run
    out = tmp_path / "agent"
    assert (
        main(
            [
                "convert",
                "--from-zoo",
                str(run),
                "--output",
                str(out),
                "--trust-agent",
                "--name",
                "zoo_ppo",
            ]
        )
        == 0
    )
    assert "vibrogym evaluate" in capsys.readouterr().out
    agent = SavedAgent.load(out)
    meta = agent.metadata
    assert (agent.algo, agent.env_id, agent.env_kwargs, agent.seed, agent.name) == (
        "ppo",
        ENV,
        ENV_KWARGS,
        7,
        "zoo_ppo",
    )
    assert meta["normalize"] and meta["observation_scaled"] and agent.observation_scaled
    assert agent.num_timesteps == model.num_timesteps == 64
    assert meta["source"]["kind"] == "rl_zoo3" and meta["source"]["zoo_model"] == "final"
    assert agent.config[ENV]["policy_kwargs"] == "dict(net_arch=[8, 8])"  # kept as data
    assert not list(out.glob("*.pkl")) and not list(out.glob("*.zip"))  # nothing pickled
    env = agent.make_env()
    ctrl = agent.controller(env)
    assert ctrl.legacy_scale is None  # scaled observations: fed as observed
    ep = rollout(env, ctrl, seed=3)
    obs = np.asarray(ep.observations[: len(ep.actions)])
    want, _ = model.predict(venv.normalize_obs(obs.astype(np.float32)), deterministic=True)
    np.testing.assert_allclose(ep.actions, np.clip(want, -1, 1), rtol=0, atol=1e-6)
    assert np.abs(ep.actions).max() > 0  # the check is not vacuous


def test_a_zoo_agent_is_scored_by_evaluate(zoo_run, tmp_path, capsys):
    """The acceptance's path: convert, then ``vibrogym evaluate`` plays it (no trust needed
    afterwards) and prints its metrics; the run itself, or its bare zip, is refused with the
    conversion command to run."""
    for path, hint in (
        (zoo_run[0], "vibrogym convert --from-zoo"),
        (zoo_run[0] / f"{ENV_NAME}.zip", "vibrogym convert --from-sb3"),
    ):
        assert main(["evaluate", "--env", ENV, "--controller", str(path)]) == 2
        assert hint in capsys.readouterr().err
    out = tmp_path / "agent"
    assert (
        main(
            [
                "convert",
                "--from-zoo",
                str(zoo_run[0] / ENV_NAME),
                "--output",
                str(out),
                "--trust-agent",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["evaluate", "--env", ENV, "--controller", str(out), "--seeds", "0"]) == 0
    text = capsys.readouterr().out
    assert "lq_cost" in text and "agent" in text.lower(), text


def test_a_converted_agent_is_a_submission_of_its_own(zoo_run, tmp_path, capsys):
    """Without ``--name`` the submission is named as ``train`` names a run
    (``<algo>-<env>-<steps>``); a bundled family's name (``ppo``) is refused before anything
    is read, so a converted agent never joins a bundled row."""
    from vibrogym.agents.saved_agent import SavedAgent
    from vibrogym.agents.submission import submission

    assert (
        main(
            [
                "convert",
                "--from-zoo",
                str(zoo_run[0]),
                "--trust-agent",
                "--output",
                str(tmp_path / "x"),
                "--name",
                "ppo",
            ]
        )
        == 2
    )
    assert "bundled reference agent family" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    out = tmp_path / "ppo"  # a directory name is no submission name
    assert (
        main(["convert", "--from-zoo", str(zoo_run[0]), "--trust-agent", "--output", str(out)]) == 0
    )
    assert SavedAgent.load(out).metadata["name"] == "ppo-vibrogym-InvertedL-v1-64"
    assert submission(out).family.startswith("ppo-vibrogym-InvertedL-v1-64+")


def test_an_agent_json_without_the_flag_follows_its_env_version(zoo_run, tmp_path):
    """The silent x8 of issue 30: a hand-written ``agent.json`` without
    ``observation_scaled`` of a v1 agent is played on scaled observations (its
    ``env_version``), a v0 one on physical units, as before."""
    from vibrogym.agents.saved_agent import SavedAgent

    out = tmp_path / "agent"
    assert (
        main(["convert", "--from-zoo", str(zoo_run[0]), "--output", str(out), "--trust-agent"]) == 0
    )
    meta = json.loads((out / "agent.json").read_text())
    del meta["observation_scaled"]
    (out / "agent.json").write_text(json.dumps(meta))
    agent = SavedAgent.load(out)
    assert agent.observation_scaled and agent.controller().legacy_scale is None
    meta["env_version"] = 0
    (out / "agent.json").write_text(json.dumps(meta))
    agent = SavedAgent.load(out)
    assert not agent.observation_scaled
    np.testing.assert_array_equal(
        agent.controller().legacy_scale, agent.make_env().unwrapped.observation_scale
    )


def test_convert_from_sb3_matches_the_zoo_conversion(zoo_run, tmp_path):
    """A bare SB3 archive with its env, env kwargs and VecNormalize given on the command
    line gives the same agent as the zoo route (same weights, same normalisation)."""
    from vibrogym.agents.saved_agent import SavedAgent

    run = zoo_run[0]
    a, b = tmp_path / "zoo", tmp_path / "sb3"
    assert main(["convert", "--from-zoo", str(run), "--output", str(a), "--trust-agent"]) == 0
    assert (
        main(
            [
                "convert",
                "--from-sb3",
                str(run / f"{ENV_NAME}.zip"),
                "--algo",
                "ppo",
                "--env",
                ENV,
                "--env-kwargs",
                "{obs_window: 2}",
                "--vecnormalize",
                str(run / ENV_NAME / "vecnormalize.pkl"),
                "--output",
                str(b),
                "--trust-agent",
            ]
        )
        == 0
    )
    assert (a / "policy.safetensors").read_bytes() == (b / "policy.safetensors").read_bytes()
    na, nb = SavedAgent.load(a).normalization(), SavedAgent.load(b).normalization()
    np.testing.assert_array_equal(na.obs_mean, nb.obs_mean)
    np.testing.assert_array_equal(na.obs_var, nb.obs_var)
    assert SavedAgent.load(b).env_kwargs == ENV_KWARGS


def _edit(path: Path, **changes) -> None:
    """Rewrite a zoo YAML file (its tag kept) with ``changes``."""
    from vibrogym.agents.zoo import _read_zoo_yaml

    _zoo_dump(path, {**_read_zoo_yaml(path), **changes})


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda p: _edit(p / "args.yml", algo="dqn"), "algo 'dqn' is not one of"),
        (lambda p: _edit(p / "args.yml", env="os:system"), "module:Name"),
        (lambda p: _edit(p / "args.yml", env="CartPole-v1"), "not a vibrogym env"),
        (
            lambda p: _edit(
                p / "config.yml", env_wrapper="gymnasium.wrappers.FrameStackObservation"
            ),
            "env_wrapper",
        ),
        (lambda p: (p / "vecnormalize.pkl").unlink(), "vecnormalize.pkl is missing"),
        (lambda p: (p.parent / f"{ENV_NAME}.zip").unlink(), "has no vibrogym-InvertedL-v1.zip"),
        (lambda p: _edit(p / "args.yml", env_kwargs={"obs_window": 3}), "observes"),
    ],
)
def test_a_zoo_run_that_cannot_be_replayed_is_refused(zoo_run, tmp_path, capsys, damage, message):
    params = _copy(zoo_run, tmp_path) / ENV_NAME
    damage(params)
    out = tmp_path / "agent"
    assert (
        main(["convert", "--from-zoo", str(params.parent), "--output", str(out), "--trust-agent"])
        == 2
    )
    err = capsys.readouterr().err
    assert message in err, err
    assert not out.exists()


def test_python_tags_in_zoo_yaml_never_run(zoo_run, tmp_path, capsys):
    """Only the ``OrderedDict`` tag is read (as a dict): any other Python tag in args.yml
    or config.yml is refused before anything is built, with or without the opt-in."""
    marker = tmp_path / "ran"
    payload = f"!!python/object/apply:os.system ['touch {marker}']\n"
    for name in ("args.yml", "config.yml"):
        params = _copy(zoo_run, tmp_path / name) / ENV_NAME
        (params / name).write_text(payload)
        assert (
            main(
                [
                    "convert",
                    "--from-zoo",
                    str(params),
                    "--output",
                    str(tmp_path / name / "out"),
                    "--trust-agent",
                ]
            )
            == 2
        )
        assert "OrderedDict" in capsys.readouterr().err
        assert not marker.exists()


@pytest.mark.parametrize("algo", ["sac", "td3", "recurrent_ppo"])
def test_every_zoo_algorithm_converts_and_acts_as_sb3(algo, tmp_path):
    """``--from-sb3`` (the zoo route's converter) for the other algorithms vibrogym rebuilds
    (rl-zoo3's ``sac``, ``td3``, ``ppo_lstm``): 64 training steps without normalisation, then
    the converted agent's actions equal SB3's ``predict`` along a seeded episode (recurrent
    PPO: with its LSTM state carried, ``episode_start`` on the first step)."""
    import torch

    from vibrogym.agents.saved_agent import SavedAgent
    from vibrogym.agents.train import algo_class
    from vibrogym.rollout import rollout

    torch.set_num_threads(1)
    env = gym.make(ENV, episode_length_s=0.2)
    kwargs = (
        {"n_steps": 32, "batch_size": 32, "n_epochs": 1}
        if algo == "recurrent_ppo"
        else {"learning_starts": 16, "batch_size": 16}
    )
    policy = "MlpLstmPolicy" if algo == "recurrent_ppo" else "MlpPolicy"
    arch = (
        {"lstm_hidden_size": 8, "net_arch": [8]}
        if algo == "recurrent_ppo"
        else {"net_arch": [8, 8]}
    )
    model = algo_class(algo)(policy, env, seed=5, device="cpu", policy_kwargs=arch, **kwargs)
    model.learn(64)
    model.save(tmp_path / "model")
    out = tmp_path / "agent"
    assert (
        main(
            [
                "convert",
                "--from-sb3",
                str(tmp_path / "model.zip"),
                "--algo",
                algo,
                "--env",
                ENV,
                "--env-kwargs",
                "{episode_length_s: 0.2}",
                "--output",
                str(out),
                "--trust-agent",
            ]
        )
        == 0
    )
    agent = SavedAgent.load(out)
    assert agent.algo == algo and not agent.metadata["normalize"] and agent.observation_scaled
    ep = rollout(env, agent.controller(env), seed=2)
    state, want = None, []
    for k, obs in enumerate(ep.observations[: len(ep.actions)]):
        a, state = model.predict(
            obs, state=state, episode_start=np.array([k == 0]), deterministic=True
        )
        want.append(a)
    np.testing.assert_allclose(ep.actions, np.clip(want, -1, 1), rtol=0, atol=1e-6)
