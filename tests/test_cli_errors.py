"""The CLI's promise: a user error prints one line on stderr and exits with status 2.

Every case of issue #20 ("Tracebacks today: ...") is driven through ``vibrogym.cli.main``
(the console script's function) and checked for exit status 2, exactly one line on stderr,
no "Traceback", and nothing on stdout (``evaluate`` used to print its table header before
the error). Programming errors keep their traceback; ``--debug`` shows it for user errors.
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vibrogym.cli import main
from vibrogym.evaluation.store import ResultStore

INVL = "vibrogym/InvertedL-v1"
REFERENCE_AGENT = (
    Path(__file__).resolve().parents[1] / "vibrogym/reference_agents/ppo_1e5-inverted_l_impulse-s1"
)


def run_cli(argv, capsys):
    """``(exit status, stdout, stderr)`` of ``vibrogym ARGV`` run in this process."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_user_error(argv, capsys, match: str):
    code, out, err = run_cli(argv, capsys)
    assert code == 2, (argv, code, out, err)
    assert "Traceback" not in err and "Traceback" not in out
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("vibrogym"), lines[0]
    assert match in lines[0], lines[0]
    assert out == "", out  # nothing printed before the error
    return lines[0]


@pytest.fixture(scope="module")
def empty_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "empty.sqlite"
    ResultStore(path).close()
    return path


@pytest.fixture
def agent_copy(tmp_path):
    """A copy of a committed reference agent, to damage."""

    def copy(name):
        dst = tmp_path / name
        shutil.copytree(REFERENCE_AGENT, dst)
        return dst

    return copy


@pytest.mark.parametrize(
    "argv, match",
    [
        (["evaluate", "--env", INVL, "--controller", "lqg", "--seeds", "-1"], "seed -1 is outside"),
        (["payload-experiment", "--seed", "-1"], "seed -1 is outside"),
        (["beam-study", "--seed", "-1"], "seed -1 is outside"),
        (["train", "--algo", "ppo", "--env", INVL, "--seed", "abc"], "not an integer seed"),
        (["evaluate", "--env", INVL, "--controller", "lqg", "--option", "k=[1"], "not valid YAML"),
        (["evaluate", "--env", INVL, "--controller", "lqg", "--option", "oops"], "key=value"),
        (
            ["evaluate", "--env", INVL, "--controller", "lqg", "--scenario-option", "speed=[1"],
            "--scenario-option",
        ),
        (["evaluate", "--env", INVL, "--controller", "lqgx"], "did you mean 'lqg'"),
        (
            ["evaluate", "--env", INVL, "--controller", "lqg", "--scenario", "nope"],
            "'nope' is not one",
        ),
        (
            ["evaluate", "--env", INVL, "--controller", "lqg", "--option", "k=1"],
            "unknown option(s) ['k']",
        ),
        (
            ["evaluate", "--env", INVL, "--controller", "lqg", "--scenario-option", "foo=1"],
            "unknown key(s) ['foo']",
        ),
        (
            [
                "evaluate",
                "--env",
                "vibrogym/AMBSpindle-v1",
                "--controller",
                "pid",
                "--scenario",
                "quick:impulse",
            ],
            "is not one of the env's",
        ),
        (
            ["evaluate", "--env", INVL, "--controller", "lqg", "--plugin", "no_such_plugin_module"],
            "no module named 'no_such_plugin_module'",
        ),
        (["evaluate", "--env", "vibrogym/InvertedL-v9", "--controller", "lqg"], "did you mean"),
        (
            ["leaderboard", "--store", Path(__file__).resolve().parents[1] / "README.md"],
            "not a vibrogym results store",
        ),
        (["leaderboard", "--store", "/nonexistent/x.sqlite"], "does not exist"),
        (["bench", "--suite", "nope"], "is not one of"),
    ],
)
def test_user_errors_are_one_line_exit_2(argv, match, capsys):
    assert_user_error(argv, capsys, match)


