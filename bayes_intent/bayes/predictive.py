"""Per-draw HMM computations on a posterior: log-likelihoods, segmentations, predictions.

Every posterior draw of `sample_posterior` is an HMM; this module runs the NumPy/numba kernels
of `bayes_intent.hmm._kernels` once per draw. That gives

- per-sequence log-likelihoods (the ``log_likelihood`` group PSIS-LOO and WAIC need),
- posterior-predictive recognition: ``log mean_s p(x | theta_s)``, so parameter uncertainty
  reaches classification and rejection,
- a posterior over segmentations (one FFBS or Viterbi path per draw) and from it uncertainty
  bands on where each phase starts and ends,
- replicated data sets for posterior-predictive checks.

The data and model choices travel with the posterior in the ``constant_data`` group written
by `sample_posterior` (`attach_model_data`), so a saved ``.nc`` file is self-contained.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr
from scipy.special import logsumexp

from bayes_intent._numeric import safe_log as _log
from bayes_intent._validation import check_positive_int, check_random_state, check_sequences
from bayes_intent.bayes import _arviz
from bayes_intent.hmm import _kernels

__all__ = [
    "ModelData",
    "attach_model_data",
    "model_data",
    "draw_parameters",
    "emission_log_lik",
    "log_likelihood",
    "add_log_likelihood",
    "waic",
    "predictive_score",
    "predictive_classify",
    "segmentation_draws",
    "phase_bands",
    "posterior_predictive",
]

_LOG_2PI = float(np.log(2 * np.pi))


@dataclass
class ModelData:
    """Data and model choices a posterior was sampled with.

    Attributes
    ----------
    X : ndarray of shape (n_samples, n_features)
    bounds : ndarray of shape (n_sequences + 1,), int64
    log_endprob : ndarray of shape (n_states,)
    emission : {"gaussian", "gmm"}
    covariance_type : {"diag", "full"}
    """

    X: np.ndarray
    bounds: np.ndarray
    log_endprob: np.ndarray
    emission: str
    covariance_type: str


def attach_model_data(idata: xr.DataTree, data: ModelData) -> xr.DataTree:
    """Store ``data`` in the ``constant_data`` group of ``idata`` (in place; returned)."""
    ds = xr.Dataset(
        {
            "X": (("row", "feature"), np.asarray(data.X, float)),
            "bounds": (("bound",), np.asarray(data.bounds, np.int64)),
            "log_endprob": (("state",), np.asarray(data.log_endprob, float)),
        },
        attrs={"emission": data.emission, "covariance_type": data.covariance_type},
    )
    return _arviz.set_group(idata, "constant_data", ds)


def model_data(idata: xr.DataTree) -> ModelData:
    """The `ModelData` stored by `attach_model_data`."""
    if "constant_data" not in idata.children or "bounds" not in idata["constant_data"].data_vars:
        raise ValueError(
            "`idata` carries no HMM data (constant_data group with X, bounds, log_endprob); "
            "pass a posterior from bayes_intent.bayes.sample_posterior"
        )
    ds = idata["constant_data"].to_dataset()
    return ModelData(
        X=np.asarray(ds["X"].values, float),
        bounds=np.asarray(ds["bounds"].values, np.int64),
        log_endprob=np.asarray(ds["log_endprob"].values, float),
        emission=str(ds.attrs.get("emission", "gaussian")),
        covariance_type=str(ds.attrs.get("covariance_type", "diag")),
    )


def _draw_index(n_chain: int, n_draw: int, max_draws: int | None) -> np.ndarray:
    total = n_chain * n_draw
    if max_draws is None or max_draws >= total:
        return np.arange(total)
    # evenly thinned over the flattened (chain, draw) axis: every chain contributes
    grid = np.linspace(0, total - 1, check_positive_int(max_draws, "max_draws"))
    return np.unique(grid.round().astype(np.int64))


def draw_parameters(
    idata: xr.DataTree, max_draws: int | None = None
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Posterior draws of the HMM parameters, flattened over chain and draw.

    Parameters
    ----------
    idata : xarray.DataTree
    max_draws : int, optional
        Thin evenly to at most this many draws.

    Returns
    -------
    params : dict of str to ndarray
        ``startprob`` (S, K), ``transmat`` (S, K, K), ``means``, ``covars`` and, for mixtures,
        ``weights``, each with a leading draw axis S.
    index : ndarray of shape (S,)
        Flat (chain * n_draw + draw) indices of the draws used.
    """
    post = _arviz.posterior_dataset(idata)
    missing = [v for v in ("startprob", "transmat", "means", "covars") if v not in post]
    if missing:
        raise ValueError(
            f"`idata` posterior lacks {missing}; pass a posterior of a build_bayesian_hmm model"
        )
    n_chain, n_draw = post.sizes["chain"], post.sizes["draw"]
    idx = _draw_index(n_chain, n_draw, max_draws)
    out = {}
    for name in ("startprob", "transmat", "means", "covars", "weights"):
        if name in post:
            arr = np.asarray(post[name].transpose("chain", "draw", ...).values, float)
            out[name] = arr.reshape(n_chain * n_draw, *arr.shape[2:])[idx]
    return out, idx


