"""Sweeps (vibrogym.tasks.sweep): declared plans, Optuna on validation, Ray as the scheduler.

The trainings are tiny (linear PPO, 2 copies, 32-step rollouts, 128 env steps) on a copy of
``inverted_l_impulse`` shortened to 0.32 s episodes with one validation run, so each takes
about a second once torch is imported. The Ray tests share one local Ray instance (about
10 s to start here, then ~15 s for the first runs while two workers import torch: ~30 s for
both) and skip without Ray (the ``sweep`` extra); the Optuna tests skip without optuna.
"""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import pytest
import yaml

from vibrogym.cli import main as cli_main
from vibrogym.tasks import sweep as sw
from vibrogym.tasks.spec import TASKS_DIR
from vibrogym.tasks.sweep_plan import PlanError, load_plan, plan_from_dict

#: Hyper-parameters that make a linear-PPO run tiny (the plan's overrides).
TINY = {
    "n_envs": 2,
    "n_steps": 32,
    "batch_size": 32,
    "n_epochs": 1,
    "policy_kwargs": {"net_arch": {"pi": [], "vf": [16]}, "log_std_init": -1.0},
}


@pytest.fixture(scope="module")
def task_file(tmp_path_factory) -> Path:
    """``inverted_l_impulse`` with 0.32 s episodes, impulses in the first 0.25 s, one
    validation run and the test scenarios that fit in 0.32 s."""
    data = yaml.safe_load((TASKS_DIR / "inverted_l_impulse.yaml").read_text())
    data.update(
        name="tiny_impulse",
        episode_length_s=0.32,
        validation={"seeds": [100], "samples": 1, "sample_seed": 7},
    )
    data["training"]["events"]["excitation"].update(count=[1, 1], time=[0.05, 0.25])
    data["test"]["scenarios"].pop("impulse_pair")
    data.pop("tuning")
    path = tmp_path_factory.mktemp("task") / "tiny_impulse.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def plan_data(task_file, *, seeds=(1, 2), search=None, trials=2, budget=128) -> dict:
    fam = {"algo": "ppo", "config": "ppo_linear.yml"}
    if search is not None:
        fam["search"] = {"trials": trials, "startup_trials": 1, "space": search}
    return {
        "version": 1,
        "families": {"lin": fam},
        "runs": [
            {
                "task": str(task_file),
                "family": "lin",
                "budget": budget,
                "eval_freq": 64,
                "seeds": list(seeds),
                "overrides": {k: v for k, v in TINY.items() if k not in (search or {})},
                "search": {"seed": 0, "budget": budget},
            }
        ],
    }


SPACE = {
    "learning_rate": {
        "type": "float",
        "low": 1e-4,
        "high": 1e-2,
        "log": True,
        "schedule": "linear",
    },
    "n_epochs": {"type": "categorical", "choices": [1, 2]},
}


