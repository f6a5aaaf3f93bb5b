"""Predictive tele-operation: which hand rail is the operator reaching for, and how early?

Data: ``sim.datasets.teleop_reach(n_operators=4, n_days=4, n_trials=14, random_state=SEED)``
(generator "teleop-2": tele-operated reaches of 10-20 s): four operators (0 and 2
inexperienced, 1 and 3 experienced), 56 trials each over four days with day-to-day drift.
Settings were chosen on the development seeds (`DEV_SEEDS`); the test seed `TEST_SEED` was
written here before any run on this data and run once.

Protocols

* **single operator** (as published): per operator, the first 36 trials in time order
  (days 0-1 and 8 trials of day 2) train, the last 20 (the rest of day 2 and day 3) test.
  Run for each of the four operators; the totals are over their 80 test trials.
* **leave one operator out**: the phase models are trained on the first 36 trials of each
  of the other three operators (108 trials) and tested on the held-out operator's same 20
  test trials.

Pipeline (everything chosen on training trials only)

1. The state machine's start/look -> reach transition: the reach phase begins when the
   commanded hand is more than 6 cm from where the trial started (the glance at the hand
   moves it 2-4 cm). It is causal: it sees only the samples so far.
2. Features from the reach onset on, referenced to their value at the onset (the day's
   shifted initial conditions drop out): the published y/yaw and distance-to-rail pairs,
   and the pair that `select_by_kl` ranks best on the training reach samples (groups:
   days for one operator, operators for leave-one-out).
3. Phase models per rail: left-right HMMs over one tied codebook of 6 diagonal Gaussians
   per rail (`HMM(TiedMixtureEmission)`), trained on the training trials' reach segments
   (onset to grasp). Their numbers of states come from `bayes.decompose_task(...,
   method="per-feature")` on the same training segments, per rail, per feature set and per
   operator (or per left-out operator): the peaks of the most multimodal feature
   (`decomposed_sizes`). ``--fixed-states`` uses `N_STATES` for every model instead.
4. `EarlyPredictor` with Viterbi recall (3 votes), posterior recall and the progress
   condition; each policy's evidence scale and confidence/threshold are "auto", chosen by
   `tune` on held-out training evidence (`cross_evidence`: every training trial scored by
   models fitted without its day, or without its operator in leave-one-out).
5. `alarm_statistics` on the test trials: the event is the grasp (fingers closing, the
   simulation's ``grasp_time``); lead = grasp time - first alarm time.

Samples after the grasp are not fed: alarms raised after the event do not count, so the
statistics are those of the full stream.

Run ``python -m benchmarks.teleop [--seed N] [--out DIR]``; writes
DIR/teleop_results_seedN.json, DIR/teleop_tradeoff_seedN.png and prints Markdown tables.
``--adapt`` runs only the drift study: day 0 trains, `adapt_means` moves the means to day 1's
first 4 trials, day 1's other trials score. ``--live D`` runs the state machine live
(`OnlineDecoder`, ``max_delay=D``) over each operator's last 30 trials, its reach units and
phase models sized by one `decomposed_sizes` call on that operator's training trials (or
`N_STATES` with ``--fixed-states``); ``--decompose`` the DP decomposition beside
`peaks_baseline`; ``--draws N`` EM against `sample_posterior` draws. ``--sets`` restricts the
feature sets (development runs); ``--only-loo`` runs leave one operator out alone.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent.evaluation import alarm_tradeoff, plot_alarm_tradeoff
from bayes_intent.features import select_by_kl
from bayes_intent.hmm import HMM, TiedMixtureEmission
from bayes_intent.hmm.adapt import adapt_means
from bayes_intent.online import EarlyPredictor

#: The test seed, written here before its one run (phase models sized by
#: `decompose_task`, levels tuned on held-out training days); burnt: 12 (the earlier
#: fast-reach data), 4127 (the first run on generator "teleop-2", levels tuned in-sample)
#: and 5309 (3 states for every phase model).
TEST_SEED = 7919
#: Development seeds: every setting below (votes, the live decoder's delay, the sizing
#: decomposition) was chosen on these.
DEV_SEEDS = (101, 102)
SEED = TEST_SEED
#: Vote counts compared in development runs (``--dev-votes``); empty in the test run.
DEV_VOTES: tuple[int, ...] = ()
#: Size the phase models with `decompose_task` (False: `N_STATES` for every model).
SIZE_BY_DECOMPOSITION = True
#: The sizing decomposition's DP settings (chosen on development seed 101) and the sample
#: stride per training reach: every second sample of one operator's reaches, every sixth of
#: three operators' (leave one out), so both see about the same number of rows.
DECOMPOSE_DP: dict[str, Any] = {"draws": 150, "tune": 100, "chains": 2, "covariance_type": "diag"}
DECOMPOSE_STRIDE = {"day": 2, "operator": 6}
N_OPERATORS, N_DAYS, N_TRIALS = 4, 4, 14
N_TRAIN, N_TEST = 36, 20
RATE = 15.0
ONSET_M = 0.06
N_STATES, N_MIX = 3, 6
VOTES = 3
TARGETS = ("vertical", "horizontal")
METHODS = ("viterbi", "posterior", "progress")
FEATURES = {
    "y/yaw": ("ee_y", "ee_yaw"),
    "distance": ("dist_rail_vertical", "dist_rail_horizontal"),
}
# Candidates for the KL selection: pose and distances (finger flexion is the same for both
# rails until the grasp: everyone pre-flattens the hand).
CANDIDATES = (
    "ee_x",
    "ee_y",
    "ee_z",
    "ee_roll",
    "ee_pitch",
    "ee_yaw",
    "dist_rail_vertical",
    "dist_rail_horizontal",
)
PUBLISHED = {  # Table 1 of the paper: false alarms / missed / mean lead (s)
    ("posterior", "y/yaw"): (15, 0, 11.44),
    ("viterbi", "y/yaw"): (0, 1, 6.4),
    ("posterior", "distance"): (7, 7, 7.5),
    ("viterbi", "distance"): (0, 0, 4.1),
}


def onset(rec: Any) -> int:
    """First sample of the reach: the hand is more than ONSET_M from the trial's start."""
    pos = rec.data[:, :3]
    far = np.linalg.norm(pos - pos[0], axis=1) > ONSET_M
    return int(np.argmax(far)) if far.any() else rec.n_samples - 1


