"""Assembly workflows against Lee & Kim's threshold model (issue: task language).

A worker with a pressure glove and a tracked hand marker moves three bricks, in one of two
workflows (``stack``, ``side_by_side``). One left-right unit per workflow is trained on
positive recordings (HInit/HRest recipe, `bayes_intent.network.train_unit`); the threshold
model copies the states of both. A recording is accepted as the best workflow only if that
workflow's log-likelihood beats the threshold model's. Tested: held-out positives (leave one
of the 4 workers out, or 5 random folds with ``--protocol kfold``), imprecise ones (same
goal, straight carries), differing arrangements (pyramid, diagonal) and random handling. With
the worker protocol every recording of the held-out worker is scored by the models trained
on the other workers only; with k-fold every negative is scored by every fold's models.

Features: the marker position and velocity (smoothed), standardized on the training folds.
The number of states was chosen on a development data set of another seed.

``--protocol published`` follows the published experiment instead: the glove's five
pressures and the marker position, only the relevant (holding) segments of each recording
(`bayes_intent.features.pressure_segments`, joined into one sequence per recording), one
`GMMHMM` of 4 left-right states × 8 mixtures with k-means starts per workflow, and
``HMMClassifier(rejection="threshold", margin="auto")``: the margin is calibrated inside
`fit` on the training workers' positives only, one training worker held out at a time
(``groups=`` the workers, so 95 % of a *new* worker's positives should pass), leave one
worker out as above. Development seeds 1, 5 and 6 (where the protocol
was tried and diagnosed); test seeds, each chosen before its run and run once: 2027, 6271,
then `TEST_SEED` (7919) for both protocols and both calibrations.

Run ``python -m benchmarks.assembly`` (under a minute; the published protocol about as long
by worker, 3 minutes with ``--calibration sequence``, on 2 loaded cores).
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent.data import Recording
from bayes_intent.features import pressure_segments
from bayes_intent.hmm import GMMHMM, kernels
from bayes_intent.network import ThresholdModel, reject_by_threshold, train_unit
from bayes_intent.network.units import UnitHMM
from bayes_intent.recognize import HMMClassifier

WORKFLOWS = ("stack", "side_by_side")
CACHE = Path(__file__).resolve().parent / "results" / "cache"
PUBLISHED = {"stack": 0.75, "side_by_side": 0.70}
# Test seeds are used once each (2027 and 6271 are burnt: 6271 ran the published protocol
# before `groups=` calibration); this one was written here before its run.
TEST_SEED = 7919


def _smooth(x: np.ndarray, width: int = 5) -> np.ndarray:
    k = np.ones(width) / width
    xp = np.pad(x, ((width // 2, width // 2), (0, 0)), mode="edge")
    return np.stack([np.convolve(xp[:, j], k, mode="valid") for j in range(x.shape[1])], 1)


def assembly_features(rec: Recording) -> np.ndarray:
    """Smoothed marker position and its velocity, shape (n_samples, 6)."""
    m = _smooth(rec.data[:, [rec.channels.index(f"marker_{a}") for a in "xyz"]])
    return np.concatenate([m, np.gradient(m, rec.time, axis=0)], 1)


def published_features(rec: Recording) -> np.ndarray:
    """The relevant (holding) segments' pressures and marker position, joined, shape (n, 8)."""
    segments, _ = pressure_segments(rec)
    return np.concatenate(segments)


def unit_log_likelihood(unit: UnitHMM, X: np.ndarray) -> float:
    """Forward log-likelihood of a whole recording under a unit (it must end by exiting)."""
    ls, lt, le = unit.log_params()
    ll = np.ascontiguousarray(unit.emission.log_likelihood(X))
    return float(kernels.score(ls, lt, le, ll, np.array([0, X.shape[0]], dtype=np.int64))[0])


