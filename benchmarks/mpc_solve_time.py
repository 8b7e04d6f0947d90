"""MPC solve time per step, per env, QP solver and horizon, against the LQG's ``act``.

For each structural env (``catalog.env_ids("structure")``: inverted-L, beam), each scenario
(the env's default impulse and the same impulse ``--strong`` times larger, which saturates
the amplifiers for longer), each QP solver of :data:`vibrogym.baselines.mpc.SOLVER_SETTINGS`
that ``qpsolvers`` finds installed and each horizon of ``--horizons``, one closed-loop
episode of the registered ``mpc`` (seed ``--seed``) is played and every step timed
(``time.perf_counter``):

* ``QP``: a solver-run step's QP (setting the linear term, the ``qpsolvers`` call, the
  checks), median and 95th percentile over the steps that ran the solver (``solves``: those
  whose unconstrained minimiser left the box; the others take the minimiser, one matrix
  product inside ``act``);
* ``solver``: the solver's own time inside that call (``Solution.solve_time`` of
  ``qpsolvers``: without its problem conversion), median;
* ``act``: the whole controller step (observation scaling, estimator, QP), median and 95th
  percentile, and its ratio to the median ``act`` of the registered ``lqg`` timed in the
  same process on the same episode;
* the episode's LQ cost over the open loop's, the steps with a bound active and the QP
  failures, so the horizon's effect on the result is read beside its cost in time;
* the largest difference of its normalised commands from those of the first solver listed
  (DAQP by default) at the same horizon: the solvers' accuracy in the loop.

Warm-started (the controller's default) at every horizon of ``--horizons``; each solver also
cold-started at the default horizon (``--no-cold`` skips those rows). The episodes are
played in ``--repeats`` interleaved rounds (each round: the LQG's, then every MPC row's;
controllers designed once, before the first round) and the step times of the rounds pooled,
so a burst of load on the shared machine spreads over all rows.

Nothing is asserted (the machine is shared); run it with ``OPENBLAS_NUM_THREADS=1``::

    OPENBLAS_NUM_THREADS=1 python benchmarks/mpc_solve_time.py
    OPENBLAS_NUM_THREADS=1 python benchmarks/mpc_solve_time.py --horizons 10 20 --solvers daqp
"""

from __future__ import annotations

import argparse
import importlib
import time

import gymnasium as gym
import numpy as np

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym import baselines, rollout
from vibrogym.baselines import mpc
from vibrogym.envs import catalog

#: The envs ``mpc`` is registered for (the structures).
ENVS = catalog.env_ids("structure")


class Timed:
    """Wraps a controller: records the wall time of every ``act``."""

    def __init__(self, inner):
        self.inner, self.name, self.times = inner, inner.name, []

    def reset(self, seed=None):
        self.inner.reset(seed)

    def act(self, obs):
        t0 = time.perf_counter()
        a = self.inner.act(obs)
        self.times.append(time.perf_counter() - t0)
        return a

    def episode_info(self):
        return self.inner.episode_info()


def _timed_solves(inner):
    """Record the time of every solver-run QP of the
    :class:`~vibrogym.baselines.mpc.MPCController` ``inner`` and the solver's own time of
    each ``qpsolvers`` call; returns the two lists (filled as the episode runs)."""
    qp, own = [], []
    solve, call = inner._solve_qp, inner._solve

    def timed_call(*args, **kwargs):
        sol = call(*args, **kwargs)
        own.append(sol.solve_time)
        return sol

    def timed_solve(x0, warm):
        t0 = time.perf_counter()
        out = solve(x0, warm)
        qp.append(time.perf_counter() - t0)
        return out

    inner._solve, inner._solve_qp = timed_call, timed_solve
    return qp, own


def _impulse_scenario(env_id: str, factor: float) -> dict:
    """The env's default impulse scenario with its amplitude times ``factor``."""
    module = importlib.import_module(catalog.entry(env_id).entry_point.split(":")[0])
    exc = dict(module.SCENARIOS["impulse"]["excitation"])
    exc["amplitude"] *= factor
    return {"excitation": exc}


def _us(values, q=50):
    return 1e6 * float(np.percentile(values, q))