# --------------------------------------------------------------------------- plans
@pytest.mark.parametrize(
    "path, value, expected",
    [
        (
            ("families", "lin", "search", "space", "learning_rate", "low"),
            -1.0,
            "plan.families.lin.search.space.learning_rate.low: -1.0 is not in the allowed range",
        ),
        (
            ("families", "lin", "search", "space", "learning_rate", "high"),
            1e-5,
            "plan.families.lin.search.space.learning_rate.high: 1e-05 is not in the allowed range",
        ),
        (
            ("families", "lin", "search", "space", "n_epochs", "choices"),
            [],
            "plan.families.lin.search.space.n_epochs.choices: [] is not a non-empty list",
        ),
        (
            ("families", "lin", "search", "space", "n_epochs", "choices"),
            [1, 0],
            "plan.families.lin.search.space.n_epochs (value 0, on tiny_impulse): n_epochs = 0 is "
            "outside the allowed range [1, inf]",
        ),
        (
            ("families", "lin", "search", "space", "n_epochs", "type"),
            "choice",
            "plan.families.lin.search.space.n_epochs.type: 'choice' is not one of ['float', 'int', "
            "'categorical']",
        ),
        (
            ("families", "lin", "search", "trials"),
            0,
            "plan.families.lin.search.trials: 0 is not in the allowed range [1, 10000] trials",
        ),
        (("families", "lin", "algo"), "a2c", "plan.families.lin.algo: algo = 'a2c' is not one of"),
        (
            ("runs", 0, "budget"),
            0,
            "plan.runs[0].budget: 0 is not in the allowed range [1, 1e+10] env steps",
        ),
        (
            ("runs", 0, "search", "budget"),
            256,
            "plan.runs[0].search.budget: 256 is not in the allowed range [1, 128] env steps (at "
            "most budget = 128)",
        ),
        (("runs", 0, "seeds"), [1, 1], "plan.runs[0].seeds: [1, 1] is not a list of distinct"),
        (
            ("runs", 0, "search", "seed"),
            2,
            "plan.runs[0].search.seed: 2 is also one of the seeds [1, 2]",
        ),
        (
            ("runs", 0, "overrides", "n_epochs"),
            3,
            "plan.runs[0].overrides.n_epochs: also searched (plan.families.lin.search.space."
            "n_epochs)",
        ),
        (
            ("runs", 0, "overrides", "n_timesteps"),
            3,
            "plan.runs[0].overrides.n_timesteps: the budget is the run's 'budget' key",
        ),
        (
            ("runs", 0, "overrides", "gama"),
            0.9,
            "plan.runs[0].overrides: ppo hyper-parameters: unknown key(s) ['gama']",
        ),
        (("runs", 0, "family"), "ppo", "plan.runs[0].family: 'ppo' is not a family of the plan"),
        (
            ("runs", 0, "task"),
            "inverted_l_impuls",
            "plan.runs[0].task: task 'inverted_l_impuls' is not one of",
        ),
        (("version",), 2, "plan.version: 2 is not 1"),
    ],
)
def test_plan_errors_name_the_field(task_file, path, value, expected):
    data = plan_data(task_file, search=copy.deepcopy(SPACE))
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(PlanError) as info:
        plan_from_dict(data, "plan")
    assert str(info.value).startswith(expected), str(info.value)


def test_plan_refuses_unknown_search_keys_with_a_hint(task_file):
    data = plan_data(task_file, search={"n_stepz": {"type": "int", "low": 8, "high": 64}})
    with pytest.raises(
        PlanError,
        match=r"families\.lin\.search\.space\.n_stepz: 'n_stepz' "
        r"is not a searchable key of ppo \(did you mean "
        r"'n_steps'\?\)",
    ):
        plan_from_dict(data, "plan")
    data = plan_data(
        task_file,
        search={"learning_rate": {"type": "float", "low": 1e-4, "high": 1e-2, "lg": True}},
    )
    with pytest.raises(PlanError, match=r"space\.learning_rate: unknown key 'lg'"):
        plan_from_dict(data, "plan")


def test_the_reference_plan_parses_and_dry_runs(tmp_path, capsys):
    """The bundled v2 plan: every family at 1e5 on every task (APG on the payload task
    only), 5 seeds, a search per family; ``--dry-run`` lists its runs and trains nothing."""
    plan = load_plan("reference")
    pairs = {(e.task_name, e.family) for e in plan.runs}
    tasks = {"inverted_l_payload", "inverted_l_impulse", "beam_impulse", "amb_unbalance"}
    fams = {"ppo_1e5", "ppo_linear", "recurrent_ppo_1e5", "sac", "td3"}
    assert pairs == {(t, f) for t in tasks for f in fams} | {("inverted_l_payload", "apg")}
    for e in plan.runs:
        assert e.budget == 100_000 and e.seeds == (1, 2, 3, 4, 5)
        assert plan.search_of(e) is not None and e.search_seed not in e.seeds
        assert not e.overrides  # the tasks declare the learner observation
    out = tmp_path / "out"
    code = cli_main(
        [
            "train",
            "--sweep",
            "reference",
            "--dry-run",
            "--output",
            str(out),
            "--only",
            "inverted_l_payload",
        ]
    )
    lines = capsys.readouterr().out.splitlines()
    assert code == 0 and not out.exists()
    finals = [ln for ln in lines if ln.strip().startswith("final s")]
    assert len(finals) == 6 * 5 and all(ln.endswith("to train (after the study)") for ln in finals)
    assert json.loads(lines[-1])["finals_to_run"] == 30


