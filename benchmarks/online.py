"""Streaming speed: OnlineFilter per sample, and WindowClassifier against real time.

* `OnlineFilter.update` fed one sample at a time and in chunks of 10, for diagonal Gaussian
  HMMs with K = 5, 20, 60 states and D = 3 features, against what a user does without it:
  re-scoring the whole prefix with `score` at every sample (on a 2,000-sample stream; the
  cost per call grows with the prefix), and hmmlearn (``implementation="scaling"``) re-scoring
  a window of the last 50 samples at every sample.
* `WindowClassifier` with 20 class models whose 26 states share one frozen set of Gaussian
  components (different transition matrices, as the activity recognizer has them), window
  50, hop 10, on a 200 Hz stream fed in packets of 10 samples and one sample at a time; and
  the same with 20 class models each with its own emission (tied mixtures over 26 shared
  codebook Gaussians with per-class weights). Reported as the real-time factor: stream
  duration over CPU time.

All times are CPU time of this process (``time.process_time``), so other load on a shared
machine inflates them less than wall time; filter rows are medians of three repeats.

Run ``python -m benchmarks.online [--quick] [--out FILE.md]``.
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from bayes_intent.hmm import HMM, GaussianHMM
from bayes_intent.hmm.emissions import FrozenEmission, GaussianEmission, TiedMixtureEmission
from bayes_intent.online import OnlineFilter, WindowClassifier
from bayes_intent.recognize import HMMClassifier

D = 3
RATE_HZ = 200.0


def _cpu_features() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            text = fh.read()
    except OSError:
        return platform.processor() or "unknown CPU"
    name = next((ln.split(":", 1)[1].strip() for ln in text.splitlines() if "model name" in ln), "")
    flags = next(
        (ln.split(":", 1)[1].split() for ln in text.splitlines() if ln.startswith("flags")), []
    )
    vec = [f for f in ("avx2", "fma", "avx512f") if f in flags]
    no512 = "" if "avx512f" in flags else ", no AVX-512"
    return f"{name}; vector features: {', '.join(vec).upper()}{no512}"


def _cpu(fn: Callable[[], object], repeats: int = 3) -> float:
    """Median CPU seconds of `fn`."""
    out = []
    for _ in range(repeats):
        t = time.process_time()
        fn()
        out.append(time.process_time() - t)
    return float(np.median(out))


def _gaussian_model(k: int, rng: np.random.Generator) -> GaussianHMM:
    trans = rng.dirichlet(np.full(k, 0.3), size=k) * 0.5 + np.eye(k) * 0.5
    return GaussianHMM.from_params(
        np.full(k, 1.0 / k), trans, rng.normal(scale=2.0, size=(k, D)), np.ones((k, D))
    )


def _filter_row(k: int, n_samples: int, n_prefix: int, n_hmmlearn: int) -> dict[str, float]:
    rng = np.random.default_rng(k)
    model = _gaussian_model(k, rng)
    X = model.sample(n_samples, random_state=rng)[0]
    filt = OnlineFilter(model)
    filt.update(X[:10])  # compile / warm up

    def one_at_a_time() -> None:
        filt.reset()
        for x in X:
            filt.update(x)

    def chunks_of_10() -> None:
        filt.reset()
        for s in range(0, n_samples, 10):
            filt.update(X[s : s + 10])

    prefix_x = X[:n_prefix]

    def rescore_prefix() -> None:
        for t in range(1, n_prefix + 1):
            model.score(prefix_x[:t])

    row = {
        "k": k,
        "one": _cpu(one_at_a_time) / n_samples,
        "ten": _cpu(chunks_of_10) / n_samples,
        "prefix": _cpu(rescore_prefix, 1) / n_prefix,
        "prefix_last": _cpu(lambda: [model.score(prefix_x) for _ in range(20)]) / 20,
    }
    try:
        from hmmlearn.hmm import GaussianHMM as PeerHMM
    except ImportError:  # a test-only dependency
        row["hmmlearn"] = float("nan")
        return row
    peer = PeerHMM(k, covariance_type="diag", implementation="scaling")
    peer.startprob_, peer.transmat_ = model.startprob_, model.transmat_
    peer.means_, peer.covars_ = model.means_, model.covars_
    w = 50

    def peer_windows() -> None:
        for t in range(w, w + n_hmmlearn):
            peer.score(X[t - w : t])

    row["hmmlearn"] = _cpu(peer_windows, 1) / n_hmmlearn
    return row


def filter_rows(n_samples: int, n_prefix: int, n_hmmlearn: int) -> list[dict[str, float]]:
    return [_filter_row(k, n_samples, n_prefix, n_hmmlearn) for k in (5, 20, 60)]


def _classifier(models: list[HMM]) -> HMMClassifier:
    # parameters are set, not trained: the benchmark measures streaming, not fitting
    clf = HMMClassifier(models[0])
    clf.classes_ = np.array([f"activity{i:02d}" for i in range(len(models))])
    clf.models_ = list(models)
    clf.log_prior_ = np.full(len(models), -np.log(len(models)))
    return clf


def _chain(model: HMM, rng: np.random.Generator) -> HMM:
    k = model.n_states
    model.startprob_ = rng.dirichlet(np.ones(k))
    model.transmat_ = rng.dirichlet(np.full(k, 0.2), size=k) * 0.3 + np.eye(k) * 0.7
    return model


def window_setups(rng: np.random.Generator) -> dict[str, HMMClassifier]:
    n_comp, n_classes = 26, 20
    means = rng.normal(scale=2.0, size=(n_comp, D))
    warm = rng.normal(size=(60, D))
    shared = FrozenEmission(GaussianEmission(means, np.ones((n_comp, D))))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frozen = [
            _chain(HMM(shared, init="keep", n_iter=0).fit(warm), rng) for _ in range(n_classes)
        ]
        memoryless = []
        for _ in range(n_classes):
            model = HMM(shared, init="keep", n_iter=0).fit(warm)
            weights = rng.dirichlet(np.full(n_comp, 0.5))
            model.startprob_, model.transmat_ = weights, np.tile(weights, (n_comp, 1))
            memoryless.append(model)
        tied = []
        for _ in range(n_classes):
            em = TiedMixtureEmission(
                rng.dirichlet(np.full(n_comp, 0.3), size=5), means, np.ones((n_comp, D))
            )
            tied.append(_chain(HMM(FrozenEmission(em), init="keep", n_iter=0).fit(warm), rng))
    return {
        "20 x 26 states, one shared frozen emission": _classifier(frozen),
        "20 x 26 states, one shared frozen emission, stationary chains (ActivityRecognizer "
        'default transitions="stationary")': _classifier(memoryless),
        "20 x 5 states, own tied mixture over 26 Gaussians": _classifier(tied),
    }


def window_rows(n_samples: int) -> list[dict[str, Any]]:
    rng = np.random.default_rng(26)
    X = rng.normal(scale=2.0, size=(n_samples, D))
    rows: list[dict[str, Any]] = []
    for name, clf in window_setups(rng).items():
        wc = WindowClassifier(clf, window=50, hop=10)
        wc.update(X[:60])  # warm up
        for chunk in (10, 1):

            def run(wc: WindowClassifier = wc, chunk: int = chunk) -> None:
                wc.reset()
                for s in range(0, n_samples, chunk):
                    wc.update(X[s : s + chunk])

            cpu = _cpu(run, 1)
            rows.append(
                {
                    "setup": name,
                    "groups": wc.n_groups,
                    "chunk": chunk,
                    "cpu_per_s": cpu / (n_samples / RATE_HZ),
                    "rtf": n_samples / RATE_HZ / cpu,
                }
            )
    return rows


def report(filters: list[dict[str, float]], windows: list[dict[str, Any]], n: int) -> str:
    us = 1e6
    lines = [
        "### Streaming (`benchmarks/online.py`)",
        "",
        f"CPU: {_cpu_features()}. CPU time, one thread, diagonal Gaussians, D = {D}.",
        "",
        "`OnlineFilter.update`, µs per sample (stream of "
        f"{n} samples), against re-scoring the prefix with `score` at every sample and "
        "hmmlearn 'scaling' re-scoring the last 50 samples at every sample:",
        "",
        f"| K | one at a time | chunks of 10 | re-score prefix, mean over t ≤ {n:,} "
        "| re-score prefix, last sample | hmmlearn, window 50 |",
        "|---|---|---|---|---|---|",
    ]
    for r in filters:
        lines.append(
            f"| {r['k']} | {r['one'] * us:.1f} | {r['ten'] * us:.1f} | {r['prefix'] * us:.0f} "
            f"| {r['prefix_last'] * us:.0f} | {r['hmmlearn'] * us:.0f} |"
        )
    lines += [
        "",
        "`WindowClassifier`, window 50, hop 10, 200 Hz stream, real-time factor "
        "(stream duration / CPU time):",
        "",
        "| class models | emission buffers | samples per update | CPU s per stream s "
        "| real-time factor |",
        "|---|---|---|---|---|",
    ]
    for w in windows:
        lines.append(
            f"| {w['setup']} | {w['groups']} | {w['chunk']} | {w['cpu_per_s']:.4f} "
            f"| {w['rtf']:.0f}x |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="shorter streams")
    ap.add_argument("--out", default=None, help="write the markdown table here")
    args = ap.parse_args()
    n = 1000 if args.quick else 2000
    filters = filter_rows(n, n_prefix=n, n_hmmlearn=200 if args.quick else 300)
    windows = window_rows(1000 if args.quick else 3000)
    text = report(filters, windows, n)
    print(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()