def segment(rec: Any, cols: tuple[str, ...]) -> np.ndarray:
    """Features from the reach onset to the grasp, referenced to the onset."""
    idx = [rec.channels.index(c) for c in cols]
    a = onset(rec)
    stop = max(int(np.searchsorted(rec.time, rec.meta["grasp_time"])), a + 1)
    X = rec.data[a:stop, idx]
    return X - X[0]


def event(rec: Any) -> tuple[float, str]:
    """The grasp, in seconds from the reach onset, and the rail."""
    return float(rec.meta["grasp_time"] - rec.time[onset(rec)]), str(rec.meta["target"])


def fit_models(
    recs: list[Any], cols: tuple[str, ...], seed: int, sizes: dict[str, int] | None = None
) -> dict[str, HMM]:
    """Per rail the phase model, on the training trials' reach segments."""
    return fit_streams([segment(r, cols) for r in recs], [event(r) for r in recs], seed, sizes)


def fit_streams(
    streams: list[np.ndarray], events: list[Any], seed: int, sizes: dict[str, int] | None = None
) -> dict[str, HMM]:
    """Per rail a left-right HMM over a tied codebook, on the reaches towards that rail.

    ``sizes`` maps a rail to its number of states (default `N_STATES` for every rail).
    """
    models = {}
    for k, target in enumerate(TARGETS):
        seqs = [x for x, e in zip(streams, events, strict=True) if e[1] == target]
        d = seqs[0].shape[1]
        n = N_STATES if sizes is None else sizes[target]
        em = TiedMixtureEmission(
            np.full((n, N_MIX), 1.0 / N_MIX), np.zeros((N_MIX, d)), np.ones((N_MIX, d))
        )
        model = HMM(em, topology="left-right", n_iter=50, random_state=seed + k)
        models[target] = model.fit(np.concatenate(seqs), [len(s) for s in seqs])
    return models


def held_out(
    probe: EarlyPredictor,
    streams: list[np.ndarray],
    events: list[Any],
    groups: list,
    seed: int,
    sizes: dict[str, int] | None = None,
) -> list[Any]:
    """Every training trial's evidence from models fitted without its group (day/operator)."""
    return probe.cross_evidence(
        streams, events, groups, lambda xs, evs: fit_streams(xs, evs, seed, sizes)
    )


