"""Analytic policy gradient (APG): controllers trained by back-propagation through the plant.

The torch backend of the envs is differentiable (``docs/backends.md``, "gradients"): the
reward of a step is a differentiable function of the action, the state and, through the
observation window, of every earlier action. :func:`train` uses that directly, with no
critic and no sampled actions: ``N`` copies of the task's torch vector env, every episode
of every copy drawn from the task's *training* distribution, run the deterministic policy;
after each window of ``horizon`` steps the loss

.. math::

    L = -\\frac{1}{N H} \\sum_{i=1}^{N} \\sum_{k=t}^{t+H-1} r_{i,k}

(the mean LQ cost per copy and step over the window) is back-propagated through the
window's steps (truncated back-propagation through time), the gradient's norm is clipped
to ``max_grad_norm`` and ``torch.optim.Adam`` takes one step; then the graph is cut
(the env state, the observation and the policy's own history are detached) and the episode
goes on. Windows never straddle an episode: every ``episode_steps`` all copies are reset
and draw new scenarios. The budget is counted in env steps of all copies together, as for
the SB3 trainers, rounded up to whole windows (1e5 on 16 copies x 64 steps: 100,352).

Policies (the ``policy`` of the config, ``--policy`` of ``vibrogym train``), both on the
env's history observation (its ``obs_window`` last measurements) and, with
``action_window = w > 0``, on the policy's own last ``w`` actions:

* ``linear`` (:class:`LinearPolicy`): a linear dynamic output-feedback law, an ARX filter
  ``a_k = sigma(sum_j B_j y_{k-j} + sum_i A_i a_{k-i})``, with ``sigma`` = ``tanh``
  (default) or a clip into [-1, 1] (``squash``);
* ``mlp`` (:class:`MlpPolicy`): a small network (``net_arch``, default two layers of 64,
  ``activation_fn`` default tanh) on the same inputs, then ``sigma``.

Neither has a bias, so the all-zero history (the structure at rest) gives exactly the zero
action; the last layer starts at zero, so training starts from the open loop.

Selection: before training and every ``eval_freq`` env steps, the policy plays the task's
*validation* split (each validation scenario with each validation seed, on the numpy env,
as the benchmark runner plays the test split) and is scored with the task's primary score
(``cost_ratio``: LQ cost over the open loop's on the same scenario and seed); the
checkpoint with the lowest *mean* over the runs is saved, the earliest among equal scores:
the protocol's rule, shared with the SB3 agents (:mod:`vibrogym.agents.validation`, the
mean so that a checkpoint diverging on a few runs is never picked). The test split is
never played. Every validation is stored in ``logs/evaluations.json`` (the learning
curve), every update's loss in ``logs/training.json``.

The saved agent is an ordinary agent directory in the safe format
(:mod:`vibrogym.agents.saved_agent`: ``agent.json`` with ``algo: apg``, the policy's class
and constructor arguments as JSON, ``policy.safetensors``), scored by ``vibrogym evaluate
--controller DIR`` and ``vibrogym bench --agent DIR`` like any other agent.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from vibrogym.agents.hyperparams import AgentConfig, LinearSchedule, SQUASHES, activation_class
from vibrogym.errors import ParameterError

__all__ = [
    "ApgModel",
    "ApgResult",
    "LinearPolicy",
    "MlpPolicy",
    "POLICY_ALIASES",
    "check_budget",
    "make_policy",
    "train",
    "validation_metrics",
]

#: Defaults of the hyper-parameters a config may leave out.
DEFAULTS = {"learning_rate": 3e-3, "horizon": 64, "max_grad_norm": 1.0}


class _HistoryPolicy(nn.Module):
    """Shared part of the APG policies: inputs, output map, recurrent state, SB3-style API.

    The state carried between steps is the policy's last ``action_window`` actions,
    oldest first, ``(n, action_window * m)``. :meth:`forward` is differentiable;
    :meth:`predict` is the inference call of :class:`~vibrogym.agents.saved_agent.AgentController`
    (numpy in and out, SB3's signature).
    """

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
        action_window: int = 0,
        squash: str = "tanh",
    ):
        super().__init__()
        if squash not in SQUASHES:
            raise ParameterError(f"squash = {squash!r} is not one of {list(SQUASHES)}")
        if not isinstance(action_window, int) or not 0 <= action_window <= 64:
            raise ParameterError(f"action_window = {action_window!r} is not an integer in [0, 64]")
        self.observation_space, self.action_space = observation_space, action_space
        self.action_window, self.squash = action_window, squash
        self.action_dim = int(np.prod(action_space.shape))
        self.input_dim = int(np.prod(observation_space.shape)) + action_window * self.action_dim

    @property
    def is_recurrent(self) -> bool:
        """Whether actions depend on earlier calls (past actions fed back)."""
        return self.action_window > 0

    def initial_state(self, n: int) -> torch.Tensor:
        """The history of ``n`` copies at an episode start: no earlier action (zeros)."""
        return torch.zeros(n, self.action_window * self.action_dim)

    def _pre(self, z: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError  # each policy's map of the inputs

    def forward(self, obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(actions (n, m) in [-1, 1], next state)`` from observations ``(n, obs_dim)``."""
        z = torch.cat([obs.reshape(len(obs), -1).float(), state], dim=1)
        pre = self._pre(z)
        action = torch.tanh(pre) if self.squash == "tanh" else pre.clamp(-1.0, 1.0)
        if self.action_window:
            state = torch.cat([state[:, self.action_dim :], action], dim=1)
        return action, state

    def _get_constructor_parameters(self) -> dict[str, Any]:
        """Constructor arguments (what :func:`vibrogym.agents.safe_policy.policy_spec` stores)."""
        return {
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "action_window": self.action_window,
            "squash": self.squash,
        }

    def set_training_mode(self, mode: bool) -> None:
        self.train(mode)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """``(actions, state)`` for a batch of observations (numpy, float32 actions).

        ``state`` None or ``episode_start`` true for a copy starts that copy's history afresh.
        ``deterministic`` is accepted for SB3's signature; the policy is deterministic.
        """
        obs = torch.as_tensor(np.asarray(observation, dtype=np.float32))
        n = len(obs)
        h = self.initial_state(n) if state is None else torch.as_tensor(state)
        if state is not None and episode_start is not None:
            h = torch.where(torch.as_tensor(np.asarray(episode_start, bool))[:, None], 0.0, h)
        with torch.no_grad():
            action, h = self(obs, h)
        return action.numpy(), (h.numpy() if self.is_recurrent else None)


class LinearPolicy(_HistoryPolicy):
    """Linear dynamic output feedback (ARX) on the history, then ``squash`` (module docstring).

    Parameters
    ----------
    observation_space, action_space : the env's (single) spaces.
    action_window : past actions fed back (0: a finite-impulse-response law on the
        observation window only).
    squash : ``"tanh"`` or ``"clip"``: the map into the action range [-1, 1].
    """

    def __init__(
        self, observation_space, action_space, action_window: int = 0, squash: str = "tanh"
    ):
        super().__init__(observation_space, action_space, action_window, squash)
        self.gain = nn.Linear(self.input_dim, self.action_dim, bias=False)
        nn.init.zeros_(self.gain.weight)

    def _pre(self, z):
        return self.gain(z)


class MlpPolicy(_HistoryPolicy):
    """A bias-free MLP on the history, then ``squash`` (module docstring).

    Parameters
    ----------
    net_arch : hidden layer widths (default ``[64, 64]``).
    activation_fn : a ``torch.nn`` activation class (default ``nn.Tanh``; by name in a
        config, one of :data:`~vibrogym.agents.hyperparams.ACTIVATIONS`).
    others : as :class:`LinearPolicy`.
    """

    def __init__(
        self,
        observation_space,
        action_space,
        action_window: int = 0,
        squash: str = "tanh",
        net_arch=(64, 64),
        activation_fn=nn.Tanh,
    ):
        super().__init__(observation_space, action_space, action_window, squash)
        self.net_arch, self.activation_fn = [int(w) for w in net_arch], activation_fn
        widths = [self.input_dim, *self.net_arch]
        layers: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:]):
            layers += [nn.Linear(a, b, bias=False), activation_fn()]
        out = nn.Linear(widths[-1], self.action_dim, bias=False)
        nn.init.zeros_(out.weight)
        self.net = nn.Sequential(*layers, out)

    def _pre(self, z):
        return self.net(z)

    def _get_constructor_parameters(self):
        return {
            **super()._get_constructor_parameters(),
            "net_arch": self.net_arch,
            "activation_fn": self.activation_fn,
        }


