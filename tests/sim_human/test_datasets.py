from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from bayes_intent.data import Recording, load_dataset, save_dataset
from sim.human import assembly, gesture_sequences, gestures, teleop_reach
from sim.human.teleop import GRASP_THRESHOLD

SMALL = dict(
    gestures=["tap", "push"],
    directions=["front"],
    speeds=["medium"],
    amplitudes=["medium"],
    non_gestures=["scratch"],
    progress=False,
)


@pytest.fixture(scope="module")
def small_gestures():
    return gestures(n_people=2, random_state=7, **SMALL)


def test_gestures_shape_labels_and_order(small_gestures):
    recs = small_gestures
    assert len(recs) == 2 * 3
    for r in recs:
        assert isinstance(r, Recording) and r.n_channels == 33 + 20 and r.rate == 30.0
        motions = [s[0] for s in r.segments() if s[0] != "rest"]
        assert motions == [r.meta["gesture"]]  # labels in plan order
        assert np.all(np.diff(r.time) > 0)
        assert np.allclose(np.round(r.time * 30), r.time * 30)  # 30 Hz grid, drops skipped
    pushes = [r for r in recs if r.meta["gesture"] == "push"]
    # A push always changes the object: it slides, or the tall bottle tips over.
    assert all(r.meta["effects"][0]["effect"] in ("moved_far", "knocked_over") for r in pushes)
    assert all(r.meta["effects"][0]["contact"] for r in pushes)


def test_gestures_deterministic_and_executor_independent(small_gestures):
    again = gestures(n_people=2, random_state=7, **SMALL)
    assert again == small_gestures
    with ThreadPoolExecutor(2) as ex:
        par = gestures(n_people=2, random_state=7, executor=ex, **SMALL)
    assert par == small_gestures
    other = gestures(n_people=1, random_state=8, **SMALL)
    assert other[0] != small_gestures[0]


def test_people_differ_measurably(small_gestures):
    # Shoulder width measured from the (noisy) tracker data differs between the people.
    widths = []
    for r in small_gestures:
        left = r.data[:, r.index(["shoulder_left_x", "shoulder_left_y", "shoulder_left_z"])]
        right = r.data[:, r.index(["shoulder_right_x", "shoulder_right_y", "shoulder_right_z"])]
        widths.append((r.meta["person"], np.median(np.linalg.norm(left - right, axis=1))))
    by_person = {p: [w for q, w in widths if q == p] for p, _ in widths}
    means = [np.mean(v) for v in by_person.values()]
    spread = max(np.ptp(v) for v in by_person.values())
    assert abs(means[0] - means[1]) > 2 * spread + 0.003


def test_save_load_round_trip_and_cache(small_gestures, tmp_path):
    save_dataset(small_gestures, tmp_path / "g")
    assert load_dataset(tmp_path / "g") == small_gestures
    first = gestures(n_people=1, random_state=7, cache_dir=tmp_path / "cache", **SMALL)
    assert len(list((tmp_path / "cache").iterdir())) == 1
    assert gestures(n_people=1, random_state=7, cache_dir=tmp_path / "cache", **SMALL) == first


def test_tracker_noise_and_drops():
    exact = gestures(n_people=1, random_state=2, noise=False, physics=False, **SMALL)
    noisy = gestures(n_people=1, random_state=2, physics=False, **SMALL)
    assert all(r.meta["n_dropped"] == 0 for r in exact)
    r0, r1 = exact[0], noisy[0]
    common = np.isin(r0.time, r1.time)
    err = r1.data - r0.data[common]
    assert 0.003 < np.median(np.abs(err)) < 0.02


def test_sequences_scripted_scenes():
    recs = gesture_sequences(
        n_people=1,
        n_sequences=2,
        random_state=0,
        scenes=["push_tap_grasp", "tap_push_grasp"],
        progress=False,
    )
    for r in recs:
        motions = [s[0] for s in r.segments() if s[0] != "rest"]
        dedup = [m for i, m in enumerate(motions) if i == 0 or m != motions[i - 1]]
        assert dedup == r.meta["plan"]
    ptg = [r for r in recs if r.meta["scene"] == "push_tap_grasp"]
    tpg = [r for r in recs if r.meta["scene"] == "tap_push_grasp"]
    assert all(r.meta["goal_achieved"] and not r.meta["constraint_violated"] for r in ptg)
    assert not any(r.meta["goal_achieved"] for r in tpg)
    assert any(r.meta["constraint_violated"] for r in tpg)


def test_teleop_grasp_time_matches_finger_closure():
    recs = teleop_reach(n_operators=2, n_days=2, n_trials=3, random_state=1, progress=False)
    assert len(recs) == 12 and all(r.rate == 15.0 and r.n_channels == 14 for r in recs)
    for r in recs:
        fingers = r.data[:, [r.channels.index(c) for c in r.channels if c.startswith("finger")]]
        mean = fingers.mean(axis=1)
        t_g = r.meta["grasp_time"]
        before = mean[(r.time > r.meta["reach_end"] - 0.3) & (r.time < r.meta["reach_end"])]
        closed = mean.max()
        level = before.mean() + GRASP_THRESHOLD * (closed - before.mean())
        cross = r.time[np.flatnonzero((mean > level) & (r.time >= r.meta["reach_end"]))[0]]
        assert abs(cross - t_g) <= 2.0 / r.rate
        onset = r.time[np.flatnonzero(r.labels == "grasp")[0]]
        assert t_g <= onset < t_g + 1.0 / r.rate + 1e-9
    order = ["start", "look", "reach", "grasp", "pull", "move", "drop", "return"]
    assert [s[0] for s in recs[0].segments()] == order


