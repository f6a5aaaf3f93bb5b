"""Silence: a quiescence unit found by a motion threshold, and optional short pauses.

Quiescent stretches are the frames whose motion (for example the translation increments or
the forces) has an L2 norm below a threshold (:func:`bayes_intent.features.quiescence`); a
unit trained on them models the rests between gestemes. A short pause is a one-state unit
that may follow any unit of a network (HTK's ``sp``); :func:`insert_optional` puts it there.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from bayes_intent.features import quiescence
from bayes_intent.network.graph import WordNetwork
from bayes_intent.network.training import train_unit
from bayes_intent.network.units import UnitHMM

__all__ = ["insert_optional", "quiescence_labels", "quiescent_segments", "train_quiescence"]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()
    return list(zip(starts, stops, strict=True))


def _check_lists(sequences: Any, motion: Any) -> tuple[list[np.ndarray], list[np.ndarray]]:
    if isinstance(sequences, np.ndarray) or not isinstance(sequences, Sequence) or not sequences:
        raise ValueError("`sequences` must be a non-empty list of (n_samples_i, n_features) arrays")
    seqs = [np.asarray(s, dtype=np.float64) for s in sequences]
    mot = seqs if motion is None else [np.asarray(m, dtype=np.float64) for m in motion]
    if len(mot) != len(seqs) or any(
        m.shape[0] != s.shape[0] for m, s in zip(mot, seqs, strict=False)
    ):
        raise ValueError("`motion` must give one array per sequence with the same number of frames")
    return seqs, mot


def quiescent_segments(
    sequences: Sequence[np.ndarray],
    threshold: float,
    *,
    motion: Sequence[np.ndarray] | None = None,
    min_duration: int = 3,
) -> list[np.ndarray]:
    """The stretches of the recordings where the motion norm stays below ``threshold``.

    Parameters
    ----------
    sequences : list of ndarray of shape (n_samples_i, n_features)
        Features the quiescence unit will model.
    threshold : float
        Frames with ``||motion_t||_2 < threshold`` are quiescent.
    motion : list of ndarray of shape (n_samples_i,) or (n_samples_i, n_channels), optional
        What the threshold is applied to; ``sequences`` themselves if None.
    min_duration : int, default 3
        Shorter quiet runs are ignored.

    Returns
    -------
    list of ndarray of shape (n_samples_j, n_features)
    """
    seqs, mot = _check_lists(sequences, motion)
    out: list[np.ndarray] = []
    for s, m in zip(seqs, mot, strict=True):
        mask = quiescence(m, threshold, min_duration=min_duration)
        out.extend(s[a:b] for a, b in _runs(mask))
    return out


def quiescence_labels(
    frame_labels: Sequence[Any],
    motion: Sequence[np.ndarray],
    threshold: float,
    *,
    label: str = "QUIESCENT",
    min_duration: int = 3,
) -> list[np.ndarray]:
    """Relabel quiescent frames (motion norm below ``threshold``) as ``label``.

    Parameters
    ----------
    frame_labels : list of array-like of shape (n_samples_i,)
    motion : list of ndarray of shape (n_samples_i,) or (n_samples_i, n_channels)
    threshold : float
    label : str, default "QUIESCENT"
    min_duration : int, default 3

    Returns
    -------
    list of ndarray of object, shape (n_samples_i,)
    """
    if len(frame_labels) != len(motion):
        raise ValueError(
            f"`frame_labels` has {len(frame_labels)} recordings but `motion` has {len(motion)}"
        )
    out = []
    for i, (lab, m) in enumerate(zip(frame_labels, motion, strict=True)):
        arr = np.asarray(lab, dtype=object).copy()
        mask = quiescence(m, threshold, min_duration=min_duration)
        if mask.shape != arr.shape:
            raise ValueError(
                f"`motion[{i}]` has {mask.size} frames but `frame_labels[{i}]` has {arr.size}"
            )
        arr[mask] = label
        out.append(arr)
    return out


def train_quiescence(
    sequences: Sequence[np.ndarray],
    threshold: float,
    *,
    motion: Sequence[np.ndarray] | None = None,
    n_states: int = 3,
    n_mix: int = 1,
    min_duration: int = 3,
    name: str = "QUIESCENT",
    random_state: Any = None,
) -> UnitHMM:
    """Train a quiescence unit on the segments found by the motion threshold.

    Parameters
    ----------
    sequences, threshold, motion, min_duration
        As in :func:`quiescent_segments`.
    n_states : int, default 3
    n_mix : int, default 1
    name : str, default "QUIESCENT"
    random_state : None, int, SeedSequence or Generator

    Returns
    -------
    UnitHMM
    """
    segs = quiescent_segments(sequences, threshold, motion=motion, min_duration=min_duration)
    if not segs:
        raise ValueError(
            f"no quiescent stretch of at least {min_duration} frames below `threshold` "
            f"{threshold!r}; raise the threshold or lower `min_duration`"
        )
    return train_unit(name, segs, n_states, n_mix, random_state=random_state)


def insert_optional(
    network: WordNetwork, unit: str, *, exclude: Sequence[str] = (), log_weight: float = 0.0
) -> WordNetwork:
    """A copy of ``network`` where ``unit`` may optionally follow every unit node.

    Parameters
    ----------
    network : WordNetwork
    unit : str
        The unit to insert (e.g. a short pause).
    exclude : sequence of str
        Units not followed by ``unit`` (e.g. silence itself).
    log_weight : float, default 0
        Log weight on the arc into ``unit`` (a grammar weight: scaled by ``grammar_scale``).

    Returns
    -------
    WordNetwork
    """
    skip = {unit, *exclude}
    net = WordNetwork(list(network.labels), [], network.start, network.end)
    redirect: dict[int, int] = {}
    for node, lab in enumerate(network.labels):
        if lab is None or lab in skip:
            continue
        before, after = net.add_node(None), net.add_node(None)
        pause = net.add_node(unit)
        net.add_arc(node, before)
        net.add_arc(before, pause, log_weight)
        net.add_arc(pause, after)
        net.add_arc(before, after)
        redirect[node] = after
    for src, dst, w in network.arcs:
        net.add_arc(redirect.get(src, src), dst, w)
    return net
