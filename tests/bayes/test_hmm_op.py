"""The HMM marginal-likelihood Op: value, gradient, numba dispatch, and the PyMC model builder."""

from __future__ import annotations

import numpy as np
import pymc as pm
import pytensor
import pytensor.tensor as pt
import pytest
from pytensor.gradient import verify_grad

from bayes_intent.bayes.hmm_model import build_bayesian_hmm, model_info
from bayes_intent.bayes.hmm_op import HMMLogLikOp, hmm_loglik, scan_loglik
from bayes_intent.hmm import GaussianHMM, _kernels_ref
from bayes_intent.hmm.topology import left_right

K, N = 3, 23
BOUNDS = np.array([0, 9, 10, 23])  # includes a length-1 sequence


def _params(rng, structural=False):
    A = rng.dirichlet(np.ones(K), K)
    p = rng.dirichlet(np.ones(K))
    if structural:  # left-right: zeros below the diagonal and beyond one jump
        A = np.triu(A) * np.tri(K, K, 1).T
        A /= A.sum(1, keepdims=True)
        p = np.array([1.0, 0.0, 0.0])
    with np.errstate(divide="ignore"):
        return np.log(p), np.log(A), rng.normal(size=(N, K)) * 2.0


def _fn(builder, mode, lend):
    lpi, la, ll = pt.dvector("lpi"), pt.dmatrix("la"), pt.dmatrix("ll")
    out = builder(lpi, la, ll, BOUNDS, lend)
    grads = pytensor.grad(out, [lpi, la, ll])
    return pytensor.function([lpi, la, ll], [out, *grads], mode=mode)


@pytest.mark.parametrize("structural", [False, True])
def test_value_matches_reference_kernels_and_scan(structural):
    lpi, la, ll = _params(np.random.default_rng(0), structural)
    lend = np.array([0.0, 0.0, -np.inf]) if structural else np.zeros(K)
    want = _kernels_ref.score(lpi, la, lend, ll, BOUNDS).sum()
    op = _fn(hmm_loglik, "FAST_COMPILE", lend)(lpi, la, ll)
    sc = _fn(scan_loglik, "FAST_COMPILE", lend)(lpi, la, ll)
    assert op[0] == pytest.approx(want, abs=1e-10)
    assert sc[0] == pytest.approx(want, abs=1e-10)
    for g_op, g_sc in zip(op[1:], sc[1:], strict=False):
        # the scan cannot give a gradient at -inf entries' masks, the Op gives 0 there
        np.testing.assert_allclose(np.where(np.isfinite(g_op), g_op, 0), g_sc, atol=1e-10)
        assert np.all(np.isfinite(g_op))


def test_gradient_is_expected_counts_and_passes_verify_grad():
    rng = np.random.default_rng(1)
    lpi, la, ll = _params(rng)
    lend = np.zeros(K)
    _, g_pi, g_a, g_ll = _fn(hmm_loglik, "FAST_COMPILE", lend)(lpi, la, ll)
    # expected counts: gamma rows sum to one, start counts sum to n_seq, transitions to N - n_seq
    np.testing.assert_allclose(g_ll.sum(1), 1.0, atol=1e-12)
    assert g_pi.sum() == pytest.approx(3.0) and g_a.sum() == pytest.approx(N - 3)
    op = HMMLogLikOp(tuple(BOUNDS.tolist()), tuple(lend.tolist()))
    verify_grad(
        lambda a, b, c: op(a, b, c)[0],
        [lpi, la, ll],
        rng=np.random.default_rng(2),
        mode="FAST_COMPILE",
    )


def test_finite_differences_on_unnormalized_parameters():
    rng = np.random.default_rng(3)
    lpi, la, ll = _params(rng)
    f = _fn(hmm_loglik, "FAST_COMPILE", np.zeros(K))
    _, g_pi, g_a, g_ll = f(lpi, la, ll)
    eps = 1e-6
    for arr_idx, idx in [(1, (0, 2)), (2, (5, 1)), (0, (1,))]:
        args = [lpi.copy(), la.copy(), ll.copy()]
        args[arr_idx][idx] += eps
        up = f(*args)[0]
        args[arr_idx][idx] -= 2 * eps
        down = f(*args)[0]
        want = (up - down) / (2 * eps)
        got = [g_pi, g_a, g_ll][arr_idx][idx]
        assert got == pytest.approx(want, abs=1e-6)


