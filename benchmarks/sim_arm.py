"""Benchmark of the cooperative-arm simulator: speed and how hard its data are.

Run ``python -m benchmarks.sim_arm [--users 5 --trials 10 --workers 2 --cache DIR]``.

1. Speed: simulated seconds per wall-clock second of single trials (one process, with contact).
2. Difficulty: a per-frame Gaussian classifier (one full-covariance Gaussian per phase, no
   temporal model) on the 7-D force/torque/translation features of peg-in-hole, scored
   leave-one-user-out and leave-one-trial-out (trial index k of every user held out).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from bayes_intent.features import force_translation
from sim.arm import painting, peg_in_hole, targeting
from sim.arm.datasets import _specs
from sim.arm.episode import simulate_trial


def speed() -> dict[str, float]:
    out = {}
    for name in ("peg_in_hole", "painting", "targeting"):
        rate = 200.0 if name == "targeting" else 100.0
        spec = _specs(name, 1, 1, 11, rate, False)[0]
        t0 = time.perf_counter()
        rec = simulate_trial(spec)
        out[name] = rec.duration / (time.perf_counter() - t0)
    return out


class GaussianFrameClassifier:
    """One multivariate Gaussian per label; predicts the label of highest posterior."""

    def fit(self, x: np.ndarray, y: np.ndarray) -> GaussianFrameClassifier:
        self.classes_ = np.unique(y)
        self.params_ = []
        for c in self.classes_:
            xc = x[y == c]
            cov = np.cov(xc, rowvar=False) + 1e-9 * np.eye(x.shape[1])
            cov += 1e-6 * np.trace(cov) / x.shape[1] * np.eye(x.shape[1])
            self.params_.append(
                (
                    xc.mean(axis=0),
                    np.linalg.inv(cov),
                    np.linalg.slogdet(cov)[1],
                    np.log(len(xc) / len(x)),
                )
            )
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        scores = np.column_stack(
            [
                prior - 0.5 * logdet - 0.5 * np.einsum("ij,jk,ik->i", x - m, prec, x - m)
                for m, prec, logdet, prior in self.params_
            ]
        )
        return self.classes_[np.argmax(scores, axis=1)]


def held_out_accuracy(recs, groups) -> float:
    feats = [force_translation(r) for r in recs]
    labels = [r.labels for r in recs]
    accs = []
    for g in np.unique(groups):
        train = np.flatnonzero(groups != g)
        test = np.flatnonzero(groups == g)
        clf = GaussianFrameClassifier().fit(
            np.vstack([feats[i] for i in train]), np.concatenate([labels[i] for i in train])
        )
        pred = clf.predict(np.vstack([feats[i] for i in test]))
        accs.append(float(np.mean(pred == np.concatenate([labels[i] for i in test]))))
    return float(np.mean(accs))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--users", type=int, default=5)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cache", default=None)
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    args = ap.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    results: dict[str, object] = {"sim_seconds_per_wall_second": speed()}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as ex:
        recs = peg_in_hole(
            args.users, args.trials, args.seed, executor=ex, cache_dir=args.cache, progress=True
        )
        results["painting_default_wall_s"] = _timed(
            lambda: painting(random_state=args.seed, executor=ex, progress=False)
        )
        results["targeting_default_wall_s"] = _timed(
            lambda: targeting(random_state=args.seed, executor=ex, progress=False)
        )
    results["peg_generation_wall_s"] = time.perf_counter() - t0
    durations = np.array([r.duration for r in recs])
    users = np.array([r.meta["user"] for r in recs])
    trials = np.array([r.meta["trial"] for r in recs])
    results["peg_trial_duration_s"] = {
        "min": float(durations.min()),
        "max": float(durations.max()),
        "user_means": [float(durations[users == u].mean()) for u in np.unique(users)],
    }
    results["frame_gaussian_accuracy"] = {
        "leave_one_user_out": held_out_accuracy(recs, users),
        "leave_one_trial_out": held_out_accuracy(recs, trials),
    }
    text = json.dumps(results, indent=2)
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
