import numpy as np
import pytest
from sklearn.metrics import accuracy_score
from sklearn.metrics import confusion_matrix as sk_confusion

from bayes_intent.evaluation import (
    boundary_error,
    confusion_matrix,
    edit_alignment,
    htk_scores,
    sample_accuracy,
    sequence_accuracy,
)


def brute_alignments(ref, hyp):
    """Every alignment of ref and hyp as op strings (exhaustive oracle)."""
    out = []

    def rec(i, j, ops, cost):
        if i == len(ref) and j == len(hyp):
            out.append((cost, ops))
            return
        if i < len(ref) and j < len(hyp):
            same = ref[i] == hyp[j]
            rec(i + 1, j + 1, ops + ("=" if same else "S"), cost + (0 if same else 10))
        if i < len(ref):
            rec(i + 1, j, ops + "D", cost + 7)
        if j < len(hyp):
            rec(i, j + 1, ops + "I", cost + 7)

    rec(0, 0, "", 0)
    return out


def test_edit_alignment_hand_worked():
    # ref A B C D, hyp A X C C D: hit, sub, hit, insertion, hit
    counts, ops = edit_alignment(list("ABCD"), list("AXCCD"))
    assert (counts.hits, counts.substitutions, counts.deletions, counts.insertions, counts.n) == (
        3,
        1,
        0,
        1,
        4,
    )
    assert counts.correct == 75.0 and counts.accuracy == 50.0
    assert [o[0] for o in ops].count("I") == 1
    # deletion: ref A B C, hyp A C
    counts, _ = edit_alignment(list("ABC"), list("AC"))
    assert (counts.hits, counts.deletions) == (2, 1)
    # HTK's costs prefer substitution (10) over a deletion plus an insertion (14)
    counts, _ = edit_alignment(["A"], ["B"])
    assert (counts.substitutions, counts.deletions, counts.insertions) == (1, 0, 0)
    # empty hypothesis: all deletions; %Acc can go negative with insertions
    assert edit_alignment(list("AB"), [])[0].deletions == 2
    assert edit_alignment(["A"], list("AAA"))[0].accuracy == -100.0


def test_edit_alignment_matches_exhaustive_search():
    rng = np.random.default_rng(0)
    for _ in range(60):
        ref = list(rng.choice(list("ABC"), size=rng.integers(0, 5)))
        hyp = list(rng.choice(list("ABC"), size=rng.integers(0, 5)))
        counts, ops = edit_alignment(ref, hyp)
        cands = brute_alignments(ref, hyp)
        best = min(c for c, _ in cands)
        cost = 10 * counts.substitutions + 7 * (counts.deletions + counts.insertions)
        assert cost == best
        assert "".join(o[0] for o in ops) in {o for c, o in cands if c == best}
        assert counts.hits + counts.substitutions + counts.deletions == len(ref)


def test_htk_scores_pool():
    c = htk_scores([list("AB"), list("C")], [list("AB"), list("CC")])
    assert (c.hits, c.insertions, c.n) == (3, 1, 3)
    assert np.isclose(c.accuracy, 100 * 2 / 3)
    with pytest.raises(ValueError, match="`refs` has 2 sequences but `hyps` has 1"):
        htk_scores([["A"], ["B"]], [["A"]])


def test_sample_and_sequence_accuracy():
    rng = np.random.default_rng(1)
    t = [rng.choice(list("ab"), size=20) for _ in range(3)]
    p = [rng.choice(list("ab"), size=20) for _ in range(3)]
    assert np.isclose(sample_accuracy(t, p), accuracy_score(np.concatenate(t), np.concatenate(p)))
    assert sample_accuracy(np.array(list("aab")), np.array(list("abb"))) == pytest.approx(2 / 3)
    # same runs, different durations: sequence correct
    assert sequence_accuracy([list("aabbc"), list("ab")], [list("abbbc"), list("ba")]) == 0.5
    assert sequence_accuracy([["A", "B"]], [["A", "B"]], collapse=False) == 1.0
    with pytest.raises(ValueError, match="sequence 0: `y_true` has 3 frames but `y_pred` has 2"):
        sample_accuracy([list("abc")], [list("ab")])
    with pytest.raises(ValueError, match="`y_true` has 2 sequences but `y_pred` has 1"):
        sample_accuracy([list("a"), list("b")], [list("a")])
    with pytest.raises(TypeError, match="`y_true` must be an array or a list"):
        sample_accuracy("abc", ["a"])


def test_confusion_matches_sklearn():
    rng = np.random.default_rng(2)
    t = rng.choice(list("xyz"), size=50)
    p = rng.choice(list("xyz"), size=50)
    mat, labels = confusion_matrix(t, p)
    np.testing.assert_array_equal(mat, sk_confusion(t, p, labels=labels))
    mat2, _ = confusion_matrix([t[:20], t[20:]], [p[:20], p[20:]], labels=["z", "x"])
    np.testing.assert_array_equal(mat2, sk_confusion(t, p, labels=["z", "x"]))


def test_boundary_error_hand_worked():
    ref = np.array(list("aaaabbbbcc"))  # boundaries at 4 and 8
    hyp = np.array(list("aaaaabbbcc"))  # boundaries at 5 and 8
    assert boundary_error(ref, hyp, sample_rate=10.0) == pytest.approx(0.05)
    np.testing.assert_allclose(boundary_error(ref, hyp, 10.0, reduce=False), [0.1, 0.0])
    # brute-force check on random labels
    rng = np.random.default_rng(3)
    for _ in range(20):
        r = rng.choice(list("ab"), size=15)
        h = rng.choice(list("ab"), size=15)
        rb = [i for i in range(1, 15) if r[i] != r[i - 1]]
        hb = [i for i in range(1, 15) if h[i] != h[i - 1]] or [0, 15]
        expect = [min(abs(x - y) for y in hb) for x in rb]
        np.testing.assert_allclose(boundary_error(r, h, 1.0, reduce=False), expect)
    with pytest.raises(ValueError, match="`sample_rate` must be a positive number"):
        boundary_error(ref, hyp, 0)