def test_far_tail_gradient_stays_finite():
    # a sequence log-likelihood far below -745 (where naive log-sum-exp gradients turn NaN)
    lpi, la, ll = _params(np.random.default_rng(4))
    ll = ll - 400.0
    for builder in (hmm_loglik, scan_loglik):
        out = _fn(builder, "FAST_COMPILE", np.zeros(K))(lpi, la, ll)
        assert out[0] < -5000
        assert all(np.all(np.isfinite(g)) for g in out[1:])


def test_numba_mode_uses_registered_kernel():
    from pytensor.link.numba.dispatch import numba_funcify

    lpi, la, ll = _params(np.random.default_rng(5))
    op = HMMLogLikOp(tuple(BOUNDS.tolist()), (0.0, 0.0, 0.0))
    node = op.make_node(pt.dvector(), pt.dmatrix(), pt.dmatrix())
    impl = numba_funcify(op, node)
    assert impl.py_func.__name__ == "hmm_loglik_numba"  # not the object-mode fallback
    value, start, trans, gamma = impl(lpi, la, ll)
    ref = _fn(hmm_loglik, "FAST_COMPILE", np.zeros(K))(lpi, la, ll)
    assert float(value) == pytest.approx(ref[0], abs=1e-10)
    np.testing.assert_allclose(gamma, ref[3], atol=1e-12)
    np.testing.assert_allclose(trans, ref[2], atol=1e-12)
    out = _fn(hmm_loglik, "NUMBA", np.zeros(K))(lpi, la, ll)
    assert out[0] == pytest.approx(ref[0], abs=1e-10)


def test_op_rejects_bad_inputs():
    op = HMMLogLikOp((0, 3), (0.0, 0.0))
    with pytest.raises(TypeError, match="HMMLogLikOp takes log_startprob"):
        op(pt.dmatrix(), pt.dmatrix(), pt.dmatrix())
    out = op(pt.dvector("a"), pt.dmatrix("b"), pt.dmatrix("c"))
    with pytest.raises(NotImplementedError, match="through its log_prob output only"):
        pytensor.grad(out[1].sum(), out[1].owner.inputs[0])


@pytest.mark.parametrize("mode", ["FAST_COMPILE", "NUMBA"])
def test_bounds_as_input_serve_any_segmentation(mode):
    # one compiled function, offsets given at run time: equal to the reference kernels and to
    # the Op with the same offsets built in
    lpi, la, ll = _params(np.random.default_rng(6))
    lend = np.zeros(K)
    a, b, c = pt.dvector("lpi"), pt.dmatrix("la"), pt.dmatrix("ll")
    bounds = pt.lvector("bounds")
    out = hmm_loglik(a, b, c, bounds, lend)
    assert out.owner.op.bounds is None
    fn = pytensor.function([a, b, c, bounds], [out, *pytensor.grad(out, [a, b, c])], mode=mode)
    static = _fn(hmm_loglik, mode, lend)(lpi, la, ll)
    got = fn(lpi, la, ll, BOUNDS)
    for g, want in zip(got, static, strict=True):
        np.testing.assert_allclose(g, want, atol=1e-12)
    for other in ([0, N], [0, 1, 2, N], [0, 11, N]):
        ref = _kernels_ref.score(lpi, la, lend, ll, np.array(other)).sum()
        assert fn(lpi, la, ll, np.array(other))[0] == pytest.approx(ref, abs=1e-10)
    # short data: the same function, fewer rows
    ref = _kernels_ref.score(lpi, la, lend, ll[:7], np.array([0, 3, 7])).sum()
    assert fn(lpi, la, ll[:7], np.array([0, 3, 7]))[0] == pytest.approx(ref, abs=1e-10)
    op = HMMLogLikOp(None, tuple(lend.tolist()))
    verify_grad(
        lambda x, y, z: op(x, y, z, pt.as_tensor(BOUNDS))[0],
        [lpi, la, ll],
        rng=np.random.default_rng(7),
        mode="FAST_COMPILE",
    )


