"""Issue 31's hostile-submitter reproductions, each a test: file bombs in agent
directories, deep nesting in every JSON / YAML the project reads, ``module:Name`` env ids
in suites, tasks, agents and stores, forged store rows. Each is refused with one line (a
:class:`~vibrogym.errors.VibrogymError`; the CLI exits 2 with one stderr line, or renders
without the row), imports nothing and stays under 300 MB of Python allocations (the bound
is on memory, never on time)."""

import json
import os
import shutil
import sqlite3
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from vibrogym.agents import directory, hyperparams
from vibrogym.agents.saved_agent import SavedAgent
from vibrogym.cli import main
from vibrogym.errors import VibrogymError
from vibrogym.evaluation import suites as S
from vibrogym.evaluation.html_report import evaluation_history, validation_curve
from vibrogym.evaluation.store import _CHECKED, _blob_checksum, _checksum
from vibrogym.tasks.spec import TASKS_DIR, load_task
from vibrogym.untrusted import MAX_DEPTH

AGENT = directory.resolve_agent_path("reference_agents/apg-inverted_l_payload-s1")
PEAK_BYTES = 300e6
SUITE = {
    "name": "hostile",
    "defaults": {"seeds": [0], "controllers": ["open_loop", "lqg"]},
    "jobs": [
        {"env": "vibrogym/InvertedL-v1", "episode_length_s": 0.2, "scenarios": {"impulse": {}}}
    ],
}


@pytest.fixture()
def agent(tmp_path) -> Path:
    """A copy of a bundled (safe-format) agent to tamper with."""
    d = tmp_path / "agent"
    shutil.copytree(AGENT, d)
    return d


