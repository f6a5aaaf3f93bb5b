"""The HMM estimators users call: Gaussian, Gaussian-mixture, categorical, and any emission."""

from __future__ import annotations

from typing import Any, Self, cast

import numpy as np

from bayes_intent._registry import register
from bayes_intent._validation import (
    check_covariance_type,
    check_positive_int,
    check_random_state,
    check_sequences,
)
from bayes_intent.hmm.base import BaseHMM
from bayes_intent.hmm.emissions import (
    CategoricalEmission,
    Emission,
    GaussianEmission,
    GaussianMixtureEmission,
)
from bayes_intent.hmm.topology import Topology

__all__ = ["GaussianHMM", "GMMHMM", "CategoricalHMM", "HMM"]


@register("GaussianHMM")
class GaussianHMM(BaseHMM):
    """HMM with one Gaussian per state.

    Parameters
    ----------
    n_states : int
        Number of hidden states.
    covariance_type : {"diag", "full"}
        Diagonal variances or full covariance matrices per state.
    topology, n_iter, tol, init, n_init, var_floor, block_rows, implementation
        See `BaseHMM`.
    random_state, verbose
        See `BaseHMM`.

    Attributes
    ----------
    startprob_ : ndarray of shape (n_states,)
    transmat_ : ndarray of shape (n_states, n_states)
    means_ : ndarray of shape (n_states, n_features)
    covars_ : ndarray of shape (n_states, n_features) or (n_states, n_features, n_features)
        Variances ("diag") or covariance matrices ("full").
    monitor_ : ConvergenceMonitor
    emission_ : GaussianEmission

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.hmm import GaussianHMM
    >>> truth = GaussianHMM.from_params([1.0, 0.0], [[0.9, 0.1], [0.2, 0.8]],
    ...                                 means=[[0.0], [5.0]], covars=[[1.0], [1.0]])
    >>> X, states = truth.sample(500, random_state=0)
    >>> model = GaussianHMM(2, random_state=0).fit(X)
    >>> agreement = np.mean(model.predict(X) == states)
    >>> bool(agreement > 0.95 or agreement < 0.05)  # states are found up to relabelling
    True
    """

    _gaussian_data = True

    def __init__(
        self,
        n_states: int = 1,
        covariance_type: str = "diag",
        *,
        topology: str | Topology = "ergodic",
        n_iter: int = 100,
        tol: float = 1e-4,
        init: str = "auto",
        n_init: int | str = "auto",
        var_floor: float = 1e-3,
        block_rows: int = 65536,
        implementation: str = "numba",
        random_state: Any = None,
        verbose: bool = False,
    ) -> None:
        super().__init__(
            n_states,
            topology=topology,
            n_iter=n_iter,
            tol=tol,
            init=init,
            n_init=n_init,
            var_floor=var_floor,
            block_rows=block_rows,
            implementation=implementation,
            random_state=random_state,
            verbose=verbose,
        )
        self.covariance_type = covariance_type

    def _check_settings(self) -> None:
        super()._check_settings()
        check_covariance_type(self.covariance_type)

    def _make_emission(self, n_features: int) -> Emission:
        cov_type = check_covariance_type(self.covariance_type)
        K, D = self.n_states, n_features
        covars = np.ones((K, D)) if cov_type == "diag" else np.tile(np.eye(D), (K, 1, 1))
        return GaussianEmission(np.zeros((K, D)), covars, cov_type, var_floor=self.var_floor)

    _emission_kind = "gaussian"  # what `_from_bundle` accepts

    @classmethod
    def from_params(
        cls,
        startprob: Any,
        transmat: Any,
        means: Any,
        covars: Any,
        covariance_type: str = "diag",
        *,
        topology: str | Topology | None = None,
        **kwargs: Any,
    ) -> Self:
        """Build a model from given parameters, ready to score, decode and sample.

        Parameters
        ----------
        startprob : array-like of shape (n_states,)
        transmat : array-like of shape (n_states, n_states)
            Zeros become structural zeros (kept through later fits).
        means : array-like of shape (n_states, n_features)
        covars : array-like of shape (n_states, n_features) or (n_states, n_features, n_features)
            Variances for "diag", covariance matrices for "full".
        covariance_type : {"diag", "full"}
        topology : str or Topology, optional
            Checked against the zero pattern; by default the zero pattern defines it.
        **kwargs
            Other constructor arguments (``n_iter``, ``random_state``, ...).

        Returns
        -------
        GaussianHMM
            With ``init="keep"``, so `fit` continues from these parameters.
        """
        cov_type = check_covariance_type(covariance_type)
        model = cls(covariance_type=cov_type, init="keep", **kwargs)
        model._adopt_chain(startprob, transmat, topology)
        emission = GaussianEmission(
            np.asarray(means, dtype=float),
            np.asarray(covars, dtype=float),
            cov_type,
            var_floor=model.var_floor,
        )
        emission.validate()
        if emission.n_states != model.n_states:
            raise ValueError(
                f"`means` describe {emission.n_states} states but `transmat` has {model.n_states}"
            )
        model.emission_ = emission
        return model

    @property
    def means_(self) -> np.ndarray:
        """State means, shape (n_states, n_features)."""
        self._check_fitted()
        return cast(GaussianEmission, self.emission_).means

    @property
    def covars_(self) -> np.ndarray:
        """Variances (n_states, n_features) or covariances (n_states, n_features, n_features)."""
        self._check_fitted()
        return cast(GaussianEmission, self.emission_).covars


