"""One owner of an agent directory per process (vibrogym.agents.directory): each agent is
read once while its files are unchanged, and read again as soon as one changes."""

import json
import os
import shutil
import time

import pytest

from vibrogym.agents import directory as D
from vibrogym.agents.saved_agent import SavedAgent

BUNDLED = D.resolve_agent_path("reference_agents/ppo_1e5-inverted_l_impulse-s1")


@pytest.fixture
def counted(monkeypatch):
    """Counts of the loader's and the digest's reads (``SavedAgent.load``, whole files)."""
    import vibrogym.untrusted as U

    calls = {"load": 0, "bytes": 0}
    load, read_bytes = SavedAgent.load.__func__, U.read_bytes

    def counting_load(cls, path):
        calls["load"] += 1
        return load(cls, path)

    def counting_bytes(*a, **k):
        calls["bytes"] += 1
        return read_bytes(*a, **k)

    monkeypatch.setattr(SavedAgent, "load", classmethod(counting_load))
    monkeypatch.setattr(U, "read_bytes", counting_bytes)
    monkeypatch.setattr(D, "_CACHE", {})
    return calls


def _settled_copy(src, dest, monkeypatch):
    """A copy of an agent directory whose files count as settled: STABLE_S 0 (a fresh copy
    is younger than the real 2 s, and the change time cannot be set back)."""
    shutil.copytree(src, dest)
    monkeypatch.setattr(D, "STABLE_S", 0.0)
    time.sleep(0.01)  # past the copy's timestamps on a coarse clock
    return dest


def test_a_bundled_agent_is_read_once_and_every_caller_gets_its_own_copy(counted):
    first = D.load_agent(BUNDLED)
    second = D.load_agent(BUNDLED)
    assert counted["load"] == 1
    assert first == second and first is not second
    first.metadata["name"] = "changed by one caller"
    assert D.load_agent(BUNDLED).metadata["name"] != "changed by one caller"
    assert D.agent_metadata(BUNDLED) == second.metadata and counted["load"] == 1
    digest = D.agent_digest(BUNDLED)
    hashed = counted["bytes"]
    assert hashed >= len([f for f in os.listdir(BUNDLED) if os.path.isfile(f"{BUNDLED}/{f}")])
    assert D.agent_digest(BUNDLED) == digest and counted["bytes"] == hashed
    # the path as the caller gave it (a relative spelling of the same directory)
    assert D.load_agent(os.path.relpath(BUNDLED)).path == type(first.path)(os.path.relpath(BUNDLED))


def test_a_changed_file_is_read_again(counted, tmp_path, monkeypatch):
    d = _settled_copy(BUNDLED, tmp_path / "agent", monkeypatch)
    digest = D.agent_digest(d)
    assert D.load_agent(d).metadata.get("name") != "renamed"
    assert counted["load"] == 1
    meta = json.loads((d / "agent.json").read_text())
    meta["name"] = "renamed"
    (d / "agent.json").write_text(json.dumps(meta))
    assert D.load_agent(d).metadata["name"] == "renamed" and counted["load"] == 2
    assert D.agent_digest(d) != digest
    # same size, same modification time: the change time still differs
    weights = d / "policy.safetensors"
    st = weights.stat()
    data = bytearray(weights.read_bytes())
    data[-1] ^= 1
    weights.write_bytes(bytes(data))
    os.utime(weights, ns=(st.st_atime_ns, st.st_mtime_ns))
    before = D.agent_digest(d)
    data[-1] ^= 1
    time.sleep(0.01)
    weights.write_bytes(bytes(data))
    os.utime(weights, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert D.agent_digest(d) != before
    (d / "extra.txt").write_text("x")  # a file added is part of the digest
    assert D.agent_digest(d) != digest


def test_a_directory_younger_than_the_timestamp_tick_is_never_kept(counted, tmp_path):
    """A value read while a file is younger than STABLE_S is returned but not kept: a second
    write within the same clock tick would leave the signature unchanged."""
    d = tmp_path / "fresh"
    shutil.copytree(BUNDLED, d)
    assert D.load_agent(d) == D.load_agent(d)
    assert counted["load"] == 2 and not D._CACHE


def test_an_unloadable_directory_is_not_kept_and_its_metadata_read_leniently(
    counted, tmp_path, monkeypatch
):
    monkeypatch.setattr(D, "STABLE_S", 0.0)
    d = tmp_path / "partial"
    d.mkdir()
    (d / "agent.json").write_text(json.dumps({"algo": "ppo", "num_timesteps": 5}))
    time.sleep(0.01)
    with pytest.raises(Exception, match="format"):
        D.load_agent(d)
    assert D.agent_metadata(d) == {"algo": "ppo", "num_timesteps": 5}
    assert D.agent_metadata(tmp_path / "missing") == {}
    assert counted["load"] == 3 and list(D._CACHE) == []  # each read again, none kept
