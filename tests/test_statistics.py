"""Aggregate statistics on synthetic scores with known answers (vibrogym.evaluation.statistics)."""

import math

import numpy as np
import pytest
from scipy import stats

from vibrogym.errors import ParameterError
from vibrogym.evaluation import statistics as S


def test_iqm_of_known_sets():
    # middle 50 % of 1..8 is 3, 4, 5, 6 -> 4.5; of 1..10 scipy cuts int(2.5) = 2 per end -> 5.5
    assert S.iqm(np.arange(1, 9)) == 4.5
    assert S.iqm(np.arange(1, 11)) == 5.5
    assert S.iqm([[1, 2, 3, 4], [5, 6, 7, 8]]) == 4.5  # strata are pooled
    assert S.iqm({"a": [100.0, 1.0, 2.0, 3.0]}) == 2.5  # the outlier is trimmed


def test_iqm_ci_covers_the_population_iqm_of_an_exponential():
    # population IQM of Exp(1): 2 * int_{ln 4/3}^{ln 4} x e^-x dx
    #   = 2 * [0.75 (1 + ln 4/3) - 0.25 (1 + ln 4)] = 0.738376 (closed form)
    true = 2 * (0.75 * (1 + math.log(4 / 3)) - 0.25 * (1 + math.log(4)))
    assert true == pytest.approx(0.738376, abs=1e-6)
    rng = np.random.default_rng(1)
    trials, hits = 200, 0
    for t in range(trials):
        _, lo, hi = S.iqm_ci(rng.exponential(size=60), n_resamples=1000, seed=t)
        hits += lo <= true <= hi
    # nominal 95 %; the binomial sd over 200 trials is 1.5 %, and the percentile bootstrap
    # under-covers a little at n = 60: accept 0.88-0.99
    assert 0.88 <= hits / trials <= 0.99


def test_bootstrap_is_stratified():
    # two constant strata: every stratified resample is the same pooled set -> zero width;
    # an unstratified bootstrap of the pooled runs would vary the 0/1 mix
    point, lo, hi = S.iqm_ci({"a": np.zeros(4), "b": np.ones(4)})
    assert (point, lo, hi) == (0.5, 0.5, 0.5)
    _, plo, phi = S.iqm_ci(np.r_[np.zeros(4), np.ones(4)])
    assert phi - plo > 0.2


def test_single_run_strata_and_degenerate_input():
    point, lo, hi = S.iqm_ci([3.0])
    assert point == 3.0 and math.isnan(lo) and math.isnan(hi)
    point, lo, hi = S.iqm_ci({"a": [1.0], "b": [2.0, 4.0, 6.0, 8.0]})  # 'a' held fixed
    assert lo <= point <= hi and point == stats.trim_mean([1, 2, 4, 6, 8], 0.25)
    with pytest.raises(ParameterError, match="NaN or inf"):
        S.iqm_ci([1.0, math.inf])
    with pytest.raises(ParameterError, match="no runs"):
        S.iqm([])
    with pytest.raises(ParameterError, match="confidence"):
        S.iqm_ci([1.0, 2.0], confidence=1.5)


def test_probability_of_improvement_known_cases():
    assert S.probability_of_improvement([1, 2], [3, 4]) == 1.0  # always cheaper
    assert S.probability_of_improvement([3, 4], [1, 2]) == 0.0
    assert S.probability_of_improvement([1, 2], [1, 2]) == 0.5  # ties count half
    # pairs (1,2) (1,4) (3,2) (3,4): x < y in 3 of 4
    assert S.probability_of_improvement([1, 3], [2, 4]) == 0.75
    assert S.probability_of_improvement([1, 3], [2, 4], lower_is_better=False) == 0.25
    # strata weigh equally, whatever their size; unmatched strata are ignored
    x = {"a": [0.0] * 10, "b": [5.0], "c": [1.0]}
    y = {"a": [1.0, 2.0], "b": [1.0] * 7}
    assert S.probability_of_improvement(x, y) == 0.5
    rng = np.random.default_rng(0)  # against direct pair counting
    a, b = rng.normal(size=13), rng.normal(0.3, size=17)
    direct = np.mean(a[:, None] < b[None, :]) + 0.5 * np.mean(a[:, None] == b[None, :])
    assert S.probability_of_improvement(a, b) == pytest.approx(direct, abs=1e-12)


