"""A small version of the repeated-seed coverage study (``benchmarks/bayes_coverage.py``).

Each seed simulates data from a known left-right and a known ergodic HMM, samples the
posterior and checks every free true parameter against its 94% interval. A calibrated
sampler gives Binomial(n, 0.94) hits over n checks; the pooled count of each case must reach
that distribution's 0.1% quantile (checks within a run are correlated, so this is lenient
rather than exact; the seeds are fixed, so the outcome itself is deterministic). The full
study (20 seeds per case, per-parameter bounds) is the benchmark.
"""

from __future__ import annotations

import numpy as np
import pytest

from bayes_intent.hmm import GaussianHMM
from benchmarks.bayes_coverage import (
    CASES,
    binomial_floor,
    free_truth,
    run_case,
    simulate,
    summarize,
)

N_SEEDS = 2


def test_free_truth_follows_the_ordering_of_the_ergodic_model():
    case = CASES["ergodic"]
    truth = free_truth(case)
    # states ordered by the first feature's mean: the truth is already in that order
    assert truth["means[0,0]"][2] < truth["means[1,0]"][2]
    assert truth["transmat[0,1]"] == ("transmat", (0, 1), 0.1)
    assert truth["startprob[0]"] == ("startprob", (0,), 0.6)
    # a permuted copy of the same HMM maps back to the same free parameters
    order = [1, 0]
    swapped = type(case)(
        name="swapped",
        topology="ergodic",
        startprob=case.startprob[order],
        transmat=case.transmat[np.ix_(order, order)],
        means=case.means[order],
        covars=case.covars[order],
        n_sequences=1,
        length=10,
    )
    assert {k: v[2] for k, v in free_truth(swapped).items()} == {k: v[2] for k, v in truth.items()}
    # left-right: no free start entry, one free exit per transient state
    lr = free_truth(CASES["left-right"])
    assert [k for k in lr if not k.startswith(("means", "covars"))] == [
        "transmat[0,1]",
        "transmat[1,2]",
    ]


def test_simulation_is_reproducible_and_follows_the_truth():
    case = CASES["left-right"]
    a, b = simulate(case, 3), simulate(case, 3)
    assert len(a) == case.n_sequences and a[0].shape == (case.length, 1)
    np.testing.assert_array_equal(np.concatenate(a), np.concatenate(b))
    assert not np.array_equal(a[0], simulate(case, 4)[0])
    # second oracle: the data score better under the truth than under a shifted model
    truth = case.truth()
    off = GaussianHMM.from_params(
        case.startprob, case.transmat, means=case.means + 1.0, covars=case.covars
    )
    assert truth.score_sequences(a).sum() > off.score_sequences(a).sum()


def test_binomial_floor():
    # P(X < floor) <= level < P(X <= floor) for X ~ Binomial(n, 0.94)
    from scipy import stats

    for n in (3, 4, 20, 160):
        f = binomial_floor(n)
        assert stats.binom.cdf(f - 1, n, 0.94) <= 0.01 < stats.binom.cdf(f, n, 0.94)
    assert binomial_floor(20) == 16


@pytest.fixture(scope="module")
def small_study():
    # two seeds per case keep this near 30 s: each fit compiles its own model. 400 draws per
    # chain: with 200, the folded (tail) R-hat of a well-mixed parameter (bulk ESS 1,000)
    # reached 1.06 from chain spreads of 0.14 and 0.17 alone
    return {
        name: [
            run_case(CASES[name], seed, draws=400, tune=200, chains=2, cores=1)
            for seed in range(N_SEEDS)
        ]
        for name in CASES
    }


@pytest.mark.parametrize("name", list(CASES))
def test_small_coverage_study(small_study, name):
    runs = small_study[name]
    assert set(runs[0]["hits"]) == set(free_truth(CASES[name]))
    s = summarize(runs, level=0.001)
    assert s["pooled"]["total"] == N_SEEDS * len(runs[0]["hits"])
    assert s["pooled"]["passed"], s["pooled"]
    # every interval brackets a finite, ordered range
    for r in runs:
        for lo, hi, _ in r["intervals"].values():
            assert np.isfinite(lo) and lo <= hi
    # short 2-chain runs: R-hat is noisy, so 1.05 here (1.01 in the full study)
    assert s["rhat_max"] <= 1.05, s["rhat_max"]
    assert s["divergences"] == 0
    assert s["ess_bulk_min"] > 100