def decomposed_sizes(
    recs: list[Any], cols: tuple[str, ...], seed: int, stride: int
) -> tuple[dict[str, int], dict[str, Any]]:
    """Per rail the number of states `decompose_task` proposes from the training reaches.

    ``method="per-feature"``: a reach is a smooth path, so the multivariate DP keeps adding
    clusters along it (5-13 on development seed 101, a mixture covering a curve); the peaks
    of one feature are where the reach slows or turns (2-4 there), the stretches a
    left-right model tells apart. Returns the sizes and, per rail, what the call saw.
    """
    from bayes_intent.bayes import decompose_task

    sizes, info = {}, {}
    for target in TARGETS:
        # strided: neighbouring samples at 15 Hz are nearly equal
        seqs = [segment(r, cols)[::stride] for r in recs if r.meta["target"] == target]
        t0 = time.process_time()
        dec = decompose_task(seqs, method="per-feature", random_state=seed, **DECOMPOSE_DP)
        assert dec.peaks is not None  # per-feature always reports its peaks
        sizes[target] = int(dec.n_states)
        info[target] = {
            "n_states": int(dec.n_states),
            "peaks_per_feature": dec.peaks.n_peaks.tolist(),
            "feature": cols[int(dec.feature or 0)],
            "rows": int(sum(len(q) for q in seqs)),
            "cpu_s": time.process_time() - t0,
        }
    return sizes, info


def kl_pair(recs: list[Any], group_key: str) -> tuple[tuple[str, ...], Any]:
    X = np.concatenate([segment(r, CANDIDATES) for r in recs])
    y = np.concatenate([[r.meta["target"]] * len(segment(r, CANDIDATES)) for r in recs])
    g = np.concatenate([[r.meta[group_key]] * len(segment(r, CANDIDATES)) for r in recs])
    ranking = select_by_kl(X, y, g, feature_names=CANDIDATES, max_size=2)
    return ranking.best(2), ranking


def run_split(
    train: list[Any],
    test: list[Any],
    feature_sets: dict,
    seed: int,
    group_key: str,
    sizes: dict[str, dict[str, int]] | None = None,
) -> dict:
    """Every policy on every feature set: tuned on `train` (held out by `group_key`),
    scored on `test`."""
    out: dict[str, Any] = {}
    e_train, e_test = [event(r) for r in train], [event(r) for r in test]
    groups = [r.meta[group_key] for r in train]
    for fname, cols in feature_sets.items():
        t0 = time.process_time()
        size = None if sizes is None else sizes[fname]
        sizing: dict[str, Any] = {}
        if size is None and SIZE_BY_DECOMPOSITION:
            size, sizing = decomposed_sizes(train, cols, seed, DECOMPOSE_STRIDE[group_key])
        models = fit_models(train, cols, seed, size)
        probe = EarlyPredictor(models, rate=RATE, confidence=0.5)
        ev_train = [probe.evidence(segment(r, cols)) for r in train]
        ev_test = [probe.evidence(segment(r, cols)) for r in test]
        # the levels are tuned on held-out evidence: each training trial scored by models
        # fitted without its day (single operator) or its operator (leave one out)
        ev_cv = held_out(probe, [segment(r, cols) for r in train], e_train, groups, seed, size)
        rows = {}
        for method in METHODS:
            pred = EarlyPredictor(models, method, votes=VOTES, rate=RATE).tune(ev_cv, e_train)
            s = pred.statistics(ev_test, e_test)
            s_train = pred.statistics(ev_train, e_train)
            rows[method] = {
                "level": pred.level_,
                "scale": pred.scale_,
                "test": s.to_dict(),
                "train": s_train.to_dict(),
                "curve": _curve(pred, ev_test, e_test),
            }
        if DEV_VOTES:  # development: other vote counts on the same evidence
            for votes in DEV_VOTES:
                pred = EarlyPredictor(models, votes=votes, rate=RATE).tune(ev_cv, e_train)
                rows[f"viterbi_votes{votes}"] = {
                    "level": pred.level_,
                    "test": pred.statistics(ev_test, e_test).to_dict(),
                }
        out[fname] = {
            "features": list(cols),
            "sizes": size or dict.fromkeys(TARGETS, N_STATES),
            "sizing": sizing,
            "cpu_s": time.process_time() - t0,
            **rows,
        }
    return out


def _curve(pred: EarlyPredictor, evs: list[Any], events: list[Any]) -> dict[str, list]:
    c = alarm_tradeoff(lambda v: pred.replay(evs, v), pred.tuning_.thresholds, events)
    return {
        "thresholds": c.thresholds.tolist(),
        "false": c.n_false.tolist(),
        "missed": c.n_missed.tolist(),
        "lead": [None if np.isnan(v) else float(v) for v in c.mean_lead],
    }


