"""Speed-up of batches of sequences on two threads against one.

    python -m benchmarks.threads [--repeats 5] [--sizes 8,20,100] [--states 5,20,60]
                                 [--only score,fit,...]

For each batch (8, 20 and 100 sequences of 300-700 samples, three features, sampled
from a Gaussian HMM with K states) and each operation (`score_sequences`,
`predict_proba` (posteriors), `decode` (Viterbi), a 3-iteration `fit`), the median wall
time on one thread and on two, run interleaved (1, 2, 1, 2, ...) in one process, and
their ratio; plus `HMMClassifier.fit` over five classes and `recognize_batch` of a
compiled task network over recordings.  Results are checked bit-identical between the
thread counts before a time is reported.  The last column, "groups", is how many groups
the batch is split into (1: it stays whole on one thread, by design).

On a loaded machine wall times of two threads mean little, so the table also gives
figures from CPU time, which the load does not change: "cpu 1/2", the process CPU time of
the one-thread run over that of the two-thread run (about 1 when splitting costs nothing
extra); "serial", the share of the one-thread CPU time spent outside the groups
(validation, the M step, combining results: Amdahl's bound on any speed-up is
``1 / (serial + (1 - serial) / 2)``); "cpu bound", the speed-up two idle cores would
give if every group took the CPU time it takes on one thread: the one-thread CPU time
over the serial part plus the groups scheduled on two threads as ``kernels.threads.run``
schedules them (each thread takes the next group when it is free), from a trace of the
groups (``kernels.threads.trace``); and "split cost", one thread's CPU time with the
batch split into its groups (as it always is, so that results do not depend on the
thread count) over that with the batch kept whole (the speed-up over an unsplit call is
"cpu bound" divided by it).  "cpu bound" leaves out what the second thread costs the
first (memory traffic, the GIL in Python parts of a group, waking a pool thread), which
the wall-time speed-up on a quiet machine includes; for the network decoder, whose
recordings spend most of their time in Python, it is far too high.  The network decoder
runs with an explicit thread count here (``recognize_batch`` uses one thread unless a
count is chosen).
"""

from __future__ import annotations

import argparse
import copy
import os
import time
from collections.abc import Callable
from functools import partial
from typing import Any, NamedTuple

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import bayes_intent  # noqa: E402
from bayes_intent.hmm import GaussianHMM  # noqa: E402
from bayes_intent.hmm.kernels import batching, threads  # noqa: E402
from bayes_intent.recognize import HMMClassifier, recognize_batch  # noqa: E402

DEV_SEED = 16
"""Development seed (the benchmark has no test set: it measures, it does not select)."""


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return bool(np.array_equal(a, b))
    if hasattr(a, "transmat_"):
        return _same(a.transmat_, b.transmat_) and _same(a.emission_.means, b.emission_.means)
    if hasattr(a, "models_"):
        return all(_same(x, y) for x, y in zip(a.models_, b.models_, strict=True))
    if hasattr(a, "segments"):
        return a.segments == b.segments
    return bool(a == b)


class Figures(NamedTuple):
    """One row of the table (times in seconds)."""

    wall_1: float
    wall_2: float
    cpu_1: float
    cpu_2: float
    serial: float
    cpu_bound: float
    split_cost: float
    same: bool


def _makespan(cpus: list[float], n_threads: int) -> float:
    """Finish time of groups taken in order by the next free of `n_threads` threads."""
    free = [0.0] * n_threads
    for c in cpus:
        at = free.index(min(free))
        free[at] += c
    return max(free)


def _cpu_bound(fn: Callable[[], Any]) -> tuple[float, float]:
    """Serial share of one thread's CPU time, and the two-thread speed-up it allows."""
    with bayes_intent.num_threads(1), threads.trace() as records:
        c0 = time.process_time()
        fn()
        cpu = time.process_time() - c0
    top = [r for r in records if r.depth == 0]
    calls: dict[int, list[tuple[int, float]]] = {}
    for r in top:
        calls.setdefault(r.call, []).append((r.group, r.cpu))
    serial = max(cpu - sum(r.cpu for r in top), 0.0)
    two = serial + sum(_makespan([c for _, c in sorted(g)], 2) for g in calls.values())
    return serial / cpu, cpu / two


def _whole_cpu(fn: Callable[[], Any]) -> float:
    """One thread's CPU time of `fn` with every batch kept whole (never split)."""
    keep = batching.GROUP_WORK
    batching.GROUP_WORK = 1 << 62
    try:
        with bayes_intent.num_threads(1):
            c0 = time.process_time()
            fn()
            return time.process_time() - c0
    finally:
        batching.GROUP_WORK = keep


def _measure(fn: Callable[[], Any], repeats: int) -> Figures:
    """Median wall and total CPU time on 1 and 2 threads, interleaved; results equal?"""
    wall: dict[int, list[float]] = {1: [], 2: []}
    cpu = {1: 0.0, 2: 0.0}
    out: dict[int, Any] = {}
    for n in (1, 2):  # warm-up (compilation, buffers)
        with bayes_intent.num_threads(n):
            out[n] = fn()
    bound = []
    whole = []
    _whole_cpu(fn)  # warm-up of the whole batch's buffers
    for _ in range(repeats):
        for n in (1, 2):
            with bayes_intent.num_threads(n):
                t0, c0 = time.perf_counter(), time.process_time()
                fn()
                wall[n].append(time.perf_counter() - t0)
                cpu[n] += time.process_time() - c0
        bound.append(_cpu_bound(fn))
        whole.append(_whole_cpu(fn))
    serial, cpu_bound = (float(np.median(b)) for b in zip(*bound, strict=True))
    return Figures(
        float(np.median(wall[1])),
        float(np.median(wall[2])),
        cpu[1],
        cpu[2],
        serial,
        cpu_bound,
        cpu[1] / repeats / float(np.median(whole)),
        _same(out[1], out[2]),
    )


