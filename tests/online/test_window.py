"""WindowClassifier: every decision equals HMMClassifier.predict / predict_proba on its window."""

from __future__ import annotations

import io
import warnings

import numpy as np
import pytest

from bayes_intent.exceptions import ConvergenceWarning, NotFittedError
from bayes_intent.hmm import HMM, GaussianHMM
from bayes_intent.hmm.emissions import FrozenEmission, GaussianEmission
from bayes_intent.online import WindowClassifier, WindowDecision
from bayes_intent.recognize import HMMClassifier
from tests.recognize.test_classifier import _data


def _fit() -> dict[str, tuple[HMMClassifier, np.ndarray]]:
    rng = np.random.default_rng(0)
    seqs, labels = _data(rng, 6)
    test, _ = _data(rng, 2)
    order = rng.permutation(len(test))
    stream = np.concatenate([test[i] for i in order])
    junk = np.flipud(test[0]) + rng.normal(0, 0.3, size=test[0].shape)
    est = GaussianHMM(3, topology="left-right", n_iter=8, random_state=0)
    shared = FrozenEmission(GaussianEmission(rng.normal(size=(3, 2)) * 2, np.ones((3, 2))))
    return {
        "uniform": (HMMClassifier(est).fit(seqs, labels), stream),
        "empirical": (
            HMMClassifier(est, class_prior="empirical").fit(seqs[:-3], labels[:-3]),
            stream,
        ),
        "rejection": (
            HMMClassifier(est, rejection="threshold", reject_label="none").fit(seqs, labels),
            np.concatenate([stream[:150], junk, stream[150:]]),
        ),
        "shared": (
            HMMClassifier(HMM(shared, n_iter=5, random_state=0)).fit(seqs, labels),
            stream,
        ),
    }


with warnings.catch_warnings():
    warnings.simplefilter("ignore", ConvergenceWarning)
    FITTED = _fit()


def _feed(wc: WindowClassifier, X: np.ndarray, sizes: list[int]) -> list[WindowDecision]:
    out, s = [], 0
    for n in sizes:
        out += wc.update(X[s : s + n])
        s += n
    return out + wc.update(X[s:])


def _check_against_classifier(clf: HMMClassifier, X: np.ndarray, d: WindowDecision) -> None:
    win = [X[d.index - d.window + 1 : d.index + 1]]
    np.testing.assert_allclose(d.log_likelihoods, clf.log_likelihoods(win)[0], rtol=1e-12)
    assert d.label == clf.predict(win)[0]
    proba = clf.predict_proba(win)[0]
    assert d.confidence == pytest.approx(proba.max(), rel=1e-12)
    log_post = np.sort(clf.predict_log_proba(win)[0])
    assert d.margin == pytest.approx(log_post[-1] - log_post[-2], rel=1e-9)


