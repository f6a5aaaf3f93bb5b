"""Hands-on cooperative manipulation with a 7-DOF arm: robot, controller, scenes, operators."""

from sim.arm.datasets import painting, peg_in_hole, targeting, targeting_expert

__all__ = ["painting", "peg_in_hole", "targeting", "targeting_expert"]