def emission_log_lik(
    params: Mapping[str, np.ndarray], s: int, X: np.ndarray, emission: str, covariance_type: str
) -> np.ndarray:
    """Emission log-likelihoods of every row under every state for draw ``s``.

    Parameters
    ----------
    params : mapping from `draw_parameters`
    s : int
        Draw index.
    X : ndarray of shape (n_samples, n_features)
    emission, covariance_type : str
        As in `build_bayesian_hmm`.

    Returns
    -------
    ndarray of shape (n_samples, n_states)
    """
    means, covars = params["means"][s], params["covars"][s]
    d = X.shape[1]
    if emission == "gmm":
        # (N, K, M) component log-densities, diagonal covariances
        z = (X[:, None, None, :] - means[None]) ** 2 / covars[None]
        comp = -0.5 * (z.sum(-1) + np.log(covars).sum(-1)[None] + d * _LOG_2PI)
        with np.errstate(divide="ignore"):
            return logsumexp(comp + np.log(params["weights"][s])[None], axis=-1)
    if covariance_type == "diag":
        z = (X[:, None, :] - means[None]) ** 2 / covars[None]
        return -0.5 * (z.sum(-1) + np.log(covars).sum(-1)[None] + d * _LOG_2PI)
    cols = []
    for k in range(means.shape[0]):
        chol = np.linalg.cholesky(covars[k])
        r = np.linalg.solve(chol, (X - means[k]).T)
        cols.append(-0.5 * (r**2).sum(0) - np.log(np.diag(chol)).sum() - 0.5 * d * _LOG_2PI)
    return np.stack(cols, axis=1)


def _data(
    idata: xr.DataTree, sequences: Any, lengths: Any
) -> tuple[ModelData, np.ndarray, np.ndarray]:
    md = model_data(idata)
    if sequences is None:
        return md, md.X, md.bounds
    X, bounds = check_sequences(sequences, lengths, name="sequences")
    if X.shape[1] != md.X.shape[1]:
        raise ValueError(
            f"`sequences` must have {md.X.shape[1]} features like the data the posterior was "
            f"sampled on; got {X.shape[1]}"
        )
    return md, X, bounds


def _loglik_draws(
    idata: xr.DataTree, sequences: Any, lengths: Any, max_draws: int | None
) -> tuple[np.ndarray, np.ndarray]:
    md, X, bounds = _data(idata, sequences, lengths)
    params, idx = draw_parameters(idata, max_draws)
    out = np.empty((idx.size, bounds.size - 1))
    for s in range(idx.size):
        ll = emission_log_lik(params, s, X, md.emission, md.covariance_type)
        out[s] = _kernels.score(
            _log(params["startprob"][s]),
            np.ascontiguousarray(_log(params["transmat"][s])),
            md.log_endprob,
            np.ascontiguousarray(ll),
            bounds,
        )
    return out, idx