def test_teleop_operators_differ_and_drift():
    recs = teleop_reach(n_operators=2, n_days=2, n_trials=8, random_state=3, progress=False)
    spread = {}
    for exp in ("inexperienced", "experienced"):
        ends = []
        for r in recs:
            if r.meta["experience"] == exp and r.meta["target"] == "vertical":
                i = np.searchsorted(r.time, r.meta["reach_end"])
                ends.append(r.data[min(i, r.n_samples - 1), :3])
        spread[exp] = np.linalg.norm(np.std(ends, axis=0))
    assert spread["inexperienced"] > 2 * spread["experienced"]
    starts = {(r.meta["operator"], r.meta["day"]): tuple(r.meta["habit"]["start"]) for r in recs}
    assert starts[(0, 0)] != starts[(0, 1)]
    assert (
        teleop_reach(n_operators=1, n_days=1, n_trials=2, random_state=3, progress=False)
        == recs[:2]
    )


def test_assembly_channels_and_kinds():
    recs = assembly(
        n_positive=3, n_imprecise=2, n_differing=2, n_random=2, random_state=0, progress=False
    )
    assert len(recs) == 2 * 3 + 2 * 2 + 2 + 2
    assert all(r.n_channels == 8 for r in recs)
    kinds = [r.meta["kind"] for r in recs]
    assert kinds.count("positive") == 6 and kinds.count("imprecise") == 4
    assert {r.meta["workflow"] for r in recs if r.meta["kind"] == "positive"} == {
        "stack",
        "side_by_side",
    }
    assert (
        assembly(
            n_positive=3, n_imprecise=2, n_differing=2, n_random=2, random_state=0, progress=False
        )
        == recs
    )


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: gestures(n_people=0), "`n_people` must be an integer >= 1"),
        (lambda: gestures(gestures=["wave"]), "`gestures` holds unknown names"),
        (lambda: gestures(speeds="slow"), "`speeds` must be a sequence"),
        (lambda: gestures(random_state=-1), "`random_state` must be a non-negative integer"),
        (lambda: gesture_sequences(scenes=["dance"]), "`scenes` holds unknown names"),
        (lambda: gesture_sequences(p_non_gesture=2), "`p_non_gesture` must be a probability"),
        (lambda: teleop_reach(n_days=0), "`n_days` must be an integer >= 1"),
        (lambda: assembly(n_random=-1), "`n_random` must be an integer >= 0"),
        (lambda: gestures(n_people=1, executor="pool", **SMALL), "`executor` must be a"),
    ],
)
def test_argument_errors(call, match):
    with pytest.raises((ValueError, TypeError), match=match):
        call()


def test_any_range_of_trials_is_made_the_same_way():
    # Recordings are made in chunks (progress, parallel work): a chunk equals the same
    # trials of the whole design, so the output cannot depend on the chunking.
    from sim.human._runner import seed_sequences
    from sim.human.gesture_data import gesture_person

    config = dict(
        n_repetitions=1,
        seed=3,
        gestures=["tap"],
        directions=["front", "left"],
        speeds=["fast"],
        amplitudes=["narrow"],
        objects=["mug"],
        non_gestures=["scratch"],
        physics=False,
        noise=True,
        rate=30.0,
    )
    seq = seed_sequences(3, "gestures", 1)[0]
    whole = gesture_person(seq, 0, config)
    assert len(whole) == 3
    assert gesture_person(seq, 0, config, 1, 3) == whole[1:]
    assert gesture_person(seq, 0, config, 2, 3) == whole[2:]


def test_integer_seeds_keep_their_data_and_other_seeds_are_accepted():
    from sim.human._runner import scenario_seeds, seed_sequences, stream_sequences

    seqs, name = scenario_seeds(7, "gestures", 3)
    assert name == 7
    assert [s.entropy for s in seqs] == [s.entropy for s in seed_sequences(7, "gestures", 3)]
    root = np.random.SeedSequence(11)
    seqs, name = scenario_seeds(root, "gestures", 2)
    assert [s.spawn_key for s in seqs] == [
        s.spawn_key for s in stream_sequences(root, "gestures", 2)
    ]
    assert name == [[11], []]
    drawn = scenario_seeds(np.random.default_rng(0), "gestures", 2)[1]
    assert drawn == scenario_seeds(np.random.default_rng(0), "gestures", 2)[1]


def test_seed_is_a_deprecated_alias_of_random_state():
    with (
        pytest.warns(FutureWarning, match="`seed` of gestures is renamed `random_state`"),
        pytest.raises(ValueError, match="`random_state` must be a non-negative integer; got -1"),
    ):
        gestures(n_people=1, seed=-1, **SMALL)
    with pytest.raises(ValueError, match="`random_state` must be a non-negative integer"):
        teleop_reach(n_operators=1, random_state=-2, progress=False)
