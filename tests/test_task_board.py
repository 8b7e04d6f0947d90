"""Task leaderboard (protocol v2) on synthetic stores with known answers, and `bench --task`
end to end.

The board tests use a small synthetic task (3 scenarios x 5 evaluation seeds) rather than a
bundled YAML, so they test the board alone; agents are directories holding only the
``agent.json`` / ``checks.json`` fields the board reads.
"""

import csv
import functools
import html
import io
import json
import math
from types import SimpleNamespace

import pytest

from vibrogym.cli import main
from vibrogym.errors import OptionError, ParameterError
from vibrogym.evaluation import task_board as TB
from vibrogym.evaluation.html_report import controller_kind
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import ControllerSpec, Job, Scenario
from vibrogym.agents.directory import MAX_AGENT_JSON_BYTES
from vibrogym.agents.submission import agent_label, split_label
from vibrogym.tasks import load_task
from vibrogym.tasks.jobs import task_jobs
from vibrogym.tasks.tuning import Selection
from vibrogym.tasks.spec import TASKS_DIR, Task

from small_tasks import small_impulse_task

SEEDS = (1000, 1001, 1002, 1003, 1004)


def _task(**changes):
    fields = dict(
        name="toy",
        version=1,
        description="a synthetic task",
        env_id="vibrogym/InvertedL-v1",
        env_kwargs={},
        primary_score="cost_ratio",
        lower_is_better=True,
        reference="lqg",
        equal_prior="lqg_robust",
        equal_prior_baselines=("lqg_robust",),
        bounds=("bound_clairvoyant_lqg",),
        normalise_by="bound_clairvoyant_lqg",
        budgets=(100_000, 1_000_000),
        test=SimpleNamespace(seeds=SEEDS, scenarios=tuple(Scenario(n) for n in ("s1", "s2", "s3"))),
    )
    fields.update(changes)
    suite_name = f"{fields['name']}-v{fields['version']}"
    task = SimpleNamespace(suite_name=suite_name, training_suite_names=(suite_name,), **fields)
    # what the board asks a task beyond its fields: the real Task's code on these fields
    task.split = functools.partial(Task.split, task)
    task.training_note = functools.partial(Task.training_note, task)
    task.primary_score_description = Task.primary_score_description.fget(task)
    return task


@pytest.fixture(autouse=True)
def synthetic_agents_are_bundled(monkeypatch):
    """The synthetic agents of this module stand for bundled reference agents (labelled
    ``<family>.s<seed>``, :mod:`vibrogym.agents.submission`); test_submissions.py tests
    the fence between bundled and user rows."""
    from vibrogym.agents import submission

    monkeypatch.setattr(submission, "is_bundled", lambda path: True)


def _agent(root, label, algo="ppo", steps=100_352, reasons=()):
    """An agent directory with the fields the board reads; a checks.json when checked."""
    d = root / label
    d.mkdir()
    (d / "agent.json").write_text(
        json.dumps({"algo": algo, "num_timesteps": steps, "evaluation": {"task": "toy-v1"}})
    )
    (d / "checks.json").write_text(json.dumps({"ok": not reasons, "reasons": list(reasons)}))
    return str(d)


def _record(store, task, label, cost_of, agent=None, metrics=None):
    spec = (
        ControllerSpec(label=label, agent=agent)
        if agent
        else ControllerSpec(label=label, baseline=label.removesuffix(".published"))
    )
    for sc in task.test.scenarios:
        for seed in task.test.seeds:
            job = Job(
                suite=task.suite_name,
                env_id=task.env_id,
                scenario=sc.name,
                controller=label,
                seed=seed,
                controller_spec=spec,
                scenario_options=sc.options,
            )
            store.record(job, {"lq_cost": cost_of(sc.name, seed), **(metrics or {})})


