"""Task leaderboard on a synthetic store with known answers, and `bench --task` end to end."""

import csv
import html
import io

import pytest
import yaml

from vibrogym.cli import main
from vibrogym.evaluation import task_board as TB
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import ControllerSpec, Job
from vibrogym.tasks import load_task
from vibrogym.tasks.jobs import agent_label, split_label, task_jobs
from vibrogym.tasks.spec import TASKS_DIR


def _record(store, task, label, cost_of, agent=False):
    spec = ControllerSpec(label=label, agent=f"/agents/{label}") if agent else \
        ControllerSpec(label=label, baseline=label)
    for sc in task.test.scenarios:
        for seed in task.test.seeds:
            job = Job(suite=task.suite_name, env_id=task.env_id, scenario=sc.name,
                      controller=label, seed=seed, controller_spec=spec,
                      scenario_options=sc.options)
            store.record(job, {"lq_cost": cost_of(sc.name, seed)})


@pytest.fixture()
def board():
    task = load_task("inverted_l_payload")  # 3 scenarios x 5 seeds
    store = ResultStore(":memory:")
    seeds = task.test.seeds
    _record(store, task, "open_loop", lambda sc, s: 10.0)
    _record(store, task, "bound_clairvoyant_lqg", lambda sc, s: 1.0)
    _record(store, task, "lqg", lambda sc, s: 2.0 + 0.01 * seeds.index(s))
    _record(store, task, "pole_placement", lambda sc, s: 5.0)
    # an agent family of two training seeds: seed 1 beats the LQG, seed 2 does not
    _record(store, task, "ppo.s1", lambda sc, s: 1.5, agent=True)
    _record(store, task, "ppo.s2", lambda sc, s: 3.0, agent=True)
    return TB.build_board(store, task, n_resamples=500)


def test_rows_aggregate_runs_with_known_answers(board):
    rows = {r.name: r for r in board.rows}
    assert set(rows) == {"open_loop", "bound_clairvoyant_lqg", "lqg", "pole_placement", "ppo"}
    assert rows["bound_clairvoyant_lqg"].kind == "bound" and rows["bound_clairvoyant_lqg"].rank is None
    assert rows["lqg"].kind == "reference" and rows["pole_placement"].kind == "classical"
    ppo = rows["ppo"]
    assert ppo.kind == "agent" and ppo.train_seeds == (1, 2) and ppo.score.n_runs == 30
    # 15 runs at 0.15 and 15 at 0.30; scipy's trim_mean cuts int(7.5) = 7 runs per end,
    # leaving 8 at 0.15 and 8 at 0.30 -> IQM 0.225
    assert ppo.score.iqm == pytest.approx(0.225)
    assert ppo.score.low <= ppo.score.iqm <= ppo.score.high
    # normalised (J_OL - J) / (J_OL - J_bound): pole placement (10 - 5) / 9
    assert rows["pole_placement"].normalised.iqm == pytest.approx(5 / 9)
    assert rows["open_loop"].normalised.iqm == 0.0
    assert rows["bound_clairvoyant_lqg"].normalised.iqm == 1.0
    # P(ppo cheaper than lqg): half its runs (seed 1) always, half never -> 0.5
    assert ppo.p_improvement == pytest.approx(0.5)
    assert rows["pole_placement"].p_improvement == 0.0
    assert rows["bound_clairvoyant_lqg"].p_improvement == 1.0


def test_bounds_first_then_ranked_by_score_with_ties(board):
    names = [r.name for r in board.rows]
    assert names == ["bound_clairvoyant_lqg", "lqg", "ppo", "pole_placement", "open_loop"]
    ranks = {r.name: (r.rank, r.tied_with) for r in board.rows}
    assert ranks["lqg"][0] == 1 and ranks["ppo"][0] == 2 and ranks["open_loop"][0] == 4
    # ppo's CI spans 0.15..0.30 and covers lqg's 0.2..0.204: a tie
    assert ranks["ppo"][1] == (1,) and ranks["lqg"][1] == (2,)
    assert ranks["pole_placement"][1] == ()


def test_markdown_csv_and_html_carry_the_statistics(board):
    md = TB.to_markdown([board])
    assert "| bound | bound_clairvoyant_lqg | bound |" in md
    assert "| 2 (tie: 1) | ppo | agent | 30 (2 training seeds) | 0.225 [" in md
    assert "P(better than lqg)" in md and "0.50" in md
    assert "ppo: 2 training seed(s), the protocol asks >= 5" in md
    rows = list(csv.DictReader(io.StringIO(TB.to_csv([board]))))
    ppo = next(r for r in rows if r["controller"] == "ppo")
    assert float(ppo["score_iqm"]) == pytest.approx(0.225)
    assert ppo["rank"] == "2" and ppo["tied_with"] == "1" and ppo["n_train_seeds"] == "2"
    assert float(ppo["score_low"]) <= 0.225 <= float(ppo["score_high"])
    assert float(ppo["p_improvement"]) == pytest.approx(0.5)
    page = TB.to_html([board])
    assert "<tr class='bound'>" in page and "0.225 [" in page and "data:image/png" in page
    # the agents' directories (/agents/ppo.s1 ...) do not exist: said so, nothing drawn
    assert "no learning curve stored for: ppo.s1, ppo.s2" in page
    summary = page.split("id='summary'")[1].split("id='contents'")[0]
    # best controller: lqg (rank 1, normalised (10 - 2.02) / 9); best agent: ppo
    assert "href='#task-inverted_l_payload'" in summary and "ppo: " in summary
    assert "lqg: 0.88" in summary