def test_bounds_input_errors():
    with pytest.raises(TypeError, match="exactly when it was built with bounds=None"):
        HMMLogLikOp((0, 3), (0.0, 0.0))(pt.dvector(), pt.dmatrix(), pt.dmatrix(), pt.lvector())
    with pytest.raises(TypeError, match="exactly when it was built with bounds=None"):
        HMMLogLikOp(None, (0.0, 0.0))(pt.dvector(), pt.dmatrix(), pt.dmatrix())
    with pytest.raises(TypeError, match="`bounds` must be a 1-D integer tensor"):
        HMMLogLikOp(None, (0.0, 0.0))(pt.dvector(), pt.dmatrix(), pt.dmatrix(), pt.dvector())


# --- the PyMC model -----------------------------------------------------------------------


def _truth():
    return GaussianHMM.from_params(
        [1.0, 0.0, 0.0],
        [[0.8, 0.2, 0.0], [0.0, 0.8, 0.2], [0.0, 0.0, 1.0]],
        means=[[0.0, 0.0], [3.0, 1.0], [6.0, -1.0]],
        covars=[[0.5, 0.5]] * 3,
    )


def _potential_value(model):
    out = model.replace_rvs_by_values([model.potentials[0]])[0]
    fn = model.compile_fn(
        out, inputs=model.value_vars, point_fn=True, mode="FAST_COMPILE", on_unused_input="ignore"
    )
    return fn(model.initial_point())


def _point_values(model, names):
    outs = model.replace_rvs_by_values([model[n] for n in names])
    fn = model.compile_fn(
        outs, inputs=model.value_vars, point_fn=True, mode="FAST_COMPILE", on_unused_input="ignore"
    )
    return dict(zip(names, fn(model.initial_point()), strict=False))


@pytest.mark.parametrize("topology", ["left-right", "ergodic"])
def test_model_likelihood_equals_estimator_score(topology):
    truth = _truth()
    seqs = [truth.sample(30, random_state=i)[0] for i in range(3)]
    model = build_bayesian_hmm(seqs, 3, topology=topology, priors="default")
    vals = _point_values(model, ["startprob", "transmat", "means", "covars"])
    if topology == "left-right":
        assert vals["transmat"][2, 0] == 0.0 and vals["transmat"][0, 2] == 0.0
        assert vals["startprob"].tolist() == [1.0, 0.0, 0.0]
    else:  # ordered first feature removes label switching
        assert np.all(np.diff(vals["means"][:, 0]) > 0)
        assert "means_ordered" in model.named_vars
    est = GaussianHMM.from_params(
        vals["startprob"], vals["transmat"], vals["means"], vals["covars"], topology=topology
    )
    X = np.concatenate(seqs)
    assert _potential_value(model) == pytest.approx(est.score(X, [30, 30, 30]), abs=1e-8)
    info = model_info(model)
    assert info.topology.name and info.bounds.tolist() == [0, 30, 60, 90]


@pytest.mark.parametrize(("emission", "cov"), [("gaussian", "full"), ("gmm", "diag")])
def test_op_and_scan_models_agree(emission, cov):
    # one short sequence, two states: scan graphs are slow to compile
    seqs = [_truth().sample(8, random_state=0)[0]]
    ip = None
    vals = []
    for lik in ("op", "scan"):
        model = build_bayesian_hmm(
            seqs,
            2,
            topology="ergodic",
            emission=emission,
            covariance_type=cov,
            priors="default",
            likelihood=lik,
        )
        ip = model.initial_point() if ip is None else ip
        logp = model.compile_logp(mode="FAST_COMPILE")(ip)
        dlogp = model.compile_dlogp(mode="FAST_COMPILE")(ip)
        vals.append((logp, dlogp))
    assert vals[0][0] == pytest.approx(vals[1][0], abs=1e-9)
    np.testing.assert_allclose(vals[0][1], vals[1][1], atol=1e-8)


