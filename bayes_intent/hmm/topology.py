"""HMM topologies as structural masks: where a sequence may start, move and end.

A `Topology` holds three boolean masks. Transitions outside ``trans_mask`` are structural
zeros: the initial matrices put no probability there and, since EM re-estimates a
probability in proportion to its current value, they stay exactly 0 through training.

- `ergodic`: every state may start, follow any state and end.
- `left_right`: start in state 0, move forward by at most ``max_jump`` states, end anywhere
  or only in the last state.
- `linear`: the left-right unit that is chained into larger networks (HTK's model with
  entry and exit null states): entered in state 0, left from the last state only.
- `custom`: any masks, checked so that every state can be reached and can reach an end.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_intent._validation import check_positive_int

__all__ = ["Topology", "custom", "ergodic", "left_right", "linear", "resolve"]


def _bool_mask(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"`{name}` must be a boolean (or 0/1) array; got dtype {arr.dtype}")
    if arr.shape != shape:
        raise ValueError(f"`{name}` must have shape {shape}; got {arr.shape}")
    if arr.dtype.kind != "b" and not np.all((arr == 0) | (arr == 1)):
        raise ValueError(f"`{name}` must hold only booleans or 0/1; got {arr.tolist()}")
    out = np.array(arr, dtype=bool)
    out.setflags(write=False)
    return out


def _reachable(adjacency: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """States reachable from ``sources`` (inclusive) along ``adjacency`` (breadth-first)."""
    seen = sources.copy()
    queue = deque(np.flatnonzero(sources).tolist())
    while queue:
        i = queue.popleft()
        for j in np.flatnonzero(adjacency[i] & ~seen):
            seen[j] = True
            queue.append(int(j))
    return seen


@dataclass(frozen=True, eq=False)
class Topology:
    """Allowed starts, transitions and ends of an HMM.

    Parameters
    ----------
    start_mask : array-like of bool of shape (n_states,)
        States a sequence may start in.
    trans_mask : array-like of bool of shape (n_states, n_states)
        ``trans_mask[i, j]``: the move ``i -> j`` is allowed.
    end_mask : array-like of bool of shape (n_states,)
        States a sequence may end in.
    name : str
        Label used in messages and files.

    Examples
    --------
    >>> topo = left_right(3, end="last")
    >>> topo.min_length(), topo.initial_transmat(expected_duration=4.0)[0].tolist()
    (3, [0.75, 0.25, 0.0])
    """

    start_mask: np.ndarray
    trans_mask: np.ndarray
    end_mask: np.ndarray
    name: str = "custom"

    def __post_init__(self) -> None:
        start = np.asarray(self.start_mask)
        if start.ndim != 1 or start.size == 0:
            raise ValueError(
                f"`start_mask` must be 1-D of shape (n_states,) with n_states >= 1; got shape "
                f"{start.shape}"
            )
        k = start.size
        object.__setattr__(self, "start_mask", _bool_mask("start_mask", start, (k,)))
        object.__setattr__(self, "trans_mask", _bool_mask("trans_mask", self.trans_mask, (k, k)))
        object.__setattr__(self, "end_mask", _bool_mask("end_mask", self.end_mask, (k,)))
        if not isinstance(self.name, str):
            raise TypeError(f"`name` must be a string; got {self.name!r}")
        if not self.start_mask.any():
            raise ValueError("`start_mask` must allow at least one start state; got none")
        if not self.end_mask.any():
            raise ValueError("`end_mask` must allow at least one end state; got none")
        stuck = np.flatnonzero(~self.trans_mask.any(axis=1))
        if stuck.size:
            raise ValueError(
                f"`trans_mask` row(s) {stuck.tolist()} allow no move at all; every state needs "
                "at least one allowed transition (a self-loop counts)"
            )
        unreachable = np.flatnonzero(~_reachable(self.trans_mask, self.start_mask))
        if unreachable.size:
            raise ValueError(
                f"state(s) {unreachable.tolist()} can never be reached from a start state "
                f"(start states {np.flatnonzero(self.start_mask).tolist()}); allow a start "
                "or a transition into them, or drop them"
            )
        dead = np.flatnonzero(~_reachable(self.trans_mask.T, self.end_mask))
        if dead.size:
            raise ValueError(
                f"state(s) {dead.tolist()} can never reach an end state (end states "
                f"{np.flatnonzero(self.end_mask).tolist()}); allow ending in them or a "
                "transition toward an end state"
            )

    @property
    def n_states(self) -> int:
        """Number of states."""
        return int(self.start_mask.size)

    @property
    def is_left_to_right(self) -> bool:
        """Whether no transition goes backward (``trans_mask`` is upper triangular)."""
        return not bool(np.any(np.tril(self.trans_mask, k=-1)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Topology):
            return NotImplemented
        return (
            self.name == other.name
            and np.array_equal(self.start_mask, other.start_mask)
            and np.array_equal(self.trans_mask, other.trans_mask)
            and np.array_equal(self.end_mask, other.end_mask)
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Topology(name={self.name!r}, n_states={self.n_states})"

    def min_length(self) -> int:
        """Fewest samples a sequence needs: the shortest path from a start to an end state.

        Every visited state emits one sample, so a path of ``n`` states has length ``n``.

        Returns
        -------
        int
            At least 1.
        """
        # masks are read-only, so the answer is computed once (fit asks on every call)
        cached = self.__dict__.get("_min_length")
        if cached is None:
            cached = self._shortest_path_length()
            object.__setattr__(self, "_min_length", cached)
        return cached

    def _shortest_path_length(self) -> int:
        dist = np.full(self.n_states, -1, dtype=np.int64)
        queue: deque[int] = deque()
        for s in np.flatnonzero(self.start_mask):
            dist[s] = 1
            queue.append(int(s))
        while queue:
            i = queue.popleft()
            for j in np.flatnonzero(self.trans_mask[i] & (dist < 0)):
                dist[j] = dist[i] + 1
                queue.append(int(j))
        return int(dist[self.end_mask].min())

    def initial_startprob(self) -> np.ndarray:
        """Uniform over the allowed start states; shape (n_states,)."""
        p = self.start_mask.astype(np.float64)
        return p / p.sum()

    def initial_transmat(self, expected_duration: Any = None) -> np.ndarray:
        """Row-stochastic starting transition matrix with zeros where masked.

        Parameters
        ----------
        expected_duration : float or array-like of shape (n_states,), optional
            Expected time in each state, in samples (>= 1). Where a self-loop is allowed it
            gets ``a_ii = 1 - 1 / d`` and the other allowed moves share the rest equally (a
            state whose only move is its self-loop keeps ``a_ii = 1``). ``None``: every row
            is uniform over its allowed moves.

        Returns
        -------
        ndarray of shape (n_states, n_states)
        """
        mask = self.trans_mask
        allowed = mask.astype(np.float64)
        if expected_duration is None:
            return allowed / allowed.sum(axis=1, keepdims=True)
        d = _check_duration(expected_duration, self.n_states)
        k = self.n_states
        self_loop = np.diag(mask).copy()
        others = allowed.copy()
        np.fill_diagonal(others, 0.0)
        n_other = others.sum(axis=1)
        stay = np.where(self_loop, 1.0 - 1.0 / d, 0.0)
        stay = np.where(n_other == 0, 1.0, stay)
        with np.errstate(divide="ignore", invalid="ignore"):
            out = others * np.where(n_other > 0, (1.0 - stay) / n_other, 0.0)[:, None]
        out[np.arange(k), np.arange(k)] = stay
        return out

    def log_endprob(self) -> np.ndarray:
        """0 where a sequence may end, ``-inf`` elsewhere; shape (n_states,)."""
        return np.where(self.end_mask, 0.0, -np.inf)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable form (lists of booleans)."""
        return {
            "name": self.name,
            "start_mask": self.start_mask.tolist(),
            "trans_mask": self.trans_mask.tolist(),
            "end_mask": self.end_mask.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Topology:
        """Inverse of `to_dict` (validated)."""
        if not isinstance(data, dict):
            raise TypeError(
                f"`data` must be a dict from Topology.to_dict; got {type(data).__name__}"
            )
        missing = [key for key in ("start_mask", "trans_mask", "end_mask") if key not in data]
        if missing:
            raise ValueError(f"`data` lacks the topology field(s) {missing}")
        return cls(
            start_mask=np.asarray(data["start_mask"], dtype=bool),
            trans_mask=np.asarray(data["trans_mask"], dtype=bool),
            end_mask=np.asarray(data["end_mask"], dtype=bool),
            name=str(data.get("name", "custom")),
        )


def _check_duration(value: Any, n_states: int) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"`expected_duration` must be numeric; got dtype {arr.dtype}")
    arr = np.broadcast_to(arr.astype(np.float64), (n_states,)) if arr.ndim == 0 else arr
    if arr.shape != (n_states,):
        raise ValueError(
            f"`expected_duration` must be a number or have shape ({n_states},) = (n_states,); "
            f"got {np.shape(value)}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 1):
        raise ValueError(
            f"`expected_duration` must be finite and >= 1 sample; got {np.asarray(arr).tolist()}"
        )
    return np.asarray(arr, dtype=np.float64)


def ergodic(n_states: int) -> Topology:
    """Fully connected: start, move and end anywhere.

    Parameters
    ----------
    n_states : int

    Returns
    -------
    Topology
    """
    k = check_positive_int(n_states, "n_states")
    full = np.ones(k, dtype=bool)
    return Topology(full, np.ones((k, k), dtype=bool), full, name="ergodic")


def left_right(n_states: int, max_jump: int = 1, end: str = "any") -> Topology:
    """Bakis left-to-right model: start in state 0, ``i -> j`` for ``i <= j <= i + max_jump``.

    Parameters
    ----------
    n_states : int
    max_jump : int, default=1
        Largest forward move (1: no skips).
    end : {"any", "last"}, default="any"
        ``"last"`` forces sequences to end in the last state.

    Returns
    -------
    Topology
    """
    k = check_positive_int(n_states, "n_states")
    jump = check_positive_int(max_jump, "max_jump")
    if end not in ("any", "last"):
        raise ValueError(f"`end` must be 'any' or 'last'; got {end!r}")
    return _forward(k, jump, end_last=end == "last", name="left-right")


def linear(n_states: int, skip: bool = False) -> Topology:
    """Sequential unit for chaining: entered in state 0, left from the last state only.

    The masks equal ``left_right(n_states, 2 if skip else 1, end="last")``; the name tells a
    network builder that this unit is meant to be joined through entry/exit null states.

    Parameters
    ----------
    n_states : int
    skip : bool, default=False
        Also allow skipping one state (``i -> i + 2``).

    Returns
    -------
    Topology
    """
    k = check_positive_int(n_states, "n_states")
    if not isinstance(skip, bool | np.bool_):
        raise TypeError(f"`skip` must be a bool; got {skip!r}")
    return _forward(k, 2 if skip else 1, end_last=True, name="linear")


def _forward(k: int, jump: int, end_last: bool, name: str) -> Topology:
    i, j = np.indices((k, k))
    trans = (j >= i) & (j <= i + jump)
    start = np.zeros(k, dtype=bool)
    start[0] = True
    end_mask = np.zeros(k, dtype=bool) if end_last else np.ones(k, dtype=bool)
    end_mask[-1] = True
    return Topology(start, trans, end_mask, name=name)


def custom(
    start_mask: Any, trans_mask: Any, end_mask: Any = None, name: str = "custom"
) -> Topology:
    """Topology from explicit masks.

    Parameters
    ----------
    start_mask : array-like of bool of shape (n_states,)
    trans_mask : array-like of bool of shape (n_states, n_states)
    end_mask : array-like of bool of shape (n_states,), optional
        Default: every state may end.
    name : str, default="custom"

    Returns
    -------
    Topology
    """
    if end_mask is None:
        end_mask = np.ones(np.asarray(start_mask).shape, dtype=bool)
    return Topology(start_mask, trans_mask, end_mask, name=name)


_NAMES = {
    "ergodic": "ergodic",
    "left-right": "left-right",
    "left_right": "left-right",
    "linear": "linear",
}


def resolve(topology: str | Topology, n_states: int) -> Topology:
    """Turn a topology name or object into a `Topology` of ``n_states`` states.

    Parameters
    ----------
    topology : {"ergodic", "left-right", "linear"} or Topology
        Names build the default of that family (``left_right(n_states)``,
        ``linear(n_states)``).
    n_states : int

    Returns
    -------
    Topology
    """
    k = check_positive_int(n_states, "n_states")
    if isinstance(topology, Topology):
        if topology.n_states != k:
            raise ValueError(
                f"`topology` has {topology.n_states} states but `n_states` is {k}; give "
                "matching sizes"
            )
        return topology
    if isinstance(topology, str):
        key = _NAMES.get(topology.strip().lower())
        if key == "ergodic":
            return ergodic(k)
        if key == "left-right":
            return left_right(k)
        if key == "linear":
            return linear(k)
        raise ValueError(
            f"`topology` must be 'ergodic', 'left-right', 'linear' or a Topology; got {topology!r}"
        )
    raise TypeError(
        f"`topology` must be a string or a Topology; got {type(topology).__name__} {topology!r}"
    )