def measure(
    env_id: str, factor: float, solvers, horizons, seed: int, cold: bool, repeats: int
) -> list[dict]:
    """The rows of one env and scenario (see the module docstring): ``repeats`` rounds, each
    playing the LQG's episode and then every MPC case's, the per-step times pooled."""
    env = gym.make(env_id, scenario=_impulse_scenario(env_id, factor))
    free = rollout(env, baselines.make("open_loop", env), seed=seed).episode_return
    lqg = Timed(baselines.make("lqg", env))
    cases = [(solver, n, True) for solver in solvers for n in horizons]
    if cold:
        cases += [(solver, mpc.DEFAULT_HORIZON, False) for solver in solvers]
    ctrls = []
    for solver, n, warm in cases:
        ctrl = Timed(baselines.make("mpc", env, solver=solver, horizon=n, warm_start=warm))
        ctrls.append((ctrl, *_timed_solves(ctrl.inner.inner)))  # Timed > Physical... > MPC
    episodes = {}
    for _ in range(repeats):
        rollout(env, lqg, seed=seed)
        for k, (ctrl, _, _) in enumerate(ctrls):
            episodes[k] = rollout(env, ctrl, seed=seed)  # the same episode every round
    rows, reference = [], {}
    for (solver, n, warm), (ctrl, qp, own), ep in zip(cases, ctrls, episodes.values()):
        info = ep.controller_info
        reference.setdefault(n, ep.actions)  # the first solver's commands at this horizon
        rows.append(
            {
                "env": env_id.split("/")[1],
                "impulse": f"x{factor:g}",
                "solver": solver,
                "N": n,
                "start": "warm" if warm else "cold",
                "steps": len(ep.actions),
                "solves": info["qp_solves"],
                "qp": _us(qp) if qp else np.nan,
                "qp95": _us(qp, 95) if qp else np.nan,
                "own": _us(own) if own else np.nan,
                "act": _us(ctrl.times),
                "act95": _us(ctrl.times, 95),
                "cost": ep.episode_return / free,
                "sat": info["saturated_steps"],
                "fail": info["qp_failures"],
                "diff": float(np.abs(ep.actions - reference[n]).max()),
                "lqg": _us(lqg.times),
                "ratio": _us(ctrl.times) / _us(lqg.times),
            }
        )
    env.close()
    return rows


def table(rows: list[dict]) -> str:
    """Markdown table of the rows."""
    head = (
        "| env | impulse | solver | N | start | steps / solver runs | QP median (us) | "
        "QP p95 (us) | "
        "solver's own (us) | act median (us) | act p95 (us) | act / LQG act | "
        "LQG act (us) | cost / open loop | steps on a bound | QP failures | "
        "max abs command difference |"
    )
    out = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        out.append(
            f"| {r['env']} | {r['impulse']} | {r['solver']} | {r['N']} | {r['start']} | "
            f"{r['steps']} / {r['solves']} | {r['qp']:.0f} | {r['qp95']:.0f} | {r['own']:.0f} | {r['act']:.0f} | "
            f"{r['act95']:.0f} | {r['ratio']:.1f} | {r['lqg']:.0f} | {r['cost']:.5f} | "
            f"{r['sat']} | {r['fail']} | {r['diff']:.1e} |"
        )
    return "\n".join(out)


def main(argv=None):
    import qpsolvers

    installed = [s for s in mpc.SOLVER_SETTINGS if s in qpsolvers.available_solvers]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", nargs="+", default=list(ENVS), choices=ENVS)
    ap.add_argument("--solvers", nargs="+", default=installed, choices=installed)
    ap.add_argument("--horizons", nargs="+", type=int, default=[5, 10, 20, 30])
    ap.add_argument(
        "--strong",
        type=float,
        default=5.0,
        help="factor on the default impulse of the second scenario (1: skip it)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="rounds of every episode, interleaved (the step times pooled)",
    )
    ap.add_argument(
        "--no-cold",
        dest="cold",
        action="store_false",
        help="skip the cold-start rows (each solver at the default horizon)",
    )
    args = ap.parse_args(argv)
    factors = [1.0] if args.strong == 1.0 else [1.0, args.strong]
    rows = []
    for env_id in args.envs:
        for factor in factors:
            rows += measure(
                env_id, factor, args.solvers, args.horizons, args.seed, args.cold, args.repeats
            )
            print(f"# {env_id} x{factor:g} done", flush=True)
    print(table(rows))


if __name__ == "__main__":
    main()
