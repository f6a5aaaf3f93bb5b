"""The kernels check shapes and sequence offsets before any compiled code runs.

Each message once; every public kernel goes through the same check.
"""

from __future__ import annotations

import numpy as np
import pytest

from bayes_intent.hmm import kernels

K, N = 3, 10


def _args(bounds=(0, 4, N), n_rows=N):
    rng = np.random.default_rng(0)
    lpi = np.log(rng.dirichlet(np.ones(K)))
    la = np.log(rng.dirichlet(np.ones(K), K))
    return lpi, la, np.zeros(K), rng.normal(size=(n_rows, K)), np.asarray(bounds, dtype=np.int64)


def _calls():
    """Every public kernel, as a function of the five common arguments."""
    return {
        "score": kernels.score,
        "forward": kernels.forward,
        "backward": kernels.backward,
        "posteriors": kernels.posteriors,
        "posteriors_into": lambda *a: kernels.posteriors_into(*a, np.zeros(a[3].shape)),
        "viterbi": kernels.viterbi,
        "sample_paths": lambda *a: kernels.sample_paths(*a, np.full((2, a[3].shape[0]), 0.5)),
    }


@pytest.mark.parametrize("kernel", sorted(_calls()))
@pytest.mark.parametrize(
    ("bounds", "message"),
    [
        ((0, 4, 1000), r"`bounds` must end at the number of rows of `log_lik` \(10\)"),
        ((0, 4, 8), r"`bounds` must end at the number of rows of `log_lik` \(10\)"),
        ((1, 4, N), "`bounds` must start at 0"),
        ((0, 4, 4, N), "`bounds` must increase strictly .* offset 2 is 4 after 4"),
        ((0, 6, 4, N), "`bounds` must increase strictly .* offset 2 is 4 after 6"),
        ((0, -5, N), "`bounds` must increase strictly .* offset 1 is -5 after 0"),
        ((0,), "`bounds` must name at least one sequence"),
    ],
)
def test_every_kernel_refuses_bad_bounds(kernel, bounds, message):
    lpi, la, lend, ll, b = _args(bounds)
    with pytest.raises(ValueError, match=message):
        _calls()[kernel](lpi, la, lend, ll, b)


@pytest.mark.parametrize("kernel", sorted(_calls()))
def test_every_kernel_accepts_valid_bounds_of_other_integer_dtypes(kernel):
    lpi, la, lend, ll, b = _args()
    want = _calls()[kernel](lpi, la, lend, ll, b)
    got = _calls()[kernel](lpi, la, lend, ll, b.astype(np.int32))
    for g, w in zip(
        got if isinstance(got, tuple) else (got,),
        want if isinstance(want, tuple) else (want,),
        strict=True,
    ):
        np.testing.assert_array_equal(g, w)


def test_bounds_wider_than_int64_are_refused():
    lpi, la, lend, ll, _ = _args()
    with pytest.raises(ValueError, match="`bounds` must fit in int64"):
        kernels.score(lpi, la, lend, ll, np.array([0, 2**63, N], dtype=np.uint64))


def test_float_bounds_are_refused():
    lpi, la, lend, ll, b = _args()
    with pytest.raises(TypeError, match="`bounds` must be a 1-D array of integer offsets"):
        kernels.score(lpi, la, lend, ll, b.astype(float))


def test_two_dimensional_bounds_are_refused():
    lpi, la, lend, ll, b = _args()
    with pytest.raises(ValueError, match="`bounds` must be 1-D; got shape"):
        kernels.score(lpi, la, lend, ll, b[None, :])


@pytest.mark.parametrize(
    ("which", "bad", "message"),
    [
        (0, np.zeros(K + 1), r"`log_startprob` must have shape \(3,\) to match the 3 columns"),
        (1, np.zeros((K, K + 1)), r"`log_transmat` must have shape \(3, 3\)"),
        (1, np.zeros((K + 1, K + 1)), r"`log_transmat` must have shape \(3, 3\)"),
        (2, np.zeros(K - 1), r"`log_endprob` must have shape \(3,\)"),
        (3, np.zeros(N), r"`log_lik` must be 2-D of shape \(n_rows, n_states\)"),
        (3, np.zeros((N, 0)), r"`log_lik` must be 2-D of shape \(n_rows, n_states\)"),
    ],
)
def test_shapes_must_agree_on_the_number_of_states(which, bad, message):
    args = list(_args())
    args[which] = bad
    for call in _calls().values():
        with pytest.raises(ValueError, match=message):
            call(*args)


