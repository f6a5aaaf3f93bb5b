"""Posteriors of many unit HMMs at once, one job per unit, on any executor.

A task language has one HMM per unit (REACH, POSITION, INSERT, ...); their posteriors are
independent, so each unit is one job. A job carries only plain data (the unit's sequences, its
number of states, the builder's and sampler's options and its own seed) and builds its PyMC
model where it runs: a model graph does not travel between processes, arrays do. Every unit
gets its own child of one `numpy.random.SeedSequence`, in the order the units are given, so
the draws do not depend on the executor nor on how many workers it has.
"""

from __future__ import annotations

from collections.abc import Mapping
from concurrent.futures import Executor
from typing import Any

import numpy as np
import xarray as xr

from bayes_intent._validation import check_positive_int
from bayes_intent.bayes.hmm_model import build_bayesian_hmm
from bayes_intent.bayes.posterior import sample_posterior

__all__ = ["sample_unit_posteriors"]

# options that name the job itself, not the model or the sampler
_RESERVED = ("sequences", "n_states", "model", "random_seed")


def _sample_unit(
    sequences: Any,
    n_states: int,
    build: dict[str, Any],
    seed: np.random.SeedSequence,
    sample: dict[str, Any],
) -> xr.DataTree:
    """One job: build the unit's model and sample it (module level, so processes can run it)."""
    model = build_bayesian_hmm(sequences, n_states, **build)
    return sample_posterior(model, random_seed=seed, **sample)


def _options(value: Any, name: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"`{name}` must be a dict of keyword arguments or None; got {value!r}")
    clash = sorted(set(value) & set(_RESERVED))
    if clash:
        raise ValueError(
            f"`{name}` must not set {clash}; give them as the arguments of "
            "sample_unit_posteriors itself"
        )
    return dict(value)


def sample_unit_posteriors(
    units: Mapping[str, Any],
    n_states: int | Mapping[str, int],
    *,
    build: Mapping[str, Any] | None = None,
    sample: Mapping[str, Any] | None = None,
    random_seed: Any = None,
    executor: Executor | None = None,
) -> dict[str, xr.DataTree]:
    """Sample the posterior of one HMM per unit, each unit one job on ``executor``.

    Parameters
    ----------
    units : mapping of str to sequences
        Per unit, what `build_bayesian_hmm` takes as ``sequences``: an array of shape
        (n_samples, n_features) or a list of such arrays (one per occurrence of the unit).
    n_states : int or mapping of str to int
        States of every unit's HMM, or per unit (a key for every unit).
    build : dict, optional
        Keyword arguments of `build_bayesian_hmm` shared by every unit (``topology``,
        ``priors``, ``covariance_type``, ...).
    sample : dict, optional
        Keyword arguments of `sample_posterior` shared by every unit (``draws``, ``tune``,
        ``chains``, ``cores``, ``sampler``, ...). With several jobs at once on one machine,
        ``cores=1`` keeps each job to one core.
    random_seed : None, int or numpy.random.SeedSequence
        One seed; unit ``i`` (in the order of ``units``) samples with its ``i``-th child.
    executor : concurrent.futures.Executor, optional
        Runs the units' jobs (a thread or process pool, or a Dask client's executor); default
        one after the other here. The result does not depend on it.

    Returns
    -------
    dict of str to xarray.DataTree
        Per unit, what `sample_posterior` returns for it, in the order of ``units``.

    Raises
    ------
    ValueError
        No units, a unit without a number of states, or options that clash with the
        arguments; and whatever `build_bayesian_hmm` raises for a unit's data (checked here,
        before any job is sent).
    TypeError
        ``units``, ``build``, ``sample`` or ``executor`` of the wrong kind.

    Examples
    --------
    >>> import numpy as np
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> rng = np.random.default_rng(0)
    >>> units = {"A": rng.normal(0, 1, (40, 1)), "B": rng.normal(3, 1, (40, 1))}
    >>> with ThreadPoolExecutor(2) as pool:  # doctest: +SKIP
    ...     posts = sample_unit_posteriors(units, 2, build={"priors": "default"},
    ...                                    sample={"draws": 200, "tune": 200, "chains": 2},
    ...                                    random_seed=0, executor=pool)
    >>> sorted(posts)  # doctest: +SKIP
    ['A', 'B']
    """
    if not isinstance(units, Mapping):
        raise TypeError(
            f"`units` must be a dict of unit name to sequences; got {type(units).__name__}"
        )
    if not units:
        raise ValueError("`units` must hold at least one unit; got an empty mapping")
    names = list(units)
    if isinstance(n_states, Mapping):
        missing = [u for u in names if u not in n_states]
        if missing:
            raise ValueError(
                f"`n_states` must give a number of states for every unit; missing {missing}"
            )
        states = {u: check_positive_int(n_states[u], f"n_states[{u!r}]") for u in names}
    else:
        k = check_positive_int(n_states, "n_states")
        states = dict.fromkeys(names, k)
    build_kw, sample_kw = _options(build, "build"), _options(sample, "sample")
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise TypeError(
            "`executor` must be a concurrent.futures.Executor (something with .submit) or "
            f"None; got {executor!r}"
        )
    # bad data fail here, with the unit's name, not later inside a worker
    for u in names:
        try:
            build_bayesian_hmm(units[u], states[u], **build_kw)
        except (ValueError, TypeError) as err:
            raise type(err)(f"unit {u!r}: {err}") from err
    root = (
        random_seed
        if isinstance(random_seed, np.random.SeedSequence)
        else np.random.SeedSequence(random_seed)
    )
    seeds = root.spawn(len(names))
    jobs = [
        (units[u], states[u], build_kw, s, sample_kw) for u, s in zip(names, seeds, strict=True)
    ]
    if executor is None:
        outs = [_sample_unit(*job) for job in jobs]
    else:
        futures = [executor.submit(_sample_unit, *job) for job in jobs]
        outs = [f.result() for f in futures]
    return dict(zip(names, outs, strict=True))