def _store(tmp_path, task, lqg=lambda sc, s: 2.0 + 0.01 * SEEDS.index(s), ppo=(1.5, 3.0)):
    """Open loop 10, the bound 1, the reference ``lqg``, an as-published LQG (2.5), pole
    placement (5, 6, 7 by scenario), ``ppo`` (two seeds at the costs ``ppo``, 1e5 steps),
    ``sac`` below the budget (1e4 steps, cost 1), ``apg`` on simulator gradients (0.5,
    0.6) and a flagged ``bad`` agent (0.2)."""
    store = ResultStore(":memory:")
    _record(store, task, "open_loop", lambda sc, s: 10.0)
    _record(store, task, "bound_clairvoyant_lqg", lambda sc, s: 1.0)
    _record(store, task, "lqg", lqg, metrics={"u_peak": 3.0, "u_saturated_fraction": 0.1})
    _record(store, task, "lqg.published", lambda sc, s: 2.5)
    _record(
        store,
        task,
        "pole_placement",
        lambda sc, s: {"s1": 5.0, "s2": 6.0, "s3": 7.0}[sc],
        metrics={"u_peak": 9.0, "u_saturated_fraction": 0.5},
    )
    for k, c in enumerate(ppo, start=1):
        _record(store, task, f"ppo.s{k}", lambda sc, s, c=c: c, agent=_agent(tmp_path, f"ppo.s{k}"))
    for k in (1, 2):
        _record(
            store,
            task,
            f"sac.s{k}",
            lambda sc, s: 1.0,
            agent=_agent(tmp_path, f"sac.s{k}", algo="sac", steps=10_000),
        )
        _record(
            store,
            task,
            f"apg.s{k}",
            lambda sc, s, k=k: 0.4 + 0.1 * k,
            agent=_agent(tmp_path, f"apg.s{k}", algo="apg"),
        )
    _record(
        store,
        task,
        "bad.s1",
        lambda sc, s: 0.2,
        agent=_agent(tmp_path, "bad.s1", reasons=["destabilises over 50 s"]),
    )
    return store


@pytest.fixture()
def board(tmp_path):
    task = _task()
    return TB.build_board(_store(tmp_path, task), task, n_resamples=500)


def test_rows_aggregate_runs_with_known_answers(board):
    rows = {r.name: r for r in board.rows}
    assert set(rows) == {
        "open_loop",
        "bound_clairvoyant_lqg",
        "lqg",
        "lqg.published",
        "pole_placement",
        "ppo",
        "sac",
        "apg",
        "bad",
    }
    kinds = {n: r.kind for n, r in rows.items()}
    assert kinds == {
        "open_loop": "reference",
        "bound_clairvoyant_lqg": "bound",
        "lqg": "reference",
        "lqg.published": "published",
        "pole_placement": "classical",
        "ppo": "agent",
        "sac": "agent",
        "apg": "gradient",
        "bad": "agent",
    }
    ppo = rows["ppo"]
    assert ppo.train_seeds == (1, 2) and ppo.score.n_runs == 30 and ppo.num_timesteps == 100_352
    # 15 runs at 0.15 and 15 at 0.30; scipy's trim_mean cuts int(7.5) = 7 runs per end,
    # leaving 8 at 0.15 and 8 at 0.30 -> IQM 0.225. Runs constant within each of two seeds:
    # the percentile interval is exactly [0.15, 0.30] (both seeds drawn alike w.p. 1/4
    # each), widened about 0.225 by the few-seeds factor of two seeds (9.17)
    assert ppo.score.iqm == pytest.approx(0.225)
    c2 = TB.st.few_seeds_factor(2)
    assert (ppo.score.low, ppo.score.high) == pytest.approx(
        (0.225 - 0.075 * c2, 0.225 + 0.075 * c2)
    )
    # normalised (J_OL - J) / (J_OL - J_bound): pole placement 5/9, 4/9, 3/9 -> IQM 4/9
    assert rows["pole_placement"].normalised.iqm == pytest.approx(4 / 9)
    assert rows["pole_placement"].per_scenario == pytest.approx({"s1": 0.5, "s2": 0.6, "s3": 0.7})
    assert rows["open_loop"].normalised.iqm == 0.0
    assert rows["bound_clairvoyant_lqg"].normalised.iqm == 1.0
    # seed level: seed 1's mean 0.15 beats lqg's 0.202, seed 2's 0.30 does not -> 0.5
    assert ppo.p_improvement == pytest.approx(0.5)
    assert rows["pole_placement"].p_improvement == 0.0
    assert rows["bound_clairvoyant_lqg"].p_improvement == 1.0
    # actuator metrics: peak = max over runs, saturated = mean; none stored -> NaN
    assert rows["lqg"].u_peak == 3.0 and rows["lqg"].saturated == pytest.approx(0.1)
    assert math.isnan(rows["ppo"].u_peak) and math.isnan(rows["ppo"].saturated)


