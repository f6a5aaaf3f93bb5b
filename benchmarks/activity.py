"""Gesteme-free activity recognition on simulated brain-phantom targeting (issue: online).

The second published system: what the 6-D tool-tip position and force do over a short lag
(by default the recognizer's log speed, log force change and log force over 10 frames; as
published, the increments), one Gaussian mixture over all activities with its size chosen
by minimum message length, and one HMM per activity whose states are the frozen mixture
components. Trained on the expert's single-activity trials (`sim.arm.targeting_expert`),
tested on the protocol trials of simulated users (`sim.arm.targeting`: IDLE, WANDERING,
POINTING, IDLE, POINTING, WANDERING, IDLE), every frame labelled causally from windows of
50 increments every 10 (0.25 s / 50 ms at 200 Hz).

Reported beside the paper: components found (26), per-user sample accuracy
(0.892-0.913), the row-normalized confusion matrix (diagonal 0.88 / 0.87 / 0.94 for IDLE /
WANDERING / POINTING) and the median reaction time (about 300 ms; `reaction_times` with
its default stability of 20 frames). Targets: mean per-user accuracy >= 0.89, no user
below 0.85, median reaction time <= 300 ms.

Settings are the recognizer's defaults; nothing is tuned on the tested users (``--seed``
6007 is the test seed, written here before any result on it was seen; seeds 0, 2026, 4711
and 8191, the earlier test seeds, have been looked at and are no longer tests; the users of
seeds 1, 2 and 3 are development data). ``--quick``
trains on 3 expert trials per activity with ``--max-components 30`` and tests 2 users x 1
trial; the full run uses the 30 expert trials per activity and 5 users x 3 trials
(``--expert-trials`` overrides the training size). Trials are simulated once and cached
under ``--cache``. The same fitted models are also run with adaptive windows
(``ActivityRecognizer(window="adaptive")``, see `recognize_stream`).

``--train users`` is the second protocol: train on the protocol trials of the development
seeds' users (seeds 1-3, 11 users x trial 0) instead of the expert, and test the same users.

Run ``python -m benchmarks.activity --quick``.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent.evaluation import confusion_matrix, reaction_times, sample_accuracy
from bayes_intent.exceptions import ConvergenceWarning
from bayes_intent.recognize import ActivityRecognizer
from sim.arm import targeting, targeting_expert

ACTIVITIES = ("IDLE", "WANDERING", "POINTING")
DEV_SEEDS = {1: 5, 2: 3, 3: 3}
"""Development seeds of `sim.arm.targeting` and their user counts (trial 0 each)."""
PAPER = {
    "components": 26,
    "accuracy": (0.892, 0.913),
    "confusion_diagonal": {"IDLE": 0.88, "WANDERING": 0.87, "POINTING": 0.94},
    "reaction_s": 0.3,
}


def recognize_stream(
    recognizer: ActivityRecognizer, recording: Any, adaptive: bool = False
) -> np.ndarray:
    """Frame labels of one test recording, fixed windows or adaptive ones.

    The adaptive variant is the same fitted recognizer with ``window="adaptive"`` (its
    defaults: from 20 increments, doubling up to 200, until the winner leads by 5 nats);
    `ActivityRecognizer.predict` runs the recording through the recognizer's own
    `WindowClassifier` either way, as `ActivityRecognizer.stream` would live.
    """
    if not adaptive:
        return recognizer.predict(recording)
    return copy.copy(recognizer).set_params(window="adaptive").predict(recording)


def _scores(test: list[Any], preds: list[np.ndarray]) -> dict[str, Any]:
    """Per-user accuracy, row-normalized confusion and reaction times of one variant."""
    truth = [r.labels for r in test]
    users = sorted({int(r.meta["user"]) for r in test})
    per_user = {
        u: sample_accuracy(
            [t for t, r in zip(truth, test, strict=True) if r.meta["user"] == u],
            [p for p, r in zip(preds, test, strict=True) if r.meta["user"] == u],
        )
        for u in users
    }
    counts, names = confusion_matrix(truth, preds, labels=list(ACTIVITIES))
    rows = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
    rt = reaction_times(truth, preds, rate=float(test[0].rate))
    return {
        "per_user_accuracy": per_user,
        "mean_user_accuracy": float(np.mean(list(per_user.values()))),
        "confusion": {"labels": names, "rows": rows.round(3).tolist()},
        "reaction": {"median_s": rt.median, "n_changes": rt.n_changes, "missed": rt.missed},
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    cache = Path(args.cache)
    n_expert, n_users, n_trials = (3, 2, 1) if args.quick else (30, 5, 3)
    if args.expert_trials is not None:
        n_expert = args.expert_trials
    t0 = time.perf_counter()
    if args.train == "expert":
        train = targeting_expert(n_trials=n_expert, random_state=0, cache_dir=cache, progress=False)
    else:
        # the second protocol: other simulated users' protocol trials (trial 0 of the
        # development seeds' users), never the tested seed
        if args.seed in DEV_SEEDS:
            raise SystemExit(f"--seed {args.seed} is a development seed used for training")
        train = [
            r
            for seed, n in DEV_SEEDS.items()
            for r in targeting(n, 1, random_state=seed, cache_dir=cache, progress=False)
        ]
    test = targeting(n_users, n_trials, random_state=args.seed, cache_dir=cache, progress=False)
    t_sim = time.perf_counter() - t0

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        rec = ActivityRecognizer(max_components=args.max_components, random_state=0)
        rec.fit(train)
    t_fit = time.perf_counter() - t0

    t0 = time.perf_counter()
    fixed = _scores(test, [recognize_stream(rec, r) for r in test])
    t_pred = time.perf_counter() - t0
    adaptive = _scores(test, [recognize_stream(rec, r, adaptive=True) for r in test])
    return {
        "sizes": {
            "training": args.train,
            "expert_trials_per_activity": n_expert if args.train == "expert" else 0,
            "training_frames": int(sum(r.n_samples for r in train)),
            "users": n_users,
            "trials_per_user": n_trials,
            "test_frames": int(sum(r.n_samples for r in test)),
            "seed": args.seed,
            "max_components": args.max_components,
        },
        "components": rec.n_components_,
        **fixed,
        "adaptive": adaptive,
        "seconds": {"simulate": t_sim, "fit": t_fit, "predict": t_pred},
    }


def report(res: dict[str, Any]) -> str:
    lines = [
        "| quantity | this run | paper |",
        "|---|---|---|",
        f"| mixture components | {res['components']} | {PAPER['components']} |",
    ]
    for u, acc in res["per_user_accuracy"].items():
        lines.append(f"| sample accuracy, user {u} | {acc:.3f} | 0.892-0.913 |")
    lines.append(f"| mean per-user accuracy | {res['mean_user_accuracy']:.3f} | (target >= 0.89) |")
    conf = res["confusion"]
    for i, name in enumerate(conf["labels"]):
        paper = PAPER["confusion_diagonal"][name]
        row = " / ".join(f"{v:.2f}" for v in conf["rows"][i])
        lines.append(f"| confusion row {name} ({' / '.join(conf['labels'])}) | {row} | {paper} |")
    med = res["reaction"]["median_s"]
    med_text = "none recognized" if med is None else f"{1000 * med:.0f} ms"
    lines.append(
        f"| median reaction time | {med_text} ({res['reaction']['missed']} of "
        f"{res['reaction']['n_changes']} changes missed) | ~300 ms |"
    )
    if "adaptive" not in res:
        return "\n".join(lines)
    ada = res["adaptive"]
    accs = ", ".join(f"{a:.3f}" for a in ada["per_user_accuracy"].values())
    lines.append(
        f"| adaptive windows: per-user accuracy | {accs} (mean {ada['mean_user_accuracy']:.3f}) "
        "| (future work) |"
    )
    rows = "; ".join(
        f"{n} " + " / ".join(f"{v:.2f}" for v in row)
        for n, row in zip(ada["confusion"]["labels"], ada["confusion"]["rows"], strict=True)
    )
    lines.append(f"| adaptive windows: confusion rows | {rows} | |")
    amed = ada["reaction"]["median_s"]
    amed_text = "none recognized" if amed is None else f"{1000 * amed:.0f} ms"
    lines.append(
        f"| adaptive windows: median reaction time | {amed_text} ({ada['reaction']['missed']} "
        f"of {ada['reaction']['n_changes']} changes missed) | |"
    )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small training and test sets")
    ap.add_argument("--seed", type=int, default=6007, help="seed of the tested users")
    ap.add_argument("--max-components", type=int, default=None)
    ap.add_argument(
        "--expert-trials", type=int, default=None, help="expert trials per activity (training)"
    )
    ap.add_argument(
        "--train",
        choices=("expert", "users"),
        default="expert",
        help="train on the expert (published protocol) or on the development seeds' users",
    )
    ap.add_argument("--cache", default="benchmarks/results/cache")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    args = ap.parse_args(argv)
    if args.max_components is None:
        args.max_components = 30 if args.quick else 50
    res = run(args)
    print(report(res))
    print(json.dumps(res["sizes"]), json.dumps(res["seconds"]))
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
