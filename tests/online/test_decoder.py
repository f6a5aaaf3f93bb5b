import itertools

import numpy as np
import pytest

from bayes_intent.hmm import GaussianHMM, left_right
from bayes_intent.hmm import kernels as fast
from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.hmm.kernels import reference as ref
from bayes_intent.network import UnitHMM, compile_network, free_network
from bayes_intent.network._decode import network_viterbi
from bayes_intent.online.decoder import OnlineDecoder
from bayes_intent.recognize import GestureSpotter
from bayes_intent.recognize.task import TaskRecognizer

from ..network.test_decode import sample_units
from ..network.test_spotting import gestures, stream

SEED = 20261218
# the models are fitted with a few EM iterations only: they need not converge
pytestmark = pytest.mark.filterwarnings("ignore::bayes_intent.exceptions.ConvergenceWarning")


def chunked(dec, X, rng, n_cuts=12):
    """Feed `X` in random chunks (empty ones included); returns outputs and delays."""
    cuts = np.sort(rng.integers(0, len(X) + 1, size=n_cuts))
    bounds = np.concatenate([[0], cuts, [len(X)]])
    outs, delays, states = [], [], []
    for a, b in itertools.pairwise(bounds):
        outs.append(dec.update(X[a:b]))
        delays.append(dec.delays_)
        states.append(dec.states_)
    outs.append(dec.flush())
    delays.append(dec.delays_)
    states.append(dec.states_)
    return outs, np.concatenate(delays), np.concatenate(states)


def switching_data(rng, n_runs=25, d=2):
    return np.concatenate(
        [rng.normal(m, 0.6, (rng.integers(4, 25), d)) for m in rng.integers(0, 4, n_runs)]
    )


# ---------------------------------------------------------------------- kernels, carried


@pytest.mark.parametrize("mod", [fast, ref], ids=["numba", "reference"])
@pytest.mark.parametrize("k", [1, 3, 8, 9, 20])
@pytest.mark.parametrize("sparse", [False, True])
def test_viterbi_chunk_continues_the_one_shot_kernel(mod, k, sparse):
    rng = np.random.default_rng(SEED + k)
    la = np.log(rng.dirichlet(np.ones(k), size=k))
    if sparse:
        la[rng.random((k, k)) < 0.5] = -np.inf
        np.fill_diagonal(la, -0.1)
    lpi, lend = np.log(rng.dirichlet(np.ones(k))), np.zeros(k)
    ll = rng.normal(scale=3.0, size=(150, k))
    log_prob, path = mod.viterbi(lpi, la, lend, ll, np.array([0, 150]))
    cuts = np.r_[0, np.sort(rng.choice(np.arange(1, 150), 9, replace=False)), 150]
    scores, offset, backs = np.zeros(k), 0.0, []
    for i, (a, b) in enumerate(itertools.pairwise(cuts)):
        scores, offset, back = mod.viterbi_chunk(lpi, la, ll[a:b], scores, offset, i == 0)
        backs.append(back)
    back = np.concatenate(backs)
    final = scores + lend
    z = int(np.argmax(final))
    assert offset + final[z] == log_prob[0]  # bit for bit
    got = [z]
    for t in range(149, 0, -1):
        got.append(int(back[t, got[-1]]))
    np.testing.assert_array_equal(got[::-1], path)


def test_viterbi_chunk_signatures_agree():
    import inspect

    assert fast.STREAM_NAMES == ref.STREAM_NAMES
    assert "viterbi_chunk" in fast.STREAM_NAMES
    assert inspect.signature(fast.viterbi_chunk) == inspect.signature(ref.viterbi_chunk)


def test_viterbi_chunk_marks_an_impossible_stream():
    lpi, la = np.log([0.5, 0.5]), np.log([[0.5, 0.5], [0.5, 0.5]])
    ll = np.array([[0.0, 0.0], [-np.inf, -np.inf], [0.0, 0.0]])
    for mod in (fast, ref):
        scores, _, back = mod.viterbi_chunk(lpi, la, ll, np.zeros(2), 0.0, True)
        assert np.all(scores == -np.inf)
        np.testing.assert_array_equal(back[2], [-1, -1])