@pytest.fixture()
def marker(tmp_path, monkeypatch) -> Path:
    """A module ``vg_marker`` on sys.path that writes a file when imported: the proof that
    data made the project import (and so run) code."""
    (tmp_path / "vg_marker.py").write_text(
        f"open({str(tmp_path / 'IMPORTED')!r}, 'w').write('ran')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path / "IMPORTED"
    sys.modules.pop("vg_marker", None)


def bounded(fn, *args):
    """``fn(*args)``, asserting its Python allocations peak under :data:`PEAK_BYTES`."""
    tracemalloc.start()
    try:
        out = fn(*args)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < PEAK_BYTES, peak
    return out


def one_line_error(capsys, argv) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, (code, err)
    return err


def deep_json(depth: int) -> str:
    return "[" * depth + "]" * depth


def deep_yaml(depth: int) -> str:
    return "a: " + "[" * depth + "]" * depth + "\n"


# ----------------------------------------------------------------------- file bombs
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_side_files_that_never_end_are_not_read(agent):
    """A FIFO would block the HTML board forever, /dev/zero grow its memory without bound,
    a sparse 8 GB file be read whole: each is refused before a byte is read."""
    os.unlink(agent / "learning_curve.json")
    os.mkfifo(agent / "learning_curve.json")
    assert bounded(validation_curve, agent) is None
    os.unlink(agent / "evaluations.json")
    os.symlink("/dev/zero", agent / "evaluations.json")
    assert bounded(evaluation_history, agent) is None
    os.unlink(agent / "learning_curve.json")
    with open(agent / "learning_curve.json", "wb") as f:
        f.truncate(8 << 30)  # sparse: no disk used
    assert bounded(validation_curve, agent) is None


def test_a_sparse_giant_in_an_agent_directory_is_refused_by_its_digest(agent, tmp_path, capsys):
    with open(agent / "extra.bin", "wb") as f:
        f.truncate(8 << 30)
    with pytest.raises(VibrogymError, match="more than the .* allowed"):
        bounded(directory.agent_digest, agent)
    suite = tmp_path / "s.yaml"
    suite.write_text(json.dumps(SUITE))
    err = one_line_error(
        capsys,
        [
            "bench",
            "--suite",
            str(suite),
            "--agent",
            str(agent),
            "--store",
            str(tmp_path / "r.sqlite"),
            "--no-progress",
        ],
    )
    assert "extra.bin" in err


def test_a_symlink_out_of_an_agent_directory_is_not_followed(agent, tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("not for you")
    os.unlink(agent / "config.yml")
    os.symlink(secret, agent / "config.yml")
    with pytest.raises(VibrogymError, match="points outside"):
        SavedAgent.load(agent)
    with pytest.raises(VibrogymError, match="points outside"):
        directory.agent_digest(agent)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("num_timesteps", float("nan"), "num_timesteps"),
        ("num_timesteps", "1e5", "num_timesteps"),
        ("num_timesteps", -3, "num_timesteps"),
        ("seed", "zero", "seed"),
        ("metrics", [1, 2], "metrics"),
        ("env_kwargs", "x", "env_kwargs"),
    ],
)
def test_malformed_agent_fields_are_one_line(agent, field, value, message):
    meta = json.loads((agent / "agent.json").read_text())
    meta[field] = value
    (agent / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(VibrogymError, match=message):
        SavedAgent.load(agent)


def test_deep_agent_json_is_refused(agent, capsys):
    (agent / "agent.json").write_text(deep_json(100_000))
    with pytest.raises(VibrogymError, match="(deeper than|not valid JSON)"):
        bounded(SavedAgent.load, agent)
    one_line_error(capsys, ["evaluate", "--controller", str(agent), "--seeds", "0"])


@pytest.mark.parametrize(
    "content",
    [
        b"\x00" * 64,  # not a zip
        None,  # an object array (a pickle inside the .npy)
    ],
)
def test_a_bad_normalisation_file_is_refused(agent, content, capsys):
    meta = json.loads((agent / "agent.json").read_text())
    meta["normalize"] = True
    (agent / "agent.json").write_text(json.dumps(meta))
    path = agent / "vecnormalize.npz"
    if content is None:
        np.savez(path, mean=np.array([object()], dtype=object), var=np.ones(1))
    else:
        path.write_bytes(content)
    with pytest.raises(VibrogymError):
        SavedAgent.load(agent).normalization()
    one_line_error(capsys, ["evaluate", "--controller", str(agent), "--seeds", "0"])


# ----------------------------------------------------------------------- deep YAML
def test_deep_yaml_is_one_line_in_suites_tasks_and_train_configs(tmp_path, capsys):
    text = deep_yaml(MAX_DEPTH + 10)
    suite = tmp_path / "deep.yaml"
    suite.write_text(text)
    with pytest.raises(VibrogymError, match="nests deeper"):
        S.load_suite(suite)
    with pytest.raises(VibrogymError, match="nests deeper"):
        load_task(suite)
    with pytest.raises(VibrogymError, match="nests deeper"):
        hyperparams.load_config("ppo", "vibrogym/InvertedL-v1", suite)
    err = one_line_error(
        capsys,
        [
            "train",
            "--algo",
            "ppo",
            "--env",
            "vibrogym/InvertedL-v1",
            "--config",
            str(suite),
            "--total-steps",
            "256",
        ],
    )
    assert "nests deeper" in err
    one_line_error(capsys, ["bench", "--suite", str(suite), "--store", str(tmp_path / "r.sqlite")])


# ----------------------------------------------------------------------- module:Name ids
def test_a_module_env_id_in_a_suite_is_refused_without_importing(tmp_path, marker, capsys):
    data = json.loads(json.dumps(SUITE))
    data["jobs"][0]["env"] = "vg_marker:Env-v0"
    suite = tmp_path / "s.yaml"
    suite.write_text(json.dumps(data))
    one_line_error(
        capsys,
        ["bench", "--suite", str(suite), "--store", str(tmp_path / "r.sqlite"), "--no-progress"],
    )
    assert not marker.exists()


def test_a_module_env_id_in_a_task_is_refused_without_importing(tmp_path, marker):
    text = (TASKS_DIR / "inverted_l_impulse.yaml").read_text()
    assert "vibrogym/InvertedL-v1" in text
    task = tmp_path / "t.yaml"
    task.write_text(text.replace("vibrogym/InvertedL-v1", "vg_marker:Env-v0"))
    with pytest.raises(VibrogymError):
        load_task(task)
    assert not marker.exists()


def test_a_module_env_id_in_an_agent_is_refused_without_importing(agent, marker, capsys):
    meta = json.loads((agent / "agent.json").read_text())
    meta["env_id"] = "vg_marker:Env-v0"
    (agent / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(VibrogymError, match="env_id"):
        SavedAgent.load(agent)
    one_line_error(capsys, ["evaluate", "--controller", str(agent), "--seeds", "0"])
    assert not marker.exists()


# ----------------------------------------------------------------------- forged stores
@pytest.fixture(scope="module")
def store(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    (d / "s.yaml").write_text(json.dumps(SUITE))
    db = d / "r.sqlite"
    assert (
        main(
            [
                "bench",
                "--suite",
                str(d / "s.yaml"),
                "--store",
                str(db),
                "--workers",
                "1",
                "--no-progress",
                "--no-leaderboard",
            ]
        )
        == 0
    )
    return db


def forged(store, tmp_path, **changes) -> Path:
    """A copy of ``store`` with the lqg row's columns changed and its checksum recomputed
    (so only the reader's own checks stand between the row and the page)."""
    db = tmp_path / "forged.sqlite"
    db.write_bytes(store.read_bytes())
    con = sqlite3.connect(db)
    row = dict(
        zip(
            _CHECKED,
            con.execute(
                f"SELECT {', '.join(_CHECKED)} FROM jobs WHERE controller = 'lqg'"
            ).fetchone(),
        )
    )
    series = changes.pop("series", None)
    row.update(changes)
    sets = "".join(f"{c} = ?, " for c in changes)
    con.execute(
        f"UPDATE jobs SET {sets}checksum = ? WHERE key = ?",
        (*changes.values(), _checksum(row), row["key"]),
    )
    if series is not None:
        con.execute(
            "UPDATE series SET npz = ?, checksum = ? WHERE key = ?",
            (series, _blob_checksum(series), row["key"]),
        )
    con.execute("DELETE FROM provenance")  # a forger cannot sign: every row unverified
    con.commit()
    con.close()
    return db


def npz(**arrays) -> bytes:
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


@pytest.mark.parametrize(
    "changes",
    [
        {"metrics": deep_json(100_000)},
        {"metrics": json.dumps({"lq_cost": "0.001"})},
        {"config": deep_json(5000)},
        {"timings": json.dumps({"design_s": [1]})},
        {"series": npz(outputs=np.zeros(5), fs=np.array(200.0))},  # 1-D outputs
        {"series": npz(outputs=np.zeros((10, 2)), fs=np.array(-1.0))},
        {"series": npz(outputs=np.zeros((2, 5000)), fs=np.array(200.0))},  # 5000 channels
        {"series": b"PK\x03\x04 not a zip"},
    ],
    ids=[
        "deep-metrics",
        "string-metric",
        "deep-config",
        "list-timing",
        "1d-series",
        "negative-fs",
        "wide-series",
        "not-a-zip",
    ],
)
def test_forged_rows_never_give_a_traceback(store, tmp_path, capsys, changes):
    db = forged(store, tmp_path, **changes)
    for argv in (
        ["leaderboard", "--store", str(db)],
        [
            "leaderboard",
            "--store",
            str(db),
            "--format",
            "html",
            "--output",
            str(tmp_path / "b.html"),
        ],
        [
            "plot",
            "--store",
            str(db),
            "--env",
            "vibrogym/InvertedL-v1",
            "--scenario",
            "impulse",
            "--controller",
            "lqg",
            "--output",
            str(tmp_path / "p.png"),
        ],
    ):
        code = bounded(main, argv)
        err = capsys.readouterr().err
        assert code in (0, 1, 2) and "Traceback" not in err, (argv[0], err)
        assert code == 0 or err.count("\n") >= 1


def test_a_module_env_id_in_a_store_row_never_imports(store, tmp_path, marker, capsys):
    con = sqlite3.connect(store)
    config = json.loads(
        con.execute("SELECT config FROM jobs WHERE controller = 'lqg'").fetchone()[0]
    )
    con.close()
    config["env_id"] = "vg_marker:Env-v0"
    db = forged(
        store, tmp_path, env_id="vg_marker:Env-v0", config=json.dumps(config, sort_keys=True)
    )
    for argv in (
        [
            "leaderboard",
            "--store",
            str(db),
            "--format",
            "html",
            "--output",
            str(tmp_path / "b.html"),
        ],
        ["leaderboard", "--store", str(db)],
        ["verify", str(db), "--sample", "0"],
    ):
        code = main(argv)
        err = capsys.readouterr().err
        assert code in (0, 1, 2) and "Traceback" not in err, (argv[0], err)
    assert not marker.exists()


# ----------------------------------------------------------------------- small inputs
def test_an_episode_too_long_to_store_is_refused_before_it_runs(tmp_path, capsys):
    """3600 s at 20 kHz is within the AMB env's own ranges: 7.2e7 steps, whose series
    exhausted memory after a minute."""
    data = {
        "name": "long",
        "defaults": {"seeds": [0], "controllers": ["open_loop"]},
        "jobs": [
            {
                "env": "vibrogym/AMBSpindle-v1",
                "episode_length_s": 3600,
                "env_kwargs": {"control_rate_hz": 20000},
                "scenarios": {"unbalance": {}},
            }
        ],
    }
    suite = tmp_path / "long.yaml"
    suite.write_text(json.dumps(data))
    err = bounded(
        one_line_error,
        capsys,
        ["bench", "--suite", str(suite), "--store", str(tmp_path / "r.sqlite"), "--no-progress"],
    )
    assert "72000000 control steps" in err


def test_small_inputs_are_checked(capsys):
    import gymnasium as gym

    err = one_line_error(
        capsys,
        [
            "evaluate",
            "--env",
            "vibrogym/InvertedL-v1",
            "--controller",
            "lqg",
            "--episode-length-s",
            "0",
        ],
    )
    assert "episode_length_s = 0.0 s is outside" in err
    with pytest.raises(VibrogymError, match="num_envs must be an integer"):
        gym.make_vec(
            "vibrogym/InvertedL-v1", num_envs=True, vectorization_mode="vector_entry_point"
        )


def test_markdown_cells_cannot_break_their_table():
    from vibrogym.evaluation import markdown as md

    assert md.cell("a|b\nc <script>& >= 5") == "a\\|b c &lt;script>& >= 5"
    assert md.cell("ppo_1e5.s1") == "ppo_1e5.s1"  # plain names stay as written
    lines = md.table(["x|y"], [["1\n2"]])
    assert lines == ["| x\\|y |", "|---|", "| 1 2 |"]


def test_an_edited_agent_is_a_new_row_and_its_old_rows_are_replaced(agent, tmp_path, capsys):
    """Its job key holds the files' digest: the edit reruns it, the old row is left out with
    a note, and neither bench nor leaderboard refuses the store."""
    suite = tmp_path / "s.yaml"
    suite.write_text(json.dumps(SUITE))
    db = tmp_path / "r.sqlite"
    argv = [
        "bench",
        "--suite",
        str(suite),
        "--agent",
        str(agent),
        "--store",
        str(db),
        "--workers",
        "1",
        "--no-progress",
    ]
    assert main(argv) == 0
    capsys.readouterr()
    meta = json.loads((agent / "agent.json").read_text())
    meta["metrics"]["edited"] = 1.0
    (agent / "agent.json").write_text(json.dumps(meta))
    assert main(argv) == 0
    out = capsys.readouterr().out
    from vibrogym.agents.submission import submission

    label = submission(agent).label  # a user's copy: apg+<recipe>.s1, never the bundled apg
    assert "3 jobs, 2 already done, 1 run" in out and f"1 row(s) of {label} left out" in out
    assert main(["leaderboard", "--store", str(db), "--format", "csv"]) == 0
    apg = [line.split(",") for line in capsys.readouterr().out.splitlines() if f",{label}," in line]
    assert apg and all(cols[6] == "1" for cols in apg)  # one seed: the rows never mixed
