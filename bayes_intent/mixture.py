"""Gaussian mixture models whose number of components is learned from the data.

`GaussianMixture` fits a mixture of Gaussians (full or diagonal covariances) and, by
default, chooses the number of components with the minimum-message-length (MML) algorithm
of Figueiredo and Jain (2002): start from more components than needed, fit them one at a
time (component-wise EM), annihilate every component whose posterior support cannot pay for
its parameters, and keep the configuration with the shortest message length on the way down
to ``min_components``. ``method="bic"`` instead fits every count with EM and keeps the
smallest Bayesian information criterion; an integer ``n_components`` fixes the count (plain
EM). The numerics live in `bayes_intent._mixture_em`.
"""

from __future__ import annotations

import numbers
import warnings
from typing import Any, Self

import numpy as np

from bayes_intent import _mixture_em as mx
from bayes_intent._estimator import Estimator, json_params
from bayes_intent._io import BundleError
from bayes_intent._registry import register
from bayes_intent._validation import check_positive_int, check_random_state, check_sequences
from bayes_intent.exceptions import ConvergenceWarning
from bayes_intent.hmm.emissions import gaussian_bank as g
from bayes_intent.hmm.emissions.base import logsumexp
from bayes_intent.hmm.initialization import kmeans_assignments

__all__ = ["GaussianMixture"]

SCHEMA_VERSION = 1
METHODS = ("mml", "bic")


def _check_positive_number(value: Any, name: str, example: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"`{name}` must be a positive number; got {value!r}")
    number = float(value)
    if not np.isfinite(number) or number <= 0:
        raise ValueError(f"`{name}` must be a positive finite number; got {value!r}. {example}")
    return number


