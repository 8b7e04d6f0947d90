"""Checks of the bundled reference agents: at-rest action, cost vs open loop, long horizon.

For every agent directory given (default: the ten in ``vibrogym/reference_agents/``) prints

* the at-rest action: the deterministic policy output (normalisation applied, actions in
  [-1, 1], i.e. as a fraction of the actuator limit) on the all-zero observation (the
  equilibrium: no deflection, no excitation); for a recurrent policy after 200 such steps
  from a fresh state (its LSTM settles);
* the LQ cost relative to the open loop on the agent's evaluation scenario and seed;
* a long-horizon episode, 10x the env's episode length (as trained) on the same scenario,
  without sensor noise (so a decaying response goes to zero and what remains is the loop's
  own oscillation, not noise fed back): the RMS of
  the noise-free scored outputs over the first and the last tenth of
  the episode, their ratio (< 1: the response decays, > 1: it grows) and whether the
  episode terminated early (AMB touchdown).

Usage: ``PYTHONPATH=. python benchmarks/reference_agent_checks.py [DIR ...]``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

from vibrogym.agents.saved_agent import SavedAgent
from vibrogym.agents.train import default_metrics
from vibrogym.baselines.registry import make
from vibrogym.envs import catalog
from vibrogym.evaluation.runner import scored_signals
from vibrogym.rollout import rollout

ROOT = Path(__file__).resolve().parents[1]


def at_rest_action(agent, env) -> np.ndarray:
    controller = agent.controller(env)
    controller.reset()
    zero = np.zeros(env.observation_space.shape)
    for _ in range(200 if controller.recurrent else 1):
        a = controller.act(zero)
    return a


def check(d: Path) -> dict:
    agent = SavedAgent.load(d)
    ev = agent.metadata["evaluation"]
    env = agent.make_env()
    rest = at_rest_action(agent, env)
    ep = rollout(env, agent.controller(env), seed=ev["seed"], options=ev["scenario"])
    cost = default_metrics(ep, env)["lq_cost"]
    env_ol = agent.make_env()
    ol = rollout(env_ol, make("open_loop", env_ol), seed=ev["seed"], options=ev["scenario"])
    cost_ol = default_metrics(ol, env_ol)["lq_cost"]
    core = env.unwrapped.core
    length = 10 * core.episode_steps * core.dt  # 10x the (training) episode length
    # the env's own sensor-noise keyword (the one a saved agent's env_kwargs may hold), set to 0
    quiet = {"episode_length_s": length, catalog.entry(agent.env_id).sensor_noise_kwarg: 0.0}
    long_env = agent.make_env(**quiet)
    long = rollout(long_env, agent.controller(long_env), seed=ev["seed"], options=ev["scenario"])
    y, _ = scored_signals(long, long_env.unwrapped.core.evaluation_hints())
    n_full = 10 * core.episode_steps
    tenth = n_full // 10
    first = np.sqrt(np.mean(y[:tenth] ** 2, axis=0))  # per scored output
    last = np.sqrt(np.mean(y[-tenth:] ** 2, axis=0))
    worst = int(np.argmax(last / first))
    first, last = float(first[worst]), float(last[worst])
    ol_env = agent.make_env(**quiet)
    ol_long = rollout(ol_env, make("open_loop", ol_env), seed=ev["seed"], options=ev["scenario"])
    y_ol, _ = scored_signals(ol_long, ol_env.unwrapped.core.evaluation_hints())
    ol_last = float(np.sqrt(np.mean(y_ol[-tenth:, worst] ** 2)))
    return {"agent": d.name, "rest": rest, "cost": cost, "cost_ol": cost_ol,
            "ratio": cost / cost_ol, "long_s": length, "steps": len(y), "n_full": n_full,
            "rms_first": first, "rms_last": last, "ol_last": ol_last, "growth": last / first,
            "terminated": bool(np.any(long.terminated))}


def main(argv: list[str]) -> int:
    torch.set_num_threads(1)
    dirs = [Path(a) for a in argv] or sorted(p.parent for p in
                                             (ROOT / "vibrogym" / "reference_agents").glob("*/agent.json"))
    print("| agent | at-rest action | LQ cost / open loop | long horizon: RMS last/first tenth |")
    print("|---|---|---|---|")
    for d in dirs:
        r = check(d)
        rest = ", ".join(f"{x:+.3f}" for x in np.atleast_1d(r["rest"]))
        end = (f"terminated after {r['steps']}/{r['n_full']} steps" if r["terminated"]
               else f"{r['growth']:.3g} ({r['rms_first']:.3g} -> {r['rms_last']:.3g}; open loop's last tenth {r['ol_last']:.3g}; {r['long_s']:g} s)")
        print(f"| `{r['agent']}` | {rest} | {r['ratio']:.3g} ({r['cost']:.4g} / {r['cost_ol']:.4g}) | {end} |",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