@pytest.mark.parametrize("name", list(FITTED))
@pytest.mark.parametrize(
    ("window", "hop", "sizes"),
    [(50, 10, [1] * 70), (30, 7, [13, 0, 40, 3]), (12, 1, [5, 5, 5, 100]), (40, 25, [500])],
)
def test_fixed_windows_equal_the_classifier(name: str, window: int, hop: int, sizes) -> None:  # noqa: ANN001
    clf, X = FITTED[name]
    wc = WindowClassifier(clf, window=window, hop=hop)
    decisions = _feed(wc, X, sizes)
    expected_index = list(range(window - 1, X.shape[0], hop))
    assert [d.index for d in decisions] == expected_index
    for d in decisions[:: max(1, len(decisions) // 12)]:
        assert d.window == window
        _check_against_classifier(clf, X, d)


def test_rejected_windows_get_the_reject_label() -> None:
    clf, X = FITTED["rejection"]
    decisions = WindowClassifier(clf, window=40, hop=5).update(X)
    wins = [X[d.index - 39 : d.index + 1] for d in decisions]
    np.testing.assert_array_equal([d.label for d in decisions], clf.predict(wins))
    assert "none" in {d.label for d in decisions}  # the reversed gesture is rejected


def test_shared_emissions_are_computed_once() -> None:
    clf, _ = FITTED["shared"]
    assert WindowClassifier(clf).n_groups == 1
    assert WindowClassifier(FITTED["uniform"][0]).n_groups == len(FITTED["uniform"][0].classes_)


def test_no_decision_before_the_first_full_window() -> None:
    clf, X = FITTED["uniform"]
    wc = WindowClassifier(clf, window=50, hop=10)
    assert wc.update(X[:49]) == []
    (first,) = wc.update(X[49:50])
    assert first.index == 49 and first.window == 50


@pytest.mark.parametrize("window", [50, "adaptive"])
def test_decide_scores_the_samples_at_hand_and_changes_nothing(window: int | str) -> None:
    clf, X = FITTED["uniform"]
    kw = dict(window=window, hop=10, min_window=20, max_window=80)
    wc = WindowClassifier(clf, **kw)
    assert wc.decide() is None
    wc.update(X[:13])
    early = wc.decide()
    assert early is not None and early.index == 12 and early.window == 13
    _check_against_classifier(clf, X, early)
    rest = wc.update(X[13:])
    # deciding early left the stream as it was
    assert [(d.index, d.window) for d in rest] == [
        (d.index, d.window) for d in WindowClassifier(clf, **kw).update(X)
    ]
    later = wc.decide()
    _check_against_classifier(clf, X, later)
    assert later.index == X.shape[0] - 1


@pytest.mark.parametrize("sizes", [[1] * 120, [7, 33, 200]])
def test_adaptive_windows_equal_fixed_windows_of_their_length(sizes: list[int]) -> None:
    clf, X = FITTED["uniform"]
    wc = WindowClassifier(
        clf, window="adaptive", hop=10, min_window=10, max_window=80, margin_threshold=8.0
    )
    decisions = _feed(wc, X, sizes)
    assert [d.index for d in decisions] == list(range(9, X.shape[0], 10))
    used = set()
    for d in decisions:
        available = min(d.index + 1, 80)
        tried = [w for w in (10, 20, 40) if w < available] + [available]
        assert d.window in tried
        used.add(d.window)
        # shorter tries did not reach the threshold; the chosen one did, or was the last
        for w in tried[: tried.index(d.window)]:
            lp = np.sort(clf.predict_log_proba([X[d.index - w + 1 : d.index + 1]])[0])
            assert lp[-1] - lp[-2] < 8.0
        assert d.margin >= 8.0 or d.window == tried[-1]
        fixed = WindowClassifier(clf, window=d.window, hop=1)
        same = [e for e in fixed.update(X[: d.index + 1]) if e.index == d.index]
        np.testing.assert_allclose(same[0].log_likelihoods, d.log_likelihoods, rtol=1e-12)
        assert same[0].label == d.label
        assert same[0].confidence == pytest.approx(d.confidence, rel=1e-12)
    assert len(used) > 1  # the test data exercises growing


# ---------------------------------------------------------------------------------------
# state


def _roundtrip(state: dict) -> dict:
    buf = io.BytesIO()
    np.savez(buf, **state)
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as data:
        return {k: data[k].item() if data[k].ndim == 0 else data[k] for k in data.files}


@pytest.mark.parametrize("window", [30, "adaptive"])
def test_restore_continues_as_if_never_stopped(window: int | str) -> None:
    clf, X = FITTED["rejection"]
    whole = WindowClassifier(clf, window=window, hop=4).update(X)
    first = WindowClassifier(clf, window=window, hop=4)
    part = first.update(X[:101])
    state = first.state_dict()
    for value in state.values():
        assert isinstance(value, np.ndarray | int | float | str)
    resumed = WindowClassifier.from_state(clf, _roundtrip(state))
    got = part + resumed.update(X[101:])
    assert [(d.index, d.label, d.window) for d in got] == [
        (d.index, d.label, d.window) for d in whole
    ]
    for a, b in zip(got, whole, strict=True):
        np.testing.assert_allclose(a.log_likelihoods, b.log_likelihoods, rtol=1e-12)


def test_from_state_refuses_other_objects() -> None:
    with pytest.raises(ValueError, match="must be the dict returned by WindowClassifier"):
        WindowClassifier.from_state(FITTED["uniform"][0], {"kind": "OnlineFilter"})


def test_from_state_refuses_another_version() -> None:
    clf = FITTED["uniform"][0]
    state = WindowClassifier(clf).state_dict()
    state["version"] = 0
    with pytest.raises(ValueError, match="has version 0"):
        WindowClassifier.from_state(clf, state)


def test_from_state_refuses_a_missing_entry() -> None:
    clf = FITTED["uniform"][0]
    state = WindowClassifier(clf).state_dict()
    del state["buffer_0"]
    with pytest.raises(ValueError, match="lacks the entry 'buffer_0'"):
        WindowClassifier.from_state(clf, state)


def test_from_state_refuses_another_classifier() -> None:
    state = WindowClassifier(FITTED["uniform"][0]).state_dict()
    with pytest.raises(ValueError, match="belongs to a classifier with 3 classes"):
        WindowClassifier.from_state(FITTED["shared"][0], state)


def test_from_state_refuses_an_inconsistent_state() -> None:
    clf, X = FITTED["uniform"]
    wc = WindowClassifier(clf)
    wc.update(X[:20])
    state = wc.state_dict()
    state["n_kept"] = 5
    with pytest.raises(ValueError, match="`state` is inconsistent"):
        WindowClassifier.from_state(clf, state)


# ---------------------------------------------------------------------------------------
# bad input


def _snapshot(wc: WindowClassifier) -> dict:
    return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in wc.state_dict().items()}


def _assert_same_state(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_nan_raises_with_stream_index_and_changes_nothing() -> None:
    clf, X = FITTED["uniform"]
    wc = WindowClassifier(clf, window=20, hop=5)
    wc.update(X[:30])
    before = _snapshot(wc)
    bad = X[30:40].copy()
    bad[4, 0] = np.inf
    with pytest.raises(ValueError, match="first at stream index 34"):
        wc.update(bad)
    _assert_same_state(before, _snapshot(wc))


def test_wrong_feature_count_changes_nothing() -> None:
    clf, X = FITTED["uniform"]
    wc = WindowClassifier(clf, window=20, hop=5)
    wc.update(X[:30])
    before = _snapshot(wc)
    with pytest.raises(ValueError, match=r"must have shape \(n, 2\)"):
        wc.update(np.zeros((4, 3)))
    _assert_same_state(before, _snapshot(wc))


def test_skip_leaves_out_invalid_samples_and_indexes_the_stream() -> None:
    clf, X = FITTED["uniform"]
    dirty = np.insert(X, [10, 40, 40], np.nan, axis=0)  # stream indices 10, 41, 42
    wc = WindowClassifier(clf, window=20, hop=5, on_invalid="skip")
    got = _feed(wc, dirty, [15, 30])
    clean = WindowClassifier(clf, window=20, hop=5).update(X)
    assert wc.n_skipped_ == 3 and wc.n_seen_ == dirty.shape[0]
    assert [d.label for d in got] == [d.label for d in clean]
    stream_index = np.flatnonzero(np.isfinite(dirty).all(axis=1))
    assert [d.index for d in got] == [int(stream_index[d.index]) for d in clean]


def test_unfitted_classifier_is_refused() -> None:
    with pytest.raises(NotFittedError, match="is not fitted yet"):
        WindowClassifier(HMMClassifier(GaussianHMM(2)))


def test_non_classifier_is_refused() -> None:
    with pytest.raises(TypeError, match="`classifier` must be a fitted HMMClassifier"):
        WindowClassifier(GaussianHMM(2))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"window": 0}, "`window` must be an integer >= 1"),
        ({"window": "auto"}, "`window` must be a positive integer or 'adaptive'"),
        ({"hop": 0}, "`hop` must be an integer >= 1"),
        ({"window": "adaptive", "min_window": 0}, "`min_window` must be an integer >= 1"),
        ({"window": "adaptive", "max_window": 10}, "`max_window` must be an integer >= 20"),
        ({"window": "adaptive", "margin_threshold": -1.0}, "`margin_threshold` must be"),
        ({"on_invalid": "drop"}, "`on_invalid` must be one of"),
    ],
)
def test_bad_arguments_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        WindowClassifier(FITTED["uniform"][0], **kwargs)