def test_non_numeric_parameters_are_refused():
    lpi, la, lend, ll, b = _args()
    with pytest.raises(TypeError, match="`log_transmat` must be a real float64 array"):
        kernels.score(lpi, la.astype(str), lend, ll, b)


def test_non_contiguous_and_other_float_inputs_give_the_same_results():
    # converted once at the boundary: the compiled code only ever sees C-contiguous float64
    lpi, la, lend, ll, b = _args()
    want = kernels.posteriors(lpi, la, lend, ll, b)
    wide = np.zeros((N, 2 * K))
    wide[:, ::2] = ll
    got = kernels.posteriors(
        lpi.tolist(), np.asfortranarray(la), lend.astype(np.float32), wide[:, ::2], b
    )
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)


def test_uniforms_must_match_the_rows():
    lpi, la, lend, ll, b = _args()
    with pytest.raises(ValueError, match=r"`uniforms` must have shape \(n_draws, 10\)"):
        kernels.sample_paths(lpi, la, lend, ll, b, np.full((2, N - 1), 0.5))


def test_posteriors_buffer_must_match_log_lik():
    lpi, la, lend, ll, b = _args()
    with pytest.raises(ValueError, match=r"`gamma` must be a C-contiguous float64 array of shape"):
        kernels.posteriors_into(lpi, la, lend, ll, b, np.zeros((N - 1, K)))


def test_bounds_fault_locates_the_first_fault():
    assert kernels.bounds_fault(np.array([0, 3, 5]), 5) == -1
    assert kernels.bounds_fault(np.array([0, 3, 5]), 6) == 2
    assert kernels.bounds_fault(np.array([0, 3, 3, 5]), 5) == 2
    assert kernels.bounds_fault(np.array([2, 3, 5]), 5) == 0
    assert kernels.bounds_fault(np.array([0]), 0) == 0
    assert kernels.bounds_fault(np.zeros(0, dtype=np.int64), 0) == 0


# --- the streaming entries check their arrays against the model too -----------------------


def _carry_params(k=3):
    la = np.log(np.full((k, k), 1.0 / k))
    return kernels.forward_carry_params(np.log(np.full(k, 1.0 / k)), la)


def test_forward_carry_refuses_a_chunk_of_other_width():
    params = _carry_params(3)
    with pytest.raises(
        ValueError, match=r"`log_lik` must be a C-contiguous float64 array .*3 columns"
    ):
        kernels.forward_carry(params, np.zeros((4, 2)), np.zeros(3), False, np.zeros((4, 3)))


def test_forward_carry_refuses_a_carry_of_other_length():
    params = _carry_params(3)
    with pytest.raises(ValueError, match=r"`carry` must be a C-contiguous float64 array"):
        kernels.forward_carry(params, np.zeros((4, 3)), np.zeros(5), True, np.zeros((4, 3)))


def test_forward_carry_refuses_an_output_of_other_rows():
    params = _carry_params(3)
    with pytest.raises(ValueError, match=r"`filtered` must have the rows of `log_lik` \(4\)"):
        kernels.forward_carry(params, np.zeros((4, 3)), np.zeros(3), False, np.zeros((2, 3)))


def _models_params(m=2, k=3):
    lpi = np.log(np.full((m, k), 1.0 / k))
    la = np.log(np.full((m, k, k), 1.0 / k))
    return kernels.score_models_params(lpi, la, np.zeros((m, k)))


def test_score_models_refuses_bounds_past_the_rows():
    with pytest.raises(ValueError, match=r"`bounds` must be offsets 0 < ... < 6"):
        kernels.score_models(
            _models_params(), np.zeros((1, 6, 3)), np.array([0, 4, 9]), np.zeros(2, np.int64)
        )


def test_score_models_refuses_a_group_outside_the_matrices():
    with pytest.raises(ValueError, match=r"`group` must give each of the 2 models"):
        kernels.score_models(
            _models_params(), np.zeros((1, 6, 3)), np.array([0, 6]), np.array([0, 1])
        )


def test_score_models_refuses_matrices_of_other_states():
    with pytest.raises(ValueError, match=r"`log_lik` must have shape \(n_groups, n_rows, 3\)"):
        kernels.score_models(
            _models_params(), np.zeros((1, 6, 4)), np.array([0, 6]), np.zeros(2, np.int64)
        )
