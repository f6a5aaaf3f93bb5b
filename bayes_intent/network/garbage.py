"""Garbage models and merged gesture HMMs for continuous recognition.

* A GMM garbage model: one emitting state with a Gaussian mixture, trained on non-gesture
  frames (:func:`gmm_garbage`).
* An HMM garbage model: a small ergodic HMM trained on non-gesture segments
  (:func:`hmm_garbage`).
* :func:`merge_units` concatenates units into one ordinary HMM (block transitions, entry into
  the first states of any unit from the exit states of any unit), which is what a loop
  network over the units compiles to.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_intent._validation import check_random_state, check_sequences, split_sequences
from bayes_intent.exceptions import ConvergenceWarning
from bayes_intent.hmm import GMMHMM, kernels
from bayes_intent.hmm.emissions import Emission
from bayes_intent.network.compile import Segment
from bayes_intent.network.composite import ConcatenatedEmission
from bayes_intent.network.units import UnitHMM

__all__ = ["GARBAGE", "MergedHMM", "gmm_garbage", "hmm_garbage", "merge_units"]

GARBAGE = "__garbage__"


def _segments(segments: Any, name: str = "segments") -> list[np.ndarray]:
    if isinstance(segments, np.ndarray) or not isinstance(segments, Sequence) or not segments:
        raise ValueError(f"`{name}` must be a non-empty list of (n_samples_i, n_features) arrays")
    return [check_sequences(s, name=f"{name}[{i}]")[0] for i, s in enumerate(segments)]


def _check_counts(**counts: Any) -> None:
    for arg, value in counts.items():
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise ValueError(f"`{arg}` must be a positive integer; got {value!r}")


def _fit_garbage(
    segments: Sequence[np.ndarray],
    n_states: int,
    n_mix: int,
    covariance_type: str,
    n_iter: int,
    var_floor: float,
    random_state: Any,
) -> tuple[GMMHMM, np.ndarray, np.ndarray]:
    """The garbage fitting both kinds share: an ergodic GMM-HMM on the stacked segments."""
    segs = _segments(segments)
    _check_counts(n_states=n_states, n_mix=n_mix)
    X = np.concatenate(segs)
    lengths = np.array([s.shape[0] for s in segs])
    model = GMMHMM(
        int(n_states),
        int(n_mix),
        covariance_type,
        topology="ergodic",
        n_iter=n_iter,
        var_floor=var_floor,
        random_state=check_random_state(random_state),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        model.fit(X, lengths)
    return model, X, lengths


def _exit_from_posteriors(
    model: GMMHMM, X: np.ndarray, lengths: np.ndarray, floor: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """HRest-style exit estimate: each segment leaves once, from the state of its last frame."""
    gamma = model.predict_proba(X, lengths)
    last = np.cumsum(lengths) - 1
    exits = gamma[last].sum(axis=0)
    occ = gamma.sum(axis=0)
    exitprob = np.clip(exits / np.maximum(occ, 1e-300), floor, 1.0 - floor)
    trans = model.transmat_ * (1.0 - exitprob)[:, None]
    return trans, exitprob


def gmm_garbage(
    segments: Sequence[np.ndarray],
    n_mix: int = 4,
    *,
    name: str = GARBAGE,
    covariance_type: str = "diag",
    n_iter: int = 50,
    var_floor: float = 1e-3,
    random_state: Any = None,
) -> UnitHMM:
    """A one-state garbage unit with a Gaussian-mixture emission.

    Parameters
    ----------
    segments : list of ndarray of shape (n_samples_i, n_features)
        Non-gesture motion.
    n_mix : int, default 4
        Mixture components.
    name : str, default "__garbage__"
    covariance_type : {"diag", "full"}
    n_iter : int, default 50
        EM iterations.
    var_floor : float, default 1e-3
    random_state : None, int, SeedSequence or Generator

    Returns
    -------
    UnitHMM
        One state whose exit probability is the number of segments over the number of frames
        (the maximum-likelihood geometric duration).
    """
    model, X, lengths = _fit_garbage(
        segments, 1, n_mix, covariance_type, n_iter, var_floor, random_state
    )
    exit_p = float(np.clip(lengths.size / X.shape[0], 1e-6, 1.0 - 1e-6))
    return UnitHMM(
        name, np.ones(1), np.array([[1.0 - exit_p]]), np.array([exit_p]), model.emission_
    )


def hmm_garbage(
    segments: Sequence[np.ndarray],
    n_states: int = 3,
    n_mix: int = 1,
    *,
    name: str = GARBAGE,
    covariance_type: str = "diag",
    n_iter: int = 30,
    var_floor: float = 1e-3,
    random_state: Any = None,
) -> UnitHMM:
    """An ergodic HMM garbage unit trained on non-gesture segments.

    Parameters
    ----------
    segments : list of ndarray of shape (n_samples_i, n_features)
        Non-gesture motion, one array per stretch between gestures.
    n_states : int, default 3
    n_mix : int, default 1
    name : str, default "__garbage__"
    covariance_type : {"diag", "full"}
    n_iter : int, default 30
    var_floor : float, default 1e-3
    random_state : None, int, SeedSequence or Generator

    Returns
    -------
    UnitHMM
        Entered by the fitted start distribution; every state may exit, with the HRest-style
        estimate (expected segment ends in the state over its expected occupancy).
    """
    model, X, lengths = _fit_garbage(
        segments, n_states, n_mix, covariance_type, n_iter, var_floor, random_state
    )
    trans, exitprob = _exit_from_posteriors(model, X, lengths)
    return UnitHMM(name, model.startprob_, trans, exitprob, model.emission_)


@dataclass
class MergedHMM:
    """Units concatenated into one ordinary HMM.

    Attributes
    ----------
    startprob : ndarray of shape (n_states,)
    transmat : ndarray of shape (n_states, n_states)
        Within-unit transitions plus, from every state that can exit, entry into any unit.
    endprob : ndarray of shape (n_states,)
        Probability of ending the sequence after each state (the exit probabilities).
    emission : Emission
        The units' emissions side by side.
    state_unit : ndarray of int64, shape (n_states,)
        Index of the unit owning each state.
    names : list of str
    """

    startprob: np.ndarray
    transmat: np.ndarray
    endprob: np.ndarray
    emission: Emission
    state_unit: np.ndarray
    names: list[str]

    def log_params(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Logs of start, transition and end probabilities (log 0 = -inf)."""
        with np.errstate(divide="ignore"):
            return np.log(self.startprob), np.log(self.transmat), np.log(self.endprob)

    def decode(self, X: Any, lengths: Any = None) -> list[Segment] | list[list[Segment]]:
        """Viterbi path as unit segments.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features), or list of such arrays
            One recording, several concatenated (with `lengths`), or a list of them.
        lengths : array-like of int, optional

        Returns
        -------
        list of Segment, or list of list of Segment
            The runs of frames in one unit's states (a unit left and entered again at once
            is one segment: the merged transitions do not tell re-entry from staying); their
            scores sum to the path's log probability. Empty if no path exists. One list
            for one recording given without `lengths`, else one per recording.
        """
        seqs, single = split_sequences(X, lengths)
        out = [self._decode_one(x) for x in seqs]
        return out[0] if single else out

    def _decode_one(self, X: np.ndarray) -> list[Segment]:
        ls, lt, le = self.log_params()
        ll = np.ascontiguousarray(self.emission.log_likelihood(X))
        lp, path = kernels.viterbi(ls, lt, le, ll, np.array([0, X.shape[0]], dtype=np.int64))
        if not np.isfinite(lp[0]):
            return []
        # each frame's share of the path score: entry or transition, emission, and the end
        frame_ll = ll[np.arange(path.size), path]
        frame_score = frame_ll.copy()
        frame_score[0] += ls[path[0]]
        frame_score[1:] += lt[path[:-1], path[1:]]
        frame_score[-1] += le[path[-1]]
        unit = self.state_unit[path]
        starts = np.r_[0, np.flatnonzero(unit[1:] != unit[:-1]) + 1]
        ends = np.r_[starts[1:], path.size]
        return [
            Segment(
                self.names[unit[a]],
                int(a),
                int(b),
                float(frame_score[a:b].sum()),
                float(frame_ll[a:b].sum()),
            )
            for a, b in zip(starts, ends, strict=True)
        ]