@register("GMMHMM")
class GMMHMM(BaseHMM):
    """HMM with a Gaussian mixture per state.

    Parameters
    ----------
    n_states : int
        Number of hidden states.
    n_mix : int
        Mixture components per state.
    covariance_type : {"diag", "full"}
    topology, n_iter, tol, init, n_init, var_floor, block_rows, implementation
        See `BaseHMM`.
    random_state, verbose
        See `BaseHMM`.

    Attributes
    ----------
    weights_ : ndarray of shape (n_states, n_mix)
    means_ : ndarray of shape (n_states, n_mix, n_features)
    covars_ : ndarray of shape (n_states, n_mix, n_features) or (..., n_features, n_features)
    """

    # k-means to a fixed point: mixture EM is sensitive to where each state's rows start
    # (a looser tolerance changed which local optimum 20 iterations reached)
    _kmeans_tol = 0.0
    _gaussian_data = True

    def __init__(
        self,
        n_states: int = 1,
        n_mix: int = 1,
        covariance_type: str = "diag",
        *,
        topology: str | Topology = "ergodic",
        n_iter: int = 100,
        tol: float = 1e-4,
        init: str = "auto",
        n_init: int | str = "auto",
        var_floor: float = 1e-3,
        block_rows: int = 65536,
        implementation: str = "numba",
        random_state: Any = None,
        verbose: bool = False,
    ) -> None:
        super().__init__(
            n_states,
            topology=topology,
            n_iter=n_iter,
            tol=tol,
            init=init,
            n_init=n_init,
            var_floor=var_floor,
            block_rows=block_rows,
            implementation=implementation,
            random_state=random_state,
            verbose=verbose,
        )
        self.n_mix = n_mix
        self.covariance_type = covariance_type

    def _check_settings(self) -> None:
        super()._check_settings()
        check_positive_int(self.n_mix, "n_mix")
        check_covariance_type(self.covariance_type)

    def _make_emission(self, n_features: int) -> Emission:
        cov_type = check_covariance_type(self.covariance_type)
        K, M, D = self.n_states, check_positive_int(self.n_mix, "n_mix"), n_features
        covars = np.ones((K, M, D)) if cov_type == "diag" else np.tile(np.eye(D), (K, M, 1, 1))
        return GaussianMixtureEmission(
            np.full((K, M), 1.0 / M),
            np.zeros((K, M, D)),
            covars,
            cov_type,
            var_floor=self.var_floor,
        )

    _emission_kind = "gmm"  # what `_from_bundle` accepts

    @classmethod
    def from_params(
        cls,
        startprob: Any,
        transmat: Any,
        weights: Any,
        means: Any,
        covars: Any,
        covariance_type: str = "diag",
        *,
        topology: str | Topology | None = None,
        **kwargs: Any,
    ) -> Self:
        """Build a model from given parameters (see `GaussianHMM.from_params`).

        Parameters
        ----------
        startprob : array-like of shape (n_states,)
        transmat : array-like of shape (n_states, n_states)
        weights : array-like of shape (n_states, n_mix)
        means : array-like of shape (n_states, n_mix, n_features)
        covars : array-like of shape (n_states, n_mix, n_features) or (..., n_features, n_features)
        covariance_type : {"diag", "full"}
        topology : str or Topology, optional
        **kwargs
            Other constructor arguments.

        Returns
        -------
        GMMHMM
        """
        cov_type = check_covariance_type(covariance_type)
        weights = np.asarray(weights, dtype=float)
        if weights.ndim != 2:
            raise ValueError(f"`weights` must have shape (n_states, n_mix); got {weights.shape}")
        model = cls(n_mix=weights.shape[1], covariance_type=cov_type, init="keep", **kwargs)
        model._adopt_chain(startprob, transmat, topology)
        emission = GaussianMixtureEmission(
            weights,
            np.asarray(means, dtype=float),
            np.asarray(covars, dtype=float),
            cov_type,
            var_floor=model.var_floor,
        )
        emission.validate()
        if emission.n_states != model.n_states:
            raise ValueError(
                f"`weights` describe {emission.n_states} states but `transmat` has {model.n_states}"
            )
        model.emission_ = emission
        return model

    def fit_by_splitting(self, X: Any, lengths: Any = None) -> Self:
        """Grow the mixtures one component at a time, as HTK's ``HHEd MU`` recipe does.

        Fits with one component per state, then repeatedly splits each state's heaviest
        component (means moved by ±0.2 standard deviations) and re-trains, until ``n_mix``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or list of arrays
        lengths : array-like of int, optional

        Returns
        -------
        self
        """
        target = check_positive_int(self.n_mix, "n_mix")
        init = self.init
        try:
            self.n_mix = 1
            self.fit(X, lengths)
            rng = check_random_state(self.random_state)
            while self.n_mix < target:
                self.emission_ = self._gmm.split_heaviest(rng)
                self.n_mix += 1
                self.init = "keep"
                self.fit(X, lengths)
        finally:
            self.n_mix = target
            self.init = init
        return self

    @property
    def weights_(self) -> np.ndarray:
        """Mixture weights, shape (n_states, n_mix)."""
        self._check_fitted()
        return self._gmm.weights

    @property
    def means_(self) -> np.ndarray:
        """Component means, shape (n_states, n_mix, n_features)."""
        self._check_fitted()
        return self._gmm.means

    @property
    def covars_(self) -> np.ndarray:
        """Component variances or covariances."""
        self._check_fitted()
        return self._gmm.covars

    @property
    def _gmm(self) -> GaussianMixtureEmission:
        return cast(GaussianMixtureEmission, self.emission_)