#: ``policy`` names of an APG config -> classes (what the safe loader rebuilds).
POLICY_ALIASES = {"linear": LinearPolicy, "mlp": MlpPolicy}


def make_policy(config: AgentConfig, observation_space, action_space) -> _HistoryPolicy:
    """The config's policy (``policy_kwargs`` checked against what that policy takes)."""
    kw = dict(config.policy_kwargs)
    if config.policy == "linear":
        extra = sorted(set(kw) & {"net_arch", "activation_fn"})
        if extra:
            raise ParameterError(
                f"policy_kwargs {extra} apply to policy 'mlp' only, not to 'linear'"
            )
    if "activation_fn" in kw:
        kw["activation_fn"] = activation_class(kw["activation_fn"])
    return POLICY_ALIASES[config.policy](observation_space, action_space, **kw)


@dataclasses.dataclass
class ApgModel:
    """A trained policy and its step count: what :func:`~vibrogym.agents.saved_agent.save_agent`
    saves (it reads ``policy``, ``num_timesteps`` and the spaces, as of an SB3 model)."""

    policy: _HistoryPolicy
    num_timesteps: int

    @property
    def observation_space(self):
        return self.policy.observation_space

    @property
    def action_space(self):
        return self.policy.action_space


# ------------------------------------------------------------------------- validation
def validation_metrics(validation, policy: _HistoryPolicy) -> dict[str, float]:
    """The validation of ``policy`` on a :class:`~vibrogym.agents.validation.ValidationSet`
    (the protocol's selection rule, shared with the SB3 agents): ``score`` (the mean of the
    task's primary score over the validation runs; lower is better), ``cost_ratio`` and
    ``lq_cost`` (means), ``runs``, ``terminated`` (runs ended by a failure) and ``per_run``
    (the primary score of each run, an array)."""
    from vibrogym.agents.saved_agent import AgentController

    failed = np.zeros(len(validation.runs), dtype=bool)
    costs = validation.costs(AgentController(policy), failed)
    score, per_run = validation.score_costs(costs)
    return {
        "score": score,
        "cost_ratio": float(np.mean(costs / validation.open_loop)),
        "lq_cost": float(np.mean(costs)),
        "runs": len(costs),
        "terminated": int(failed.sum()),
        "per_run": per_run,
    }


