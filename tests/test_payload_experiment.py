"""The payload-experiment command on a short version (reduced grid, short episode)."""

import argparse
import math

from vibrogym.commands import payload_experiment as pe


def test_command_runs_short_version_and_prints_the_table(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="vibrogym")
    sub = parser.add_subparsers(dest="command")
    pe.add_parser(sub)
    args = parser.parse_args(
        [
            "payload-experiment",
            "--payloads",
            "20",
            "--episode-length-s",
            "4.5",
            "--windows",
            "256",
            "--grid",
            "reduced",
            "--cache-dir",
            str(tmp_path),
        ]
    )
    assert pe.run(args) == 0
    out = capsys.readouterr().out
    for label in ("open loop", "fixed LQG 2 g", "LVQ switching R=256", "ALQG", "att m2 s2"):
        assert label in out
    assert "classes for 20 systems" in out


def test_experiment_rows_are_consistent(tmp_path):
    rows, table = pe.run_experiment(
        (20,),
        episode_length_s=6.0,
        windows=(256,),
        grid=pe.reduced_grid(),
        cache=tmp_path,
        alqg=False,
    )
    by = {r["controller"].split(" (")[0]: r for r in rows}
    ol, lvq = by["open loop"], by["LVQ switching R=256"]
    # open loop against itself: zero attenuation, no voltage
    assert all(ol[f"att m{k} s{j}"] == 0.0 for k in (1, 2) for j in (1, 2))
    assert ol["Vpk1"] == ol["Vpk2"] == 0.0
    # the switching controller switched, damps both modes at both sensors, within +-220 V
    assert lvq["info"]["switches"] >= 1
    assert all(lvq[f"att m{k} s{j}"] > 3.0 for k in (1, 2) for j in (1, 2))
    assert lvq["Vpk1"] <= 200.0 and lvq["Vpk2"] <= 200.0  # design weights: no saturation
    # measured 1.08 s (fixed 2 g LQG: 1.69 s); modal amplitudes below the open loop's
    assert math.isfinite(lvq["ts2"]) and lvq["ts2"] < 1.5
    assert all(lvq[f"A m{k} s{j}"] < ol[f"A m{k} s{j}"] - 3.0 for k in (1, 2) for j in (1, 2))


def test_scenario_scaling_and_ordering_counts():
    sc = pe.scenario_dict(10, 0.25)
    assert [ev["amplitude"] for ev in sc["excitation"]] == [0.00025, 0.00025]
    assert pe.scenario_dict(10)["excitation"][0]["amplitude"] == 0.001  # the named one kept
    rows = [
        {"payload_g": p, "seed": s, "controller": c, "ts2": t}
        for p, s, c, t in [
            (10, 0, "LVQ switching R=512", 0.5),
            (10, 0, "ALQG", 0.7),
            (10, 0, "fixed LQG 2 g (rho 1)", 1.0),
            (20, 0, "LVQ switching R=512", 0.9),
            (20, 0, "ALQG", 0.7),
            (20, 0, "fixed LQG 2 g (rho 1)", 0.9),
        ]
    ]
    assert pe.ordering_counts(rows) == {
        "LVQ switching R=512 < ALQG < fixed LQG": 1,
        "ALQG < LVQ switching R=512 < fixed LQG": 1,
    }
