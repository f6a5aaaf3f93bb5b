"""Batches of sequences split into groups for several threads, and put back together.

A kernel call over many sequences splits them into groups of whole sequences
(:func:`plan`), runs the same kernel on every group (the compiled kernels release the
GIL; :func:`run` spreads the groups over up to :func:`get_num_threads` threads) and
combines the groups' results in group order: per-sequence and per-row outputs go to
their places (:func:`scatter`), counts and statistics are summed.  The groups depend only
on the batch (its sequence lengths and state count), never on the number of threads, so
a result is bit-identical whether one thread or several computed it, and from run to run.
A batch too small to pay for a thread stays whole and runs on the calling thread.

Examples
--------
>>> import numpy as np
>>> from bayes_intent.hmm.kernels import batching
>>> bounds = np.arange(0, 64 * 2000 + 1, 2000)
>>> groups = batching.plan(bounds, 20)
>>> len(groups), sorted(int(q) for g in groups for q in g.seqs) == list(range(64))
(8, True)
"""

from __future__ import annotations

import threading
from typing import Literal, NamedTuple

import numpy as np

from bayes_intent.hmm.kernels.buffers import buffer
from bayes_intent.hmm.kernels.constants import LANES_KP_MAX
from bayes_intent.hmm.kernels.simd.primitives import VW, padded_width
from bayes_intent.hmm.kernels.threads import (
    ENV_VAR,
    available_cores,
    get_num_threads,
    in_batch,
    num_threads,
    run,
    set_num_threads,
)

__all__ = [
    "ENV_VAR",
    "GROUP_WORK",
    "Group",
    "MAX_GROUPS",
    "OPS",
    "ROW_COST",
    "available_cores",
    "gather",
    "get_num_threads",
    "in_batch",
    "num_threads",
    "plan",
    "run",
    "scatter",
    "set_num_threads",
]

GROUP_WORK = 1 << 21
"""Least work (rows times ``K * padded K + ROW_COST``) of a group: 1-2 ms of posteriors.

Below twice this a batch stays whole: a kernel call costs 30-200 microseconds besides its
recursions (conversion of the model, buffers), and waking a pool thread some tens more,
which a smaller group does not win back.
"""

ROW_COST = 64
"""Work per row besides the ``K * padded K`` of the recursions (emissions, bookkeeping)."""

MAX_GROUPS = 8
"""Most groups per batch (a power of two): enough to balance uneven lengths on a few
cores, few enough that the per-call costs stay small when one thread runs them all (at
60 states a kernel call costs about 0.15 ms besides its recursions: 6 % of Viterbi over
100 sequences of 500 samples cut into 16 groups)."""


OPS = ("posteriors", "score", "viterbi")
"""Kernels whose way through a batch `plan` follows (forward and backward: posteriors')."""

Op = Literal["posteriors", "score", "viterbi"]


def lane_unit(op: Op, n_states: int) -> int:
    """Sequences per vector pass of kernel `op` at `n_states` states (8, or 1: one at a time).

    Posteriors run eight sequences per pass up to ``LANES_KP_MAX`` padded states, Viterbi
    up to 8 states, and the forward pass of :func:`score` at any size (dense models; sparse
    ones take the posteriors' way or one at a time, for which runs of eight are only
    coarser).
    """
    kp = padded_width(n_states)
    if op == "score":
        return VW
    if op == "viterbi":
        return VW if kp == VW else 1
    return VW if kp <= LANES_KP_MAX else 1


class Group(NamedTuple):
    """One group of a split batch: which sequences, and where their rows are.

    Attributes
    ----------
    seqs : ndarray of shape (n,), int64
        Sequence indices, ascending.
    rows : slice or ndarray of shape (n_ranges, 2), int64
        Rows of the group in the batch: a slice when its sequences are adjacent, else the
        ``[start, end)`` row ranges of its runs of adjacent sequences (rows are then
        gathered into a copy, :func:`gather`, and results written back, :func:`scatter`).
    bounds : ndarray of shape (n + 1,), int64
        Offsets of the group's sequences within its own rows.
    """

    seqs: np.ndarray
    rows: slice | np.ndarray
    bounds: np.ndarray


def gather(arr: np.ndarray, group: Group, name: str = "batch_in") -> np.ndarray:
    """The group's rows of `arr` (a view when they are adjacent, else a C-contiguous copy).

    A 2-D float64 copy goes into the calling thread's work buffer `name` (valid until the
    thread's next gather into it): a fresh array of a few MiB per group costs page faults
    comparable to the kernel call it feeds.

    Parameters
    ----------
    arr : ndarray of shape (N, ...)
    group : Group
    name : str, default "batch_in"
        Work buffer to use for a 2-D float64 copy.

    Returns
    -------
    ndarray of shape (group.bounds[-1], ...)
    """
    if isinstance(group.rows, slice):
        return arr[group.rows]
    parts = [arr[r0:r1] for r0, r1 in group.rows.tolist()]
    if arr.ndim != 2 or arr.dtype != np.float64:
        return np.concatenate(parts)
    return np.concatenate(parts, out=buffer(name, int(group.bounds[-1]), arr.shape[1]))


def scatter(out: np.ndarray, group: Group, part: np.ndarray) -> None:
    """Write a group's rows `part` (from :func:`gather`'s order) into `out` in place.

    Parameters
    ----------
    out : ndarray of shape (N, ...)
    group : Group
    part : ndarray of shape (group.bounds[-1], ...)
    """
    if isinstance(group.rows, slice):
        out[group.rows] = part
        return
    at = 0
    for r0, r1 in group.rows.tolist():
        out[r0:r1] = part[at : at + r1 - r0]
        at += r1 - r0


