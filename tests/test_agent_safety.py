"""Safe agent format: converting a legacy SB3 zip gives an agent that acts exactly like
the zip, and a crafted pickle payload in a legacy zip never runs without the explicit opt-in.

The fixtures under tests/data/legacy_agents/ are legacy (format 1) agent directories of the
v0-trained inverted-L reference agents, one per algorithm (``model.zip``, the pickled SB3
archive, with its ``agent.json`` and normalisation). They were trained before the envs
scaled their observations and before the anti-aliasing filter, so they are played with the
settings they need: ``antialias_order: 0`` (their ``env_kwargs``) and the observations
multiplied back to physical units (``legacy_scale``, which ``SavedAgent.controller`` applies
to any agent without ``observation_scaled``).
"""

import base64
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from vibrogym.cli import main

pytest.importorskip("stable_baselines3")
pytest.importorskip("safetensors")

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "vibrogym" / "reference_agents"
LEGACY = ROOT / "tests" / "data" / "legacy_agents"  # trusted fixtures: our own v0 agents
ENV = "vibrogym/InvertedL-v1"
NAMES = sorted(p.name for p in LEGACY.iterdir() if (p / "model.zip").is_file())


def _converted(tmp_path, name):
    """The legacy fixture ``name``, its SB3 model (unpickled: trusted) and its conversion
    (a copy in ``tmp_path`` converted with ``vibrogym.agents.convert``)."""
    from vibrogym.agents.convert import main as convert
    from vibrogym.agents.saved_agent import SavedAgent

    legacy = SavedAgent.load(LEGACY / name)
    assert legacy.is_legacy and not legacy.observation_scaled
    d = tmp_path / name
    shutil.copytree(LEGACY / name, d)
    assert convert(["--trust-agent", str(d)]) == 0
    agent = SavedAgent.load(d)
    assert not agent.is_legacy and not (d / "model.zip").exists()
    assert agent.metadata["format_version"] == 2 and "policy_spec" in agent.metadata
    return legacy, legacy.load_model(trust=True), agent


def _returns(legacy, model, agent, **env_kwargs):
    """Returns of the legacy model and the converted agent on the evaluation seed of
    ``agent.json``, both with the v0 settings (env_kwargs, legacy_scale)."""
    from vibrogym.agents.saved_agent import AgentController
    from vibrogym.rollout import rollout

    ev = agent.metadata["evaluation"]
    out = []
    safe = agent.controller()
    assert safe.legacy_scale is not None  # v0-trained: physical-unit observations
    for controller in (
        AgentController(model, legacy.normalization(), legacy_scale=safe.legacy_scale),
        safe,
    ):
        env = agent.make_env(**env_kwargs)
        out.append(rollout(env, controller, seed=ev["seed"], options=ev["scenario"]).episode_return)
    return out


def test_legacy_fixtures_cover_every_algorithm():
    from vibrogym.agents.saved_agent import ALGOS

    assert sorted(n.split("-")[0] for n in NAMES) == sorted(ALGOS)


@pytest.mark.parametrize("name", NAMES)
def test_converted_legacy_agent_acts_like_its_zip(tmp_path, name):
    """Same actions (bit for bit: zero tolerance) on 500 normalised observations (a
    sequence for the LSTM), and the same return on a short episode of the agent's own
    scenario with the v0 settings (the full evaluation episodes: the slow test below)."""
    legacy, model, agent = _converted(tmp_path, name)
    policy = agent.load_policy()
    obs = np.random.default_rng(0).normal(0.0, 2.0, (500, *agent.metadata["observation_shape"]))
    obs = obs.astype(np.float32)
    if agent.algo == "recurrent_ppo":
        state_a = state_b = None
        start = np.ones(1, dtype=bool)
        for o in obs:
            a, state_a = model.predict(
                o[None], state=state_a, episode_start=start, deterministic=True
            )
            b, state_b = policy.predict(
                o[None], state=state_b, episode_start=start, deterministic=True
            )
            np.testing.assert_array_equal(a, b)
            start = np.zeros(1, dtype=bool)
    else:
        np.testing.assert_array_equal(
            model.predict(obs, deterministic=True)[0], policy.predict(obs, deterministic=True)[0]
        )
    # the LSTM agent's scenario (payload change) has impulses at 1.0 s and 3.6 s
    a, b = _returns(
        legacy, model, agent, episode_length_s=3.7 if agent.algo == "recurrent_ppo" else 0.25
    )
    assert a == b


