"""Helpers shared by the benchmark workers: timing, resident memory, emission log-likelihoods.

This module is imported by workers running in the peers' own environments (Python 3.11), so
it depends on the standard library and NumPy only.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

# One thread everywhere: BLAS, OpenMP, numba, XLA and torch (torch is set in its adapter).
THREAD_ENV = {
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
    "BAYES_INTENT_NUM_THREADS": "1",
    "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
    "JAX_PLATFORMS": "cpu",
    "JAX_ENABLE_X64": "1",
    "TF_CPP_MIN_LOG_LEVEL": "3",
}

OPS = ("score", "viterbi", "posteriors", "em", "fit20")
FIT_OPS = ("em", "fit20")

MiB = 1024.0 * 1024.0


def _status_kib(field: str) -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return float(line.split()[1])
    return float("nan")


def peak_rss_mib() -> float:
    """Peak resident set size of this process since start or the last `reset_peak_rss`."""
    return _status_kib("VmHWM") / 1024.0


def rss_mib() -> float:
    """Current resident set size of this process."""
    return _status_kib("VmRSS") / 1024.0


def reset_peak_rss() -> bool:
    """Reset VmHWM to the current RSS (Linux >= 4.0); False where the kernel refuses."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def bounds_from_lengths(lengths: np.ndarray) -> np.ndarray:
    """Cumulative offsets, shape (n_seq + 1,), int64."""
    out = np.zeros(len(lengths) + 1, dtype=np.int64)
    np.cumsum(lengths, out=out[1:])
    return out


def diag_gauss_loglik(X: np.ndarray, means: np.ndarray, covars: np.ndarray) -> np.ndarray:
    """Per-state log density, shape (N, K), of diagonal Gaussians (covars are variances)."""
    prec = 1.0 / covars
    const = -0.5 * (X.shape[1] * math.log(2.0 * math.pi) + np.log(covars).sum(axis=1))
    quad = (X**2) @ prec.T - 2.0 * X @ (means * prec).T + (means**2 * prec).sum(axis=1)
    return const - 0.5 * quad


def gmm_loglik(
    X: np.ndarray, weights: np.ndarray, means: np.ndarray, covars: np.ndarray
) -> np.ndarray:
    """Per-state log density, shape (N, K), of diagonal-Gaussian mixtures.

    weights (K, M), means and covars (K, M, D).
    """
    K, M, D = means.shape
    comp = diag_gauss_loglik(X, means.reshape(K * M, D), covars.reshape(K * M, D))
    comp = comp.reshape(len(X), K, M) + np.log(weights)[None]
    mx = comp.max(axis=2, keepdims=True)
    return (mx + np.log(np.exp(comp - mx).sum(axis=2, keepdims=True)))[..., 0]


def emission_loglik(params: dict[str, np.ndarray], X: np.ndarray) -> np.ndarray:
    """Per-state emission log density for either emission kind."""
    if "weights" in params:
        return gmm_loglik(X, params["weights"], params["means"], params["covars"])
    return diag_gauss_loglik(X, params["means"], params["covars"])


def time_op(
    make_call: Callable[[], Callable[[], Any]],
    *,
    min_repeats: int,
    min_total_s: float,
    max_repeats: int,
    warmup: bool,
) -> dict[str, Any]:
    """Time a zero-argument call produced by `make_call` (setup untimed, once per repeat).

    The first call is timed separately (it carries compile and cold-cache costs). When
    `warmup` is False (no JIT in the library) and that first call took over a second, it is
    counted as a repeat as well, so that slow peers do not spend minutes on a warm-up.

    Returns a dict with `first_s`, `times_s`, `median_s`, `min_s` and `result` (the value of
    the last call).
    """
    call = make_call()
    t0 = time.perf_counter()
    result = call()
    first = time.perf_counter() - t0
    times: list[float] = []
    if not warmup and first > 1.0:
        times.append(first)
    total = sum(times)
    while len(times) < min_repeats or (total < min_total_s and len(times) < max_repeats):
        call = make_call()
        t0 = time.perf_counter()
        result = call()
        dt = time.perf_counter() - t0
        times.append(dt)
        total += dt
    return {
        "first_s": first,
        "times_s": times,
        "median_s": float(np.median(times)),
        "min_s": float(np.min(times)),
        "result": result,
    }


def apply_thread_env() -> None:
    """Set the one-thread variables in this process (effective before the libraries load)."""
    for key, value in THREAD_ENV.items():
        os.environ.setdefault(key, value)
