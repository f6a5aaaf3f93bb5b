"""Data acceptance: plan order, operator delays, user differences, determinism, files."""

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from bayes_intent.data import Recording, load_dataset, save_dataset
from bayes_intent.features import force_translation, position_force
from sim.arm import painting, peg_in_hole, targeting, targeting_expert
from sim.arm.datasets import _specs
from sim.arm.episode import CHANNELS, simulate_trial
from sim.arm.tasks import PAINT_PHASES, PEG_PHASES, TARGET_PROTOCOL


def phase_order(rec, which="labels"):
    return tuple(s[0] for s in rec.segments(which))


def test_labels_follow_the_plan(peg_small, paint_small):
    recs, _ = peg_small
    assert len(recs) == 6
    for r in recs:
        assert phase_order(r) == PEG_PHASES
        assert phase_order(r, "operator_labels") == PEG_PHASES
        assert r.channels == CHANNELS and r.rate == 100.0
        assert r.meta["phases"] == list(PEG_PHASES)
        assert 15.0 < r.duration < 45.0
    assert phase_order(paint_small[0]) == PAINT_PHASES


def test_operator_labels_lag_by_a_reaction_time(peg_small):
    recs, _ = peg_small
    for r in recs:
        truth = r.segments()
        marked = r.segments("operator_labels")
        lags = [(m[1] - t[1]) / r.rate for t, m in zip(truth[1:], marked[1:], strict=True)]
        assert all(0.09 <= lag <= 0.91 for lag in lags)
        # a user's lags scatter around that user's mean reaction time
        assert np.mean(lags) == pytest.approx(r.meta["style"]["reaction"], abs=0.15)


def test_contact_during_insert_and_paint_not_during_place(peg_small, paint_small):
    recs, _ = peg_small
    ci = CHANNELS.index("contact_force")
    for r in recs:
        lab = r.labels
        assert r.data[lab == "PLACE", ci].max() == 0.0
        assert r.data[lab == "INSERT", ci].max() > 1.0
        # the peg rests on the floor while pushing: contact carries the hand's push
        insert = r.data[lab == "INSERT", ci]
        assert np.median(insert[insert > 0]) > 0.3 * r.meta["style"]["force"]
    p = paint_small[0]
    paint = p.data[p.labels == "PAINT", ci]
    assert p.data[p.labels == "PLACE", ci].max() == 0.0
    assert (paint > 0).mean() > 0.8  # the needle stays on the plate while painting


def test_peg_never_passes_through_the_block(peg_small):
    recs, _ = peg_small
    for r in recs:
        g = r.meta["geometry"]
        x, y, z = (r.channel(c) for c in ("tip_x", "tip_y", "tip_z"))
        radial = np.hypot(x - g["hole_center"][0], y - g["hole_center"][1])
        below_rim = z < g["hole_top"]
        assert below_rim.any()
        # below the rim, the peg (half-width 2.5 mm) is inside the 5 mm bore
        assert radial[below_rim].max() < g["hole_diameter"] / 2 - 0.0025 + 3e-4
        assert z.min() > g["hole_floor"] - 3e-4


def test_users_differ_measurably(peg_small):
    recs, _ = peg_small
    users = np.array([r.meta["user"] for r in recs])
    dur = np.array([r.duration for r in recs])
    push = np.array(
        [
            np.percentile(r.data[r.labels == "INSERT", CHANNELS.index("contact_force")], 90)
            for r in recs
        ]
    )
    means = np.array([push[users == u].mean() for u in range(3)])
    within = np.mean([push[users == u].std() for u in range(3)])
    assert means.std() > 2 * within
    # measured pushing follows the drawn force level, durations the drawn speed
    level = np.array([r.meta["style"]["force"] for r in recs])
    speed = np.array([r.meta["geometry"]["speed"] for r in recs])
    assert np.corrcoef(level, push)[0, 1] > 0.8
    assert np.corrcoef(speed, dur)[0, 1] > 0.6


def test_tremor_shows_in_the_sensor(peg_small):
    from scipy.signal import welch

    r = peg_small[0][0]
    a, b = r.segments()[0][1:]
    f, pxx = welch(
        r.channel("force_x")[a:b] - r.channel("force_x")[a:b].mean(), fs=r.rate, nperseg=128
    )
    band = (f >= 7.5) & (f <= 12.5)
    assert pxx[band].sum() > pxx[(f > 15)].sum()
    assert 7.0 <= f[np.argmax(pxx)] <= 13.0