def merge_units(
    units: Sequence[UnitHMM], unit_prior: Sequence[float] | None = None, *, end: bool = True
) -> MergedHMM:
    """Concatenate units into one HMM: leaving any unit enters any unit.

    Parameters
    ----------
    units : sequence of UnitHMM
    unit_prior : sequence of float, optional
        Probability of entering each unit (at the start and after every exit); uniform if
        None. Must sum to one.
    end : bool, default True
        Let the sequence end after any exit; if False the exit mass goes to re-entry only and
        ``endprob`` is zero.

    Returns
    -------
    MergedHMM
        ``transmat[i, j] = a_ij`` inside a unit plus ``exit_i * prior_v * start_v[j]`` for
        state ``j`` of unit ``v``, so every row of ``transmat`` sums to one. ``endprob`` repeats
        the exit probabilities as the weight of ending after a state (as in the loop network,
        where an exit may either re-enter a unit or end the sequence); it is zero if ``end`` is
        False.
    """
    if not units or not all(isinstance(u, UnitHMM) for u in units):
        raise TypeError("`units` must be a non-empty list of UnitHMM")
    n_u = len(units)
    if unit_prior is None:
        prior = np.full(n_u, 1.0 / n_u)
    else:
        prior = np.asarray(unit_prior, dtype=np.float64)
        if prior.shape != (n_u,) or np.any(prior < 0) or not np.isclose(prior.sum(), 1.0):
            raise ValueError(
                f"`unit_prior` must be {n_u} non-negative numbers summing to 1; got {unit_prior!r}"
            )
    sizes = [u.n_states for u in units]
    offs = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    n = int(offs[-1])
    start = np.concatenate([p * u.startprob for p, u in zip(prior, units, strict=True)])
    exitp = np.concatenate([u.exitprob for u in units])
    trans = np.outer(exitp, start)
    for i, u in enumerate(units):
        trans[offs[i] : offs[i + 1], offs[i] : offs[i + 1]] += u.transmat
    state_unit = np.repeat(np.arange(n_u, dtype=np.int64), sizes)
    return MergedHMM(
        start,
        trans,
        exitp.copy() if end else np.zeros(n),
        ConcatenatedEmission([u.emission for u in units]),
        state_unit,
        [u.name for u in units],
    )
