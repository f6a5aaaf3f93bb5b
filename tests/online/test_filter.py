"""OnlineFilter: chunked updates equal the batch kernels and an independent log-space oracle."""

from __future__ import annotations

import io
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bayes_intent.exceptions import ConvergenceWarning, NotFittedError
from bayes_intent.hmm import GMMHMM, HMM, CategoricalHMM, GaussianHMM
from bayes_intent.hmm import kernels as fast
from bayes_intent.hmm.emissions import TiedMixtureEmission
from bayes_intent.hmm.kernels import reference as ref
from bayes_intent.hmm.topology import left_right
from bayes_intent.network import compile_network
from bayes_intent.online import OnlineFilter
from tests.hmm.test_kernels_carry import log_filter
from tests.network.conftest import random_unit

T_LEN = 150

pytestmark = pytest.mark.filterwarnings("ignore::bayes_intent.exceptions.ConvergenceWarning")


def _log(p: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(p)


def _gaussian_data(seed: int, n: int = T_LEN, d: int = 2) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    X[n // 3 : 2 * n // 3] += 2.5
    return X


def _models() -> dict[str, tuple[object, np.ndarray]]:
    X = _gaussian_data(0)
    rng = np.random.default_rng(1)
    sym = rng.integers(0, 4, size=(T_LEN, 1)).astype(float)
    tied = TiedMixtureEmission(
        rng.dirichlet(np.ones(5), size=3), rng.normal(size=(5, 2)), np.ones((5, 2))
    )
    return {
        "gaussian": (GaussianHMM(4, n_iter=5, random_state=0).fit(X), X),
        "gaussian-left-right": (
            GaussianHMM(3, topology=left_right(3, end="last"), n_iter=5, random_state=0).fit(X),
            X,
        ),
        "gmm": (GMMHMM(2, n_mix=2, n_iter=3, random_state=0).fit(X), X),
        "categorical": (CategoricalHMM(3, n_iter=5, random_state=0).fit(sym), sym),
        "tied": (HMM(tied, init="keep", n_iter=2, random_state=0).fit(X), X),
        "reference": (
            GaussianHMM(3, n_iter=3, implementation="reference", random_state=0).fit(X[:60]),
            X[:60],
        ),
    }


with warnings.catch_warnings():
    warnings.simplefilter("ignore", ConvergenceWarning)
    MODELS = _models()


def _batch(model, X):  # noqa: ANN001, ANN202
    """Batch forward pass (every end weight 1) from the model's own emission matrix."""
    ll = model.emission_.log_likelihood(X)
    lpi, la = _log(model.startprob_), _log(model.transmat_)
    lp, filtered = fast.forward(lpi, la, np.zeros(la.shape[0]), ll, np.array([0, X.shape[0]]))
    return lp[0], filtered, ll, lpi, la


def _feed(filt: OnlineFilter, X: np.ndarray, sizes: list[int]) -> np.ndarray:
    out, s = [], 0
    for n in sizes:
        out.append(filt.update(X[s : s + n]))
        s += n
    out.append(filt.update(X[s:]))
    return np.concatenate(out)


chunkings = st.lists(st.integers(0, 40), min_size=0, max_size=12)


@pytest.mark.parametrize("name", list(MODELS))
@settings(max_examples=10, deadline=None, derandomize=True)
@given(sizes=chunkings)
def test_any_chunking_gives_the_batch_forward_pass(name: str, sizes: list[int]) -> None:
    model, X = MODELS[name]
    filt = OnlineFilter(model)
    rows = _feed(filt, X, sizes)
    lp, filtered, ll, lpi, la = _batch(model, X)
    np.testing.assert_allclose(rows, filtered, rtol=0, atol=1e-10)
    np.testing.assert_allclose(filt.log_likelihood_, lp, rtol=1e-9)
    # an independent oracle: log-space forward with scipy's logsumexp
    o_lp, o_rows = log_filter(lpi, la, ll)
    np.testing.assert_allclose(rows, o_rows, rtol=0, atol=1e-10)
    np.testing.assert_allclose(filt.log_likelihood_, o_lp, rtol=1e-9)
    assert filt.n_seen_ == X.shape[0] and filt.n_skipped_ == 0


@pytest.mark.parametrize("name", ["gaussian", "gmm", "categorical"])
def test_prefix_likelihood_is_the_batch_score(name: str) -> None:
    # ergodic models may end anywhere: the prefix likelihood is model.score
    model, X = MODELS[name]
    filt = OnlineFilter(model)
    for t in (1, 17, X.shape[0]):
        filt.reset()
        filt.update(X[:t])
        np.testing.assert_allclose(filt.log_likelihood_, model.score(X[:t]), rtol=1e-9)


def test_end_probabilities_are_not_applied() -> None:
    model, X = MODELS["gaussian-left-right"]
    X = X[:60]  # in the middle segment: the last state is unlikely yet
    filt = OnlineFilter(model)
    filt.update(X)
    lp_free = _batch(model, X)[0]
    np.testing.assert_allclose(filt.log_likelihood_, lp_free, rtol=1e-12)
    assert model.score(X) < filt.log_likelihood_ - 1e-6  # the end vector costs something


@pytest.mark.parametrize("name", ["gaussian", "gaussian-left-right", "categorical"])
@pytest.mark.parametrize("lag", [1, 4])
@settings(max_examples=5, deadline=None, derandomize=True)
@given(sizes=chunkings)
def test_fixed_lag_rows_are_prefix_posteriors(name: str, lag: int, sizes: list[int]) -> None:
    model, X = MODELS[name]
    X = X[:60]
    filt = OnlineFilter(model, lag=lag)
    rows = _feed(filt, X, sizes)
    assert rows.shape == (X.shape[0] - lag, model.n_states)
    tail = filt.flush()
    _, _, ll, lpi, la = _batch(model, X)
    k = la.shape[0]
    for r in (0, 7, X.shape[0] - lag - 1):
        n = r + lag + 1
        b = np.array([0, n])
        gamma = fast.posteriors(lpi, la, np.zeros(k), ll[:n], b)[1]
        np.testing.assert_allclose(rows[r], gamma[r], rtol=0, atol=1e-10)
        gamma_ref = ref.posteriors(lpi, la, np.zeros(k), ll[:n], b)[1]
        np.testing.assert_allclose(rows[r], gamma_ref[r], rtol=0, atol=1e-10)
    # flush: the rows still pending, smoothed with the whole stream
    gamma = ref.posteriors(lpi, la, np.zeros(k), ll, np.array([0, X.shape[0]]))[1]
    np.testing.assert_allclose(tail, gamma[-lag:], rtol=0, atol=1e-10)
    assert filt.flush().shape == (0, k)


def test_lag_longer_than_stream_flushes_everything() -> None:
    model, X = MODELS["gaussian"]
    filt = OnlineFilter(model, lag=10)
    assert filt.update(X[:4]).shape == (0, 4)
    tail = filt.flush()
    _, _, ll, lpi, la = _batch(model, X[:4])
    gamma = ref.posteriors(lpi, la, np.zeros(4), ll, np.array([0, 4]))[1]
    np.testing.assert_allclose(tail, gamma, rtol=0, atol=1e-10)


def test_compiled_network() -> None:
    rng = np.random.default_rng(3)
    units = [random_unit("a", 2, rng), random_unit("b", 3, rng)]
    net = compile_network("(a | b) <a | b>", units)
    X = rng.normal(scale=2.0, size=(80, 2))
    lpi, la, _ = net.expand("sum")
    ll = net.log_likelihood(X)[:, net.state_col]
    o_lp, o_rows = log_filter(lpi, la, ll)
    filt = OnlineFilter(net)
    rows = _feed(filt, X, [3, 1, 20])
    np.testing.assert_allclose(rows, o_rows, rtol=0, atol=1e-10)
    np.testing.assert_allclose(filt.log_likelihood_, o_lp, rtol=1e-9)


def test_impossible_stream_gives_minus_inf_and_zero_rows() -> None:
    model = CategoricalHMM.from_params([1.0, 0.0], [[0.5, 0.5], [0.0, 1.0]], [[1, 0], [0, 1]])
    filt = OnlineFilter(model)
    filt.update([[0.0], [1.0]])
    rows = filt.update([[0.0], [1.0]])  # state 1 is absorbing and cannot emit 0
    assert filt.log_likelihood_ == -np.inf
    np.testing.assert_array_equal(rows, 0.0)
    assert not np.isnan(filt.update([[1.0]])).any()


# ---------------------------------------------------------------------------------------
# state


def _roundtrip(state: dict) -> dict:
    buf = io.BytesIO()
    np.savez(buf, **state)
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as data:
        return {k: data[k].item() if data[k].ndim == 0 else data[k] for k in data.files}


@pytest.mark.parametrize("lag", [0, 3])
def test_restore_continues_as_if_never_stopped(lag: int) -> None:
    model, X = MODELS["gaussian"]
    whole = OnlineFilter(model, lag=lag)
    expected = np.concatenate([whole.update(X), whole.flush()])
    first = OnlineFilter(model, lag=lag)
    part = first.update(X[:37])
    state = first.state_dict()
    for value in state.values():
        assert isinstance(value, np.ndarray | int | float | str)
    resumed = OnlineFilter.from_state(model, _roundtrip(state))
    rest = np.concatenate([resumed.update(X[37:]), resumed.flush()])
    np.testing.assert_allclose(np.concatenate([part, rest]), expected, rtol=0, atol=1e-13)
    assert resumed.log_likelihood_ == pytest.approx(whole.log_likelihood_, rel=1e-13)
    assert resumed.n_seen_ == whole.n_seen_


def test_reset_starts_a_new_stream() -> None:
    model, X = MODELS["gaussian"]
    filt = OnlineFilter(model)
    first = filt.update(X[:20])
    filt.update(X[50:])
    filt.reset()
    np.testing.assert_array_equal(filt.update(X[:20]), first)
    assert filt.n_seen_ == 20


def test_from_state_refuses_other_objects() -> None:
    model, _ = MODELS["gaussian"]
    with pytest.raises(ValueError, match="must be the dict returned by OnlineFilter"):
        OnlineFilter.from_state(model, {"kind": "WindowClassifier"})


def test_from_state_refuses_another_version() -> None:
    model, _ = MODELS["gaussian"]
    state = OnlineFilter(model).state_dict()
    state["version"] = 99
    with pytest.raises(ValueError, match="has version 99"):
        OnlineFilter.from_state(model, state)


def test_from_state_refuses_a_missing_entry() -> None:
    model, _ = MODELS["gaussian"]
    state = OnlineFilter(model).state_dict()
    del state["carry"]
    with pytest.raises(ValueError, match="lacks the entry 'carry'"):
        OnlineFilter.from_state(model, state)


def test_from_state_refuses_another_model() -> None:
    model, _ = MODELS["gaussian"]
    other, _ = MODELS["gaussian-left-right"]
    with pytest.raises(ValueError, match="belongs to a model with 4 states"):
        OnlineFilter.from_state(other, OnlineFilter(model).state_dict())


def test_from_state_refuses_an_inconsistent_state() -> None:
    model, _ = MODELS["gaussian"]
    state = OnlineFilter(model).state_dict()
    state["carry"] = np.full(4, np.nan)
    with pytest.raises(ValueError, match="`state` is inconsistent"):
        OnlineFilter.from_state(model, state)


# ---------------------------------------------------------------------------------------
# bad input


def _snapshot(filt: OnlineFilter) -> dict:
    return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in filt.state_dict().items()}


def _assert_same_state(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


@pytest.mark.parametrize("lag", [0, 2])
def test_nan_raises_with_stream_index_and_changes_nothing(lag: int) -> None:
    model, X = MODELS["gaussian"]
    filt = OnlineFilter(model, lag=lag)
    filt.update(X[:10])
    before = _snapshot(filt)
    bad = X[10:15].copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="first at stream index 13"):
        filt.update(bad)
    _assert_same_state(before, _snapshot(filt))


@pytest.mark.parametrize("lag", [0, 2])
def test_wrong_feature_count_changes_nothing(lag: int) -> None:
    model, X = MODELS["gaussian"]
    filt = OnlineFilter(model, lag=lag)
    filt.update(X[:10])
    before = _snapshot(filt)
    with pytest.raises(ValueError, match=r"must have shape \(n, 2\)"):
        filt.update(np.zeros((3, 5)))
    _assert_same_state(before, _snapshot(filt))


def test_unknown_symbol_changes_nothing() -> None:
    model, X = MODELS["categorical"]
    filt = OnlineFilter(model)
    filt.update(X[:10])
    before = _snapshot(filt)
    with pytest.raises(ValueError):
        filt.update([[1.0], [9.0]])
    _assert_same_state(before, _snapshot(filt))


def test_skip_ignores_and_counts_invalid_samples() -> None:
    model, X = MODELS["gaussian"]
    dirty = X.copy()
    dirty[[5, 6, 90], 0] = [np.nan, np.inf, -np.inf]
    filt = OnlineFilter(model, on_invalid="skip")
    rows = _feed(filt, dirty, [5, 2, 50])
    clean = np.delete(X, [5, 6, 90], axis=0)
    lp, filtered, *_ = _batch(model, clean)
    np.testing.assert_allclose(rows, filtered, rtol=0, atol=1e-10)
    np.testing.assert_allclose(filt.log_likelihood_, lp, rtol=1e-9)
    assert filt.n_skipped_ == 3 and filt.n_seen_ == X.shape[0]


def test_unfitted_model_is_refused() -> None:
    with pytest.raises(NotFittedError, match="is not fitted yet"):
        OnlineFilter(GaussianHMM(3))


def test_non_model_is_refused() -> None:
    with pytest.raises(TypeError, match="`model` must be a fitted bayes_intent HMM"):
        OnlineFilter("GaussianHMM")


@pytest.mark.parametrize("lag", [-1, 1.5, True])
def test_bad_lag_is_refused(lag: object) -> None:
    with pytest.raises(ValueError, match="`lag` must be an integer >= 0"):
        OnlineFilter(MODELS["gaussian"][0], lag=lag)  # type: ignore[arg-type]


def test_bad_on_invalid_is_refused() -> None:
    with pytest.raises(ValueError, match="`on_invalid` must be one of"):
        OnlineFilter(MODELS["gaussian"][0], on_invalid="drop")