# --------------------------------------------------------------------------- training
def _settings(config: AgentConfig) -> dict[str, Any]:
    return {**DEFAULTS, **config.algo_kwargs}


def check_budget(config: AgentConfig, episode_steps: int) -> int:
    """The env steps one update takes (``n_envs x horizon``, the horizon capped at the
    episode); :class:`~vibrogym.errors.ParameterError` if ``n_timesteps`` is below one."""
    horizon = min(int(_settings(config)["horizon"]), int(episode_steps))
    unit = config.n_envs * horizon
    if config.n_timesteps < unit:
        raise ParameterError(
            f"total_steps = {config.n_timesteps} is less than one apg update "
            f"(n_envs {config.n_envs} x horizon {horizon} = {unit} env steps); "
            f"give at least {unit}, or lower n_envs / horizon"
        )
    return unit


def _cut_graph(env, *tensors):
    """Detach the env's state (:meth:`detach` of the torch backend) and ``tensors``."""
    env.unwrapped.detach()
    return tuple(t.detach() for t in tensors)


@dataclasses.dataclass
class ApgResult:
    """What :func:`train` produced."""

    agent: Any  # the SavedAgent
    seed: int
    num_timesteps: int
    wall_time_s: float
    metrics: dict[str, float]
    evaluations: list[dict[str, Any]]
    policy: Any = dataclasses.field(default=None, repr=False)


