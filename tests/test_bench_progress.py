"""The benchmark's progress bar names the batches being played (a long design is not a
frozen line)."""

from vibrogym.evaluation import runner
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import ControllerSpec, Job


class _Bar:
    def __init__(self):
        self.descriptions, self.refreshes = [], 0

    def set_description_str(self, text, refresh=True):
        self.descriptions.append(text)

    def refresh(self):
        self.refreshes += 1


def test_heartbeat_names_the_playing_batches():
    bar = _Bar()
    running = {0: "AMBSpindle-v1 hinf_amb"}
    beat = runner._Heartbeat(bar, running, period_s=3600)  # no tick during the test
    try:
        beat.show()
        assert bar.descriptions[-1] == "bench (playing AMBSpindle-v1 hinf_amb)"
        beat.running_of = lambda: {k: f"InvertedL-v1 c{k}" for k in range(5)}
        assert beat.labels() == ["InvertedL-v1 c0", "InvertedL-v1 c1", "InvertedL-v1 c2", "+2 more"]
    finally:
        beat.stop()
    assert bar.refreshes == 1


def test_serial_run_shows_what_it_plays(capsys):
    spec = ControllerSpec(label="open_loop", baseline="open_loop")
    jobs = [
        Job(
            suite="s",
            env_id="vibrogym/InvertedL-v1",
            scenario="impulse",
            controller="open_loop",
            seed=k,
            controller_spec=spec,
            scenario_options={"name": "impulse"},
            episode_length_s=0.05,
        )
        for k in (0, 1)
    ]
    with ResultStore(":memory:") as store:
        counts = runner.run_jobs(jobs, store, backend="serial", progress=True)
    assert counts["done"] == 2
    assert "bench (playing InvertedL-v1 open_loop)" in capsys.readouterr().err