def test_tables_ranks_flags_and_budgets(board):
    by_table = {t: [r.name for r in board.rows if r.table == t] for t in TB.TABLES}
    assert by_table == {
        "main": [
            "bound_clairvoyant_lqg",
            "lqg",
            "ppo",
            "lqg.published",
            "pole_placement",
            "open_loop",
            "bad",
        ],
        "gradient": ["apg"],
        "below_budget": ["sac"],
    }
    ranks = {r.name: (r.rank, r.tied_with) for r in board.rows}
    assert ranks["lqg"][0] == 1 and ranks["ppo"][0] == 2 and ranks["lqg.published"][0] == 3
    assert ranks["open_loop"][0] == 5
    # ppo's CI (two seeds: [-0.46, 0.91]) covers lqg's (about 0.202), lqg.published's 0.25
    # and pole placement's 0.6
    assert ranks["ppo"][1] == (1, 3, 4) and ranks["lqg"][1] == (2,)
    # flagged: listed, no rank although the cheapest; below budget: no rank; the APG row is
    # ranked among the gradient rows only
    assert ranks["bad"] == (None, ()) and ranks["sac"] == (None, ())
    assert ranks["apg"] == (1, ())
    assert any("bad.s1 destabilises over 50 s" in n for n in board.notes)
    assert "ppo: 2 training seed(s), the protocol asks >= 5" in board.notes


def test_markdown_csv_and_html_carry_the_statistics(board):
    md = TB.to_markdown([board])
    assert md.index("Headline") < md.index("### toy (v1)")
    assert "| bound | bound_clairvoyant_lqg | bound | 1 | 15 | - |" in md
    assert "| 2 (tie: 1, 3, 4) | ppo | agent | 2 | 30 | 100352 | 0.225 [-0.4626, 0.9126] |" in md
    assert "| - | bad | agent (flagged) | 1 | 15 | 100352 | 0.02 [0.02, 0.02] |" in md
    assert "| lqg | reference | 1 | 15 | - | 0.202 [" in md
    assert "| - | 3 | 10 |" in md  # lqg: peak command 3, saturated 10 %
    assert "Trained on simulator gradients: ranked among themselves" in md
    assert "| 1 | apg | gradient | 2 | 30 | 100352 | 0.055 [0.009159, 0.1008] |" in md
    assert "Below the declared budget (fewer than 100000 env steps" in md
    assert "| - | sac | agent | 2 | 30 | 10000 | 0.1 [0.1, 0.1] |" in md
    assert "Per scenario: cost_ratio IQM:" in md
    assert "| controller | kind | s1 | s2 | s3 |" in md
    assert "| pole_placement | classical | 0.5 | 0.6 | 0.7 |" in md
    assert "Selected on the validation split" not in md  # no tuning given
    rows = list(csv.DictReader(io.StringIO(TB.to_csv([board]))))
    by = {r["controller"]: r for r in rows}
    ppo = by["ppo"]
    assert float(ppo["score_iqm"]) == pytest.approx(0.225)
    assert ppo["rank"] == "2" and ppo["tied_with"] == "1 3 4" and ppo["n_train_seeds"] == "2"
    assert float(ppo["score_low"]) == pytest.approx(0.225 - 0.075 * TB.st.few_seeds_factor(2))
    assert ppo["table"] == "main"
    assert float(ppo["p_improvement"]) == pytest.approx(0.5)
    assert by["bad"]["flagged"] == "1" and by["bad"]["rank"] == ""
    assert by["sac"]["table"] == "below_budget" and by["sac"]["num_timesteps"] == "10000"
    assert by["apg"]["table"] == "gradient" and by["apg"]["kind"] == "gradient"
    assert float(by["lqg"]["u_peak"]) == 3.0
    assert float(by["lqg"]["saturated_fraction"]) == pytest.approx(0.1)
    assert float(by["pole_placement"]["score_iqm[s3]"]) == pytest.approx(0.7)
    page = TB.to_html([board])
    assert "<tr class='bound'>" in page and "0.225 [-0.4626, 0.9126]" in page
    assert "<tr class='agent flagged'>" in page and "<tr class='gradient'>" in page
    assert "data:image/png" in page
    # the agents' directories hold no learning curves: said so, nothing drawn
    assert "no learning curve stored for: apg.s1, apg.s2, bad.s1" in page
    summary = page.split("id='summary'")[1].split("id='contents'")[0]
    assert "<ul class='headline'><li>toy-v1: no significant difference" in summary
    # best controller: lqg (rank 1, normalised (10 - 2.02) / 9); best agent: ppo, never the
    # flagged bad nor the below-budget sac nor the gradient apg
    assert "href='#task-toy'" in summary and "ppo: " in summary
    assert "lqg: 0.88" in summary and "bad:" not in summary and "sac:" not in summary