def run_adaptation(by_op: dict[int, list[Any]], n_adapt: int = 4, tau: float = 10.0) -> dict:
    """Day 0 trains; day 1's first trials adapt the means; day 1's other trials score.

    Viterbi recall on the distance features, its level tuned on day 0 and kept for the
    adapted models (only the means move). Days 0 and 1 are training trials of the main
    protocols, so no test trial is used.
    """
    cols = FEATURES["distance"]
    out = {}
    for k, recs in by_op.items():
        day0 = [r for r in recs if r.meta["day"] == 0]
        day1 = [r for r in recs if r.meta["day"] == 1]
        adapt, score = day1[:n_adapt], day1[n_adapt:]
        models = fit_models(day0, cols, SEED + k)
        pred = EarlyPredictor(models, votes=VOTES, rate=RATE).tune(
            [segment(r, cols) for r in day0], [event(r) for r in day0]
        )
        adapted = {}
        for target, model in models.items():
            seqs = [segment(r, cols) for r in adapt if r.meta["target"] == target]
            adapted[target] = adapt_means(model, seqs, tau=tau) if seqs else model
        level = pred.level_
        assert level is not None  # set by tune
        # the adapted models keep the level and the evidence scale tuned on day 0
        pred_a = EarlyPredictor(
            adapted, votes=VOTES, rate=RATE, confidence=level, scale=pred.scale_
        )
        streams, events = [segment(r, cols) for r in score], [event(r) for r in score]
        out[k] = {
            "unadapted": pred.statistics(streams, events).to_dict(),
            "adapted": pred_a.statistics(streams, events).to_dict(),
        }
    return out


def live_features(rec: Any) -> np.ndarray:
    """The live run's features on the whole stream: rail distances minus their first value."""
    idx = [rec.channels.index(c) for c in FEATURES["distance"]]
    X = rec.data[:, idx]
    return X - X[0]


def phase_machine() -> Any:
    """start -> look -> reach (vertical | horizontal) -> grasp, the reach a nested machine."""
    from bayes_intent.network import StateMachine

    reach = StateMachine(
        {t: f"reach_{t}" for t in TARGETS},
        initial={t: 1.0 / len(TARGETS) for t in TARGETS},
        final={t: 1.0 for t in TARGETS},
    )
    return StateMachine(
        {"start": "start", "look": "look", "reach": reach, "grasp": "grasp"},
        {("start", "look"): 1.0, ("look", "reach"): 1.0, ("reach", "grasp"): 1.0},
        initial={"start": 1.0},
        final={"grasp": 1.0},
    )


def train_machine(recs: list[Any], seed: int, sizes: dict[str, int] | None = None) -> Any:
    """Units of every phase from the training trials' labelled segments, in the machine.

    ``sizes`` maps a rail to the states of its reach unit (default `N_STATES` for every
    rail); start, look and grasp have 1, 2 and 2.
    """
    from bayes_intent.network import MachineDecoder
    from bayes_intent.network.training import train_unit

    segs: dict[str, list[np.ndarray]] = {}
    for r in recs:
        X = live_features(r)
        for label, a, b in r.segments():
            name = f"reach_{r.meta['target']}" if label == "reach" else label
            if name in ("start", "look", "grasp", *(f"reach_{t}" for t in TARGETS)):
                segs.setdefault(name, []).append(X[a:b])
    reach = {f"reach_{t}": N_STATES if sizes is None else sizes[t] for t in TARGETS}
    n_states = {"start": 1, "look": 2, "grasp": 2, **reach}
    units = {
        name: train_unit(name, segs[name], n_states[name], var_floor=1e-6, random_state=seed + i)
        for i, name in enumerate(n_states)
    }
    return MachineDecoder(phase_machine(), units)


def machine_onset(machine: Any, rec: Any, max_delay: int) -> tuple[int, int] | None:
    """Run the machine live until it commits a reach sample: (that sample, when it knew).

    `OnlineDecoder` on the machine's network commits every sample at most `max_delay`
    samples after it arrived; the first committed sample of either reach unit is the reach
    onset, known at the sample that made the commitment. None if that comes after the grasp.
    """
    from bayes_intent.online import OnlineDecoder

    net, paths = machine.network, machine.node_path
    dec = OnlineDecoder(net, max_delay=max_delay)
    X = live_features(rec)
    stop = int(np.searchsorted(rec.time, rec.meta["grasp_time"]))
    for t in range(stop):
        dec.update(X[t : t + 1])
        first = dec.n_committed_ - len(dec.states_)
        for i, state in enumerate(dec.states_):
            if paths[int(net.state_word[int(state)])][0] == "reach":
                return first + i, t
    return None


def live_segment(rec: Any, a: int, cols: tuple[str, ...]) -> np.ndarray:
    """Features from sample `a` (the machine's reach onset) to the grasp, referenced to it."""
    idx = [rec.channels.index(c) for c in cols]
    stop = max(int(np.searchsorted(rec.time, rec.meta["grasp_time"])), a + 1)
    X = rec.data[a:stop, idx]
    return X - X[0]


