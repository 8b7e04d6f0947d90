"""Run a sweep plan: Optuna searches on validation, then the final runs, on Ray.

``vibrogym train --sweep PLAN [--backend ray|serial] [--address ADDR] [--workers N]``
calls :func:`run_sweep`. For every entry (task, family) of the plan
(:mod:`vibrogym.tasks.sweep_plan`):

1. if its family declares a search, the trials of its Optuna study
   (:mod:`vibrogym.tasks.sweep_search`), each trained once at the search budget with the
   search seed and scored by its validation score, into
   ``<output>/<task>/search/<family>/trial-<n>/``;
2. then every seed at the full budget with the best trial's values, into
   ``<output>/<task>/<family>.s<seed>/`` (the layout ``benchmarks/ship_reference_agents.py``
   and ``score_reference_agents.py`` read). Each final agent's ``config.yml`` holds the
   chosen values and its ``agent.json["sweep"]`` the study, the best trial and its values.

Every run is one call of :func:`train_run` (:func:`vibrogym.agents.train.train` or
:func:`vibrogym.agents.apg.train` with the task, selecting on its validation split; one
torch thread), submitted as a **Ray task** (``ray.init(address=...)`` for a cluster, else
a local Ray instance with ``num_cpus = workers``: Ray schedules them, one CPU each) or, with
``backend="serial"``, called in this process one after another. A run trains in a
temporary directory on its worker and returns its files; the driver writes them into the
output folder (so a cluster needs no shared file system, and a run that did not finish
leaves nothing behind). The Optuna storage is written by the driver only.

**Resumable.** A run is finished when its directory holds ``agent.json`` and
``learning_curve.json``; finished runs are skipped, anything else is trained from scratch.
Studies continue to their declared number of trials. One driver per output folder at a
time (an OS lock on ``<output>/sweep.lock``, released however the driver ends). Each
finished run prints one line (task, family, seed or trial, validation score, wall time)
and updates ``<output>/runs.json`` (every run's ``run.json``).

Nothing here reads a task's test split: the workers train on a copy of the task whose test
split is withheld (:func:`withhold_test`).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import os
import shutil
import tempfile
import time
import traceback
from collections.abc import Callable
from pathlib import Path

from vibrogym.errors import InputFileError, ParameterError
from vibrogym.evaluation.store import exclusive_lock
from vibrogym.tasks.spec import TaskError
from vibrogym.tasks.sweep_backends import THREAD_ENV, LazyBackend, RayBackend, SerialBackend
from vibrogym.tasks.sweep_plan import Entry, SweepPlan

__all__ = [
    "BACKENDS",
    "RUNS_FILE",
    "THREAD_ENV",
    "RunSpec",
    "finished",
    "plan_runs",
    "run_sweep",
    "train_run",
    "withhold_test",
]

#: ``backend`` of :func:`run_sweep` (:mod:`vibrogym.tasks.sweep_backends`).
BACKENDS = ("ray", "serial")
#: The sweep's summary (every run's ``run.json``), in the output folder.
RUNS_FILE = "runs.json"
RUN_FILE = "run.json"
LOCK_FILE = "sweep.lock"
#: Prefix of the folders a run's files are written into before they are renamed into place.
LANDING = ".landing-"
#: Tracebacks of failed runs, in the output folder (``<task>__<family>.s<seed>.txt``).
ERRORS_DIR = "errors"


# --------------------------------------------------------------------------- one run
class _Withheld:
    """Stands for a task's test split during a sweep: any use raises."""

    def __init__(self, task_name: str):
        self._task = task_name

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        raise TaskError(
            f"task {self._task!r}: the test split is withheld during a sweep "
            f"(hyper-parameters and checkpoints are chosen on validation only)"
        )

    def __repr__(self):
        return f"<test split of {self._task!r} withheld>"


def withhold_test(task):
    """A copy of ``task`` whose ``test`` split raises :class:`TaskError` on any use."""
    out = copy.copy(task)
    object.__setattr__(out, "test", _Withheld(task.name))
    return out


