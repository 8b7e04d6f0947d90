"""Leaderboard row identity: unique labels, references by identity, stale jobs of an
edited suite, one table per suite, agent digests in the job key."""

import json
import shutil

import pytest

from vibrogym import baselines
from vibrogym.agents.directory import agent_digest
from vibrogym.cli import main
from vibrogym.evaluation.leaderboard import LeaderboardError, build_tables, to_csv, to_markdown
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import (
    SUITES_DIR,
    ControllerSpec,
    Job,
    SuiteError,
    expand,
    suite_from_dict,
)

AGENT = SUITES_DIR.parents[1] / "reference_agents" / "ppo_1e5-inverted_l_impulse-s1"


def suite(name="tiny", length=0.5, controllers=("open_loop", "lqg")):
    return {
        "name": name,
        "defaults": {"seeds": [0], "controllers": list(controllers)},
        "jobs": [
            {
                "env": "vibrogym/InvertedL-v1",
                "episode_length_s": length,
                "scenarios": {
                    "impulse": {
                        "options": {
                            "excitation": {"kind": "impulse", "time": 0.05, "amplitude": 1.0e-3}
                        }
                    }
                },
            }
        ],
    }


def bench(tmp_path, data, db, *extra):
    path = tmp_path / f"{data['name']}.yaml"
    path.write_text(json.dumps(data))
    return main(
        [
            "bench",
            "--suite",
            str(path),
            "--store",
            str(db),
            "--workers",
            "1",
            "--no-progress",
            "--no-leaderboard",
            "--no-save-series",
            *extra,
        ]
    )


def fake(seed=0, label="lqg", cost=1.0, suite_name="s", **spec):
    spec = ControllerSpec(label=label, **(spec or {"baseline": label}))
    return Job(
        suite=suite_name,
        env_id="vibrogym/InvertedL-v1",
        scenario="impulse",
        controller=label,
        seed=seed,
        controller_spec=spec,
    ), {"lq_cost": cost}


def _unnamed_copy(dest):
    """A copy of :data:`AGENT` without the ``name`` of its agent.json (then the directory
    name is its label, as for an agent trained without a name)."""
    shutil.copytree(AGENT, dest)
    meta = json.loads((dest / "agent.json").read_text())
    del meta["name"]
    (dest / "agent.json").write_text(json.dumps(meta))


def test_agent_directory_named_lqg_cannot_pose_as_lqg(tmp_path, capsys):
    """`bench --agent <dir>/lqg` used to replace the LQG row with the agent's numbers; an
    agent's label is now its submission (name or algorithm, recipe, seed), never the
    directory's name."""
    from vibrogym.agents.submission import submission

    _unnamed_copy(tmp_path / "lqg")
    db = tmp_path / "r.sqlite"
    assert bench(tmp_path, suite(), db, "--agent", str(tmp_path / "lqg")) == 0
    label = submission(tmp_path / "lqg").label
    assert label.startswith("ppo+") and label.endswith(".s1")
    with ResultStore(db, readonly=True) as store:
        rows = {r.controller: r for r in store.rows()}
    assert set(rows) == {"open_loop", "lqg", label}
    assert rows["lqg"].config["controller"]["baseline"] == "lqg"
    # And in a suite file: an agent labelled like a baseline is refused at expansion.
    data = suite(controllers=["open_loop", {"agent": str(tmp_path / "lqg"), "label": "lqg"}])
    with pytest.raises(SuiteError, match="the label 'lqg', which is the name of a baseline"):
        expand(suite_from_dict(data, "tiny"), available=baselines.available)


def test_agent_for_an_env_not_in_the_suite_is_an_error(tmp_path, capsys):
    amb = SUITES_DIR.parents[1] / "reference_agents" / "ppo_1e5-amb_unbalance-s1"
    assert bench(tmp_path, suite(), tmp_path / "r.sqlite", "--agent", str(amb)) == 2
    assert "vibrogym/AMBSpindle-v1, which suite 'tiny' does not run" in capsys.readouterr().err


def test_edited_suite_jobs_are_stale_listed_and_left_out(tmp_path, capsys):
    """Episode 0.5 s -> 0.6 s, rerun into the same store: only the new values are shown."""
    db = tmp_path / "r.sqlite"
    assert bench(tmp_path, suite(length=0.5), db) == 0
    assert bench(tmp_path, suite(length=0.6), db) == 0
    capsys.readouterr()
    with ResultStore(db, readonly=True) as store:
        rows = store.rows()
        assert len(rows) == 4  # both definitions are kept
        new = {
            r.controller: r.metrics["return"] for r in rows if r.config["episode_length_s"] == 0.6
        }
        old = {
            r.controller: r.metrics["return"] for r in rows if r.config["episode_length_s"] == 0.5
        }
        assert new["lqg"] != old["lqg"]
        assert {r.key for r in rows if r.config["episode_length_s"] == 0.5} == store.stale_keys()
        board = build_tables(store)
        assert len(board.tables) == 1 and len(board.stale) == 2
        lqg = next(e for e in board.tables[0].entries if e.controller == "lqg")
        assert lqg.values["return"] == [new["lqg"]]
        md = to_markdown(board)
        assert "2 stale job(s) left out" in md
        assert "tiny / vibrogym/InvertedL-v1 / impulse / lqg" in md
        both = build_tables(store, include_stale=True)
        assert len(both.tables) == 2 and not both.stale
        assert [t.stale is not None for t in both.tables] == [False, True]
    # Going back to the first definition makes it current again (no job rerun).
    assert bench(tmp_path, suite(length=0.5), db) == 0
    assert "2 already done, 0 run" in capsys.readouterr().out
    with ResultStore(db, readonly=True) as store:
        lqg = next(e for e in build_tables(store).tables[0].entries if e.controller == "lqg")
        assert lqg.values["return"] == [old["lqg"]]
    # The command lists them too (and renders without series: --no-save-series).
    assert (
        main(
            [
                "leaderboard",
                "--store",
                str(db),
                "--format",
                "html",
                "--output",
                str(tmp_path / "b.html"),
            ]
        )
        == 0
    )
    assert "2 stale job(s) left out" in capsys.readouterr().err
    page = (tmp_path / "b.html").read_text()
    assert "response" not in page and "stale job(s) left out" in page


