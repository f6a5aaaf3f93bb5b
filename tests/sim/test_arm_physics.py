"""Physics acceptance: sensor read-back, admittance response, contact, no wall penetration."""

import numpy as np
import pytest

from sim.arm.controller import MODES
from sim.arm.episode import CONTROL_RATE, Episode, _compensate, _quaternion
from sim.arm.operator import Plan, PlanBuilder
from sim.arm.scene import HoleSpec
from sim.arm.tasks import TaskSetup


def make_episode(scene=None, width=0.005, tip=(0.45, -0.1, 0.12)):
    setup = TaskSetup(Plan(PlanBuilder(np.array(tip))), scene or {}, width)
    ep = Episode(setup)
    ep.place(np.array(tip))
    return ep


def drive(ep, force, seconds, mode="compliant", grasp=(0.0, 0.0, 0.06)):
    """Apply a constant world force at the grasp point under admittance control."""
    arm, ctl, world = ep.arm, ep.ctl, ep.world
    ctl.set_mode(mode)
    grasp = np.asarray(grasp, float)
    raw = -np.asarray(arm.tool.getBodyForce())
    rows = []
    for _ in range(int(seconds * CONTROL_RATE)):
        p, rot = arm.tip_transform()
        w = _compensate(ctl, raw, rot)
        f_world = rot @ w[:3]
        tau = ctl.update(f_world, rot, np.concatenate([rot @ w[3:], f_world]))
        arm.skel.setForces(tau)
        arm.tool.setExtForce(np.asarray(force, float), grasp, False, True)
        raw = np.zeros(6)
        for _ in range(5):
            world.step(False)
            raw += arm.tool.getBodyForce()
        raw /= -5
        res = world.getLastCollisionResult()
        contact = sum(
            (np.asarray(res.getContact(i).force) for i in range(res.getNumContacts())),
            np.zeros(3),
        )
        rows.append(
            np.concatenate([p, f_world, rot.T @ np.asarray(force), w[3:], contact, rot.ravel()])
        )
    return np.array(rows)


def test_static_force_reads_back_on_sensor():
    ep = make_episode()
    force = np.array([1.0, -2.0, 0.5])
    grasp = np.array([0.01, -0.005, 0.07])
    out = drive(ep, force, 1.0, grasp=grasp)
    steady = out[60:]
    # force in the world frame: equal to the applied force
    np.testing.assert_allclose(steady[:, 3:6].mean(axis=0), force, atol=0.02)
    assert steady[:, 3:6].std(axis=0).max() < 0.02
    # torque about the sensor point: grasp x force in the tool frame (second oracle)
    f_tool = steady[:, 6:9].mean(axis=0)
    np.testing.assert_allclose(steady[:, 9:12].mean(axis=0), np.cross(grasp, f_tool), atol=2e-3)


def test_no_force_no_motion_and_zero_reading():
    ep = make_episode()
    out = drive(ep, np.zeros(3), 1.0)
    assert np.abs(out[:, 3:6]).max() < 0.01
    assert np.linalg.norm(out[-1, :3] - out[0, :3]) < 1e-4


@pytest.mark.parametrize("mode", ["compliant", "precise"])
def test_admittance_follows_force_and_stops(mode):
    ep = make_episode()
    force = np.array([0.0, 1.5, -0.8])
    out = drive(ep, force, 1.5, mode=mode)
    vel = np.diff(out[:, :3], axis=0) * CONTROL_RATE
    v = vel[-40:].mean(axis=0)
    cos = v @ force / (np.linalg.norm(v) * np.linalg.norm(force))
    assert cos > 0.995
    g = MODES[mode]
    expected = min((np.linalg.norm(force) - g.deadband) / g.damping, g.max_speed)
    assert np.linalg.norm(v) == pytest.approx(expected, rel=0.08)
    after = drive(ep, np.zeros(3), 1.0, mode=mode)
    v_after = np.diff(after[-20:, :3], axis=0) * CONTROL_RATE
    assert np.linalg.norm(v_after, axis=1).max() < 1e-3


def test_precise_mode_is_slower():
    a = drive(make_episode(), [2.0, 0, 0], 1.0, mode="compliant")
    b = drive(make_episode(), [2.0, 0, 0], 1.0, mode="precise")
    assert (a[-1, 0] - a[0, 0]) > 3 * (b[-1, 0] - b[0, 0]) > 0


def peg_corners(row, height):
    """Corners of the square peg's cross-section at ``height`` above the tip, shape (4, 3)."""
    rot = row[15:24].reshape(3, 3)
    hw = 0.0025
    base = row[:3] - height * rot[:, 2]  # the tool axis points down to the tip
    return np.array(
        [base + sx * hw * rot[:, 0] + sy * hw * rot[:, 1] for sx in (-1, 1) for sy in (-1, 1)]
    )


def test_peg_stays_inside_hole_when_pushed_sideways():
    hole = HoleSpec(center=(0.45, 0.12))
    r_in = hole.hole_diameter / 2
    center = np.array([0.45, 0.12, 0.0])
    normals = np.array([[np.cos(a), np.sin(a), 0.0] for a in np.arange(8) * np.pi / 4])
    ep = make_episode({"hole": hole}, tip=(0.45, 0.12, 0.012))
    out = drive(ep, [0.0, 0.0, -2.0], 1.0, mode="precise")  # down to the floor
    floor = hole.height - hole.depth
    assert out[-1, 2] == pytest.approx(floor, abs=1e-3)
    for direction in ([1, 0, 0], [0, -1, 0], [0.7, 0.7, 0], [-0.3, 0.95, 0]):
        out = drive(ep, 6.0 * np.asarray(direction) + [0, 0, -1.0], 1.5, mode="compliant")
        worst = 0.0
        for row in out:
            for height in (0.0, hole.height - row[2]):  # at the tip and at the rim
                c = peg_corners(row, height) - center
                worst = max(worst, float((c @ normals.T).max()))
        # no corner of the peg ever crosses the bore's octagonal wall (0.3 mm contact slop)
        assert worst < r_in + 3e-4
        assert out[:, 2].min() > floor - 3e-4
        assert np.linalg.norm(out[-50:, 12:14], axis=1).min() > 1.0  # the wall pushes back
        drive(ep, [0, 0, -1.0], 0.5, mode="precise")


def test_contact_only_when_touching():
    hole = HoleSpec(center=(0.45, 0.12))
    ep = make_episode({"hole": hole}, tip=(0.45, 0.12, 0.05))
    free = drive(ep, [0.0, 0.0, 0.0], 0.3)
    assert np.abs(free[:, 12:15]).max() == 0.0
    pushed = drive(ep, [0.0, 0.0, -3.0], 4.0, mode="precise")
    # steady contact force on the floor balances the hand's push (sum of contact forces)
    assert pushed[-50:, 14].mean() == pytest.approx(3.0, rel=0.05)
    # and the sensor, downstream of both, reads close to nothing
    assert np.abs(pushed[-20:, 5]).mean() < 0.2


def test_quaternion_against_scipy():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    for r in Rotation.random(50, random_state=rng):
        m = r.as_matrix()
        x, y, z, w = r.as_quat()
        q = np.array([w, x, y, z]) * np.sign(w)
        np.testing.assert_allclose(_quaternion(m), q, atol=1e-10)
