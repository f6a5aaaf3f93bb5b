"""Hand-only features for anticipating an action's effect before it happens.

Recognition features that watch the object (its lift or slide since the start) observe the
effect itself, so they cannot be used to anticipate it. These features see the target
object only at the first frame of the recording: the hand's position relative to where the
object stood then, and the hand's own motion. Every step is causal (`SkeletonFeatures`), so
the same values come out frame by frame on live data.

The hand's sideways offset from the object (across the body) is left out by default: it says
mostly where the person sits relative to the object, which differs from person to person,
and little about whether they tap, grasp or push it (those differ forward, up and in the
hand's motion). Gesture units trained on a few people then mistook a person seated to one
side for another gesture.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bayes_intent.data.recording import Recording
from bayes_intent.features.skeleton import SkeletonFeatures

__all__ = ["ANTICIPATION_NAMES", "anticipation_features"]

#: Column names of `anticipation_features` (with ``lateral=True``, ``"to_target_x"`` first).
ANTICIPATION_NAMES: tuple[str, ...] = (
    "to_target_y",
    "to_target_z",
    "log_target_distance",
    "hand_vx",
    "hand_vy",
    "hand_vz",
    "hand_speed",
)


def anticipation_features(
    recording: Recording,
    target: str | None = None,
    *,
    hand: str = "hand_right",
    n_init: int = 10,
    lateral: bool = False,
) -> np.ndarray:
    """The hand relative to the target's starting position, and the hand's kinematics.

    Positions are in the body frame (x: left to right shoulder, y: forward, z: up the spine)
    in shoulder widths, estimated causally over the first ``n_init`` frames as in
    `SkeletonFeatures`. The target's position is read from the first frame only: no object
    channel after it enters, so the effect of the action on the object is never observed.

    Parameters
    ----------
    recording : Recording
        A tracker recording with the joints ``spine``, ``neck``, both shoulders and ``hand``
        (``<joint>_x/_y/_z``) and the target's channels ``object_<target>_x/_y/_z`` (same
        frame as the joints).
    target : str, optional
        Name of the target object (default ``recording.meta["object"]``).
    hand : str, default "hand_right"
        The acting hand's joint.
    n_init : int, default 10
        Frames over which the body frame and shoulder width are estimated.
    lateral : bool, default False
        Also return the hand's sideways offset from the target's start (``to_target_x``,
        first column). Left out by default: it mostly tells where the person sits.

    Returns
    -------
    ndarray of shape (n_samples, 7), or (n_samples, 8) with ``lateral=True``
        Columns `ANTICIPATION_NAMES`: the hand minus the target's starting position forward
        and up (2; with ``lateral=True`` across the body too, first), the log of their 3-D
        distance plus 0.02 shoulder widths (1), the hand's velocity (3, shoulder widths per
        s, backward differences over the actual time step) and speed (1).

    Examples
    --------
    >>> X = anticipation_features(recording)  # doctest: +SKIP
    >>> X.shape[1] == len(ANTICIPATION_NAMES)  # doctest: +SKIP
    True
    """
    if not isinstance(recording, Recording):
        raise TypeError(f"`recording` must be a Recording; got {type(recording).__name__}")
    if not isinstance(lateral, bool):
        raise TypeError(f"`lateral` must be True or False; got {lateral!r}")
    if target is None:
        target = recording.meta.get("object")
        if not isinstance(target, str) or not target:
            raise ValueError(
                "`target` must name the target object when the recording's meta has no "
                f"'object'; got meta['object'] = {target!r}"
            )
    chans = list(recording.channels)
    obj = [f"object_{target}_{a}" for a in "xyz"]
    missing = [c for c in obj if c not in chans]
    if missing:
        found = sorted({c[7:-2] for c in chans if c.startswith("object_") and c[-2:] == "_x"})
        raise ValueError(
            f"`target` {target!r} has no channels {missing}; the recording has objects "
            f"{found}. Give one of them"
        )
    if recording.n_samples == 0:
        raise ValueError("`recording` must have at least one frame; got none")
    start: Any = recording.data[0, [chans.index(c) for c in obj]]
    # The target's starting position as a constant pseudo-joint, so it goes through the same
    # causal torso frame and scale as the hand.
    frames = np.column_stack([recording.data, np.broadcast_to(start, (recording.n_samples, 3))])
    feats = SkeletonFeatures(
        [*chans, "start_target_x", "start_target_y", "start_target_z"],
        [hand, "start_target"],
        n_init=n_init,
        velocities=True,
    )
    x = feats.transform(frames, recording.time)
    rel = x[:, 0:3] - x[:, 3:6]
    vel = x[:, 6:9]
    return np.column_stack(
        [
            rel if lateral else rel[:, 1:],
            np.log(np.linalg.norm(rel, axis=1) + 0.02),
            vel,
            np.linalg.norm(vel, axis=1),
        ]
    )
