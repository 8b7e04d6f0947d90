"""Training of SB3 / sb3-contrib agents on vibrogym envs: :func:`train`.

One run writes, under ``output_dir``:

* the saved agent in the safe format (``agent.json``, ``policy.safetensors``,
  ``vecnormalize.npz``, ``config.yml``; see :mod:`vibrogym.agents.saved_agent`), with the
  metrics of the final evaluation;
* ``logs/tb/``: TensorBoard event files (SB3's ``rollout/``, ``train/`` scalars and this
  module's ``eval/`` scalars);
* ``logs/checkpoints/``: periodic checkpoints ``model_<steps>_steps.zip`` with
  ``model_vecnormalize_<steps>_steps.pkl`` (and the replay buffer for SAC/TD3), written by
  SB3's ``CheckpointCallback``; pass one to ``resume`` to continue: training goes on from
  its step count up to ``total_steps``;
* ``logs/evaluations.json``: every periodic evaluation (step, metrics);
* with a task: ``learning_curve.json`` (small, shipped with the agent): the validation score
  of every periodic evaluation against env steps, and which one was selected. The saved
  weights are those of the *best* validation score, not the last
  (:mod:`vibrogym.agents.validation`); ``agent.json["selection"]`` says which step.

The periodic evaluation plays the current policy deterministically (observation
normalisation applied, statistics frozen) through one episode of a fixed seeded scenario
with :func:`vibrogym.rollout.rollout` and computes the benchmark metrics
(:func:`default_metrics`, or a ``metrics_fn(episode, env) -> dict`` of your own).
"""

from __future__ import annotations

import dataclasses
import json
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
from stable_baselines3.common import callbacks as sb3_callbacks
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, CallbackList
from stable_baselines3.common.vec_env import VecNormalize

from vibrogym.agents.hyperparams import AgentConfig, activation_class, check_algo
from vibrogym.agents.saved_agent import (
    AgentController,
    AgentFormatError,
    ObsNormalization,
    SavedAgent,
    UntrustedAgentError,
    is_agent_dir,
    save_agent,
)
from vibrogym.agents.sb3_vec_env import make_sb3_vec_env
from vibrogym.agents.validation import SELECTION_RULE, curve_point, write_learning_curve
from vibrogym.errors import InputFileError, ParameterError
from vibrogym.rollout import Episode, rollout
from vibrogym.scoring.episode import score_episode


def algo_class(algo: str):
    """The SB3 / sb3-contrib class of ``algo`` (one of :data:`~vibrogym.agents.hyperparams.ALGOS`)."""
    check_algo(algo)
    if algo == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]


def model_kwargs(config: AgentConfig, action_dim: int) -> dict[str, Any]:
    """Constructor keyword arguments of the algorithm (schedules and noise resolved)."""
    kw = dict(config.algo_kwargs)
    noise_type, noise_std = kw.pop("noise_type", None), kw.pop("noise_std", None)
    if noise_type is not None:
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        cls = NormalActionNoise if noise_type == "normal" else OrnsteinUhlenbeckActionNoise
        sigma = (0.1 if noise_std is None else noise_std) * np.ones(action_dim)
        kw["action_noise"] = cls(mean=np.zeros(action_dim), sigma=sigma)
    pk = dict(config.policy_kwargs)
    if "activation_fn" in pk:
        pk["activation_fn"] = activation_class(pk["activation_fn"])
    if pk:
        kw["policy_kwargs"] = pk
    return kw


def default_metrics(episode: Episode, env) -> dict[str, float]:
    """Benchmark metrics of one evaluation episode: the runner's own scoring
    (:func:`vibrogym.scoring.episode.score_episode`: the env's noise-free outputs and
    physical commands, excitation end and modes from its ``evaluation_hints``), without the
    open-loop reference, so no modal attenuations."""
    return score_episode(episode, env)


@dataclasses.dataclass
class EvalSettings:
    """The fixed evaluation scenario: ``reset(seed=seed, options=scenario)`` of a single env
    made with ``env_kwargs``; every ``freq`` env steps (0: only at the end)."""

    scenario: dict | None = None
    seed: int = 0
    freq: int = 0
    env_kwargs: dict | None = None


def evaluate_model(
    model,
    normalization: ObsNormalization | None,
    env,
    settings: EvalSettings,
    metrics_fn: Callable | None = None,
) -> dict[str, float]:
    """Play ``model`` once through the fixed scenario of ``settings`` on ``env``; metrics."""
    controller = AgentController(model, normalization)
    ep = rollout(env, controller, seed=settings.seed, options=settings.scenario)
    return (metrics_fn or default_metrics)(ep, env)


