"""The shared HTML page pieces: output names and units, axis prefixes, learning curves."""

import json

import pytest

from vibrogym.evaluation import html_report as H


@pytest.mark.parametrize(
    "env_id, expected",
    [
        ("vibrogym/InvertedL-v1", ["sensor 1 (V)", "sensor 2 (V)"]),
        ("vibrogym/ViscoelasticBeam-v1", ["strain (microstrain)", "tip deflection (m)"]),
        ("vibrogym/AMBSpindle-v1", ["x left (m)", "x right (m)", "y left (m)", "y right (m)"]),
    ],
)
def test_output_labels_come_from_the_envs_hints_and_info_docs(env_id, expected):
    # names and units: evaluation_hints().output_names / .output_units
    assert H.output_labels(env_id, {}, len(expected)) == expected


def test_output_labels_fall_back_to_numbers():
    assert H.output_labels("vibrogym/NoSuchEnv-v1", {}, 2) == ["output 1", "output 2"]
    assert H.output_labels("vibrogym/InvertedL-v1", {}, 3)[2] == "output 3"


def test_axis_prefix_removes_the_offset():
    assert H._scaled("x left (m)", 1.2e-5) == ("x left (µm)", 1e6)
    assert H._scaled("sensor 1 (V)", 25.0) == ("sensor 1 (V)", 1.0)
    assert H._scaled("strain (microstrain)", 1e-3) == ("strain (microstrain)", 1.0)
    assert H._scaled("gap (m)", 3e-4)[0] == "gap (µm)"


def test_learning_curve_reads_the_stored_history(tmp_path):
    trained = tmp_path / "trained"
    (trained / "logs").mkdir(parents=True)
    (trained / "logs" / "evaluations.json").write_text(
        json.dumps(
            [
                {"step": 1000, "metrics": {"lq_cost": 3.0}},
                {"step": 2000, "metrics": {"lq_cost": 2.0}},
            ]
        )
    )
    bare = tmp_path / "bare"
    bare.mkdir()
    assert H.evaluation_history(trained)[1]["step"] == 2000
    assert H.evaluation_history(bare) is None
    uri, missing = H.learning_curve({"ppo.s1": str(trained), "ppo.s2": str(bare)})
    assert uri.startswith("data:image/png;base64,") and missing == ["ppo.s2"]
    block = H.learning_section({"ppo.s2": str(bare)})
    assert "no learning curve stored for: ppo.s2" in block and "<img" not in block


def test_charts_use_a_log_axis_over_more_than_a_decade():
    nan = float("nan")
    assert H.log_axis([0.1, 0.09, 0.11, 600.0, nan])  # the AMB board: LQG 0.07, SAC 596
    assert not H.log_axis([0.072, 0.083])  # settling times within 15 %
    assert not H.log_axis([-0.2, 0.9, 1.0])  # normalised scores can be negative
    assert H.score_chart(
        [("a", "classical", 0.1, 0.09, 0.11), ("b", "agent", 600.0, nan, nan)], "cost"
    ).startswith("data:image/png;base64,")
    assert H.score_chart([("a", "bound", nan, 0, 0)], "cost") is None


def test_suite_page_escapes_labels_and_names_from_the_store():
    from vibrogym.evaluation.leaderboard import build_tables, to_html
    from vibrogym.evaluation.store import ResultStore
    from vibrogym.evaluation.suites import ControllerSpec, Job

    evil = "<script>alert(1)</script>"
    store = ResultStore(":memory:")
    for label, cost in (("open_loop", 10.0), (evil, 2.0)):
        spec = ControllerSpec(label=label, baseline="open_loop" if label == "open_loop" else "lqg")
        job = Job(
            suite=f"s{evil}",
            env_id="vibrogym/InvertedL-v1",
            scenario=f"sc'{evil}",
            controller=label,
            seed=0,
            controller_spec=spec,
        )
        store.record(job, {"lq_cost": cost})
    page = to_html(build_tables(store))
    assert "<script" not in page and "&lt;script&gt;" in page
    assert "id='s-script-alert-1-script-" in page  # anchors keep only [A-Za-z0-9_.-]