def test_cli_refuses_mixed_flags(capsys):
    assert cli_main(["train", "--sweep", "reference", "--algo", "ppo", "--dry-run"]) == 2
    assert "--algo: not with --sweep" in capsys.readouterr().err
    assert (
        cli_main(["train", "--algo", "ppo", "--task", "inverted_l_impulse", "--workers", "2"]) == 2
    )
    assert "--workers: only with --sweep PLAN" in capsys.readouterr().err
    assert cli_main(["train", "--sweep", "nope", "--dry-run"]) == 2
    assert "sweep plan 'nope' is not one of ['reference']" in capsys.readouterr().err
    assert cli_main(["train", "--sweep", "reference", "--dry-run", "--only", "sac3"]) == 2
    assert (
        "--only 'sac3' names no task, family or task/family of the plan (did you mean "
        "'sac'?)" in capsys.readouterr().err
    )
    assert (
        cli_main(
            [
                "train",
                "--sweep",
                "reference",
                "--backend",
                "serial",
                "--address",
                "auto",
                "--dry-run",
            ]
        )
        == 2
    )
    assert "--address: only with --backend ray" in capsys.readouterr().err


# --------------------------------------------------------------------------- runs
def _mtimes(root: Path) -> dict:
    return {str(p.relative_to(root)): p.stat().st_mtime_ns for p in root.rglob("agent.json")}


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance of 2 CPUs for this module's Ray tests (as
    :func:`vibrogym.tasks.sweep.run_sweep` starts it: one thread per library), or the one
    already running in this process; a sweep uses a running instance and leaves it running."""
    ray = pytest.importorskip("ray")
    pytest.importorskip("stable_baselines3")
    started = not ray.is_initialized()  # the bench runner's Ray test may have left one
    if started:
        ray.init(
            num_cpus=2,
            include_dashboard=False,
            log_to_driver=False,
            runtime_env={"env_vars": dict(sw.THREAD_ENV)},
        )
    yield ray
    if started:
        ray.shutdown()


def _progress(lines):
    return [
        ln
        for ln in lines
        if ln.startswith("tiny_impulse lin ")
        and re.search(r": validation [0-9.]+ \(step \d+ of \d+\), [0-9.]+ s", ln)
    ]


def test_ray_trains_two_runs_and_a_rerun_skips_them(task_file, tmp_path, local_ray):
    """Two tiny trainings as Ray tasks: two agent directories, ``runs.json`` and one line per
    run; a rerun finds both finished, trains nothing and does not start a backend."""
    plan = plan_from_dict(plan_data(task_file, seeds=(1, 2)), "tiny")
    lines: list[str] = []
    counts = sw.run_sweep(plan, backend="ray", output=tmp_path, echo=lines.append)
    assert counts == {"done": 2, "failed": 0, "skipped": 0}, lines
    for seed in (1, 2):
        d = tmp_path / "tiny_impulse" / f"lin.s{seed}"
        assert sw.finished(d)
        meta = json.loads((d / "agent.json").read_text())
        assert meta["seed"] == seed and meta["name"] == "lin"
        version = yaml.safe_load(Path(task_file).read_text())["version"]
        assert meta["evaluation"]["task"] == f"tiny_impulse-v{version}" and "sweep" not in meta
    rows = json.loads((tmp_path / sw.RUNS_FILE).read_text())
    assert sorted((r["kind"], r["seed"]) for r in rows) == [("final", 1), ("final", 2)]
    assert all(r["validation_score"] > 0 and r["steps"] == 128 for r in rows)
    assert len(_progress(lines)) == 2, lines
    before = _mtimes(tmp_path)
    again: list[str] = []
    counts = sw.run_sweep(plan, backend="ray", output=tmp_path, echo=again.append)
    assert counts == {"done": 0, "failed": 0, "skipped": 2} and again == []
    assert _mtimes(tmp_path) == before


def test_ray_runs_the_trials_of_a_study_then_the_finals(task_file, tmp_path, local_ray):
    """A study's 2 trials in flight at once on Ray (ask / tell from the driver), then the
    two final seeds with the best trial's values."""
    pytest.importorskip("optuna")
    data = plan_data(task_file, seeds=(1, 2), search=SPACE, trials=2)
    data["families"]["lin"]["search"]["parallel"] = 2
    plan = plan_from_dict(data, "tiny")
    lines: list[str] = []
    counts = sw.run_sweep(plan, backend="ray", output=tmp_path, echo=lines.append)
    assert counts == {"done": 4, "failed": 0, "skipped": 0}, lines
    rows = json.loads((tmp_path / sw.RUNS_FILE).read_text())
    assert sorted((r["kind"], r["trial"]) for r in rows) == [
        ("final", None),
        ("final", None),
        ("trial", 0),
        ("trial", 1),
    ]
    best = min((r for r in rows if r["kind"] == "trial"), key=lambda r: r["validation_score"])
    for seed in (1, 2):
        meta = json.loads((tmp_path / "tiny_impulse" / f"lin.s{seed}" / "agent.json").read_text())
        assert meta["sweep"]["best_trial"] == best["trial"]
        assert meta["sweep"]["params"] == best["params"]
    assert len(_progress(lines)) == 4, lines