def test_file_and_directory_mixups(empty_store, tmp_path, capsys):
    assert_user_error(
        ["leaderboard", "--store", empty_store, "--output", tmp_path], capsys, "is a directory"
    )
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    assert_user_error(
        ["bench", "--store", blocker / "sub" / "q.sqlite", "--no-progress"],
        capsys,
        "is a file, not a directory",
    )
    assert_user_error(["leaderboard", "--store", tmp_path], capsys, "is a directory")


def test_damaged_agent_directories(agent_copy, capsys):
    pytest.importorskip("stable_baselines3")
    bad_config = agent_copy("bad_config")
    (bad_config / "config.yml").write_text("a: [1\n")
    assert_user_error(
        ["evaluate", "--env", INVL, "--controller", bad_config],
        capsys,
        "config.yml: not valid YAML",
    )
    truncated = agent_copy("truncated")
    data = (truncated / "policy.safetensors").read_bytes()
    (truncated / "policy.safetensors").write_bytes(data[: len(data) // 3])
    assert_user_error(
        ["evaluate", "--env", INVL, "--controller", truncated],
        capsys,
        "is not a readable safetensors file",
    )
    wrong_algo = agent_copy("wrong_algo")
    meta = json.loads((wrong_algo / "agent.json").read_text())
    (wrong_algo / "agent.json").write_text(json.dumps({**meta, "algo": "sac"}))
    assert_user_error(
        ["evaluate", "--env", INVL, "--controller", wrong_algo], capsys, "policy_spec"
    )
    assert_user_error(
        ["evaluate", "--env", "vibrogym/AMBSpindle-v1", "--controller", agent_copy("other_env")],
        capsys,
        "was trained on vibrogym/InvertedL-v1",
    )


def test_train_refuses_a_budget_below_one_rollout(capsys):
    pytest.importorskip("stable_baselines3")
    line = assert_user_error(
        ["train", "--algo", "ppo", "--env", INVL, "--total-steps", "100"],
        capsys,
        "less than one ppo rollout",
    )
    assert "2048" in line  # n_steps 256 x n_envs 8 of the shipped config
    assert_user_error(
        ["train", "--algo", "td3", "--env", INVL, "--total-steps", "100"], capsys, "learning_starts"
    )
    assert_user_error(
        [
            "train",
            "--algo",
            "ppo",
            "--env",
            INVL,
            "--total-steps",
            "4096",
            "--eval-scenario",
            "nope",
        ],
        capsys,
        "'nope' is not one of",
    )


def test_suite_errors_stop_before_any_job(tmp_path, capsys):
    """A suite naming an unknown baseline, or with a bad option in its last entry, fails at
    once: no job runs, no store is written."""
    entry = {
        "env": INVL,
        "episode_length_s": 0.5,
        "seeds": [0],
        "scenarios": {"impulse": {"options": {"name": "impulse"}}},
    }
    cases = [
        (
            {"jobs": [{**entry, "controllers": ["open_loop", "no_such_baseline"]}]},
            "'no_such_baseline' is not one of",
        ),
        (
            {
                "jobs": [
                    {**entry, "controllers": ["open_loop"]},
                    {**entry, "controllers": [{"baseline": "lqg", "options": {"gain": 1}}]},
                ]
            },
            "unknown option(s) ['gain']",
        ),
        (
            {
                "jobs": [
                    {**entry, "controllers": ["open_loop"]},
                    {
                        **entry,
                        "controllers": ["lqg"],
                        "scenarios": {"bad": {"options": {"excitation": {"kind": "kick"}}}},
                    },
                ]
            },
            "excitation[0].kind = 'kick'",
        ),
        (
            {"jobs": [{**entry, "controllers": ["open_loop"], "env_kwargs": {"tip_mass": 5.0}}]},
            "tip_mass",
        ),
    ]
    for i, (suite, match) in enumerate(cases):
        path = tmp_path / f"s{i}.yaml"
        path.write_text(json.dumps(suite))
        store = tmp_path / f"s{i}.sqlite"
        assert_user_error(
            ["bench", "--suite", path, "--store", store, "--no-progress"], capsys, match
        )
        assert not store.exists()


def test_programming_errors_keep_their_traceback(monkeypatch, capsys):
    from vibrogym.commands import list as list_cmd

    def broken(args):
        raise KeyError("a bug")

    monkeypatch.setattr(list_cmd, "run", broken)
    with pytest.raises(KeyError, match="a bug"):
        main(["list"])


def test_debug_shows_the_traceback_of_a_user_error(capsys):
    code, out, err = run_cli(["--debug", "evaluate", "--env", INVL, "--controller", "lqgx"], capsys)
    assert code == 2 and "Traceback" in err and err.strip().splitlines()[-1].startswith("vibrogym")
    code, _, err = run_cli(["evaluate", "--env", INVL, "--controller", "lqgx", "--debug"], capsys)
    assert code == 2 and "Traceback" in err


def test_closed_pipe_is_quiet(empty_store):
    """``vibrogym leaderboard --format csv | head -3``: the reader closes the pipe; the
    command stops quietly with 141 (128 + SIGPIPE, as `yes | head` does), no traceback."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "vibrogym.cli",
            "leaderboard",
            "--store",
            str(empty_store),
            "--format",
            "csv",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # before the child writes: its first write meets a closed pipe
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141
    assert err == "", err


def test_train_floors_its_periods_and_prints_strict_json(tmp_path, capsys):
    """A small budget is honoured in whole rollouts, with checkpoint and evaluation periods
    floored at one rollout (``--total-steps 100`` used to write 256 checkpoints in 2048
    steps), and the summary line is strict JSON (``Infinity`` for "did not settle" was not)."""
    pytest.importorskip("stable_baselines3")
    import yaml

    from vibrogym.agents.hyperparams import load_config
    from vibrogym.agents.train import check_budget, floor_frequency, rollout_steps

    ppo = load_config("ppo", INVL)
    assert rollout_steps(ppo) == 256 * 8 and check_budget(ppo, 3000) == 4096
    assert floor_frequency(20, ppo) == 2048 and floor_frequency(0, ppo) == 0
    sac = load_config("sac", INVL)
    assert rollout_steps(sac) == sac.n_envs and floor_frequency(1, sac) == sac.n_envs
    block = {
        "policy": "MlpPolicy",
        "n_envs": 2,
        "normalize": True,
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 1,
        "policy_kwargs": {"net_arch": [8]},
        "env_kwargs": {"episode_length_s": 0.25},
    }
    cfg = tmp_path / "ppo.yml"
    cfg.write_text(yaml.safe_dump({INVL: block}))
    out_dir = tmp_path / "agent"
    code, out, err = run_cli(
        [
            "train",
            "--algo",
            "ppo",
            "--env",
            INVL,
            "--config",
            cfg,
            "--total-steps",
            "300",
            "--seed",
            "1",
            "--output",
            out_dir,
            "--no-progress",
        ],
        capsys,
    )
    assert code == 0, err
    assert "300 steps on 2 copies (ppo runs 384: whole rollouts)" in out
    summary = json.loads(
        out.strip().splitlines()[-1], parse_constant=lambda c: pytest.fail(f"{c} is not JSON")
    )
    assert summary["num_timesteps"] == 384  # 3 rollouts of 64 x 2
    checkpoints = sorted((out_dir / "logs" / "checkpoints").glob("model_*_steps.zip"))
    assert [p.name for p in checkpoints] == [f"model_{k}_steps.zip" for k in (128, 256, 384)]
    steps = [e["step"] for e in json.loads((out_dir / "logs" / "evaluations.json").read_text())]
    assert steps == [128, 256, 384]