def test_features_have_the_study_shapes(peg_small):
    r = peg_small[0][0]
    ft = force_translation(r)
    assert ft.shape == (r.n_samples, 7)
    np.testing.assert_allclose(
        ft[1:, 6], np.linalg.norm(np.diff(position_force(r)[:, :3], axis=0), axis=1), atol=1e-12
    )


def test_determinism_across_calls_and_processes(peg_small):
    recs, _ = peg_small
    spec = _specs("peg_in_hole", 3, 2, 3, 100.0, False)[3]
    again = simulate_trial(spec)
    assert again == recs[3]
    assert again.data.tobytes() == recs[3].data.tobytes()
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as ex:
        remote = ex.submit(simulate_trial, spec).result()
    assert remote.data.tobytes() == recs[3].data.tobytes()
    other = simulate_trial(_specs("peg_in_hole", 3, 2, 4, 100.0, False)[3])
    assert other.n_samples != recs[3].n_samples or not np.array_equal(other.data, recs[3].data)


def test_cache_is_reused(peg_small, monkeypatch):
    recs, cache = peg_small
    assert len(list(cache.glob("*.json"))) == 6

    def boom(spec):
        raise AssertionError("should have come from the cache")

    monkeypatch.setattr("sim.arm.datasets.simulate_trial", boom)
    again = peg_in_hole(n_users=3, n_trials=2, random_state=3, progress=False, cache_dir=cache)
    assert again == recs


def test_save_load_round_trip(peg_small, tmp_path):
    recs, _ = peg_small
    save_dataset(recs, tmp_path / "ds", meta={"scenario": "peg_in_hole"})
    back = load_dataset(tmp_path / "ds")
    assert back == recs
    assert Recording.load(tmp_path / "ds" / "rec_00000").meta == recs[0].meta


def test_targeting_protocol_and_expert_set():
    recs = targeting(n_users=1, n_trials=1, random_state=5, progress=False)
    r = recs[0]
    assert r.rate == 200.0 and phase_order(r) == TARGET_PROTOCOL
    ci = CHANNELS.index("contact_force")
    assert r.data[r.labels == "POINTING", ci].max() > 0.5
    assert r.data[r.labels == "WANDERING", ci].max() == 0.0
    expert = targeting_expert(n_trials=1, random_state=5, progress=False)
    assert [e.meta["activity"] for e in expert] == ["IDLE", "WANDERING", "POINTING"]
    assert all(set(e.labels.tolist()) == {e.meta["activity"]} for e in expert)


def test_pedal_pause_lengthens_trials():
    plain = _specs("peg_in_hole", 1, 1, 7, 100.0, False)[0]
    paused = _specs("peg_in_hole", 1, 1, 7, 100.0, True)[0]
    assert paused.style == plain.style
    a, b = simulate_trial(plain), simulate_trial(paused)
    extra = b.duration - a.duration
    assert 6 * 0.15 - 0.05 <= extra <= 6 * 0.35 + 0.05


@pytest.mark.parametrize(
    ("kw", "exc", "match"),
    [
        (dict(n_users=0), ValueError, "`n_users` must be an integer >= 1"),
        (dict(n_trials=1.5), ValueError, "`n_trials` must be an integer"),
        (dict(random_state=-1), TypeError, "`random_state` must be a non-negative int"),
        (dict(random_state="a"), TypeError, "`random_state` must be a non-negative int"),
        (dict(rate=123), ValueError, "`rate` must be 50, 100 or 200"),
        (dict(pedal_pause="yes"), TypeError, "`pedal_pause` must be True or False"),
        (dict(executor="pool"), TypeError, "`executor` must be a concurrent.futures.Executor"),
    ],
)
def test_argument_errors(kw, exc, match):
    args = dict(n_users=1, n_trials=1, progress=False)
    args.update(kw)
    with pytest.raises(exc, match=match):
        painting(**args)


def test_seed_is_a_deprecated_alias_of_random_state(paint_small):
    # the same data as random_state=4 (the fixture), with a FutureWarning naming the new name
    with pytest.warns(FutureWarning, match="`seed` of painting is renamed `random_state`"):
        again = painting(n_users=1, n_trials=1, seed=4, progress=False)
    assert again == paint_small
    with pytest.warns(FutureWarning), pytest.raises(TypeError, match="`random_state` must be"):
        painting(n_users=1, n_trials=1, seed=-1, progress=False)


def test_a_generator_seeds_like_the_seed_drawn_from_it():
    a = _specs("painting", 2, 1, np.random.default_rng(3), 100.0, False)
    seed = int(np.random.default_rng(3).integers(2**63))
    b = _specs("painting", 2, 1, np.random.SeedSequence(seed), 100.0, False)
    assert a == b