@dataclasses.dataclass
class Candidate:
    """A policy as it would be shipped at one evaluation (a copy; its rest bias folded when
    the run folds it) with its normalisation and validation score."""

    step: int
    score: float
    policy: Any
    normalization: ObsNormalization | None
    rest_bias: list | None


def _without_last_distribution(policy) -> dict:
    """A ``deepcopy`` memo that copies the tensors and torch distributions that SB3 leaves on
    the policy's action-distribution objects (``action_dist.distribution``, SAC's
    ``gaussian_actions``: the last training batch's, part of its autograd graph, which
    ``deepcopy`` refuses) as None: they are scratch values of the last call, not part of
    the policy."""
    import torch

    memo: dict = {}
    for module in policy.modules():
        dist = getattr(module, "action_dist", None)
        for value in vars(dist).values() if dist is not None else ():
            if isinstance(value, (torch.Tensor, torch.distributions.Distribution)):
                memo[id(value)] = None
    return memo


class EvalCallback(BaseCallback):
    """Every ``settings.freq`` env steps: evaluate, log ``eval/<metric>``, keep the history.

    With ``validation`` (a :class:`~vibrogym.agents.validation.ValidationSet`) each
    evaluation also scores the policy as it would be shipped on the task's validation runs
    (``eval/validation_score``) and keeps the best :class:`Candidate` (lowest score, the
    earlier on ties) in :attr:`best`; ``fold_rest`` folds each candidate's at-rest output
    into its last layer first (:func:`vibrogym.agents.checks.fold_rest_bias`).
    """

    def __init__(
        self,
        env_id: str,
        settings: EvalSettings,
        metrics_fn=None,
        verbose: int = 0,
        validation=None,
        fold_rest: bool = False,
    ):
        super().__init__(verbose)
        self.env = gym.make(env_id, **(settings.env_kwargs or {}))
        self.settings, self.metrics_fn = settings, metrics_fn
        self.validation, self.fold_rest = validation, fold_rest
        self.history: list[dict[str, Any]] = []
        self.curve: list[dict[str, Any]] = []
        self.best: Candidate | None = None
        self._next: int | None = None  # the step of the next evaluation (None: no more)
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        f = self.settings.freq
        self._next = (self.num_timesteps // f + 1) * f if f > 0 else None

    def _candidate(self, norm: ObsNormalization | None) -> Candidate:
        import copy

        from vibrogym.agents.checks import fold_rest_bias

        policy = copy.deepcopy(self.model.policy, _without_last_distribution(self.model.policy))
        policy.set_training_mode(False)
        bias = fold_rest_bias(policy, norm).tolist() if self.fold_rest else None
        score, per_run = self.validation.score(AgentController(policy, norm))
        step = int(self.model.num_timesteps)
        self.curve = [c for c in self.curve if c["step"] != step]
        self.curve.append(curve_point(step, score, per_run, time.perf_counter() - self._t0))
        return Candidate(step, score, policy, norm, bias)

    def evaluate(self, log: bool = True) -> dict[str, float]:
        vn = self.model.get_vec_normalize_env()
        norm = ObsNormalization.from_vec_normalize(vn) if vn is not None else None
        metrics = evaluate_model(self.model, norm, self.env, self.settings, self.metrics_fn)
        step = int(self.model.num_timesteps)
        if self.history and self.history[-1]["step"] == step:
            self.history.pop()  # the final evaluation repeats a periodic one at the same step
        self.history.append({"step": step, "metrics": metrics})
        if self.validation is not None:
            cand = self._candidate(norm)
            if self.best is None or cand.score < self.best.score or cand.step == self.best.step:
                self.best = cand
            metrics = {**metrics, "validation_score": cand.score}
        if log:
            for key in (
                "return",
                "lq_cost",
                "settling_time_s",
                "u_peak",
                "u_saturated_fraction",
                "validation_score",
            ):
                if key in metrics and np.isfinite(metrics[key]):
                    self.logger.record(f"eval/{key}", metrics[key])
        if self.verbose:
            print(f"eval at {step} steps: return {metrics.get('return'):.4g}")
        return metrics

    def _on_step(self) -> bool:
        if self._next is not None and self.num_timesteps >= self._next:
            self.evaluate()
            self.logger.dump(self.num_timesteps)
            self._next += self.settings.freq
        return True


@dataclasses.dataclass
class TrainResult:
    """What :func:`train` produced."""

    agent: SavedAgent
    seed: int
    num_timesteps: int
    wall_time_s: float
    metrics: dict[str, float]
    evaluations: list[dict[str, Any]]
    model: Any = dataclasses.field(default=None, repr=False)  # the trained SB3 model


def _checkpoint_sibling(checkpoint: Path, kind: str) -> Path | None:
    """``<prefix>_<kind>_<steps>_steps.pkl`` beside ``<prefix>_<steps>_steps.zip`` (SB3's
    ``CheckpointCallback`` names), if it exists."""
    m = re.fullmatch(r"(.*)_(\d+)_steps\.zip", checkpoint.name)
    if m is None:
        return None
    p = checkpoint.with_name(f"{m.group(1)}_{kind}_{m.group(2)}_steps.pkl")
    return p if p.is_file() else None


def _load_checkpoint(config: AgentConfig, resume: Path, venv, tb_dir, trust: bool = False):
    """Model (and the VecNormalize-wrapped env) from a checkpoint zip or an agent directory.

    A safe-format agent directory is resumed without unpickling: a new model of
    ``config`` gets the saved policy weights and step count (the optimizer state and a
    replay buffer start afresh).

    A checkpoint zip (or a legacy agent's ``model.zip``) and the ``*_vecnormalize_*.pkl``
    and ``*_replay_buffer_*.pkl`` files are *unpickled*, which can run arbitrary code: they
    load only with ``trust`` (``--trust-agent``), else :class:`UntrustedAgentError`.
    """
    cls = algo_class(config.algo)
    if resume.is_file() and is_agent_dir(resume.parent) and resume.name == "model.zip":
        resume = resume.parent  # an agent's model.zip: resume from the whole agent directory
    if resume.is_dir():
        saved = SavedAgent.load(resume)
        if saved.is_legacy and not trust:
            raise UntrustedAgentError(f"resume: {saved.legacy_message()}")
        if (saved.algo, saved.env_id) != (config.algo, config.env_id):
            raise ParameterError(
                f"resume: {str(resume)!r} is a {saved.algo} agent on {saved.env_id}, "
                f"not {config.algo} on {config.env_id}"
            )
        norm = saved.normalization()
        env = norm.to_vec_normalize(venv) if norm is not None else venv
        if not saved.is_legacy:
            model = cls(
                config.policy,
                env,
                device="cpu",
                tensorboard_log=str(tb_dir),
                **model_kwargs(config, int(np.prod(venv.action_space.shape))),
            )
            try:
                model.policy.load_state_dict(saved.load_policy().state_dict(), strict=True)
            except RuntimeError as exc:
                raise ParameterError(
                    f"resume: the weights of {str(resume)!r} do not fit the "
                    f"{config.algo} config: {str(exc).splitlines()[0]}"
                ) from None
            model.num_timesteps = saved.num_timesteps
            if isinstance(env, VecNormalize):
                env.training = True
            return model, env
        zip_path = resume / "model.zip"
    elif resume.is_file() and resume.suffix == ".zip":
        if not trust:
            raise UntrustedAgentError(
                f"resume: {str(resume)!r} is a pickled SB3 checkpoint (and its VecNormalize / "
                f"replay-buffer .pkl files beside it): unpickling runs any code its author put "
                f"in it. Resume from it only if you trust where it came from: --trust-agent "
                f"(trust_resume=True in the API); a safe-format agent directory resumes "
                f"without it"
            )
        norm_path = _checkpoint_sibling(resume, "vecnormalize")
        if config.normalize and norm_path is None:
            raise InputFileError(
                f"resume: no VecNormalize statistics beside {str(resume)!r} "
                "(expected <prefix>_vecnormalize_<steps>_steps.pkl)"
            )
        env = VecNormalize.load(str(norm_path), venv) if norm_path is not None else venv
        zip_path = resume
    else:
        raise InputFileError(
            f"resume: {str(resume)!r} is neither a checkpoint .zip nor an agent directory"
        )
    try:
        model = cls.load(zip_path, env=env, device="cpu", tensorboard_log=str(tb_dir))
    except (ValueError, KeyError, TypeError) as exc:
        raise ParameterError(
            f"resume: cannot load {str(zip_path)!r} as a {config.algo} model "
            f"for {config.env_id}: {exc}"
        ) from None
    buffer = _checkpoint_sibling(zip_path, "replay_buffer")
    if buffer is not None and buffer.is_file() and hasattr(model, "load_replay_buffer"):
        model.load_replay_buffer(buffer)
    if isinstance(env, VecNormalize):
        env.training = True
    return model, env


def train(
    config: AgentConfig,
    output_dir: str | Path,
    *,
    seed: int | None = None,
    total_steps: int | None = None,
    resume: str | Path | None = None,
    progress: bool = True,
    checkpoint_freq: int | None = None,
    eval_settings: EvalSettings | None = None,
    metrics_fn: Callable | None = None,
    verbose: int = 0,
    name: str | None = None,
    torch_threads: int | None = 1,
    task=None,
    fold_rest: bool | None = None,
    extra: dict | None = None,
    trust_resume: bool = False,
) -> TrainResult:
    """Train ``config.algo`` on ``config.env_id`` and save the agent in ``output_dir``.

    Parameters
    ----------
    config : the validated hyper-parameters (:func:`~vibrogym.agents.hyperparams.load_config`).
    output_dir : the agent directory to write (logs under ``output_dir/logs``).
    seed : seeds the algorithm (torch, action sampling) and the env copies (``seed + i``);
        None draws one from the OS; it is returned and saved with the agent.
    total_steps : the training budget in env steps (default ``config.n_timesteps``); when
        resuming, training continues from the checkpoint's step count up to this total.
    resume : a checkpoint ``.zip`` from ``logs/checkpoints`` or an agent directory.
    trust_resume : allow a pickled ``resume`` (a checkpoint zip, a legacy agent), whose
        loading runs its code; a safe-format agent directory needs no trust.
    progress : show SB3's progress bar (needs tqdm and rich).
    checkpoint_freq : env steps between checkpoints (default ``total_steps // 5``; 0: none).
    eval_settings : the fixed evaluation scenario and frequency (default: the env's default
        scenario, seed 0, ``total_steps // 5``). Both periods are floored at one update
        cycle (:func:`floor_frequency`).

    Raises
    ------
    ParameterError
        For a budget that trains nothing (:func:`check_budget`): below one PPO rollout, or
        not above SAC / TD3's ``learning_starts``. PPO budgets are rounded up to whole
        rollouts (SB3 collects nothing less).
    metrics_fn : ``f(episode, env) -> dict`` replacing :func:`default_metrics`.
    task : None (every episode runs the env's default scenario) or a
        :class:`~vibrogym.tasks.Task` on ``config.env_id``: the env gets the task's keyword
        arguments, its declared learner observation (``task.observation``, e.g.
        ``obs_actions``) and episode length over the config's ``env_kwargs``
        (:meth:`vibrogym.tasks.Task.learner_env_kwargs`: the config's own observation
        keys such as ``obs_window`` stay, one that contradicts the declared observation is
        refused with a :class:`~vibrogym.errors.ParameterError`), all saved in the agent's
        ``env_kwargs``; every copy draws
        each episode's scenario from the task's training distribution with its own generator
        (:func:`vibrogym.tasks.training.make_training_vec_env`'s hook); the task is saved in
        the agent's ``evaluation["task"]``. Every evaluation then also scores the policy on
        the task's validation runs and the best one is saved
        (:mod:`vibrogym.agents.validation`), with ``learning_curve.json``.
    fold_rest : fold each candidate's at-rest output into its last layer before it is
        scored and saved (:func:`vibrogym.agents.checks.fold_rest_bias`); default (None):
        with a task.
    torch_threads : torch intra-op threads during training (restored afterwards; None: leave
        torch's default). The default 1 is much faster for these small networks: with the
        cores shared, torch's spinning worker threads made an LSTM update 50x slower here.
    extra : more fields for ``agent.json`` (e.g. a sweep's ``{"sweep": {...}}``: the study
        and the hyper-parameters it chose; :mod:`vibrogym.tasks.sweep`).
    """
    import torch

    sampler = None
    if task is not None:
        if task.env_id != config.env_id:
            raise ParameterError(
                f"task {task.name!r} runs {task.env_id!r}, not the config's env {config.env_id!r}"
            )
        own = {k: v for k, v in config.env_kwargs.items() if k != "scenario"}  # the task's draws
        config = config.replace(env_kwargs=task.learner_env_kwargs(own))
        sampler = task.training
    previous_threads = torch.get_num_threads()
    if torch_threads is not None:
        torch.set_num_threads(int(torch_threads))
    try:
        return _train(
            config,
            output_dir,
            seed=seed,
            total_steps=total_steps,
            resume=resume,
            progress=progress,
            checkpoint_freq=checkpoint_freq,
            eval_settings=eval_settings,
            metrics_fn=metrics_fn,
            verbose=verbose,
            name=name,
            scenario_sampler=sampler,
            task=task,
            fold_rest=task is not None if fold_rest is None else bool(fold_rest),
            extra=extra,
            trust_resume=trust_resume,
        )
    finally:
        torch.set_num_threads(previous_threads)


ON_POLICY = ("ppo", "recurrent_ppo")
#: SB3's default ``n_steps`` of PPO (env steps per copy and rollout) when a config has none.
SB3_DEFAULT_N_STEPS = 2048


def rollout_steps(config: AgentConfig) -> int:
    """Env steps of one model update cycle: ``n_steps * n_envs`` for PPO / recurrent PPO
    (SB3 always collects whole rollouts), ``n_envs`` for SAC / TD3 (one vector step)."""
    if config.algo in ON_POLICY:
        return int(config.algo_kwargs.get("n_steps", SB3_DEFAULT_N_STEPS)) * config.n_envs
    return config.n_envs


class StepProgressBar(sb3_callbacks.ProgressBarCallback):
    """SB3's progress bar (tqdm with rich), sized to the env steps training really runs.

    SB3 sizes its bar by the requested budget but collects whole update cycles
    (:func:`rollout_steps`: a PPO rollout of ``n_steps x n_envs``), so a 20,000-step PPO
    run ended at "20,480/20,000"; this bar ends at the real count, 20,480/20,480.
    """

    def __init__(self, unit: int):
        super().__init__()
        self.unit = int(unit)

    def _on_training_start(self) -> None:
        # SB3 has added the checkpoint's steps to total_timesteps when resuming
        remaining = self.locals["total_timesteps"] - self.model.num_timesteps
        self.pbar = sb3_callbacks.tqdm(total=-(-remaining // self.unit) * self.unit)


def check_budget(config: AgentConfig, total: int) -> int:
    """The env steps SB3 will run for a budget of ``total`` (rounded up to whole rollouts),
    or a :class:`~vibrogym.errors.ParameterError` for a budget that cannot train anything:
    below one PPO rollout, or not above SAC / TD3's ``learning_starts``."""
    if total < 1:
        raise ParameterError(f"total_steps = {total} must be a positive number of env steps")
    unit = rollout_steps(config)
    if config.algo in ON_POLICY and total < unit:
        raise ParameterError(
            f"total_steps = {total} is less than one {config.algo} rollout (n_steps "
            f"{unit // config.n_envs} x n_envs {config.n_envs} = {unit} env steps); give at "
            f"least {unit}, or lower n_steps / n_envs in the config"
        )
    starts = int(config.algo_kwargs.get("learning_starts", 100))
    if config.algo not in ON_POLICY and total <= starts:
        raise ParameterError(
            f"total_steps = {total} does not exceed {config.algo}'s learning_starts = "
            f"{starts}: the policy would never be updated; give more steps or lower "
            f"learning_starts in the config"
        )
    return -(-total // unit) * unit


def floor_frequency(freq: int, config: AgentConfig) -> int:
    """A checkpoint / evaluation period (env steps) floored at one update cycle
    (:func:`rollout_steps`: more often would save or score the same weights); 0 stays 0."""
    return 0 if freq == 0 else max(int(freq), rollout_steps(config))


def _train(
    config,
    output_dir,
    *,
    seed,
    total_steps,
    resume,
    progress,
    checkpoint_freq,
    eval_settings,
    metrics_fn,
    verbose,
    name,
    scenario_sampler,
    task,
    fold_rest,
    extra=None,
    trust_resume=False,
) -> TrainResult:
    t0 = time.perf_counter()
    out = Path(output_dir)
    logs = out / "logs"
    total = int(config.n_timesteps if total_steps is None else total_steps)
    if resume is None:
        check_budget(config, total)
    if seed is None:
        # a fresh SeedSequence's entropy is an int drawn from the OS
        seed = int(cast(int, np.random.SeedSequence().entropy) % (2**31 - 1))
    seed = int(seed)
    if resume is not None and Path(resume).resolve() == out.resolve():
        raise ParameterError("resume from an agent directory needs a different --output directory")
    logs.mkdir(parents=True, exist_ok=True)
    venv = make_sb3_vec_env(
        config.env_id,
        config.n_envs,
        seed=seed,
        env_kwargs=config.env_kwargs,
        scenario_sampler=scenario_sampler,
    )
    cls = algo_class(config.algo)
    if resume is not None:
        model, env = _load_checkpoint(config, Path(resume), venv, logs / "tb", trust_resume)
        model.set_random_seed(seed)
    else:
        env = venv
        if config.normalize:
            nk = {"gamma": float(config.algo_kwargs.get("gamma", 0.99)), **config.normalize_kwargs}
            env = VecNormalize(venv, **nk)
        action_shape = venv.action_space.shape
        if action_shape is None:  # VibroVecEnv refuses such a space
            raise ParameterError(f"{config.env_id}: the action space has no shape")
        model = cls(
            config.policy,
            env,
            seed=seed,
            device="cpu",
            verbose=verbose,
            tensorboard_log=str(logs / "tb"),
            **model_kwargs(config, int(np.prod(action_shape))),
        )
    settings = eval_settings or EvalSettings()
    if settings.env_kwargs is None:
        settings = dataclasses.replace(settings, env_kwargs=dict(config.env_kwargs))
    if eval_settings is None:
        settings.freq = total // 5
    settings.freq = floor_frequency(settings.freq, config)
    ckpt = floor_frequency(total // 5 if checkpoint_freq is None else checkpoint_freq, config)
    validation = None
    if task is not None:
        from vibrogym.agents.validation import ValidationSet

        validation = ValidationSet(task, dict(config.env_kwargs))
    eval_cb = EvalCallback(config.env_id, settings, metrics_fn, verbose, validation, fold_rest)
    callbacks: list[BaseCallback] = [eval_cb]
    if ckpt > 0:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(ckpt // config.n_envs, 1),
                save_path=str(logs / "checkpoints"),
                name_prefix="model",
                save_vecnormalize=config.normalize,
                save_replay_buffer=hasattr(model, "replay_buffer"),
            )
        )
    if progress:
        callbacks.append(StepProgressBar(rollout_steps(config)))
    remaining = total - int(model.num_timesteps)
    if remaining > 0:
        model.learn(
            remaining,
            callback=CallbackList(callbacks),
            progress_bar=False,
            reset_num_timesteps=resume is None,
            tb_log_name=config.algo,
        )
    else:
        eval_cb.init_callback(model)
        print(
            f"resume: the checkpoint already has {model.num_timesteps} >= {total} steps; "
            "nothing to train",
            file=sys.stderr,
        )
    metrics = eval_cb.evaluate(log=remaining > 0)
    if remaining > 0:
        model.logger.dump(model.num_timesteps)
    (logs / "evaluations.json").write_text(
        json.dumps(eval_cb.history, indent=1) + "\n", encoding="utf-8"
    )
    vn = model.get_vec_normalize_env()
    norm = ObsNormalization.from_vec_normalize(vn) if vn is not None else None
    evaluation = {
        "scenario": settings.scenario,
        "seed": settings.seed,
        "env_kwargs": settings.env_kwargs,
    }
    extra = dict(extra or {})
    best = eval_cb.best
    if best is not None:
        if validation is None:  # a candidate is kept only when scored on a validation set
            raise RuntimeError("a selected checkpoint without a validation set")
        model.policy.load_state_dict(best.policy.state_dict())
        norm = best.normalization
        metrics = evaluate_model(model.policy, norm, eval_cb.env, settings, metrics_fn)
        evaluation["task"] = task.suite_name
        extra["selection"] = {
            "rule": SELECTION_RULE,
            "step": best.step,
            "score": best.score,
            "total_steps": int(model.num_timesteps),
            "rest_bias_folded": best.rest_bias,
        }
        write_learning_curve(out, validation, best.step, eval_cb.curve)
        validation.close()
    eval_cb.env.close()
    agent = save_agent(
        out,
        model,
        config,
        normalization=norm,
        seed=seed,
        metrics=metrics,
        evaluation=evaluation,
        name=name,
        extra=extra,
    )
    env.close()
    return TrainResult(
        agent,
        seed,
        int(model.num_timesteps),
        time.perf_counter() - t0,
        metrics,
        eval_cb.history,
        model,
    )


__all__ = [
    "EvalCallback",
    "EvalSettings",
    "TrainResult",
    "algo_class",
    "check_budget",
    "default_metrics",
    "evaluate_model",
    "floor_frequency",
    "is_agent_dir",
    "model_kwargs",
    "rollout_steps",
    "train",
    "AgentFormatError",
]
