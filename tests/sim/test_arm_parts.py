import numpy as np
import pytest

from sim.arm.operator import Plan, PlanBuilder, min_jerk, sample_population


def test_min_jerk_boundaries_and_derivative():
    tau = np.linspace(0, 1, 2001)
    s, ds = min_jerk(tau)
    assert s[0] == 0 and s[-1] == 1 and ds[0] == 0 and ds[-1] == 0
    np.testing.assert_allclose(np.gradient(s, tau)[5:-5], ds[5:-5], atol=1e-5)
    assert ds.max() == pytest.approx(1.875)  # peak speed of a minimum-jerk move
    assert np.all(np.diff(s) >= 0)


def test_population_is_seeded_and_prefix_stable():
    a = sample_population(5, np.random.default_rng(1))
    b = sample_population(3, np.random.default_rng(1))
    assert a[:3] == b
    assert len({s.speed for s in a}) == 5
    for s in a:
        assert 8 <= s.tremor_freq <= 12 and 0.65 <= s.speed <= 1.55


def plan_two_phases():
    b = PlanBuilder(np.zeros(3))
    b.hold("A", 1.0)
    b.move("B", np.array([0.1, 0, 0]), 1.0)
    b.move("C", np.array([0.1, 0.1, 0]), 1.0, push=np.array([0, 0, -2.0]))
    return Plan(b)


def test_plan_render_and_operator_delay():
    style = sample_population(1, np.random.default_rng(0))[0]
    r = plan_two_phases().render(200.0, style, np.random.default_rng(0))
    assert r.x_des.shape == (600, 3)
    np.testing.assert_allclose(r.x_des[-1], [0.1, 0.1, 0])
    np.testing.assert_allclose(r.push[-1], [0, 0, -2.0])
    # velocity is the derivative of the intended path
    np.testing.assert_allclose(
        np.gradient(r.x_des[:, 0], 1 / 200)[210:390], r.v_des[210:390, 0], atol=2e-3
    )
    for lab, first in (("B", 200), ("C", 400)):
        op_first = int(np.flatnonzero(r.operator_labels == lab)[0])
        assert int(np.flatnonzero(r.labels == lab)[0]) == first
        assert 0.1 * 200 <= op_first - first <= 0.9 * 200


def test_pedal_pause_freezes_hand():
    style = sample_population(1, np.random.default_rng(0))[0]
    plain = plan_two_phases().render(200.0, style, np.random.default_rng(5))
    paused = plan_two_phases().render(200.0, style, np.random.default_rng(5), pedal_pause=True)
    extra = len(paused.labels) - len(plain.labels)
    assert 2 * 0.15 * 200 <= extra <= 2 * 0.35 * 200
    # each press starts a run of zero intended velocity
    for lab in ("B", "C"):
        k = int(np.flatnonzero(paused.operator_labels == lab)[0])
        assert np.all(paused.v_des[k : k + 25] == 0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pointing_moves_stay_under_the_precise_speed_limit(seed):
    # Pointing runs in the precise mode: an intended path faster than its speed limit makes
    # the tool lag by centimetres and the hand press at its strength limit for seconds.
    from sim.arm.controller import MODES
    from sim.arm.datasets import EXPERT_STYLE
    from sim.arm.tasks import single_activity_plan, targeting_plan

    rng = np.random.default_rng(seed)
    fast = sample_population(20, rng)
    styles = [EXPERT_STYLE, min(fast, key=lambda s: s.speed)]
    limit = MODES["precise"].max_speed
    for style in styles:
        for trial in range(5):
            for setup in (
                targeting_plan(style, rng, trial),
                single_activity_plan("POINTING", style, rng, trial),
            ):
                r = setup.plan.render(200.0, style, rng)
                speed = np.linalg.norm(r.v_des[r.labels == "POINTING"], axis=1)
                assert 0.5 * limit < speed.max() <= limit


def test_expert_hand_is_a_typical_hand():
    # The activity study trains on one expert and tests on other users: expertise lives in
    # the plan (speed, hesitations, corrections, precision), while the hand's tremor and force
    # noise (which set the resting force increments and the compliant robot's drift) must be
    # typical of the population the users are drawn from, not in its lowest few percent.
    from sim.arm.datasets import EXPERT_STYLE

    pop = sample_population(2000, np.random.default_rng(0))
    for name in ("tremor", "noise"):
        values = np.array([getattr(s, name) for s in pop])
        lo, hi = np.quantile(values, [0.25, 0.75])
        assert lo <= getattr(EXPERT_STYLE, name) <= hi, name
    speeds = np.array([s.speed for s in pop])
    assert EXPERT_STYLE.speed < np.median(speeds)  # still quicker than most
    assert EXPERT_STYLE.hesitation <= min(s.hesitation for s in pop)
