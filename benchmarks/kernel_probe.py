"""Quick probe: bayes_intent HMM kernels vs hmmlearn's compiled kernels (``hmmlearn._hmmc``).

Times score, Viterbi and posteriors (+ expected counts) for K in {5, 20, 60} on
T = 10,000 rows as 20 x 500 and on 1 x 200,000 rows, single-threaded.  hmmlearn's
kernels take probabilities for the "scaling" variant, so its emission exponentials
(``np.exp(log_lik)``, which hmmlearn itself computes) are reported separately and
included in the "+exp" ratios.  Both the median wall time and the minimum CPU time
of the repeats are printed (the CPU time is robust on a shared machine).

``--trained`` uses transition matrices like those EM produces on separated data: half of
the off-diagonal entries exactly 0 and a quarter tiny (1e-45 down to subnormal), the
regime of every fit after its first iterations.

Usage::

    OPENBLAS_NUM_THREADS=1 python -m benchmarks.kernel_probe [--quick] [--trained]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from bayes_intent.hmm import kernels as bk  # noqa: E402


def _timeit(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    walls, cpus = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.thread_time()
        fn()
        cpus.append(time.thread_time() - c0)
        walls.append(time.perf_counter() - w0)
    return float(np.median(walls)), float(np.min(cpus))


def _hmmlearn_fns(pi, a, ll, segs):  # noqa: ANN001, ANN202
    from hmmlearn import _hmmc

    def exp_only() -> None:
        np.exp(ll)

    def score_scaling() -> None:
        fp = np.exp(ll)
        for s in segs:
            _hmmc.forward_scaling(pi, a, fp[s])

    def score_log() -> None:
        for s in segs:
            _hmmc.forward_log(pi, a, ll[s])

    def viterbi() -> None:
        for s in segs:
            _hmmc.viterbi(pi, a, ll[s])

    def post_scaling() -> None:
        fp = np.exp(ll)
        for s in segs:
            _, fw, sc = _hmmc.forward_scaling(pi, a, fp[s])
            bw = _hmmc.backward_scaling(pi, a, fp[s], sc)
            g = fw * bw
            g /= g.sum(axis=1, keepdims=True)
            _hmmc.compute_scaling_xi_sum(fw, a, bw, fp[s])

    def post_log() -> None:
        for s in segs:
            _, fw = _hmmc.forward_log(pi, a, ll[s])
            bw = _hmmc.backward_log(pi, a, ll[s])
            g = fw + bw
            g -= np.logaddexp.reduce(g, axis=1, keepdims=True)
            np.exp(g)
            _hmmc.compute_log_xi_sum(fw, a, bw, ll[s])

    return {
        "exp": exp_only,
        "score_scaling": score_scaling,
        "score_log": score_log,
        "viterbi": viterbi,
        "post_scaling": post_scaling,
        "post_log": post_log,
    }


def _trained_transmat(rng: np.random.Generator, k: int) -> np.ndarray:
    """Sticky rows; off-diagonal entries: 1/2 exactly 0, 1/4 tiny (1e-45 ... 1e-310)."""
    a = rng.dirichlet(np.ones(k), k) * 0.2 + 0.8 * np.eye(k)
    u = rng.random((k, k))
    np.fill_diagonal(u, 1.0)
    a[u < 0.5] = 0.0
    tiny = (u >= 0.5) & (u < 0.75)
    a[tiny] = 10.0 ** -rng.uniform(45, 310, size=int(tiny.sum()))
    return a / a.sum(axis=1, keepdims=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--no-log", action="store_true", help="skip hmmlearn's slow log kernels")
    parser.add_argument(
        "--trained", action="store_true", help="sparse transitions with tiny entries, as after EM"
    )
    parser.add_argument("--k", type=int, nargs="*", default=[5, 20, 60], help="numbers of states")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(
        f"{'K':>3} {'shape':>9} {'op':>10} {'ours ms':>9} {'hl-scal':>9} {'ratio':>6} "
        f"{'+exp':>6} {'hl-log':>9} {'ratio':>6} {'GF/s':>6}   (CPU-time minima; wall medians)"
    )
    for k in args.k:
        a = _trained_transmat(rng, k) if args.trained else rng.dirichlet(np.ones(k), k)
        pi = rng.dirichlet(np.ones(k))
        with np.errstate(divide="ignore"):
            lpi, la, lend = np.log(pi), np.log(a), np.zeros(k)
        for nseq, t in ((20, 500), (1, 200_000)):
            n = nseq * t
            ll = rng.normal(size=(n, k)) * 3.0
            bounds = np.arange(0, n + 1, t, dtype=np.int64)
            segs = [slice(int(bounds[i]), int(bounds[i + 1])) for i in range(nseq)]
            hl = _hmmlearn_fns(pi, a, ll, segs)
            reps = 3 if args.quick else (5 if n > 50_000 else 9)
            reps_log = 1 if n > 50_000 else 3
            call = (lpi, la, lend, ll, bounds)
            ours = {
                "score": lambda c=call: bk.score(*c),
                "viterbi": lambda c=call: bk.viterbi(*c),
                "posteriors": lambda c=call: bk.posteriors(*c),
            }
            peers = {
                "score": ("score_scaling", "score_log"),
                "viterbi": ("viterbi", None),
                "posteriors": ("post_scaling", "post_log"),
            }
            for fn in ours.values():
                fn()  # compile / warm
            _, t_exp = _timeit(hl["exp"], reps)
            for op, fn in ours.items():
                w_ours, c_ours = _timeit(fn, reps)
                scal_name, log_name = peers[op]
                w_hl, c_hl = _timeit(hl[scal_name], reps)
                if op == "viterbi":
                    c_hl_noexp = c_hl
                else:
                    c_hl_noexp = max(c_hl - t_exp, 1e-9)
                if log_name and not args.no_log:
                    _, c_log = _timeit(hl[log_name], reps_log)
                    log_txt = f"{c_log * 1e3:9.2f} {c_log / c_ours:6.1f}"
                else:
                    log_txt = f"{'-':>9} {'-':>6}"
                flops = 2.0 * n * k * k * (3 if op == "posteriors" else 1)
                print(
                    f"{k:3d} {nseq:>3d}x{t:<5d} {op:>10} {c_ours * 1e3:9.3f} "
                    f"{c_hl_noexp * 1e3:9.2f} {c_hl_noexp / c_ours:6.1f} {c_hl / c_ours:6.1f} "
                    f"{log_txt} {flops / c_ours / 1e9:6.1f}   (wall {w_ours * 1e3:.3f} vs "
                    f"{w_hl * 1e3:.2f})",
                    flush=True,
                )


if __name__ == "__main__":
    main()
