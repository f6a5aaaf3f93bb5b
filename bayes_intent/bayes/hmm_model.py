"""Bayesian HMMs in PyMC: hidden states summed out by the forward algorithm (`HMMLogLikOp`).

Posterior variables carry the estimators' names (``startprob``, ``transmat``, ``means``,
``covars``, ``weights``) so EM fits and posteriors compare directly. Dirichlet priors sit on
the allowed entries of each row only, so structural zeros of the topology stay exactly zero.
Label switching: a left-to-right topology entered in one state pins the labels; otherwise the
means of one feature are ordered (for mixtures, within each state).

The data, the sequence offsets and the data-scaled prior locations and scales are ``pm.Data``
containers, not graph constants: models that differ only in them share one graph structure
(`HMMModelInfo.structure`), so a sampler compiled for one is reused for the next with new data
(see `bayes_intent.bayes.posterior`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymc as pm
import pytensor.tensor as pt

from bayes_intent._validation import (
    check_covariance_type,
    check_positive_array,
    check_positive_float,
    check_positive_int,
    check_scale,
    check_sequences,
)
from bayes_intent.bayes.hmm_op import hmm_loglik, scan_loglik
from bayes_intent.hmm.topology import Topology, resolve

__all__ = ["build_bayesian_hmm", "HMMModelInfo", "model_info"]

_PRIOR_KEYS = ("startprob", "transmat", "means", "sigma", "lkj_eta", "weights")
_DATA_NAMES = ("X", "bounds", "prior_means_mu", "prior_means_sd", "prior_sigma")
_LOG_2PI = float(np.log(2 * np.pi))


@dataclass
class HMMModelInfo:
    """What `build_bayesian_hmm` knows about a model (data, topology, choices)."""

    X: np.ndarray
    bounds: np.ndarray
    topology: Topology
    emission: str
    covariance_type: str
    n_mix: int
    ordered_feature: int | None
    priors: dict[str, Any]
    structure: str = ""
    """Everything the compiled graph depends on except the values of `data`."""
    data: dict[str, np.ndarray] | None = None
    """Values of the model's ``pm.Data`` containers, by name."""
    names: tuple[str, ...] = ()
    """The model's named variables as built (a model extended later is not reused)."""


def model_info(model: pm.Model) -> HMMModelInfo:
    """The `HMMModelInfo` attached to a model built by `build_bayesian_hmm`."""
    info = getattr(model, "_bayes_intent_hmm", None)
    if not isinstance(info, HMMModelInfo):
        raise TypeError(
            f"`model` must be a pm.Model returned by build_bayesian_hmm; got {type(model).__name__}"
        )
    return info


def _default_priors(X: np.ndarray) -> dict[str, Any]:
    std = X.std(axis=0)
    std = np.where(std > 0, std, 1.0)
    return {
        "startprob": 1.0,
        "transmat": 1.0,
        "means": (X.mean(axis=0), 2.0 * std),
        "sigma": std,
        "lkj_eta": 2.0,
        "weights": 1.0,
    }


def _resolve_priors(priors: Any, X: np.ndarray) -> dict[str, Any]:
    defaults = _default_priors(X)
    if isinstance(priors, str) and priors == "default":
        return defaults
    if priors is None:
        warnings.warn(
            "build_bayesian_hmm: no `priors` given, so data-scaled defaults are used: "
            "Dirichlet(1) on start and transition rows, means ~ Normal(data mean, 2 * data "
            "std), per-state std ~ HalfNormal(data std), LKJ(eta=2). Pass priors='default' to "
            "accept them or a dict with keys " + str(list(_PRIOR_KEYS)),
            UserWarning,
            stacklevel=3,
        )
        return defaults
    if not isinstance(priors, dict):
        raise TypeError(
            f"`priors` must be None, 'default' or a dict with keys {list(_PRIOR_KEYS)}; got "
            f"{priors!r}"
        )
    unknown = sorted(set(priors) - set(_PRIOR_KEYS))
    if unknown:
        raise ValueError(
            f"`priors` has unknown keys {unknown}; allowed keys are {list(_PRIOR_KEYS)}"
        )
    missing = [k for k in _PRIOR_KEYS if k not in priors]
    if missing:
        warnings.warn(
            f"build_bayesian_hmm: no prior given for {missing}; using the data-scaled defaults "
            "for them (see the function's documentation)",
            UserWarning,
            stacklevel=3,
        )
    return {**defaults, **priors}