_PLANS: dict[tuple[bytes, int, int, int, int], list[Group]] = {}
_PLANS_KEEP = 32
_PLANS_LOCK = threading.Lock()


def plan(bounds: np.ndarray, n_states: int, op: Op = "posteriors") -> list[Group]:
    """Split a batch into groups of whole sequences of about equal work, largest first.

    The groups depend only on the sequence lengths, `n_states` and `op`, not on the thread
    count, so results are the same with any number of threads.  Where kernel `op` runs
    eight sequences of similar length per vector pass (longest first, :func:`lane_unit`),
    the sequences are dealt out in runs of eight consecutive sequences of that order: a
    pass is as long as its longest lane and costs the same with fewer lanes, so a run's
    work is its longest sequence times eight (a group of adjacent sequences would mix
    lengths and pad every pass to its longest; split into fewer than eight, a batch would
    lose the passes).  Where the kernel takes one sequence at a time the runs are single
    sequences.  Runs are given, heaviest first, to the group with the least work so far
    (a static longest-processing-time schedule).  A row's work is
    ``K * padded K + ROW_COST``.

    The number of groups is a power of two, at most ``MAX_GROUPS`` and at most one per
    ``GROUP_WORK`` of work: equal groups then load 2 or 4 threads evenly to the end (with
    three groups on two threads one thread would idle a third of the time).  The groups
    are returned heaviest first: the threads take groups in that order, so the last ones
    to start are the smallest and the threads finish together.  A batch with less than
    ``2 * GROUP_WORK`` work stays whole (one group).

    Parameters
    ----------
    bounds : ndarray of shape (n_seq + 1,), int64
        Row offsets of the sequences (checked by the caller).
    n_states : int
    op : {"posteriors", "score", "viterbi"}, default "posteriors"
        The kernel the groups will run (forward and backward: "posteriors").

    Returns
    -------
    list of Group
        In a fixed order; the sequences of all groups together are each sequence once.

    Examples
    --------
    >>> import numpy as np
    >>> [g.seqs.tolist() for g in plan(np.array([0, 10, 20]), 3)]
    [[0, 1]]
    """
    if op not in OPS:
        raise ValueError(f"`op` must be one of {OPS}; got {op!r}")
    unit = lane_unit(op, n_states)
    # EM plans the same batch every iteration: keep the last few plans (they are small)
    key = (
        np.ascontiguousarray(bounds, dtype=np.int64).tobytes(),
        int(n_states),
        unit,
        GROUP_WORK,
        MAX_GROUPS,
    )
    with _PLANS_LOCK:
        known = _PLANS.get(key)
    if known is None:
        known = _plan(bounds, n_states, unit)
        with _PLANS_LOCK:
            if len(_PLANS) >= _PLANS_KEEP:
                del _PLANS[next(iter(_PLANS))]
            _PLANS[key] = known
    return known


def _plan(bounds: np.ndarray, n_states: int, unit: int) -> list[Group]:
    n_seq = int(bounds.shape[0]) - 1
    n_rows = int(bounds[-1] - bounds[0]) if n_seq > 0 else 0
    whole = [Group(np.arange(max(n_seq, 0)), slice(0, n_rows), bounds - bounds[0])]
    if n_seq < 2:
        return whole
    lens = np.diff(bounds)
    # the kernels' own order (longest first, stable), cut into runs of `unit` sequences
    order = np.argsort(-lens, kind="mergesort")
    firsts = np.arange(0, n_seq, unit)
    run_work = lens[order][firsts] * unit * (n_states * padded_width(n_states) + ROW_COST)
    n_groups = _n_groups(int(run_work.sum()), firsts.shape[0])
    if n_groups < 2:
        return whole
    # longest processing time first: the runs are already in decreasing work
    load = np.zeros(n_groups, dtype=np.int64)
    group_of_run = np.empty(firsts.shape[0], dtype=np.int64)
    for r in range(firsts.shape[0]):
        g = int(np.argmin(load))
        group_of_run[r] = g
        load[g] += run_work[r]
    group_of_seq = np.repeat(group_of_run, unit)[:n_seq]
    return [
        _group(bounds, lens, np.sort(order[group_of_seq == g]))
        for g in np.argsort(-load, kind="mergesort").tolist()
    ]


def _n_groups(work: int, n_units: int) -> int:
    """A power of two of groups, at most ``MAX_GROUPS``, one per ``GROUP_WORK``, one per unit."""
    most = min(MAX_GROUPS, work // GROUP_WORK, n_units)
    return 1 << (most.bit_length() - 1) if most >= 2 else 1


def _group(bounds: np.ndarray, lens: np.ndarray, seqs: np.ndarray) -> Group:
    local = np.zeros(seqs.shape[0] + 1, dtype=np.int64)
    np.cumsum(lens[seqs], out=local[1:])
    # runs of adjacent sequences are adjacent rows
    breaks = np.flatnonzero(np.diff(seqs) != 1)
    first = np.concatenate(([seqs[0]], seqs[breaks + 1]))
    last = np.concatenate((seqs[breaks], [seqs[-1]]))
    ranges = np.stack((bounds[first], bounds[last + 1]), axis=1)
    rows: slice | np.ndarray = ranges
    if ranges.shape[0] == 1:
        rows = slice(int(ranges[0, 0]), int(ranges[0, 1]))
    return Group(seqs, rows, local)
