import inspect
import itertools

import numpy as np
import pandas as pd
import pytest

from bayes_intent.affordance import DEFAULT_STATES, AffordanceNetwork
from sim.datasets import affordances
from sim.human.affordance_data import AFFORDANCE_DESIGN, HAND_FORCE, affordance_table
from sim.human.gesture_plans import GESTURES, add_gesture, home_position, sample_person
from sim.human.layout import (
    COLOURS,
    MATERIALS,
    SHAPES,
    SIZES,
    ObjectSpec,
    default_objects,
    sample_object,
    size_label,
)
from sim.human.motion import HandPlan
from sim.human.scene import TableScene


def test_design_puts_every_action_on_every_kind_of_object():
    assert len(set(AFFORDANCE_DESIGN)) == len(AFFORDANCE_DESIGN) == 72
    assert set(AFFORDANCE_DESIGN) == set(itertools.product(GESTURES, SHAPES, SIZES, COLOURS))
    cyclic = AFFORDANCE_DESIGN * 2
    for i in range(72):  # any 18 consecutive cells: every action on every shape and size
        window = {c[:3] for c in cyclic[i : i + 18]}
        assert window == set(itertools.product(GESTURES, SHAPES, SIZES))
    # the same object kind gets all three actions in a row
    for i in range(0, 72, 3):
        assert {c[0] for c in AFFORDANCE_DESIGN[i : i + 3]} == set(GESTURES)
        assert len({c[1:] for c in AFFORDANCE_DESIGN[i : i + 3]}) == 1


def test_sampled_objects_have_their_kind_and_material():
    rng = np.random.default_rng(0)
    for shape, size, colour in itertools.product(SHAPES, SIZES, COLOURS):
        for _ in range(5):
            o = sample_object(shape, size, colour, rng)
            assert (o.shape, size_label(o), o.colour) == (shape, size, colour)
            vol = np.pi * o.size[0] ** 2 * o.size[1] if shape == "cylinder" else np.prod(o.size)
            lo, hi = MATERIALS[colour]["density"]
            assert lo * vol <= o.mass <= hi * vol
            lo, hi = MATERIALS[colour]["friction"]
            assert lo <= o.friction <= hi
    a = sample_object("box", "large", "red", np.random.default_rng(3))
    assert a == sample_object("box", "large", "red", np.random.default_rng(3))
    assert [size_label(o) for o in default_objects()] == ["medium", "large", "medium", "medium"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("sphere", "small", "red"), "`shape` must be one of"),
        (("box", "huge", "red"), "`size` must be one of"),
        (("box", "small", "blue"), "`colour` must be one of"),
    ],
)
def test_sample_object_refuses_unknown_kinds(args, message):
    with pytest.raises(ValueError, match=message):
        sample_object(*args, np.random.default_rng(0))


def _push(obj, hand_force):
    rng = np.random.default_rng(0)
    person = sample_person(0, rng)
    plan = HandPlan(home_position(person))
    plan.hold(0.3, "rest")
    info = add_gesture(plan, "push", obj, person=person, rng=rng, direction="front")
    return TableScene([obj], hand_force=hand_force).run(plan, [info]).effects[0]


def test_a_bounded_hand_cannot_push_a_heavy_rough_box():
    heavy = ObjectSpec("target", "box", (0.12, 0.10, 0.08), "red", 3.0, (0.2, 0.36), 0.9)
    light = ObjectSpec("target", "box", (0.12, 0.10, 0.08), "white", 0.2, (0.2, 0.36), 0.4)
    assert _push(heavy, None)["effect"] == "moved_far"  # the kinematic palm moves anything
    blocked = _push(heavy, HAND_FORCE)
    assert blocked["contact"] and np.linalg.norm(blocked["displacement"]) < 0.02
    assert _push(light, HAND_FORCE)["effect"] == "moved_far"
    with pytest.raises(ValueError, match="`hand_force` must be a positive force"):
        TableScene([light], hand_force=-1.0)
    assert inspect.signature(affordances).parameters["hand_force"].default == HAND_FORCE


@pytest.fixture(scope="module")
def small():
    return affordances(n_people=2, n_trials=3, random_state=5, progress=False)


def test_affordances_table_fits_the_network_directly(small):
    recs, table = small
    assert len(recs) == len(table) == 6
    assert list(table.columns) == list(DEFAULT_STATES)
    assert list(table.index.names) == ["person", "trial", "object"]
    for c in table.columns:
        assert list(table[c].cat.categories) == list(DEFAULT_STATES[c])
    for r, (idx, row) in zip(recs, table.iterrows(), strict=True):
        assert idx == (r.meta["person"], r.meta["trial"], r.meta["object_id"])
        assert row.to_dict() == r.meta["affordance"]
        assert r.meta["affordance"]["Effect"] == r.meta["effects"][0]["effect"]
        assert r.channels[-5:] == tuple(
            f"object_target_{a}" for a in ("x", "y", "z", "tilt", "contact")
        )
        o = ObjectSpec(
            **{
                **r.meta["objects"][0],
                "size": tuple(r.meta["objects"][0]["size"]),
                "xy": tuple(r.meta["objects"][0]["xy"]),
            }
        )
        assert size_label(o) == row["Size"] and o.shape == row["Shape"]
    # the design runs on across people: person 1 starts at cell 3
    assert [tuple(row.iloc[:4]) for _, row in table.iterrows()] == list(AFFORDANCE_DESIGN[:6])
    net = AffordanceNetwork().fit(table)
    assert net.states_ == {k: list(v) for k, v in DEFAULT_STATES.items()}


def test_affordances_seeding(small):
    again = affordances(
        n_people=1, n_trials=3, random_state=np.random.SeedSequence(5), progress=False
    )
    for a, b in zip(again.recordings, small.recordings[:3], strict=True):
        np.testing.assert_array_equal(a.data, b.data)
    pd.testing.assert_frame_equal(again.table, small.table.iloc[:3])
    with pytest.raises(TypeError, match="`random_state` must be a non-negative int"):
        affordances(n_people=1, n_trials=1, random_state="x", progress=False)
    with pytest.raises(ValueError, match="`n_trials` must be an integer >= 1; got 0"):
        affordances(n_people=1, n_trials=0, progress=False)
    with pytest.raises(ValueError, match="`recordings\\[0\\]` must be a Recording of the"):
        affordance_table([None])
