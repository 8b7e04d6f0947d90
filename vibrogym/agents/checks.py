"""Checks a learned agent must pass before it is shipped: at-rest action and long horizon.

* **At-rest action** (:func:`rest_action`): the deterministic action on the all-zero
  observation (the equilibrium: no deflection, no excitation, nothing measured), in units
  of the action limit (actions are in [-1, 1]); for a recurrent policy after
  :data:`REST_STEPS` such steps from a fresh state, so its LSTM has settled. A linear
  controller outputs exactly zero there; a learned one that commands a constant force at
  rest wastes actuator range and, on the AMB, pushes the rotor off centre. Agents with
  ``max |a_rest|`` above :data:`REST_TOLERANCE` (2 % of the range) are refused.
  :func:`fold_rest_bias` removes a policy's rest output by shifting the bias of its last
  layer (before the squashing ``tanh`` of SAC / TD3), so the rest output becomes zero
  exactly; the folded policy is then the deployed one, and it is the one that is scored.
* **Long horizon** (:func:`long_horizon`): one episode :data:`HORIZON_FACTOR` times the
  agent's training episode length (the env's other settings unchanged, sensor noise
  included), scored by the RMS of the noise-free scored outputs over the last tenth of the
  episode divided by that over the first tenth (the worst output). An agent whose ratio
  exceeds :data:`GROWTH_LIMIT`, or whose episode terminates (AMB touchdown), destabilises.
  For an agent trained on a task, the task's nominal design (``reference``, e.g. the LQG)
  plays the same episode: a loop whose last tenth stays above :data:`SUSTAIN_FACTOR` x the
  reference's (its noise floor under the same sensor noise) does not come to rest (a
  self-sustained oscillation): flagged, not refused. A loop whose ratio exceeds the limit
  but whose last tenth ends within :data:`GROWTH_LIMIT` x the reference's is stable: its
  growth is the episode's own forcing, which the known-stable reference shows as well (on
  the AMB a validation draw's force steps late in the first tenth and the persistent
  unbalance make the first tenth the quietest: the LQG and the PD alone grow 2.0x there).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from vibrogym.errors import ParameterError
from vibrogym.rollout import rollout
from vibrogym.schema import canonical_json
from vibrogym.scoring.episode import scored_signals

__all__ = [
    "CHECKS_FILE",
    "GROWTH_LIMIT",
    "HORIZON_FACTOR",
    "REST_STEPS",
    "REST_TOLERANCE",
    "SUSTAIN_FACTOR",
    "reference_outputs",
    "LongHorizon",
    "check_agent",
    "fold_rest_bias",
    "long_horizon",
    "rest_action",
]

#: Largest at-rest action allowed, as a fraction of the action range half-width (actions
#: in [-1, 1]): 2 % (issue 18's acceptance).
REST_TOLERANCE = 0.02
#: Steps of zero observation before a recurrent policy's at-rest action is read.
REST_STEPS = 200
#: Long-horizon episode length over the training episode length (issue 18: at least 10).
HORIZON_FACTOR = 10
#: Largest allowed RMS ratio (last tenth / first tenth) of the long-horizon episode. The
#: first tenth holds the scenario's events, so a stable loop decays to its noise floor
#: (ratio well below 1); under persistent excitation (the AMB's unbalance) a stable loop
#: stays at its forced response (ratio near 1): 10 % above that is growth.
GROWTH_LIMIT = 1.1
#: A loop whose last-tenth RMS exceeds this multiple of the task's nominal design's (its
#: ``reference``, e.g. the LQG) on the same long-horizon episode does not come to rest: it
#: sustains an oscillation well above the noise floor that a good linear loop holds with
#: the same sensor noise (flagged, not refused).
SUSTAIN_FACTOR = 10.0


def rest_action(controller, obs_shape, steps: int | None = None) -> np.ndarray:
    """The controller's action on the zero observation (after ``steps`` of them; default
    :data:`REST_STEPS` for a recurrent policy, else 1), from a fresh :meth:`reset`."""
    controller.reset(None)
    zero = np.zeros(tuple(obs_shape))
    if steps is None:
        steps = REST_STEPS if getattr(controller, "recurrent", False) else 1
    for _ in range(int(steps)):
        a = controller.act(zero)
    return np.asarray(a, dtype=float)


def _pre_squash(policy, obs, state=None):
    """``(output before any squashing, its last layer)`` of ``policy`` at ``obs`` (a tensor)."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    if isinstance(policy, SACPolicy):
        mean, _, _ = policy.actor.get_action_dist_params(obs)
        return mean, policy.actor.mu
    if isinstance(policy, TD3Policy):
        actor = policy.actor
        features = actor.extract_features(obs, actor.features_extractor)
        return actor.mu[:-1](features), actor.mu[-2]
    if isinstance(policy, ActorCriticPolicy):
        if hasattr(policy, "lstm_actor"):
            import torch

            # sb3-contrib's RecurrentActorCriticPolicy (an optional dependency, not imported)
            lstm_policy: Any = policy
            dist, _ = lstm_policy.get_distribution(obs, state, torch.zeros(len(obs)))
        else:
            dist = policy.get_distribution(obs)
        if policy.squash_output:
            raise NotImplementedError("fold_rest_bias: squashed PPO outputs are not supported")
        return dist.distribution.mean, policy.action_net
    raise TypeError(
        f"fold_rest_bias: {type(policy).__name__} is not an SB3 PPO / SAC / TD3 "
        f"/ recurrent-PPO policy"
    )