def test_rank_orders_by_iqm_and_marks_overlapping_cis():
    rows = {
        "lqg": S.Aggregate(1.0, 0.9, 1.1, 5),
        "ppo": S.Aggregate(1.05, 0.95, 1.2, 25),
        "pid": S.Aggregate(2.0, 1.8, 2.2, 5),
        "open": S.Aggregate(3.0, 3.0, 3.0, 5),
    }
    out = S.rank(rows)
    assert [r[0] for r in out] == ["lqg", "ppo", "pid", "open"]
    assert [r[1] for r in out] == [1, 2, 3, 4]
    assert out[0][2] == (2,) and out[1][2] == (1,) and out[2][2] == () and out[3][2] == ()
    rev = S.rank(rows, lower_is_better=False)
    assert [r[0] for r in rev] == ["open", "pid", "ppo", "lqg"]
    same = S.rank({"a": S.Aggregate(1.0, 0.5, 1.5, 3), "b": S.Aggregate(1.0, 0.9, 1.1, 3)})
    assert [r[1] for r in same] == [1, 1]


def test_rank_treats_iqms_equal_to_rounding_as_equal():
    """Two rows that compute the same loop (the beam's unconstrained MPC and its LQG) and
    differ by rounding share a rank and are listed by name, whichever rounds lower, and
    neither is more likely better (0.5); a difference above :data:`IQM_TIE_RTOL` still
    orders them."""
    for delta in (+3e-13, -3e-13):
        rows = {
            "mpc": S.Aggregate(0.3036 * (1 + delta), 0.30, 0.31, 15),
            "lqg": S.Aggregate(0.3036, 0.30, 0.31, 15),
            "pid": S.Aggregate(0.5, 0.4, 0.6, 5),
        }
        assert S.rank(rows) == [("lqg", 1, (1,)), ("mpc", 1, (1,)), ("pid", 3, ())]
    apart = {
        "mpc": S.Aggregate(0.3036 * (1 - 1e-6), 0.30, 0.31, 15),
        "lqg": S.Aggregate(0.3036, 0.30, 0.31, 15),
    }
    assert [r[:2] for r in S.rank(apart)] == [("mpc", 1), ("lqg", 2)]
    same_loop = {"sc": np.array([0.3036, 0.41, 0.52]) * (1 + 3e-13)}
    assert S.probability_of_improvement(same_loop, {"sc": [0.3036, 0.41, 0.52]}) == pytest.approx(
        0.5
    )
    both_inf = {
        "a": S.Aggregate(math.inf, math.inf, math.inf, 3),
        "b": S.Aggregate(math.inf, math.inf, math.inf, 3),
    }
    assert [r[1] for r in S.rank(both_inf)] == [1, 1]


def test_aggregate_counts_runs():
    agg = S.aggregate({"s1": [1.0, 2.0, 3.0], "s2": [2.0, 3.0]}, n_resamples=200)
    assert agg.n_runs == 5 and agg.low <= agg.iqm <= agg.high


# ------------------------------------------------------------------ by training seed
def _two_level(rng, n_seeds, n_runs=5, offsets=(-0.5, 0.0, 0.5), within=0.1):
    """Seed means ~ N(0, 1) shared by every scenario, scenario offsets symmetric about 0,
    runs = seed mean + offset + N(0, within^2): the population IQM of a run is 0 (the
    population is symmetric about 0)."""
    mu = rng.normal(size=n_seeds)
    return {
        f"sc{i}": {k: mu[k] + nu + rng.normal(0.0, within, n_runs) for k in range(n_seeds)}
        for i, nu in enumerate(offsets)
    }


def _coverage(n_seeds, run_level, trials=200, n_resamples=500):
    """Coverage of 0 by the hierarchical CI (and by the run-level stratified CI)."""
    rng = np.random.default_rng(7)
    hier = runs = 0
    for t in range(trials):
        data = _two_level(rng, n_seeds)
        _, lo, hi = S.hierarchical_iqm_ci(data, n_resamples=n_resamples, seed=t)
        hier += lo <= 0.0 <= hi
        if run_level:
            _, lo, hi = S.iqm_ci(
                {sc: np.concatenate(list(per.values())) for sc, per in data.items()},
                n_resamples=n_resamples,
                seed=t,
            )
            runs += lo <= 0.0 <= hi
    return hier / trials, runs / trials


