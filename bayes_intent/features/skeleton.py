"""Skeleton-tracker features: torso-centred, shoulder-width scaled, optionally with velocities.

Every step is causal, so the same code serves recorded and live data: the torso position of
the current frame is subtracted, the body orientation (shoulder line and spine) and the
shoulder width are estimated from the first ``n_init`` frames (a running estimate until
then) and then frozen, and velocities are backward differences over the actual time step
(tracker frames may be dropped). Channels are named ``<joint>_x``, ``<joint>_y``,
``<joint>_z``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from bayes_intent.data.recording import Recording

__all__ = ["SKELETON_JOINTS", "SkeletonFeatures", "skeleton_features"]

#: Joints of the upper-body trackers, as channel prefixes.
SKELETON_JOINTS: tuple[str, ...] = (
    "spine",
    "neck",
    "head",
    "shoulder_left",
    "elbow_left",
    "wrist_left",
    "hand_left",
    "shoulder_right",
    "elbow_right",
    "wrist_right",
    "hand_right",
)


def _axis(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else v


class SkeletonFeatures:
    """Streaming torso-centred skeleton features.

    Parameters
    ----------
    channels : sequence of str
        Channel names of the incoming frames (``<joint>_x`` ...).
    joints : sequence of str, optional
        Joints to output (default: every joint found except the torso joint).
    torso : str, default "spine"
        Joint used as the origin.
    shoulders : tuple of str, default ("shoulder_left", "shoulder_right")
        Joints whose distance is the scale and whose line is the body x axis.
    neck : str, default "neck"
        Joint that with the torso gives the body's up axis.
    n_init : int, default 10
        Frames over which orientation and shoulder width are estimated.
    rotate : bool, default True
        Express coordinates in the body frame (x: left to right shoulder, z: up the spine,
        y: forward); False keeps the sensor axes.
    scale : bool, default True
        Divide by the shoulder width.
    velocities : bool, default False
        Append the per-second change of every output coordinate.

    Examples
    --------
    >>> feats = SkeletonFeatures(recording.channels)          # doctest: +SKIP
    >>> for t, frame in zip(recording.time, recording.data):  # doctest: +SKIP
    ...     x = feats.update(frame, t)
    """

    def __init__(
        self,
        channels: Sequence[str],
        joints: Sequence[str] | None = None,
        *,
        torso: str = "spine",
        shoulders: tuple[str, str] = ("shoulder_left", "shoulder_right"),
        neck: str = "neck",
        n_init: int = 10,
        rotate: bool = True,
        scale: bool = True,
        velocities: bool = False,
    ) -> None:
        chans = list(channels)
        present = [j for j in SKELETON_JOINTS if all(f"{j}_{a}" in chans for a in "xyz")]
        extra = sorted({c[:-2] for c in chans if c[-2:] in ("_x", "_y", "_z")} - set(present))
        present += [j for j in extra if all(f"{j}_{a}" in chans for a in "xyz")]
        for name, joint in (
            ("torso", torso),
            ("neck", neck),
            ("shoulders", shoulders[0]),
            ("shoulders", shoulders[1]),
        ):
            if joint not in present:
                raise ValueError(
                    f"`{name}` joint {joint!r} has no x/y/z channels; the frames have joints "
                    f"{present}"
                )
        if joints is None:
            joints = [j for j in present if j != torso]
        joints = list(joints)
        missing = [j for j in joints if j not in present]
        if missing:
            raise ValueError(f"`joints` {missing} have no x/y/z channels; available: {present}")
        if isinstance(n_init, bool) or not isinstance(n_init, int | np.integer) or n_init < 1:
            raise ValueError(f"`n_init` must be a positive integer; got {n_init!r}")

        def cols(j: str) -> list[int]:
            return [chans.index(f"{j}_{a}") for a in "xyz"]

        self.joints = tuple(joints)
        self._cols = np.array([cols(j) for j in joints])
        self._torso = np.array(cols(torso))
        self._neck = np.array(cols(neck))
        self._shoulders = (np.array(cols(shoulders[0])), np.array(cols(shoulders[1])))
        self.n_init = int(n_init)
        self.rotate = bool(rotate)
        self.scale = bool(scale)
        self.velocities = bool(velocities)
        self.n_channels = len(chans)
        self.reset()

    @property
    def feature_names(self) -> tuple[str, ...]:
        """Names of the output columns."""
        pos = tuple(f"{j}_{a}" for j in self.joints for a in "xyz")
        return pos + tuple(f"d_{n}" for n in pos) if self.velocities else pos

    @property
    def n_features(self) -> int:
        """Number of output columns."""
        return len(self.feature_names)

    def reset(self) -> None:
        """Forget the body estimate and the previous frame (start of a new sequence)."""
        self._n_seen = 0
        self._sum_width = 0.0
        self._sum_across = np.zeros(3)
        self._sum_up = np.zeros(3)
        self._prev: np.ndarray | None = None
        self._prev_t: float | None = None

    @property
    def shoulder_width(self) -> float:
        """Current shoulder-width estimate (sensor units)."""
        return self._sum_width / max(self._n_seen, 1)

    def _rotation(self) -> np.ndarray:
        x = _axis(self._sum_across)
        up = self._sum_up - (self._sum_up @ x) * x
        z = _axis(up)
        y = np.cross(z, x)
        return np.stack([x, y, z])

    def update(self, frame: Any, t: float | None = None) -> np.ndarray:
        """Features of one frame.

        Parameters
        ----------
        frame : array-like of shape (n_channels,)
            One tracker frame in the channel order given at construction.
        t : float, optional
            Its time stamp in s (needed for velocities; default: frames 1 s apart).

        Returns
        -------
        ndarray of shape (n_features,)
        """
        f = np.asarray(frame, dtype=float)
        if f.shape != (self.n_channels,):
            raise ValueError(f"`frame` must have shape ({self.n_channels},); got {f.shape}")
        if self._n_seen < self.n_init:
            left, right = f[self._shoulders[0]], f[self._shoulders[1]]
            self._sum_width += float(np.linalg.norm(right - left))
            self._sum_across += right - left
            self._sum_up += f[self._neck] - f[self._torso]
            self._n_seen += 1
        rel = f[self._cols] - f[self._torso]
        if self.rotate:
            rel = rel @ self._rotation().T
        if self.scale:
            rel = rel / max(self.shoulder_width, 1e-9)
        out = rel.ravel()
        if not self.velocities:
            return out
        if t is None:
            t_now = 0.0 if self._prev_t is None else self._prev_t + 1.0
        else:
            t_now = float(t)
        if self._prev is None or self._prev_t is None or t_now <= self._prev_t:
            vel = np.zeros_like(out)
        else:
            vel = (out - self._prev) / (t_now - self._prev_t)
        self._prev, self._prev_t = out, t_now
        return np.concatenate([out, vel])

    def transform(self, frames: Any, times: Any = None) -> np.ndarray:
        """Features of a sequence, computed frame by frame (after `reset`).

        Parameters
        ----------
        frames : array-like of shape (n_samples, n_channels)
        times : array-like of shape (n_samples,), optional
            Time stamps (s).

        Returns
        -------
        ndarray of shape (n_samples, n_features)
        """
        x = np.asarray(frames, dtype=float)
        if x.ndim != 2:
            raise ValueError(f"`frames` must be 2-D (n_samples, n_channels); got shape {x.shape}")
        ts = np.arange(x.shape[0], dtype=float) if times is None else np.asarray(times, float)
        self.reset()
        return np.array(
            [self.update(row, float(tt)) for row, tt in zip(x, ts, strict=True)]
        ).reshape(x.shape[0], self.n_features)


def skeleton_features(
    recording: Recording,
    joints: Sequence[str] | None = (
        "elbow_left",
        "wrist_left",
        "hand_left",
        "elbow_right",
        "wrist_right",
        "hand_right",
    ),
    *,
    n_init: int = 10,
    rotate: bool = True,
    scale: bool = True,
    velocities: bool = False,
) -> np.ndarray:
    """Torso-centred, shoulder-width scaled joint coordinates of a tracker recording.

    Parameters
    ----------
    recording : Recording
        Channels ``<joint>_x/_y/_z`` including spine, neck and both shoulders.
    joints : sequence of str or None
        Joints to output (default: elbows, wrists and hands; None: all but the torso).
    n_init, rotate, scale, velocities
        See `SkeletonFeatures`.

    Returns
    -------
    ndarray of shape (n_samples, n_features)
        Column order: ``SkeletonFeatures(...).feature_names``.
    """
    if not isinstance(recording, Recording):
        raise TypeError(f"`recording` must be a Recording; got {type(recording).__name__}")
    feats = SkeletonFeatures(
        recording.channels,
        joints,
        n_init=n_init,
        rotate=rotate,
        scale=scale,
        velocities=velocities,
    )
    return feats.transform(recording.data, recording.time)
