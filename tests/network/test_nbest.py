import numpy as np
import pytest

from bayes_intent.network import (
    Hypothesis,
    compile_network,
    free_network,
    linear_network,
    nbest,
)

from .conftest import random_unit


def brute_force_sequences(net, log_lik, w):
    """Best score of every distinct unit sequence, by enumerating all paths."""
    n_samples = log_lik.shape[0]
    best: dict[tuple[str, ...], float] = {}
    names = [u.name for u in net.units]

    def walk(node, t, score, seq):
        if node == net.end and t == n_samples:
            best[seq] = max(best.get(seq, -np.inf), score)
        for e in range(net.ptr[node], net.ptr[node + 1]):
            d = net.arc_dst[e]
            if d < net.n_emit:
                if t < n_samples:
                    nxt = (*seq, names[net.state_unit[d]]) if node >= net.n_emit else seq
                    walk(d, t + 1, score + w[e] + log_lik[t, net.state_col[d]], nxt)
            else:
                walk(d, t, score + w[e], seq)

    walk(net.start, 0, 0.0, ())
    return sorted(best.items(), key=lambda kv: -kv[1])


def tiny_units(rng):
    return [random_unit("A", 2, rng), random_unit("B", 1, rng), random_unit("C", 2, rng)]


@pytest.mark.parametrize("grammar", ["free", "<A | B>", "A [B] C", "(A | C) <B> [A]"])
@pytest.mark.parametrize("penalty", [0.0, -1.5])
def test_nbest_equals_brute_force(rng, grammar, penalty):
    units = tiny_units(rng)
    spec = free_network(["A", "B", "C"]) if grammar == "free" else grammar
    net = compile_network(spec, units)
    w = net.arc_weights(penalty)
    for n_samples in (3, 5):
        X = rng.normal(scale=2.0, size=(n_samples, 2))
        ll = net.log_likelihood(X)
        truth = brute_force_sequences(net, ll, w)
        got = nbest(net, ll, 4, penalty)
        assert len(got) == min(4, len(truth))
        for h, (_seq, score) in zip(got, truth, strict=False):
            assert np.isclose(h.score, score)
        # the scores are distinct almost surely, so the sequences must agree too
        assert [h.labels for h in got] == [s for s, _ in truth[: len(got)]]
        if got:  # second oracle: the one-best decoder
            res = net.viterbi(X, penalty)
            assert got[0].labels == tuple(res.labels)
            assert np.isclose(got[0].score, res.log_prob)


def test_nbest_scores_equal_forced_alignment(rng):
    """In a free loop every hypothesis scores like the linear network of its sequence."""
    units = tiny_units(rng)
    net = compile_network(free_network(["A", "B", "C"]), units)
    X = rng.normal(scale=2.0, size=(7, 2))
    hyps = net.nbest(X, 6)
    assert len(hyps) == 6 and len({h.labels for h in hyps}) == 6
    assert all(a.score >= b.score for a, b in zip(hyps, hyps[1:], strict=False))
    for h in hyps:
        lin = compile_network(linear_network(list(h.labels)), units)
        assert np.isclose(lin.viterbi(X).log_prob, h.score)


def test_nbest_beam_and_short_input(rng):
    units = tiny_units(rng)
    net = compile_network(free_network(["A", "B", "C"]), units)
    X = rng.normal(scale=2.0, size=(6, 2))
    exact = net.nbest(X, 3)
    wide = net.nbest(X, 3, beam=1e6)
    assert [h.labels for h in wide] == [h.labels for h in exact]
    # a linear network of a 2-state unit cannot explain one frame
    lin = compile_network(linear_network(["A"]), units)
    assert lin.nbest(X[:1], 3) == []
    assert nbest(lin, lin.log_likelihood(X[:0]), 2) == []
    assert isinstance(exact[0], Hypothesis)


def test_nbest_errors(rng):
    units = tiny_units(rng)
    net = compile_network(free_network(["A", "B"]), units)
    ll = net.log_likelihood(rng.normal(size=(4, 2)))
    with pytest.raises(ValueError, match="`n_best` must be a positive integer; got 0"):
        nbest(net, ll, 0)
    with pytest.raises(ValueError, match="`n_best` must be a positive integer; got True"):
        nbest(net, ll, True)
    with pytest.raises(TypeError, match="`network` must be a CompiledNetwork; got dict"):
        nbest({}, ll)
    with pytest.raises(ValueError, match=r"`log_lik` must have shape \(n_samples, 3\)"):
        nbest(net, ll[:, :2])
    with pytest.raises(ValueError, match="`beam` must be a positive number or None; got -1"):
        nbest(net, ll, beam=-1)