def test_hierarchical_ci_covers_where_the_seed_effect_dominates():
    # 500 resamples instead of 2000 keep this fast: the endpoints' Monte Carlo error (about
    # 0.1 bootstrap s.d.) moves the coverage by well under the binomial spread used below.
    # The bare percentile bootstrap over K clusters is about mean +- z s sqrt((K-1)/K) /
    # sqrt(K): it would cover P(|t_{K-1}| < z sqrt((K-1)/K)), 0.846 for K = 5 and 0.929 for
    # K = 20; few_seeds_factor widens it to mean +- t_{K-1} s / sqrt(K): nominal 0.95.
    def bare(k):
        return 2 * stats.t.cdf(1.96 * math.sqrt((k - 1) / k), k - 1) - 1

    assert bare(5) == pytest.approx(0.846, abs=1e-3)
    assert S.few_seeds_factor(5) == pytest.approx(
        math.sqrt(5 / 4) * stats.t.ppf(0.975, 4) / stats.norm.ppf(0.975), rel=1e-12
    )
    assert S.few_seeds_factor(1) == 1.0
    sd = math.sqrt(0.95 * 0.05 / 200)  # binomial s.d. of 200 trials at 0.95: 1.5 %
    hier, runs = _coverage(5, run_level=True)
    # 5 seeds x 5 runs x 3 scenarios: within 3 s.d. of nominal, and clearly above the bare
    # percentile interval's 0.846 (the IQM of a symmetric population behaves like the mean)
    assert abs(hier - 0.95) <= 3 * sd and hier > bare(5) + 2 * sd
    # the run-level CI treats the 75 runs as independent where there are 5 seeds: its
    # width is ~0.27 of the IQM's true 95 % spread (0.47 against 2 x 1.96 / sqrt(5) = 1.75),
    # so it covers ~P(|Z| < 0.53) = 0.40 (binomial s.d. 3.5 %): assert 4 s.d. above that
    assert runs <= 0.55 and hier - runs >= 0.25
    hier20, _ = _coverage(20, run_level=False)
    assert abs(hier20 - 0.95) <= 3 * sd


def test_hierarchical_ci_of_one_seed_is_the_stratified_bootstrap():
    rng = np.random.default_rng(3)
    strata = {
        "a": rng.exponential(size=8),
        "b": rng.exponential(size=12),
        "c": rng.exponential(size=20),
    }
    point, lo, hi = S.iqm_ci(strata, n_resamples=20000, seed=1)
    hpoint, hlo, hhi = S.hierarchical_iqm_ci(
        {sc: {None: v} for sc, v in strata.items()}, n_resamples=20000, seed=2
    )
    assert hpoint == point == S.iqm(strata)
    # same statistic, independent streams: with 20000 resamples an endpoint's Monte Carlo
    # s.d. is ~0.02 bootstrap s.d., i.e. ~0.5 % of the width (width ~ 3.9 s.d.); allow 4 %
    assert hhi - hlo == pytest.approx(hi - lo, rel=0.04)
    assert hlo == pytest.approx(lo, abs=0.04 * (hi - lo))
    assert hhi == pytest.approx(hi, abs=0.04 * (hi - lo))


