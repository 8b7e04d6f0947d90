"""Named submissions fenced from the bundled rows (issue 30, item 1).

A tiny PPO agent trained with ``--name mine`` on a cut-down ``inverted_l_payload`` (1 s
episodes, one test scenario x 2 seeds) and benchmarked with ``bench --task`` is a row of its
own, ``mine+<recipe>``; so is a copy hand-renamed ``ppo`` with a bundled seed (1): the
bundled ``ppo`` row keeps its five seeds. ``evaluate --task ... --agent runs/mine`` prints
the row. Names, recipes and the namespace are unit-tested without training.
"""

import json
import shutil

import pytest
from small_tasks import small_impulse_task, small_payload_task

from vibrogym.agents import submission as S
from vibrogym.cli import main
from vibrogym.evaluation import task_board
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import ControllerSpec, Job
from vibrogym.tasks import load_task

BUNDLED = S.REFERENCE_AGENTS / "ppo-inverted_l_payload-s1"


def _copy(src, dest, **changes):
    """A copy of an agent directory with ``agent.json`` fields changed (None: removed)."""
    shutil.copytree(src, dest)
    meta = json.loads((dest / "agent.json").read_text())
    for k, v in changes.items():
        if v is None:
            meta.pop(k, None)
        else:
            meta[k] = v
    (dest / "agent.json").write_text(json.dumps(meta))
    return dest


# --------------------------------------------------------------------------- units
def test_names_bundled_ones_refused_and_the_default():
    assert {"ppo", "ppo_1e5", "sac", "td3", "apg"} <= S.bundled_names()
    assert S.check_name("mine") == "mine"
    for bad, why in (
        ("ppo", "bundled reference agent family"),
        ("PPO_1e5", "bundled"),
        ("my+agent", "a name is a letter"),
        ("7up", "a name is a letter"),
        ("x" * 65, "at most 64"),
    ):
        with pytest.raises(S.SubmissionError, match=why):
            S.check_name(bad)
    assert S.default_name("ppo", "inverted_l_payload", 200_000) == "ppo-inverted_l_payload-2e5"
    assert S.default_name("sac", "InvertedL-v1", 51_200) == "sac-InvertedL-v1-51200"


def test_recipe_identity_and_namespace(tmp_path):
    s2 = S.REFERENCE_AGENTS / "ppo-inverted_l_payload-s2"
    assert S.recipe_digest(BUNDLED) == S.recipe_digest(s2)  # seeds share their recipe
    assert S.recipe_digest(S.REFERENCE_AGENTS / "ppo_1e5-inverted_l_payload-s1") != S.recipe_digest(
        BUNDLED
    )
    assert S.submission(BUNDLED).label == "ppo.s1"  # bundled: unchanged labels and keys
    user = S.submission(_copy(BUNDLED, tmp_path / "u"))
    assert user.label == f"ppo+{S.recipe_digest(BUNDLED)}.s1" and not user.bundled
    other = _copy(BUNDLED, tmp_path / "v")
    (other / "config.yml").write_text(
        (other / "config.yml").read_text().replace("n_epochs: 10", "n_epochs: 5")
    )
    assert S.submission(other).family != user.family  # another recipe, another row
    assert S.agent_dirs(tmp_path) == [tmp_path / "u", tmp_path / "v"]  # a submission dir
    with pytest.raises(S.InputFileError, match="does not exist"):
        S.agent_dirs(tmp_path / "nope")


def test_an_old_store_label_never_joins_a_bundled_row(tmp_path):
    """A store written before identities labelled a user's PPO seed 7 ``ppo.s7``: the board
    gives it its recipe, so the bundled ``ppo`` row is not extended."""
    task = load_task("inverted_l_payload")
    user = _copy(BUNDLED, tmp_path / "mine", seed=7)
    store = ResultStore(":memory:")
    sc, seed = task.test.scenarios[0], task.test.seeds[0]
    for label, agent in (("open_loop", None), ("ppo.s1", BUNDLED), ("ppo.s7", user)):
        spec = (
            ControllerSpec(label=label, agent=str(agent))
            if agent
            else ControllerSpec(label=label, baseline=label)
        )
        store.record(
            Job(
                suite=task.suite_name,
                env_id=task.env_id,
                scenario=sc.name,
                controller=label,
                seed=seed,
                controller_spec=spec,
                scenario_options=sc.options,
            ),
            {"lq_cost": 1.0},
        )
    rows = {r.name: r for r in task_board.build_board(store, task, n_resamples=20).rows}
    assert rows["ppo"].train_seeds == (1,)
    assert rows[f"ppo+{S.recipe_digest(user)}"].train_seeds == (7,)
    from vibrogym.agents.submission import agent_row

    moved = f"/elsewhere/site-packages/vibrogym/reference_agents/{BUNDLED.name}"
    assert agent_row("ppo.s1", moved) == ("ppo", 1)  # a store from another installation