def live_trial(
    machine: Any, pred: EarlyPredictor, rec: Any, max_delay: int, cols: tuple[str, ...]
) -> list[Any]:
    """One live trial: the machine finds the reach, the predictor names the rail.

    The predictor starts at the committed onset sample, takes the samples from there to
    the moment of the commitment in one chunk (an alarm in it is raised at that moment),
    then one sample at a time up to the grasp.
    """
    from bayes_intent.evaluation import Alarm

    found = machine_onset(machine, rec, max_delay)
    if found is None:
        return []
    a, known = found
    X = live_segment(rec, a, cols)
    pred.reset()
    step = pred.update(X[: known - a + 1])
    if step.alarms:
        al = step.alarms[0]
        return [Alarm(float(rec.time[known]), al.target, al.confidence, known)]
    for i in range(known - a + 1, len(X)):
        step = pred.update(X[i : i + 1])
        if step.alarms:
            al = step.alarms[0]
            return [Alarm(float(rec.time[a + i]), al.target, al.confidence, a + i)]
    return []


def run_live(by_op: dict[int, list[Any]], max_delay: int, n_train: int = 26) -> dict:
    """Per operator: machine and phase models trained on the first `n_train` trials, live
    on the last 30 (Viterbi recall, distance features, its level tuned on the training
    trials' reaches from the machine's own onsets).

    With `SIZE_BY_DECOMPOSITION` one `decomposed_sizes` call per operator, on its training
    trials only (their 6 cm reach segments, every second sample), sizes both the machine's
    reach unit and the predictor's phase model of each rail (the held-out folds too);
    otherwise both have `N_STATES`.
    """
    from bayes_intent.evaluation import alarm_statistics

    cols = FEATURES["distance"]
    out = {}
    for k, recs in by_op.items():
        t0 = time.process_time()
        train, live = recs[:n_train], recs[-30:]
        sizes: dict[str, int] = dict.fromkeys(TARGETS, N_STATES)
        sizing: dict[str, Any] = {}
        if SIZE_BY_DECOMPOSITION:
            sizes, sizing = decomposed_sizes(train, cols, SEED + k, DECOMPOSE_STRIDE["day"])
        machine = train_machine(train, SEED + k, sizes)
        models = fit_models(train, cols, SEED + k, sizes)
        onsets = [machine_onset(machine, r, max_delay) for r in train]
        streams, events, days = [], [], []
        for r, found in zip(train, onsets, strict=True):
            if found is not None:
                streams.append(live_segment(r, found[0], cols))
                events.append((float(r.meta["grasp_time"] - r.time[found[0]]), r.meta["target"]))
                days.append(r.meta["day"])
        pred = EarlyPredictor(models, votes=VOTES, rate=RATE)
        pred.tune(held_out(pred, streams, events, days, SEED + k, sizes), events)
        alarms = [live_trial(machine, pred, r, max_delay, cols) for r in live]
        events = [(float(r.meta["grasp_time"]), str(r.meta["target"])) for r in live]
        stats = alarm_statistics(alarms, events, [float(r.time[-1]) for r in live])
        out[k] = {
            **stats.to_dict(),
            "level": pred.level_,
            "scale": pred.scale_,
            "sizes": sizes,
            "sizing": sizing,
            "train_onsets_found": sum(f is not None for f in onsets),
            "cpu_s": time.process_time() - t0,
            "reach_s": float(np.mean([r.meta["grasp_time"] - r.meta["reach_start"] for r in live])),
        }
        print(f"live: operator {k} done", out[k], flush=True)
    return out


