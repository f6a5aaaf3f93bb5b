"""Task-language benchmark: unit HMMs on simulated peg-in-hole trials, and decoding speed.

Per user, leave-one-trial-out: units are trained on the user's other trials (labelled frames,
then embedded re-estimation), and the held-out trial is

* aligned to its true transcript (forced alignment, sample accuracy), and
* recognized through the fully connected ("free") network (sample accuracy, and sequence
  accuracy of the collapsed label sequence),

for 3, 5 and 7 states per unit, for 7 states with the optional short-pause unit, and with the
PLACE, POSITION and REMOVE units trained on simulated painting trials instead (transfer).
Painting trials are recognized the same way. The insertion penalty of each fold ("chosen")
now comes from the library: `TaskRecognizer`'s default ``insertion_penalty="auto"`` picks it
from `bayes_intent.recognize.penalty.PENALTY_GRID` by an inner leave-one-recording-out over
the fold's training trials only (the procedure this benchmark used to run itself: one trial
per recording, the same grid and tie rule), so the tables keep their meaning. With transfer
units the penalty is chosen with the fold's own units, before the transfer units replace
them. The recognition at every fixed penalty of the grid is reported beside it for reference
(a float penalty set on the fitted recognizer). Every table is printed beside the published
figures, with the issue's targets.
Gesture spotting with each filler is measured on synthetic streams.
Decoding speed is measured on a synthetic 10-minute, 100 Hz recording through a 20-unit free
network of 7-state units, with beam pruning off and on.

Run ``python -m benchmarks.task_language --cache DIR`` (DIR caches the simulated trials).

``--protocols exact,pedal`` runs instead both labelling protocols with the library defaults:
the simulator's exact labels, and the published one (units trained and scored on the
operator's pedal labels, ``pedal_pause=True``), each per user (leave one trial out, with
per-user means and standard deviations) and across users (leave one user out). Seeds: the
code path was tried on seed 1 (development, 2 users × 3 trials); the recorded tables use
test seed 2027, chosen before it was run and run once (5 users × 4 trials, no painting),
then, after the free network kept silence out of its loop (chosen on seed 2027, by then a
development seed), fresh test seed 3141, run once the same way. Painting joins them
(3 users x 5 trials, the same two protocols) from test seed 7919 (`PROTOCOL_TEST_SEED`, the
default of ``--protocols``), run once with `TaskRecognizer`'s minimum unit durations
(``--min-duration auto``; chosen on development seed 11, no longer the library default).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from typing import Any

import numpy as np

from bayes_intent.evaluation import (
    leave_one_group_out,
    sample_accuracy,
    sequence_accuracy,
)
from bayes_intent.features import force_translation
from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.network import UnitHMM, compile_network, free_network, label_runs
from bayes_intent.recognize.penalty import PENALTY_GRID
from bayes_intent.recognize.task import TaskRecognizer

# insertion penalties compared: the grid the library's "auto" chooses from
PENALTIES = PENALTY_GRID

PUBLISHED: dict[str, Any] = {
    "alignment_by_states": {3: 87.6, 5: 89.0, 7: 88.9},
    "recognition_by_states": {3: 83.2, 5: 83.9, 7: 84.3},
    "alignment_user_range": (84.95, 91.5),
    "recognition_user_range": (76.17, 89.33),
    "sequence_accuracy": 97.62,
    "painting_recognition": 90.7,
    "transfer_loss": 1.08,
}

# fresh test seed of the labelling protocols, fixed before it was simulated or run (the
# earlier test seeds 2027 and 3141 are spent; development used seeds 1 and 11)
PROTOCOL_TEST_SEED = 7919

TARGETS = {"recognition": 88.0, "alignment": 92.0, "sequence_accuracy": 98.0, "transfer_loss": 1.5}


def _recognizer(settings: dict[str, Any], xs: list, ys: list) -> TaskRecognizer:
    """Units trained on ``xs``; units trained on another task replace their namesakes."""
    settings = dict(settings)
    transfer = settings.pop("transfer_units", None)
    rec = TaskRecognizer(**settings).fit(xs, ys)
    return rec.replace_units(transfer) if transfer else rec


def _fold(
    settings: dict[str, Any],
    penalties: list[float],
    train_x: list,
    train_y: list,
    test_x: list,
    test_y: list,
) -> dict[str, Any]:
    import warnings

    warnings.simplefilter("ignore")
    # the library's insertion_penalty="auto" chooses the penalty on the training trials only
    # (one recording per trial, so its leave-one-recording-out is leave-one-trial-out)
    rec = _recognizer(settings, train_x, train_y)
    chosen = rec.insertion_penalty_
    out: dict[str, Any] = {
        "aligned": [rec.align(x, label_runs(y)[0]) for x, y in zip(test_x, test_y, strict=True)],
        "chosen_penalty": chosen,
    }
    for pen in penalties:
        rec.insertion_penalty = pen
        out[f"recognized_{pen:g}"] = [rec.predict(x) for x in test_x]
    if chosen in penalties:
        out["recognized_chosen"] = out[f"recognized_{chosen:g}"]
    else:
        rec.insertion_penalty = chosen
        out["recognized_chosen"] = [rec.predict(x) for x in test_x]
    return out


def evaluate(
    xs: list[np.ndarray],
    ys: list[np.ndarray],
    users: np.ndarray,
    trials: np.ndarray,
    settings: dict[str, Any],
    executor: Executor | None,
    penalties: tuple[float, ...] = PENALTIES,
) -> dict[str, Any]:
    """Per-user leave-one-trial-out alignment and recognition accuracies.

    Recognition is reported at every fixed penalty of ``penalties`` (for reference: choosing
    among these on the test folds would be optimistic) and at the penalty each fold chose
    from the same grid by an inner leave-one-trial-out over its training trials ("chosen").
    """
    jobs = []
    for u in np.unique(users):
        idx = np.flatnonzero(users == u)
        for tr, te in leave_one_group_out(trials[idx].tolist()):
            tr_i, te_i = idx[tr], idx[te]
            args = (
                settings,
                list(penalties),
                [xs[i] for i in tr_i],
                [ys[i] for i in tr_i],
                [xs[i] for i in te_i],
                [ys[i] for i in te_i],
            )
            jobs.append((u, te_i, args))
    if executor is None:
        outs = [_fold(*a) for _, _, a in jobs]
    else:
        futs = [executor.submit(_fold, *a) for _, _, a in jobs]
        outs = [f.result() for f in futs]
    res: dict[str, Any] = {"chosen_penalties": [float(o["chosen_penalty"]) for o in outs]}
    for name in [f"{pen:g}" for pen in penalties] + ["chosen"]:
        key = f"recognized_{name}"
        per_user: dict[str, dict[str, list]] = {}
        for (u, te_i, _), out in zip(jobs, outs, strict=True):
            d = per_user.setdefault(str(u), {"true": [], "rec": [], "ali": []})
            d["true"].extend(ys[i] for i in te_i)
            d["rec"].extend(out[key])
            d["ali"].extend(out["aligned"])
        users_res = {
            u: {
                "alignment": 100 * sample_accuracy(d["true"], d["ali"]),
                "recognition": 100 * sample_accuracy(d["true"], d["rec"]),
                "sequence_accuracy": 100 * sequence_accuracy(d["true"], d["rec"]),
            }
            for u, d in per_user.items()
        }
        every_true = [t for d in per_user.values() for t in d["true"]]
        every_rec = [t for d in per_user.values() for t in d["rec"]]
        res[f"penalty_{name}"] = {
            "users": users_res,
            "alignment_mean": float(np.mean([v["alignment"] for v in users_res.values()])),
            "recognition_mean": float(np.mean([v["recognition"] for v in users_res.values()])),
            "sequence_accuracy": 100 * sequence_accuracy(every_true, every_rec),
            # Table 1 of the published study: spread over the users (sample SD, ddof=1)
            "alignment_sd": float(np.std([v["alignment"] for v in users_res.values()], ddof=1)),
            "recognition_sd": float(np.std([v["recognition"] for v in users_res.values()], ddof=1)),
            "sequence_accuracy_sd": float(
                np.std([v["sequence_accuracy"] for v in users_res.values()], ddof=1)
            ),
        }
    return res


def evaluate_louo(
    xs: list[np.ndarray],
    ys: list[np.ndarray],
    users: np.ndarray,
    settings: dict[str, Any],
    executor: Executor | None,
) -> dict[str, Any]:
    """Leave one user out: units trained on every other user's trials, the library defaults.

    The case a new user of the robot is in. The insertion penalty is the recognizer's own
    ``"auto"`` choice on the training users' trials (5 interleaved inner folds). Sample
    accuracies are per held-out user, then averaged; sequence accuracy is pooled.
    """
    jobs = [
        (
            settings,
            [0.0],
            [xs[i] for i in tr],
            [ys[i] for i in tr],
            [xs[i] for i in te],
            [ys[i] for i in te],
        )
        for tr, te in leave_one_group_out(users.tolist())
    ]
    names = [str(users[te][0]) for _, te in leave_one_group_out(users.tolist())]
    if executor is None:
        outs = [_fold(*a) for a in jobs]
    else:
        futs = [executor.submit(_fold, *a) for a in jobs]
        outs = [f.result() for f in futs]
    per_user = {
        u: {
            "alignment": 100 * sample_accuracy(a[5], o["aligned"]),
            "recognition": 100 * sample_accuracy(a[5], o["recognized_chosen"]),
            "sequence_accuracy": 100 * sequence_accuracy(a[5], o["recognized_chosen"]),
        }
        for u, a, o in zip(names, jobs, outs, strict=True)
    }
    truth = [t for a in jobs for t in a[5]]
    rec = [r for o in outs for r in o["recognized_chosen"]]
    return {
        "users": per_user,
        "chosen_penalties": [float(o["chosen_penalty"]) for o in outs],
        "alignment_mean": float(np.mean([v["alignment"] for v in per_user.values()])),
        "recognition_mean": float(np.mean([v["recognition"] for v in per_user.values()])),
        "recognition_sd": float(np.std([v["recognition"] for v in per_user.values()], ddof=1)),
        "sequence_accuracy": 100 * sequence_accuracy(truth, rec),
    }


def _sample(units: dict[str, UnitHMM], n_samples: int, rng: np.random.Generator) -> np.ndarray:
    """Frames generated by random units in sequence, ending at a unit exit."""
    names = list(units)
    rows: list[np.ndarray] = []
    total = 0
    while total < n_samples:
        u = units[names[rng.integers(len(names))]]
        states = []
        s = rng.choice(u.n_states, p=u.startprob)
        while True:
            states.append(s)
            p = np.append(u.transmat[s], u.exitprob[s])
            s = rng.choice(u.n_states + 1, p=p)
            if s == u.n_states:
                break
        rows.append(u.emission.sample(np.array(states), rng))
        total += len(states)
    return np.concatenate(rows)


def decode_speed(
    n_units: int = 20, n_states: int = 7, minutes: float = 10.0, beams: tuple = (None, 100.0, 30.0)
) -> dict[str, float]:
    """Seconds to decode a 100 Hz recording sampled from 20 units through their free network."""
    rng = np.random.default_rng(0)
    rate, d = 100.0, 7
    units = {}
    for i in range(n_units):
        em = GaussianEmission(rng.normal(scale=2.0, size=(n_states, d)), np.ones((n_states, d)))
        units[f"U{i}"] = UnitHMM.linear(f"U{i}", em, self_loop=0.9)
    X = _sample(units, int(minutes * 60 * rate), rng)
    net = compile_network(free_network(list(units)), units)
    net.viterbi(X[:200])  # compile the kernel
    out: dict[str, float] = {"recording_s": X.shape[0] / rate, "n_states": float(net.n_emit)}
    t0 = time.perf_counter()
    ll = net.log_likelihood(X)
    out["emission_s"] = time.perf_counter() - t0
    for beam in beams:
        name = "no_beam" if beam is None else f"beam_{beam:g}"
        t0 = time.perf_counter()
        res = net.viterbi_loglik(ll, beam=beam)
        out[f"{name}_decode_s"] = time.perf_counter() - t0
        out[f"{name}_mean_active_states"] = float(res.n_active.mean())
        out[f"{name}_log_prob"] = res.log_prob
        total = out[f"{name}_decode_s"] + out["emission_s"]
        out[f"{name}_realtime_factor"] = out["recording_s"] / total
    return out


def _junk(units: dict[str, UnitHMM], length: int, rng: np.random.Generator) -> np.ndarray:
    """Non-gesture motion: gesture states in random order, and broad noise."""
    states = [(u, k) for u in units.values() for k in range(u.n_states)]
    rows: list[np.ndarray] = []
    total = 0
    while total < length:
        n = int(rng.integers(1, 4))
        if rng.random() < 0.3:
            rows.append(rng.normal(scale=6.0, size=(n, 2)))
        else:
            u, k = states[rng.integers(len(states))]
            rows.append(u.emission.sample(np.full(n, k), rng))
        total += n
    return np.concatenate(rows)[:length]


def _stream(units: dict[str, UnitHMM], rng: np.random.Generator, n_gestures: int = 5):
    xs, labs, events = [], [], []
    names = list(units)
    t = 0
    for _ in range(n_gestures):
        j = _junk(units, int(rng.integers(8, 16)), rng)
        g = names[rng.integers(len(names))]
        x = _sample({g: units[g]}, 1, rng)
        xs += [j, x]
        labs += [np.full(len(j), "__garbage__", dtype=object), np.full(len(x), g, dtype=object)]
        events.append((g, t + len(j), t + len(j) + len(x)))
        t += len(j) + len(x)
    j = _junk(units, 10, rng)
    xs.append(j)
    labs.append(np.full(len(j), "__garbage__", dtype=object))
    return np.concatenate(xs), np.concatenate(labs), events


def spotting(
    n_gestures: int = 4, n_train: int = 10, n_test: int = 40, filler_bias: float = 0.0
) -> dict[str, Any]:
    """Gesture spotting on synthetic streams with each filler (and none)."""
    from bayes_intent.evaluation import spotting_scores
    from bayes_intent.recognize import GestureSpotter

    rng = np.random.default_rng(1)
    units = {}
    for i in range(n_gestures):
        em = GaussianEmission(rng.normal(scale=4.0, size=(4, 2)), np.full((4, 2), 0.4))
        units[f"G{i}"] = UnitHMM.linear(f"G{i}", em, self_loop=0.7)
    train = [_stream(units, rng) for _ in range(n_train)]
    test = [_stream(units, rng) for _ in range(n_test)]
    out: dict[str, Any] = {}
    for garbage in ("threshold", "gmm", "hmm", None):
        sp = GestureSpotter(4, garbage=garbage, filler_bias=filler_bias, random_state=0)
        sp.fit([x for x, _, _ in train], [lab for _, lab, _ in train])
        hyps = [sp.spot(x) for x, _, _ in test]
        sc = spotting_scores([ev for _, _, ev in test], hyps)
        truth = [[e[0] for e in ev] for _, _, ev in test]
        order = np.mean([[h.label for h in hy] == t for hy, t in zip(hyps, truth, strict=True)])
        out[str(garbage)] = {
            "precision": sc.precision,
            "recall": sc.recall,
            "start_error_frames": sc.start_error,
            "end_error_frames": sc.end_error,
            "correct_order": float(order),
        }
    return out


def _table(header: list[str], rows: list[list[str]]) -> None:
    """Print a Markdown table."""
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print()


def _penalties(res: dict[str, Any]) -> str:
    """How often each insertion penalty was chosen, e.g. ``-200 ×31, -400 ×19``."""
    vals, counts = np.unique(res["chosen_penalties"], return_counts=True)
    order = np.argsort(-counts, kind="stable")
    return ", ".join(f"{vals[i]:g} ×{counts[i]}" for i in order)


def report(results: dict[str, Any]) -> None:
    """Print every task-language table beside the published figures."""
    pub = PUBLISHED
    main = results["7_states"]
    ch = main["penalty_chosen"]
    lo, hi = pub["alignment_user_range"]
    rlo, rhi = pub["recognition_user_range"]
    print("\nPer user, 7 states, insertion penalty chosen per fold on the training trials:\n")
    rows = [
        [
            f"user {u}",
            f"{v['alignment']:.2f} %",
            f"{v['recognition']:.2f} %",
            f"{v['sequence_accuracy']:.0f} %",
        ]
        for u, v in ch["users"].items()
    ]
    rows.append(
        [
            "mean",
            f"**{ch['alignment_mean']:.2f} %**",
            f"**{ch['recognition_mean']:.2f} %**",
            f"**{ch['sequence_accuracy']:.0f} %**",
        ]
    )
    rows.append(["published (per-user means)", f"{lo}–{hi} %", f"{rlo}–{rhi} %", "97.62 %"])
    _table(["user", "alignment", "recognition", "sequence accuracy"], rows)
    print(f"chosen penalties: {_penalties(main)}\n")

    print("States per unit (recognition at the chosen penalty; at 0 without one):\n")
    rows = []
    for s in (3, 5, 7):
        if f"{s}_states" not in results:
            continue
        r = results[f"{s}_states"]
        rows.append(
            [
                f"{s} states",
                f"{r['penalty_chosen']['alignment_mean']:.2f} %",
                f"{pub['alignment_by_states'][s]} %",
                f"{r['penalty_chosen']['recognition_mean']:.2f} %",
                f"{r['penalty_0']['recognition_mean']:.2f} %",
                f"{pub['recognition_by_states'][s]} %",
                f"{r['penalty_chosen']['sequence_accuracy']:.0f} %",
                _penalties(r),
            ]
        )
    _table(
        [
            "units",
            "alignment",
            "published",
            "recognition",
            "recognition, penalty 0",
            "published",
            "sequence accuracy",
            "chosen penalties",
        ],
        rows,
    )

    print("Sequence accuracy and recognition, 7 states, by insertion penalty:\n")
    rows = [
        [
            f"fixed {pen:g}",
            f"{main[f'penalty_{pen:g}']['recognition_mean']:.2f} %",
            f"{main[f'penalty_{pen:g}']['sequence_accuracy']:.0f} %",
        ]
        for pen in PENALTIES
    ]
    rows.append(
        [
            "**chosen per fold**",
            f"**{ch['recognition_mean']:.2f} %**",
            f"**{ch['sequence_accuracy']:.0f} %**",
        ]
    )
    rows.append(["published", "84.3 %", "97.62 %"])
    _table(["insertion penalty", "recognition", "sequence accuracy"], rows)

    if "7_states_short_pause" in results:
        print("Short pause (7 states, chosen penalty):\n")
        rows = []
        for name, label in (("7_states", "without"), ("7_states_short_pause", "with")):
            r = results[name]
            c = r["penalty_chosen"]
            rows.append(
                [
                    label,
                    f"{c['alignment_mean']:.2f} %",
                    f"{c['recognition_mean']:.2f} %",
                    f"{r['penalty_0']['recognition_mean']:.2f} %",
                    f"{c['sequence_accuracy']:.0f} %",
                    _penalties(r),
                ]
            )
        _table(
            [
                "short pause",
                "alignment",
                "recognition",
                "recognition, penalty 0",
                "sequence accuracy",
                "chosen penalties",
            ],
            rows,
        )

    if "painting" in results:
        r = results["painting"]
        c = r["penalty_chosen"]
        print("Painting (7 states, leave one trial out per user, chosen penalty):\n")
        _table(
            [
                "task",
                "alignment",
                "recognition",
                "recognition, penalty 0",
                "sequence accuracy",
                "published recognition",
                "chosen penalties",
            ],
            [
                [
                    "painting",
                    f"{c['alignment_mean']:.2f} %",
                    f"{c['recognition_mean']:.2f} %",
                    f"{r['penalty_0']['recognition_mean']:.2f} %",
                    f"{c['sequence_accuracy']:.0f} %",
                    f"≈ {pub['painting_recognition']} %",
                    _penalties(r),
                ]
            ],
        )

    if "7_states_transfer" in results:
        t = results["7_states_transfer"]
        print("Transfer: PLACE/POSITION/REMOVE trained on painting, decoding peg-in-hole:\n")
        rows = []
        for key, label in (("penalty_chosen", "chosen per fold"), ("penalty_0", "fixed 0")):
            loss = main[key]["recognition_mean"] - t[key]["recognition_mean"]
            rows.append(
                [
                    label,
                    f"{main[key]['recognition_mean']:.2f} %",
                    f"{t[key]['recognition_mean']:.2f} %",
                    f"{loss:.2f}",
                    f"{t[key]['sequence_accuracy']:.0f} %",
                ]
            )
        rows.append(["published", "", "", f"{pub['transfer_loss']}", ""])
        _table(
            [
                "insertion penalty",
                "own units",
                "painting units",
                "loss (points)",
                "sequence accuracy, painting units",
            ],
            rows,
        )

    print("Targets (7 states, no short pause, penalty chosen per fold):\n")
    rows = [
        [
            "recognition",
            f"≥ {TARGETS['recognition']} %",
            f"{ch['recognition_mean']:.2f} %",
            ch["recognition_mean"] >= TARGETS["recognition"],
        ],
        [
            "alignment",
            f"≥ {TARGETS['alignment']} %",
            f"{ch['alignment_mean']:.2f} %",
            ch["alignment_mean"] >= TARGETS["alignment"],
        ],
        [
            "sequence accuracy",
            f"≥ {TARGETS['sequence_accuracy']} %",
            f"{ch['sequence_accuracy']:.0f} %",
            ch["sequence_accuracy"] >= TARGETS["sequence_accuracy"],
        ],
    ]
    if "transfer_loss_chosen" in results:
        loss = results["transfer_loss_chosen"]
        rows.append(
            [
                "transfer loss",
                f"≤ {TARGETS['transfer_loss']} points",
                f"{loss:.2f}",
                loss <= TARGETS["transfer_loss"],
            ]
        )
    _table(
        ["target", "required", "measured", "met"],
        [[a, b, c, "yes" if ok else "**no**"] for a, b, c, ok in rows],
    )


def _features(recs: list, labels: str = "labels") -> tuple[list, list, np.ndarray, np.ndarray, int]:
    """Features, the frame labels of the ``labels`` stream ("labels" or "operator_labels")."""
    return (
        [force_translation(r) for r in recs],
        [np.asarray(getattr(r, labels)).astype(str) for r in recs],
        np.array([r.meta["user"] for r in recs]),
        np.array([r.meta["trial"] for r in recs]),
        len(recs),
    )


PROTOCOL_NOTES = {
    "exact": "simulator's exact labels, no pedal pause",
    "pedal": "operator's pedal labels (training and scoring), pedal_pause=True",
}


def run_protocols(args: Any, executor: Executor | None) -> dict[str, Any]:
    """Both labelling protocols, per user (leave one trial out) and across users (leave one
    user out), peg-in-hole and painting, 7 states, every recognizer argument at its default
    (``insertion_penalty="auto"``) but ``random_state``."""
    from sim.arm import painting, peg_in_hole

    k = args.decimate
    settings: dict[str, Any] = {"n_states": 7, "random_state": 0}
    if args.min_duration is not None:
        settings["min_duration"] = (
            args.min_duration if args.min_duration == "auto" else int(args.min_duration)
        )
    out: dict[str, Any] = {"seed": args.seed, "settings": settings}
    for protocol in args.protocols.split(","):
        pedal = protocol == "pedal"
        which = "operator_labels" if pedal else "labels"
        tasks = [("peg_in_hole", peg_in_hole, args.users, args.trials)]
        if not args.no_painting:
            tasks.append(("painting", painting, args.painting_users, args.painting_trials))
        for task, make, n_u, n_t in tasks:
            recs = make(
                n_u,
                n_t,
                args.seed,
                cache_dir=args.cache,
                progress=False,
                pedal_pause=pedal,
                executor=executor,
            )
            xs, ys, users, trials, _ = _features(recs, which)
            xs, ys = [x[::k] for x in xs], [y[::k] for y in ys]
            t0 = time.perf_counter()
            per_user = evaluate(xs, ys, users, trials, settings, executor, penalties=(0.0,))
            louo = evaluate_louo(xs, ys, users, settings, executor)
            wall = time.perf_counter() - t0
            out[f"{protocol}_{task}"] = {"per_user": per_user, "louo": louo, "wall_s": wall}
            c = per_user["penalty_chosen"]
            print(
                f"{protocol:>6} {task:>12}: per user recognition {c['recognition_mean']:.2f} ± "
                f"{c['recognition_sd']:.2f} %, sequence {c['sequence_accuracy']:.1f} %; "
                f"leave one user out recognition {louo['recognition_mean']:.2f} %, sequence "
                f"{louo['sequence_accuracy']:.1f} % ({wall:.0f} s)"
            )
    return out


def report_protocols(res: dict[str, Any]) -> None:
    """Table 1 (per-user means and standard deviations) and leave one user out, per protocol."""
    for key, r in res.items():
        if key in ("seed", "settings"):
            continue
        protocol, task = key.split("_", 1)
        c = r["per_user"]["penalty_chosen"]
        print(f"\n{task}, {PROTOCOL_NOTES[protocol]}, seed {res['seed']}, per user:\n")
        rows = [
            [
                f"{u}",
                f"{v['alignment']:.2f} %",
                f"{v['recognition']:.2f} %",
                f"{v['sequence_accuracy']:.0f} %",
            ]
            for u, v in c["users"].items()
        ]
        rows.append(
            [
                "mean ± SD",
                f"{c['alignment_mean']:.2f} ± {c['alignment_sd']:.2f} %",
                f"{c['recognition_mean']:.2f} ± {c['recognition_sd']:.2f} %",
                f"{c['sequence_accuracy']:.0f} % (per user SD {c['sequence_accuracy_sd']:.1f})",
            ]
        )
        _table(["user", "alignment", "recognition", "sequence accuracy"], rows)
        print(f"chosen penalties: {_penalties(r['per_user'])}\n")
        lo = r["louo"]
        print(f"{task}, {PROTOCOL_NOTES[protocol]}, leave one user out:\n")
        rows = [
            [
                f"{u}",
                f"{v['alignment']:.2f} %",
                f"{v['recognition']:.2f} %",
                f"{v['sequence_accuracy']:.0f} %",
            ]
            for u, v in lo["users"].items()
        ]
        rows.append(
            [
                "mean",
                f"{lo['alignment_mean']:.2f} %",
                f"{lo['recognition_mean']:.2f} ± {lo['recognition_sd']:.2f} %",
                f"{lo['sequence_accuracy']:.0f} % (pooled)",
            ]
        )
        _table(["held-out user", "alignment", "recognition", "sequence accuracy"], rows)
        print(f"chosen penalties: {_penalties(lo)}; {r['wall_s']:.0f} s\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--users", type=int, default=5)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument(
        "--seed",
        type=int,
        default=None,
        help=f"root seed (default 0, or {PROTOCOL_TEST_SEED} with --protocols)",
    )
    ap.add_argument("--cache", default=None, help="folder caching the simulated trials")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--decimate", type=int, default=2, help="keep every n-th frame")
    ap.add_argument("--states", default="3,5,7", help="states per unit to compare")
    ap.add_argument("--no-short-pause", action="store_true")
    ap.add_argument("--no-transfer", action="store_true", help="skip the painting transfer test")
    ap.add_argument("--no-painting", action="store_true", help="skip painting recognition")
    ap.add_argument("--no-synthetic", action="store_true", help="skip decoding speed, spotting")
    ap.add_argument("--painting-users", type=int, default=3)
    ap.add_argument("--painting-trials", type=int, default=5)
    ap.add_argument("--painting-cache", default=None, help="cache of painting trials")
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    ap.add_argument(
        "--protocols",
        default=None,
        help="instead of the tables above: 'exact', 'pedal' or 'exact,pedal' labelling, per "
        "user and leave one user out, 7 states, library defaults",
    )
    ap.add_argument(
        "--min-duration",
        default=None,
        help="with --protocols: TaskRecognizer's min_duration ('auto' or frames; default: the "
        "library default)",
    )
    args = ap.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import warnings

    # variance-floor and convergence notes from training on short segments are expected here
    warnings.simplefilter("ignore")
    from sim.arm import painting, peg_in_hole

    if args.seed is None:
        args.seed = PROTOCOL_TEST_SEED if args.protocols else 0
    if args.protocols:
        ex = ProcessPoolExecutor(args.workers) if args.workers > 1 else None
        try:
            res = run_protocols(args, ex)
        finally:
            if ex is not None:
                ex.shutdown()
        report_protocols(res)
        if args.out:
            with open(args.out, "w") as f:
                json.dump(res, f, indent=2, default=float)
        return

    results: dict[str, Any] = {"published": PUBLISHED, "targets": TARGETS}
    if not args.no_synthetic:
        results["decoding"] = decode_speed()
        print("decoding 10 min through a 20-unit free network:")
        for key, value in results["decoding"].items():
            print(f"{'':>4}{key}: {value:.4g}")
        results["spotting"] = spotting()
        print("gesture spotting on synthetic streams (4 gestures, 40 test streams of 5):")
        for key, v in results["spotting"].items():
            print(
                f"{'':>4}filler {key:>9}: precision {v['precision']:.3f}  "
                f"recall {v['recall']:.3f}  boundary error start/end "
                f"{v['start_error_frames']:.2f}/{v['end_error_frames']:.2f} frames  "
                f"correct order {100 * v['correct_order']:.1f}%"
            )
    k = args.decimate
    recs = peg_in_hole(args.users, args.trials, args.seed, cache_dir=args.cache, progress=False)
    xs, ys, users, trials, _ = _features(recs)
    xs, ys = [x[::k] for x in xs], [y[::k] for y in ys]
    configs: list[tuple[str, Any]] = [
        (f"{s}_states", {"n_states": s, "random_state": 0})
        for s in map(int, args.states.split(","))
    ]
    if "7_states" not in dict(configs):
        configs.append(("7_states", {"n_states": 7, "random_state": 0}))
    if not args.no_short_pause:
        configs.append(
            ("7_states_short_pause", {"n_states": 7, "short_pause": True, "random_state": 0})
        )
    paint = None
    if not (args.no_transfer and args.no_painting):
        paint = painting(
            args.painting_users,
            args.painting_trials,
            args.seed,
            cache_dir=args.painting_cache or args.cache,
            progress=False,
        )
        px, py, pusers, ptrials, _ = _features(paint)
        px, py = [x[::k] for x in px], [y[::k] for y in py]
    if paint is not None and not args.no_transfer:
        donor = TaskRecognizer(n_states=7, random_state=0).fit(px, py)
        shared = {u: donor.units_[u] for u in ("PLACE", "POSITION", "REMOVE")}
        configs.append(
            ("7_states_transfer", {"n_states": 7, "random_state": 0, "transfer_units": shared})
        )
    ex = ProcessPoolExecutor(args.workers) if args.workers > 1 else None
    try:
        runs = [(name, settings, (xs, ys, users, trials)) for name, settings in configs]
        if paint is not None and not args.no_painting:
            runs.append(("painting", {"n_states": 7, "random_state": 0}, (px, py, pusers, ptrials)))
        for name, settings, data in runs:
            t0 = time.perf_counter()
            res = evaluate(*data, settings, ex)
            res["wall_s"] = time.perf_counter() - t0
            results[name] = res
            c = res["penalty_chosen"]
            print(
                f"{name:>22}: alignment {c['alignment_mean']:.2f}%  recognition "
                f"{c['recognition_mean']:.2f}% (penalty 0: "
                f"{res['penalty_0']['recognition_mean']:.2f}%)  sequence "
                f"{c['sequence_accuracy']:.2f}%  chosen penalties {_penalties(res)}  "
                f"({res['wall_s']:.0f} s)"
            )
    finally:
        if ex is not None:
            ex.shutdown()
    if "7_states_transfer" in results:
        for key in ("chosen", "0"):
            results[f"transfer_loss_{key}"] = (
                results["7_states"][f"penalty_{key}"]["recognition_mean"]
                - results["7_states_transfer"][f"penalty_{key}"]["recognition_mean"]
            )
    report(results)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=2, default=float)


if __name__ == "__main__":
    main()