@pytest.mark.slow  # ~1 min on 2 shared cores
@pytest.mark.parametrize("name", NAMES)
def test_converted_legacy_agent_has_the_zips_evaluation_return(tmp_path, name):
    """The evaluation episode of agent.json (scenario, seed, full length): equal returns."""
    a, b = _returns(*_converted(tmp_path, name))
    assert a == b


def _malicious_agent(tmp_path: Path, marker: Path) -> Path:
    """A copy of the legacy PPO fixture whose model.zip ``data`` entry carries a pickle
    that writes ``marker`` when unpickled."""

    class Payload:
        def __reduce__(self):
            return (exec, (f"open({str(marker)!r}, 'w').write('pwned')",))

    d = tmp_path / "evil-InvertedL"
    shutil.copytree(LEGACY / "ppo-InvertedL-v0", d, ignore=shutil.ignore_patterns("model.zip"))
    with (
        zipfile.ZipFile(LEGACY / "ppo-InvertedL-v0" / "model.zip") as src,
        zipfile.ZipFile(d / "model.zip", "w") as dst,
    ):
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "data":
                entries = json.loads(data)
                entries["policy_class"][":serialized:"] = base64.b64encode(
                    pickle.dumps(Payload())
                ).decode()
                data = json.dumps(entries).encode()
            dst.writestr(item, data)
    return d


def test_the_payload_is_real_with_the_opt_in(tmp_path):
    """Control: with trust=True the crafted zip does run its code (so the tests below
    would see it if the default path unpickled)."""
    from vibrogym.agents.saved_agent import SavedAgent

    marker = tmp_path / "ran"
    agent = SavedAgent.load(_malicious_agent(tmp_path, marker))
    with pytest.raises(Exception):  # noqa: B017 (the payload replaced the policy class)
        agent.controller(trust=True)
    assert marker.read_text() == "pwned"