def test_default_prior_warning_and_prior_errors():
    X = _truth().sample(20, random_state=0)[0]
    with pytest.warns(UserWarning, match="no `priors` given"):
        build_bayesian_hmm(X, 3)
    with pytest.warns(UserWarning, match=r"no prior given for \['transmat'"):
        build_bayesian_hmm(X, 3, priors={"startprob": 1.0})
    with pytest.raises(ValueError, match="`priors` has unknown keys"):
        build_bayesian_hmm(X, 3, priors={"foo": 1})
    with pytest.raises(TypeError, match="`priors` must be None, 'default' or a dict"):
        build_bayesian_hmm(X, 3, priors=3)
    full = {
        "startprob": 1.0,
        "transmat": -1.0,
        "means": (0.0, 1.0),
        "sigma": 1.0,
        "lkj_eta": 2.0,
        "weights": 1.0,
    }
    with pytest.raises(ValueError, match=r"`priors\['transmat'\]` concentrations must be positive"):
        build_bayesian_hmm(X, 3, priors=full)
    with pytest.raises(ValueError, match=r"`priors\['weights'\]` must be finite and > 0"):
        build_bayesian_hmm(X, 3, emission="gmm", priors={**full, "transmat": 1.0, "weights": 0.0})


_FULL_PRIORS = {
    "startprob": 1.0,
    "transmat": 1.0,
    "means": (0.0, 1.0),
    "sigma": 1.0,
    "lkj_eta": 2.0,
    "weights": 1.0,
}


@pytest.mark.parametrize(
    ("override", "match"),
    [
        # each of these used to build a model whose log-density is -inf everywhere
        ({"means": (0.0, -1.0)}, r"`priors\['means'\]\[1\]` must be finite and > 0"),
        ({"sigma": 0.0}, r"`priors\['sigma'\]` must be finite and > 0"),
        ({"sigma": [1.0, -2.0]}, r"`priors\['sigma'\]` must be finite and > 0"),
        (
            {"sigma": [1.0, 1.0, 1.0]},
            r"`priors\['sigma'\]` must be .*broadcastable to shape \(2,\)",
        ),
        ({"lkj_eta": 0.0}, r"`priors\['lkj_eta'\]` must be a finite number > 0; got 0"),
        ({"means": 1.0}, r"`priors\['means'\]` must be a \(mean, std\) pair"),
        ({"means": (np.nan, 1.0)}, r"`priors\['means'\]\[0\]` must be finite"),
    ],
)
def test_prior_scales_are_checked(override, match):
    X = _truth().sample(20, random_state=0)[0]
    with pytest.raises(ValueError, match=match):
        build_bayesian_hmm(X, 3, priors={**_FULL_PRIORS, **override})


def test_sequence_too_short_for_a_linear_topology():
    X = _truth().sample(20, random_state=0)[0]
    with pytest.raises(
        ValueError,
        match=r"`sequences\[1\]` has 2 samples but the linear topology with 3 states needs "
        r"at least 3 ",
    ):
        build_bayesian_hmm(X, 3, lengths=[18, 2], topology="linear", priors="default")


def test_numpy_integers_are_accepted():
    X = _truth().sample(20, random_state=0)[0]
    model = build_bayesian_hmm(
        X, np.int64(3), topology="ergodic", order_feature=np.int64(0), priors="default"
    )
    assert model_info(model).ordered_feature == 0


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"emission": "poisson"}, ValueError, "`emission` must be 'gaussian' or 'gmm'"),
        (
            {"covariance_type": "tied"},
            ValueError,
            r"`covariance_type` must be one of \['diag', 'full'\]",
        ),
        (
            {"emission": "gmm", "covariance_type": "full"},
            ValueError,
            "supports covariance_type='diag' only",
        ),
        ({"likelihood": "forward"}, ValueError, "`likelihood` must be 'op' or 'scan'"),
        (
            {"topology": "ergodic", "order_feature": 5},
            ValueError,
            "`order_feature` must be a feature index",
        ),
        ({"n_mix": 0}, ValueError, "`n_mix` must be an integer >= 1"),
        ({"topology": left_right(2)}, ValueError, "`topology` has 2 states"),
    ],
)
def test_builder_errors(kwargs, exc, match):
    X = _truth().sample(20, random_state=0)[0]
    with pytest.raises(exc, match=match):
        build_bayesian_hmm(X, 3, priors="default", **kwargs)


def test_model_info_error():
    with pytest.raises(TypeError, match="returned by build_bayesian_hmm"):
        model_info(pm.Model())