def _all_task_boards(label="pole_placement"):
    """Every bundled task on a synthetic store: open loop, the bound, the reference, one
    classical row (``label``) and a one-seed agent family."""
    from vibrogym.tasks import available_tasks

    store, boards = ResultStore(":memory:"), []
    for name in available_tasks():
        task = load_task(name)
        _record(store, task, "open_loop", lambda sc, s: 10.0)
        if task.normalise_by:
            _record(store, task, task.normalise_by, lambda sc, s: 1.0)
        _record(store, task, task.reference, lambda sc, s: 2.0 + 0.001 * s)
        _record(store, task, label, lambda sc, s: 5.0)
        _record(store, task, "ppo.s1", lambda sc, s: 3.0, agent=True)
        boards.append(TB.build_board(store, task, n_resamples=200))
    return boards


def test_html_page_renders_in_chromium_and_summarises_every_task(tmp_path, chromium_dom):
    boards = _all_task_boards()
    page = tmp_path / "tasks.html"
    page.write_text(TB.to_html(boards))
    dom = chromium_dom(page)
    summary = dom.split("id=\"summary\"")[1].split("id=\"contents\"")[0]
    contents = dom.split("id=\"contents\"")[1].split("</nav>")[0]
    assert len(boards) == 4
    for b in boards:
        name = b.task.name
        assert f"<a href=\"#task-{name}\">{name}</a>" in summary  # linked summary row
        assert f"href=\"#task-{name}\"" in contents and f"id=\"task-{name}\"" in dom
    assert dom.count("<table class=\"task-board\">") == 4
    assert dom.count("data:image/png;base64,") == 4  # one score chart per task


def test_html_escapes_labels_from_the_store():
    evil = "<img src=x onerror=alert(1)>"
    page = TB.to_html(_all_task_boards(label=evil)[:1])
    assert evil not in page and html.escape(evil) in page


def test_agent_labels_round_trip():
    assert agent_label("ppo", 3) == "ppo.s3" and split_label("ppo.s3") == ("ppo", 3)
    assert split_label("lqg") == ("lqg", None)
    assert agent_label("my agent", None) == "my_agent"


def test_task_jobs_always_run_the_open_loop_and_refuse_foreign_agents():
    task = load_task("beam_impulse")
    jobs = task_jobs(task, bundled=False, available=lambda env_id: ["lqg", "open_loop"])
    assert {j.controller for j in jobs} == {"lqg", "open_loop"}
    inv = TASKS_DIR.parents[1] / "reference_agents" / "ppo_1e5-inverted_l_impulse-s1"
    with pytest.raises(ValueError, match="was trained on 'vibrogym/InvertedL-v1'"):
        task_jobs(task, [inv], bundled=False, available=lambda env_id: ["open_loop"])


def test_bench_task_runs_a_small_task_end_to_end(tmp_path, capsys):
    data = yaml.safe_load((TASKS_DIR / "inverted_l_impulse.yaml").read_text())
    data["episode_length_s"] = 1.0
    data["test"]["seeds"] = [1000, 1001]
    data["test"]["scenarios"] = {"impulse_1mNs": data["test"]["scenarios"]["impulse_1mNs"]}
    for ev in data["training"]["events"].values():
        ev["time"] = [0.05, 0.9]
    data["controllers"] = ["open_loop", "lqg"]
    path = tmp_path / "inverted_l_impulse.yaml"
    path.write_text(yaml.safe_dump(data))
    store = tmp_path / "t.sqlite"
    assert main(["bench", "--task", str(path), "--store", str(store), "--workers", "1",
                 "--no-progress", "--no-save-series"]) == 0
    out = capsys.readouterr().out
    assert "task inverted_l_impulse-v1: " in out and "0 failed" in out
    assert "| lqg | reference | 2 (1 training seed) |" in out
    assert main(["leaderboard", "--task", str(path), "--store", str(store),
                 "--format", "csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    lqg = next(r for r in rows if r["controller"] == "lqg")
    assert 0 < float(lqg["score_iqm"]) < 1  # LQG beats the open loop on the impulse


def test_equal_prior_baseline_gets_the_declared_prior():
    task = load_task("inverted_l_impulse")  # prior: tip mass 2-4 g, not the env's 2-20 g
    jobs = task_jobs(task, bundled=False,
                     available=lambda env_id: ["open_loop", "lqg", task.equal_prior])
    robust = {j.controller_spec.options["prior"]["parameters"]["tip_mass"][1]
              for j in jobs if j.controller == task.equal_prior}
    assert robust == {0.004}
    assert all(not j.controller_spec.options for j in jobs if j.controller == "lqg")


def test_list_shows_the_tasks(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("inverted_l_impulse-v1", "inverted_l_payload-v1", "beam_impulse-v1",
                 "amb_unbalance-v1"):
        assert name in out


def test_bench_task_refuses_an_agent_no_task_runs(tmp_path, capsys):
    inv = TASKS_DIR.parents[1] / "reference_agents" / "ppo_1e5-inverted_l_impulse-s1"
    assert main(["bench", "--task", "beam_impulse", "--agent", str(inv),
                 "--store", str(tmp_path / "x.sqlite")]) == 2
    assert "which no task of --task 'beam_impulse' runs" in capsys.readouterr().err