def fold_rest_bias(policy, normalization=None) -> np.ndarray:
    """Shift the bias of ``policy``'s last layer so that its deterministic action on the
    zero observation is zero; return the pre-squash output that was removed.

    ``normalization`` (:class:`~vibrogym.agents.saved_agent.ObsNormalization`) is the one
    the policy is played with. For a recurrent policy the output is read after
    :data:`REST_STEPS` zero observations (the LSTM state there does not depend on the
    bias changed). Exact at rest; elsewhere the policy changes by the same constant.
    """
    import torch

    obs_shape = tuple(policy.observation_space.shape)
    x = np.zeros((1, *obs_shape))
    if normalization is not None:
        x = normalization.apply(x)
    obs = torch.as_tensor(np.asarray(x, dtype=np.float32))
    state = None
    if hasattr(policy, "lstm_actor"):
        states = None
        for k in range(REST_STEPS):
            _, states = policy.predict(
                x.astype(np.float32),
                state=states,
                episode_start=np.array([k == 0]),
                deterministic=True,
            )
        if states is None:
            raise RuntimeError(f"{type(policy).__name__}.predict returned no LSTM state")
        state = tuple(torch.as_tensor(s) for s in states)
    with torch.no_grad():
        out, layer = _pre_squash(policy, obs, state)
        layer.bias -= out[0]
    return out[0].numpy().astype(float)


@dataclasses.dataclass(frozen=True)
class LongHorizon:
    """Result of :func:`long_horizon` (RMS in the scored output's unit)."""

    length_s: float
    steps: int
    expected_steps: int
    rms_first: float
    rms_last: float
    output: int
    terminated: bool
    reference_rms_last: float | None = None

    @property
    def growth(self) -> float:
        """RMS over the last tenth / over the first tenth (worst output)."""
        return self.rms_last / self.rms_first if self.rms_first > 0 else float("inf")

    @property
    def sustained(self) -> bool:
        """Whether the last tenth's RMS exceeds :data:`SUSTAIN_FACTOR` x the reference
        loop's (a self-sustained oscillation; False when no reference was played)."""
        ref = self.reference_rms_last
        return ref is not None and self.rms_last > SUSTAIN_FACTOR * ref

    @property
    def stable(self) -> bool:
        """No termination, and a growth of at most :data:`GROWTH_LIMIT` or a last tenth
        within :data:`GROWTH_LIMIT` x the reference loop's (the episode's forcing, not the
        loop, grew; see the module docstring)."""
        if self.terminated:
            return False
        ref = self.reference_rms_last
        return self.growth <= GROWTH_LIMIT or (
            ref is not None and self.rms_last <= GROWTH_LIMIT * ref
        )

    def verdict(self) -> str:
        if self.terminated:
            return f"terminated after {self.steps}/{self.expected_steps} steps: destabilises"
        word = "stable" if self.stable else "destabilises"
        ol = (
            ""
            if self.reference_rms_last is None
            else f"; the reference loop's last tenth {self.reference_rms_last:.3g}"
            + (", does not come to rest" if self.sustained else "")
        )
        return (
            f"{word}: RMS last/first tenth {self.growth:.3g} "
            f"({self.rms_first:.3g} -> {self.rms_last:.3g}; {self.length_s:g} s{ol})"
        )


def _outputs(env_factory, controller_factory, length, seed, options):
    env = env_factory(episode_length_s=length)
    try:
        ep = rollout(env, controller_factory(env), seed=seed, options=options)
        y, _ = scored_signals(ep, env.unwrapped.evaluation_hints())
        return y, env.unwrapped.episode_steps, bool(np.any(ep.terminated))
    finally:
        env.close()


def reference_outputs(
    env_factory, baseline: str, length_s: float, seed: int, options
) -> np.ndarray:
    """Scored outputs of the registered ``baseline`` over an episode of ``length_s`` (as
    in :func:`long_horizon`)."""
    from vibrogym import baselines

    return _outputs(
        env_factory, lambda env: baselines.make(baseline, env), length_s, seed, options
    )[0]


_REFERENCE_CACHE: dict = {}