@register("GaussianMixture")
class GaussianMixture(Estimator):
    """Mixture of Gaussians with the number of components chosen by MML or BIC.

    Parameters
    ----------
    n_components : "auto" or int, default="auto"
        "auto" chooses the count with ``method``; an integer fixes it (plain EM from a
        k-means start, or from the ``*_init`` arrays).
    max_components : int, default=50
        "auto": the over-estimated starting count of MML (``k_max``), or the largest count
        BIC tries. Capped at the number of samples.
    min_components : int, default=1
        "auto": the smallest count considered (``k_min``). MML stops removing the least
        probable component there; components that lose their support are annihilated
        whatever the count, so MML may end below it.
    covariance_type : {"full", "diag"}, default="full"
    method : {"mml", "bic"}, default="mml"
        How "auto" chooses the count: Figueiredo and Jain's minimum message length, or
        the smallest BIC over EM fits of every count from ``min_components`` to
        ``max_components``.
    reg_covar : float, default=1e-3
        Covariance floor, relative: after every update each covariance gets
        ``reg_covar * var(X[:, j])`` added to its diagonal entry ``j`` (``reg_covar`` for a
        constant feature). This keeps components that collapse onto a few points, or that
        are constant in some feature (the position increments of an arm at rest are exactly
        zero), non-singular whatever the units of the features. It matters for MML: the
        message length charges little for a component of small weight, so with a much
        smaller floor (1e-6) tight components on three or four points pay for themselves
        (two separated blobs of 300 points gave three components for 3 of 4 seeds; 1e-3,
        the relative variance floor of the HMM emissions too, gave two for all). scikit-learn
        adds an absolute ``reg_covar`` (default 1e-6) instead; on data of unit variance the
        two are the same.
    tol : float, default=1e-5
        EM stops when the mean log-likelihood per sample changes by less than ``tol``; MML
        moves to the next count when a sweep shortens the message length by less than
        ``tol`` nats per sample.
    max_iter : int, default=300
        Most EM iterations per fit, or most component-wise sweeps per count (MML).
    n_init : int, default=1
        Restarts from different random starts; the one with the best criterion (shortest
        message, smallest BIC, or highest likelihood for a fixed count) is kept.
    weights_init, means_init, covariances_init : array-like, optional
        Starting parameters for a fixed ``n_components`` (all three together), of shapes
        (n_components,), (n_components, n_features) and (n_components, n_features) or
        (n_components, n_features, n_features).
    random_state : None, int, SeedSequence or Generator
        Seeds the starting points.

    Attributes
    ----------
    n_components_ : int
        Number of components found.
    weights_ : ndarray of shape (n_components_,)
    means_ : ndarray of shape (n_components_, n_features)
    covariances_ : ndarray of shape (n_components_, n_features) or
        (n_components_, n_features, n_features)
    converged_ : bool
        Every convergence test of the kept fit was met.
    n_iter_ : int
        EM iterations or MML sweeps of the kept fit.
    criterion_ : dict of int to float
        Message length (MML) or BIC of every component count evaluated.
    n_features_in_ : int

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = np.r_[rng.normal(-5, 1, (300, 2)), rng.normal(5, 1, (300, 2))]
    >>> gm = GaussianMixture(max_components=10, random_state=0).fit(X)
    >>> gm.n_components_
    2
    >>> bool(gm.predict(X[:1])[0] != gm.predict(X[-1:])[0])
    True
    """

    def __init__(
        self,
        n_components: int | str = "auto",
        *,
        max_components: int = 50,
        min_components: int = 1,
        covariance_type: str = "full",
        method: str = "mml",
        reg_covar: float = 1e-3,
        tol: float = 1e-5,
        max_iter: int = 300,
        n_init: int = 1,
        weights_init: Any = None,
        means_init: Any = None,
        covariances_init: Any = None,
        random_state: Any = None,
    ) -> None:
        self.n_components = n_components
        self.max_components = max_components
        self.min_components = min_components
        self.covariance_type = covariance_type
        self.method = method
        self.reg_covar = reg_covar
        self.tol = tol
        self.max_iter = max_iter
        self.n_init = n_init
        self.weights_init = weights_init
        self.means_init = means_init
        self.covariances_init = covariances_init
        self.random_state = random_state

    # ------------------------------------------------------------------ parameters
    _fitted_attr = "means_"
    _fit_call = "fit(X)"

    def __repr__(self) -> str:
        args = ", ".join(
            f"{k}={v!r}" for k, v in self.get_params().items() if not k.endswith("_init")
        )
        return f"GaussianMixture({args})"

    def _check_settings(self) -> tuple[int | None, str]:
        nc = self.n_components
        if isinstance(nc, str):
            if nc != "auto":
                raise ValueError(f"`n_components` must be 'auto' or a positive integer; got {nc!r}")
            fixed = None
        elif isinstance(nc, bool) or not isinstance(nc, numbers.Integral):
            raise TypeError(f"`n_components` must be 'auto' or a positive integer; got {nc!r}")
        else:
            fixed = check_positive_int(nc, "n_components")
        kmax = check_positive_int(self.max_components, "max_components")
        kmin = check_positive_int(self.min_components, "min_components")
        if kmin > kmax:
            raise ValueError(
                f"`min_components` ({kmin}) must not exceed `max_components` ({kmax}); lower "
                "the one or raise the other"
            )
        ct = g.check_covariance_type(self.covariance_type)
        if self.method not in METHODS:
            raise ValueError(f"`method` must be one of {list(METHODS)}; got {self.method!r}")
        _check_positive_number(self.reg_covar, "reg_covar", "Use e.g. 1e-6")
        _check_positive_number(self.tol, "tol", "Use e.g. 1e-5")
        check_positive_int(self.max_iter, "max_iter")
        check_positive_int(self.n_init, "n_init")
        inits = ("weights_init", "means_init", "covariances_init")
        given = [getattr(self, n) is not None for n in inits]
        if any(given) and not all(given):
            raise ValueError(
                "`weights_init`, `means_init` and `covariances_init` must be given together; "
                f"got only {[n for n, x in zip(inits, given, strict=True) if x]}"
            )
        if all(given) and fixed is None:
            raise ValueError(
                "`weights_init`, `means_init` and `covariances_init` need an integer "
                "`n_components`; got n_components='auto'"
            )
        return fixed, ct

    def _check_init(self, k: int, d: int, ct: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from bayes_intent.hmm.emissions.base import as_float_array, check_finite, check_shape

        w = as_float_array("weights_init", self.weights_init)
        m = as_float_array("means_init", self.means_init)
        c = as_float_array("covariances_init", self.covariances_init)
        check_shape("weights_init", w, (k,), "(n_components,)")
        check_shape("means_init", m, (k, d), "(n_components, n_features)")
        cshape = (k, d) if ct == "diag" else (k, d, d)
        meaning = "(n_components, n_features" + (")" if ct == "diag" else ", n_features)")
        check_shape("covariances_init", c, cshape, meaning)
        for name, arr in (("weights_init", w), ("means_init", m), ("covariances_init", c)):
            check_finite(name, arr)
        if np.any(w < 0) or abs(w.sum() - 1.0) > 1e-8:
            raise ValueError(
                f"`weights_init` must be non-negative and sum to 1; got {w.tolist()}. Normalize "
                "with w / w.sum()"
            )
        g.validate_covariances(c, ct, lambda i: f"component {i}", name="covariances_init")
        return w, m, c

    def _check_X(self, X: Any, fitting: bool = False) -> np.ndarray:
        n_features = None if fitting else self.n_features_in_
        arr, _ = check_sequences(X, n_features=n_features, name="X")
        return arr

    # ------------------------------------------------------------------ fitting
    def fit(self, X: Any, y: Any = None) -> Self:
        """Estimate the mixture (and, for "auto", its number of components).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : ignored
            Accepted for scikit-learn compatibility.

        Returns
        -------
        self
        """
        fixed, ct = self._check_settings()
        X = self._check_X(X, fitting=True)
        n, d = X.shape
        if fixed is not None and fixed > n:
            raise ValueError(
                f"`n_components` ({fixed}) must not exceed the number of samples ({n}); give "
                "more data or fewer components"
            )
        rng = check_random_state(self.random_state)
        floor = g.global_floor(X, float(self.reg_covar))
        center = X.mean(axis=0)
        Xc = X - center
        best: mx.MixtureFit | None = None
        best_score = np.inf
        for _ in range(int(self.n_init)):
            fit, score = self._fit_once(Xc, center, fixed, ct, floor, rng)
            if best is None or score < best_score:
                best, best_score = fit, score
        assert best is not None
        self.n_features_in_ = d
        self.weights_ = best.weights
        self.means_ = best.means + center
        self.covariances_ = best.covariances
        self.n_components_ = int(best.weights.size)
        self.converged_ = bool(best.converged)
        self.n_iter_ = int(best.n_iter)
        self.criterion_ = dict(best.criterion)
        if not self.converged_:
            warnings.warn(
                f"GaussianMixture did not converge within max_iter={self.max_iter} "
                f"{'sweeps' if fixed is None and self.method == 'mml' else 'iterations'}; "
                "raise `max_iter` or `tol`",
                ConvergenceWarning,
                stacklevel=2,
            )
        return self

    def _fit_once(
        self,
        X: np.ndarray,
        center: np.ndarray,
        fixed: int | None,
        ct: str,
        floor: np.ndarray,
        rng: np.random.Generator,
    ) -> tuple[mx.MixtureFit, float]:
        n, d = X.shape
        max_iter, tol = int(self.max_iter), float(self.tol)
        if fixed is not None:
            if self.weights_init is not None:
                w, m, c = self._check_init(fixed, d, ct)
                m = m - center  # `fit` works on centred data
            else:
                w, m, c = self._kmeans_start(X, fixed, ct, floor, rng)
            fit = mx.em(X, w, m, c, ct, floor, max_iter=max_iter, tol=tol)
            fit.criterion = {fixed: self._bic_value(fit, n, d, ct)}
            return fit, -fit.log_likelihood
        kmax = min(int(self.max_components), n)
        kmin = min(int(self.min_components), kmax)
        if self.method == "mml":
            w, m, c = self._mml_start(X, kmax, ct, floor, rng)
            fit = mx.mml(X, w, m, c, ct, floor, min_components=kmin, max_iter=max_iter, tol=tol)
            return fit, fit.criterion[fit.weights.size]
        best: mx.MixtureFit | None = None
        bics: dict[int, float] = {}
        for k in range(kmin, kmax + 1):
            w, m, c = self._kmeans_start(X, k, ct, floor, rng)
            fit = mx.em(X, w, m, c, ct, floor, max_iter=max_iter, tol=tol)
            bics[k] = self._bic_value(fit, n, d, ct)
            if best is None or bics[k] < bics[best.weights.size]:
                best = fit
        assert best is not None
        best.criterion = bics
        return best, bics[best.weights.size]

    @staticmethod
    def _bic_value(fit: mx.MixtureFit, n: int, d: int, ct: str) -> float:
        p = mx.n_mixture_parameters(fit.weights.size, d, ct)
        return float(-2.0 * fit.log_likelihood + p * np.log(n))

    @staticmethod
    def _kmeans_start(
        X: np.ndarray, k: int, ct: str, floor: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # the best of a few k-means runs: EM from a poor clustering stays in a poor optimum
        labels = kmeans_assignments(X, k, rng, n_init=3)
        resp = np.zeros((X.shape[0], k))
        resp[np.arange(X.shape[0]), labels] = 1.0
        w, m, c = mx.m_step(X, resp, ct, floor)
        # a cluster k-means left empty starts at a random sample with the data's spread
        empty = np.bincount(labels, minlength=k) == 0
        if np.any(empty):
            w = np.where(empty, 1.0 / X.shape[0], w)
            w = w / w.sum()
            m[empty] = X[rng.choice(X.shape[0], size=int(empty.sum()), replace=False)]
        return w, m, c

    @staticmethod
    def _mml_start(
        X: np.ndarray, k: int, ct: str, floor: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # Figueiredo and Jain start from k_max random samples as means and covariances a
        # tenth of the data's; per feature here, so that the start does not depend on units
        n, d = X.shape
        means = X[rng.choice(n, size=k, replace=False)]
        var = X.var(axis=0) / 10.0 + floor
        covs = np.tile(var, (k, 1)) if ct == "diag" else np.tile(np.diag(var), (k, 1, 1))
        return np.full(k, 1.0 / k), means, covs

    # ------------------------------------------------------------------ inference
    def _log_joint(self, X: np.ndarray) -> np.ndarray:
        return mx.log_joint(X, self.weights_, self.means_, self.covariances_, self.covariance_type)

    def score_samples(self, X: Any) -> np.ndarray:
        """Log-density of every sample under the mixture.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        ndarray of shape (n_samples,)
            ``log sum_k w_k N(x | mu_k, S_k)``.
        """
        self._check_fitted()
        return logsumexp(self._log_joint(self._check_X(X)), axis=1)

    def score(self, X: Any, y: Any = None) -> float:
        """Mean log-density per sample (scikit-learn's convention).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : ignored

        Returns
        -------
        float
        """
        return float(np.mean(self.score_samples(X)))

    def predict_proba(self, X: Any) -> np.ndarray:
        """Posterior probability of each component, shape (n_samples, n_components_).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        ndarray of shape (n_samples, n_components_)
            Rows of zero density under every component are all zero.
        """
        self._check_fitted()
        X = self._check_X(X)
        return mx.e_step(X, self.weights_, self.means_, self.covariances_, self.covariance_type)[1]

    def predict(self, X: Any) -> np.ndarray:
        """Most probable component of each sample, shape (n_samples,)."""
        self._check_fitted()
        return np.argmax(self._log_joint(self._check_X(X)), axis=1)

    def fit_predict(self, X: Any, y: Any = None) -> np.ndarray:
        """`fit` then `predict` on the same data."""
        return self.fit(X).predict(X)

    def n_parameters(self) -> int:
        """Free parameters: means, covariances and ``n_components_ - 1`` weights."""
        self._check_fitted()
        return mx.n_mixture_parameters(
            self.n_components_, self.n_features_in_, self.covariance_type
        )

    def bic(self, X: Any) -> float:
        """Bayesian information criterion on ``X``, ``-2 log p(X) + n_parameters log n``."""
        ll = self.score_samples(X)
        return float(-2.0 * ll.sum() + self.n_parameters() * np.log(ll.size))

    def aic(self, X: Any) -> float:
        """Akaike information criterion on ``X``, ``-2 log p(X) + 2 n_parameters``."""
        return float(-2.0 * self.score_samples(X).sum() + 2.0 * self.n_parameters())

    def sample(self, n_samples: int = 1, random_state: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Draw samples and their components.

        Parameters
        ----------
        n_samples : int
        random_state : None, int, SeedSequence or Generator
            Defaults to the model's ``random_state``.

        Returns
        -------
        X : ndarray of shape (n_samples, n_features)
        labels : ndarray of shape (n_samples,), int
        """
        self._check_fitted()
        n = check_positive_int(n_samples, "n_samples")
        rng = check_random_state(self.random_state if random_state is None else random_state)
        labels = rng.choice(self.n_components_, size=n, p=self.weights_)
        X = g.sample(self.means_, self.covariances_, self.covariance_type, labels, rng)
        return X, labels

    # ------------------------------------------------------------------ files
    def _bundle_parts(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The JSON metadata and arrays that `save` writes (also used by containers)."""
        self._check_fitted()
        params = json_params(self)
        for name in ("weights_init", "means_init", "covariances_init"):
            params[name] = None
        meta = {
            "params": params,
            "n_features": self.n_features_in_,
            "converged": self.converged_,
            "n_iter": self.n_iter_,
            "criterion": {str(k): float(v) for k, v in self.criterion_.items()},
        }
        arrays = {
            "weights": self.weights_,
            "means": self.means_,
            "covariances": self.covariances_,
        }
        return meta, arrays

    @classmethod
    def _from_bundle(cls, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        meta = header["meta"]
        try:
            model = cls(**meta["params"])
            ct = g.check_covariance_type(model.covariance_type)
            w, m, c = arrays["weights"], arrays["means"], arrays["covariances"]
            k, d = m.shape
            if w.shape != (k,) or d != int(meta["n_features"]):
                raise ValueError(f"weights of shape {w.shape} do not fit means of shape {m.shape}")
            if c.shape != ((k, d) if ct == "diag" else (k, d, d)):
                raise ValueError(f"covariances of shape {c.shape} do not fit means {m.shape}")
            if np.any(w < 0) or abs(float(w.sum()) - 1.0) > 1e-8:
                raise ValueError("the weights are not a probability vector")
            g.validate_covariances(c, ct, lambda i: f"component {i}", name="covariances")
            model.criterion_ = {int(k_): float(v) for k_, v in meta["criterion"].items()}
            model.converged_ = bool(meta["converged"])
            model.n_iter_ = int(meta["n_iter"])
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise BundleError(f"the saved GaussianMixture is damaged: {exc}") from exc
        model.weights_ = np.asarray(w, dtype=np.float64)
        model.means_ = np.asarray(m, dtype=np.float64)
        model.covariances_ = np.asarray(c, dtype=np.float64)
        model.n_components_ = int(k)
        model.n_features_in_ = int(d)
        return model
