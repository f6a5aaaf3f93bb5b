import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from bayes_intent.evaluation import as_events, spotting_scores
from bayes_intent.network import Segment


def test_hand_worked_example():
    ref = [[("A", 0, 10), ("B", 20, 30), ("A", 40, 50)]]
    hyp = [
        [
            ("A", 2, 10),  # IoU 0.8: hit, start off by 2
            ("B", 20, 24),  # IoU 0.4: miss at 0.5
            Segment("A", 41, 52, 0.0, 0.0),  # IoU 9/12 = 0.75: hit
            ("C", 60, 70),  # false alarm
        ]
    ]
    sc = spotting_scores(ref, hyp, sample_rate=10.0)
    assert (sc.n_ref, sc.n_hyp, sc.n_hit) == (3, 4, 2)
    assert sc.precision == 0.5 and np.isclose(sc.recall, 2 / 3)
    assert np.isclose(sc.f1, 2 * 0.5 * (2 / 3) / (0.5 + 2 / 3))
    assert np.isclose(sc.start_error, (0.2 + 0.1) / 2)
    assert np.isclose(sc.end_error, (0.0 + 0.2) / 2)
    loose = spotting_scores(ref, hyp, min_overlap=0.4)
    assert loose.n_hit == 3
    none = spotting_scores([[("A", 0, 5)]], [[("B", 0, 5)]])
    assert none.n_hit == 0 and none.f1 == 0.0 and np.isnan(none.start_error)


def test_matches_optimal_assignment():
    """Greedy matching equals a maximum bipartite matching when IoU must exceed 1/2."""
    rng = np.random.default_rng(3)
    for _ in range(40):
        cuts = np.sort(rng.choice(np.arange(1, 60), 9, replace=False))
        ref = [("A", int(a), int(b)) for a, b in zip(cuts[:-1:2], cuts[1::2], strict=False)]
        hyp = []
        for lab, a, b in ref:
            if rng.random() < 0.8:
                hyp.append(
                    (lab, max(0, a + int(rng.integers(-2, 3))), b + int(rng.integers(-2, 3)))
                )
        hyp = [h for h in hyp if h[1] < h[2]]
        sc = spotting_scores([ref], [hyp], min_overlap=0.51)
        ok = np.zeros((len(ref), len(hyp)))
        for i, (_, a, b) in enumerate(ref):
            for j, (_, c, d) in enumerate(hyp):
                inter = min(b, d) - max(a, c)
                ok[i, j] = inter > 0 and inter / (max(b, d) - min(a, c)) >= 0.51
        if ok.size:
            r, c = linear_sum_assignment(-ok)
            assert sc.n_hit == int(ok[r, c].sum())
        else:
            assert sc.n_hit == 0


def test_as_events():
    lab = np.array(["g", "g", "A", "A", "g", "B", "B", "B"], dtype=object)
    assert as_events(lab, ignore="g") == [("A", 2, 4), ("B", 5, 8)]
    assert as_events(lab) == [("g", 0, 2), ("A", 2, 4), ("g", 4, 5), ("B", 5, 8)]
    with pytest.raises(ValueError, match="`frame_labels` must be one-dimensional"):
        as_events(np.zeros((2, 2)))


def test_errors():
    with pytest.raises(ValueError, match=r"`min_overlap` must be in \(0, 1\]"):
        spotting_scores([[]], [[]], min_overlap=0)
    with pytest.raises(ValueError, match="`sample_rate` must be a positive number"):
        spotting_scores([[]], [[]], sample_rate=0)
    with pytest.raises(ValueError, match="`reference` has 1 recordings but `hypothesis` has 2"):
        spotting_scores([[]], [[], []])
    with pytest.raises(TypeError, match="events must be"):
        spotting_scores([[3]], [[]])
    with pytest.raises(ValueError, match="an event must have start < end"):
        spotting_scores([[("A", 5, 5)]], [[]])
    empty = spotting_scores([[]], [[]])
    assert np.isnan(empty.precision) and np.isnan(empty.recall)