def train(
    config: AgentConfig,
    output_dir: str | Path,
    *,
    task,
    seed: int | None = None,
    eval_freq: int | None = None,
    torch_threads: int | None = 1,
    name: str | None = None,
    verbose: bool = True,
    extra: dict | None = None,
) -> ApgResult:
    """Train an APG policy on ``task``'s training distribution and save the agent.

    Parameters
    ----------
    config : an ``apg`` config (:func:`~vibrogym.agents.hyperparams.load_config`):
        ``policy`` (``linear`` | ``mlp``), ``n_envs`` (copies), ``n_timesteps`` (budget in
        env steps), ``learning_rate`` (Adam; a number or ``lin_<x>``), ``horizon`` (steps
        per truncated back-propagation window), ``max_grad_norm``, ``policy_kwargs``,
        ``env_kwargs`` (e.g. ``obs_window``; the task's kwargs, declared observation and
        episode length override, and a key contradicting the declared observation is
        refused: :meth:`vibrogym.tasks.Task.learner_env_kwargs`).
    output_dir : the agent directory to write (logs in ``output_dir/logs``).
    task : the :class:`~vibrogym.tasks.Task` (training distribution, validation split).
    seed : seeds the policy's initialisation and copy ``i`` of the env with ``seed + i``
        (scenario draws and noise); None draws one; returned and saved.
    eval_freq : env steps between validations (default ``n_timesteps // 10``; 0: only
        before training and at the end).
    torch_threads : torch intra-op threads during training (restored after; None: leave).
    verbose : print a line per validation to stderr.
    extra : more fields for ``agent.json`` (e.g. a sweep's ``{"sweep": {...}}``).

    Returns
    -------
    ApgResult, with the saved agent (the checkpoint of the best validation score).
    """
    if config.algo != "apg":
        raise ParameterError(f"config.algo = {config.algo!r}: apg.train trains 'apg' configs")
    if task.env_id != config.env_id:
        raise ParameterError(
            f"task {task.name!r} runs {task.env_id!r}, not the config's env {config.env_id!r}"
        )
    config = config.replace(env_kwargs=task.learner_env_kwargs(dict(config.env_kwargs)))
    if seed is None:  # a fresh SeedSequence's entropy is an int drawn from the OS
        seed = cast(int, np.random.SeedSequence().entropy) % (2**31 - 1)
    seed = int(seed)
    previous = torch.get_num_threads()
    if torch_threads is not None:
        torch.set_num_threads(int(torch_threads))
    try:
        return _train(config, Path(output_dir), task, seed, eval_freq, name, verbose, extra)
    finally:
        torch.set_num_threads(previous)