def finished(d: Path) -> bool:
    """Whether the run directory ``d`` holds a finished run (``agent.json`` and
    ``learning_curve.json``, written last by training)."""
    from vibrogym.agents.validation import CURVE_FILE

    return (Path(d) / "agent.json").is_file() and (Path(d) / CURVE_FILE).is_file()


def validation_score(d: Path) -> float | None:
    """The validation score of a finished run directory (``agent.json["selection"]
    ["score"]``), else None."""
    if not finished(d):
        return None
    try:
        return float(json.loads((Path(d) / "agent.json").read_text())["selection"]["score"])
    except (ValueError, KeyError, TypeError):
        return None


def _sweep_record(d: Path) -> dict:
    """``agent.json["sweep"]`` of a run directory ({} when missing)."""
    try:
        return json.loads((Path(d) / "agent.json").read_text()).get("sweep") or {}
    except (OSError, ValueError, AttributeError):
        return {}


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One training run of a sweep, as sent to a worker (plain data: the task's parsed
    file, not a path, so a cluster's workers need no copy of it).

    ``kind`` is ``"trial"`` (``trial``: its number) or ``"final"``; ``dest`` the run
    directory relative to the output folder; ``block`` the full config block (budget
    included); ``sweep`` what ``agent.json["sweep"]`` records."""

    kind: str
    key: str
    task_name: str
    task_data: dict
    task_source: str
    family: str
    algo: str
    env_id: str
    config_source: str
    block: dict
    seed: int
    eval_freq: int | None
    dest: str
    trial: int | None = None
    params: dict | None = None
    sweep: dict | None = None

    def label(self) -> str:
        who = f"trial {self.trial}" if self.kind == "trial" else f"s{self.seed}"
        return f"{self.task_name} {self.family} {who}"


def _train_here(spec: RunSpec, out: Path) -> dict:
    """Train ``spec`` into ``out``; its ``run.json`` row."""
    from vibrogym.agents.hyperparams import from_dict
    from vibrogym.tasks.spec import task_from_dict

    task = withhold_test(task_from_dict(spec.task_data, spec.task_name, source=spec.task_source))
    config = from_dict(spec.algo, spec.env_id, spec.block, spec.config_source)
    extra = {"sweep": spec.sweep} if spec.sweep else None
    res: apg.ApgResult | TrainResult  # (both: .agent, .num_timesteps)
    if spec.algo == "apg":
        from vibrogym.agents import apg

        t0 = time.perf_counter()
        res = apg.train(
            config,
            out,
            task=task,
            seed=spec.seed,
            eval_freq=spec.eval_freq,
            name=spec.family,
            verbose=False,
            extra=extra,
        )
    else:
        from vibrogym.agents.train import EvalSettings, TrainResult, train

        t0 = time.perf_counter()
        freq = config.n_timesteps // 5 if spec.eval_freq is None else spec.eval_freq
        settings = EvalSettings(
            seed=0, freq=freq, scenario=dict(task.validation.scenarios[0].options)
        )
        res = train(
            config,
            out,
            seed=spec.seed,
            progress=False,
            checkpoint_freq=0,
            eval_settings=settings,
            name=spec.family,
            task=task,
            extra=extra,
        )
    sel = res.agent.metadata["selection"]
    return {
        "dir": spec.dest,
        "task": spec.task_name,
        "family": spec.family,
        "algo": spec.algo,
        "kind": spec.kind,
        "seed": spec.seed,
        "trial": spec.trial,
        "steps": int(res.num_timesteps),
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "selected_step": sel["step"],
        "validation_score": sel["score"],
        "params": spec.params,
    }


def train_run(spec: RunSpec) -> dict:
    """Train one run in a temporary directory and return ``{"row", "files"}`` (the run's
    ``run.json`` row and every file of its directory, path -> bytes) or ``{"row",
    "error"}`` (the traceback). What a Ray task (or the serial loop) calls."""
    with tempfile.TemporaryDirectory(prefix="vibrogym-sweep-") as tmp:
        out = Path(tmp) / "run"
        try:
            row = _train_here(spec, out)
        except Exception as exc:  # noqa: BLE001  (reported by the driver, the sweep goes on)
            return {
                "row": {"dir": spec.dest, "label": spec.label()},
                "error": f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=8)}",
            }
        (out / RUN_FILE).write_text(json.dumps(row, indent=1) + "\n", encoding="utf-8")
        files = {
            str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()
        }
    return {"row": row, "files": files}


def _land(root: Path, dest: str, files: dict) -> Path:
    """Write a run's files into ``root/dest`` (through a sibling temporary folder renamed
    into place; an unfinished directory there is replaced)."""
    target = root / dest
    target.parent.mkdir(parents=True, exist_ok=True)
    for rel in files:
        if Path(rel).is_absolute() or ".." in Path(rel).parts:
            raise ParameterError(f"run {dest}: file {rel!r} lies outside its directory")
    tmp = Path(tempfile.mkdtemp(prefix=LANDING, dir=target.parent))
    for rel, data in files.items():
        p = tmp / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    if target.exists():
        shutil.rmtree(target)
    os.replace(tmp, target)
    return target


# --------------------------------------------------------------------------- the plan's runs
def _task_data(entry: Entry) -> tuple[dict, str]:
    from vibrogym.safe_yaml import load_yaml
    from vibrogym.tasks.spec import TASKS_DIR

    path = (
        Path(entry.task_ref)
        if entry.task_ref.endswith((".yaml", ".yml"))
        else TASKS_DIR / f"{entry.task_ref}.yaml"
    )
    return load_yaml(path), str(path)


def final_dir(entry: Entry, seed: int) -> str:
    return f"{entry.task_name}/{entry.family}.s{seed}"


def search_dir(entry: Entry) -> str:
    return f"{entry.task_name}/search/{entry.family}"


def _spec(entry: Entry, kind: str, block: dict, seed: int, dest: str, **kw) -> RunSpec:
    data, source = _task_data(entry)
    return RunSpec(
        kind=kind,
        key=entry.key,
        task_name=entry.task_name,
        task_data=data,
        task_source=source,
        family=entry.family,
        algo=entry.algo,
        env_id=entry.env_id,
        config_source=str(entry.config),
        block=block,
        seed=int(seed),
        dest=dest,
        **kw,
    )


def plan_runs(plan: SweepPlan, root: Path) -> list[dict]:
    """What :func:`run_sweep` would do, per entry: ``{"entry", "study": status or None,
    "finals": [(seed, dir, finished)]}`` (reads the studies, changes nothing)."""
    from vibrogym.tasks.sweep_search import read_status

    out = []
    for e in plan.runs:
        search = plan.search_of(e)
        status = None if search is None else read_status(e, search, root / search_dir(e))
        finals = [(s, final_dir(e, s), finished(root / final_dir(e, s))) for s in e.seeds]
        out.append({"entry": e, "search": search, "study": status, "finals": finals})
    return out


def _dry_run(plan: SweepPlan, root: Path, echo) -> dict:
    counts = {"trials_to_run": 0, "finals_to_run": 0, "finals_finished": 0, "env_steps": 0}
    echo(f"sweep plan {plan.name} ({plan.source}): {len(plan.runs)} entries, output {root}")
    for item in plan_runs(plan, root):
        e, search, st = item["entry"], item["search"], item["study"]
        head = f"{e.key} ({e.algo}, {Path(e.config).name}"
        head += f", overrides {e.overrides})" if e.overrides else ")"
        if search is None:
            echo(f"{head}: no search, the config as is")
        elif "unknown" in st:
            echo(f"{head}: study status unknown ({st['unknown']})")
        else:
            left = max(search.trials - st["trials"], 0)
            best = (
                "" if st["best"] is None else f", best {st['best']:.4g} (trial {st['best_trial']})"
            )
            echo(
                f"{head}: study {st['trials']}/{search.trials} trials finished{best}; "
                f"{left} to run at {e.search_budget:,} env steps, seed {e.search_seed}, "
                f"space {', '.join(p.name for p in search.space)} "
                f"[{root / search_dir(e) / 'study.sqlite3'}]"
            )
            counts["trials_to_run"] += left
            counts["env_steps"] += left * e.search_budget
        for seed, d, done in item["finals"]:
            state = (
                "finished"
                if done
                else "to train" + ("" if search is None else " (after the study)")
            )
            echo(f"  final s{seed}: {e.budget:,} env steps -> {d}: {state}")
            counts["finals_finished" if done else "finals_to_run"] += 1
            counts["env_steps"] += 0 if done else e.budget
    echo(
        f"to run: {counts['trials_to_run']} trials and {counts['finals_to_run']} final runs "
        f"({counts['env_steps']:,} env steps); {counts['finals_finished']} final runs "
        f"finished"
    )
    return counts


@contextlib.contextmanager
def _output_lock(root: Path):
    """Hold ``root/sweep.lock`` (``flock``; released by the OS however this process ends)."""
    root.mkdir(parents=True, exist_ok=True)

    def busy(held_by: str) -> InputFileError:
        return InputFileError(
            f"sweep output {str(root)!r} is used by another sweep "
            f"({held_by}); wait for it or give another --output"
        )

    with exclusive_lock(root / LOCK_FILE, f"pid {os.getpid()}\n", busy=busy):
        yield


def write_summary(root: Path) -> list[dict]:
    """Rebuild ``root/runs.json`` from every run's ``run.json`` (final runs, then trials)."""
    rows = [json.loads(p.read_text()) for p in sorted(root.glob(f"*/*.s*/{RUN_FILE}"))]
    rows += [json.loads(p.read_text()) for p in sorted(root.glob(f"*/search/*/trial-*/{RUN_FILE}"))]
    (root / RUNS_FILE).write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    return rows