def run(
    seed: int = 0,
    n_states: int = 48,
    n_folds: int = 5,
    protocol: str = "worker",
    cache_dir: Path | None = CACHE,
    calibration: str = "worker",
) -> list[dict[str, Any]]:
    """Cross-validated scores of every test recording.

    ``protocol="worker"`` leaves one worker out (the models never saw the tested worker's
    positives); ``"kfold"`` splits the positives into ``n_folds`` random folds.

    Returns
    -------
    list of dict
        Per scored recording: ``workflow``, ``kind``, ``fold``, the best class and its
        log-likelihood, the threshold log-likelihood and the decision.
    """
    from sim.human import assembly

    recs = assembly(random_state=seed, progress=False, cache_dir=cache_dir)
    if protocol == "published":
        return run_published(recs, calibration)
    X = [assembly_features(r) for r in recs]
    wf = np.array([r.meta["workflow"] for r in recs])
    kind = np.array([r.meta["kind"] for r in recs])
    pos, neg = np.flatnonzero(kind == "positive"), np.flatnonzero(kind != "positive")
    if protocol == "worker":
        user = np.array([r.meta["user"] for r in recs])
        folds = [pos[user[pos] == u] for u in sorted(set(user[pos]))]
        negs = [neg[user[neg] == u] for u in sorted(set(user[pos]))]
    elif protocol == "kfold":
        folds = np.array_split(np.random.default_rng(seed).permutation(pos), n_folds)
        negs = [neg] * len(folds)
    else:
        raise ValueError(f"`protocol` must be 'worker', 'kfold' or 'published'; got {protocol!r}")
    rows: list[dict[str, Any]] = []
    for k, test_pos in enumerate(folds):
        tr = np.setdiff1d(pos, test_pos)
        cat = np.concatenate([X[i] for i in tr])
        mu, sd = cat.mean(0), cat.std(0) + 1e-9
        units = [
            train_unit(w, [(X[i] - mu) / sd for i in tr if wf[i] == w], n_states, random_state=k)
            for w in WORKFLOWS
        ]
        thr = ThresholdModel(units)
        for i in np.concatenate([test_pos, negs[k]]):
            Z = (X[i] - mu) / sd
            ll = np.array([[unit_log_likelihood(u, Z) for u in units]])
            t_ll = thr.score_sequences([Z])
            best = int(np.argmax(ll[0]))
            rejected = bool(reject_by_threshold(ll, t_ll)[0])
            rows.append(
                {
                    "index": int(i),
                    "workflow": str(wf[i]),
                    "kind": str(kind[i]),
                    "fold": k,
                    "best": WORKFLOWS[best],
                    "log_lik": float(ll[0, best]),
                    "threshold": float(t_ll[0]),
                    "accepted": not rejected,
                    "frames": int(X[i].shape[0]),
                }
            )
    return rows


