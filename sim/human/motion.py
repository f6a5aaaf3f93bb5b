"""Hand trajectories as chains of minimum-jerk moves along curved paths.

A `HandPlan` is a list of pieces, each a move (start -> end through an optional control
point, a quadratic Bezier path timed by the minimum-jerk profile, so the speed is bell
shaped as in human reaching) or a hold (stay, optionally with a small oscillation for
scratching or idle sway). Every piece carries a label and a finger closure (0 open, 1 closed)
reached at its end, so one plan gives hand position, closure and ground-truth label at any
time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["HandPlan", "Piece", "minimum_jerk"]


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk time scaling ``10 s^3 - 15 s^4 + 6 s^5`` of a phase in [0, 1].

    Parameters
    ----------
    s : ndarray
        Phase, clipped to [0, 1].

    Returns
    -------
    ndarray
        Path parameter of the same shape, 0 at s=0 and 1 at s=1 with zero velocity and
        acceleration at both ends.
    """
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass(frozen=True)
class Piece:
    """One move or hold of a hand plan.

    Parameters
    ----------
    t0, t1 : float
        Start and end time, s.
    start, end : ndarray of shape (3,)
        Positions at ``t0`` and ``t1``.
    via : ndarray of shape (3,) or None
        Bezier control point (None: straight line).
    label : str
        Ground-truth label of the piece's frames.
    grip0, grip1 : float
        Finger closure at ``t0`` and ``t1``.
    wiggle : ndarray of shape (3,) or None
        Amplitude vector of a sinusoidal oscillation added during the piece.
    wiggle_hz : float
        Its frequency.
    """

    t0: float
    t1: float
    start: np.ndarray
    end: np.ndarray
    via: np.ndarray | None
    label: str
    grip0: float
    grip1: float
    wiggle: np.ndarray | None = None
    wiggle_hz: float = 0.0


@dataclass
class HandPlan:
    """A hand's timeline of moves and holds, built by appending.

    Parameters
    ----------
    start : array-like of shape (3,)
        Initial palm position.
    grip : float, default 0.0
        Initial finger closure.
    label : str, default "rest"
        Label used by `hold` when none is given.

    Examples
    --------
    >>> plan = HandPlan([0.0, 0.3, 0.75])
    >>> plan.move([0.1, 0.4, 0.8], 1.0, "reach").hold(0.5, "rest")
    HandPlan(n_pieces=2, duration=1.50)
    """

    start: Any
    grip: float = 0.0
    label: str = "rest"
    pieces: list[Piece] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.start = np.asarray(self.start, dtype=float).copy()
        if self.start.shape != (3,):
            raise ValueError(f"`start` must be a 3-vector; got shape {self.start.shape}")

    def __repr__(self) -> str:
        return f"HandPlan(n_pieces={len(self.pieces)}, duration={self.duration:.2f})"

    @property
    def duration(self) -> float:
        """End time of the last piece, s."""
        return self.pieces[-1].t1 if self.pieces else 0.0

    @property
    def position(self) -> np.ndarray:
        """Position at the end of the plan, shape (3,)."""
        return self.pieces[-1].end if self.pieces else self.start

    @property
    def closure(self) -> float:
        """Finger closure at the end of the plan."""
        return self.pieces[-1].grip1 if self.pieces else self.grip

    def move(
        self,
        end: Any,
        duration: float,
        label: str,
        *,
        via: Any = None,
        grip: float | None = None,
    ) -> HandPlan:
        """Append a minimum-jerk move to ``end`` taking ``duration`` s (returns self)."""
        if not duration > 0:
            raise ValueError(f"`duration` must be positive; got {duration!r}")
        t0 = self.duration
        self.pieces.append(
            Piece(
                t0,
                t0 + float(duration),
                self.position.copy(),
                np.asarray(end, dtype=float).copy(),
                None if via is None else np.asarray(via, dtype=float).copy(),
                label,
                self.closure,
                self.closure if grip is None else float(grip),
            )
        )
        return self

    def hold(
        self,
        duration: float,
        label: str | None = None,
        *,
        grip: float | None = None,
        wiggle: Any = None,
        wiggle_hz: float = 0.0,
    ) -> HandPlan:
        """Append a hold at the current position, optionally oscillating (returns self)."""
        if not duration > 0:
            raise ValueError(f"`duration` must be positive; got {duration!r}")
        t0 = self.duration
        p = self.position.copy()
        self.pieces.append(
            Piece(
                t0,
                t0 + float(duration),
                p,
                p,
                None,
                self.label if label is None else label,
                self.closure,
                self.closure if grip is None else float(grip),
                None if wiggle is None else np.asarray(wiggle, dtype=float).copy(),
                float(wiggle_hz),
            )
        )
        return self

    def extend_to(self, t_end: float, label: str | None = None) -> HandPlan:
        """Hold until ``t_end`` if the plan is shorter (returns self)."""
        if t_end > self.duration + 1e-9:
            self.hold(t_end - self.duration, label)
        return self

    def evaluate(self, times: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample the plan.

        Parameters
        ----------
        times : array-like of shape (n_samples,)
            Times in s; before 0 the start is held, after the end the last position.

        Returns
        -------
        position : ndarray of shape (n_samples, 3)
        closure : ndarray of shape (n_samples,)
        labels : ndarray of shape (n_samples,) of str
        """
        t = np.asarray(times, dtype=float)
        pos = np.tile(self.position, (t.size, 1))
        grip = np.full(t.size, self.closure)
        labels = np.full(t.size, self.pieces[-1].label if self.pieces else self.label, dtype=object)
        before = t < 0
        pos[before] = self.start
        grip[before] = self.grip
        for pc in self.pieces:
            m = (t >= pc.t0) & (t < pc.t1)
            if not np.any(m):
                continue
            s = (t[m] - pc.t0) / (pc.t1 - pc.t0)
            u = minimum_jerk(s)[:, None]
            if pc.via is None:
                p = pc.start + u * (pc.end - pc.start)
            else:
                p = (1 - u) ** 2 * pc.start + 2 * u * (1 - u) * pc.via + u**2 * pc.end
            if pc.wiggle is not None and pc.wiggle_hz > 0:
                # Fade in and out so the hold joins its neighbours without a jump.
                env = np.sin(np.pi * s)[:, None] ** 2
                p = p + env * np.sin(2 * np.pi * pc.wiggle_hz * (t[m] - pc.t0))[:, None] * pc.wiggle
            pos[m] = p
            grip[m] = pc.grip0 + u[:, 0] * (pc.grip1 - pc.grip0)
            labels[m] = pc.label
        return pos, grip, labels.astype(str)