# --------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """The cut-down task and ``runs/mine/s7``: PPO, 256 env steps, ``--name mine``."""
    pytest.importorskip("stable_baselines3")
    work = tmp_path_factory.mktemp("submission")
    task, _ = small_payload_task(work, ["open_loop", "lqg", "bound_clairvoyant_lqg"])
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(work)
        assert (
            main(
                [
                    "train",
                    "--algo",
                    "ppo",
                    "--task",
                    str(task),
                    "--name",
                    "mine",
                    "--seed",
                    "7",
                    "--total-steps",
                    "256",
                    "--n-envs",
                    "1",
                    "--no-progress",
                    "--eval-freq",
                    "0",
                    "--checkpoint-freq",
                    "0",
                ]
            )
            == 0
        )
    return work, task


def test_train_writes_the_name_and_refuses_a_bundled_one(trained, capsys):
    work, task = trained
    agent = work / "runs" / "mine" / "s7"
    assert json.loads((agent / "agent.json").read_text())["name"] == "mine"
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "ppo", "--task", str(task), "--name", "ppo"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "argument --name: 'ppo' is the name of a bundled reference agent family" in err[-1]


def test_bench_task_gives_the_submission_its_own_row(trained, capsys):
    work, task = trained
    mine = work / "runs" / "mine"
    posing = _copy(mine / "s7", work / "posing", name="ppo", seed=1)  # hand-edited
    store = work / "t.sqlite"
    assert (
        main(
            [
                "bench",
                "--task",
                str(task),
                "--agent",
                str(mine),
                "--agent",
                str(posing),
                "--store",
                str(store),
                "--workers",
                "1",
                "--no-progress",
                "--no-save-series",
                "--no-leaderboard",
            ]
        )
        == 0
    )
    capsys.readouterr()
    with ResultStore(store, readonly=True) as s:
        board = task_board.build_board(s, load_task(task), n_resamples=50)
    rows = {r.name: r for r in board.rows}
    recipe = S.recipe_digest(mine / "s7")
    assert rows[f"mine+{recipe}"].train_seeds == (7,)
    assert rows[f"ppo+{recipe}"].train_seeds == (1,)
    assert rows["ppo"].train_seeds == (1, 2, 3, 4, 5)  # the bundled row, not extended
    assert set(rows["ppo"].agents.values()) == {
        str(S.REFERENCE_AGENTS / f"ppo-inverted_l_payload-s{k}") for k in range(1, 6)
    }
    assert not any("trained on" in n for n in board.notes)  # every agent trained on it


def test_evaluate_prints_the_row_and_notes_another_task(trained, tmp_path, capsys):
    work, task = trained
    mine = work / "runs" / "mine"
    assert main(["evaluate", "--task", str(task), "--agent", str(mine), "--no-progress"]) == 0
    out = capsys.readouterr().out
    family = f"mine+{S.recipe_digest(mine / 's7')}"
    assert f"row {family} (agent)" in out and f"| {family} |" in out
    assert "trained on" not in out
    # the same agent on another task of its env: scored, with the one-line note
    impulse, _ = small_impulse_task(tmp_path, ["open_loop", "lqg", "bound_clairvoyant_lqg"])
    assert main(["evaluate", "--task", str(impulse), "--agent", str(mine), "--no-progress"]) == 0
    captured = capsys.readouterr()
    trained_on, board = load_task(task).suite_name, load_task(impulse).suite_name
    note = (
        f"{family}: trained on task {trained_on!r}, not on this board's task "
        f"{board!r}: scored here out of its training distribution"
    )
    assert f"note: {note}" in captured.out.splitlines()
    assert f"note: {family}.s7: trained on task {trained_on!r}" in captured.err