def _train(config, out, task, seed, eval_freq, name, verbose, extra=None) -> ApgResult:
    from vibrogym.agents.saved_agent import save_agent

    t0 = time.perf_counter()
    hp = _settings(config)
    env = gym.make_vec(
        config.env_id,
        num_envs=config.n_envs,
        vectorization_mode="vector_entry_point",
        backend="torch",
        scenario_sampler=task.training,
        **config.env_kwargs,
    )
    from vibrogym.envs.adapters import CoreVectorEnv

    native = env.unwrapped
    if not isinstance(native, CoreVectorEnv):
        raise ParameterError(
            f"{config.env_id}: apg trains on a native vibrogym vector env, "
            f"not a {type(native).__name__}"
        )
    episode_steps = native.episode_steps
    check_budget(config, episode_steps)
    total = config.n_timesteps
    freq = total // 10 if eval_freq is None else int(eval_freq)
    torch.manual_seed(seed)
    policy = make_policy(config, env.single_observation_space, env.single_action_space)
    lr = hp["learning_rate"]
    optimizer = torch.optim.Adam(policy.parameters(), lr=lr(1.0) if callable(lr) else lr)
    from vibrogym.agents.validation import (
        SELECTION_RULE,
        ValidationSet,
        curve_point,
        write_learning_curve,
    )

    validation = ValidationSet(task, dict(config.env_kwargs))
    evaluations, losses, points = [], [], []
    best: dict[str, Any] = {"score": math.inf}  # the best validation: metrics, step, state

    def validate(step: int) -> None:
        policy.eval()
        metrics = validation_metrics(validation, policy)
        policy.train()
        points.append(
            curve_point(step, metrics["score"], metrics.pop("per_run"), time.perf_counter() - t0)
        )
        evaluations.append({"step": step, "metrics": metrics})
        if metrics["score"] < best["score"]:  # strict: the earliest of equal scores stays
            best.update(metrics, step=step, state=copy.deepcopy(policy.state_dict()))
        if verbose:
            failed = f", {metrics['terminated']} terminated" if metrics["terminated"] else ""
            print(
                f"apg: {step} env steps, validation {task.primary_score} mean "
                f"{metrics['score']:.4g}{failed} (best {best['score']:.4g} at "
                f"{best['step']})",
                file=sys.stderr,
                flush=True,
            )

    validate(0)
    obs, _ = env.reset(seed=seed)
    state = policy.initial_state(config.n_envs)
    steps, t_ep, skipped = 0, 0, 0
    next_eval = freq if freq > 0 else None
    while steps < total:
        h = min(int(hp["horizon"]), episode_steps - t_ep)
        cost = torch.zeros((), dtype=torch.float64)
        for _ in range(h):
            action, state = policy(obs, state)
            obs, reward, terminated, truncated, _ = env.step(action)
            cost = cost - reward.sum()
            done = terminated | truncated
            if bool(done.any()):  # an ended copy restarts: its history too
                state = torch.where(done[:, None], 0.0, state)
        loss = cost / (h * config.n_envs)
        optimizer.zero_grad()
        loss.backward()
        norm = float(nn.utils.clip_grad_norm_(policy.parameters(), hp["max_grad_norm"]))
        if math.isfinite(norm):
            if isinstance(lr, LinearSchedule):
                for group in optimizer.param_groups:
                    group["lr"] = lr(1.0 - steps / total)
            optimizer.step()
        else:
            skipped += 1  # a diverged window: no step
        steps += h * config.n_envs
        t_ep += h
        losses.append({"step": steps, "loss": float(loss.detach()), "grad_norm": norm})
        obs, state = _cut_graph(env, obs, state)
        if t_ep == episode_steps:
            obs, _ = env.reset()
            state, t_ep = policy.initial_state(config.n_envs), 0
        if next_eval is not None and steps >= next_eval and steps < total:
            validate(steps)
            next_eval += freq
    validate(steps)
    env.close()
    policy.load_state_dict(best["state"])
    policy.eval()
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    write_learning_curve(out, validation, best["step"], points)
    validation.close()
    (logs / "evaluations.json").write_text(
        json.dumps(evaluations, indent=1) + "\n", encoding="utf-8"
    )
    (logs / "training.json").write_text(json.dumps(losses) + "\n", encoding="utf-8")
    wall = time.perf_counter() - t0
    metrics = {f"validation_{k}": v for k, v in best.items() if k not in ("state", "step")}
    metrics.update(selected_step=best["step"], wall_time_s=round(wall, 1), skipped_updates=skipped)
    evaluation = {
        "task": task.suite_name,
        "split": "validation",
        "selection": f"lowest mean {task.primary_score} over the validation split "
        f"(before training, {f'every {freq} env steps, ' if freq else ''}"
        f"and at the end; earliest on ties)",
        "env_kwargs": config.env_kwargs,
    }
    selection = {
        "rule": SELECTION_RULE,
        "step": best["step"],
        "score": best["score"],
        "total_steps": steps,
        "rest_bias_folded": None,
    }  # no bias: zero at rest
    agent = save_agent(
        out,
        ApgModel(policy, steps),
        config,
        seed=seed,
        metrics=metrics,
        evaluation=evaluation,
        name=name,
        extra={**(extra or {}), "selection": selection},
    )
    return ApgResult(agent, seed, steps, wall, metrics, evaluations, policy)