def run_decompose(by_op: dict[int, list[Any]], ops: list[int], seed: int) -> dict:
    """`decompose_task` (multivariate DP) beside `peaks_baseline` on each rail's reaches.

    Then the operator's single-operator split (Viterbi and posterior recall) with phase models
    of the DP's sizes beside `N_STATES`: false alarms, misses and mean lead on its test trials.
    """
    from bayes_intent.bayes import decompose_task, peaks_baseline

    out: dict[str, Any] = {}
    dp: dict[str, Any] = {"draws": 150, "tune": 100, "chains": 2}
    for k in ops:
        train = by_op[k][:N_TRAIN]
        for fname, cols in FEATURES.items():
            for target in TARGETS:
                # every second sample: neighbouring samples at 15 Hz are nearly equal
                seqs = [segment(r, cols)[::2] for r in train if r.meta["target"] == target]
                X = np.concatenate(seqs)
                t0 = time.process_time()
                dec = decompose_task(
                    X, [len(q) for q in seqs], covariance_type="diag", random_state=seed, **dp
                )
                peaks = peaks_baseline(X, [len(q) for q in seqs], random_state=seed, **dp)
                out[f"{k}/{fname}/{target}"] = {
                    "multivariate_dp": int(dec.n_states),
                    "pmf_mode": int(np.argmax(dec.n_states_pmf)),
                    "peaks_per_feature": peaks.n_peaks.tolist(),
                    "peaks_baseline": int(peaks.n_states),
                    "cpu_s": time.process_time() - t0,
                }
                print(k, fname, target, out[f"{k}/{fname}/{target}"], flush=True)
        # the alarms with the DP's sizes beside the fixed ones, on the operator's split
        test = by_op[k][N_TRAIN : N_TRAIN + N_TEST]
        dp_sizes = {
            f: {t: out[f"{k}/{f}/{t}"]["multivariate_dp"] for t in TARGETS} for f in FEATURES
        }
        fixed = {f: dict.fromkeys(TARGETS, N_STATES) for f in FEATURES}
        for name, sizes in (("fixed", fixed), ("dp", dp_sizes)):
            split = run_split(train, test, FEATURES, seed + k, "day", sizes)
            for fname in FEATURES:
                row: dict[str, Any] = {"sizes": sizes[fname]}
                for method in ("viterbi", "posterior"):
                    st = split[fname][method]["test"]
                    row[method] = [st["false_alarms"], st["missed"], st["mean_lead_s"]]
                out[f"{k}/{fname}/alarms_{name}"] = row
                print(k, fname, name, row, flush=True)
    return out


def run_draws(by_op: dict[int, list[Any]], ops: list[int], draws: int, tune: int) -> dict:
    """Viterbi recall with averaged posterior draws against the EM point estimate.

    Per operator and rail, a 3-state left-right Gaussian HMM (diagonal) on the distance
    features: EM (`GaussianHMM`) and `sample_posterior` (NUTS, 2 chains) on the same
    training reaches; both predictors tuned on the training trials, scored on the test
    trials, with the trade-off curves for the comparison at equal lead.
    """
    from bayes_intent.bayes import build_bayesian_hmm, sample_posterior
    from bayes_intent.hmm import GaussianHMM

    cols = FEATURES["distance"]
    out: dict[int, Any] = {}
    for k in ops:
        train, test = by_op[k][:N_TRAIN], by_op[k][N_TRAIN : N_TRAIN + N_TEST]
        point, post = {}, {}
        t0 = time.perf_counter()
        for j, target in enumerate(TARGETS):
            seqs = [segment(r, cols) for r in train if r.meta["target"] == target]
            X, lengths = np.concatenate(seqs), [len(q) for q in seqs]
            point[target] = GaussianHMM(
                N_STATES, topology="left-right", n_iter=50, random_state=SEED + k + j
            ).fit(X, lengths)
            model = build_bayesian_hmm(seqs, N_STATES, priors="default")
            post[target] = sample_posterior(
                model,
                draws=draws,
                tune=tune,
                chains=2,
                random_seed=SEED + k + j,
                progressbar=False,
            )
        fit_s = time.perf_counter() - t0
        e_train, e_test = [event(r) for r in train], [event(r) for r in test]
        rows: dict[str, Any] = {"fit_wall_s": fit_s}
        for name, models in (("EM point", point), ("posterior draws", post)):
            pred = EarlyPredictor(models, votes=VOTES, rate=RATE, posterior_draws=10)
            ev_train = [pred.evidence(segment(r, cols)) for r in train]
            ev_test = [pred.evidence(segment(r, cols)) for r in test]
            pred.tune(ev_train, e_train)
            rows[name] = {
                "level": pred.level_,
                "test": pred.statistics(ev_test, e_test).to_dict(),
                "curve": _curve(pred, ev_test, e_test),
            }
        out[k] = rows
        print(f"draws: operator {k} done", flush=True)
    return out


