"""KL feature selection: closed form against formulas and Monte Carlo, rankings that must hold."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from bayes_intent.features import gaussian_kl, select_by_kl, symmetric_kl

SEED = 20261218


@pytest.mark.parametrize(("m1", "s1", "m2", "s2"), [(0.0, 1.0, 1.0, 1.0), (0.3, 0.5, -1.2, 2.0)])
def test_one_dimensional_kl_is_the_textbook_formula(m1, s1, m2, s2):
    want = np.log(s2 / s1) + (s1**2 + (m1 - m2) ** 2) / (2 * s2**2) - 0.5
    assert gaussian_kl([m1], [[s1**2]], [m2], [[s2**2]]) == pytest.approx(want, rel=1e-12)


def test_multivariate_kl_matches_monte_carlo():
    rng = np.random.default_rng(SEED)
    mp, mq = np.array([0.0, 1.0, -0.5]), np.array([0.5, 0.0, 0.5])
    a, b = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    sp, sq = a @ a.T + np.eye(3), b @ b.T + np.eye(3)
    x = rng.multivariate_normal(mp, sp, size=200_000)
    terms = multivariate_normal(mp, sp).logpdf(x) - multivariate_normal(mq, sq).logpdf(x)
    se = terms.std() / np.sqrt(terms.size)
    assert abs(gaussian_kl(mp, sp, mq, sq) - terms.mean()) < 4 * se
    assert symmetric_kl(mp, sp, mq, sq) == pytest.approx(
        gaussian_kl(mp, sp, mq, sq) + gaussian_kl(mq, sq, mp, sp)
    )


def test_between_class_divergence_is_the_fitted_gaussians_kl():
    rng = np.random.default_rng(SEED)
    y = np.repeat([0, 1], 300)
    X = rng.normal(np.c_[2.0 * y, -y], [1.0, 0.5])
    r = select_by_kl(X, y, max_size=2)
    i = r.subsets.index(("x0", "x1"))
    fit = [(X[y == c].mean(0), np.cov(X[y == c], rowvar=False, bias=True)) for c in (0, 1)]
    assert r.divergence[i] == pytest.approx(symmetric_kl(*fit[0], *fit[1]), rel=1e-4)
    # the population value: (mean gap)^T Sigma^-1 (mean gap) for equal covariances
    assert r.divergence[i] == pytest.approx(2.0**2 / 1.0 + 1.0**2 / 0.25, rel=0.15)


def test_penalty_demotes_a_feature_that_varies_across_operators():
    # x0 separates the classes the same way for every operator; x1 separates them more
    # on average, but each operator's class mean is shifted differently; x2 is noise
    rng = np.random.default_rng(SEED)
    rows = []
    for op, shift in enumerate([-1.5, -0.5, 0.5, 1.5]):
        for c in (0, 1):
            x0 = rng.normal(1.0 * c, 0.5, 100)
            x1 = rng.normal(3.0 * c + shift, 0.3, 100)
            x2 = rng.normal(0.0, 1.0, 100)
            rows.append(np.c_[x0, x1, x2, np.full(100, c), np.full(100, op)])
    data = np.concatenate(rows)
    X, y, g = data[:, :3], data[:, 3], data[:, 4]
    names = ["steady", "operator_dependent", "noise"]
    plain = select_by_kl(X, y, feature_names=names, max_size=1)
    assert plain.subsets[0] == ("operator_dependent",)
    ranked = select_by_kl(X, y, g, feature_names=names, max_size=1)
    assert ranked.subsets[0] == ("steady",)
    assert ranked.subsets[-1] == ("operator_dependent",)
    assert ranked.variability[0] < 0.1 < ranked.variability[-1]
    assert ranked.best(1) == ("steady",)


def test_bad_input():
    X, y = np.zeros((4, 2)), np.array([0, 0, 1, 1])
    with pytest.raises(ValueError, match="`y` must hold at least two classes"):
        select_by_kl(X, np.zeros(4))
    with pytest.raises(ValueError, match=r"`y` must have one class per sample of `X` \(4\)"):
        select_by_kl(X, y[:3])
    with pytest.raises(ValueError, match=r"`groups` must have one group per sample of `X` \(4\)"):
        select_by_kl(X, y, [0, 1])
    with pytest.raises(ValueError, match="`feature_names` must name the 2 features"):
        select_by_kl(X, y, feature_names=["a"])
    with pytest.raises(ValueError, match="`X` must be finite"):
        select_by_kl(np.full((4, 2), np.nan), y)
    with pytest.raises(ValueError, match="`X` must be 2-D"):
        select_by_kl(np.zeros(4), y)
    with pytest.raises(ValueError, match="`penalty` must be a finite number >= 0"):
        select_by_kl(X, y, penalty=-1.0)
    with pytest.raises(ValueError, match="`y` must have >= 2 samples of every class"):
        select_by_kl(np.zeros((3, 2)), [0, 0, 1])
    with pytest.raises(ValueError, match="`size` must be a set size that was ranked"):
        select_by_kl(np.random.default_rng(0).normal(size=(4, 2)), y, max_size=1).best(2)
