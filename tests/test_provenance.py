"""Rows whose origin the board can prove (issue 31.3): a forged row whose checksum was
recomputed is shown unverified, recomputed by bench and found by ``vibrogym verify``; a
row edited after this machine signed it is damaged; a store from another machine's key is
unverified everywhere but still readable."""

import json
import os
import sqlite3

import pytest

from vibrogym.cli import main
from vibrogym.evaluation import provenance
from vibrogym.evaluation.store import _CHECKED, ResultStore, _checksum

SUITE = {
    "name": "prov",
    "defaults": {"seeds": [0, 1], "controllers": ["open_loop", "lqg"]},
    "jobs": [
        {"env": "vibrogym/InvertedL-v1", "episode_length_s": 0.3, "scenarios": {"impulse": {}}}
    ],
}


def bench(tmp_path, db, *extra):
    suite = tmp_path / "prov.yaml"
    suite.write_text(json.dumps(SUITE))
    return main(
        [
            "bench",
            "--suite",
            str(suite),
            "--store",
            str(db),
            "--workers",
            "1",
            "--no-progress",
            "--no-leaderboard",
            *extra,
        ]
    )


@pytest.fixture(scope="module")
def benched(tmp_path_factory):
    d = tmp_path_factory.mktemp("prov")
    db = d / "r.sqlite"
    assert bench(d, db) == 0
    return db


def copy(db, tmp_path):
    out = tmp_path / "copy.sqlite"
    con = sqlite3.connect(db)
    con.execute("VACUUM INTO ?", (str(out),))  # WAL content included
    con.close()
    return out


def forge(db, controller="lqg", seed=1, factor=0.01):
    """What a hostile submitter does: scale a row's cost and recompute its (unkeyed)
    checksum, so the row passes every damage check."""
    con = sqlite3.connect(db)
    rec = con.execute(
        f"SELECT {', '.join(_CHECKED)} FROM jobs WHERE controller = ? AND seed = ?",
        (controller, seed),
    ).fetchone()
    row = dict(zip(_CHECKED, rec))
    metrics = json.loads(row["metrics"])
    metrics["lq_cost"] *= factor
    row["metrics"] = json.dumps(metrics, sort_keys=True)
    con.execute(
        "UPDATE jobs SET metrics = ?, checksum = ? WHERE key = ?",
        (row["metrics"], _checksum(row), row["key"]),
    )
    return con, row["key"]


def test_rows_are_signed_and_record_where_they_were_computed(benched):
    with ResultStore(benched, readonly=True) as store:
        rows = store.rows()
    assert len(rows) == 4 and all(r.verified for r in rows)
    machine = json.loads(rows[0].machine)
    assert set(machine) >= {"host", "cpu", "blas", "python", "numpy", "vibrogym"}
    assert rows[0].code_hash == provenance.code_hash() and len(rows[0].code_hash) == 32


def test_a_forged_row_is_unverified_recomputed_and_found_by_verify(benched, tmp_path, capsys):
    db = copy(benched, tmp_path)
    con, key = forge(db)
    con.execute("DELETE FROM provenance WHERE key = ?", (key,))  # the forger drops the MAC
    con.commit()
    con.close()
    with ResultStore(db, readonly=True) as store:
        assert not store.get(key).verified  # passes its checksum, but nothing vouches for it
    assert main(["leaderboard", "--store", str(db)]) == 0
    out = capsys.readouterr()
    assert "1 of 4 rows unverified" in out.err + out.out and "lqg (1)" in out.err + out.out
    assert main(["verify", str(db), "--sample", "0"]) == 1
    out = capsys.readouterr().out
    assert "3 signed with this machine's key, 1 unverified, 0 damaged" in out
    assert f"MISMATCH job {key}" in out and "lq_cost" in out and "1 mismatch(es)" in out
    assert main(["verify", str(db), "--sample", "1", "--unverified"]) == 1  # drawn from 1 row
    assert f"MISMATCH job {key}" in capsys.readouterr().out
    assert bench(tmp_path, db) == 0
    captured = capsys.readouterr()
    assert "recomputing the planned jobs among 1 unverified row" in captured.err
    assert "4 jobs, 3 already done, 1 run" in captured.out
    assert main(["verify", str(db), "--sample", "0"]) == 0
    assert "0 mismatch(es)" in capsys.readouterr().out


def test_a_row_edited_after_signing_is_damaged(benched, tmp_path, capsys):
    db = copy(benched, tmp_path)
    con, key = forge(db)  # the MAC left in place no longer matches
    con.commit()
    con.close()
    assert main(["leaderboard", "--store", str(db)]) == 1
    err = capsys.readouterr().err
    assert "1 damaged row(s) left out" in err and "signature does not match" in err
    assert main(["verify", str(db), "--sample", "0"]) == 1
    assert f"DAMAGED job {key!r}" in capsys.readouterr().out


def test_another_machines_store_is_unverified_and_kept_on_request(
    benched, tmp_path, capsys, monkeypatch
):
    db = copy(benched, tmp_path)
    monkeypatch.setenv(provenance.KEY_ENV, str(tmp_path / "other.key"))
    with ResultStore(db, readonly=True) as store:  # a reader never creates a key
        assert not store.can_sign and not any(r.verified for r in store.rows())
    assert not (tmp_path / "other.key").exists()
    assert bench(tmp_path, db, "--keep-unverified") == 0  # the bench makes this machine's key
    assert "4 jobs, 4 already done, 0 run" in capsys.readouterr().out
    assert (tmp_path / "other.key").stat().st_mode & 0o777 == 0o600
    assert bench(tmp_path, db) == 0
    assert "4 jobs, 0 already done, 4 run" in capsys.readouterr().out
    with ResultStore(db, readonly=True) as store:
        assert all(r.verified for r in store.rows())


def test_a_bad_key_file_is_one_clear_error(tmp_path, monkeypatch, capsys):
    key = tmp_path / "k"
    key.write_text("abc\n")
    monkeypatch.setenv(provenance.KEY_ENV, str(key))
    assert bench(tmp_path, tmp_path / "r.sqlite") == 2
    err = capsys.readouterr().err
    assert "signing key" in err and "32 bytes of hex" in err and err.count("\n") == 1


def test_signatures_bind_every_field():
    k = os.urandom(32)
    base = provenance.mac(k, "a", "bc")
    assert base != provenance.mac(k, "ab", "c")  # length-prefixed: no field shifting
    assert base != provenance.mac(os.urandom(32), "a", "bc")
    assert provenance.signer_id(k) != provenance.signer_id(os.urandom(32))