def test_interrupted_final_run_is_retrained_from_scratch(task_file, tmp_path, monkeypatch):
    """A run directory without ``learning_curve.json`` (an interrupted run) is trained
    again; a finished one is not (serial backend, counted through ``train_run``)."""
    pytest.importorskip("stable_baselines3")
    plan = plan_from_dict(plan_data(task_file, seeds=(1, 2)), "tiny")
    calls = []
    real = sw.train_run
    monkeypatch.setattr(sw, "train_run", lambda spec: calls.append(spec.dest) or real(spec))
    assert sw.run_sweep(plan, backend="serial", output=tmp_path, echo=lambda _: None)["done"] == 2
    (tmp_path / "tiny_impulse" / "lin.s2" / "learning_curve.json").unlink()
    calls.clear()
    counts = sw.run_sweep(plan, backend="serial", output=tmp_path, echo=lambda _: None)
    assert counts == {"done": 1, "failed": 0, "skipped": 1}
    assert calls == ["tiny_impulse/lin.s2"] and sw.finished(tmp_path / "tiny_impulse" / "lin.s2")


@pytest.fixture
def no_test_split(monkeypatch):
    """Any read of a task's test split fails the test: ``Task.test`` and the validation
    module's split lookup raise."""
    from vibrogym.agents import validation
    from vibrogym.tasks.spec import Task

    def read(self):
        raise AssertionError("a sweep read the test split")

    def store(self, value):
        self.__dict__["test"] = value

    monkeypatch.setattr(Task, "test", property(read, store), raising=False)
    real = validation.split_runs

    def split_runs(task, split="validation"):
        if split != "validation":
            raise AssertionError("a sweep read the test split")
        return real(task, split)

    monkeypatch.setattr(validation, "split_runs", split_runs)