def test_network_chunks_equal_the_one_shot_token_passing():
    """The carried token passing, traced back, gives the batch result with a tight beam."""
    rng = np.random.default_rng(SEED)
    units = {n: _unit(n, 3, rng) for n in "ABC"}
    X, _ = sample_units(units, list("ABCABCA"), rng)
    net = compile_network(free_network(list("ABC")), units)
    ll = net.log_likelihood(X)
    dec = OnlineDecoder(net)
    actives = []
    for beam in (np.inf, 4.0):
        dec._engine.beam = beam
        w = dec._engine.w
        batch = network_viterbi(
            ll, net.state_col, net.n_emit, net.ptr, net.arc_src, net.arc_dst, w,
            net.start, net.end, beam,
        )  # fmt: skip
        actives.append(batch[4])
        dec.reset()
        path = chunked(dec, X, np.random.default_rng(int(beam == 4.0)))[2]
        np.testing.assert_array_equal(path, batch[1])
        assert dec.log_prob_ == batch[0]
    assert np.any(actives[1] < actives[0])  # the beam does prune


# ---------------------------------------------------------------------- estimators


@pytest.mark.parametrize("topology,k", [("ergodic", 3), ("left-right", 4), ("ergodic", 10)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_estimator_chunked_equals_batch_viterbi(topology, k, seed):
    rng = np.random.default_rng(SEED + seed)
    X = switching_data(rng)
    model = GaussianHMM(n_states=k, topology=topology, n_iter=4, random_state=seed)
    model.fit(X)
    log_prob, path = model.decode(X)
    dec = OnlineDecoder(model)
    outs, delays, states = chunked(dec, X, rng)
    np.testing.assert_array_equal(np.concatenate(outs), path)
    np.testing.assert_array_equal(states, path)
    assert dec.log_prob_ == log_prob
    assert delays.shape == (len(X),) and np.all(delays >= 0)
    assert dec.n_seen_ == dec.n_committed_ == len(X)


def test_estimator_decisions_come_early():
    """Partial trace-back commits most samples long before the end of the stream."""
    rng = np.random.default_rng(SEED)
    X = switching_data(rng, n_runs=40)
    model = GaussianHMM(n_states=4, n_iter=5, random_state=0).fit(X)
    dec = OnlineDecoder(model)
    committed = 0
    for i in range(len(X)):
        new = dec.update(X[i : i + 1])
        # delays_ counts the samples that arrived after each newly committed one
        idx = np.arange(committed, committed + len(new))
        np.testing.assert_array_equal(dec.delays_, i - idx)
        committed += len(new)
    assert committed > 0.9 * len(X)


def _brute_force_path(lpi, la, lend, ll):
    k = lpi.shape[0]
    best, arg = -np.inf, None
    for z in itertools.product(range(k), repeat=ll.shape[0]):
        s = lpi[z[0]] + ll[0, z[0]] + lend[z[-1]]
        s += sum(la[z[t - 1], z[t]] + ll[t, z[t]] for t in range(1, len(z)))
        if s > best:
            best, arg = s, z
    return best, np.array(arg)


def test_estimator_matches_brute_force_on_a_tiny_model():
    rng = np.random.default_rng(SEED)
    model = GaussianHMM.from_params(
        startprob=[0.6, 0.3, 0.1],
        transmat=[[0.7, 0.2, 0.1], [0.1, 0.8, 0.1], [0.3, 0.3, 0.4]],
        means=[[0.0], [1.0], [2.5]],
        covars=[[0.5], [0.3], [0.8]],
    )
    for trial in range(4):
        X = rng.normal(1.0, 1.2, size=(7, 1))
        lpi, la, lend = model._log_params()
        best, oracle = _brute_force_path(lpi, la, lend, model.emission_.log_likelihood(X))
        dec = OnlineDecoder(model)
        outs, _, _ = chunked(dec, X, np.random.default_rng(trial), n_cuts=3)
        np.testing.assert_array_equal(np.concatenate(outs), oracle)
        assert dec.log_prob_ == pytest.approx(best, abs=1e-10)


# ---------------------------------------------------------------------- networks


def _unit(name, k, rng, d=2):
    em = GaussianEmission(rng.normal(scale=3.0, size=(k, d)), np.full((k, d), 0.5), "diag")
    return UnitHMM.linear(name, em, self_loop=0.7)


@pytest.fixture(scope="module")
def task():
    rng = np.random.default_rng(SEED)
    units = {n: _unit(n, 3, rng, d=3) for n in ["PLACE", "INSERT", "REMOVE"]}
    units["QUIESCENT"] = UnitHMM.linear(
        "QUIESCENT", GaussianEmission(np.zeros((2, 3)), np.full((2, 3), 0.05), "diag"), 0.9
    )
    order = ["QUIESCENT", "PLACE", "INSERT", "REMOVE", "QUIESCENT", "PLACE", "QUIESCENT"]
    data = [sample_units(units, order, rng) for _ in range(6)]
    rec = TaskRecognizer(n_states=3, n_iter=3, n_embedded=1, random_state=0)
    rec.fit([x for x, _ in data[:4]], [lab for _, lab in data[:4]])
    return rec, [x for x, _ in data[4:]]


def _assert_segments_equal(got, want):
    assert [(s.label, s.start, s.end) for s in got] == [(s.label, s.start, s.end) for s in want]
    assert [(s.score, s.log_likelihood) for s in got] == [
        (s.score, s.log_likelihood) for s in want
    ]  # bit for bit


@pytest.mark.parametrize("beam", [None, 60.0])
def test_task_recognizer_chunked_equals_batch(task, beam):
    rec, streams = task
    rec.beam = beam
    try:
        for i, X in enumerate(streams):
            if beam is not None:
                # the beam prunes, and the pruned batch pass reaches the end (no fallback)
                net = rec.network_
                w = net.arc_weights(rec.insertion_penalty_, rec.grammar_scale)
                lp, _, _, _, n_active = network_viterbi(
                    net.log_likelihood(X), net.state_col, net.n_emit, net.ptr, net.arc_src,
                    net.arc_dst, w, net.start, net.end, beam,
                )  # fmt: skip
                assert np.isfinite(lp) and n_active[:-1].min() < net.n_emit / 2
            want = rec.decode(X)
            dec = OnlineDecoder(rec)
            outs, delays, states = chunked(dec, X, np.random.default_rng(i))
            _assert_segments_equal([s for o in outs for s in o], want)
            res = rec.network_.viterbi(X, rec.insertion_penalty_, rec.grammar_scale, beam)
            np.testing.assert_array_equal(states, res.state_path)
            assert dec.log_prob_ == res.log_prob
            assert delays.shape == (len(X),)
    finally:
        rec.beam = None


def test_task_recognizer_short_pause_is_reported_as_silence(task):
    rec, streams = task
    rec2 = TaskRecognizer(n_states=3, n_iter=2, n_embedded=0, short_pause=True, random_state=0)
    rec2.fit(streams, [rec.predict(x).astype(str) for x in streams])
    X = streams[0]
    outs, _, _ = chunked(OnlineDecoder(rec2), X, np.random.default_rng(3))
    _assert_segments_equal([s for o in outs for s in o], rec2.decode(X))


@pytest.fixture(scope="module")
def spotter():
    rng = np.random.default_rng(SEED)
    units = gestures(rng)
    train = [stream(units, rng, n_gestures=3) for _ in range(4)]
    test = [stream(units, rng, n_gestures=4) for _ in range(2)]
    sp = GestureSpotter(n_states=4, garbage="threshold", n_iter=3, random_state=0)
    sp.fit([x for x, _, _ in train], [lab for _, lab, _ in train])
    return sp, [x for x, _, _ in test]


def test_gesture_spotter_chunked_equals_batch(spotter):
    sp, streams = spotter
    for i, X in enumerate(streams):
        want = sp.decode(X)
        assert any(s.label != sp.garbage_label for s in want)  # gestures are found
        outs, _, _ = chunked(OnlineDecoder(sp), X, np.random.default_rng(i))
        _assert_segments_equal([s for o in outs for s in o], want)


def test_network_matches_brute_force_on_a_tiny_network():
    from ..network.test_decode import brute_force

    rng = np.random.default_rng(SEED)
    units = {"A": _unit("A", 2, rng, d=1), "B": _unit("B", 1, rng, d=1)}
    net = compile_network(free_network(["A", "B"]), units)
    w = net.arc_weights()
    for trial in range(3):
        X = rng.normal(scale=3.0, size=(6, 1))
        scores, paths = brute_force(net, net.log_likelihood(X), w)
        dec = OnlineDecoder(net)
        _, _, states = chunked(dec, X, np.random.default_rng(trial), n_cuts=3)
        best = int(np.argmax(scores))
        np.testing.assert_array_equal(states, paths[best])
        assert dec.log_prob_ == pytest.approx(scores[best], abs=1e-10)


# ---------------------------------------------------------------------- max_delay


@pytest.mark.parametrize("max_delay", [0, 2, 7])
def test_max_delay_bounds_every_delay_and_stays_consistent(task, max_delay):
    rec, streams = task
    X = streams[0]
    dec = OnlineDecoder(rec, max_delay=max_delay)
    outs, delays, states = chunked(dec, X, np.random.default_rng(max_delay), n_cuts=20)
    segs = [s for o in outs for s in o]
    assert delays.shape == (len(X),) and delays.max() <= max_delay
    # segments tile the stream and agree with the committed nodes
    assert segs[0].start == 0 and segs[-1].end == len(X)
    assert all(a.end == b.start for a, b in itertools.pairwise(segs))
    labels = rec.network_.state_label[states]
    for s in segs:
        assert set(labels[s.start : s.end]) == {s.label}
    # the committed path is a path of the network: its score is finite and adds up
    assert np.isfinite(dec.log_prob_)
    assert sum(s.score for s in segs) == pytest.approx(dec.log_prob_, rel=1e-12)


def test_max_delay_estimator_path_is_possible_and_bounded():
    rng = np.random.default_rng(SEED)
    X = switching_data(rng)
    model = GaussianHMM(n_states=4, topology="left-right", n_iter=3, random_state=0)
    model.fit(X)
    lpi, la, lend = model._log_params()
    ll = model.emission_.log_likelihood(X)
    for max_delay in (0, 3):
        dec = OnlineDecoder(model, max_delay=max_delay)
        outs, delays, _ = chunked(dec, X, np.random.default_rng(max_delay), n_cuts=30)
        path = np.concatenate(outs)
        assert delays.max() <= max_delay
        score = lpi[path[0]] + ll[0, path[0]] + lend[path[-1]]
        score += np.sum(la[path[:-1], path[1:]] + ll[np.arange(1, len(X)), path[1:]])
        assert np.isfinite(score) and score == pytest.approx(dec.log_prob_, rel=1e-12)


def test_max_delay_larger_than_needed_changes_nothing():
    rng = np.random.default_rng(SEED + 5)
    X = switching_data(rng)
    model = GaussianHMM(n_states=3, n_iter=3, random_state=0).fit(X)
    free = np.concatenate(chunked(OnlineDecoder(model), X, np.random.default_rng(0))[0])
    dec = OnlineDecoder(model, max_delay=len(X))
    bounded = np.concatenate(chunked(dec, X, np.random.default_rng(0))[0])
    np.testing.assert_array_equal(bounded, free)


# ---------------------------------------------------------------------- state


def test_state_dict_round_trip_continues_exactly(task):
    rec, streams = task
    X = streams[1]
    whole = OnlineDecoder(rec, max_delay=5)
    first = whole.update(X[:40])
    rest = whole.update(X[40:]) + whole.flush()
    dec = OnlineDecoder(rec, max_delay=5)
    assert dec.update(X[:40]) == first
    saved = {k: v.copy() for k, v in dec.state_dict().items()}
    assert all(isinstance(v, np.ndarray) for v in saved.values())
    back = OnlineDecoder.from_state(rec, saved)
    assert back.n_seen_ == 40
    assert back.update(X[40:]) + back.flush() == rest


def test_state_dict_round_trip_estimator():
    rng = np.random.default_rng(SEED)
    X = switching_data(rng)
    model = GaussianHMM(n_states=3, n_iter=3, random_state=0).fit(X)
    dec = OnlineDecoder(model)
    head = dec.update(X[:100])
    back = OnlineDecoder.from_state(model, dec.state_dict())
    np.testing.assert_array_equal(
        np.concatenate([head, back.update(X[100:]), back.flush()]), model.decode(X)[1]
    )


def test_reset_starts_a_new_stream():
    rng = np.random.default_rng(SEED)
    X = switching_data(rng)
    model = GaussianHMM(n_states=3, n_iter=3, random_state=0).fit(X)
    dec = OnlineDecoder(model)
    dec.update(X[:50])
    dec.reset()
    assert dec.n_seen_ == 0
    np.testing.assert_array_equal(np.concatenate([dec.update(X), dec.flush()]), model.decode(X)[1])


# ---------------------------------------------------------------------- errors


@pytest.fixture(scope="module")
def small_model():
    rng = np.random.default_rng(SEED)
    X = switching_data(rng)
    return GaussianHMM(n_states=3, n_iter=3, random_state=0).fit(X), X


def _snapshot(dec):
    return {k: np.array(v, copy=True) for k, v in dec.state_dict().items()}


def _assert_unchanged(dec, before):
    after = dec.state_dict()
    assert before.keys() == after.keys()
    for k in before:
        np.testing.assert_array_equal(after[k], before[k])


def test_nan_chunk_raises_and_leaves_state_unchanged(small_model):
    model, X = small_model
    dec = OnlineDecoder(model)
    dec.update(X[:30])
    before = _snapshot(dec)
    bad = X[30:40].copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="stream index 34"):
        dec.update(bad)
    _assert_unchanged(dec, before)


def test_wrong_width_raises_and_leaves_state_unchanged(small_model):
    model, X = small_model
    dec = OnlineDecoder(model)
    dec.update(X[:30])
    before = _snapshot(dec)
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        dec.update(np.zeros((3, 5)))
    _assert_unchanged(dec, before)


def test_skip_drops_invalid_samples(small_model):
    model, X = small_model
    dirty = np.insert(X, [5, 17], np.nan, axis=0)
    dec = OnlineDecoder(model, on_invalid="skip")
    got = np.concatenate([dec.update(dirty), dec.flush()])
    np.testing.assert_array_equal(got, model.decode(X)[1])
    assert dec.n_skipped_ == 2 and dec.n_seen_ == len(X)


def test_impossible_stream_raises_and_leaves_state_unchanged():
    from bayes_intent.hmm import CategoricalHMM

    model = CategoricalHMM.from_params(
        startprob=[1.0, 0.0],
        transmat=[[0.9, 0.1], [0.0, 1.0]],
        emissionprob=[[0.5, 0.5, 0.0], [0.5, 0.5, 0.0]],
    )
    dec = OnlineDecoder(model)
    dec.update(np.array([[0], [1], [0]]))
    before = _snapshot(dec)
    with pytest.raises(ValueError, match="makes the stream impossible"):
        dec.update(np.array([[1], [2]]))
    _assert_unchanged(dec, before)


def test_flush_where_no_path_may_end_raises_and_leaves_state_unchanged():
    model = GaussianHMM.from_params(
        startprob=[1.0, 0.0, 0.0],
        transmat=[[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]],
        means=[[0.0], [1.0], [2.0]],
        covars=[[1.0], [1.0], [1.0]],
        topology=left_right(3, end="last"),
    )
    dec = OnlineDecoder(model)
    head = dec.update(np.zeros((2, 1)))  # the last state needs three samples
    before = _snapshot(dec)
    with pytest.raises(ValueError, match="cannot end here"):
        dec.flush()
    _assert_unchanged(dec, before)
    rest = dec.update(np.zeros((1, 1)))
    np.testing.assert_array_equal(np.concatenate([head, rest, dec.flush()]), [0, 1, 2])


def test_network_flush_where_no_path_may_end_raises(task):
    rec, _ = task
    dec = OnlineDecoder(rec)
    dec.update(np.zeros((1, 3)))  # every unit needs more than one frame
    before = _snapshot(dec)
    with pytest.raises(ValueError, match="reaches the network's end"):
        dec.flush()
    _assert_unchanged(dec, before)


def test_update_after_flush_is_refused(small_model):
    model, X = small_model
    dec = OnlineDecoder(model)
    dec.update(X[:10])
    dec.flush()
    with pytest.raises(ValueError, match="the stream has ended"):
        dec.update(X[10:20])
    with pytest.raises(ValueError, match="the stream has ended"):
        dec.flush()


@pytest.mark.parametrize("bad", [-1, 2.5, True, "3"])
def test_max_delay_must_be_a_non_negative_int(small_model, bad):
    with pytest.raises(ValueError, match="`max_delay` must be None or an integer >= 0"):
        OnlineDecoder(small_model[0], max_delay=bad)


def test_on_invalid_is_checked(small_model):
    with pytest.raises(ValueError, match="`on_invalid` must be one of"):
        OnlineDecoder(small_model[0], on_invalid="drop")


def test_unsupported_model_is_refused():
    with pytest.raises(TypeError, match="`model` must be a fitted HMM estimator"):
        OnlineDecoder(object())


def test_unfitted_model_is_refused():
    from bayes_intent.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        OnlineDecoder(GaussianHMM(n_states=2))
    with pytest.raises(NotFittedError):
        OnlineDecoder(TaskRecognizer())
    with pytest.raises(NotFittedError):
        OnlineDecoder(GestureSpotter())


def test_from_state_checks_its_input(small_model, task):
    model, X = small_model
    with pytest.raises(TypeError, match="`state` must be the dict returned by state_dict"):
        OnlineDecoder.from_state(model, [1, 2])
    with pytest.raises(ValueError, match="`state` lacks the entries"):
        OnlineDecoder.from_state(model, {})
    dec = OnlineDecoder(model)
    dec.update(X[:10])
    state = dec.state_dict()
    with pytest.raises(ValueError, match="was saved from a decoder of a hmm"):
        OnlineDecoder.from_state(task[0], state)
    other = GaussianHMM(n_states=4, n_iter=2, random_state=0).fit(X)
    with pytest.raises(ValueError, match="was the state saved with another model"):
        OnlineDecoder.from_state(other, state)
    del state["offset"]
    with pytest.raises(ValueError, match="lacks the entry 'offset'"):
        OnlineDecoder.from_state(model, state)


def test_reference_backend_estimator_chunked_equals_its_batch():
    rng = np.random.default_rng(SEED + 9)
    X = switching_data(rng, n_runs=8)
    model = GaussianHMM(n_states=3, n_iter=2, implementation="reference", random_state=0).fit(X)
    log_prob, path = model.decode(X)
    dec = OnlineDecoder(model)
    outs, _, _ = chunked(dec, X, rng)
    np.testing.assert_array_equal(np.concatenate(outs), path)
    assert dec.log_prob_ == log_prob


def test_max_delay_bounds_the_undecided_frames_kept(spotter):
    sp, streams = spotter
    X = streams[0]
    dec = OnlineDecoder(sp, max_delay=4)
    for i in range(0, len(X), 3):
        dec.update(X[i : i + 3])
        state = dec.state_dict()
        # the last committed frame and at most max_delay undecided ones
        assert state["pred"].shape[0] <= 4 + 1
        assert state["back"].shape[0] <= 4 + 2 and state["loglik"].shape[0] <= 4 + 1
        assert dec.n_seen_ - dec.n_committed_ <= 4


def test_recognizer_beam_is_checked(task):
    rec, _ = task
    rec.beam = -1.0
    try:
        with pytest.raises(ValueError, match="`beam` must be a positive number or None"):
            OnlineDecoder(rec)
    finally:
        rec.beam = None


@pytest.mark.parametrize("max_delay", [None, 2])
def test_network_impossible_chunk_leaves_state_unchanged(task, max_delay):
    """A sample no unit can emit (every density underflows) is refused; the state holds.

    With ``max_delay=2`` the 12-sample chunk is decoded in pieces and the refused sample is
    in the last one, after earlier pieces were committed.
    """
    rec, streams = task
    X = streams[0]
    dec = OnlineDecoder(rec, max_delay=max_delay)
    dec.update(X[:30])
    before = _snapshot(dec)
    bad = X[30:42].copy()
    bad[-1] = 1e200
    with pytest.raises(ValueError, match="stream index 41"):
        dec.update(bad)
    _assert_unchanged(dec, before)
    want = OnlineDecoder(rec, max_delay=max_delay)
    want.update(X[:30])
    assert dec.update(X[30:]) + dec.flush() == want.update(X[30:]) + want.flush()


def test_chunk_check_sees_every_non_finite_value():
    from bayes_intent.online._chunks import check_chunk

    for bad in (np.nan, np.inf, -np.inf):
        for i, j in [(0, 0), (2, 1), (4, 2)]:
            X = np.ones((5, 3))
            X[i, j] = bad
            rows, skipped = check_chunk(X, 3, n_seen=0, on_invalid="skip")
            assert skipped == 1 and rows.shape == (4, 3)
    # finite values whose sum overflows are still finite
    rows, skipped = check_chunk(np.full((2, 2), 1e308), 2, n_seen=0)
    assert skipped == 0 and rows.shape == (2, 2)


def test_long_network_stream_in_small_and_large_chunks_equals_batch():
    """Thousands of frames in chunks of 1 to 600: the tables are compacted and grown."""
    rng = np.random.default_rng(SEED + 11)
    units = {n: _unit(n, 3, rng) for n in "ABCD"}
    X, _ = sample_units(units, list(rng.choice(list("ABCD"), 300)), rng)
    net = compile_network(free_network(list("ABCD")), units)
    want = net.viterbi(X)
    dec = OnlineDecoder(net)
    sizes = np.concatenate([np.ones(700, dtype=int), rng.integers(1, 12, 150), [600]])
    segs, nodes, i = [], [], 0
    for c in sizes:
        segs += dec.update(X[i : i + c])
        nodes.append(dec.states_)
        i += c
    segs += dec.update(X[i:])
    nodes.append(dec.states_)
    segs += dec.flush()
    nodes.append(dec.states_)
    assert len(X) > 2000 and i < len(X)
    _assert_segments_equal(segs, want.segments)
    np.testing.assert_array_equal(np.concatenate(nodes), want.state_path)
    assert dec.log_prob_ == want.log_prob


def test_prefix_log_prob_is_the_best_partial_path_score():
    # brute force over every partial path (no end weights), after every sample
    model = GaussianHMM.from_params(
        startprob=[1.0, 0.0, 0.0],
        transmat=[[0.6, 0.4, 0.0], [0.0, 0.7, 0.3], [0.0, 0.0, 1.0]],
        means=[[0.0], [1.0], [2.5]],
        covars=[[0.5], [0.3], [0.8]],
    )
    X = np.random.default_rng(SEED).normal(1.0, 1.2, size=(6, 1))
    lpi, la, _ = model._log_params()
    ll = model.emission_.log_likelihood(X)
    dec = OnlineDecoder(model)
    assert dec.prefix_log_prob_ == -np.inf
    for t in range(len(X)):
        dec.update(X[t])
        best, _ = _brute_force_path(lpi, la, np.zeros(3), ll[: t + 1])
        assert dec.prefix_log_prob_ == pytest.approx(best, abs=1e-10)


def test_prefix_log_prob_is_refused_for_networks(task):
    with pytest.raises(TypeError, match="`prefix_log_prob_` is defined for HMM estimators only"):
        _ = OnlineDecoder(task[0]).prefix_log_prob_