def test_two_suites_in_one_store_give_one_table_each(tmp_path, capsys):
    db = tmp_path / "r.sqlite"
    assert bench(tmp_path, suite("alpha"), db) == 0
    assert bench(tmp_path, suite("beta"), db) == 0
    capsys.readouterr()
    assert main(["leaderboard", "--store", str(db)]) == 0
    out = capsys.readouterr().out
    assert "## Suite alpha" in out and "## Suite beta" in out
    assert out.count("| lqg |") == 2 and out.count("| open_loop |") == 2
    with ResultStore(db, readonly=True) as store:
        assert [t.suite for t in build_tables(store).tables] == ["alpha", "beta"]
        assert to_csv(build_tables(store, suite="beta")).count("\nbeta,") > 5


def test_references_are_found_by_identity_not_label(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        for job, metrics in (
            fake(label="lqg", cost=2.0),
            fake(label="open_loop", cost=8.0),
            fake(label="lqg_r", cost=1.0, baseline="lqg", options={"control_weight": 0.1}),
            fake(label="ppo", cost=4.0, agent="agents/ppo", digest="ab"),
        ):
            store.record(job, metrics)
        entries = {e.controller: e for e in build_tables(store).tables[0].entries}
    assert [e.reference for e in entries.values()] == ["open_loop", "lqg", None, None]
    assert entries["ppo"].values["cost/lqg"] == [2.0]
    assert entries["lqg_r"].values["cost/open_loop"] == [0.125]
    with ResultStore(tmp_path / "x.sqlite") as store:  # a "lqg" that is not the baseline
        store.record(*fake(label="lqg", cost=4.0, agent="agents/lqg", digest="cd"))
        store.record(*fake(label="open_loop", cost=8.0))
        entries = {e.controller: e for e in build_tables(store).tables[0].entries}
    assert entries["lqg"].reference is None and "cost/lqg" not in entries["lqg"].values


def test_one_label_two_controllers_is_refused(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.record(*fake(seed=0, label="ppo", agent="agents/ppo", digest="aa"))
        store.record(*fake(seed=1, label="ppo", agent="agents/other", digest="bb"))
        with pytest.raises(LeaderboardError, match="label 'ppo' names two different"):
            build_tables(store)


def test_an_edited_agents_older_rows_are_replaced_not_refused(tmp_path):
    """Same label and path, new files (digest): the rows of the digest finished last are
    the board's, the older ones are left out with a note (issue 31.4)."""
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.record(
            *fake(seed=0, label="ppo", agent="agents/ppo", digest="aa", cost=5.0), finished_at=1.0
        )
        store.record(*fake(seed=1, label="ppo", agent="agents/ppo", digest="bb"), finished_at=2.0)
        board = build_tables(store)
    (table,) = board.tables
    assert set(table.keys["ppo"]) == {1}
    assert [r.seed for r in board.replaced] == [0]
    assert any("1 row(s) of ppo left out: the agent's files changed" in n for n in board.notes())


def test_agent_digest_is_part_of_the_key_and_checked_before_running(tmp_path):
    from vibrogym.evaluation.runner import make_controller

    agent = tmp_path / "ppo"
    shutil.copytree(AGENT, agent)
    data = suite(controllers=["open_loop", str(agent)])
    job = [
        j
        for j in expand(suite_from_dict(data, "t"), available=baselines.available)
        if j.controller == "ppo"
    ][0]
    assert job.controller_spec.digest == agent_digest(agent) == agent_digest(AGENT)
    meta = json.loads((agent / "agent.json").read_text())
    (agent / "agent.json").write_text(json.dumps({**meta, "seed": 99}))
    again = [
        j
        for j in expand(suite_from_dict(data, "t"), available=baselines.available)
        if j.controller == "ppo"
    ][0]
    assert again.key != job.key  # a changed agent is a new job, not a cached result
    with pytest.raises(ValueError, match="files changed since the job was planned"):
        make_controller(job, None)
    assert agent_digest(tmp_path / "missing") is None


def test_suite_version_changes_only_with_the_job_set():
    a = expand(suite_from_dict(suite(), "t"), available=baselines.available)
    b = expand(suite_from_dict(suite(), "t"), available=baselines.available)
    c = expand(suite_from_dict(suite(length=0.6), "t"), available=baselines.available)
    assert {j.suite_version for j in a} == {b[0].suite_version}
    assert c[0].suite_version != a[0].suite_version
