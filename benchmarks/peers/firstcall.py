"""Time a library's first calls in a fresh process: import, build, first score, first of each op.

    python -m benchmarks.peers.firstcall LIB DATA.npz OUT.json

The suite runs it with an empty numba cache directory (cold) and again with the cache that
run left behind (cached), each in a new interpreter.
"""

from __future__ import annotations

import time

T_START = time.perf_counter()

import importlib  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402

from benchmarks.peers._common import apply_thread_env  # noqa: E402

apply_thread_env()

LIB_IMPORT = {
    "bayes_intent": "bayes_intent.hmm",
    "hmmlearn-log": "hmmlearn.hmm",
    "hmmlearn-scaling": "hmmlearn.hmm",
    "pomegranate": "pomegranate.hmm",
    "dynamax": "dynamax.hidden_markov_model",
}


def main(lib: str, data: str, out_path: str) -> int:
    from benchmarks.peers.worker import MODULES

    out: dict = {"lib": lib}
    t0 = time.perf_counter()
    import numpy as np

    out["numpy_import_s"] = time.perf_counter() - t0
    z = np.load(data)
    X, lengths = z["X"], z["lengths"]
    params = {k[2:]: z[k] for k in z.files if k.startswith("p_")}
    t0 = time.perf_counter()
    importlib.import_module(LIB_IMPORT[lib])
    out["import_s"] = time.perf_counter() - t0
    mod = importlib.import_module(f"benchmarks.peers.{MODULES[lib]}")
    t0 = time.perf_counter()
    adapter = mod.make(lib, params, X, lengths)
    out["build_s"] = time.perf_counter() - t0
    for op in ("score", "viterbi", "posteriors", "em"):
        call = adapter.make_call(op)
        t0 = time.perf_counter()
        call()
        out[f"first_{op}_s"] = time.perf_counter() - t0
        if op == "score":
            out["import_plus_first_score_s"] = (
                out["import_s"] + out["build_s"] + out["first_score_s"]
            )
            out["since_interpreter_s"] = time.perf_counter() - T_START
    with open(out_path, "w") as fh:
        json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2], sys.argv[3]))
