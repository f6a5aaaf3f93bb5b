from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from sklearn.model_selection import KFold, LeaveOneGroupOut

from bayes_intent.evaluation import (
    cross_validate,
    kfold_splits,
    leave_one_group_out,
    sample_accuracy,
)


class NearestMean:
    """Toy frame labeller: each frame gets the label of the nearest class mean."""

    def fit(self, sequences, labels):
        X = np.concatenate(sequences)
        y = np.concatenate(labels)
        self.classes_ = np.unique(y)
        self.means_ = np.array([X[y == c].mean(0) for c in self.classes_])
        return self

    def predict(self, X):
        d = ((X[:, None, :] - self.means_[None]) ** 2).sum(-1)
        return self.classes_[np.argmin(d, axis=1)]


class SequenceMajority:
    """Toy sequence classifier predicting the most frequent training label (batch API)."""

    def fit(self, sequences, labels):
        vals, counts = np.unique(labels, return_counts=True)
        self.label_ = vals[np.argmax(counts)]
        return self

    def predict(self, sequences):
        return [self.label_] * len(sequences)


def data(rng, n=9):
    seqs, labs = [], []
    for _ in range(n):
        y = rng.integers(0, 2, size=20)
        seqs.append(rng.normal(size=(20, 2)) * 1.5 + 2.0 * y[:, None])
        labs.append(y)
    return seqs, labs


def test_splits_match_scikit_learn():
    groups = np.array(["u2", "u1", "u2", "u3", "u1", "u3", "u3"])
    ours = leave_one_group_out(groups)
    peer = list(LeaveOneGroupOut().split(np.zeros(7), groups=groups))
    assert len(ours) == len(peer) == 3
    for (a, b), (c, d) in zip(ours, peer, strict=True):
        np.testing.assert_array_equal(a, c)
        np.testing.assert_array_equal(b, d)
    for n, k in ((10, 3), (7, 7), (5, 2)):
        for (a, b), (c, d) in zip(kfold_splits(n, k), KFold(k).split(np.zeros(n)), strict=True):
            np.testing.assert_array_equal(a, c)
            np.testing.assert_array_equal(b, d)
    shuffled = kfold_splits(10, 3, shuffle=True, random_state=0)
    np.testing.assert_array_equal(np.sort(np.concatenate([b for _, b in shuffled])), np.arange(10))
    again = kfold_splits(10, 3, shuffle=True, random_state=0)
    assert all(np.array_equal(x[1], y[1]) for x, y in zip(shuffled, again, strict=True))


def test_cross_validate_equals_manual_loop_and_executor():
    rng = np.random.default_rng(0)
    seqs, labs = data(rng)
    splits = leave_one_group_out(np.arange(9) % 3)
    res = cross_validate(NearestMean(), seqs, labs, splits)
    for k, (tr, te) in enumerate(splits):
        m = NearestMean().fit([seqs[i] for i in tr], [labs[i] for i in tr])
        pred = [m.predict(seqs[i]) for i in te]
        assert np.isclose(res.scores[k], sample_accuracy([labs[i] for i in te], pred))
        for i, p in zip(te, pred, strict=True):
            np.testing.assert_array_equal(res.predictions[i], p)
    assert 0.6 < res.mean <= 1.0
    with ThreadPoolExecutor(2) as ex:
        par = cross_validate(NearestMean(), seqs, labs, splits, executor=ex)
    np.testing.assert_array_equal(par.scores, res.scores)
    # batch prediction of sequence labels with a custom scorer
    y = ["a", "a", "b", "a", "b", "a"]
    out = cross_validate(
        SequenceMajority(),
        seqs[:6],
        y,
        kfold_splits(6, 3),
        predict="batch",
        scoring=lambda t, p: float(np.mean(np.array(t) == np.array(p))),
    )
    assert out.predictions == ["a", "a", "a", "a", "a", "a"]
    np.testing.assert_allclose(out.scores, [1.0, 0.5, 0.5])


def test_errors():
    with pytest.raises(ValueError, match="`groups` must hold at least 2 distinct groups"):
        leave_one_group_out([1, 1])
    with pytest.raises(ValueError, match="`groups` must be a non-empty 1-D array"):
        leave_one_group_out([])
    with pytest.raises(ValueError, match=r"`n_splits` must be between 2 and `n_sequences` \(3\)"):
        kfold_splits(3, 4)
    with pytest.raises(TypeError, match="`n_splits` must be an integer"):
        kfold_splits(3, 2.0)
    seqs, labs = data(np.random.default_rng(1), 3)
    with pytest.raises(ValueError, match="`predict` must be 'each' or 'batch'"):
        cross_validate(NearestMean(), seqs, labs, kfold_splits(3, 3), predict="all")
    with pytest.raises(ValueError, match="`sequences` has 3 items but `labels` has 2"):
        cross_validate(NearestMean(), seqs, labs[:2], kfold_splits(3, 3))
    with pytest.raises(ValueError, match="`splits` must hold at least one"):
        cross_validate(NearestMean(), seqs, labs, [])
    with pytest.raises(ValueError, match="fold 0 of `splits` must index 0..2"):
        cross_validate(NearestMean(), seqs, labs, [(np.array([0, 5]), np.array([1]))])