def long_horizon(
    env_factory,
    controller_factory,
    episode_length_s: float,
    *,
    seed: int = 0,
    options: dict | None = None,
    factor: int = HORIZON_FACTOR,
    reference: np.ndarray | None = None,
) -> LongHorizon:
    """Play one episode ``factor`` x ``episode_length_s`` long and compare the RMS of the
    scored outputs over its last and first tenths (see the module docstring).

    ``env_factory(episode_length_s=...)`` makes the env; ``controller_factory(env)`` the
    controller; ``seed`` and ``options`` go to ``reset``. ``reference``: the scored outputs
    of a reference loop on the same episode (:func:`reference_outputs`), for
    :attr:`LongHorizon.reference_rms_last`.
    """
    length = factor * float(episode_length_s)
    y, expected, terminated = _outputs(env_factory, controller_factory, length, seed, options)
    tenth = max(expected // 10, 1)
    first = np.sqrt(np.mean(y[:tenth] ** 2, axis=0))
    last = np.sqrt(np.mean(y[-tenth:] ** 2, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        worst = int(np.nanargmax(np.where(first > 0, last / first, np.inf)))
    ref_last = (
        None if reference is None else float(np.sqrt(np.mean(reference[-tenth:, worst] ** 2)))
    )
    return LongHorizon(
        length,
        len(y),
        expected,
        float(first[worst]),
        float(last[worst]),
        worst,
        terminated,
        ref_last,
    )


#: Written by :func:`check_agent` into the agent directory (read by the task board).
CHECKS_FILE = "checks.json"


def check_agent(agent_dir, *, task=None, write: bool = False) -> dict:
    """At-rest action and long-horizon verdict of a saved agent, as deployed.

    The long-horizon episode replays the agent's own evaluation scenario and seed
    (``agent.json["evaluation"]``: for a task-trained agent a *validation* scenario, never a
    test one) in the env it was trained in (its ``env_kwargs``), :data:`HORIZON_FACTOR`
    times as long. Returns a JSON-able dict (``rest_action``, ``rest_ok``,
    ``long_horizon`` (the verdict's numbers), ``stable``, ``ok`` = both, ``reasons``);
    ``write`` stores it as :data:`CHECKS_FILE` in the agent directory.

    ``task`` (a :class:`vibrogym.tasks.Task`, e.g. :func:`vibrogym.tasks.load_task` of the
    name before ``-v`` in ``agent.json["evaluation"]["task"]``): the task the agent trained
    on, whose nominal design (``task.reference``, e.g. the LQG) plays the same long-horizon
    episode for :attr:`LongHorizon.reference_rms_last`. Required for an agent trained on a
    task, refused for an agent trained on another one or on none (the caller passes the
    task so that this module, below ``vibrogym.tasks``, never loads one).
    """
    import json
    from pathlib import Path

    from vibrogym.agents.saved_agent import SavedAgent

    agent = SavedAgent.load(agent_dir)
    ev = agent.metadata.get("evaluation") or {}
    trained_on = ev.get("task")
    if (task is None) != (not trained_on) or (
        task is not None and trained_on not in task.training_suite_names
    ):
        mine = (
            "none"
            if task is None
            else f"{task.suite_name} (training versions {list(task.training_suite_names)})"
        )
        raise ParameterError(
            f"check_agent({str(agent_dir)!r}): the agent trained on task "
            f"{trained_on!r}, the task given is {mine}: pass the task it "
            f"trained on (vibrogym.tasks.load_task), or none for an agent "
            f"trained on no task"
        )
    env = agent.make_env()
    try:
        rest = rest_action(agent.controller(env), env.observation_space.shape)
        length = env.unwrapped.episode_steps * env.unwrapped.dt
    finally:
        env.close()
    seed, options = int(ev.get("seed") or 0), ev.get("scenario")
    from vibrogym.envs.observation import OBSERVATION_KWARGS  # incl. obs_actions, obs_speed

    ref_y = None
    if task is not None:  # the task's nominal design, e.g. the LQG, on the same episode
        baseline = task.reference
        plant = {k: v for k, v in agent.env_kwargs.items() if k not in OBSERVATION_KWARGS}
        key = canonical_json([agent.env_id, plant, length, seed, options, baseline])
        if key not in _REFERENCE_CACHE:
            import gymnasium as gym

            # the baseline observes the sensors alone (no learner-only extras such as
            # obs_actions): the agent's plant and task kwargs, the default observation
            _REFERENCE_CACHE[key] = reference_outputs(
                lambda **kw: gym.make(agent.env_id, **{**plant, **kw}),
                baseline,
                HORIZON_FACTOR * length,
                seed,
                options,
            )
        ref_y = _REFERENCE_CACHE[key]
    lh = long_horizon(
        agent.make_env, agent.controller, length, seed=seed, options=options, reference=ref_y
    )
    rest_ok = bool(np.max(np.abs(rest)) <= REST_TOLERANCE)
    reasons = []
    if not rest_ok:
        reasons.append(
            f"at-rest action {np.round(rest, 4).tolist()} exceeds "
            f"{REST_TOLERANCE:.0%} of the action range"
        )
    if not lh.stable or lh.sustained:
        reasons.append(f"long horizon: {lh.verdict()}")
    out = {
        "rest_action": rest.tolist(),
        "rest_tolerance": REST_TOLERANCE,
        "rest_ok": rest_ok,
        "long_horizon": {
            **dataclasses.asdict(lh),
            "growth": lh.growth,
            "limit": GROWTH_LIMIT,
            "verdict": lh.verdict(),
        },
        "stable": lh.stable,
        "sustained": lh.sustained,
        "ok": not reasons,
        "reasons": reasons,
    }
    if write:
        Path(agent_dir, CHECKS_FILE).write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    return out
