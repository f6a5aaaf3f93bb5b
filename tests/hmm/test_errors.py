"""Every input message of the estimators, one test each."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_intent.exceptions import NotFittedError
from bayes_intent.hmm import CategoricalHMM, GaussianHMM

START = [1.0, 0.0]
TRANS = [[0.9, 0.1], [0.0, 1.0]]


def _model(**kw):
    return GaussianHMM.from_params(START, TRANS, [[0.0], [3.0]], [[1.0], [1.0]], **kw)


def test_nan_in_X():
    X = np.zeros((10, 1))
    X[4] = np.nan
    with pytest.raises(ValueError, match="NaN or infinite values in 1 rows \\(first at row 4\\)"):
        _model().score(X)


def test_inf_in_X_when_fitting():
    X = np.zeros((10, 2))
    X[2, 1] = np.inf
    with pytest.raises(ValueError, match="NaN or infinite"):
        GaussianHMM(2).fit(X)


def test_huge_finite_values_are_not_mistaken_for_inf():
    # their sum overflows to inf, which only triggers the elementwise test
    from bayes_intent._validation import check_sequences

    X = np.full((4, 1), 1e308)
    assert not np.isfinite(X.sum())
    np.testing.assert_array_equal(check_sequences(X)[0], X)
    X[3] = -np.inf
    with pytest.raises(ValueError, match="NaN or infinite values in 1 rows \\(first at row 3\\)"):
        check_sequences(X)


def test_wrong_n_features():
    with pytest.raises(ValueError, match="`X` has 3 features but the model was fitted with 1"):
        _model().score(np.zeros((5, 3)))


def test_one_dimensional_X():
    with pytest.raises(ValueError, match="must be 2-D .*reshape\\(-1, 1\\)"):
        _model().score(np.zeros(5))


def test_non_numeric_X():
    with pytest.raises(TypeError, match="must hold real numbers"):
        _model().score(np.array([["a"], ["b"]]))


def test_lengths_do_not_sum():
    with pytest.raises(
        ValueError, match="`lengths` must sum to the number of rows of `X` \\(10\\); they sum to 9"
    ):
        _model().score(np.zeros((10, 1)), [4, 5])


def test_lengths_with_zero():
    with pytest.raises(ValueError, match="`lengths` must be positive; entries \\[1\\]"):
        _model().score(np.zeros((10, 1)), [10, 0])


def test_lengths_not_integers():
    with pytest.raises(TypeError, match="`lengths` must be a 1-D sequence of integers"):
        _model().score(np.zeros((10, 1)), [4.5, 5.5])


def test_lengths_with_list_input():
    with pytest.raises(ValueError, match="`lengths` must be None when `X` is a list"):
        _model().score([np.zeros((3, 1))], [3])


def test_ragged_feature_counts_in_list():
    with pytest.raises(ValueError, match="same number of features"):
        _model().score([np.zeros((3, 1)), np.zeros((3, 2))])


def test_sequence_too_short_for_left_right_fit():
    model = GaussianHMM(4, topology="linear")
    X = np.random.default_rng(0).normal(size=(23, 1))
    with pytest.raises(ValueError, match="shorter than the 4 samples the linear topology needs"):
        model.fit(X, [20, 3])


def test_too_short_sequence_scores_minus_inf_and_decode_says_why():
    model = GaussianHMM.from_params(START, TRANS, [[0.0], [3.0]], [[1.0], [1.0]], topology="linear")
    assert model.score(np.zeros((1, 1))) == -np.inf
    with pytest.raises(
        ValueError, match="sequence 0 has 1 samples and the linear topology needs at least 2"
    ):
        model.decode(np.zeros((1, 1)))


def test_non_stochastic_transmat():
    with pytest.raises(
        ValueError, match="`transmat` must be stochastic .* row\\(s\\) \\[1\\] sum to \\[0.5\\]"
    ):
        GaussianHMM.from_params(START, [[0.9, 0.1], [0.0, 0.5]], [[0.0], [3.0]], [[1.0], [1.0]])


def test_non_stochastic_startprob():
    with pytest.raises(ValueError, match="`startprob` must be stochastic"):
        GaussianHMM.from_params([0.5, 0.6], TRANS, [[0.0], [3.0]], [[1.0], [1.0]])


def test_negative_probability():
    with pytest.raises(ValueError, match="`transmat` must hold finite non-negative probabilities"):
        GaussianHMM.from_params(START, [[1.1, -0.1], [0.0, 1.0]], [[0.0], [3.0]], [[1.0], [1.0]])


def test_non_square_transmat():
    with pytest.raises(ValueError, match="`transmat` must be square"):
        GaussianHMM.from_params(START, [[1.0, 0.0]], [[0.0], [3.0]], [[1.0], [1.0]])


def test_negative_variance():
    with pytest.raises(ValueError, match="covars"):
        GaussianHMM.from_params(START, TRANS, [[0.0], [3.0]], [[1.0], [-1.0]])


def test_singular_full_covariance():
    with pytest.raises(ValueError, match="covars"):
        GaussianHMM.from_params(
            START, TRANS, [[0.0, 0.0], [3.0, 3.0]], [np.eye(2), [[1.0, 1.0], [1.0, 1.0]]], "full"
        )


def test_means_and_transmat_disagree_on_states():
    with pytest.raises(ValueError, match="`means` describe 3 states but `transmat` has 2"):
        GaussianHMM.from_params(START, TRANS, np.zeros((3, 1)), np.ones((3, 1)))


def test_parameters_forbidden_by_topology():
    with pytest.raises(ValueError, match="forbids"):
        GaussianHMM.from_params(
            [0.5, 0.5], TRANS, [[0.0], [3.0]], [[1.0], [1.0]], topology="left-right"
        )


def test_bad_covariance_type():
    with pytest.raises(
        ValueError, match="`covariance_type` must be one of \\['diag', 'full'\\]; got 'spherical'"
    ):
        GaussianHMM(2, covariance_type="spherical").fit(np.zeros((10, 1)) + np.arange(10)[:, None])


def test_bad_n_states():
    with pytest.raises(ValueError, match="`n_states` must be an integer >= 1; got 0"):
        GaussianHMM(0).fit(np.zeros((10, 1)))


def test_bad_n_states_type():
    with pytest.raises(TypeError, match="`n_states` must be an integer >= 1; got 2.5"):
        GaussianHMM(2.5).fit(np.zeros((10, 1)))  # type: ignore[arg-type]


def test_bad_init():
    with pytest.raises(ValueError, match="`init` must be one of"):
        GaussianHMM(2, init="random").fit(np.zeros((10, 1)))


def test_init_keep_without_parameters():
    with pytest.raises(ValueError, match="`init='keep'` needs current parameters"):
        GaussianHMM(2, init="keep").fit(np.zeros((10, 1)))


def test_bad_implementation():
    with pytest.raises(
        ValueError, match="`implementation` must be one of \\['numba', 'reference'\\]"
    ):
        GaussianHMM(2, implementation="cuda").fit(np.zeros((10, 1)))


def test_bad_random_state():
    with pytest.raises(TypeError, match="`random_state` must be None, an int"):
        GaussianHMM(2, random_state="seed").fit(np.arange(10.0)[:, None])


def test_unknown_parameter_in_set_params():
    with pytest.raises(ValueError, match="GaussianHMM has no parameter 'n_components'"):
        GaussianHMM().set_params(n_components=3)


def test_not_fitted():
    with pytest.raises(
        NotFittedError, match="call fit\\(X, lengths\\) or build it with GaussianHMM.from_params"
    ):
        GaussianHMM(2).score(np.zeros((3, 1)))


def test_categorical_symbol_out_of_range():
    model = CategoricalHMM.from_params([1.0], [[1.0]], [[0.5, 0.5]])
    with pytest.raises(ValueError, match="holds symbol 2 but the model knows 2 symbols \\(0..1\\)"):
        model.score(np.array([[0], [2]]))


def test_categorical_non_integer_symbol():
    model = CategoricalHMM.from_params([1.0], [[1.0]], [[0.5, 0.5]])
    with pytest.raises(ValueError, match="must hold integer symbols >= 0; row 1 holds 0.5"):
        model.score(np.array([[0.0], [0.5]]))


def test_categorical_negative_symbol():
    with pytest.raises(ValueError, match="integer symbols >= 0"):
        CategoricalHMM(2).fit(np.array([[0], [-1], [1]]))


def test_bad_algorithm():
    with pytest.raises(ValueError, match="`algorithm` must be 'viterbi' or 'map'"):
        _model().decode(np.zeros((3, 1)), algorithm="beam")


def test_bad_n_samples():
    with pytest.raises(ValueError, match="`n_samples` must be an integer >= 1; got 0"):
        _model().sample(0)


# ---------------------------------------------------------------- numeric settings, checked first
def _two_clusters(scale=1.0):
    rng = np.random.default_rng(0)
    return np.concatenate([rng.normal(0, 1, (40, 1)), rng.normal(5, 1, (40, 1))]) * scale


def test_negative_tol_is_refused():
    # it used to be accepted and to silence the ConvergenceWarning
    with pytest.raises(ValueError, match="`tol` must be a finite number >= 0; got -1"):
        GaussianHMM(2, tol=-1).fit(_two_clusters())


def test_zero_tol_runs_to_n_iter_without_a_warning(recwarn):
    model = GaussianHMM(2, tol=0, n_iter=3, random_state=0).fit(_two_clusters())
    assert model.monitor_.iter <= 3
    assert not [w for w in recwarn if w.category.__name__ == "ConvergenceWarning"]


def test_non_positive_var_floor():
    with pytest.raises(ValueError, match="`var_floor` must be a finite number > 0; got 0"):
        GaussianHMM(2, var_floor=0).fit(_two_clusters())


def test_negative_n_iter():
    with pytest.raises(ValueError, match="`n_iter` must be an integer >= 0; got -1"):
        GaussianHMM(2, n_iter=-1).fit(_two_clusters())


def test_gmm_n_mix_is_checked_before_any_work(monkeypatch):
    from bayes_intent.hmm import GMMHMM, training

    def no_work(*args, **kwargs):
        raise AssertionError("initialization ran before the settings were checked")

    monkeypatch.setattr(training, "kmeans_assignments", no_work)
    with pytest.raises(ValueError, match="`n_mix` must be an integer >= 1; got -3"):
        GMMHMM(2, n_mix=-3).fit(_two_clusters())


def test_numpy_scalars_are_accepted_as_settings():
    from bayes_intent.hmm import GMMHMM

    kwargs = dict(n_iter=np.int64(5), tol=np.float32(1e-3), var_floor=np.float32(1e-3))
    ref = GaussianHMM(2, n_iter=5, tol=1e-3, var_floor=1e-3, random_state=0).fit(_two_clusters())
    ours = GaussianHMM(np.int64(2), random_state=0, **kwargs).fit(_two_clusters())
    np.testing.assert_allclose(ours.means_, ref.means_, rtol=1e-6)
    GMMHMM(np.int64(2), n_mix=np.int64(2), random_state=0, **kwargs).fit(_two_clusters())


# ---------------------------------------------------------------- the data's scale
def test_fit_on_overflowing_data_names_the_scale():
    with pytest.raises(ValueError, match=r"`X` has magnitude .*e\+160 .*rescale it"):
        GaussianHMM(2).fit(_two_clusters(1e160))


def test_fit_on_underflowing_data_names_the_scale():
    with pytest.raises(ValueError, match=r"`X` feature 0 varies by only .*e-155 .*rescale it"):
        GaussianHMM(2).fit(_two_clusters(1e-155))


def test_decoding_data_far_off_the_model_scale_says_so():
    model = _model()
    with pytest.raises(
        ValueError, match=r"emission log-likelihood of every state is -inf .*magnitude 3e\+160"
    ):
        model.decode(np.array([[0.0], [3e160]]))


def test_em_zero_probability_from_the_scale_is_not_blamed_on_the_topology():
    # data within the checked range, but so far from states this narrow that every density
    # underflows: the message must name the scale, not the topology
    model = GaussianHMM.from_params(START, TRANS, [[0.0], [3.0]], [[1e-200], [1e-200]])
    with pytest.raises(ValueError, match=r"at EM iteration 0: .*every state is -inf") as info:
        model.fit(_two_clusters(1e100))
    assert "topology" not in str(info.value)


# --- the list input goes through the same sequence check as (X, lengths) -------------------


def _symmetric():
    return GaussianHMM.from_params(
        [0.5, 0.5], [[0.9, 0.1], [0.1, 0.9]], [[0.0], [3.0]], [[1.0], [1.0]]
    )


@pytest.mark.parametrize("method", ["score", "score_sequences", "predict_proba", "decode"])
def test_empty_sequence_in_list_is_refused_by_every_method(method):
    # it used to score 0 (or uninitialised memory), shift its neighbour's rows, or vanish
    X = np.linspace(0, 3, 50)[:, None]
    empty = np.empty((0, 1))
    with pytest.raises(ValueError, match=r"`X\[1\]` must contain at least one sample"):
        getattr(_symmetric(), method)([X, empty])
    with pytest.raises(ValueError, match=r"`X\[0\]` must contain at least one sample"):
        getattr(_symmetric(), method)([empty, X])


def test_rows_as_nested_lists_give_the_array_results():
    model = _symmetric()
    X = np.linspace(0, 3, 50)[:, None]
    assert model.score(X.tolist()) == model.score(X)
    np.testing.assert_array_equal(model.predict(X.tolist(), [20, 30]), model.predict(X, [20, 30]))


@pytest.mark.filterwarnings("ignore::bayes_intent.exceptions.ConvergenceWarning")
def test_float32_tolerance_is_accepted():
    X = np.linspace(0, 3, 40)[:, None]
    model = GaussianHMM(
        2, tol=np.float32(1e-3), var_floor=np.float32(1e-6), n_iter=3, random_state=0
    )
    assert np.isfinite(model.fit(X).score(X))


def test_categorical_huge_symbol_without_n_symbols():
    with pytest.raises(ValueError, match=r"must hold symbols below 65536 when `n_symbols` is not"):
        CategoricalHMM(2, random_state=0).fit(np.array([[0], [10**9], [1]]))


@pytest.mark.filterwarnings("ignore::bayes_intent.exceptions.ConvergenceWarning")
def test_categorical_large_alphabet_when_given_explicitly():
    X = np.array([[0], [70_000], [1], [0]])
    model = CategoricalHMM(1, n_symbols=70_001, n_iter=1, random_state=0).fit(X)
    assert model.emissionprob_.shape == (1, 70_001)