def log_likelihood(idata: xr.DataTree, sequences: Any = None, lengths: Any = None) -> np.ndarray:
    """Log-likelihood of every sequence under every posterior draw.

    Parameters
    ----------
    idata : xarray.DataTree
        A posterior from `sample_posterior`.
    sequences : array-like or list of arrays, optional
        Sequences to score; default the data the posterior was sampled on.
    lengths : array-like of int, optional

    Returns
    -------
    ndarray of shape (n_chains, n_draws, n_sequences)
    """
    post = _arviz.posterior_dataset(idata)
    ll, _ = _loglik_draws(idata, sequences, lengths, None)
    return ll.reshape(post.sizes["chain"], post.sizes["draw"], -1)


def add_log_likelihood(idata: xr.DataTree, var_name: str = "hmm") -> xr.DataTree:
    """Add the ``log_likelihood`` group (one value per sequence) for PSIS-LOO and WAIC.

    Parameters
    ----------
    idata : xarray.DataTree
        Modified in place and returned.
    var_name : str

    Returns
    -------
    xarray.DataTree
    """
    ll = log_likelihood(idata)
    post = _arviz.posterior_dataset(idata)
    ds = xr.Dataset(
        {var_name: (("chain", "draw", "sequence"), ll)},
        coords={
            "chain": post["chain"].values,
            "draw": post["draw"].values,
            "sequence": np.arange(ll.shape[-1]),
        },
    )
    return _arviz.set_group(idata, "log_likelihood", ds)


def waic(idata: xr.DataTree, var_name: str = "hmm") -> dict[str, Any]:
    """Widely applicable information criterion on the ``log_likelihood`` group (elpd scale).

    Returns
    -------
    dict
        ``elpd_waic``, ``se``, ``p_waic`` and the pointwise ``elpd_i`` (n_sequences,).
    """
    if "log_likelihood" not in idata.children:
        raise ValueError("`idata` has no log_likelihood group; call add_log_likelihood first")
    ll = np.asarray(idata["log_likelihood"][var_name].values, float)
    ll = ll.reshape(-1, ll.shape[-1])
    lppd = logsumexp(ll, axis=0) - np.log(ll.shape[0])
    p_i = ll.var(axis=0, ddof=1)
    elpd_i = lppd - p_i
    return {
        "elpd_waic": float(elpd_i.sum()),
        "se": float(np.sqrt(elpd_i.size * elpd_i.var())),
        "p_waic": float(p_i.sum()),
        "elpd_i": elpd_i,
    }


def predictive_score(
    idata: xr.DataTree, sequences: Any, lengths: Any = None, max_draws: int | None = 1000
) -> np.ndarray:
    """Posterior-predictive log-likelihood ``log mean_s p(x | theta_s)`` of each sequence.

    Parameters
    ----------
    idata : xarray.DataTree
    sequences : array-like of shape (n_samples, n_features) or list of arrays
    lengths : array-like of int, optional
    max_draws : int, optional
        Thin evenly to at most this many draws (the Monte Carlo error of the average is
        small long before all draws are used).

    Returns
    -------
    ndarray of shape (n_sequences,)
        ``-inf`` for sequences no draw can emit.
    """
    ll, _ = _loglik_draws(idata, sequences, lengths, max_draws)
    with np.errstate(divide="ignore"):
        return logsumexp(ll, axis=0) - np.log(ll.shape[0])


