"""``vibrogym verify STORE``: which rows this machine can vouch for, and a re-run of a
sample of them that reports every metric that does not come out again.

A row's checksum only detects damage, and its signature only says that *this* machine's
key signed it (:mod:`vibrogym.evaluation.provenance`); a row computed elsewhere, or edited
by someone who recomputed its checksum, is caught by playing its job again. Rows are
re-run one episode at a time (the per-episode runner), so a row recorded by the batched
runner agrees to rounding: ``--rtol`` (default 1e-5) covers the batched runner's float32
agent forward (its rows equal the per-episode ones to float32 rounding, docs/performance.md)
and is far below any change that moves a board (a forged cost/OL of 0.00346 for 0.346 is
off by 99 %).
"""

from __future__ import annotations

import math

import numpy as np

#: Default relative tolerance of a re-run metric (see the module docstring).
DEFAULT_RTOL = 1e-5


def add_parser(sub):
    p = sub.add_parser(
        "verify",
        help="report rows this machine cannot verify and re-run a "
        "sample of a store's jobs, listing every mismatch",
        description="Count a results store's rows by provenance (signed with "
        "this machine's key, unverified, damaged), then re-run a "
        "sample of its finished jobs and compare each metric. "
        "Exit status 1 on any mismatch or damaged row.",
    )
    p.add_argument("store", metavar="STORE", help="the results store (.sqlite) to check")
    p.add_argument(
        "--sample",
        type=int,
        default=10,
        metavar="N",
        help="finished rows to re-run, drawn at random (default 10; 0: every row)",
    )
    p.add_argument(
        "--unverified", action="store_true", help="draw the sample from the unverified rows only"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sample draw (default 0)")
    p.add_argument(
        "--rtol",
        type=float,
        default=DEFAULT_RTOL,
        help=f"relative tolerance per metric (default {DEFAULT_RTOL:g})",
    )
    p.add_argument(
        "--trust-agent",
        action="store_true",
        help="allow legacy agents (pickled SB3 model.zip): loading one runs its code",
    )
    return p


def _same(stored, fresh, rtol: float) -> bool:
    """Whether a stored metric equals its re-run value (both non-finite alike, or within
    ``rtol`` relative with an absolute floor of 1e-12)."""
    if stored is None or fresh is None:
        return stored is None and fresh is None
    a, b = float(stored), float(fresh)
    if not (math.isfinite(a) and math.isfinite(b)):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return abs(a - b) <= max(rtol * max(abs(a), abs(b)), 1e-12)


def mismatches(stored: dict, fresh: dict, rtol: float) -> list[str]:
    """``name: stored -> re-run`` for every metric that differs, or is in one dict only."""
    out = []
    for name in sorted(set(stored) | set(fresh)):
        if name not in stored or name not in fresh or not _same(stored[name], fresh[name], rtol):
            out.append(f"{name}: {stored.get(name, 'missing')} -> {fresh.get(name, 'missing')}")
    return out


def run(args) -> int:
    from vibrogym.commands._common import open_store
    from vibrogym.errors import VibrogymError, check_int, check_range
    from vibrogym.evaluation.runner import run_job
    from vibrogym.evaluation.store import DamagedRow
    from vibrogym.evaluation.suites import Job

    check_int("--sample", args.sample, 0, 10**9)
    check_range("--rtol", args.rtol, 0.0, 1.0)
    with open_store(args.store, must_exist=True, readonly=True) as store:
        damaged: list[DamagedRow] = []
        rows = store.rows(status="done", damaged=damaged)
        can_verify = store.can_sign
    verified = sum(r.verified for r in rows)
    print(
        f"{args.store}: {len(rows)} finished row(s): {verified} signed with this machine's "
        f"key, {len(rows) - verified} unverified, {len(damaged)} damaged"
        + ("" if can_verify else " (this machine has no signing key: nothing verifies)")
    )
    for d in damaged:
        print(f"DAMAGED {d}")
    pool = [r for r in rows if not r.verified] if args.unverified else rows
    rng = np.random.default_rng(args.seed)
    n = len(pool) if args.sample == 0 else min(args.sample, len(pool))
    sample = [pool[i] for i in sorted(rng.choice(len(pool), size=n, replace=False))] if n else []
    bad = errors = 0
    for row in sample:
        where = (
            f"job {row.key} ({row.suite} / {row.env_id} / {row.scenario} / "
            f"{row.controller} / seed {row.seed})"
        )
        try:
            job = Job.from_config(row.config)
            if job.key != row.key:
                raise VibrogymError("its config does not hash to its key")
            fresh, _, _ = run_job(job, trust_agents=args.trust_agent)
        except VibrogymError as exc:
            errors += 1
            print(f"NOT RE-RUN {where}: {' '.join(str(exc).split())}")
            continue
        diff = mismatches(row.metrics, fresh, args.rtol)
        if diff:
            bad += 1
            print(
                f"MISMATCH {where} [{'verified' if row.verified else 'unverified'}]: "
                + "; ".join(diff[:6])
                + (f"; ... {len(diff) - 6} more" if len(diff) > 6 else "")
            )
    print(
        f"re-ran {len(sample) - errors} of {len(sample)} sampled row(s): {bad} mismatch(es), "
        f"{errors} could not be re-run (rtol {args.rtol:g})"
    )
    return 1 if bad or damaged or errors else 0
