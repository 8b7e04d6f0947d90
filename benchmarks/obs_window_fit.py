"""How long must a learned agent's observation window be? (issue 13, observation modes)

For each env and window length ``k``: roll the shipped classical teacher (``lqg`` on the
structures, ``hinf`` on the AMB) through persistently exciting episodes, fit by least
squares a linear map from the last ``k`` scaled observations (optionally plus the last ``k``
actions) to the teacher's action, and report

* ``R2``: the fit's coefficient of determination on a held-out episode (1 = the window
  determines the teacher's action), and
* ``cost``: the return of that linear window-``k`` policy on the scored scenario divided by
  the teacher's (1 = as good; ``inf`` = touched down / diverged),

for the observation alone (what a feed-forward agent sees) and with the past actions (what
an agent that remembers its own actions sees). Prints Markdown tables (``--markdown FILE``
writes them too).

    python benchmarks/obs_window_fit.py [--windows 1 2 4 8 16 32] [--markdown out.md]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym import rollout
from vibrogym.baselines import make

#: env id -> (teacher, env kwargs of the fitting episodes, reset options, scored scenario)
CASES = {
    "vibrogym/InvertedL-v1": ("lqg", {"scenario": "random"}, "impulse"),
    "vibrogym/ViscoelasticBeam-v1": ("lqg", {"scenario": "random"}, "impulse"),
    "vibrogym/AMBSpindle-v1": ("hinf", {"scenario": "levitate", "force_noise_n": 0.3}, "offset"),
}


def teacher_data(env_id, teacher, kwargs, seed):
    """Observations (n+1, p) and teacher actions (n, m) of one episode."""
    env = gym.make(env_id, **kwargs)
    ep = rollout(env, make(teacher, env), seed=seed)
    env.close()
    return ep.observations, ep.actions


def features(obs, act, k, with_actions):
    """Rows ``[y_t, ..., y_{t-k+1}, (a_{t-1}, ..., a_{t-k})]`` for t = 0..n-1 (zeros before 0)."""
    n, p = act.shape[0], obs.shape[1]
    Y = np.vstack([np.zeros((k - 1, p)), obs[:n]])
    cols = [Y[k - 1 - j : k - 1 - j + n] for j in range(k)]
    if with_actions:
        A = np.vstack([np.zeros((k, act.shape[1])), act[:-1]])
        cols += [A[k - 1 - j : k - 1 - j + n] for j in range(k)]
    return np.hstack(cols)


class WindowPolicy:
    """The fitted linear policy ``a = clip(W' phi)`` as a controller (keeps its own past)."""

    name = "window_policy"

    def __init__(self, W, p, m, k, with_actions):
        self.W, self.p, self.m, self.k, self.with_actions = W, p, m, k, with_actions
        self.reset()

    def reset(self, seed=None):
        self._y = np.zeros((self.k, self.p))
        self._a = np.zeros((self.k, self.m))

    def act(self, obs):
        self._y = np.vstack([np.asarray(obs, float)[None], self._y[:-1]])
        phi = [self._y.ravel()] + ([self._a.ravel()] if self.with_actions else [])
        a = np.clip(np.concatenate(phi) @ self.W, -1.0, 1.0)
        self._a = np.vstack([a[None], self._a[:-1]])
        return a

    def episode_info(self):
        return {}


def measure(env_id, windows, seeds=(0, 1, 2)):
    teacher, kwargs, scored = CASES[env_id]
    data = [teacher_data(env_id, teacher, kwargs, s) for s in seeds]
    env = gym.make(env_id, scenario=scored)
    ref = rollout(env, make(teacher, env), seed=100).episode_return
    rows = []
    for k in windows:
        row = {"k": k}
        for with_actions in (False, True):
            X = np.vstack([features(o, a, k, with_actions) for o, a in data[:-1]])
            U = np.vstack([a for _, a in data[:-1]])
            W = np.linalg.lstsq(X, U, rcond=None)[0]
            Xt, Ut = features(*data[-1], k, with_actions), data[-1][1]
            r2 = 1.0 - np.sum((Xt @ W - Ut) ** 2) / np.sum((Ut - Ut.mean(0)) ** 2)
            pol = WindowPolicy(W, data[0][0].shape[1], U.shape[1], k, with_actions)
            ep = rollout(env, pol, seed=100)
            ok = not bool(ep.terminated) and np.isfinite(ep.episode_return)
            cost = ep.episode_return / ref if ok else np.inf
            tag = "obs+act" if with_actions else "obs"
            row[f"R2 {tag}"], row[f"cost {tag}"] = r2, cost
        rows.append(row)
    env.close()
    return teacher, scored, rows


def table(env_id, teacher, scored, rows) -> str:
    head = (
        f"### {env_id}: teacher `{teacher}`, cost on `{scored}` / teacher's\n\n"
        "| k | R2 obs | cost obs | R2 obs+act | cost obs+act |\n|---|---|---|---|---|\n"
    )
    return head + "".join(
        f"| {r['k']} | {r['R2 obs']:.3f} | {r['cost obs']:.3f} | {r['R2 obs+act']:.4f} | "
        f"{r['cost obs+act']:.3f} |\n"
        for r in rows
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32])
    ap.add_argument("--envs", nargs="+", default=list(CASES))
    ap.add_argument("--markdown", default=None)
    args = ap.parse_args(argv)
    out = []
    for env_id in args.envs:
        out.append(table(env_id, *measure(env_id, args.windows)))
        print(out[-1], flush=True)
    if args.markdown:
        with open(args.markdown, "w", encoding="utf-8") as f:
            f.write("\n".join(out))


if __name__ == "__main__":
    main()
