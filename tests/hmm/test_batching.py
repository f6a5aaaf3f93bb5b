"""Batches of sequences on two threads give the results of one thread, bit for bit.

The groups of a batch (``kernels.batching.plan``) do not depend on the thread count, so
every result here is compared with ``np.array_equal``, not a tolerance; the reference
backend is the second oracle (the split must not change what is computed).
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

import bayes_intent
from bayes_intent.hmm import GMMHMM, GaussianHMM, kernels
from bayes_intent.hmm.kernels import batching, reference, threads
from bayes_intent.recognize import HMMClassifier, recognize_batch

OPS = ("score", "forward", "backward", "posteriors", "viterbi")


@pytest.fixture(autouse=True)
def small_groups(monkeypatch: pytest.MonkeyPatch) -> None:
    # groups of a few thousand rows, so that small (fast) batches split as large ones do
    monkeypatch.setattr(batching, "GROUP_WORK", 1 << 15)


def _model(k: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    A = rng.dirichlet(np.full(k, 0.5), size=k) + 2 * np.eye(k)
    A /= A.sum(axis=1, keepdims=True)
    return np.log(np.full(k, 1.0 / k)), np.log(A), np.zeros(k)


def _batch(k: int, lengths: list[int], seed: int) -> tuple[np.ndarray, np.ndarray]:
    bounds = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
    return np.random.default_rng(seed).normal(size=(int(bounds[-1]), k)), bounds


def _flat(result: object) -> list[np.ndarray]:
    return [np.asarray(a) for a in result] if isinstance(result, tuple) else [np.asarray(result)]


def _on(n: int, fn, *args):  # noqa: ANN001, ANN002, ANN202
    with bayes_intent.num_threads(n):
        return fn(*args)


UNEVEN = [int(n) for n in np.random.default_rng(3).integers(5, 60, size=41)]
CASES = {
    # K, lengths: many uneven sequences (lane-sized model, cut after multiples of eight),
    # a large model cut into single sequences, fewer sequences than threads, one sequence
    "uneven-k20": (20, UNEVEN),
    "uneven-k40": (40, UNEVEN[:23]),
    "fewer-than-threads": (60, [250, 180]),
    "single": (12, [900]),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("op", OPS)
def test_kernels_on_two_threads_equal_one_thread_and_the_reference(case: str, op: str) -> None:
    k, lengths = CASES[case]
    lpi, la, lend = _model(k, 1)
    ll, bounds = _batch(k, lengths, 2)
    args = (lpi, la, lend, ll, bounds)
    one = _flat(_on(1, getattr(kernels, op), *args))
    with bayes_intent.num_threads(4 if case == "fewer-than-threads" else 2):
        two = _flat(getattr(kernels, op)(*args))
    assert all(np.array_equal(a, b) for a, b in zip(one, two, strict=True))
    if case.startswith("uneven"):
        plan_op = op if op in batching.OPS else "posteriors"
        assert len(batching.plan(bounds, k, plan_op)) >= 2  # the case does split
    ref = _flat(getattr(reference, op)(*args))
    for got, want in zip(one, ref, strict=True):
        if got.dtype.kind == "i":
            assert np.array_equal(got, want)
        else:
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-8)


def test_plan_deals_whole_sequences_in_lane_units_whatever_the_thread_count() -> None:
    ll, bounds = _batch(20, UNEVEN, 0)
    groups = [_on(n, batching.plan, bounds, 20) for n in (1, 2, 8)]
    assert all(
        len(g) == len(groups[0])
        and all(np.array_equal(a.seqs, b.seqs) for a, b in zip(g, groups[0], strict=False))
        for g in groups
    )
    seqs = np.sort(np.concatenate([g.seqs for g in groups[0]]))
    assert np.array_equal(seqs, np.arange(len(UNEVEN)))
    # all but at most one group hold whole runs of eight sequences of the length order
    assert sum(g.seqs.size % 8 != 0 for g in groups[0]) <= 1
    for g in groups[0]:
        rows = batching.gather(ll, g)
        assert rows.shape[0] == g.bounds[-1]
        np.testing.assert_array_equal(
            rows[: g.bounds[1]], ll[bounds[g.seqs[0]] : bounds[g.seqs[0] + 1]]
        )
    small = batching.plan(np.array([0, 5, 12, 20]), 5)
    assert len(small) == 1 and small[0].rows == slice(0, 20)


@pytest.fixture(scope="module")
def gaussian_data() -> tuple[np.ndarray, list[int], GaussianHMM]:
    k = 6
    rng = np.random.default_rng(11)
    A = rng.dirichlet(np.full(k, 0.3), size=k) + 4 * np.eye(k)
    A /= A.sum(axis=1, keepdims=True)
    true = GaussianHMM.from_params(
        np.full(k, 1 / k), A, rng.normal(scale=3.0, size=(k, 2)), np.ones((k, 2))
    )
    seqs = [true.sample(int(n), random_state=i)[0] for i, n in enumerate(rng.integers(30, 150, 40))]
    return np.concatenate(seqs), [len(s) for s in seqs], true


def _hmm_results(
    model: GaussianHMM | GMMHMM, X: np.ndarray, lengths: list[int]
) -> list[np.ndarray]:
    fitted = model.fit(X, lengths)
    log_prob, gamma = fitted.score_samples(X, lengths)
    return [
        fitted.startprob_,
        fitted.transmat_,
        *(np.asarray(v) for v in vars(fitted.emission_).values() if isinstance(v, np.ndarray)),
        np.array(fitted.monitor_.history),
        fitted.score_sequences(X, lengths),
        fitted.decode(X, lengths)[1],
        np.array(log_prob),
        gamma,
    ]


@pytest.mark.parametrize("family", ["gaussian", "gmm"])
def test_em_fit_score_decode_on_two_threads_equal_one_thread(family: str, gaussian_data) -> None:  # noqa: ANN001
    X, lengths, _ = gaussian_data
    # 8 states: the E step's groups of eight sequences; enough rows to split
    make = (
        (lambda: GaussianHMM(8, n_iter=4, tol=0, random_state=0))
        if family == "gaussian"
        else (lambda: GMMHMM(8, n_mix=2, n_iter=3, tol=0, random_state=0))
    )
    assert len(batching.plan(np.concatenate(([0], np.cumsum(lengths))), 8)) >= 2
    one = _on(1, _hmm_results, make(), X, lengths)
    two = _on(2, _hmm_results, make(), X, lengths)
    assert len(one) == len(two)
    assert all(np.array_equal(a, b) for a, b in zip(one, two, strict=True))


def test_classifier_on_two_threads_fits_the_models_of_one_thread(gaussian_data) -> None:  # noqa: ANN001
    X, lengths, _ = gaussian_data
    seqs = np.split(X, np.cumsum(lengths)[:-1])
    labels = np.arange(len(seqs)) % 3
    template = GaussianHMM(4, n_iter=3, tol=0, random_state=0)
    one = _on(1, HMMClassifier(template).fit, seqs, labels)
    two = _on(2, HMMClassifier(template).fit, seqs, labels)
    for a, b in zip(one.models_, two.models_, strict=True):
        assert np.array_equal(a.transmat_, b.transmat_)
        assert np.array_equal(a.emission_.means, b.emission_.means)
    assert np.array_equal(_on(1, one.predict, seqs), _on(2, two.predict, seqs))


def test_batch_recognition_of_a_network_on_two_threads_equals_the_loop() -> None:
    from bayes_intent.hmm.emissions import GaussianEmission
    from bayes_intent.network import UnitHMM
    from bayes_intent.network.threshold import ThresholdModel

    rng = np.random.default_rng(5)
    units = [
        UnitHMM.linear(
            n, GaussianEmission(rng.normal(size=(3, 2)) + 3 * i, np.ones((3, 2)), "diag")
        )
        for i, n in enumerate("abc")
    ]
    net = ThresholdModel(units)
    xs = [rng.normal(size=(int(n), 2)) * 3 for n in rng.integers(20, 80, 9)]
    loop = [net.score_sequences([x]) for x in xs]
    with bayes_intent.num_threads(2):
        got = recognize_batch(net, [[x] for x in xs], method="score_sequences")
    assert all(np.array_equal(a, b) for a, b in zip(got, loop, strict=True))


def test_an_exception_in_a_group_reaches_the_caller_and_later_groups_do_not_start() -> None:
    started: list[int] = []

    def group(i: int) -> int:
        started.append(i)
        if i == 1:
            raise RuntimeError(f"group {i} failed")
        return i

    for n in (1, 2):
        started.clear()
        with bayes_intent.num_threads(n), pytest.raises(RuntimeError, match="group 1 failed"):
            batching.run(group, 50)
        assert len(started) < 50
    # the pool still works after a failure
    assert _on(2, batching.run, lambda i: i + 1, 3) == [1, 2, 3]


def test_bad_input_is_rejected_before_any_thread_starts(monkeypatch: pytest.MonkeyPatch) -> None:
    k, lengths = CASES["uneven-k20"]
    lpi, la, lend = _model(k, 1)
    ll, bounds = _batch(k, lengths, 2)
    calls: list[int] = []
    real = batching.run
    monkeypatch.setattr(batching, "run", lambda *a, **kw: calls.append(1) or real(*a, **kw))
    bad = bounds.copy()
    bad[5] = bad[4]  # an empty sequence
    with bayes_intent.num_threads(2):
        with pytest.raises(ValueError, match="bounds"):
            kernels.posteriors(lpi, la, lend, ll, bad)
        assert not calls
        kernels.posteriors(lpi, la, lend, ll, bounds)
    assert calls


def test_setting_precedence_and_defaults(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(threads.ENV_VAR, raising=False)
    assert bayes_intent.get_num_threads() == threads.available_cores()
    monkeypatch.setenv(threads.ENV_VAR, "3")
    assert bayes_intent.get_num_threads() == 3
    bayes_intent.set_num_threads(2)
    try:
        assert bayes_intent.get_num_threads() == 2
        with bayes_intent.num_threads(1):
            assert bayes_intent.get_num_threads() == 1
        assert bayes_intent.get_num_threads() == 2
    finally:
        bayes_intent.set_num_threads(None)
    assert bayes_intent.get_num_threads() == 3
    monkeypatch.delenv(threads.ENV_VAR)
    # other threads (a user's thread pool, executor workers) default to one thread
    seen: list[int] = []
    worker = threading.Thread(target=lambda: seen.append(bayes_intent.get_num_threads()))
    worker.start()
    worker.join()
    assert seen == [1]


def test_invalid_environment_variable_message(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(threads.ENV_VAR, "two")
    with pytest.raises(ValueError, match=r"`BAYES_INTENT_NUM_THREADS` must be a positive integer"):
        bayes_intent.get_num_threads()


def test_set_num_threads_rejects_zero() -> None:
    with pytest.raises(ValueError, match=r"`n` must be an integer >= 1; got 0"):
        bayes_intent.set_num_threads(0)


def test_num_threads_rejects_a_non_integer() -> None:
    with pytest.raises(TypeError, match=r"`n` must be an integer >= 1; got 1.5"):
        with bayes_intent.num_threads(1.5):  # type: ignore[arg-type]
            pass


def test_network_decoder_over_recordings_on_two_threads_equals_the_loop() -> None:
    from bayes_intent.hmm.emissions import GaussianEmission
    from bayes_intent.network import UnitHMM, compile_network, free_network

    rng = np.random.default_rng(9)
    names = ["A", "B", "C"]
    units = [
        UnitHMM.linear(
            n, GaussianEmission(rng.normal(size=(3, 2)) + 3 * i, np.ones((3, 2)), "diag")
        )
        for i, n in enumerate(names)
    ]
    net = compile_network(free_network(names), units)
    xs = [rng.normal(size=(int(n), 2)) * 3 for n in rng.integers(20, 80, 7)]
    loop = [net.viterbi(x).segments for x in xs]
    with bayes_intent.num_threads(2):
        got = recognize_batch(net, xs, method="viterbi")
    assert [g.segments for g in got] == loop


def _run_work(bounds: np.ndarray, k: int, unit: int, groups: list[batching.Group]) -> np.ndarray:
    """Each group's work, recomputed from the kernels' length order (and whole runs checked)."""
    lens = np.diff(bounds)
    order = np.argsort(-lens, kind="stable")
    kp = -(-k // 8) * 8
    owner = np.empty(lens.shape[0], dtype=np.int64)
    for g, grp in enumerate(groups):
        owner[grp.seqs] = g
    work = np.zeros(len(groups), dtype=np.int64)
    for r0 in range(0, lens.shape[0], unit):
        run = order[r0 : r0 + unit]
        assert np.unique(owner[run]).size == 1  # a run of the length order is never cut
        # a vector pass costs its longest lane times eight, however many lanes are used
        work[owner[run[0]]] += lens[run[0]] * unit * (k * kp + batching.ROW_COST)
    return work


# the kernels' vector passes, from their own thresholds: eight sequences per pass or one
UNITS = {
    ("posteriors", 5): 8, ("posteriors", 20): 8, ("posteriors", 40): 1, ("posteriors", 60): 1,
    ("score", 5): 8, ("score", 20): 8, ("score", 40): 8, ("score", 60): 8,
    ("viterbi", 5): 8, ("viterbi", 20): 1, ("viterbi", 40): 1, ("viterbi", 60): 1,
}  # fmt: skip


@pytest.mark.parametrize("op", batching.OPS)
@pytest.mark.parametrize("k", [5, 20, 40, 60])
def test_plan_gives_a_power_of_two_of_balanced_groups_heaviest_first(op: str, k: int) -> None:
    unit = UNITS[op, k]
    assert batching.lane_unit(op, k) == unit  # type: ignore[arg-type]
    rng = np.random.default_rng(k)
    counts = []
    for n_seq, low, high in ((100, 300, 700), (37, 20, 2000), (9, 500, 501), (300, 50, 60)):
        lengths = rng.integers(low, high, size=n_seq)
        bounds = np.concatenate(([0], np.cumsum(lengths))).astype(np.int64)
        groups = batching.plan(bounds, k, op)  # type: ignore[arg-type]
        n = len(groups)
        counts.append(n)
        assert n & (n - 1) == 0 and n <= batching.MAX_GROUPS
        seqs = np.sort(np.concatenate([g.seqs for g in groups]))
        assert np.array_equal(seqs, np.arange(n_seq))
        work = _run_work(bounds, k, unit, groups)
        if n == 1:
            assert work.sum() < 2 * batching.GROUP_WORK or n_seq < 2 * unit
            continue
        assert work.sum() >= n * batching.GROUP_WORK
        assert np.all(np.diff(work) <= 0)  # heaviest first: the last groups to start are small
        # the longest-processing-time bound: no group exceeds the mean by more than one run
        biggest_run = int(lengths.max()) * unit * (k * (-(-k // 8) * 8) + batching.ROW_COST)
        assert work.max() <= work.mean() + biggest_run
    assert max(counts) >= 4


def test_plan_rejects_an_unknown_kernel() -> None:
    with pytest.raises(ValueError, match=r"`op` must be one of \('posteriors', 'score', 'vit"):
        batching.plan(np.array([0, 10, 20]), 3, "forward")  # type: ignore[arg-type]


def test_trace_records_every_group_with_its_thread_and_nesting() -> None:
    meet = threading.Barrier(2, timeout=30)

    def inner(i: int) -> int:
        return i

    def outer(i: int) -> list[int]:
        if i < 2:
            meet.wait()  # the first two groups run at the same time, on two threads
        return batching.run(inner, 2)

    with bayes_intent.num_threads(2), threads.trace() as records:
        out = batching.run(outer, 3)
    assert out == [[0, 1]] * 3
    top = [r for r in records if r.depth == 0]
    assert sorted(r.group for r in top) == [0, 1, 2]
    assert len({r.thread for r in top if r.group < 2}) == 2
    assert sorted(r.group for r in records if r.depth == 1) == [0, 0, 0, 1, 1, 1]
    assert len({r.call for r in records}) == 4
    assert all(r.stop >= r.start and r.cpu >= 0 for r in records)
    batching.run(inner, 2)
    assert len(records) == 9  # nothing recorded after the block


class _ThreadRecorder:
    """A 'model' whose method notes the thread of each call, and waits for a partner."""

    def __init__(self, partner: threading.Barrier | None) -> None:
        self.partner = partner
        self.seen: list[int] = []

    def decode(self, x: int) -> int:
        self.seen.append(threading.get_ident())
        if self.partner is not None and x < 2:
            self.partner.wait()
        return 2 * x


def test_batch_recognition_uses_one_thread_unless_a_count_is_chosen(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv(threads.ENV_VAR, raising=False)
    monkeypatch.setattr(threads, "_setting", None)
    assert threads.chosen_threads() is None
    model = _ThreadRecorder(None)
    assert recognize_batch(model, [0, 1, 2, 3], method="decode") == [0, 2, 4, 6]
    assert set(model.seen) == {threading.get_ident()}
    # a chosen count applies: two threads must meet inside the calls
    for choose in ("block", "setting", "environment"):
        model = _ThreadRecorder(threading.Barrier(2, timeout=30))
        if choose == "block":
            with bayes_intent.num_threads(2):
                got = recognize_batch(model, [0, 1, 2, 3], method="decode")
        elif choose == "setting":
            bayes_intent.set_num_threads(2)
            try:
                got = recognize_batch(model, [0, 1, 2, 3], method="decode")
            finally:
                bayes_intent.set_num_threads(None)
        else:
            monkeypatch.setenv(threads.ENV_VAR, "2")
            got = recognize_batch(model, [0, 1, 2, 3], method="decode")
            monkeypatch.delenv(threads.ENV_VAR)
        assert got == [0, 2, 4, 6]
        assert len(set(model.seen)) == 2, choose
    # the kernels' batches keep the available cores as their default
    assert threads.get_num_threads() == threads.available_cores()
