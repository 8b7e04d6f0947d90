"""``vibrogym train``'s summary, output folders and progress bar; ``vibrogym list agents``."""

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from vibrogym.cli import main
from vibrogym.commands import train as cmd
from vibrogym.tasks import load_task
from vibrogym.tasks.jobs import REFERENCE_AGENTS


def _result(metrics, selection=None, path="runs/x"):
    meta = {"selection": selection} if selection else {}
    return SimpleNamespace(
        agent=SimpleNamespace(path=Path(path), metadata=meta),
        seed=3,
        num_timesteps=20480,
        wall_time_s=12.34,
        metrics=metrics,
    )


def s_row(result):
    from vibrogym.agents.submission import submission

    return submission(result.agent.path, result.agent.metadata).family


def test_every_family_writes_the_same_folder_layout():
    task = load_task("inverted_l_payload")
    names = {
        algo: cmd.default_output(algo, task, task.env_id, 7).name
        for algo in ("ppo", "sac", "apg", "recurrent_ppo")
    }
    assert names == {a: f"{a}-inverted_l_payload-s7" for a in names}
    assert cmd.default_output("ppo", None, "vibrogym/InvertedL-v1", 7) == Path(
        "runs/ppo-InvertedL-v1-s7"
    )


def test_summary_names_the_selected_step_validation_mean_and_place(capsys):
    task = load_task("inverted_l_payload")
    r = _result(
        {"return": -3.0, "lq_cost": 3.0, "settling_time_s": float("inf")},
        selection={"step": 10240, "score": 0.25},
    )
    cmd.print_summary(r, task)
    first, last = capsys.readouterr().out.strip().splitlines()
    assert first == (
        "vibrogym train: done: 20480 env steps in 12.3 s; selected on "
        "validation: step 10240, mean cost_ratio 0.25; agent in runs/x (board row "
        f"{s_row(r)})"
    )
    s = json.loads(last)
    assert s["board_row"] == s_row(r) and s["board_row"].startswith("x+")
    assert s["selected_step"] == 10240 and s["validation_cost_ratio_mean"] == 0.25
    assert s["eval_settling_time_s"] is None and not any(k.endswith("_iqm") for k in s)
    # APG records its selection in the metrics too; without a task there is none
    apg = cmd.summary(_result({"selected_step": 512, "validation_score": 0.5}), task)
    assert (apg["selected_step"], apg["validation_cost_ratio_mean"]) == (512, 0.5)
    assert "selected_step" not in cmd.summary(_result({}), None)


def test_progress_bar_ends_at_the_steps_training_runs():
    pytest.importorskip("stable_baselines3")
    from vibrogym.agents.train import StepProgressBar

    for total, done, unit, want in (
        (20_000, 0, 2048, 20_480),
        (30_000, 20_480, 2048, 10_240),
        (1_001, 0, 4, 1_004),
    ):
        bar = StepProgressBar(unit)
        bar.locals = {"total_timesteps": total}
        bar.model = SimpleNamespace(num_timesteps=done)
        bar._on_training_start()
        try:
            assert bar.pbar.total == want
        finally:
            bar.pbar.close()


def test_list_agents_shows_the_bundled_agents(capsys):
    assert main(["list", "agents"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == [
        "agent",
        "task",
        "family",
        "algo",
        "budget",
        "seed",
        "validation",
        "score",
    ]
    rows = {line.split()[0]: line.split() for line in lines[1:-1]}
    shipped = sorted(p.parent.name for p in REFERENCE_AGENTS.glob("*/agent.json"))
    assert len(shipped) >= 100  # the reference sweep's and v1's agents
    assert sorted(rows) == shipped and lines[-1].startswith(f"{len(shipped)} bundled agents")
    name = "apg-inverted_l_payload-s1"
    meta = json.loads((REFERENCE_AGENTS / name / "agent.json").read_text())
    row = rows[name]
    assert row[1:6] == [meta["evaluation"]["task"], "apg", "apg", "100352", "1"]
    assert float(row[6]) == pytest.approx(meta["metrics"]["validation_score"], abs=1e-4)