def test_headline_states_the_three_outcomes_and_a_missing_agent(tmp_path):
    task = _task()

    def sentence(ppo, root):
        root.mkdir()
        store = _store(root, task, lqg=lambda sc, s: 2.0, ppo=ppo)
        return TB.headline([TB.build_board(store, task, n_resamples=500)])

    lqg = "lqg (cost_ratio IQM 0.2 [0.2, 0.2], 1 training seed)"
    # five seeds each (two would leave any difference insignificant: few_seeds_factor(2)
    # is 9.17); the third case overlaps with two
    assert sentence((1.0, 1.05, 1.1, 1.15, 1.2), tmp_path / "a") == [
        f"toy-v1: a learned agent wins: ppo (cost_ratio IQM 0.11 [0.09904, 0.121], 5 "
        f"training seeds) beats {lqg}; the 95 % CIs do not overlap."
    ]
    assert sentence((3.0, 3.05, 3.1, 3.15, 3.2), tmp_path / "b") == [
        f"toy-v1: classical wins: {lqg} beats ppo (cost_ratio IQM 0.31 [0.299, 0.321], 5 "
        f"training seeds); the 95 % CIs do not overlap."
    ]
    assert sentence((1.5, 2.5), tmp_path / "c") == [
        f"toy-v1: no significant difference between ppo (cost_ratio IQM 0.2 [-0.2584, "
        f"0.6584], 2 training seeds) and {lqg}: the 95 % CIs overlap."
    ]
    assert sentence((), tmp_path / "d") == [
        f"toy-v1: no agent row qualifies (ranked, unflagged, trained for at least 100000 env "
        f"steps; left out: bad (flagged), sac (below the budget)); the best classical row is "
        f"{lqg}."
    ]
    # higher is better (the costs read as rewards): the best classical row is now pole
    # placement (6; the open loop is never the classical contender), and the agent wins
    # only with its CI entirely above
    rewards = _task(primary_score="lq_cost", lower_is_better=False)
    (tmp_path / "e").mkdir()
    store = _store(tmp_path / "e", rewards, ppo=(20.0, 20.5, 21.0, 21.5, 22.0))
    assert TB.headline([TB.build_board(store, rewards, n_resamples=500)]) == [
        "toy-v1: a learned agent wins: ppo (lq_cost IQM 21 [19.9, 22.1], 5 training seeds) "
        "beats pole_placement (lq_cost IQM 6 [6, 6], 1 training seed); the 95 % CIs do not "
        "overlap."
    ]
    assert TB.to_markdown([]) == "(no tasks)\n"


def test_tuning_is_shown_and_checked(tmp_path):
    task = _task()
    store = _store(tmp_path, task)
    tuning = {
        "lqg": {
            "options": {"q_scale": 10.0, "horizon": 3},
            "validation_score": 0.19,
            "grid_size": 12,
        },
        "mpc": {"options": {}, "validation_score": 0.3, "grid_size": 1},
    }
    board = TB.build_board(store, task, tuning=tuning, n_resamples=200)
    md = TB.to_markdown([board])
    assert "Selected on the validation split:" in md
    assert "| lqg | horizon=3, q_scale=10.0 | 0.19 | 12 |" in md
    assert "tuning of 'mpc': no such row on this board" in board.notes
    lqg = next(
        r for r in csv.DictReader(io.StringIO(TB.to_csv([board]))) if r["controller"] == "lqg"
    )
    assert json.loads(lqg["selected_options"]) == {"horizon": 3, "q_scale": 10.0}
    assert float(lqg["validation_score"]) == 0.19 and lqg["grid_size"] == "12"
    assert "Selected on the validation split" in TB.to_html([board])
    for bad, error, match in [
        (
            {"lqg": {"options": {}, "validation_score": 0.1}},
            ParameterError,
            r"tuning\['lqg'\]: lacks \['grid_size'\]",
        ),
        ({"lqg": {**tuning["lqg"], "split": "validation"}}, OptionError, "unknown keys"),
        (
            {"lqg": {**tuning["lqg"], "grid_size": 0}},
            ParameterError,
            r"tuning\['lqg'\].grid_size: 0 is outside the allowed range",
        ),
        (
            {"lqg": {**tuning["lqg"], "validation_score": float("nan")}},
            ParameterError,
            "validation_score: nan is not a finite number",
        ),
        ({"lqg": {**tuning["lqg"], "options": [1]}}, ParameterError, "options: .* mapping"),
        ([1], ParameterError, "tuning: list is not a mapping"),
    ]:
        with pytest.raises(error, match=match):
            TB.build_board(store, task, tuning=bad, n_resamples=10)