MAX_INFERRED_SYMBOLS = 1 << 16
"""Largest alphabet `CategoricalHMM.fit` infers from the data (symbols 0..65535).

Larger alphabets are allowed when ``n_symbols`` is given explicitly.
"""


@register("CategoricalHMM")
class CategoricalHMM(BaseHMM):
    """HMM over discrete symbols ``0 .. n_symbols - 1``.

    Parameters
    ----------
    n_states : int
        Number of hidden states.
    n_symbols : int, optional
        Alphabet size (hmmlearn calls it ``n_features``); by default ``max(X) + 1`` at fit,
        which must then be at most ``MAX_INFERRED_SYMBOLS`` (65536).
    topology, n_iter, tol, init, n_init, block_rows, implementation, random_state, verbose
        See `BaseHMM`.

    Attributes
    ----------
    emissionprob_ : ndarray of shape (n_states, n_symbols)

    Notes
    -----
    ``X`` has shape (n_samples, 1) of integer symbols (a 1-D array is not accepted, as in the
    other estimators).
    """

    _emission_kind = "categorical"

    def __init__(
        self,
        n_states: int = 1,
        n_symbols: int | None = None,
        *,
        topology: str | Topology = "ergodic",
        n_iter: int = 100,
        tol: float = 1e-4,
        init: str = "auto",
        n_init: int | str = "auto",
        block_rows: int = 65536,
        implementation: str = "numba",
        random_state: Any = None,
        verbose: bool = False,
    ) -> None:
        super().__init__(
            n_states,
            topology=topology,
            n_iter=n_iter,
            tol=tol,
            init=init,
            n_init=n_init,
            block_rows=block_rows,
            implementation=implementation,
            random_state=random_state,
            verbose=verbose,
        )
        self.n_symbols = n_symbols

    def _n_symbols(self) -> int | None:
        if self._is_fitted():
            return int(cast(CategoricalEmission, self.emission_).emissionprob.shape[1])
        if self.n_symbols is not None:
            return check_positive_int(self.n_symbols, "n_symbols")
        return None

    def _check_X(self, X: Any, lengths: Any, fitting: bool) -> tuple[np.ndarray, np.ndarray]:
        X, bounds = check_sequences(X, lengths, n_features=1)
        if np.any(X != np.round(X)) or np.any(X < 0):
            bad = np.flatnonzero((X != np.round(X)) | (X < 0))
            first = int(bad[0])
            raise ValueError(
                f"`X` must hold integer symbols >= 0; row {first} holds {float(X[first, 0])!r}"
            )
        n_symbols = (
            None
            if fitting and self.init != "keep" and self.n_symbols is None
            else self._n_symbols()
        )
        if n_symbols is not None and X.max() >= n_symbols:
            raise ValueError(
                f"`X` holds symbol {int(X.max())} but the model knows {n_symbols} symbols "
                f"(0..{n_symbols - 1}); set `n_symbols` large enough"
            )
        return X, bounds

    def _segmentation_features(self, X: np.ndarray) -> np.ndarray:
        """Symbols one-hot: a change point is where the symbol frequencies change.

        Symbol codes have no order, so their numeric jumps mean nothing; alphabets of more
        than 64 symbols keep the codes (as k-means does) so as not to build an
        ``(n_samples, n_symbols)`` array.
        """
        codes = X[:, 0].astype(np.intp)
        n_symbols = int(codes.max()) + 1
        return np.eye(n_symbols)[codes] if n_symbols <= 64 else X

    def _make_emission(self, n_features: int) -> Emission:
        n_symbols = self._fit_n_symbols
        return CategoricalEmission(np.full((self.n_states, n_symbols), 1.0 / n_symbols))

    def fit(self, X: Any, lengths: Any = None) -> Self:
        """Estimate parameters by Baum–Welch; see `BaseHMM.fit`."""
        X, bounds = self._check_X(X, lengths, fitting=True)
        n_symbols = self._n_symbols()
        if n_symbols is None:
            # every symbol up to the largest gets a probability in every state: a stray huge
            # code would allocate n_states * max(X) floats for symbols never seen
            if X.max() >= MAX_INFERRED_SYMBOLS:
                raise ValueError(
                    f"`X` must hold symbols below {MAX_INFERRED_SYMBOLS} when `n_symbols` is "
                    f"not given (the alphabet is inferred as 0..max(X)); got symbol "
                    f"{int(X.max())}. Pass `n_symbols` explicitly, or renumber the symbols "
                    "with np.unique(X, return_inverse=True)"
                )
            n_symbols = int(X.max()) + 1
        self._fit_n_symbols = n_symbols
        return super().fit(X, np.diff(bounds))

    @classmethod
    def from_params(
        cls,
        startprob: Any,
        transmat: Any,
        emissionprob: Any,
        *,
        topology: str | Topology | None = None,
        **kwargs: Any,
    ) -> Self:
        """Build a model from given parameters.

        Parameters
        ----------
        startprob : array-like of shape (n_states,)
        transmat : array-like of shape (n_states, n_states)
        emissionprob : array-like of shape (n_states, n_symbols)
        topology : str or Topology, optional
        **kwargs
            Other constructor arguments.

        Returns
        -------
        CategoricalHMM
        """
        model = cls(init="keep", **kwargs)
        model._adopt_chain(startprob, transmat, topology)
        emissionprob = np.asarray(emissionprob, dtype=float)
        emission = CategoricalEmission(emissionprob)
        emission.validate()
        if emission.n_states != model.n_states:
            raise ValueError(
                f"`emissionprob` describes {emission.n_states} states but `transmat` has "
                f"{model.n_states}"
            )
        model.n_symbols = int(emissionprob.shape[1])
        model.emission_ = emission
        return model

    @property
    def emissionprob_(self) -> np.ndarray:
        """Symbol probabilities per state, shape (n_states, n_symbols)."""
        self._check_fitted()
        return cast(CategoricalEmission, self.emission_).emissionprob


