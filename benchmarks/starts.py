"""Starts of left-right Gaussian HMMs: how often each `init` recovers a known model, and its cost.

Data come from known left-right HMMs (the README example on three independent data sets,
four states with close means in 3-D, a return to rest whose first and last states share
their mean, a chain whose sequences often stop before the last state, varying lengths).
Every start is fitted with the seeds 0-9 of ``random_state``; a fit succeeds when its
training log-likelihood is within 0.1 % of the true model's. A K = 20 chain whose sequences
stop anywhere between states 12 and 19 is reported apart: no start reaches 0.1 % there.
Times are CPU seconds of one fit (``time.process_time``), so that other work on a shared
machine does not count.

Usage::

    python -m benchmarks.starts
"""

from __future__ import annotations

import argparse
import time
import warnings
from typing import Any

import numpy as np

from bayes_intent.hmm import GaussianHMM

STARTS: dict[str, dict[str, Any]] = {
    "uniform (the former default)": {"init": "uniform"},
    "k-means": {"init": "kmeans"},
    "k-means, n_init=3": {"init": "kmeans", "n_init": 3},
    "change points + Viterbi": {"init": "changepoint", "n_init": 1},
    "default: 3 screened starts": {},
}


def left_right(means: list[list[float]], stay: list[float]) -> GaussianHMM:
    """A left-right Gaussian HMM with unit variances and an absorbing last state."""
    k = len(means)
    transmat = np.zeros((k, k))
    for i, p in enumerate(stay):
        transmat[i, i], transmat[i, i + 1] = p, 1.0 - p
    transmat[-1, -1] = 1.0
    covars = np.ones((k, len(means[0])))
    return GaussianHMM.from_params(np.eye(k)[0], transmat, means=means, covars=covars)


def data_sets() -> dict[str, tuple[GaussianHMM, list[np.ndarray]]]:
    """Name -> (true model, recordings)."""
    out: dict[str, tuple[GaussianHMM, list[np.ndarray]]] = {}
    readme = left_right([[0, 0], [3, 0], [3, 3]], [0.95, 0.95])
    for j in range(3):
        recs = [readme.sample(200, random_state=100 * j + i)[0] for i in range(20)]
        out[f"README K=3, data {j}"] = (readme, recs)
    close = left_right([[0, 0, 0], [1.5, 0, 0], [1.5, 1.5, 0], [1.5, 1.5, 1.5]], [0.9, 0.95, 0.9])
    for j in range(3):
        recs = [close.sample(150, random_state=1000 + 100 * j + i)[0] for i in range(15)]
        out[f"close means K=4, data {j}"] = (close, recs)
    rest = left_right([[0, 0], [3, 0], [3, 3], [0, 0]], [0.9, 0.9, 0.9])
    for j in range(2):
        recs = [rest.sample(120, random_state=2000 + 100 * j + i)[0] for i in range(15)]
        out[f"return to rest K=4, data {j}"] = (rest, recs)
    early = left_right([[0, 0], [3, 0], [3, 3]], [0.95, 0.99])
    recs = [early.sample(200, random_state=3000 + i)[0] for i in range(20)]
    out["early ends K=3"] = (early, recs)
    rng = np.random.default_rng(5)
    varying = left_right([[0, 0], [2, 1], [0, 3], [3, 3]], [0.97, 0.9, 0.97])
    sizes = rng.integers(40, 400, 25)
    recs = [varying.sample(int(n), random_state=4000 + i)[0] for i, n in enumerate(sizes)]
    out["varying lengths K=4"] = (varying, recs)
    return out


def k20() -> tuple[GaussianHMM, list[np.ndarray]]:
    """K = 20, D = 3, 20 x 500: means a random walk, sequences stop between states 12 and 19."""
    rng = np.random.default_rng(5)
    rng.integers(40, 400, 25)  # the draws of `data_sets` come first in this stream
    means = np.cumsum(rng.normal(size=(20, 3)) * 1.5, axis=0)
    truth = left_right(means.tolist(), [0.96] * 19)
    return truth, [truth.sample(500, random_state=5000 + i)[0] for i in range(20)]


def fit(recs: list[np.ndarray], k: int, seed: int, options: dict[str, Any]) -> tuple[float, float]:
    """Training log-likelihood and CPU seconds of one fit."""
    t0 = time.process_time()
    model = GaussianHMM(k, topology="left-right", random_state=seed, **options).fit(recs)
    return model.score(recs), time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    warnings.simplefilter("ignore")  # convergence notes of the starts that get stuck
    sets = data_sets()
    truth, recs = sets["README K=3, data 0"]
    for options in STARTS.values():  # compile the kernels outside the timings
        fit(recs, 3, 0, options)
    names = list(sets)
    print("| start | " + " | ".join(names) + " | all | CPU s per fit (median) |")
    print("|---" * (len(names) + 3) + "|")
    for label, options in STARTS.items():
        hits, times = [], []
        for truth, recs in sets.values():
            ref = truth.score(recs)
            n = 0
            for seed in range(args.seeds):
                log_lik, seconds = fit(recs, truth.n_states, seed, options)
                n += log_lik >= ref - 1e-3 * abs(ref)
                times.append(seconds)
            hits.append(n)
        cells = [f"{n}/{args.seeds}" for n in hits]
        total = f"{sum(hits)}/{args.seeds * len(hits)}"
        print(f"| {label} | " + " | ".join(cells) + f" | {total} | {np.median(times):.3f} |")
    truth, recs = k20()
    ref = truth.score(recs)
    print("\nK = 20 (log-likelihood relative to the truth's, seeds 0-4; CPU s per fit)\n")
    print("| start | worst | best | CPU s (median) |\n|---|---|---|---|")
    for label, options in STARTS.items():
        runs = [fit(recs, 20, seed, options) for seed in range(5)]
        rel = [100 * (ll - ref) / abs(ref) for ll, _ in runs]
        cpu = np.median([s for _, s in runs])
        print(f"| {label} | {min(rel):+.2f} % | {max(rel):+.2f} % | {cpu:.2f} |")


if __name__ == "__main__":
    main()