def predictive_classify(
    models: Mapping[Any, xr.DataTree],
    sequences: Any,
    lengths: Any = None,
    class_prior: Mapping[Any, float] | None = None,
    max_draws: int | None = 1000,
) -> tuple[list[Any], np.ndarray]:
    """Classify sequences by the posterior-predictive likelihood of each class's posterior.

    Parameters
    ----------
    models : mapping of label to xarray.DataTree
        One posterior per class.
    sequences : array-like or list of arrays
    lengths : array-like of int, optional
    class_prior : mapping of label to float, optional
        Prior class probabilities; default uniform.
    max_draws : int, optional

    Returns
    -------
    labels : list
        Most probable class of each sequence.
    log_proba : ndarray of shape (n_sequences, n_classes)
        Log posterior class probabilities, columns in the order of ``models``.
    """
    if not models:
        raise ValueError("`models` must map at least one class label to a posterior; got {}")
    names = list(models)
    if class_prior is None:
        lp = np.full(len(names), -np.log(len(names)))
    else:
        p = np.array([float(class_prior.get(c, 0.0)) for c in names])
        if np.any(p < 0) or not p.sum() > 0:
            raise ValueError(f"`class_prior` must be non-negative with a positive sum; got {p}")
        lp = _log(p / p.sum())
    scores = np.stack(
        [predictive_score(models[c], sequences, lengths, max_draws) for c in names], axis=1
    )
    joint = scores + lp[None]
    with np.errstate(invalid="ignore"):
        log_proba = joint - logsumexp(joint, axis=1, keepdims=True)
    return [names[i] for i in np.argmax(joint, axis=1)], log_proba


def segmentation_draws(
    idata: xr.DataTree,
    sequence: int = 0,
    n_draws: int = 200,
    method: str = "ffbs",
    random_state: Any = None,
) -> np.ndarray:
    """A posterior over the state path of one sequence: one path per posterior draw.

    Parameters
    ----------
    idata : xarray.DataTree
    sequence : int
        Index of the sequence in the sampled data.
    n_draws : int
        Posterior draws used (evenly thinned).
    method : {"ffbs", "viterbi"}
        A path sampled by forward filtering-backward sampling (the joint posterior over
        parameters and paths) or the most probable path of each draw.
    random_state : None, int, SeedSequence or Generator

    Returns
    -------
    ndarray of shape (n_draws, n_timesteps), int64
        -1 where a draw cannot emit the sequence.
    """
    if method not in ("ffbs", "viterbi"):
        raise ValueError(f"`method` must be 'ffbs' or 'viterbi'; got {method!r}")
    md = model_data(idata)
    n_seq = md.bounds.size - 1
    if not isinstance(sequence, int | np.integer) or not 0 <= sequence < n_seq:
        raise ValueError(f"`sequence` must be an index in [0, {n_seq}); got {sequence!r}")
    rng = check_random_state(random_state)
    s0, s1 = int(md.bounds[sequence]), int(md.bounds[sequence + 1])
    X = md.X[s0:s1]
    bounds = np.array([0, s1 - s0], dtype=np.int64)
    params, idx = draw_parameters(idata, check_positive_int(n_draws, "n_draws"))
    paths = np.empty((idx.size, s1 - s0), dtype=np.int64)
    for s in range(idx.size):
        args = (
            _log(params["startprob"][s]),
            np.ascontiguousarray(_log(params["transmat"][s])),
            md.log_endprob,
            np.ascontiguousarray(emission_log_lik(params, s, X, md.emission, md.covariance_type)),
            bounds,
        )
        if method == "viterbi":
            paths[s] = _kernels.viterbi(*args)[1]
        else:
            paths[s] = _kernels.sample_paths(*args, rng.random((1, s1 - s0)))[0]
    return paths


