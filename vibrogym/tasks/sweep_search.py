"""The hyper-parameter search of a sweep: one Optuna study per (task, family), on validation.

:class:`SearchStudy` wraps an ``optuna.Study`` kept in an SQLite file next to the agents
(``<output>/<task>/search/<family>/study.sqlite3``, an Optuna RDB storage: open it with
``optuna.load_study(study_name="<task>/<family>", storage="sqlite:///...")`` or
``optuna-dashboard``) and drives it through Optuna's *ask-and-tell* interface: the sweep's
driver asks for a trial, Ray (or the serial loop) trains it, the driver tells the result.
Only the driver process touches the storage. The sampler is Optuna's TPE (rl-baselines3-zoo's
choice: multivariate, ``startup_trials`` random trials first), re-created for every ask with
the seed ``SeedSequence([search.seed, trial number])``: the sampled values are a function of
the declared seed, the trial number and the finished trials, so an interrupted study
resumed by a new process samples what an uninterrupted one would have. With ``parallel > 1``
the constant-liar strategy keeps trials in flight apart.

The objective is the trial agent's **validation score** (``agent.json["selection"]["score"]``:
the mean primary score over the task's validation runs of the checkpoint that training
selected, lower is better; :mod:`vibrogym.agents.validation`). The test split is never
read.

**Resuming.** A study is created once with the plan's declaration (search space, search
budget, seed, base config) in its ``user_attrs``; reopening it with a different declaration
is refused (delete the study folder to start over). It is done when ``search.trials``
trials have finished (completed or failed: a failed trial is a result, not retried). A
trial left *running* by a driver that died is finished from its directory if its run had
landed there, else failed (marked ``interrupted``, not counted) and its parameters are
enqueued again: the next ask retrains them from scratch.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from vibrogym.schema import canonical_json
from vibrogym.tasks.sweep_plan import Entry, PlanError, Search, set_value

__all__ = ["STUDY_FILE", "SearchStudy", "declaration", "read_status"]

#: The study's SQLite file, in ``<output>/<task>/search/<family>/``.
STUDY_FILE = "study.sqlite3"
#: ``user_attrs`` key of the declaration a study was created with.
DECLARATION = "vibrogym_sweep"


def _optuna():
    try:
        import optuna
    except ModuleNotFoundError as exc:
        from vibrogym.errors import MissingDependencyError

        raise MissingDependencyError(
            "a sweep with a search needs optuna (pip install 'vibrogym[sweep]')", name=exc.name
        ) from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def declaration(entry: Entry, search: Search) -> dict:
    """What a study is bound to (compared when it is reopened): the task, family and
    algorithm, the base config block, the search budget, eval period, seed and space."""
    return {
        "task": entry.task_name,
        "family": entry.family,
        "algo": entry.algo,
        "block": entry.block,
        "budget": entry.search_budget,
        "eval_freq": entry.search_eval_freq,
        "seed": entry.search_seed,
        "startup_trials": search.startup_trials,
        "space": [p.as_dict() for p in search.space],
    }


def _storage(path: Path) -> str:
    return f"sqlite:///{path.resolve()}"


class SearchStudy:
    """The study of one plan entry (see the module docstring).

    Parameters
    ----------
    entry : the plan entry (task, family, base block, search settings).
    search : its family's :class:`~vibrogym.tasks.sweep_plan.Search`.
    folder : ``<output>/<task>/search/<family>`` (the study file and the trial directories).
    finished_score : ``f(trial_dir) -> float | None``: the validation score of a trial
        directory whose run landed, else None (used to recover interrupted trials).
    """

    def __init__(self, entry: Entry, search: Search, folder: Path, finished_score):
        optuna = self._optuna = _optuna()
        self.entry, self.search, self.folder = entry, search, Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / STUDY_FILE
        self.name = entry.key
        self.study = optuna.create_study(
            study_name=self.name,
            storage=_storage(self.path),
            direction="minimize",
            load_if_exists=True,
        )
        mine = declaration(entry, search)
        stored = self.study.user_attrs.get(DECLARATION)
        if stored is None:
            self.study.set_user_attr(DECLARATION, mine)
        elif canonical_json(stored) != canonical_json(mine):
            diff = sorted(
                k for k in mine if canonical_json(mine[k]) != canonical_json(stored.get(k))
            )
            raise PlanError(
                f"study {self.name!r} in {str(self.path)!r} was created with "
                f"another declaration ({', '.join(diff)} differ); restore the "
                f"plan's values or delete {str(self.folder)!r} to start over"
            )
        self.distributions = {p.name: p.distribution() for p in search.space}
        self.in_flight: set[int] = set()
        self._recover(finished_score)

    # ------------------------------------------------------------------ bookkeeping
    def _trials(self, *states):
        return self.study.get_trials(deepcopy=False, states=states or None)

    def _recover(self, finished_score) -> None:
        """Finish or re-enqueue the trials a dead driver left running (this driver holds the
        output folder's lock, so no one else runs them)."""
        state = self._optuna.trial.TrialState
        for t in self._trials(state.RUNNING):
            score = finished_score(self.trial_dir(t.number))
            if score is not None and math.isfinite(score):
                self.study.tell(t.number, score)
                continue
            self.study.set_user_attr(f"interrupted_{t.number}", True)
            self.study.tell(t.number, state=state.FAIL)
            self.study.enqueue_trial(
                dict(t.params), user_attrs={"retry_of": t.number}, skip_if_exists=False
            )

    def finished(self) -> int:
        """Trials that count towards ``search.trials``: completed, or failed (not an
        interrupted one)."""
        state = self._optuna.trial.TrialState
        done = len(self._trials(state.COMPLETE))
        interrupted = {
            int(k.split("_")[1]) for k in self.study.user_attrs if k.startswith("interrupted_")
        }
        return done + sum(1 for t in self._trials(state.FAIL) if t.number not in interrupted)

    def done(self) -> bool:
        return not self.in_flight and self.finished() >= self.search.trials

    def can_ask(self) -> bool:
        return (
            len(self.in_flight) < self.search.parallel
            and self.finished() + len(self.in_flight) < self.search.trials
        )

    def trial_dir(self, number: int) -> Path:
        return self.folder / f"trial-{number:04d}"

    # ------------------------------------------------------------------ ask / tell
    def _sampler(self, number: int):
        seed = int(np.random.SeedSequence([self.entry.search_seed, number]).generate_state(1)[0])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", self._optuna.exceptions.ExperimentalWarning)
            return self._optuna.samplers.TPESampler(
                n_startup_trials=self.search.startup_trials,
                multivariate=True,
                constant_liar=self.search.parallel > 1,
                seed=seed,
            )

    def ask(self) -> tuple[int, dict, dict]:
        """``(trial number, sampled params, config block)`` of a new trial: the sampled
        values (labels for named choices) and the base block with their config values."""
        number = len(self.study.get_trials(deepcopy=False))
        self.study.sampler = self._sampler(number)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", self._optuna.exceptions.ExperimentalWarning)
            trial = self.study.ask(self.distributions)
        self.in_flight.add(trial.number)
        return trial.number, dict(trial.params), self.block(trial.params)

    def tell(self, number: int, score: float | None) -> None:
        """Record a trial's validation score; None or a non-finite score fails it."""
        self.in_flight.discard(number)
        state = self._optuna.trial.TrialState
        if score is None or not math.isfinite(score):
            self.study.tell(number, state=state.FAIL)
        else:
            self.study.tell(number, float(score))

    def block(self, params: dict) -> dict:
        """The base config block with the config values of sampled ``params``."""
        block = dict(self.entry.block)
        for p in self.search.space:
            block = set_value(block, p.name, p.value(params[p.name]))
        return block

    def best(self) -> dict | None:
        """``{"trial", "score", "params", "values"}`` of the best completed trial (None if
        none completed): sampled params and the config values they set."""
        if not self._trials(self._optuna.trial.TrialState.COMPLETE):
            return None
        t = self.study.best_trial
        values = {p.name: p.value(t.params[p.name]) for p in self.search.space}
        return {
            "trial": t.number,
            "score": float(t.value),
            "params": dict(t.params),
            "values": values,
        }


def read_status(entry: Entry, search: Search, folder: Path) -> dict:
    """A study's progress without changing it (``--dry-run``): ``{"trials": finished,
    "best": best score or None, "best_trial": number or None}``; zeros when the study file
    does not exist yet, ``{"unknown": reason}`` without optuna."""
    path = Path(folder) / STUDY_FILE
    if not path.is_file():
        return {"trials": 0, "best": None, "best_trial": None}
    try:
        optuna = _optuna()
    except ModuleNotFoundError:
        return {"unknown": "optuna is not installed"}
    study = optuna.load_study(study_name=entry.key, storage=_storage(path))
    state = optuna.trial.TrialState
    interrupted = {int(k.split("_")[1]) for k in study.user_attrs if k.startswith("interrupted_")}
    trials = study.get_trials(deepcopy=False)
    n = sum(
        1
        for t in trials
        if t.state == state.COMPLETE or (t.state == state.FAIL and t.number not in interrupted)
    )
    complete = [t for t in trials if t.state == state.COMPLETE]
    best = min(complete, key=lambda t: t.value) if complete else None
    return {
        "trials": n,
        "best": None if best is None else float(best.value),
        "best_trial": None if best is None else best.number,
    }
