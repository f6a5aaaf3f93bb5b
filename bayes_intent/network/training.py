"""Unit training: isolated (HInit/HRest) from labelled segments, embedded (HERest) on recordings.

Isolated training of one unit: uniform segmentation, a few rounds of Viterbi re-segmentation,
Baum-Welch on the segments (the core `GMMHMM` with a linear topology), then mixture splitting
one component at a time. The exit probability of a unit, which the core estimators do not have,
is the HRest estimate: segments per expected occupancy of the exit state.

Embedded re-estimation trains all units at once on whole recordings given only their label
sequences: each recording's transcript becomes a linear network, its null nodes are summed out
(exact for a linear network) and the core posteriors kernel gives the expected counts, which
are split back into per-unit transition, entry, exit and emission statistics.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bayes_intent._validation import (
    check_positive_float,
    check_positive_int,
    check_probability,
    check_random_state,
    check_sequences,
)
from bayes_intent.exceptions import ConvergenceWarning
from bayes_intent.hmm import GMMHMM, kernels
from bayes_intent.hmm.topology import linear
from bayes_intent.network.compile import CompiledNetwork
from bayes_intent.network.graph import linear_network
from bayes_intent.network.units import UnitHMM

__all__ = ["embedded_reestimate", "train_unit"]


def _min_length(n_states: int, skip: bool) -> int:
    return (n_states + 1) // 2 if skip else n_states


def train_unit(
    name: str,
    segments: Sequence[np.ndarray],
    n_states: int = 5,
    n_mix: int = 1,
    *,
    skip: bool = False,
    n_viterbi: int = 3,
    n_iter: int = 10,
    covariance_type: str = "diag",
    var_floor: float = 1e-3,
    random_state: Any = None,
) -> UnitHMM:
    """Train one unit from its labelled segments (HInit, HRest, then HHEd-style splitting).

    Parameters
    ----------
    name : str
        Unit label.
    segments : list of ndarray of shape (n_samples_i, n_features)
        Examples of the unit; those shorter than the topology allows are dropped.
    n_states : int, default 5
        Emitting states (linear left-right).
    n_mix : int, default 1
        Gaussian components per state, grown by splitting.
    skip : bool, default False
        Allow skipping a state.
    n_viterbi : int, default 3
        Viterbi re-segmentation rounds before Baum-Welch.
    n_iter : int, default 10
        Baum-Welch iterations after initialization and after each split.
    covariance_type : {"diag", "full"}
    var_floor : float, default 1e-3
    random_state : None, int, SeedSequence or Generator

    Returns
    -------
    UnitHMM
    """
    n_states = check_positive_int(n_states, "n_states")
    n_mix = check_positive_int(n_mix, "n_mix")
    n_viterbi = check_positive_int(n_viterbi, "n_viterbi", minimum=0)
    n_iter = check_positive_int(n_iter, "n_iter", minimum=0)
    var_floor = check_positive_float(var_floor, "var_floor")
    rng = check_random_state(random_state)
    need = _min_length(n_states, skip)
    segs = [np.asarray(s, dtype=np.float64) for s in segments]
    segs = [s for s in segs if s.ndim == 2 and s.shape[0] >= need]
    if not segs:
        raise ValueError(
            f"unit {name!r} has no training segment of at least {need} frames (the length its "
            f"{n_states}-state topology needs); use fewer states, `skip=True`, or more data"
        )
    X = np.concatenate(segs)
    lengths = np.array([s.shape[0] for s in segs])
    model = GMMHMM(
        n_states,
        1,
        covariance_type,
        topology=linear(n_states, skip=skip),
        n_iter=0,
        init="uniform",
        var_floor=var_floor,
        random_state=rng,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        model.fit(X, lengths)
        for _ in range(n_viterbi):
            _viterbi_resegment(model, X, lengths, rng)
        model.set_params(init="keep", n_iter=n_iter)
        model.fit(X, lengths)
        while model.n_mix < n_mix:
            model.emission_ = model._gmm.split_heaviest(rng)
            model.n_mix += 1
            model.fit(X, lengths)
    return _unit_from_model(name, model, X, lengths)


def _viterbi_resegment(model: GMMHMM, X: np.ndarray, lengths: np.ndarray, rng: Any) -> None:
    """One HInit round: best paths, then emissions and transitions re-estimated from them."""
    _, states = model.decode(X, lengths)
    model.emission_.init_from_assignments(X, states, rng)
    k = model.n_states
    counts = np.zeros((k, k))
    bounds = np.concatenate([[0], np.cumsum(lengths)])
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        np.add.at(counts, (states[a : b - 1], states[a + 1 : b]), 1.0)
    counts = np.where(model.topology_.trans_mask, counts, 0.0)
    rows = counts.sum(axis=1, keepdims=True)
    model.transmat_ = np.where(rows > 0, counts / np.where(rows > 0, rows, 1.0), model.transmat_)


def _unit_from_model(name: str, model: GMMHMM, X: np.ndarray, lengths: np.ndarray) -> UnitHMM:
    k = model.n_states
    occ = model.predict_proba(X, lengths).sum(axis=0)
    trans = model.transmat_.copy()
    exitprob = np.zeros(k)
    # every segment leaves the unit once, from the last state, after its last frame
    exitprob[-1] = min(lengths.size / max(occ[-1], 1e-300), 1.0 - 1e-6)
    trans[-1] *= 1.0 - exitprob[-1]
    return UnitHMM(name, model.startprob_, trans, exitprob, model.emission_)


def embedded_reestimate(
    units: Mapping[str, UnitHMM],
    sequences: Sequence[np.ndarray],
    transcripts: Sequence[Sequence[str]],
    n_iter: int = 2,
    min_exit: float = 1e-6,
) -> list[float]:
    """Re-estimate all units together on whole recordings (HERest); units change in place.

    Parameters
    ----------
    units : mapping of str to UnitHMM
    sequences : list of ndarray of shape (n_samples_i, n_features)
    transcripts : list of list of str
        Unit label sequence of each recording.
    n_iter : int, default 2
        EM iterations.
    min_exit : float, default 1e-6
        Smallest exit probability kept for a state that could exit before.

    Returns
    -------
    list of float
        Total log-likelihood of the recordings before each iteration (recordings the current
        models cannot explain are skipped and not counted).
    """
    if len(sequences) != len(transcripts):
        raise ValueError(
            f"`sequences` has {len(sequences)} recordings but `transcripts` has {len(transcripts)}"
        )
    n_iter = check_positive_int(n_iter, "n_iter", minimum=0)
    min_exit = check_probability(min_exit, "min_exit", open_low=True, open_high=True)
    history: list[float] = []
    for _ in range(n_iter):
        acc = {
            u: {
                "em": unit.emission.new_stats(),
                "trans": np.zeros((unit.n_states, unit.n_states)),
                "entry": np.zeros(unit.n_states),
                "exit": np.zeros(unit.n_states),
            }
            for u, unit in units.items()
        }
        total = 0.0
        for i, (X, transcript) in enumerate(zip(sequences, transcripts, strict=True)):
            X = check_sequences(X, name=f"sequences[{i}]")[0]
            net = CompiledNetwork(linear_network(list(transcript)), units)
            ls, lt, le = net.expand("sum")
            ll = np.ascontiguousarray(net.log_likelihood(X)[:, net.state_col])
            bounds = np.array([0, X.shape[0]], dtype=np.int64)
            lp, gamma, tc, sc = kernels.posteriors(ls, lt, le, ll, bounds)
            if not np.isfinite(lp[0]):
                continue
            total += float(lp[0])
            _accumulate(net, X, gamma, tc, sc, le, acc)
        history.append(total)
        for u, unit in units.items():
            _m_step(unit, acc[u], min_exit)
    return history


def _accumulate(net: CompiledNetwork, X, gamma, tc, sc, le, acc) -> None:  # noqa: ANN001
    last = X.shape[0] - 1
    per_unit: dict[int, np.ndarray] = {}
    for word in np.unique(net.state_word):
        idx = np.flatnonzero(net.state_word == word)
        idx = idx[np.argsort(net.state_local[idx])]
        u = int(net.state_unit[idx[0]])
        a = acc[net.units[u].name]
        inside = np.zeros(net.n_emit, dtype=bool)
        inside[idx] = True
        a["trans"] += tc[np.ix_(idx, idx)]
        a["exit"] += tc[np.ix_(idx, ~inside)].sum(axis=1) + np.where(
            le[idx] > -np.inf, gamma[last, idx], 0.0
        )
        a["entry"] += tc[np.ix_(~inside, idx)].sum(axis=0) + sc[idx]
        g = per_unit.setdefault(u, np.zeros((X.shape[0], idx.size)))
        g += gamma[:, idx]
    for u, g in per_unit.items():
        unit = net.units[u]
        unit.emission.accumulate(acc[unit.name]["em"], X, g)


def _m_step(unit: UnitHMM, a: dict[str, Any], min_exit: float) -> None:
    if a["entry"].sum() <= 0:
        return  # unit unused in these recordings: keep it as it is
    start = np.where(unit.startprob > 0, a["entry"], 0.0)
    if start.sum() > 0:
        unit.startprob = start / start.sum()
    counts = np.concatenate(
        [
            np.where(unit.transmat > 0, a["trans"], 0.0),
            np.where(unit.exitprob > 0, a["exit"], 0.0)[:, None],
        ],
        axis=1,
    )
    rows = counts.sum(axis=1)
    for i in np.flatnonzero(rows > 0):
        row = counts[i] / rows[i]
        if unit.exitprob[i] > 0 and row[-1] < min_exit:
            row[-1] = min_exit
            row /= row.sum()
        unit.transmat[i] = row[:-1]
        unit.exitprob[i] = row[-1]
    unit.emission.m_step(a["em"])
    unit.validate()