@register("HMM")
class HMM(BaseHMM):
    """HMM with any emission object (tied mixtures, frozen emissions, your own).

    Parameters
    ----------
    emission : Emission
        Its parameters are re-initialized by `fit` from the data unless ``init="keep"`` or the
        emission is a `FrozenEmission` (then only the chain is learned).
    n_states : int, optional
        Defaults to ``emission.n_states``.
    topology, n_iter, tol, init, n_init, block_rows, implementation, random_state, verbose
        See `BaseHMM`.
    """

    def __init__(
        self,
        emission: Emission | None = None,
        n_states: int | None = None,
        *,
        topology: str | Topology = "ergodic",
        n_iter: int = 100,
        tol: float = 1e-4,
        init: str = "auto",
        n_init: int | str = "auto",
        block_rows: int = 65536,
        implementation: str = "numba",
        random_state: Any = None,
        verbose: bool = False,
    ) -> None:
        super().__init__(
            n_states if n_states is not None else (emission.n_states if emission else 1),
            topology=topology,
            n_iter=n_iter,
            tol=tol,
            init=init,
            n_init=n_init,
            block_rows=block_rows,
            implementation=implementation,
            random_state=random_state,
            verbose=verbose,
        )
        self.emission = emission

    @property
    def _gaussian_data(self) -> bool:  # type: ignore[override]
        # Gaussian and mixture emissions square the data; symbols and frozen scores do not
        return getattr(self.emission, "kind", "") in ("gaussian", "gmm", "tied")

    def _make_emission(self, n_features: int) -> Emission:
        if not isinstance(self.emission, Emission):
            raise TypeError(
                f"`emission` must be an Emission object (e.g. TiedMixtureEmission); got "
                f"{type(self.emission).__name__}"
            )
        if self.emission.n_states != self.n_states:
            raise ValueError(
                f"`emission` has {self.emission.n_states} states but `n_states` is {self.n_states}"
            )
        if self.emission.n_features != n_features:
            raise ValueError(
                f"`emission` has {self.emission.n_features} features but `X` has {n_features}"
            )
        return self.emission.copy()

    def fit(self, X: Any, lengths: Any = None) -> Self:
        """Estimate parameters by Baum–Welch; see `BaseHMM.fit`."""
        if self.init == "keep" and not self._is_fitted() and isinstance(self.emission, Emission):
            self.emission_ = self.emission.copy()
            topo = self._resolve_topology()
            self._set_chain(topo.initial_startprob(), topo.initial_transmat(), topo)
        return super().fit(X, lengths)