def run_published(recs: list[Recording], calibration: str = "worker") -> list[dict[str, Any]]:
    """Leave one worker out under the published protocol (see the module notes).

    ``calibration="worker"`` calibrates the margin holding one training worker out at a
    time (``HMMClassifier.fit(..., groups=workers)``), ``"sequence"`` one training
    sequence at a time (no ``groups``).

    Returns
    -------
    list of dict
        As `run`, with the calibrated ``margin`` of the fold and the number of training
        positives the fit warned about (``weak``, 0 without a warning) and the warning's
        diagnosis (``why``: "shared frames", "lack states", "few sequences" or "").
    """
    from bayes_intent.exceptions import CalibrationWarning

    X = [published_features(r) for r in recs]
    wf = np.array([r.meta["workflow"] for r in recs])
    kind = np.array([r.meta["kind"] for r in recs])
    user = np.array([r.meta["user"] for r in recs])
    pos = np.flatnonzero(kind == "positive")
    rows: list[dict[str, Any]] = []
    for k, u in enumerate(sorted(set(user[pos]))):
        tr = pos[user[pos] != u]
        cat = np.concatenate([X[i] for i in tr])
        mu, sd = cat.mean(0), cat.std(0) + 1e-9
        clf = HMMClassifier(
            GMMHMM(4, n_mix=8, topology="left-right", init="kmeans", random_state=k),
            rejection="threshold",
            margin="auto",
        )
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CalibrationWarning)
            clf.fit(
                [(X[i] - mu) / sd for i in tr],
                wf[tr],
                groups=user[tr] if calibration == "worker" else None,
            )
        weak = (
            int(np.sum(~(clf.calibration_gaps_ > 0)))
            if any(issubclass(w.category, CalibrationWarning) for w in caught)
            else 0
        )
        # the warning's diagnosis (`HMMClassifier`): the threshold model wins with the other
        # workflow's states ("shared"), or returns to states a workflow model passes once
        said = " ".join(str(w.message) for w in caught)
        why = (
            "shared frames"
            if "classes differ" in said
            else "lack states"
            if "lack states" in said
            else "few sequences"
            if "add training sequences" in said
            else ""
        )
        test = np.flatnonzero(user == u)
        Z = [(X[i] - mu) / sd for i in test]
        ll = clf.log_likelihoods(Z)
        t_ll = clf.threshold_.score_sequences(Z)
        rejected = clf.rejected(Z)
        for j, i in enumerate(test):
            best = int(np.argmax(ll[j]))
            rows.append(
                {
                    "index": int(i),
                    "workflow": str(wf[i]),
                    "kind": str(kind[i]),
                    "fold": k,
                    "best": str(clf.classes_[best]),
                    "log_lik": float(ll[j, best]),
                    "threshold": float(t_ll[j]),
                    "margin": float(clf.margin_),
                    "weak": weak,
                    "why": why,
                    "accepted": not bool(rejected[j]),
                    "frames": int(X[i].shape[0]),
                }
            )
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    """The published table's layout (per class: model and threshold log-likelihood, accepted)
    and the recognition rates beside the published ones."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["kind"], r["workflow"]), []).append(r)
    order = ["positive", "imprecise", "differing", "random"]
    lines = [
        "Log-likelihoods against the threshold model (means over the scored recordings)",
        "",
        "| sample class | workflow | n | best model log-lik | threshold log-lik | "
        "margin min / mean | accepted |",
        "|---|---|---|---|---|---|---|",
    ]
    for (kd, w), rr in sorted(groups.items(), key=lambda kv: (order.index(kv[0][0]), kv[0][1])):
        m = np.array([r["log_lik"] - r["threshold"] for r in rr])
        lines.append(
            f"| {kd} | {w} | {len(rr)} | {np.mean([r['log_lik'] for r in rr]):.1f} | "
            f"{np.mean([r['threshold'] for r in rr]):.1f} | {m.min():.1f} / {m.mean():.1f} | "
            f"{100 * np.mean([r['accepted'] for r in rr]):.1f} % |"
        )
    lines += [
        "",
        "| workflow | recognized (accepted as the right workflow) | published |",
        "|---|---|---|",
    ]
    for w in WORKFLOWS:
        rr = groups.get(("positive", w), [])
        rate = np.mean([r["accepted"] and r["best"] == w for r in rr]) if rr else np.nan
        lines.append(f"| {w} | {100 * rate:.1f} % | {100 * PUBLISHED[w]:.0f} % |")
    pos = [r for r in rows if r["kind"] == "positive"]
    dif = [r for r in rows if r["kind"] == "differing"]
    imp = [r for r in rows if r["kind"] == "imprecise"]
    rnd = [r for r in rows if r["kind"] == "random"]
    right = np.mean([r["best"] == r["workflow"] for r in rows if r["kind"] == "positive"])
    lines += [
        "",
        f"Positives whose best workflow model is right (no rejection): {100 * right:.1f} %.",
        "",
        f"Positives accepted: {100 * np.mean([r['accepted'] for r in pos]):.1f} % "
        "(target >= 90 %); "
        f"differing workflows rejected: {100 * np.mean([not r['accepted'] for r in dif]):.1f} % "
        f"(target >= 90 %); imprecise rejected: "
        f"{100 * np.mean([not r['accepted'] for r in imp]):.1f} %; random rejected: "
        f"{100 * np.mean([not r['accepted'] for r in rnd]):.1f} %.",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--states", type=int, default=48)
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--protocol", choices=("worker", "kfold", "published"), default="worker")
    ap.add_argument(
        "--calibration",
        choices=("worker", "sequence"),
        default="worker",
        help="published protocol: hold one training worker or one sequence out for the margin",
    )
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()
    print(f"protocol: {args.protocol}, calibration: {args.calibration}\n")
    rows = run(args.seed, args.states, args.folds, args.protocol, calibration=args.calibration)
    print(table(rows))
    if args.protocol == "published":
        for k in sorted({r["fold"] for r in rows}):
            r = next(r for r in rows if r["fold"] == k)
            why = f" ({r['why']})" if r["why"] else ""
            print(f"fold {k}: margin_ {r['margin']:.1f}, warned about {r['weak']} positives{why}")
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