def test_mixture_rows_of_memoryless_models_match_logsumexp_even_far_in_the_tails():
    from scipy.special import logsumexp

    from bayes_intent.online.window import _mixture_log_likelihood

    rng = np.random.default_rng(3)
    log_dens = rng.normal(scale=5.0, size=(40, 6))
    log_dens[0] = [0.0, -900.0, -950.0, -2.0, -3.0, -4.0]  # one mixture lives in the tail
    log_dens[1] = -np.inf  # no component can emit this row
    log_dens[1, 3] = -5.0  # ... but one component, which mixture 0 never uses
    weights = rng.dirichlet(np.ones(6), size=4)
    weights[0] = [0.0, 0.7, 0.3, 0.0, 0.0, 0.0]
    with np.errstate(divide="ignore"):
        log_w = np.log(weights)
    out = _mixture_log_likelihood(log_dens, log_w)
    expected = logsumexp(log_dens[:, None, :] + log_w[None, :, :], axis=2)
    np.testing.assert_allclose(out, expected, rtol=1e-12)
    assert out[0, 0] == pytest.approx(-900.0 + np.log(0.7 + 0.3 * np.exp(-50.0)), rel=1e-12)
    assert out[1, 0] == -np.inf and np.isfinite(out[1, 1:]).all()