def _hmm(k: int, rng: np.random.Generator) -> GaussianHMM:
    A = rng.dirichlet(np.full(k, 0.3), size=k) + 4 * np.eye(k)
    A /= A.sum(axis=1, keepdims=True)
    return GaussianHMM.from_params(
        np.full(k, 1.0 / k), A, rng.normal(scale=3.0, size=(k, 3)), np.ones((k, 3))
    )


def _rows(model: GaussianHMM, n_seq: int, rng: np.random.Generator) -> list[np.ndarray]:
    seed = int(rng.integers(1 << 30))
    lengths = rng.integers(300, 700, size=n_seq)
    return [model.sample(int(t), random_state=seed + i)[0] for i, t in enumerate(lengths)]


def _network_case(n_seq: int, rng: np.random.Generator) -> tuple[Any, list[np.ndarray]]:
    from bayes_intent.hmm.emissions import GaussianEmission
    from bayes_intent.network import UnitHMM, compile_network, free_network

    names = ["A", "B", "C", "D", "E"]
    units = [
        UnitHMM.linear(
            n, GaussianEmission(rng.normal(size=(5, 3)) + 3 * i, np.ones((5, 3)), "diag"), 0.8
        )
        for i, n in enumerate(names)
    ]
    net = compile_network(free_network(names), units)
    xs = [rng.normal(size=(int(t), 3)) * 4 for t in rng.integers(300, 700, size=n_seq)]
    return net, xs


def _refit(model: GaussianHMM, X: np.ndarray, lengths: list[int]) -> GaussianHMM:
    fresh = copy.deepcopy(model)
    fresh.set_params(n_iter=3, tol=0.0, init="keep")
    return fresh.fit(X, lengths)


def _fit_classifier(template: GaussianHMM, seqs: list[np.ndarray], labels: np.ndarray) -> Any:
    return HMMClassifier(template).fit(seqs, labels)


def main(argv: list[str] | None = None) -> None:
    """Run the cases and print the table."""

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", default="8,20,100")
    parser.add_argument("--states", default="5,20,60")
    parser.add_argument(
        "--only", default="", help="comma-separated words; run the cases whose name has one"
    )
    args = parser.parse_args(argv)
    only = [w for w in args.only.split(",") if w]
    sizes = [int(s) for s in args.sizes.split(",")]
    states = [int(s) for s in args.states.split(",")]
    rng = np.random.default_rng(DEV_SEED)
    print(
        f"cores available: {batching.available_cores()}; load average "
        f"{os.getloadavg()[0]:.1f}; repeats {args.repeats}"
    )
    header = (
        "| case | n_seq | K | 1 thread (ms) | 2 threads (ms) | speed-up | cpu 1/2 | serial | "
        "cpu bound | split cost | groups |"
    )
    print(header)
    print("|" + "---|" * 11)

    def row(case: str, n_seq: int, k: Any, fn: Callable[[], Any], groups: int) -> None:
        if only and not any(w in case for w in only):
            return
        f = _measure(fn, args.repeats)
        if not f.same:
            raise SystemExit(f"{case} n_seq={n_seq} K={k}: 1 and 2 threads differ")
        # a batch that stays whole has no serial share to speak of: it is all one thread's
        serial = f"{f.serial:.0%}" if groups > 1 else "-"
        print(
            f"| {case} | {n_seq} | {k} | {f.wall_1 * 1e3:.1f} | {f.wall_2 * 1e3:.1f} | "
            f"{f.wall_1 / f.wall_2:.2f} | {f.cpu_1 / f.cpu_2:.2f} | {serial} | "
            f"{f.cpu_bound:.2f} | {f.split_cost:.2f} | {groups} |",
            flush=True,
        )

    for k in states:
        model = _hmm(k, rng)
        for n_seq in sizes:
            seqs = _rows(model, n_seq, rng)
            X = np.concatenate(seqs)
            lengths = [len(s) for s in seqs]
            bounds = np.concatenate(([0], np.cumsum(lengths)))
            groups = {op: len(batching.plan(bounds, k, op)) for op in batching.OPS}
            row("score", n_seq, k, partial(model.score_sequences, X, lengths), groups["score"])
            posteriors = partial(model.predict_proba, X, lengths)
            row("posteriors", n_seq, k, posteriors, groups["posteriors"])
            row("Viterbi", n_seq, k, partial(model.decode, X, lengths), groups["viterbi"])
            if k <= 20:
                fit = partial(_refit, model, X, lengths)
                row("fit (3 EM iterations)", n_seq, k, fit, groups["posteriors"])
    for n_seq in sizes:
        # five classes of n_seq sequences each
        classes = [_hmm(5, rng) for _ in range(5)]
        seqs = [s for m in classes for s in _rows(m, n_seq, rng)]
        labels = np.repeat(np.arange(5), n_seq)
        template = GaussianHMM(5, n_iter=3, tol=0, random_state=0)
        row(
            "classifier fit, 5 classes",
            5 * n_seq,
            5,
            partial(_fit_classifier, template, seqs, labels),
            5,
        )
        net, xs = _network_case(n_seq, rng)
        row(
            "network decode (recognize_batch)",
            n_seq,
            "5 units x 5",
            partial(recognize_batch, net, xs, method="viterbi"),
            n_seq,
        )


if __name__ == "__main__":
    main()