def test_hierarchical_ci_exact_answers():
    # runs constant within each seed: the CI is that of a bootstrap over the seeds' values.
    # Two seeds (0 and 1, every scenario): the drawn pair is {0,0}, {0,1}, {1,1} with
    # probability 1/4, 1/2, 1/4 and the pooled IQM 0, 0.5, 1: percentiles 2.5 and 97.5 are
    # exactly 0 and 1, and so are 20 and 80 (P(IQM = 0) = 1/4 > 0.2) -- only because one
    # draw of seeds is shared by the scenarios (drawn per scenario, P(0) = 1/64)
    # (before the few-seeds widening about the point 0.5, by few_seeds_factor(2, level))
    const = {sc: {1: np.zeros(4), 2: np.ones(4)} for sc in "abc"}
    for level in (0.95, 0.6):
        c = S.few_seeds_factor(2, level)
        point, lo, hi = S.hierarchical_iqm_ci(const, confidence=level)
        assert point == 0.5
        assert lo == pytest.approx(0.5 - 0.5 * c, rel=1e-12)
        assert hi == pytest.approx(0.5 + 0.5 * c, rel=1e-12)
    # identical seeds, constant scenarios: every resample pools the same set -> zero width
    same = {"a": {k: np.zeros(3) for k in range(4)}, "b": {k: np.ones(3) for k in range(4)}}
    assert S.hierarchical_iqm_ci(same) == (0.5, 0.5, 0.5)
    # one seed, one run per scenario: nothing to resample (as iqm_ci)
    point, lo, hi = S.hierarchical_iqm_ci({"a": {None: [2.0]}, "b": {None: [4.0]}})
    assert point == 3.0 and math.isnan(lo) and math.isnan(hi)
    # a seed missing from a scenario adds nothing there when drawn
    gap = {"a": {1: [0.0, 0.0], 2: [1.0, 1.0]}, "b": {1: [5.0, 5.0]}}
    point, lo, hi = S.hierarchical_iqm_ci(gap, n_resamples=500)
    assert point == S.iqm([0, 0, 1, 1, 5, 5]) and lo <= point <= hi
    c = S.few_seeds_factor(2)  # the bare percentile interval lies within [0, 5]
    assert point - (point - lo) / c >= 0.0 and point + (hi - point) / c <= 5.0
    agg = S.hierarchical_aggregate(gap, n_resamples=200)
    assert agg.n_runs == 6 and agg.iqm == point


def test_hierarchical_ci_refuses_bad_input():
    with pytest.raises(ParameterError, match="not a mapping scenario"):
        S.hierarchical_iqm_ci({"a": [1.0, 2.0]})
    with pytest.raises(ParameterError, match=r"runs\['a'\]\[1\].*NaN or inf"):
        S.hierarchical_iqm_ci({"a": {1: [1.0, math.nan]}})
    with pytest.raises(ParameterError, match="no runs"):
        S.hierarchical_iqm_ci({"a": {1: []}})
    with pytest.raises(ParameterError, match="confidence"):
        S.hierarchical_iqm_ci({"a": {1: [1.0, 2.0]}}, confidence=0.0)
    with pytest.raises(ParameterError, match=r"n_resamples = 0 .*\[1, inf\)"):
        S.hierarchical_iqm_ci({"a": {1: [1.0, 2.0]}}, n_resamples=0)


def test_seed_probability_of_improvement_against_pair_counting():
    rng = np.random.default_rng(5)
    x = {sc: {k: rng.normal(0.0, 1.0, rng.integers(1, 6)) for k in range(4)} for sc in "abc"}
    y = {sc: {k: rng.normal(0.3, 1.0, rng.integers(1, 6)) for k in range(3)} for sc in "abd"}
    direct = []
    for sc in "ab":  # the common scenarios, equal weight
        mx = np.array([v.mean() for v in x[sc].values()])
        my = np.array([v.mean() for v in y[sc].values()])
        direct.append(
            np.mean(mx[:, None] < my[None, :]) + 0.5 * np.mean(mx[:, None] == my[None, :])
        )
    assert S.seed_probability_of_improvement(x, y) == pytest.approx(np.mean(direct), abs=1e-12)
    assert S.seed_probability_of_improvement(x, y, lower_is_better=False) == pytest.approx(
        1 - np.mean(direct), abs=1e-12
    )
    # against a one-seed reference: the fraction of the candidate's seeds with a better mean,
    # although every single run overlaps the reference's runs
    cand = {"a": {1: [0.0, 3.0], 2: [1.0, 4.0], 3: [2.0, 5.0], 4: [3.0, 6.0]}}  # means 1.5..4.5
    ref = {"a": {None: [1.0, 5.0]}}  # mean 3
    assert S.seed_probability_of_improvement(cand, ref) == 0.5
    assert S.seed_probability_of_improvement(cand, {"a": {None: [2.0, 5.0]}}) == 0.625  # a tie
    assert S.seed_means(cand)["a"].tolist() == [1.5, 2.5, 3.5, 4.5]
