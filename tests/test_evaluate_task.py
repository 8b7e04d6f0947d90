"""``vibrogym evaluate --task``: one row of a task's board with the board's own numbers, on a
small version of a bundled task (1 s episodes, one test scenario x 2 seeds), and the
``leaderboard --task`` store defaults.
"""

import csv
import io
import json

import pytest

from vibrogym.cli import main
from vibrogym.tasks.spec import TASKS_DIR

from small_tasks import small_impulse_task

AGENT = TASKS_DIR.parents[1] / "reference_agents" / "ppo_1e5-inverted_l_impulse-s1"


@pytest.fixture(scope="module")
def small_task(tmp_path_factory):
    """``inverted_l_impulse`` cut down: 1 s episodes, one test scenario x 2 seeds, one
    validation sample x 1 seed, lqg tuned on a 2-point grid."""
    return small_impulse_task(
        tmp_path_factory.mktemp("task"), ["open_loop", "lqg", "bound_clairvoyant_lqg"]
    )[0]


def _json(capsys, argv):
    assert main(argv + ["--format", "json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_an_agent_row_has_the_board_numbers(small_task, tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    store = tmp_path / "t.sqlite"
    out = _json(
        capsys,
        ["evaluate", "--task", str(small_task), "--agent", str(AGENT), "--store", str(store)],
    )
    rows = {r["controller"]: r for r in out["rows"]}
    assert out["controller"] == "ppo_1e5" and out["split"] == "test"
    assert set(rows) == {"open_loop", "bound_clairvoyant_lqg", "ppo_1e5"}
    agent = rows["ppo_1e5"]
    assert agent["n_runs"] == 2 and agent["kind"] == "agent"
    assert agent["score_low"] <= agent["score_iqm"] <= agent["score_high"]
    assert rows["open_loop"]["score_iqm"] == 1.0 and rows["open_loop"]["normalised_iqm"] == 0.0
    assert rows["bound_clairvoyant_lqg"]["normalised_iqm"] == 1.0
    assert [p["scenario"] for p in out["per_scenario"]] == ["short_vertical", "all"]
    assert out["per_scenario"][-1]["score_iqm"] == agent["score_iqm"]
    assert out["jobs"] == {"total": 6, "skipped": 0, "done": 6, "failed": 0}
    # the same store read by the task board gives the same row, and a rerun reuses every run
    assert (
        main(["leaderboard", "--task", str(small_task), "--store", str(store), "--format", "csv"])
        == 0
    )
    board = {r["controller"]: r for r in csv.DictReader(io.StringIO(capsys.readouterr().out))}
    assert float(board["ppo_1e5"]["score_iqm"]) == agent["score_iqm"]
    assert float(board["ppo_1e5"]["normalised_high"]) == agent["normalised_high"]
    again = _json(
        capsys,
        ["evaluate", "--task", str(small_task), "--controller", str(AGENT), "--store", str(store)],
    )
    assert again["jobs"]["skipped"] == 6 and again["rows"] == out["rows"]


def test_a_tuned_baseline_plays_its_published_row_and_validation_split(small_task, capsys):
    out = _json(
        capsys,
        ["evaluate", "--task", str(small_task), "--controller", "lqg", "--split", "validation"],
    )
    row = out["rows"][-1]
    assert (out["controller"], row["kind"], row["split"]) == (
        "lqg.published",
        "published",
        "validation",
    )
    assert row["n_runs"] == 1 and 0 < row["score_iqm"] < 1  # LQG beats the open loop
    assert (
        main(
            [
                "evaluate",
                "--task",
                str(small_task),
                "--controller",
                "lqg",
                "--option",
                "control_weight_scale=0.5",
                "--format",
                "csv",
            ]
        )
        == 0
    )
    (line,) = [
        r
        for r in csv.DictReader(io.StringIO(capsys.readouterr().out))
        if r["controller"].startswith("lqg.g")
    ]  # the options' grid label
    assert line["split"] == "test" and float(line["score_iqm"]) > 0


def test_the_table_shows_the_board_columns_and_a_mean_row(small_task, capsys):
    assert main(["evaluate", "--task", str(small_task), "--controller", "open_loop"]) == 0
    out = capsys.readouterr().out
    assert "| controller | kind | seeds | runs | train steps | cost_ratio IQM [95% CI] |" in out
    assert "| open_loop | reference | 1 | 2 | - | 1 [1, 1] | 0 [0, 0] |" in out
    assert "| all | 2 | 1 | 1 |" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--agent", "runs/nope"], "--agent 'runs/nope': the agent directory does not exist"),
        (["--controller", "runs/nope"], "the agent directory does not exist"),
        (["--controller", "lqg", "--seeds", "1"], "--seeds: not with --task"),
        (["--controller", "lqg", "--agent", str(AGENT)], "exactly one of --agent DIR"),
        (["--controller", "lqgx"], "did you mean 'lqg'"),
    ],
)
def test_bad_rows_are_one_line_errors(small_task, capsys, argv, message):
    assert main(["evaluate", "--task", str(small_task)] + argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.splitlines()) == 1


def test_a_wrong_agent_path_without_task_says_it_does_not_exist(capsys):
    assert main(["evaluate", "--env", "vibrogym/InvertedL-v1", "--controller", "runs/nope"]) == 2
    assert "--controller 'runs/nope': the agent directory does not exist" in capsys.readouterr().err


def test_leaderboard_task_defaults_to_the_tasks_store_and_refuses_an_empty_one(
    small_task, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    assert main(["leaderboard", "--task", str(small_task)]) == 2
    err = capsys.readouterr().err
    assert "'results/tasks.sqlite' does not exist: run `vibrogym bench --task" in err
    from vibrogym.evaluation.store import ResultStore

    (tmp_path / "results").mkdir()
    ResultStore(tmp_path / "results" / "tasks.sqlite").close()
    assert main(["leaderboard", "--task", str(small_task)]) == 2
    assert "holds no finished test runs of inverted_l_impulse-v" in capsys.readouterr().err


def test_every_default_store_is_in_help(capsys):
    for command in ("leaderboard", "bench", "plot"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "results/tasks.sqlite" in text, command
        assert "results/quick.sqlite" in text or "results/<suite>.sqlite" in text, command