def test_unreadable_agent_metadata_goes_below_the_budget(tmp_path):
    task = _task()
    store = ResultStore(":memory:")
    _record(store, task, "open_loop", lambda sc, s: 10.0)
    _record(store, task, "lqg", lambda sc, s: 2.0)
    _record(store, task, "ppo.s1", lambda sc, s: 1.0, agent=str(tmp_path / "gone"))
    (tmp_path / "huge").mkdir()
    (tmp_path / "huge" / "agent.json").write_text(" " * (MAX_AGENT_JSON_BYTES + 1))
    _record(store, task, "td3.s1", lambda sc, s: 1.0, agent=str(tmp_path / "huge"))
    board = TB.build_board(store, task, n_resamples=50)
    rows = {r.name: r for r in board.rows}
    assert rows["ppo"].table == rows["td3"].table == "below_budget"
    assert rows["ppo"].rank is None and rows["ppo"].num_timesteps is None
    assert any("ppo.s1: no readable agent.json" in n for n in board.notes)
    assert TB.headline([board])[0].startswith("toy-v1: no agent row qualifies")


def test_controller_kind_by_information():
    assert controller_kind("lqg.published", False) == "published"
    assert controller_kind("lqg.published", False, references=("lqg",)) == "published"
    assert controller_kind("bound_lqr.published", False, bounds=("bound_lqr",)) == "bound"
    assert controller_kind("apg", True, algos=["apg"]) == "gradient"
    assert controller_kind("mixed", True, algos=["ppo", "apg"]) == "gradient"
    assert controller_kind("ppo", True, algos=["ppo"]) == "agent"
    assert controller_kind("lqg", False, references=("lqg",)) == "reference"


def _all_task_boards(root, label="pole_placement"):
    """Every bundled task on a synthetic store: open loop, the bound, the reference, one
    classical row (``label``), a one-seed agent family and an APG row."""
    from vibrogym.tasks import available_tasks

    store, boards = ResultStore(":memory:"), []
    ppo, apg = _agent(root, "ppo.s1"), _agent(root, "apg.s1", algo="apg")
    for name in available_tasks():
        task = load_task(name)
        _record(store, task, "open_loop", lambda sc, s: 10.0)
        if task.normalise_by:
            _record(store, task, task.normalise_by, lambda sc, s: 1.0)
        _record(store, task, task.reference, lambda sc, s: 2.0 + 0.001 * s)
        _record(store, task, label, lambda sc, s: 5.0)
        _record(store, task, "ppo.s1", lambda sc, s: 3.0, agent=ppo)
        _record(store, task, "apg.s1", lambda sc, s: 1.5, agent=apg)
        boards.append(TB.build_board(store, task, n_resamples=200))
    return boards


def test_html_page_renders_in_chromium_and_summarises_every_task(tmp_path, chromium_dom):
    boards = _all_task_boards(tmp_path)
    page = tmp_path / "tasks.html"
    page.write_text(TB.to_html(boards))
    dom = chromium_dom(page)
    summary = dom.split('id="summary"')[1].split('id="contents"')[0]
    contents = dom.split('id="contents"')[1].split("</nav>")[0]
    assert len(boards) == 4
    assert summary.count("<li>") == 4  # one headline sentence per task
    for b in boards:
        name = b.task.name
        assert f'<a href="#task-{name}">{name}</a>' in summary  # linked summary row
        assert f'href="#task-{name}"' in contents and f'id="task-{name}"' in dom
    assert dom.count('<table class="task-board">') == 4
    assert dom.count("data:image/png;base64,") == 4  # one score chart per task