def test_malicious_zip_does_not_run_in_evaluate_or_bench(tmp_path, capsys):
    from vibrogym.agents.saved_agent import SavedAgent, UntrustedAgentError

    marker = tmp_path / "ran"
    evil = _malicious_agent(tmp_path, marker)
    with pytest.raises(UntrustedAgentError, match="unpickling runs any code"):
        SavedAgent.load(evil).controller(gym.make(ENV))
    assert main(["evaluate", "--env", ENV, "--controller", str(evil)]) == 2
    err = capsys.readouterr().err
    assert "legacy agent" in err and "--trust-agent" in err
    suite = {
        "name": "evil",
        "defaults": {"seeds": [0, 1], "controllers": ["open_loop", str(evil)]},
        "jobs": [{"env": ENV, "episode_length_s": 0.2, "scenarios": {"default": {}}}],
    }
    path = tmp_path / "evil.yaml"
    path.write_text(json.dumps(suite))
    db = tmp_path / "r.sqlite"
    assert (
        main(
            [
                "bench",
                "--suite",
                str(path),
                "--store",
                str(db),
                "--no-progress",
                "--agent",
                str(evil),
            ]
        )
        == 2
    )  # refused before anything runs
    assert "--trust-agent" in capsys.readouterr().err
    # A suite listing the directory: refused by the preflight before any worker starts.
    assert (
        main(
            [
                "bench",
                "--suite",
                str(path),
                "--store",
                str(db),
                "--no-progress",
                "--workers",
                "2",
                "--no-leaderboard",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "legacy agent" in err and "--trust-agent" in err
    assert not marker.exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--task", "inverted_l_impulse", "--agent", "EVIL"],
        ["evaluate", "--env", ENV, "--controller", "EVIL", "--seeds", "0", "1"],
        ["bench", "--task", "inverted_l_impulse", "--agent", "EVIL", "--store", "STORE"],
        ["bench", "--suite", "quick", "--agent", "EVIL", "--store", "STORE"],
        [
            "train",
            "--algo",
            "ppo",
            "--env",
            ENV,
            "--total-steps",
            "2000",
            "--resume",
            "EVIL",
            "--output",
            "OUT",
        ],
        ["convert", "EVIL"],
    ],
    ids=["evaluate-task", "evaluate", "bench-task", "bench-suite", "train-resume", "convert"],
)
def test_no_entry_point_runs_the_payload_without_the_opt_in(tmp_path, capsys, argv):
    """Every CLI entry point that takes an agent directory, with a crafted pickle in it:
    refused with one line naming ``--trust-agent``, and the payload's marker never appears."""
    from vibrogym.agents.convert import main as convert

    marker = tmp_path / "ran"
    evil = _malicious_agent(tmp_path, marker)
    subs = {"EVIL": str(evil), "STORE": str(tmp_path / "r.sqlite"), "OUT": str(tmp_path / "o")}
    argv = [subs.get(a, a) for a in argv]
    code = (
        convert(argv[1:])
        if argv[0] == "convert"
        else main(
            argv
            + ["--no-progress"]
            * (argv[0] in ("bench", "train", "evaluate") and "--task" in argv or argv[0] == "train")
        )
    )
    err = capsys.readouterr().err
    assert code == 2 and "--trust-agent" in err and "Traceback" not in err, (code, err)
    assert not marker.exists()


def test_train_resume_refuses_pickles_without_the_opt_in(tmp_path, capsys):
    """``train --resume`` from a crafted checkpoint zip or legacy agent directory stops
    before unpickling; with ``--trust-agent`` (the control) the payload does run."""
    from vibrogym.agents.hyperparams import load_config
    from vibrogym.agents.train import train

    marker = tmp_path / "ran"
    evil = _malicious_agent(tmp_path, marker)
    ckpt = tmp_path / "checkpoints" / "model_1000_steps.zip"
    ckpt.parent.mkdir()
    shutil.copy(evil / "model.zip", ckpt)
    for resume in (evil, evil / "model.zip", ckpt):
        assert (
            main(
                [
                    "train",
                    "--algo",
                    "ppo",
                    "--env",
                    ENV,
                    "--total-steps",
                    "2000",
                    "--resume",
                    str(resume),
                    "--output",
                    str(tmp_path / "out"),
                    "--no-progress",
                ]
            )
            == 2
        )
        err = capsys.readouterr().err
        assert "unpickling runs any code" in err and "--trust-agent" in err, err
        assert not marker.exists()
    with pytest.raises(Exception):  # noqa: B017 (the payload replaced the policy class)
        train(
            load_config("ppo", ENV).replace(n_timesteps=2000, normalize=False),
            tmp_path / "out",
            seed=0,
            resume=ckpt,
            progress=False,
            checkpoint_freq=0,
            trust_resume=True,
        )
    assert marker.read_text() == "pwned"


@pytest.mark.parametrize(
    "change, message",
    [
        (
            lambda m: m["policy_spec"]["kwargs"].update(activation_fn={"class": "system"}),
            "activation_fn .* is not one of",
        ),
        (lambda m: m["policy_spec"].update({"class": "Popen"}), "is not the class of ppo policy"),
        (lambda m: m["policy_spec"]["kwargs"].update(net_arch=[10**9]), "net_arch"),
        (
            lambda m: m["policy_spec"]["kwargs"].update(net_arch=[32, 32]),
            "does not match the policy",
        ),
        (lambda m: m["policy_spec"]["kwargs"]["observation_space"].update(dtype="object"), "dtype"),
        (lambda m: m["policy_spec"]["kwargs"].update(no_such_argument=1), "do not fit"),
    ],
)
def test_a_tampered_policy_spec_is_refused(tmp_path, change, message):
    """Nothing is looked up by a name from the file outside the allow-lists, a hostile
    size cannot allocate a huge network, and weights must fit the described architecture."""
    from vibrogym.agents.saved_agent import AgentFormatError, SavedAgent

    d = tmp_path / "agent"
    shutil.copytree(REFERENCE / "ppo_1e5-inverted_l_impulse-s1", d)
    meta = json.loads((d / "agent.json").read_text())
    change(meta)
    (d / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(AgentFormatError, match=message):
        SavedAgent.load(d).controller()
    (d / "policy.safetensors").write_bytes(b"\x00" * 64)
    (d / "agent.json").write_text(
        (REFERENCE / "ppo_1e5-inverted_l_impulse-s1" / "agent.json").read_text()
    )
    with pytest.raises(AgentFormatError, match="not a readable safetensors file"):
        SavedAgent.load(d).controller()


@pytest.mark.parametrize("dtype", ["bool", "int8"])
def test_weights_of_another_dtype_are_refused_not_cast(tmp_path, dtype):
    """A BOOL or I8 tensor would be cast by ``load_state_dict`` without a word."""
    import torch
    from safetensors.torch import load_file, save_file

    from vibrogym.agents.saved_agent import AgentFormatError, SavedAgent

    d = tmp_path / "agent"
    shutil.copytree(REFERENCE / "ppo_1e5-inverted_l_impulse-s1", d)
    state = load_file(str(d / "policy.safetensors"))
    first = sorted(state)[0]
    state[first] = state[first].to(getattr(torch, dtype))
    save_file(state, str(d / "policy.safetensors"))
    with pytest.raises(AgentFormatError, match=f"tensor {first!r} is stored as torch.{dtype}"):
        SavedAgent.load(d).controller()


_MEMORY_PROBE = """
import json, resource, sys
from vibrogym.agents.saved_agent import AgentFormatError, SavedAgent
import torch, stable_baselines3, sb3_contrib  # imported before the baseline is taken
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
try:
    SavedAgent.load(sys.argv[1]).controller()
    print(json.dumps({"refused": None}))
except AgentFormatError as exc:
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    print(json.dumps({"refused": str(exc), "grown_kib": grown}))
"""


@pytest.mark.parametrize(
    "source, change",
    [
        (
            "sac-inverted_l_impulse-s3",  # 16 critics of 16 layers of 4096: ~15 GiB if allocated
            lambda kw: kw.update(n_critics=16, net_arch=[4096] * 16),
        ),
        (
            "recurrent_ppo-inverted_l_payload-s1",  # a 4096-wide LSTM over 16 layers
            lambda kw: kw.update(lstm_hidden_size=4096, n_lstm_layers=16),
        ),
    ],
)
def test_a_memory_bomb_spec_is_refused_before_allocation(tmp_path, source, change):
    """A few-kB agent.json that describes a huge network within the width / depth caps is
    refused on its parameter count, counted on torch's meta device: the process grows by
    less than 100 MB (peak RSS, measured in a fresh interpreter)."""
    import subprocess
    import sys

    d = tmp_path / "agent"
    shutil.copytree(REFERENCE / source, d)
    meta = json.loads((d / "agent.json").read_text())
    change(meta["policy_spec"]["kwargs"])
    (d / "agent.json").write_text(json.dumps(meta))
    assert (d / "agent.json").stat().st_size < 8000
    out = subprocess.run(
        [sys.executable, "-c", _MEMORY_PROBE, str(d)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    result = json.loads(out.splitlines()[-1])
    assert result["refused"] and "parameters, more than the" in result["refused"]
    assert result["grown_kib"] < 100 * 1024, result
