"""Minimum durations for unit HMMs: each state's self-loop preceded by a chain of copies.

A linear unit of ``K`` states takes at least ``K`` frames, whatever its training segments
looked like, so a decoder may explain a few frames of a long unit as a short visit to another
one (an insertion). Expanding state ``k`` into ``m_k`` copies in a chain (copy ``i`` goes to
copy ``i + 1`` with probability 1, the last copy keeps the state's self-loop and its way out)
makes every pass through the unit last at least ``sum(m_k)`` frames. The copies share their
state's emission column, so decoding cost grows with the number of network states only, and
the self-loop of the last copy is lowered so that the expected time in each state is
unchanged (``m_k - 1`` forced frames plus a geometric stay of mean ``1 / (1 - a_kk) - m_k +
1``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from bayes_intent._validation import check_positive_float, check_positive_int
from bayes_intent.hmm.emissions import Emission, FrozenEmission
from bayes_intent.network.units import UnitHMM

__all__ = ["RepeatedEmission", "duration_floor", "expand_min_duration", "state_copies"]


class RepeatedEmission(FrozenEmission):
    """The states of another emission, each used by one or more expanded states.

    Parameters
    ----------
    inner : Emission
    index : array-like of int, shape (n_states,)
        The ``inner`` state behind each state of this emission.

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.hmm.emissions import GaussianEmission
    >>> em = RepeatedEmission(GaussianEmission(np.zeros((2, 1)), np.ones((2, 1))), [0, 0, 1])
    >>> em.log_likelihood(np.zeros((4, 1))).shape
    (4, 3)
    """

    kind = "repeated"

    def __init__(self, inner: Emission, index: Any) -> None:
        super().__init__(inner)
        idx = np.asarray(index)
        if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"`index` must be a non-empty 1-D array of int; got {index!r}")
        if idx.min() < 0 or idx.max() >= inner.n_states:
            raise ValueError(
                f"`index` must name states of `inner` (0 to {inner.n_states - 1}); got "
                f"{idx.min()} to {idx.max()}"
            )
        self.index = idx.astype(np.int64)
        self.n_states = int(idx.size)

    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """The wrapped emission's columns, one per expanded state."""
        return np.ascontiguousarray(self.inner.log_likelihood(X)[:, self.index])

    def frozen_log_likelihood(self) -> Any:
        """Return `log_likelihood` itself: the column selection is not fused."""
        return self.log_likelihood

    def sample(self, states: np.ndarray, rng: Any) -> np.ndarray:
        """Draws from the wrapped states behind ``states``."""
        return self.inner.sample(self.index[np.asarray(states)], rng)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The wrapped arrays (prefixed ``inner.``) and ``index``."""
        return super().to_arrays() | {"index": self.index}

    @classmethod
    def from_arrays(cls, config: dict[str, Any], arrays: dict[str, np.ndarray]) -> RepeatedEmission:
        """Rebuild the wrapped emission and its index."""
        inner = FrozenEmission.from_arrays(config, arrays).inner
        return cls(inner, arrays["index"])

    def __repr__(self) -> str:
        return f"RepeatedEmission({self.inner!r}, index={self.index.tolist()})"


def duration_floor(segments: Sequence[np.ndarray], fraction: float = 0.5) -> int:
    """Rule of thumb for a unit's minimum duration: a share of its shortest training segment.

    Parameters
    ----------
    segments : sequence of ndarray of shape (n_samples_i, n_features)
        The unit's labelled training segments.
    fraction : float, default 0.5
        Share of the shortest segment's length (``> 0``): a unit is never decoded shorter
        than half of its shortest training example.

    Returns
    -------
    int
        ``floor(fraction * min(len(segment)))``, at least 1.

    Examples
    --------
    >>> import numpy as np
    >>> duration_floor([np.zeros((30, 2)), np.zeros((21, 2))])
    10
    """
    fraction = check_positive_float(fraction, "fraction")
    if len(segments) == 0:
        raise ValueError("`segments` must hold at least one training segment; got none")
    shortest = min(int(np.shape(s)[0]) for s in segments)
    return max(1, int(fraction * shortest))


def state_copies(unit: UnitHMM, min_frames: int) -> np.ndarray:
    """Copies of each state that make a pass through ``unit`` last at least ``min_frames``.

    The frames are shared out in proportion to the states' expected stays ``1 / (1 - a_kk)``
    (largest remainders rounded up, so the copies add up to ``min_frames``), at least one
    copy per state and never more than a state's expected stay, so that the expected
    durations can be kept; a unit whose expected duration is below ``min_frames`` gets as
    many copies as that allows.

    Parameters
    ----------
    unit : UnitHMM
    min_frames : int

    Returns
    -------
    ndarray of int64, shape (n_states,)
    """
    min_frames = check_positive_int(min_frames, "min_frames")
    stay = 1.0 / np.maximum(1.0 - np.diag(unit.transmat), 1e-12)
    cap = np.maximum(1.0, np.floor(stay))
    share = min_frames * stay / stay.sum()
    m = np.clip(np.floor(share), 1.0, cap)
    while m.sum() < min_frames:
        room = m < cap
        if not room.any():
            break
        m[np.argmax(np.where(room, share - m, -np.inf))] += 1
    return m.astype(np.int64)


def expand_min_duration(unit: UnitHMM, min_frames: int) -> UnitHMM:
    """The unit with each state expanded into a chain of copies (see the module notes).

    Parameters
    ----------
    unit : UnitHMM
    min_frames : int
        Wanted minimum duration; a linear unit without skips then takes at least
        ``state_copies(unit, min_frames).sum()`` frames: ``min_frames``, unless the unit's
        expected duration is shorter, and never fewer than before.

    Returns
    -------
    UnitHMM
        The same unit when no state needs a copy; else a unit of ``state_copies(...).sum()``
        states, named like ``unit``, whose emission is a `RepeatedEmission` of ``unit``'s.

    Examples
    --------
    >>> import numpy as np
    >>> from bayes_intent.hmm.emissions import GaussianEmission
    >>> u = UnitHMM.linear("A", GaussianEmission(np.zeros((2, 1)), np.ones((2, 1))), self_loop=0.9)
    >>> u.min_length(), expand_min_duration(u, 12).min_length()
    (2, 12)
    """
    m = state_copies(unit, min_frames)
    k = unit.n_states
    if np.all(m == 1):
        return unit
    first = np.concatenate([[0], np.cumsum(m)[:-1]])
    last = first + m - 1
    n = int(m.sum())
    start = np.zeros(n)
    start[first] = unit.startprob
    trans = np.zeros((n, n))
    exitp = np.zeros(n)
    for s in range(k):
        for c in range(m[s] - 1):
            trans[first[s] + c, first[s] + c + 1] = 1.0
        a = float(unit.transmat[s, s])
        a_new = a
        if m[s] > 1:
            # the geometric part keeps the expected stay 1 / (1 - a) over all the copies
            a_new = min(max(1.0 - 1.0 / (1.0 / (1.0 - a) - (m[s] - 1)), 0.0), a)
        scale = (1.0 - a_new) / (1.0 - a)
        row = unit.transmat[s] * scale
        row[s] = 0.0
        # the way out of a state starts from its last copy, into the other states' first
        trans[last[s], first] = row
        trans[last[s], last[s]] = a_new
        exitp[last[s]] = unit.exitprob[s] * scale
    index = np.repeat(np.arange(k), m)
    return UnitHMM(unit.name, start, trans, exitp, RepeatedEmission(unit.emission, index))