def main() -> None:
    import sim.datasets

    global SEED, VOTES, DEV_VOTES, SIZE_BY_DECOMPOSITION
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=TEST_SEED, help="data seed (dev: 101, 102)")
    ap.add_argument("--votes", type=int, default=VOTES)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    ap.add_argument("--cache", type=Path, default=None, help="data-set cache folder")
    ap.add_argument("--no-loo", action="store_true", help="skip leave one operator out")
    ap.add_argument(
        "--only-loo", action="store_true", help="only leave one operator out (no single operator)"
    )
    ap.add_argument(
        "--fixed-states", action="store_true", help=f"{N_STATES} states for every phase model"
    )
    ap.add_argument("--sets", nargs="*", default=None, help="development: only these feature sets")
    ap.add_argument(
        "--dev-votes", type=int, nargs="*", default=[], help="development: also these votes"
    )
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--adapt", action="store_true", help="only the day-2 adaptation study")
    mode.add_argument("--live", type=int, metavar="MAX_DELAY", help="only the live run")
    mode.add_argument("--decompose", action="store_true", help="only the DP decomposition")
    mode.add_argument("--draws", type=int, metavar="N", help="only the posterior-draw study")
    args = ap.parse_args()
    SEED, VOTES, DEV_VOTES = args.seed, args.votes, tuple(args.dev_votes)
    SIZE_BY_DECOMPOSITION = not args.fixed_states
    warnings.simplefilter("ignore")  # EM convergence notes of the 50-iteration fits
    recs = sim.datasets.teleop_reach(
        N_OPERATORS,
        N_DAYS,
        N_TRIALS,
        random_state=SEED,
        rate=RATE,
        progress=False,
        cache_dir=args.cache,
    )
    by_op = {k: [r for r in recs if r.meta["operator"] == k] for k in range(N_OPERATORS)}
    args.out.mkdir(parents=True, exist_ok=True)
    tag = (
        f"seed{SEED}" + ("_fixed" if args.fixed_states else "") + ("_loo" if args.only_loo else "")
    )
    if args.adapt:
        study = run_adaptation(by_op)
        (args.out / f"teleop_adaptation_{tag}.json").write_text(json.dumps(study, indent=2))
        for k, row in study.items():
            a, b = row["unadapted"], row["adapted"]
            print(
                f"| {k} | {a['false_alarms']} / {a['missed']} / {a['mean_lead_s'] or 0:.2f} | "
                f"{b['false_alarms']} / {b['missed']} / {b['mean_lead_s'] or 0:.2f} |"
            )
        return
    if args.live is not None:
        live = run_live(by_op, args.live)
        (args.out / f"teleop_live_{tag}.json").write_text(json.dumps(live, indent=2))
        for k, s in live.items():
            print(
                f"| {k} | {s['false_alarms']} / {s['missed']} / {s['mean_lead_s'] or 0:.2f} | "
                f"{s['sizes']['vertical']}, {s['sizes']['horizontal']} | "
                f"{s['scale']:.1f} | {s['reach_s']:.1f} | {s['cpu_s']:.1f} |"
            )
        return
    if args.decompose:
        dec = run_decompose(by_op, [0, 1], SEED)
        (args.out / f"teleop_decompose_{tag}.json").write_text(json.dumps(dec, indent=2))
        return
    if args.draws is not None:
        study = run_draws(by_op, [0, 1], args.draws, args.draws)
        (args.out / f"teleop_draws_{tag}.json").write_text(json.dumps(study, indent=2, default=str))
        for k, rows in study.items():
            for name in ("EM point", "posterior draws"):
                s = rows[name]["test"]
                print(
                    f"| {k} | {name} | {s['false_alarms']} / {s['missed']} / "
                    f"{s['mean_lead_s'] or 0:.2f} |"
                )
        return
    ops = list(range(N_OPERATORS))
    res: dict[str, Any] = {"seed": SEED, "votes": VOTES, "single": {}, "loo": {}, "kl": {}}
    for k in [] if args.only_loo else ops:
        train, test = by_op[k][:N_TRAIN], by_op[k][N_TRAIN : N_TRAIN + N_TEST]
        sets = _sets(train, "day", args.sets, res["kl"], f"single_{k}")
        res["single"][k] = {
            "experience": by_op[k][0].meta["experience"],
            "onset_before_grasp_s": float(np.mean([event(r)[0] for r in test])),
            "grasp_after_trial_start_s": float(np.mean([r.meta["grasp_time"] for r in test])),
            **run_split(train, test, sets, SEED + k, "day"),
        }
        print(f"single operator {k} done", flush=True)
    if not args.no_loo:
        for k in ops:
            train = [r for j in ops if j != k for r in by_op[j][:N_TRAIN]]
            test = by_op[k][N_TRAIN : N_TRAIN + N_TEST]
            sets = _sets(train, "operator", args.sets, res["kl"], f"loo_{k}")
            res["loo"][k] = run_split(train, test, sets, SEED + k, "operator")
            print(f"leave-out operator {k} done", flush=True)
    (args.out / f"teleop_results_{tag}.json").write_text(json.dumps(res, indent=2, default=str))
    if res["single"]:  # the trade-off figure is of the single-operator test trials
        _figure(res, args.out, tag)
    print(markdown(res))


