"""Kinematic human simulations: gesturing people, tele-operators and assembly workers.

Scenario functions (re-exported as ``sim.datasets.*``): `gestures`, `gesture_sequences`,
`teleop_reach`, `assembly`. Building blocks: `HumanSkeleton` (DART skeleton with hand IK),
`HandPlan` (minimum-jerk hand paths), `TableScene` (DART rigid-body table scene with effects).
"""

from sim.human.datasets import affordances, assembly, gesture_sequences, gestures, teleop_reach

__all__ = ["affordances", "assembly", "gesture_sequences", "gestures", "teleop_reach"]
