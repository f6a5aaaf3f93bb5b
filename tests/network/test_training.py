import numpy as np
import pytest

from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.network import UnitHMM, compile_network, free_network
from bayes_intent.network.training import embedded_reestimate, train_unit

from .test_decode import sample_units


def true_units(rng, names="ABC", k=3, d=2):
    units = {}
    for i, n in enumerate(names):
        means = rng.normal(scale=3.0, size=(k, d)) + 4.0 * i
        em = GaussianEmission(means, np.full((k, d), 0.5), "diag")
        units[n] = UnitHMM.linear(n, em, self_loop=0.8)
    return units


def make_data(units, rng, n_rec=8, length=6):
    names = list(units)
    seqs, labels, transcripts = [], [], []
    for _ in range(n_rec):
        tr = list(rng.choice(names, size=length))
        X, lab = sample_units(units, tr, rng)
        seqs.append(X)
        labels.append(lab)
        transcripts.append(tr)
    return seqs, labels, transcripts


def test_train_unit_recovers_means_and_exit(rng):
    units = true_units(rng, "A")
    segs = [sample_units(units, ["A"], rng)[0] for _ in range(150)]
    est = train_unit("A", segs, n_states=3, n_iter=20, random_state=0)
    np.testing.assert_allclose(est.emission.means[:, 0], units["A"].emission.means, atol=0.25)
    # exit and self-loop of the last state: true 0.2 / 0.8, about 150 exits observed
    assert abs(est.exitprob[-1] - 0.2) < 0.06
    assert np.allclose(est.transmat.sum(1) + est.exitprob, 1.0)
    two = train_unit("A", segs, n_states=3, n_mix=2, n_iter=5, random_state=0)
    assert two.emission.n_mix == 2
    with pytest.raises(ValueError, match="has no training segment of at least 3 frames"):
        train_unit("A", [np.zeros((2, 2))], n_states=3)


def test_embedded_reestimation_improves_likelihood_and_decoding(rng):
    truth = true_units(rng)
    seqs, labels, transcripts = make_data(truth, rng)
    # start from deliberately poor units (means shifted), as after a rough isolated training
    start = {}
    for n, u in truth.items():
        em = GaussianEmission(
            u.emission.means + rng.normal(scale=1.0, size=u.emission.means.shape),
            np.ones((3, 2)),
            "diag",
        )
        start[n] = UnitHMM.linear(n, em, self_loop=0.5)
    hist = embedded_reestimate(start, seqs, transcripts, n_iter=6)
    assert all(
        b >= a - 1e-6 for a, b in zip(hist[:-1], hist[1:], strict=False)
    )  # EM never decreases
    truth_ll = embedded_reestimate(
        {n: u.copy() for n, u in truth.items()}, seqs, transcripts, n_iter=1
    )[0]
    assert hist[-1] > truth_ll - 50.0  # close to (or above) the generating models' likelihood
    for n in truth:
        np.testing.assert_allclose(start[n].emission.means, truth[n].emission.means, atol=0.5)
    net = compile_network(free_network(list(truth)), start)
    acc = np.mean(
        np.concatenate(
            [net.viterbi(X).frame_labels == lab for X, lab in zip(seqs, labels, strict=False)]
        )
    )
    assert acc > 0.9
    with pytest.raises(ValueError, match="`sequences` has 8 recordings but `transcripts` has 1"):
        embedded_reestimate(start, seqs, transcripts[:1])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_mix": -3}, r"`n_mix` must be an integer >= 1; got -3"),  # used to train silently
        ({"n_states": 0}, r"`n_states` must be an integer >= 1; got 0"),
        ({"n_viterbi": -1}, r"`n_viterbi` must be an integer >= 0; got -1"),
        ({"n_iter": -1}, r"`n_iter` must be an integer >= 0; got -1"),
        ({"var_floor": -1.0}, r"`var_floor` must be a finite number > 0; got -1.0"),
    ],
)
def test_train_unit_checks_its_settings(kwargs, match):
    segs = [np.random.default_rng(0).normal(size=(12, 2))]
    with pytest.raises(ValueError, match=match):
        train_unit("A", segs, **{"n_states": 3, **kwargs})


def test_embedded_reestimate_checks_its_settings(rng):
    units = true_units(rng)
    seqs, _, transcripts = make_data(units, rng, n_rec=1)
    with pytest.raises(ValueError, match=r"`n_iter` must be an integer >= 0; got -1"):
        embedded_reestimate(units, seqs, transcripts, n_iter=-1)
    with pytest.raises(ValueError, match=r"`min_exit` must be a probability in \(0, 1\); got 0"):
        embedded_reestimate(units, seqs, transcripts, min_exit=0)


def test_linear_unit_params_checks_probabilities():
    from bayes_intent.network.units import linear_unit_params

    start, trans, exit_ = linear_unit_params(np.int64(3), self_loop=np.float32(0.5))
    np.testing.assert_allclose(trans.sum(1) + exit_, 1.0)
    with pytest.raises(ValueError, match=r"`self_loop` must be a probability in \(0, 1\); got 1"):
        linear_unit_params(3, self_loop=1)
    with pytest.raises(ValueError, match=r"`skip_prob` must be below 1 - self_loop = 0.4"):
        linear_unit_params(3, skip=True, self_loop=0.6, skip_prob=0.5)
    with pytest.raises(ValueError, match=r"`n_states` must be an integer >= 1; got 0"):
        linear_unit_params(0)
