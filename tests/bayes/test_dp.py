"""DP mixture: collapsed Gibbs conditionals, exact enumeration, recovery, summaries, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats
from scipy.special import gammaln, multigammaln
from sklearn.metrics import adjusted_rand_score

from bayes_intent.bayes import GammaPrior, _arviz, dp_mixture, make_prior
from bayes_intent.bayes._dp_kernels import KNOWN, NIG, NIW, predictive_logpdf
from bayes_intent.bayes.decompose import (
    cluster_count_pmf,
    coassignment,
    decompose_task,
    n_clusters,
    peaks_baseline,
    point_partition,
)
from bayes_intent.exceptions import ConvergenceWarning

# --- closed-form marginal likelihoods (independent of the kernel's predictive formulas) ------


def _log_marginal_known(Xs, s0, sigma):
    """log p(x_S) with mu ~ N(0, s0), x | mu ~ N(mu, sigma): one big Gaussian on vec(x_S)."""
    m, d = Xs.shape
    if m == 0:
        return 0.0
    cov = np.kron(np.eye(m), sigma) + np.kron(np.ones((m, m)), s0)
    return stats.multivariate_normal(np.zeros(m * d), cov).logpdf(Xs.ravel())


def _log_marginal_niw(Xs, kappa0, nu0, psi0):
    """Normal-inverse-Wishart evidence with prior mean 0 (Murphy 2007, eq. 266)."""
    m, d = Xs.shape
    if m == 0:
        return 0.0
    kn, nun = kappa0 + m, nu0 + m
    xbar = Xs.mean(0)
    S = (Xs - xbar).T @ (Xs - xbar)
    psin = psi0 + S + kappa0 * m / kn * np.outer(xbar, xbar)
    return (
        -0.5 * m * d * math.log(math.pi)
        + multigammaln(nun / 2, d)
        - multigammaln(nu0 / 2, d)
        + 0.5 * nu0 * np.linalg.slogdet(psi0)[1]
        - 0.5 * nun * np.linalg.slogdet(psin)[1]
        + 0.5 * d * (math.log(kappa0) - math.log(kn))
    )


def _log_marginal_nig(Xs, kappa0, a0, b0):
    m, d = Xs.shape
    if m == 0:
        return 0.0
    total = 0.0
    for j in range(d):
        x = Xs[:, j]
        kn, an = kappa0 + m, a0 + m / 2
        bn = b0[j] + 0.5 * (np.sum(x**2) - x.sum() ** 2 / kn)
        total += (
            gammaln(an)
            - gammaln(a0)
            + a0 * math.log(b0[j])
            - an * math.log(bn)
            + 0.5 * (math.log(kappa0) - math.log(kn))
            - 0.5 * m * math.log(2 * math.pi)
        )
    return total


@pytest.mark.parametrize("m", [0, 1, 4])
def test_known_noise_predictive_matches_evidence_ratio(m):
    rng = np.random.default_rng(0)
    d = 2
    s0 = np.array([[2.0, 0.3], [0.3, 1.0]])
    sigma = np.array([[0.5, -0.1], [-0.1, 0.4]])
    Xs, x = rng.normal(size=(m, d)), rng.normal(size=d)
    got = predictive_logpdf(
        x, Xs, KNOWN, np.linalg.inv(s0), np.linalg.inv(sigma), sigma, np.ones(d), 1.0, 4.0, 1.5
    )
    want = _log_marginal_known(np.vstack([Xs, x]), s0, sigma) - _log_marginal_known(Xs, s0, sigma)
    assert got == pytest.approx(want, abs=1e-10)
    if m == 0:  # second oracle: prior predictive N(0, s0 + sigma)
        assert got == pytest.approx(stats.multivariate_normal(np.zeros(d), s0 + sigma).logpdf(x))


@pytest.mark.parametrize("m", [0, 1, 5])
def test_niw_predictive_matches_evidence_ratio_and_student_t(m):
    rng = np.random.default_rng(1)
    d, kappa0, nu0 = 3, 0.3, 5.5
    psi0 = np.array([[1.0, 0.2, 0.0], [0.2, 2.0, 0.3], [0.0, 0.3, 0.5]])
    Xs, x = rng.normal(size=(m, d)), rng.normal(size=d)
    got = predictive_logpdf(x, Xs, NIW, np.eye(d), np.eye(d), psi0, np.ones(d), kappa0, nu0, 1.5)
    want = _log_marginal_niw(np.vstack([Xs, x]), kappa0, nu0, psi0) - _log_marginal_niw(
        Xs, kappa0, nu0, psi0
    )
    assert got == pytest.approx(want, abs=1e-10)
    kn, nun = kappa0 + m, nu0 + m
    mn = Xs.sum(0) / kn
    psin = psi0 + Xs.T @ Xs - kn * np.outer(mn, mn)
    df = nun - d + 1
    t = stats.multivariate_t(mn, psin * (kn + 1) / (kn * df), df=df)
    assert got == pytest.approx(t.logpdf(x), abs=1e-10)


@pytest.mark.parametrize("m", [0, 3])
def test_nig_predictive_matches_evidence_ratio_and_student_t(m):
    rng = np.random.default_rng(2)
    d, kappa0, a0, b0 = 2, 0.5, 2.0, np.array([0.7, 1.3])
    Xs, x = rng.normal(size=(m, d)), rng.normal(size=d)
    got = predictive_logpdf(x, Xs, NIG, np.eye(d), np.eye(d), np.eye(d), b0, kappa0, 4.0, a0)
    want = _log_marginal_nig(np.vstack([Xs, x]), kappa0, a0, b0) - _log_marginal_nig(
        Xs, kappa0, a0, b0
    )
    assert got == pytest.approx(want, abs=1e-10)
    kn, an = kappa0 + m, a0 + m / 2
    mn = Xs.sum(0) / kn
    bn = b0 + 0.5 * (np.sum(Xs**2, 0) - Xs.sum(0) ** 2 / kn)
    want_t = stats.t(2 * an, mn, np.sqrt(bn * (kn + 1) / (an * kn))).logpdf(x).sum()
    assert got == pytest.approx(want_t, abs=1e-10)


# --- exact posterior over the number of clusters by enumerating partitions --------------------


def _partitions(n):
    """All set partitions of range(n) as restricted growth strings."""

    def rec(i, labels, k):
        if i == n:
            yield list(labels)
            return
        for j in range(k + 1):
            labels.append(j)
            yield from rec(i + 1, labels, max(k, j + 1))
            labels.pop()

    yield from rec(0, [], 0)


def _exact_k_pmf(X, alpha_grid, alpha_weights, s0, sigma):
    n = X.shape[0]
    pmf = np.zeros(n + 1)
    parts = list(_partitions(n))
    log_lik = []
    sizes = []
    for labels in parts:
        labels = np.array(labels)
        k = labels.max() + 1
        ll = sum(_log_marginal_known(X[labels == j], s0, sigma) for j in range(k))
        counts = np.bincount(labels)
        log_lik.append(ll + gammaln(counts).sum())
        sizes.append(k)
    log_lik, sizes = np.array(log_lik), np.array(sizes)
    for alpha, w in zip(alpha_grid, alpha_weights, strict=False):
        # Ewens / CRP prior times the evidence, marginal p(x | alpha) kept for the mixture
        lp = log_lik + sizes * np.log(alpha) + gammaln(alpha) - gammaln(alpha + n)
        top = lp.max()
        post = np.exp(lp - top)
        evidence = np.exp(top) * post.sum()
        pmf += w * evidence * np.bincount(sizes, weights=post / post.sum(), minlength=n + 1)
    return pmf / pmf.sum()


def _check_pmf(idata, exact):
    n_occ = np.asarray(idata.posterior["n_occupied"])
    for k in range(1, exact.size):
        ind = (n_occ == k).astype(float)
        p = ind.mean()
        if exact[k] < 1e-3 and p < 1e-3:
            continue
        tree = _arviz.to_datatree({"posterior": {"ind": ind}})
        ess = float(_arviz.ess(tree)["ind"])
        tol = 4.5 * math.sqrt(max(exact[k] * (1 - exact[k]), 1e-4) / ess)
        assert abs(p - exact[k]) < tol, (k, p, exact[k], tol)


X_TINY = np.array([-2.1, -1.6, -1.9, 0.2, 1.8, 2.3, 2.0])[:, None]


def test_gibbs_matches_enumeration_fixed_alpha():
    s0, sigma = np.array([[4.0]]), np.array([[0.25]])
    exact = _exact_k_pmf(X_TINY, [0.8], [1.0], s0, sigma)
    idata = dp_mixture(
        X_TINY,
        alpha=0.8,
        truncation=10,
        base_mean=[0.0],
        base_cov=s0,
        obs_cov=sigma,
        draws=2500,
        tune=100,
        chains=4,
        random_state=3,
    )
    assert exact[2:5].sum() > 0.5  # non-trivial posterior over K
    _check_pmf(idata, exact)
    assert "covs" not in idata.posterior and "alpha" not in idata.posterior


def test_gibbs_matches_enumeration_gamma_alpha():
    s0, sigma = np.array([[4.0]]), np.array([[0.25]])
    prior = GammaPrior(2.0, 2.0)
    # p(K | x) = ∫ p(K | x, alpha) p(alpha | x) d alpha, on a fine grid of alpha
    grid = np.linspace(1e-3, 8.0, 1500)
    w = stats.gamma(prior.shape, scale=1 / prior.rate).pdf(grid)
    exact = _exact_k_pmf(X_TINY, grid, w / w.sum(), s0, sigma)
    idata = dp_mixture(
        X_TINY,
        alpha=(2.0, 2.0),
        truncation=10,
        base_mean=[0.0],
        base_cov=s0,
        obs_cov=sigma,
        draws=2500,
        tune=100,
        chains=4,
        random_state=4,
    )
    _check_pmf(idata, exact)
    assert idata.posterior["alpha"].shape == (4, 2500)


def test_nuts_stick_breaking_matches_enumeration():
    s0, sigma = np.array([[4.0]]), np.array([[0.25]])
    exact = _exact_k_pmf(X_TINY, [0.8], [1.0], s0, sigma)
    # the C backend compiles this small graph faster than numba mode
    idata = dp_mixture(
        X_TINY,
        alpha=0.8,
        truncation=10,
        base_mean=[0.0],
        base_cov=s0,
        obs_cov=sigma,
        sampler="nuts",
        draws=1000,
        tune=1000,
        chains=2,
        random_state=3,
        compile_kwargs={},
    )
    assert idata.attrs["sampler"] == "nuts"
    assert int(idata["sample_stats"]["diverging"].sum()) == 0
    _check_pmf(idata, exact)


def test_nuts_rejects_full_covariance():
    with pytest.raises(NotImplementedError, match="supports known noise"):
        dp_mixture(X_TINY, sampler="nuts", draws=5, tune=5, chains=1)


def _three_blobs(rng, n_per=120, spread=0.2, corr=0.5):
    centers = np.array([[0.0, 0.0], [3.0, 3.0], [0.0, 3.0]])
    cov = spread * np.array([[1.0, corr], [corr, 1.0]])
    X = np.concatenate([rng.multivariate_normal(c, cov, n_per) for c in centers])
    return X, np.repeat(np.arange(3), n_per)


@pytest.mark.parametrize("covariance_type", ["full", "diag"])
def test_recovers_three_clusters(covariance_type):
    # diagonal covariances cannot fit correlated clusters (they split them): give them none
    corr = 0.5 if covariance_type == "full" else 0.0
    X, truth = _three_blobs(np.random.default_rng(5), corr=corr)
    idata = dp_mixture(
        X,
        covariance_type=covariance_type,
        draws=300,
        tune=100,
        chains=4,
        random_state=6,
        min_size=0.05,
    )
    pmf = cluster_count_pmf(idata, "n_occupied_min")
    # plain DP posteriors keep small extra clusters; K = 3 must still be the clear mode
    assert np.argmax(pmf) == 3 and pmf[3] > 0.6
    assert cluster_count_pmf(idata)[:3].sum() == 0.0
    rh = _arviz.rhat(idata, ["n_occupied"])["n_occupied"]
    assert np.isnan(rh) or float(rh) <= 1.05
    labels = point_partition(idata)
    assert adjusted_rand_score(truth, labels) > 0.95
    co = coassignment(idata)
    assert co.shape == (360, 360) and np.allclose(np.diag(co), 1.0)
    same = truth[:, None] == truth[None, :]
    assert np.median(co[same]) > 0.9 and co[~same].mean() < 0.01
    # weights sum to one; the largest three components hold nearly all the mass
    w = np.asarray(idata.posterior["weights"])
    assert np.allclose(w.sum(-1), 1.0)
    assert w[..., :3].sum(-1).mean() > 0.95
    means = np.asarray(idata.posterior["means"])[..., :3, :].reshape(-1, 3, 2)
    # label-invariant: sort the three largest components of every draw by location
    key = np.sort(means[..., 0] + 10 * means[..., 1], axis=1)
    np.testing.assert_allclose(np.median(key, axis=0), [0.0, 30.0, 33.0], atol=1.0)
    expected_cov_dims = ("chain", "draw", "component", "feature")
    assert idata.posterior["covs"].dims[:4] == expected_cov_dims


def test_chains_reproducible_and_executor():
    from concurrent.futures import ThreadPoolExecutor

    X, _ = _three_blobs(np.random.default_rng(7), n_per=30)
    a = dp_mixture(X, draws=20, tune=5, chains=2, random_state=11)
    with ThreadPoolExecutor(2) as ex:
        b = dp_mixture(X, draws=20, tune=5, chains=2, random_state=11, executor=ex)
    np.testing.assert_array_equal(a.posterior["assignments"], b.posterior["assignments"])
    c = dp_mixture(X, draws=20, tune=5, chains=2, random_state=12)
    assert not np.array_equal(a.posterior["means"], c.posterior["means"])


def test_random_seed_is_a_deprecated_alias_and_a_generator_seeds():
    X = np.random.default_rng(1).normal(size=(30, 1))
    a = dp_mixture(X, draws=10, tune=2, chains=2, random_state=11)
    with pytest.warns(FutureWarning, match="`random_seed` of dp_mixture is renamed `random_state`"):
        b = dp_mixture(X, draws=10, tune=2, chains=2, random_seed=11)
    np.testing.assert_array_equal(a.posterior["n_occupied"], b.posterior["n_occupied"])
    seed = int(np.random.default_rng(5).integers(2**63))
    c = dp_mixture(X, draws=10, tune=2, chains=2, random_state=np.random.default_rng(5))
    d = dp_mixture(X, draws=10, tune=2, chains=2, random_state=np.random.SeedSequence(seed))
    np.testing.assert_array_equal(c.posterior["means"], d.posterior["means"])
    # a list of recordings is pooled: the same posterior as the concatenated rows
    e = dp_mixture([X[:10], X[10:]], draws=10, tune=2, chains=2, random_state=11)
    np.testing.assert_array_equal(a.posterior["means"], e.posterior["means"])


def test_truncation_warning():
    X = np.linspace(0, 100, 30)[:, None]
    with pytest.warns(ConvergenceWarning, match="raise `truncation`"):
        dp_mixture(
            X, truncation=2, obs_cov=0.01, base_cov=1e4, draws=5, tune=0, chains=1, random_state=0
        )


def test_n_clusters_counts_the_large_clusters_of_the_partition():
    X, truth = _three_blobs(np.random.default_rng(3), n_per=60)
    idata = dp_mixture(X, draws=100, tune=50, chains=2, random_state=4)
    labels = point_partition(idata)
    assert n_clusters(idata) == 3 == np.unique(truth).size
    # min_size=1 counts every cluster of the partition, one above all rows counts none
    assert n_clusters(idata, min_size=1) == np.unique(labels).size
    assert n_clusters(idata, min_size=X.shape[0] + 1) == 0
    with pytest.raises(ValueError, match="`min_size` must be a fraction"):
        n_clusters(idata, min_size=-1.0)
    bare = dp_mixture(X, draws=5, tune=0, chains=1, store_assignments=False)
    with pytest.raises(ValueError, match="run dp_mixture with store_assignments=True"):
        n_clusters(bare)


def test_peaks_baseline_fails_where_multivariate_dp_succeeds():
    # three clusters on three corners of a square: each feature shows only two peaks
    X, _ = _three_blobs(np.random.default_rng(8), n_per=80, spread=0.1)
    peaks = peaks_baseline(X, draws=150, tune=50, chains=2, random_state=9)
    assert peaks.n_peaks.tolist() == [2, 2]
    assert peaks.n_states == 2
    idata = dp_mixture(X, draws=150, tune=50, chains=2, random_state=9)
    assert np.argmax(cluster_count_pmf(idata, "n_occupied_min")) == 3


def test_decompose_task_proposes_left_right_states():
    from bayes_intent.hmm import GaussianHMM

    truth = GaussianHMM.from_params(
        [1.0, 0.0, 0.0],
        [[0.95, 0.05, 0.0], [0.0, 0.95, 0.05], [0.0, 0.0, 1.0]],
        means=[[0.0, 0.0], [4.0, 1.0], [8.0, -1.0]],
        covars=[[0.3, 0.3]] * 3,
    )
    seqs = [truth.sample(80, random_state=i)[0] for i in range(4)]
    dec = decompose_task(seqs, draws=150, tune=50, chains=2, random_state=1)
    assert dec.n_states == 3
    np.testing.assert_allclose(dec.means, [[0, 0], [4, 1], [8, -1]], atol=0.3)
    assert np.allclose(dec.transmat.sum(1), 1.0) and dec.startprob[0] > 0.9
    assert dec.transmat[2, 0] == 0.0  # never-seen moves stay structural zeros
    model = dec.to_hmm()
    assert model.means_.shape == (3, 2)
    assert np.isfinite(model.score(np.concatenate(seqs), [80] * 4))


def _dwell_path(rng, n_seq=4, dwell=40, ramp=15):
    """Reaches that slow down at three places and move smoothly between them."""
    stops = np.array([[0.0, 0.0], [4.0, 1.0], [8.0, -1.0]])
    seqs, truth = [], []
    for _ in range(n_seq):
        parts, lab = [], []
        for k, stop in enumerate(stops):
            parts.append(np.repeat(stop[None], dwell, axis=0))
            lab += [k] * dwell
            if k + 1 < len(stops):
                w = np.linspace(0, 1, ramp + 2)[1:-1, None]
                parts.append(stop + w * (stops[k + 1] - stop))
                lab += [-1] * ramp  # moving: belongs to neither stop
        x = np.concatenate(parts)
        seqs.append(x + rng.normal(0.0, 0.3, x.shape))
        truth.append(np.array(lab))
    return seqs, truth


def test_decompose_task_per_feature_counts_the_stops_of_a_path():
    seqs, truth = _dwell_path(np.random.default_rng(5))
    kw = {"draws": 100, "tune": 50, "chains": 2, "covariance_type": "diag"}
    dec = decompose_task(seqs, method="per-feature", random_state=3, **kw)
    # the same peaks as the per-dimension procedure run on its own with the same seed
    base = peaks_baseline(seqs, random_state=3, **kw)
    assert dec.peaks is not None
    assert dec.peaks.n_peaks.tolist() == base.n_peaks.tolist()
    assert dec.n_states == base.n_states == 3 and dec.feature == 0
    np.testing.assert_allclose(dec.means[:, 0], [0.0, 4.0, 8.0], atol=0.5)
    # every dwelling row is in its stop's state, states numbered in time order
    lab, true = dec.labels, np.concatenate(truth)
    np.testing.assert_array_equal(lab[true >= 0], true[true >= 0])
    assert dec.startprob[0] == 1.0
    assert dec.method == "per-feature" and dec.idata is not None
    model = dec.to_hmm()
    assert np.isfinite(model.score(np.concatenate(seqs), [len(s) for s in seqs]))


def test_decompose_task_method_errors():
    with pytest.raises(ValueError, match="`method` must be one of"):
        decompose_task(np.zeros((5, 1)), method="peaks")
    with pytest.raises(ValueError, match=r"`threshold` must be in \(0, 1\); got 0.0"):
        decompose_task(np.zeros((5, 1)), method="per-feature", threshold=0.0)


def test_make_prior_defaults():
    X = np.random.default_rng(0).normal(size=(50, 2)) * [1.0, 3.0]
    p = make_prior(X)
    assert p.covariance_type == "full" and p.nu0 == 4.0
    np.testing.assert_allclose(p.base_mean, X.mean(0))
    np.testing.assert_allclose(p.psi0, np.diag(X.var(0) / 10))  # E[Sigma] = psi0 / (nu0 - d - 1)
    assert p.kappa0 == pytest.approx(0.1)
    q = make_prior(X, covariance_type="diag")
    np.testing.assert_allclose(q.b0 / (q.a0 - 1), X.var(0) / 10)  # inverse-gamma mean


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"alpha": -1.0}, ValueError, "`alpha` must be a positive number"),
        ({"alpha": (1.0, -2.0)}, ValueError, "GammaPrior `rate` must be a positive"),
        ({"truncation": 1}, ValueError, "`truncation` must be an integer >= 2"),
        ({"draws": 0}, ValueError, "`draws` must be an integer >= 1"),
        ({"sampler": "hmc"}, ValueError, "`sampler` must be 'gibbs' or 'nuts'"),
        ({"min_size": 0}, ValueError, "`min_size` must be a fraction"),
        (
            {"covariance_type": "tied"},
            ValueError,
            r"`covariance_type` must be one of \['diag', 'full'\]",
        ),
        ({"base_mean": [0.0]}, ValueError, "`base_mean` must be a finite vector of length 2"),
        ({"base_cov": np.ones((3, 3))}, ValueError, "`base_cov` must be a scalar, a vector"),
        ({"obs_cov": [[1.0, 2.0], [2.0, 1.0]]}, ValueError, "`obs_cov` must be positive definite"),
        (
            {"obs_cov": [[1.0, 0.5], [0.0, 1.0]]},
            ValueError,
            "`obs_cov` must be finite and symmetric",
        ),
        ({"prior_df": 0.5}, ValueError, "`prior_df` must be a finite number > n_features - 1"),
        (
            {"covariance_type": "diag", "prior_df": -1.0},
            ValueError,
            "`prior_df` must be a positive",
        ),
        ({"random_state": "x"}, TypeError, "`random_state` must be None"),
        ({"target_accept": 0.9}, TypeError, "need sampler=.nuts."),
        ({"split_merge_moves": -1}, ValueError, "`split_merge_moves` must be an integer >= 0"),
    ],
)
def test_dp_mixture_errors(kwargs, exc, match):
    X = np.random.default_rng(0).normal(size=(10, 2))
    with pytest.raises(exc, match=match):
        dp_mixture(X, draws=kwargs.pop("draws", 2), tune=0, chains=1, **kwargs)


def test_input_errors():
    with pytest.raises(ValueError, match="must be 2-D"):
        dp_mixture(np.zeros(5))
    with pytest.raises(ValueError, match="NaN or infinite"):
        dp_mixture(np.array([[0.0], [np.nan]]))
    idata = dp_mixture(
        np.zeros((5, 1)) + np.arange(5)[:, None],
        draws=2,
        tune=0,
        chains=1,
        store_assignments=False,
        random_state=0,
    )
    with pytest.raises(ValueError, match="store_assignments=True"):
        coassignment(idata)
    with pytest.raises(TypeError, match="must be the xarray.DataTree returned by dp_mixture"):
        coassignment(np.zeros(3))
    with pytest.raises(ValueError, match="`var` must be 'n_occupied' or 'n_occupied_min'"):
        cluster_count_pmf(idata, "k")
    with pytest.raises(ValueError, match="`max_draws` must be an integer >= 1"):
        point_partition(idata, max_draws=0)
    with pytest.raises(ValueError, match="`threshold` must be in"):
        peaks_baseline(np.zeros((5, 1)), threshold=2.0)
    with pytest.raises(ValueError, match="`var_floor` must be positive"):
        decompose_task(np.zeros((5, 1)), var_floor=0.0)
    with pytest.raises(ValueError, match=r"`covariance_type` must be one of \['diag', 'full'\]"):
        decompose_task(np.zeros((5, 1)), covariance_type="x")


def test_inplace_cholesky_matches_numpy():
    from bayes_intent.bayes._dp_kernels import _cholesky_lower

    rng = np.random.default_rng(11)
    for d in range(1, 7):
        B = rng.normal(size=(d, d + 2))
        S = B @ B.T + 0.1 * np.eye(d)
        work = np.tril(S) + np.triu(rng.normal(size=(d, d)), 1)  # upper garbage is ignored
        _cholesky_lower(work)
        np.testing.assert_allclose(work, np.linalg.cholesky(S), rtol=1e-12, atol=1e-14)
    with pytest.raises(np.linalg.LinAlgError):
        _cholesky_lower(np.array([[1.0, 0.0], [2.0, 1.0]]))


# --- split-merge moves alone (no Gibbs sweep) against the exact partition posterior --------


def _exact_k_pmf_single(X, alpha, log_marginal):
    """p(K | x) for a fixed alpha by enumerating every partition of the rows of ``X``."""
    n = X.shape[0]
    lp, sizes = [], []
    for labels in _partitions(n):
        labels = np.array(labels)
        k = labels.max() + 1
        ll = sum(log_marginal(X[labels == j]) for j in range(k))
        lp.append(ll + gammaln(np.bincount(labels)).sum() + k * np.log(alpha))
        sizes.append(k)
    lp = np.array(lp)
    w = np.exp(lp - lp.max())
    return np.bincount(sizes, weights=w / w.sum(), minlength=n + 1)


def _split_merge_chains(Xc, prior, alpha, n_slots, chains, moves, seed):
    """K after every proposal of split-merge-only chains, randomness from one Generator."""
    from bayes_intent.bayes._dp_kernels import split_merge

    n = Xc.shape[0]
    rng = np.random.default_rng(seed)
    args = prior.kernel_args()
    out = np.zeros((chains, moves), dtype=np.int64)
    accepted = 0
    for c in range(chains):
        z = np.zeros(n, dtype=np.int64)
        for t in range(moves):
            accepted += split_merge(
                Xc, z, n_slots, prior.family, *args, alpha, rng.random((1, 2 * n + 1))
            )
            out[c, t] = np.count_nonzero(np.bincount(z))
    return out, accepted


@pytest.mark.parametrize("family", ["known", "niw"])
def test_split_merge_alone_matches_enumeration(family):
    # split-merge moves alone are irreducible over partitions; this checks their MH ratio
    if family == "known":
        X = X_TINY
        s0, sigma = np.array([[4.0]]), np.array([[0.25]])
        prior = make_prior(X, base_mean=[0.0], base_cov=s0, obs_cov=sigma)
        assert prior.family == KNOWN

        def log_marginal(Xs):
            return _log_marginal_known(Xs, s0, sigma)
    else:
        X = np.array([[-1.5, -1.0], [-1.2, -1.4], [-1.7, -1.1], [1.3, 1.0], [1.0, 1.6], [0.1, 0.2]])
        # a broad component covariance spreads p(K | x) over 2-4 clusters
        prior = make_prior(X, base_mean=[0.0, 0.0], base_cov=2.0, component_cov=0.5)
        assert prior.family == NIW

        def log_marginal(Xs):
            return _log_marginal_niw(Xs, prior.kappa0, prior.nu0, prior.psi0)

    alpha = 0.8
    exact = _exact_k_pmf_single(X, alpha, log_marginal)
    assert exact[2:5].sum() > 0.5
    Xc = np.ascontiguousarray(X - prior.base_mean)
    ks, accepted = _split_merge_chains(Xc, prior, alpha, 10, chains=4, moves=4000, seed=21)
    assert accepted > 400  # the chains move
    _check_pmf(_arviz.to_datatree({"posterior": {"n_occupied": ks}}), exact)


def test_split_merge_uniforms_determine_the_moves():
    from bayes_intent.bayes._dp_kernels import split_merge

    prior = make_prior(X_TINY, base_mean=[0.0], base_cov=4.0, obs_cov=0.25)
    args = prior.kernel_args()
    u = np.random.default_rng(5).random((50, 2 * 7 + 1))
    runs = []
    for _ in range(2):
        z = np.zeros(7, dtype=np.int64)
        acc = split_merge(X_TINY, z, 10, prior.family, *args, 0.8, u)
        runs.append((acc, z.copy()))
    assert runs[0][0] == runs[1][0] > 0
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    # too few order/allocation variates for the 5 other rows: every proposal is skipped
    z = np.zeros(7, dtype=np.int64)
    assert split_merge(X_TINY, z, 10, prior.family, *args, 0.8, u[:, :9]) == 0
    assert np.all(z == 0)
