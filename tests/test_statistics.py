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
    rows = {"lqg": S.Aggregate(1.0, 0.9, 1.1, 5), "ppo": S.Aggregate(1.05, 0.95, 1.2, 25),
            "pid": S.Aggregate(2.0, 1.8, 2.2, 5), "open": S.Aggregate(3.0, 3.0, 3.0, 5)}
    out = S.rank(rows)
    assert [r[0] for r in out] == ["lqg", "ppo", "pid", "open"]
    assert [r[1] for r in out] == [1, 2, 3, 4]
    assert out[0][2] == (2,) and out[1][2] == (1,) and out[2][2] == () and out[3][2] == ()
    rev = S.rank(rows, lower_is_better=False)
    assert [r[0] for r in rev] == ["open", "pid", "ppo", "lqg"]
    same = S.rank({"a": S.Aggregate(1.0, 0.5, 1.5, 3), "b": S.Aggregate(1.0, 0.9, 1.1, 3)})
    assert [r[1] for r in same] == [1, 1]


def test_aggregate_counts_runs():
    agg = S.aggregate({"s1": [1.0, 2.0, 3.0], "s2": [2.0, 3.0]}, n_resamples=200)
    assert agg.n_runs == 5 and agg.low <= agg.iqm <= agg.high