def test_html_page_of_every_table_renders_in_chromium(board, tmp_path, chromium_dom):
    page = tmp_path / "toy.html"
    page.write_text(TB.to_html([board]))
    dom = chromium_dom(page)
    summary = dom.split('id="summary"')[1].split('id="contents"')[0]
    assert "<li>toy-v1: no significant difference between ppo" in summary
    for title in (
        "Trained on simulator gradients",
        "Below the declared budget",
        "Per scenario: cost_ratio IQM",
    ):
        assert f"<h3>{title}" in dom
    assert '<tr class="agent flagged">' in dom and '<tr class="gradient">' in dom
    assert '<tr class="published">' in dom
    assert dom.count('<table class="task-board">') == 1


def test_html_escapes_labels_from_the_store(tmp_path):
    evil = "<img src=x onerror=alert(1)>"
    task = _task()
    store = _store(tmp_path, task)
    _record(store, task, evil, lambda sc, s: 5.0)
    page = TB.to_html([TB.build_board(store, task, n_resamples=50)])
    assert evil not in page and html.escape(evil) in page


def test_agent_labels_round_trip():
    assert agent_label("ppo", 3) == "ppo.s3" and split_label("ppo.s3") == ("ppo", 3)
    assert split_label("lqg") == ("lqg", None)
    assert agent_label("my agent", None) == "my_agent"


def test_task_jobs_always_run_the_open_loop_and_refuse_foreign_agents():
    task = load_task("beam_impulse")
    sel = {"lqg": Selection("lqg", {"control_weight_scale": 0.5}, 0.3, (), 12)}
    jobs = task_jobs(
        task, bundled=False, available=lambda env_id: ["lqg", "open_loop"], selections=sel
    )
    assert {j.controller for j in jobs} == {"lqg", "lqg.published", "open_loop"}
    inv = TASKS_DIR.parents[1] / "reference_agents" / "ppo_1e5-inverted_l_impulse-s1"
    with pytest.raises(ValueError, match="was trained on 'vibrogym/InvertedL-v1'"):
        task_jobs(task, [inv], bundled=False, available=lambda env_id: ["open_loop"])


def test_bench_task_runs_a_small_task_end_to_end(tmp_path, capsys):
    path, data = small_impulse_task(tmp_path, ["open_loop", "lqg"])
    store = tmp_path / "t.sqlite"
    assert (
        main(
            [
                "bench",
                "--task",
                str(path),
                "--store",
                str(store),
                "--workers",
                "1",
                "--no-progress",
                "--no-save-series",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert f"task inverted_l_impulse-v{data['version']}: " in out and "0 failed" in out
    assert "validation (tuning grids): 3 jobs" in out  # 2 grid points + the open loop, 1 run
    assert "selected on validation: lqg: control_weight_scale=" in out
    assert out.index("Headline") < out.index("| lqg | reference | 1 | 2 | - |")
    assert "| lqg.published | published | 1 | 2 |" in out
    assert main(["leaderboard", "--task", str(path), "--store", str(store), "--format", "csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    lqg = next(r for r in rows if r["controller"] == "lqg")
    assert 0 < float(lqg["score_iqm"]) < 1  # LQG beats the open loop on the impulse


def test_equal_prior_baseline_gets_the_declared_prior():
    task = load_task("inverted_l_impulse")  # prior: tip mass 2-4 g, not the env's 2-20 g
    sel = {b: Selection(b, {}, 0.3, (), 12) for b in ("lqg", "lqg_robust")}
    jobs = task_jobs(
        task,
        bundled=False,
        selections=sel,
        available=lambda env_id: ["open_loop", "lqg", task.equal_prior],
    )
    robust = {
        j.controller_spec.options["prior"]["parameters"]["tip_mass"][1]
        for j in jobs
        if j.controller == task.equal_prior
    }
    assert robust == {0.004}
    assert all(not j.controller_spec.options for j in jobs if j.controller == "lqg")


def test_list_shows_the_tasks(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in (
        "inverted_l_impulse-v3",
        "inverted_l_payload-v3",
        "beam_impulse-v2",
        "amb_unbalance-v2",
    ):
        assert name in out


def test_bench_task_refuses_an_agent_no_task_runs(tmp_path, capsys):
    inv = TASKS_DIR.parents[1] / "reference_agents" / "ppo_1e5-inverted_l_impulse-s1"
    assert (
        main(
            [
                "bench",
                "--task",
                "beam_impulse",
                "--agent",
                str(inv),
                "--store",
                str(tmp_path / "x.sqlite"),
            ]
        )
        == 2
    )
    assert "which no task of --task 'beam_impulse' runs" in capsys.readouterr().err