def test_optuna_study_resumes_without_repeating_trials(task_file, tmp_path, no_test_split):
    """Two trials, stored in SQLite, then the final run with the best values; the plan
    raised to three trials trains exactly one more (the first two are not repeated) and the
    final run, already finished, is kept. Nothing reads the test split."""
    optuna = pytest.importorskip("optuna")
    pytest.importorskip("stable_baselines3")
    plan = plan_from_dict(plan_data(task_file, seeds=(1,), search=SPACE, trials=2), "tiny")
    lines: list[str] = []
    counts = sw.run_sweep(plan, backend="serial", output=tmp_path, echo=lines.append)
    assert counts == {"done": 3, "failed": 0, "skipped": 0}, lines
    folder = tmp_path / "tiny_impulse" / "search" / "lin"
    storage = f"sqlite:///{folder / 'study.sqlite3'}"
    study = optuna.load_study(study_name="tiny_impulse/lin", storage=storage)
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert [t.number for t in complete] == [0, 1]
    for t in complete:  # the objective is the trial agent's validation score
        meta = json.loads((folder / f"trial-{t.number:04d}" / "agent.json").read_text())
        assert t.value == meta["selection"]["score"]
        assert meta["sweep"]["params"] == t.params and meta["num_timesteps"] == 128
    best = study.best_trial
    final = tmp_path / "tiny_impulse" / "lin.s1"
    meta = json.loads((final / "agent.json").read_text())
    assert meta["sweep"]["best_trial"] == best.number
    assert meta["sweep"]["params"] == best.params
    assert meta["sweep"]["best_validation_score"] == best.value
    config = yaml.safe_load((final / "config.yml").read_text())["vibrogym/InvertedL-v1"]
    assert config["learning_rate"] == f"lin_{best.params['learning_rate']:.6g}"
    assert config["n_epochs"] == best.params["n_epochs"]
    assert config["n_steps"] == 32 and config["n_timesteps"] == 128  # overrides and budget
    rows = json.loads((tmp_path / sw.RUNS_FILE).read_text())
    assert sorted((r["kind"], r["trial"]) for r in rows) == [
        ("final", None),
        ("trial", 0),
        ("trial", 1),
    ]
    assert any(
        ln.startswith("tiny_impulse lin trial 1: validation") and "(study 2/2, best" in ln
        for ln in lines
    )

    listed: list[str] = []  # the dry run reads the study and the finished run
    sw.run_sweep(plan, dry_run=True, output=tmp_path, echo=listed.append)
    assert f"study 2/2 trials finished, best {best.value:.4g} (trial {best.number})" in listed[1]
    assert listed[2].endswith("tiny_impulse/lin.s1: finished")

    before = _mtimes(tmp_path)
    more = plan_from_dict(plan_data(task_file, seeds=(1,), search=SPACE, trials=3), "tiny")
    counts = sw.run_sweep(more, backend="serial", output=tmp_path, echo=lines.append)
    assert counts == {"done": 1, "failed": 0, "skipped": 1}
    study = optuna.load_study(study_name="tiny_impulse/lin", storage=storage)
    assert [t.number for t in study.trials] == [0, 1, 2]
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)
    after = _mtimes(tmp_path)
    assert {k: after[k] for k in before} == before  # trials 0, 1 and the final untouched
    assert set(after) - set(before) == {"tiny_impulse/search/lin/trial-0002/agent.json"}
    # a changed declaration is refused rather than mixed into the study
    other = dict(SPACE, n_epochs={"type": "categorical", "choices": [1, 3]})
    changed = plan_from_dict(plan_data(task_file, seeds=(1,), search=other, trials=3), "tiny")
    with pytest.raises(PlanError, match="was created with another declaration \\(space differ"):
        sw.run_sweep(changed, backend="serial", output=tmp_path, echo=lines.append)


def test_a_trial_left_running_is_retrained_with_its_values(task_file, tmp_path):
    """A driver that died mid-trial leaves it RUNNING: the next driver fails it (not
    counted) and asks the same values again; the sampler is seeded by trial number."""
    pytest.importorskip("optuna")
    from vibrogym.tasks.sweep_search import SearchStudy

    plan = plan_from_dict(plan_data(task_file, seeds=(1,), search=SPACE, trials=2), "tiny")
    entry, search = plan.runs[0], plan.search_of(plan.runs[0])
    folder = tmp_path / "study"
    st = SearchStudy(entry, search, folder, sw.validation_score)
    number, params, block = st.ask()  # ... and the driver dies
    assert number == 0 and block["n_epochs"] == params["n_epochs"]
    again = SearchStudy(entry, search, folder, sw.validation_score)
    assert again.finished() == 0 and again.can_ask()
    number2, params2, _ = again.ask()
    assert number2 != number and params2 == params
    again.tell(number2, 0.5)
    assert again.finished() == 1 and again.best()["params"] == params
    # the same seed and history give the same next trial in another process's study
    twin = tmp_path / "twin"
    a = SearchStudy(entry, search, twin, sw.validation_score)
    n, p, _ = a.ask()
    a.tell(n, 0.5)
    assert p == params
