"""Every simulated data set, one function each; each returns a list of `Recording`.

Robot-arm tasks (hands-on cooperative manipulation): `peg_in_hole`, `painting`, `targeting`,
`targeting_expert`. Human settings (skeleton tracker, tele-operation, assembly glove):
`gestures`, `gesture_sequences`, `affordances`, `teleop_reach`, `assembly`.
"""

from sim.arm import painting, peg_in_hole, targeting, targeting_expert
from sim.human import affordances, assembly, gesture_sequences, gestures, teleop_reach

__all__ = [
    "affordances",
    "assembly",
    "gesture_sequences",
    "gestures",
    "painting",
    "peg_in_hole",
    "targeting",
    "targeting_expert",
    "teleop_reach",
]
