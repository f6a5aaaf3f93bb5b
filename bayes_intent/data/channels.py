"""Standard channel names and units shared by the simulators and the feature helpers.

A recording may hold any channels; these names are the ones the feature helpers look for, so
data from every source that uses them works with `force_translation` and `position_force`.
"""

from __future__ import annotations

__all__ = [
    "FORCE",
    "JOINTS",
    "ORIENTATION",
    "POSITION",
    "TORQUE",
    "TRANSLATION",
    "UNITS",
    "joint_channels",
]

#: Tool-tip position in the robot base frame (m).
POSITION: tuple[str, str, str] = ("tip_x", "tip_y", "tip_z")
#: Tool orientation as a unit quaternion (w, x, y, z) in the base frame (dimensionless).
ORIENTATION: tuple[str, str, str, str] = ("tip_qw", "tip_qx", "tip_qy", "tip_qz")
#: Force in the tool frame (N).
FORCE: tuple[str, str, str] = ("force_x", "force_y", "force_z")
#: Torque in the tool frame (N·m).
TORQUE: tuple[str, str, str] = ("torque_x", "torque_y", "torque_z")
#: Magnitude of the tool-tip translation since the previous sample (m).
TRANSLATION: str = "translation"


def joint_channels(n_joints: int) -> tuple[str, ...]:
    """Names of joint-position channels ``joint_1`` .. ``joint_n`` (rad)."""
    return tuple(f"joint_{i + 1}" for i in range(n_joints))


#: Default joint channels of a 7-degree-of-freedom arm.
JOINTS: tuple[str, ...] = joint_channels(7)

#: Unit of every standard channel.
UNITS: dict[str, str] = {
    **{c: "m" for c in POSITION},
    **{c: "1" for c in ORIENTATION},
    **{c: "N" for c in FORCE},
    **{c: "N*m" for c in TORQUE},
    TRANSLATION: "m",
    **{c: "rad" for c in JOINTS},
}