def test_models_differing_only_in_data_share_a_structure():
    truth = _truth()
    a = build_bayesian_hmm([truth.sample(30, random_state=0)[0]], 3, priors="default")
    b = build_bayesian_hmm(
        [truth.sample(n, random_state=n)[0] * 3.0 for n in (12, 25)], 3, priors="default"
    )
    ia, ib = model_info(a), model_info(b)
    assert ia.structure == ib.structure
    assert set(ib.data) == {"X", "bounds", "prior_means_mu", "prior_means_sd", "prior_sigma"}
    assert ib.data["bounds"].tolist() == [0, 12, 37]
    # the containers hold the values the graph reads
    np.testing.assert_array_equal(b["X"].get_value(), ib.data["X"])
    # changing what the graph is built from changes the key
    for kwargs in ({"topology": "ergodic"}, {"covariance_type": "full"},
                   {"priors": {**_default(), "transmat": 2.0}}):  # fmt: skip
        other = build_bayesian_hmm([truth.sample(30, random_state=0)[0]], 3,
                                   **{"priors": "default", **kwargs})  # fmt: skip
        assert model_info(other).structure != ia.structure, kwargs
    scan = build_bayesian_hmm([truth.sample(30, random_state=0)[0]], 3, priors="default",
                              likelihood="scan")  # fmt: skip
    assert "bounds" not in model_info(scan).data  # the scan unrolls over constant offsets


def _default():
    return {"startprob": 1.0, "transmat": 1.0, "means": (0.0, 3.0), "sigma": 1.0,
            "lkj_eta": 2.0, "weights": 1.0}  # fmt: skip


# --- offsets are checked before any compiled code reads rows -------------------------------


@pytest.mark.parametrize("mode", ["FAST_COMPILE", "NUMBA"])
def test_offsets_past_the_rows_are_refused_in_every_mode(mode):
    # they used to read past the end of log_lik (garbage, then a crash)
    lpi, la, ll = _params(np.random.default_rng(8))
    a, b, c = pt.dvector("lpi"), pt.dmatrix("la"), pt.dmatrix("ll")
    fixed = pytensor.function([a, b, c], hmm_loglik(a, b, c, [0, 5, 1000], np.zeros(K)), mode=mode)
    message = "HMMLogLikOp: `bounds` must" if mode == "NUMBA" else "must have the 1000 rows"
    with pytest.raises(ValueError, match=message):
        fixed(lpi, la, ll)
    bounds = pt.lvector("bounds")
    given = pytensor.function(
        [a, b, c, bounds], hmm_loglik(a, b, c, bounds, np.zeros(K)), mode=mode
    )
    for bad in ([0, 5, 1000], [0, 9, 4, N], [3, N], [0]):
        with pytest.raises(ValueError, match="`bounds` must"):
            given(lpi, la, ll, np.array(bad))
    assert np.isfinite(given(lpi, la, ll, BOUNDS))


def test_numba_mode_refuses_states_that_disagree():
    lpi, la, ll = _params(np.random.default_rng(9))
    a, b, c = pt.dvector("lpi"), pt.dmatrix("la"), pt.dmatrix("ll")
    fn = pytensor.function([a, b, c], hmm_loglik(a, b, c, BOUNDS, np.zeros(K)), mode="NUMBA")
    with pytest.raises(ValueError, match="must agree on the number of states K"):
        fn(lpi, la, ll[:, :2])


def test_model_with_new_data_of_another_length_is_refused():
    # pm.set_data with fewer rows (and the old offsets) used to corrupt the heap and abort
    truth = _truth()
    X = truth.sample(120, random_state=3)[0]
    model = build_bayesian_hmm(X, 3, priors="default")
    logp = model.compile_logp(mode="FAST_COMPILE")
    point = model.initial_point()
    assert np.isfinite(logp(point))
    with model:
        pm.set_data({"X": X[:40]})
    with pytest.raises(ValueError, match=r"`bounds` must end at the number of rows .* \(40\)"):
        logp(point)


@pytest.mark.parametrize("bad", [(0,), (1, 5), (0, 5, 5, 9), (0, 7, 3)])
def test_fixed_offsets_are_checked_when_the_graph_is_built(bad):
    a, b, c = pt.dvector("lpi"), pt.dmatrix("la"), pt.dmatrix("ll")
    with pytest.raises(ValueError, match=r"`bounds` must be sequence offsets \(0, l0"):
        hmm_loglik(a, b, c, np.array(bad), np.zeros(K))