def run_sweep(
    plan: SweepPlan,
    *,
    backend: str = "ray",
    workers: int | None = None,
    address: str | None = None,
    output: Path | str | None = None,
    dry_run: bool = False,
    echo: Callable[[str], None] = print,
) -> dict:
    """Run (or with ``dry_run`` list) the plan's searches and final runs; see the module
    docstring.

    Parameters
    ----------
    plan : a validated plan (:func:`vibrogym.tasks.sweep_plan.load_plan`; restrict it with
        :meth:`~vibrogym.tasks.sweep_plan.SweepPlan.select`).
    backend : ``"ray"`` (Ray tasks; local unless ``address``) or ``"serial"`` (this
        process, one run after another).
    workers : CPUs of the local Ray instance (default: the CPU count); ignored with
        ``address`` (the cluster's resources apply) and by ``serial``.
    address : a Ray cluster's address (``ray.init(address=...)``, e.g. ``"auto"`` or
        ``"ray://head:10001"``).
    output : the output folder (default: the plan's ``output``).
    echo : where progress lines go.

    Returns
    -------
    dict of counts: ``done``, ``failed``, ``skipped`` (finished before) and, for
    ``dry_run``, what is left to run.
    """
    if backend not in BACKENDS:
        raise ParameterError(f"backend = {backend!r} is not one of {list(BACKENDS)}")
    root = Path(output if output is not None else plan.output)
    if dry_run:
        return _dry_run(plan, root, echo)
    workers = int(os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise ParameterError(f"workers = {workers} must be >= 1")
    with _output_lock(root):
        return _drive(plan, root, backend, workers, address, echo)


def _drive(plan, root, backend, workers, address, echo) -> dict:
    from vibrogym.tasks.sweep_search import SearchStudy

    for left in [*root.glob(f"*/{LANDING}*"), *root.glob(f"*/search/*/{LANDING}*")]:
        shutil.rmtree(left, ignore_errors=True)  # files of a run a dead driver was writing

    studies = {}
    for e in plan.runs:
        search = plan.search_of(e)
        if search is not None:
            studies[e.key] = SearchStudy(e, search, root / search_dir(e), validation_score)
    counts = {"done": 0, "failed": 0, "skipped": 0}
    todo_finals = {}
    for e in plan.runs:
        todo_finals[e.key] = [s for s in e.seeds if not finished(root / final_dir(e, s))]
        counts["skipped"] += len(e.seeds) - len(todo_finals[e.key])
    submitted: set[str] = set()
    runner = LazyBackend(
        lambda: (
            SerialBackend(train_run)
            if backend == "serial"
            else RayBackend(train_run, workers, address)
        )
    )
    t_start = time.perf_counter()

    def fill() -> None:
        for e in plan.runs:
            st = studies.get(e.key)
            if st is not None and not st.done():
                while st.can_ask():
                    number, params, block = st.ask()
                    block = {**block, "n_timesteps": e.search_budget}
                    sweep: dict[str, object] | None = {
                        "study": st.name,
                        "storage": str(st.path),
                        "trial": number,
                        "params": params,
                    }
                    runner.submit(
                        _spec(
                            e,
                            "trial",
                            block,
                            e.search_seed,
                            f"{search_dir(e)}/trial-{number:04d}",
                            eval_freq=e.search_eval_freq,
                            trial=number,
                            params=params,
                            sweep=sweep,
                        )
                    )
                continue
            if e.key in submitted:
                continue
            submitted.add(e.key)
            block, sweep = dict(e.block), None
            if st is not None:
                best = st.best()
                if best is None:
                    echo(
                        f"{e.key}: the study has no completed trial; its final runs are not trained"
                    )
                    counts["failed"] += len(todo_finals[e.key])
                    continue
                block = st.block(best["params"])
                for seed in set(e.seeds) - set(todo_finals[e.key]):
                    old = _sweep_record(root / final_dir(e, seed)).get("best_trial")
                    if old is not None and old != best["trial"]:
                        echo(
                            f"{e.key} s{seed}: trained with trial {old}'s values, the "
                            f"study's best is now trial {best['trial']} (delete "
                            f"{root / final_dir(e, seed)} to retrain it)"
                        )
                sweep = {
                    "study": st.name,
                    "storage": str(st.path),
                    "best_trial": best["trial"],
                    "best_validation_score": best["score"],
                    "search_budget": e.search_budget,
                    "search_seed": e.search_seed,
                    "trials": st.search.trials,
                    "params": best["params"],
                    "values": best["values"],
                }
            block["n_timesteps"] = e.budget
            for seed in todo_finals[e.key]:
                runner.submit(
                    _spec(
                        e,
                        "final",
                        block,
                        seed,
                        final_dir(e, seed),
                        eval_freq=e.eval_freq,
                        params=None if sweep is None else sweep["params"],
                        sweep=sweep,
                    )
                )

    try:
        fill()
        while runner.pending():
            spec, result = runner.next()
            st = studies.get(spec.key) if spec.kind == "trial" else None
            if "error" in result:
                counts["failed"] += 1
                first = result["error"].splitlines()[0]
                echo(f"FAILED {spec.label()}: {first}")
                err = root / ERRORS_DIR / (spec.dest.replace("/", "__") + ".txt")
                err.parent.mkdir(parents=True, exist_ok=True)
                err.write_text(result["error"], encoding="utf-8")
                if st is not None:
                    st.tell(spec.trial, None)
            else:
                _land(root, spec.dest, result["files"])
                row = result["row"]
                counts["done"] += 1
                tail = ""
                if st is not None:
                    st.tell(spec.trial, row["validation_score"])
                    best = st.best()
                    tail = (
                        (
                            f" (study {st.finished()}/{st.search.trials}, best "
                            f"{best['score']:.4g} at trial {best['trial']})"
                        )
                        if best
                        else ""
                    )
                echo(
                    f"{spec.label()}: validation {row['validation_score']:.4g} (step "
                    f"{row['selected_step']} of {row['steps']}), {row['wall_time_s']:.1f} s"
                    f"{tail} [{runner.pending()} queued or running, "
                    f"{time.perf_counter() - t_start:.0f} s]"
                )
                write_summary(root)
            fill()
    finally:
        runner.close()
    write_summary(root)
    return counts
