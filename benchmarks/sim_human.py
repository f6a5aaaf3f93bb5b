"""How hard are the human data sets? Per-frame Gaussian classifiers without a temporal model.

1. Gesture sequences: per-frame class-conditional Gaussian (QDA) on torso-centred,
   shoulder-width scaled hand/wrist/elbow coordinates and velocities; leave-one-person-out
   frame accuracy.
2. Tele-operation: per-frame Gaussian classifier of the target rail from the frames of the
   first half of each reach; leave-one-operator-out frame accuracy.

Both should stay below 80% and 90% respectively, so that temporal models have work to do.
Run: python benchmarks/sim_human.py [--small] [--jobs N]
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import Executor, ProcessPoolExecutor

import numpy as np
from sklearn.discriminant_analysis import QuadraticDiscriminantAnalysis

from bayes_intent.features.skeleton import skeleton_features
from sim.human import gesture_sequences, teleop_reach


def _qda() -> QuadraticDiscriminantAnalysis:
    return QuadraticDiscriminantAnalysis(reg_param=1e-3)


def gesture_frame_accuracy(
    n_people: int, n_sequences: int, seed: int = 0, executor: Executor | None = None
) -> float:
    recs = gesture_sequences(
        n_people=n_people,
        n_sequences=n_sequences,
        random_state=seed,
        progress=False,
        executor=executor,
    )
    xs = [skeleton_features(r, velocities=True) for r in recs]
    ys = [r.labels for r in recs]
    people = np.array([r.meta["person"] for r in recs])
    correct = total = 0
    for p in np.unique(people):
        tr, te = people != p, people == p
        clf = _qda().fit(
            np.vstack([x for x, m in zip(xs, tr, strict=True) if m]),
            np.concatenate([y for y, m in zip(ys, tr, strict=True) if m]),
        )
        for x, y, m in zip(xs, ys, te, strict=True):
            if m:
                correct += int(np.sum(clf.predict(x) == y))
                total += y.size
    return correct / total


def reach_target_accuracy(n_operators: int, n_days: int, n_trials: int, seed: int = 0) -> float:
    recs = teleop_reach(
        n_operators=n_operators, n_days=n_days, n_trials=n_trials, random_state=seed, progress=False
    )
    xs, ys, ops = [], [], []
    for r in recs:
        t0, t1 = r.meta["reach_start"], r.meta["reach_end"]
        m = (r.time >= t0) & (r.time < t0 + 0.5 * (t1 - t0))
        xs.append(r.data[m])
        ys.append(np.full(int(m.sum()), r.meta["target"]))
        ops.append(r.meta["operator"])
    ops_a = np.array(ops)
    correct = total = 0
    for o in np.unique(ops_a):
        tr = ops_a != o
        clf = _qda().fit(
            np.vstack([x for x, m in zip(xs, tr, strict=True) if m]),
            np.concatenate([y for y, m in zip(ys, tr, strict=True) if m]),
        )
        for x, y, m in zip(xs, ys, tr, strict=True):
            if not m and y.size:
                correct += int(np.sum(clf.predict(x) == y))
                total += y.size
    return correct / total


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--small", action="store_true", help="quick run at small sizes")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes for the data")
    args = ap.parse_args()
    ex = ProcessPoolExecutor(args.jobs) if args.jobs > 1 else None
    t = time.perf_counter()
    g = (
        gesture_frame_accuracy(3, 2, executor=ex)
        if args.small
        else gesture_frame_accuracy(5, 4, executor=ex)
    )
    if ex is not None:
        ex.shutdown()
    tg = time.perf_counter() - t
    t = time.perf_counter()
    rt = reach_target_accuracy(4, 2, 6) if args.small else reach_target_accuracy(6, 3, 12)
    tr = time.perf_counter() - t
    print(f"gesture sequences, per-frame QDA frame accuracy: {g:.3f} ({tg:.1f} s)")
    print(f"reach target from first half of reach, per-frame QDA: {rt:.3f} ({tr:.1f} s)")


if __name__ == "__main__":
    main()