def _check_prior_scales(pri: dict[str, Any], d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Means' (location, scale) and the sigma scale as (D,) vectors, checked; also ``lkj_eta``.

    A scale of zero or below would give a model whose log-density is -inf everywhere.
    """
    pair = pri["means"]
    if not isinstance(pair, tuple | list) or len(pair) != 2:
        raise ValueError(
            "`priors['means']` must be a (mean, std) pair of a Normal prior, each a scalar or "
            f"a vector of {d} (n_features) values; got {pair!r}"
        )
    mu0 = np.asarray(pair[0], dtype=float)
    try:
        mu0 = np.broadcast_to(mu0, (d,))
    except ValueError:
        raise ValueError(
            f"`priors['means'][0]` must be a scalar or a vector of {d} (n_features) means; got "
            f"shape {mu0.shape}"
        ) from None
    if not np.all(np.isfinite(mu0)):
        raise ValueError(f"`priors['means'][0]` must be finite; got {mu0.tolist()!r}")
    sd0 = check_positive_array(pair[1], "priors['means'][1]", (d,))
    sig = check_positive_array(pri["sigma"], "priors['sigma']", (d,))
    check_positive_float(pri["lkj_eta"], "priors['lkj_eta']")
    return mu0, sd0, sig


def _check_emittable(bounds: np.ndarray, topo: Topology) -> None:
    """Raise if a sequence is shorter than the topology's shortest start-to-end path."""
    lengths = np.diff(bounds)
    need = topo.min_length()
    short = np.flatnonzero(lengths < need)
    if short.size:
        first = int(short[0])
        raise ValueError(
            f"`sequences[{first}]` has {int(lengths[first])} samples but the {topo.name} "
            f"topology with {topo.n_states} states needs at least {need} to reach an end state "
            f"({short.size} sequence(s) are too short: indices {short[:10].tolist()}); their "
            "likelihood would be zero for every parameter value. Drop them, use fewer states or "
            "a topology that can end earlier"
        )


def _dirichlet_rows(
    name: str, mask: np.ndarray, conc: Any, k: int
) -> tuple[pt.TensorVariable, pt.TensorVariable]:
    """Dirichlet over the allowed entries of each row; returns (probabilities, logs)."""
    conc = np.broadcast_to(np.asarray(conc, dtype=float), mask.shape)
    if np.any(conc[mask] <= 0) or not np.all(np.isfinite(conc[mask])):
        raise ValueError(f"`priors[{name!r}]` concentrations must be positive and finite")
    rows2d = np.atleast_2d(mask)
    conc2d = np.atleast_2d(conc)
    probs, logs = [], []
    for i, row in enumerate(rows2d):
        allowed = np.flatnonzero(row)
        label = f"{name}_allowed" if mask.ndim == 1 else f"{name}_row{i}"
        if allowed.size == 1:
            p_allowed = pt.ones(1)
        else:
            p_allowed = pm.Dirichlet(label, a=conc2d[i, allowed])
        # numpy constants, not pt.full: python-mode Alloc returns read-only broadcast views
        full = pt.set_subtensor(pt.as_tensor(np.zeros(k))[allowed], p_allowed)
        logfull = pt.set_subtensor(pt.as_tensor(np.full(k, -np.inf))[allowed], pt.log(p_allowed))
        probs.append(full)
        logs.append(logfull)
    if mask.ndim == 1:
        return probs[0], logs[0]
    return pt.stack(probs), pt.stack(logs)


def _means(
    shape: tuple[int, ...],
    mu_pair: tuple[np.ndarray, Any],
    sd_pair: tuple[np.ndarray, Any],
    ordered: int | None,
    dims: Any,
) -> pt.TensorVariable:
    """Normal prior on means; with ``ordered`` set, that feature increases along axis -2.

    ``mu_pair`` and ``sd_pair`` hold the values (for the initial point) and the data
    containers (for the graph) of the prior's location and scale, each of shape (D,).
    """
    (mu, mu_d), (sd, sd_d) = mu_pair, sd_pair
    d = shape[-1]
    if ordered is None:
        return pm.Normal("means", mu=mu_d, sigma=sd_d, shape=shape, dims=dims)
    others = [j for j in range(d) if j != ordered]
    lead = shape[:-1]
    # an ordered vector along the state (or mixture) axis; start strictly increasing
    init = np.broadcast_to(np.linspace(-1.0, 1.0, lead[-1]) * sd[ordered] + mu[ordered], lead)
    first = pm.Normal(
        "means_ordered",
        mu=mu_d[ordered],
        sigma=sd_d[ordered],
        shape=lead,
        transform=pm.distributions.transforms.ordered,
        initval=np.array(init),
    )
    parts: list[Any] = [None] * d
    if others:
        rest = pm.Normal(
            "means_rest", mu=mu_d[others], sigma=sd_d[others], shape=(*lead, len(others))
        )
        for n, j in enumerate(others):
            parts[j] = rest[..., n]
    parts[ordered] = first
    return pm.Deterministic("means", pt.stack(parts, axis=-1), dims=dims)


def build_bayesian_hmm(
    sequences: Any,
    n_states: int,
    *,
    lengths: Any = None,
    topology: str | Topology = "left-right",
    emission: str = "gaussian",
    covariance_type: str = "diag",
    n_mix: int = 2,
    priors: Any = None,
    order_feature: int | None = 0,
    likelihood: str = "op",
) -> pm.Model:
    """PyMC model of an HMM with the hidden states summed out.

    Parameters
    ----------
    sequences : array-like of shape (n_samples, n_features) or list of such arrays
        Finite data within the range of `bayes_intent._validation.check_scale` (magnitude up
        to 1e150, spread at least 1e-150); every sequence at least as long as the topology's
        shortest start-to-end path.
    n_states : int
    lengths : array-like of int, optional
        Sequence lengths when ``sequences`` is one concatenated array.
    topology : str or Topology
        Structural zeros of start, transition and end probabilities; they stay zero.
    emission : {"gaussian", "gmm"}
        One Gaussian per state, or a mixture of ``n_mix`` diagonal Gaussians per state.
    covariance_type : {"diag", "full"}
        "full" uses one LKJ Cholesky prior per state (``emission="gaussian"`` only).
    n_mix : int
        Mixture components per state for ``emission="gmm"``.
    priors : None, "default" or dict
        Keys ``startprob``, ``transmat``, ``weights`` (Dirichlet concentrations; scalars or
        arrays), ``means`` ((mean, std) of a Normal), ``sigma`` (HalfNormal scale of the
        per-state standard deviations), ``lkj_eta``. ``None`` (or missing keys) uses
        data-scaled defaults with a warning; ``"default"`` accepts them silently.
    order_feature : int or None
        Feature whose state means are ordered to remove label switching when the topology
        does not pin the labels (ignored for left-to-right topologies with one start state).
    likelihood : {"op", "scan"}
        The numba-kernel Op (default) or the pure-pytensor scan reference.

    Returns
    -------
    pymc.Model
        Free variables ``startprob_allowed`` / ``transmat_row{i}`` (Dirichlet over allowed entries),
        ``means`` or ``means_ordered`` / ``means_rest``, ``sigma`` or ``chol_cov{k}``,
        ``weights``; deterministics ``startprob``, ``transmat``, ``means``, ``covars``.

    Raises
    ------
    ValueError
        For data out of the float64-safe scale, sequences too short for the topology, prior
        scales or concentrations that are not positive and finite, and unknown options.

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.bayes.hmm_model import build_bayesian_hmm
    >>> X = np.random.default_rng(0).normal(size=(30, 1))
    >>> model = build_bayesian_hmm(X, 2, priors="default")
    >>> "hmm_loglik" in model.named_vars
    True
    """
    X, bounds = check_sequences(sequences, lengths, name="sequences")
    check_scale(X, "sequences")
    k = check_positive_int(n_states, "n_states")
    topo = resolve(topology, k)
    _check_emittable(bounds, topo)
    if emission not in ("gaussian", "gmm"):
        raise ValueError(f"`emission` must be 'gaussian' or 'gmm'; got {emission!r}")
    check_covariance_type(covariance_type)
    if emission == "gmm" and covariance_type == "full":
        raise ValueError(
            "`emission='gmm'` supports covariance_type='diag' only; use emission='gaussian' "
            "for full covariances"
        )
    if likelihood not in ("op", "scan"):
        raise ValueError(f"`likelihood` must be 'op' or 'scan'; got {likelihood!r}")
    m_mix = check_positive_int(n_mix, "n_mix")
    n, d = X.shape
    pinned = topo.is_left_to_right and int(topo.start_mask.sum()) == 1
    ordered = None
    if not pinned and order_feature is not None:
        if (
            isinstance(order_feature, bool)
            or not isinstance(order_feature, int | np.integer)
            or not 0 <= order_feature < d
        ):
            raise ValueError(
                f"`order_feature` must be a feature index in [0, {d}) or None; got "
                f"{order_feature!r}"
            )
        ordered = int(order_feature)
    pri = _resolve_priors(priors, X)
    mu0, sd0, sig = _check_prior_scales(pri, d)
    coords: dict[str, Any] = {
        "state": np.arange(k),
        "feature": np.arange(d),
        "state_to": np.arange(k),
        "mixture": np.arange(m_mix),
        "sequence": np.arange(bounds.size - 1),
    }
    data = {"X": X, "bounds": bounds, "prior_means_mu": mu0, "prior_means_sd": sd0,
            "prior_sigma": sig}  # fmt: skip
    with pm.Model(coords=coords) as model:
        Xc = pm.Data("X", X)
        mu_d, sd_d, sig_d = (pm.Data(n, np.array(data[n])) for n in _DATA_NAMES[2:])
        startprob, log_start = _dirichlet_rows("startprob", topo.start_mask, pri["startprob"], k)
        transmat, log_trans = _dirichlet_rows("transmat", topo.trans_mask, pri["transmat"], k)
        pm.Deterministic("startprob", startprob, dims="state")
        pm.Deterministic("transmat", transmat, dims=("state", "state_to"))
        if emission == "gaussian":
            means = _means((k, d), (mu0, mu_d), (sd0, sd_d), ordered, ("state", "feature"))
            if covariance_type == "diag":
                sigma = pm.HalfNormal("sigma", sigma=sig_d, dims=("state", "feature"))
                pm.Deterministic("covars", sigma**2, dims=("state", "feature"))
                z = (Xc[:, None, :] - means[None]) / sigma[None]
                log_lik = (
                    -0.5 * pt.sum(z**2, axis=-1)
                    - pt.sum(pt.log(sigma), axis=-1)
                    - 0.5 * d * _LOG_2PI
                )
            else:
                cols, covs = [], []
                for s in range(k):
                    chol, _, _ = pm.LKJCholeskyCov(
                        f"chol_cov{s}",
                        n=d,
                        eta=pri["lkj_eta"],
                        sd_dist=pm.HalfNormal.dist(sigma=sig_d),
                        compute_corr=True,
                    )
                    covs.append(chol @ chol.T)
                    r = pt.linalg.solve_triangular(chol, (Xc - means[s]).T, lower=True)
                    cols.append(
                        -0.5 * pt.sum(r**2, axis=0)
                        - pt.sum(pt.log(pt.diag(chol)))
                        - 0.5 * d * _LOG_2PI
                    )
                pm.Deterministic("covars", pt.stack(covs), dims=("state", "feature", "feature"))
                log_lik = pt.stack(cols, axis=1)
        else:
            weights, log_w = _mixture_weights(pri["weights"], k, m_mix)
            means = _means(
                (k, m_mix, d),
                (mu0, mu_d),
                (sd0, sd_d),
                ordered if ordered is not None else 0,
                ("state", "mixture", "feature"),
            )
            sigma = pm.HalfNormal("sigma", sigma=sig_d, dims=("state", "mixture", "feature"))
            pm.Deterministic("covars", sigma**2, dims=("state", "mixture", "feature"))
            z = (Xc[:, None, None, :] - means[None]) / sigma[None]
            comp = (
                -0.5 * pt.sum(z**2, axis=-1) - pt.sum(pt.log(sigma), axis=-1) - 0.5 * d * _LOG_2PI
            )
            log_lik = pt.logsumexp(comp + log_w[None], axis=-1)
        lend = topo.log_endprob()
        if likelihood == "op":
            loglik = hmm_loglik(log_start, log_trans, log_lik, pm.Data("bounds", bounds), lend)
        else:  # the scan unrolls one loop per sequence: offsets stay constants
            loglik = scan_loglik(log_start, log_trans, log_lik, bounds, lend)
            data.pop("bounds")
        pm.Potential("hmm_loglik", loglik)
    structure = repr(
        (k, d, m_mix, emission, covariance_type, ordered, likelihood, topo.start_mask.tolist(),
         topo.trans_mask.tolist(), lend.tolist(), None if likelihood == "op" else bounds.tolist(),
         *(np.asarray(pri[key], float).tolist() for key in ("startprob", "transmat", "weights",
                                                            "lkj_eta")))
    )  # fmt: skip
    model._bayes_intent_hmm = HMMModelInfo(
        X,
        bounds,
        topo,
        emission,
        covariance_type,
        m_mix,
        ordered,
        pri,
        structure,
        data,
        tuple(sorted(model.named_vars)),
    )
    return model


def _mixture_weights(conc: Any, k: int, m: int) -> tuple[pt.TensorVariable, pt.TensorVariable]:
    conc = check_positive_array(conc, "priors['weights']", (k, m))
    if m == 1:
        w = pt.ones((k, 1))
        pm.Deterministic("weights", w, dims=("state", "mixture"))
        return w, pt.zeros((k, 1))
    w = pm.Dirichlet("weights", a=conc, dims=("state", "mixture"))
    return w, pt.log(w)
