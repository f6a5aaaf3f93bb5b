import numpy as np
import pytest
from scipy.special import logsumexp

from bayes_intent.hmm import kernels
from bayes_intent.hmm.kernels import reference
from bayes_intent.network import compile_network, free_network, linear_network

from .conftest import random_unit


def brute_force(net, log_lik, w, with_entries=False):
    """Every start-to-end path emitting exactly T frames, enumerated by depth-first search."""
    n_samples = log_lik.shape[0]
    scores, paths, entries = [], [], []

    def walk(node, t, score, path, n_in):
        if node == net.end and t == n_samples:
            scores.append(score)
            paths.append(tuple(path))
            entries.append(n_in)
        for e in range(net.ptr[node], net.ptr[node + 1]):
            d = net.arc_dst[e]
            if d < net.n_emit:
                if t < n_samples:
                    # an arc from a null node into a unit state is a unit entry
                    n_new = n_in + int(node >= net.n_emit)
                    walk(d, t + 1, score + w[e] + log_lik[t, net.state_col[d]], [*path, d], n_new)
            else:
                walk(d, t, score + w[e], path, n_in)

    walk(net.start, 0, 0.0, [], 0)
    if with_entries:
        return np.array(scores), paths, np.array(entries)
    return np.array(scores), paths


def tiny_units(rng, skip=False):
    return [
        random_unit("A", 2, rng, skip=skip),
        random_unit("B", 1, rng),
        random_unit("C", 3, rng, skip=skip),
    ]


@pytest.mark.parametrize("grammar", ["<A | B>", "A [B] C", "(A | C) <B> [A]", "free"])
@pytest.mark.parametrize("skip", [False, True])
def test_viterbi_equals_brute_force_and_expanded_hmm(rng, grammar, skip):
    units = tiny_units(rng, skip)
    spec = free_network(["A", "B", "C"]) if grammar == "free" else grammar
    net = compile_network(spec, units)
    for n_samples in (3, 5):
        X = rng.normal(scale=2.0, size=(n_samples, 2))
        ll = net.log_likelihood(X)
        res = net.viterbi(X)
        w = net.arc_weights()
        scores, paths = brute_force(net, ll, w)
        if scores.size == 0:
            assert res.log_prob == -np.inf
            continue
        best = int(np.argmax(scores))
        assert np.isclose(res.log_prob, scores[best])
        assert tuple(res.state_path) == paths[best]
        assert np.isclose(sum(s.score for s in res.segments), res.log_prob)
        # second oracle: null nodes eliminated, ordinary HMM viterbi / forward of the core kernels
        bounds = np.array([0, n_samples], dtype=np.int64)
        ls, lt, le = net.expand("max")
        lp, path = kernels.viterbi(ls, lt, le, ll[:, net.state_col].copy(), bounds)
        assert np.isclose(lp[0], res.log_prob)
        np.testing.assert_array_equal(path, res.state_path)
        ls, lt, le = net.expand("sum")
        total = reference.score(ls, lt, le, ll[:, net.state_col].copy(), bounds)
        assert np.isclose(total[0], logsumexp(scores))


def test_penalties_match_brute_force(rng):
    units = tiny_units(rng)
    net = compile_network(free_network(["A", "B", "C"]), units)
    X = rng.normal(scale=2.0, size=(6, 2))
    ll = net.log_likelihood(X)
    w0 = net.arc_weights()
    scores, paths, entry = brute_force(net, ll, w0, with_entries=True)
    for pen in (-5.0, 0.0, 3.0):
        res = net.viterbi(X, insertion_penalty=pen)
        ref = scores + pen * entry
        assert np.isclose(res.log_prob, ref.max())
        assert len(res.segments) == entry[np.argmax(ref)]
    few = net.viterbi(X, insertion_penalty=-50.0)
    many = net.viterbi(X, insertion_penalty=50.0)
    assert len(few.segments) <= len(many.segments)


def test_grammar_scale_on_bigram_weights(rng):
    from bayes_intent.network import bigram_network

    units = tiny_units(rng)
    bg = bigram_network([["A", "B", "C"], ["A", "C"]], smoothing=0.5)
    net = compile_network(bg, units)
    X = rng.normal(scale=2.0, size=(5, 2))
    ll = net.log_likelihood(X)
    for scale in (0.0, 1.0, 4.0):
        w = net.arc_weights(grammar_scale=scale)
        expect = net.arc_logp + np.where(net.arc_kind == 2, scale * net.arc_lm, 0.0)
        np.testing.assert_allclose(w, expect)
        scores, _ = brute_force(net, ll, w)
        assert np.isclose(net.viterbi(X, grammar_scale=scale).log_prob, scores.max())


