"""Tele-operation timing: reaches as long as published, a new generator version, others unchanged."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from sim.human import assembly, gestures, teleop_reach
from sim.human.teleop import GENERATOR_VERSION, OBJECTS

# The largest published mean lead (posterior recall, y/yaw features) is 11.44 s before the
# grasp, so the reach it was measured on lasted longer than that on average.
PUBLISHED_MAX_MEAN_LEAD_S = 11.44


@pytest.fixture(scope="module")
def trials():
    return teleop_reach(n_operators=2, n_days=1, n_trials=4, random_state=5, progress=False)


def test_reaches_last_as_long_as_published(trials):
    reach = np.array([r.meta["grasp_time"] - r.meta["reach_start"] for r in trials])
    assert reach.mean() > PUBLISHED_MAX_MEAN_LEAD_S
    assert np.all((reach > 8.0) & (reach < 25.0))
    # the commanded hand is slow, as when steering a robot: a few cm/s at its fastest
    for r in trials:
        inside = (r.time >= r.meta["reach_start"]) & (r.time <= r.meta["reach_end"])
        pos = r.data[inside, :3]
        step = int(r.rate)  # displacement over 1 s: the 2 mm tracker noise averages out
        speed = np.linalg.norm(pos[step:] - pos[:-step], axis=1)
        assert speed.max() < 0.08
        goal = OBJECTS[f"rail_{r.meta['target']}"]
        assert np.linalg.norm(r.data[0, :3] - goal) > 0.25  # a real distance to cover
    # experience still shows in the tempo: the experienced operator (odd index) is faster
    by = {
        e: reach[[r.meta["experience"] == e for r in trials]].mean()
        for e in ("experienced", "inexperienced")
    }
    assert by["experienced"] < by["inexperienced"]


def test_every_recording_names_its_generator_and_the_cache_key_holds_it(trials, tmp_path):
    assert all(r.meta["generator"] == GENERATOR_VERSION == "teleop-2" for r in trials)
    teleop_reach(1, 1, 1, random_state=5, progress=False, cache_dir=tmp_path)
    (folder,) = tmp_path.iterdir()
    import json

    from sim.human._runner import CACHE_VERSION

    doc = {
        "name": "teleop_reach",
        "version": CACHE_VERSION,
        "n_operators": 1,
        "generator": GENERATOR_VERSION,
        "n_days": 1,
        "n_trials": 1,
        "seed": 5,
        "rate": 15.0,
    }
    key = hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]
    assert folder.name == f"teleop_reach-{key}"


def _digest(recs):
    h = hashlib.sha256()
    for r in recs:
        h.update(np.ascontiguousarray(r.time).tobytes())
        h.update(np.ascontiguousarray(r.data).tobytes())
        h.update("|".join(map(str, r.labels)).encode())
    return h.hexdigest()


def test_other_scenarios_are_bit_identical_to_the_previous_generator():
    # Digests of the data the previous tele-operation generator's code base made for these
    # calls: changing the tele-operation timing must not move any other scenario.
    few = gestures(
        n_people=1,
        random_state=7,
        gestures=["tap"],
        directions=["front"],
        speeds=["medium"],
        amplitudes=["medium"],
        non_gestures=["scratch"],
        physics=False,
        progress=False,
    )
    assert _digest(few) == "5708c8a747a4870ea34f09279cbc255eb2a9c028c9de77e05337ecff79c048d2"
    bricks = assembly(
        n_positive=1, n_imprecise=1, n_differing=1, n_random=1, random_state=0, progress=False
    )
    assert _digest(bricks) == "c4bce357ef8e4d445a501348bae23d64793d43a745dc968016c175ec3251fbca"