def _sets(train: list[Any], group_key: str, only: list[str] | None, kl: dict, key: str) -> dict:
    """The published feature sets and the KL-selected pair (or only the sets named)."""
    sets: dict[str, Any] = {f: c for f, c in FEATURES.items() if only is None or f in only}
    if only is None or "KL-selected" in only:
        pair, ranking = kl_pair(train, group_key)
        kl[key] = _ranking(ranking)
        sets["KL-selected"] = pair
    return sets


def _ranking(r: Any, n: int = 8) -> list[dict[str, Any]]:
    return [
        {"features": list(s), "score": float(sc), "divergence": float(dv), "variability": float(v)}
        for s, sc, dv, v in zip(r.subsets, r.score, r.divergence, r.variability, strict=True)
    ][:n]


def _total(split: dict, fname: str, method: str, part: str = "test") -> tuple[int, int, float]:
    stats = [split[k][fname][method][part] for k in split]
    fa = sum(s["false_alarms"] for s in stats)
    miss = sum(s["missed"] for s in stats)
    hits = sum(s["hits"] for s in stats)
    lead = sum((s["mean_lead_s"] or 0.0) * s["hits"] for s in stats) / max(hits, 1)
    return fa, miss, lead


def _figure(res: dict, out: Path, tag: str) -> None:
    from bayes_intent.evaluation.alarms import TradeoffCurve

    split = res["single"]
    curves = {}
    for method in ("viterbi", "posterior"):
        for fname in ("distance",):
            parts = [split[k][fname][method]["curve"] for k in split]
            false = np.array([p["false"] for p in parts])
            missed = np.array([p["missed"] for p in parts])
            n_events = np.array([[split[k][fname][method]["test"]["n_events"]] for k in split])
            hits = n_events - false - missed  # per operator and threshold
            leads = np.array([[np.nan if v is None else v for v in p["lead"]] for p in parts])
            n_hit = hits.sum(axis=0)
            # the hit-weighted mean lead over the operators
            total = np.nansum(np.where(hits > 0, leads, 0.0) * hits, axis=0)
            lead = np.where(n_hit > 0, total / np.maximum(n_hit, 1), np.nan)
            n_ev = int(n_events.sum())
            fa, miss = false.sum(axis=0), missed.sum(axis=0)
            curves[f"{method}, {fname}"] = TradeoffCurve(
                np.asarray(parts[0]["thresholds"]), fa, miss, n_hit, lead, n_ev
            )
    fig = plot_alarm_tradeoff(curves)
    fig.axes[0].set_title(f"single operator: test trials of {len(split)} operator(s)")
    fig.set_size_inches(7.0, 4.6)
    fig.tight_layout()
    fig.savefig(out / f"teleop_tradeoff_{tag}.png", dpi=120)


def markdown(res: dict) -> str:
    lines = []
    for proto, title in (("single", "Single operator"), ("loo", "Leave one operator out")):
        split = res[proto]
        if not split:
            continue
        n_test = sum(row["distance"]["viterbi"]["test"]["n_events"] for row in split.values())
        lines += [f"### {title} (test trials: {n_test})", ""]
        lines += ["| recall | features | published FA / miss / lead | ours FA / miss / lead (s) |"]
        lines += ["|---|---|---|---|"]
        for method in METHODS:
            for fname in (*FEATURES, "KL-selected"):
                if fname not in next(iter(split.values())):
                    continue
                fa, miss, lead = _total(split, fname, method)
                pub = PUBLISHED.get((method, fname))
                p = f"{pub[0]} / {pub[1]} / {pub[2]}" if pub else "-"
                lines.append(f"| {method} | {fname} | {p} | {fa} / {miss} / {lead:.2f} |")
        lines += ["", "Per operator (FA / miss / lead s), Viterbi recall:", ""]
        run = [f for f in (*FEATURES, "KL-selected") if f in next(iter(split.values()))]
        lines += ["| operator | " + " | ".join(run) + " | sizes (vertical, horizontal) |"]
        lines += ["|---" * (len(run) + 2) + "|"]
        for k, row in split.items():
            cells = []
            for fname in run:
                s = row[fname]["viterbi"]["test"]
                lead = s["mean_lead_s"]
                cell = f"{s['false_alarms']} / {s['missed']} / {lead or 0:.2f}"
                if fname == "KL-selected":
                    cell += f" ({'+'.join(row[fname]['features'])})"
                cells.append(cell)
            sizes = "; ".join(
                f"{f} {row[f]['sizes']['vertical']}, {row[f]['sizes']['horizontal']}" for f in run
            )
            lines.append(f"| {k} | " + " | ".join(cells) + f" | {sizes} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