def sample_units(units, sequence, rng):
    """Frames and per-frame labels from a unit sequence (oracle data)."""
    xs, labs = [], []
    for name in sequence:
        u = units[name]
        s = rng.choice(u.n_states, p=u.startprob)
        while True:
            xs.append(u.emission.sample(np.array([s]), rng)[0])
            labs.append(name)
            p = np.append(u.transmat[s], u.exitprob[s])
            s = rng.choice(u.n_states + 1, p=p)
            if s == u.n_states:
                break
    return np.array(xs), np.array(labs)


def test_recovers_sampled_sequence(rng):
    units = {n: random_unit(n, 3, rng, spread=4.0) for n in "ABCD"}
    for u in units.values():
        u.transmat[np.arange(3), np.arange(3)] *= 1.0
    seq = list("ABDCABDDA")
    X, labels = sample_units(units, seq, rng)
    net = compile_network(free_network(list("ABCD")), units)
    res = net.viterbi(X)
    acc = np.mean(res.frame_labels == labels)
    assert acc > 0.9
    # forced alignment to the true transcript: segments follow the transcript
    al = compile_network(linear_network(seq), units).viterbi(X)
    assert al.labels == seq
    assert np.mean(al.frame_labels == labels) > 0.9
    assert [s.end for s in al.segments][-1] == len(X)
    assert all(a.end == b.start for a, b in zip(al.segments[:-1], al.segments[1:], strict=False))


def test_forced_alignment_equals_best_segmentation(rng):
    """Linear network: best path = max over all segmentations of per-unit Viterbi scores."""
    import itertools

    units = {n: random_unit(n, 2, rng) for n in "AB"}
    seq = ["A", "B", "A"]
    X = rng.normal(scale=2.0, size=(8, 2))
    res = compile_network(linear_network(seq), units).viterbi(X)

    def unit_best(name, a, b):
        u = units[name]
        ls, lt, lx = u.log_params()
        ll = u.emission.log_likelihood(X[a:b])
        lp, _ = reference.viterbi(
            ls, lt, lx, np.ascontiguousarray(ll), np.array([0, b - a], dtype=np.int64)
        )
        return lp[0]

    best, best_cut = -np.inf, None
    for cuts in itertools.combinations(range(1, 8), 2):
        edges = [0, *cuts, 8]
        tot = sum(unit_best(n, edges[i], edges[i + 1]) for i, n in enumerate(seq))
        if tot > best:
            best, best_cut = tot, edges
    assert np.isclose(res.log_prob, best)
    assert [s.start for s in res.segments] + [8] == best_cut


def test_beam_pruning(rng):
    units = {n: random_unit(n, 3, rng) for n in "ABCDE"}
    net = compile_network(free_network(list("ABCDE")), units)
    X, _ = sample_units(units, list("ABCDEEDCBA"), rng)
    full = net.viterbi(X)
    wide = net.viterbi(X, beam=1e6)
    assert wide.log_prob == full.log_prob
    narrow = net.viterbi(X, beam=5.0)
    assert narrow.log_prob <= full.log_prob + 1e-9
    assert narrow.n_active.mean() < full.n_active.mean()
    # a beam so narrow that no token can exit falls back to the full search
    assert net.viterbi(X, beam=1e-12).log_prob <= full.log_prob + 1e-9
    assert np.isfinite(net.viterbi(X, beam=1e-12).log_prob)
    with pytest.raises(ValueError, match="`beam` must be a positive number"):
        net.viterbi(X, beam=0)


def test_impossible_input(rng):
    units = {"A": random_unit("A", 3, rng)}
    net = compile_network(linear_network(["A", "A"]), units)
    res = net.viterbi(rng.normal(size=(4, 2)))  # needs 6 frames
    assert res.log_prob == -np.inf and res.segments == []


def test_compile_errors(rng):
    units = {"A": random_unit("A", 2, rng)}
    with pytest.raises(ValueError, match=r"uses units \['B'\] that have no model"):
        compile_network("A B", units)
    with pytest.raises(TypeError, match="must be a UnitHMM"):
        compile_network("A", {"A": 3})
    from bayes_intent.network import CompiledNetwork, linear_network

    with pytest.raises(TypeError, match="`units` must be a mapping of unit name to UnitHMM"):
        CompiledNetwork(linear_network(["A"]), list(units.values()))
    net = compile_network("A", units)
    with pytest.raises(ValueError, match="`insertion_penalty` must be a finite number"):
        net.arc_weights(insertion_penalty=np.nan)
    with pytest.raises(ValueError, match="`grammar_scale` must be >= 0"):
        net.arc_weights(grammar_scale=-1.0)
    with pytest.raises(ValueError, match="`semiring` must be"):
        net.expand("min")