def phase_bands(paths: np.ndarray, n_states: int, prob: float = 0.9) -> dict[str, np.ndarray]:
    """Uncertainty bands on where each state (phase) starts and ends.

    Parameters
    ----------
    paths : ndarray of shape (n_draws, n_timesteps)
        From `segmentation_draws`.
    n_states : int
    prob : float
        Probability of the central interval.

    Returns
    -------
    dict
        ``occupancy`` (n_timesteps, n_states): fraction of paths in each state;
        ``start`` and ``end`` (n_states, 3): lower, median and upper quantile of the first and
        last time step of each state (NaN for a state no path visits); ``visited``
        (n_states,): fraction of paths visiting the state.
    """
    if not 0 < prob < 1:
        raise ValueError(f"`prob` must lie in (0, 1); got {prob!r}")
    paths = np.asarray(paths)
    n, t = paths.shape
    occupancy = np.stack([(paths == k).mean(axis=0) for k in range(n_states)], axis=1)
    q = [(1 - prob) / 2, 0.5, (1 + prob) / 2]
    start = np.full((n_states, 3), np.nan)
    end = np.full((n_states, 3), np.nan)
    visited = np.zeros(n_states)
    steps = np.arange(t)
    for k in range(n_states):
        hit = paths == k
        rows = hit.any(axis=1)
        visited[k] = rows.mean() if n else 0.0
        if rows.any():
            first = np.where(hit[rows], steps, t).min(axis=1)
            last = np.where(hit[rows], steps, -1).max(axis=1)
            start[k] = np.quantile(first, q)
            end[k] = np.quantile(last, q)
    return {"occupancy": occupancy, "start": start, "end": end, "visited": visited}


def posterior_predictive(
    idata: xr.DataTree, n_draws: int = 100, random_state: Any = None
) -> tuple[np.ndarray, np.ndarray]:
    """Replicated data sets: sequences of the observed lengths simulated from posterior draws.

    One replicate per draw, from that draw's HMM (states and emissions). Paths run forward
    from the start distribution for the observed number of steps; they are not conditioned
    on ending in an exit state, which matters only for short sequences of models that must
    end in particular states.

    Parameters
    ----------
    idata : xarray.DataTree
    n_draws : int
    random_state : None, int, SeedSequence or Generator

    Returns
    -------
    X_rep : ndarray of shape (n_draws, n_samples, n_features)
    states : ndarray of shape (n_draws, n_samples), int64
    """
    md = model_data(idata)
    rng = check_random_state(random_state)
    params, idx = draw_parameters(idata, check_positive_int(n_draws, "n_draws"))
    n, d = md.X.shape
    k = params["startprob"].shape[1]
    X_rep = np.empty((idx.size, n, d))
    states = np.empty((idx.size, n), dtype=np.int64)
    for s in range(idx.size):
        pi, A = params["startprob"][s], params["transmat"][s]
        cum_a = np.cumsum(A, axis=1)
        for a, b in zip(md.bounds[:-1], md.bounds[1:], strict=False):
            u = rng.random(b - a)
            z = np.searchsorted(np.cumsum(pi), u[0] * pi.sum(), side="right")
            states[s, a] = min(z, k - 1)
            for t in range(a + 1, b):
                prev = states[s, t - 1]
                z = np.searchsorted(cum_a[prev], u[t - a] * cum_a[prev, -1], side="right")
                states[s, t] = min(z, k - 1)
        X_rep[s] = _emit(params, s, states[s], md, rng)
    return X_rep, states


def _emit(
    params: Mapping[str, np.ndarray], s: int, z: np.ndarray, md: ModelData, rng: Any
) -> np.ndarray:
    means, covars = params["means"][s], params["covars"][s]
    n, d = z.size, md.X.shape[1]
    if md.emission == "gmm":
        w = params["weights"][s][z]  # (n, M)
        m = (rng.random(n)[:, None] > np.cumsum(w, axis=1)).sum(axis=1)
        m = np.minimum(m, w.shape[1] - 1)
        return means[z, m] + rng.standard_normal((n, d)) * np.sqrt(covars[z, m])
    if md.covariance_type == "diag":
        return means[z] + rng.standard_normal((n, d)) * np.sqrt(covars[z])
    chol = np.linalg.cholesky(covars)  # (K, D, D)
    return means[z] + np.einsum("nij,nj->ni", chol[z], rng.standard_normal((n, d)))
