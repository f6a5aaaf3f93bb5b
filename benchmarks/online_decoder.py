"""Online decoding benchmark: how long decisions wait, and how fast the decoder runs.

* Commit delay on simulated peg-in-hole trials: a TaskRecognizer trained on some users decodes
  the trials of a held-out user sample by sample with ``OnlineDecoder`` (no latency bound);
  the delay of a sample is the number of samples that arrived before its state was final.
* Commit delay on simulated gesture sequences: a GestureSpotter trained on some people
  decodes a held-out person's sequences the same way.
* The same with ``max_delay`` 0, 5 and 20 samples: the mean delay, and the share of frames
  whose committed unit equals the batch decode's.
* Speed: a synthetic 100 Hz stream through a 20-unit free network of 7-state units, fed in
  chunks of 1, 10 and 100 samples; the real-time factor is stream seconds per CPU second of
  decoding (emission log-likelihoods included; median of repeated runs).

Every online result is checked against the batch decode of the same object. Run
``python -m benchmarks.online_decoder --cache DIR`` (DIR caches the simulated recordings);
``--skip peg_in_hole gestures --seconds 30`` gives the speed table alone, quickly.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from bayes_intent.features import force_translation
from bayes_intent.hmm.emissions import GaussianEmission
from bayes_intent.network import UnitHMM, compile_network, free_network
from bayes_intent.online.decoder import OnlineDecoder
from bayes_intent.recognize import GestureSpotter
from bayes_intent.recognize.task import TaskRecognizer

GARBAGE = "__garbage__"


def stream_delays(
    model: Any, streams: list[np.ndarray], max_delay: int | None = None
) -> tuple[np.ndarray, float]:
    """Delays of every sample, fed one at a time, and the share of frames labelled as in batch.

    Without `max_delay` the segments must equal the batch decode exactly.
    """
    delays, same = [], []
    for X in streams:
        # the penalty the recognizer decodes with (TaskRecognizer chooses it in fit by default)
        penalty = getattr(model, "insertion_penalty_", model.insertion_penalty)
        batch = model.network_.viterbi(X, penalty, _scale(model), model.beam)
        dec = OnlineDecoder(model, max_delay=max_delay)
        segs: list[Any] = []
        nodes = []
        for x in X:
            segs += dec.update(x)
            delays.append(dec.delays_)
            nodes.append(dec.states_)
        segs += dec.flush()
        delays.append(dec.delays_)
        nodes.append(dec.states_)
        labels = model.network_.state_label[np.concatenate(nodes)]
        same.append(labels == batch.frame_labels)
        if max_delay is None and segs != model.decode(X):
            raise AssertionError("online segments differ from the batch decode")
    return np.concatenate(delays), float(np.concatenate(same).mean())


def _scale(model: Any) -> float:
    return float(getattr(model, "grammar_scale", 1.0))


def summary(model: Any, streams: list[np.ndarray], rate: float) -> dict[str, Any]:
    """Mean and 95th percentile of the delays (samples and seconds), and bounded variants."""
    delays, _ = stream_delays(model, streams)
    mean, p95 = float(delays.mean()), float(np.percentile(delays, 95))
    out: dict[str, Any] = {
        "n_samples": float(delays.size),
        "rate_hz": rate,
        "mean_samples": mean,
        "p95_samples": p95,
        "max_samples": float(delays.max()),
        "mean_s": mean / rate,
        "p95_s": p95 / rate,
        "bounded": {},
    }
    for d in BOUNDS:
        bd, agree = stream_delays(model, streams, d)
        out["bounded"][d] = {"mean_samples": float(bd.mean()), "agreement": agree}
    return out


BOUNDS = (0, 5, 20)


def peg_in_hole_delays(
    n_users: int, n_trials: int, seed: int, cache: str | None, n_states: int = 5
) -> dict[str, float]:
    """A TaskRecognizer trained on users 0..n-2, decoding the last user's trials online."""
    from sim.arm import peg_in_hole

    rate = 100.0
    recs = peg_in_hole(n_users, n_trials, seed, cache_dir=cache, progress=False, rate=rate)
    X = [force_translation(r) for r in recs]
    y = [np.asarray(r.labels).astype(str) for r in recs]
    user = np.repeat(np.arange(n_users), n_trials)
    train = np.flatnonzero(user < n_users - 1)
    test = np.flatnonzero(user == n_users - 1)
    rec = TaskRecognizer(n_states=n_states, random_state=seed)
    rec.fit([X[i] for i in train], [y[i] for i in train])
    return summary(rec, [X[i] for i in test], rate)


def gesture_delays(
    n_people: int, n_sequences: int, seed: int, cache: str | None
) -> dict[str, float]:
    """A GestureSpotter trained on people 0..n-2, decoding the last person's sequences online."""
    from benchmarks.gestures import GESTURES, gesture_features
    from sim.human import gesture_sequences

    rate = 30.0
    recs = gesture_sequences(
        n_people=n_people,
        n_sequences=n_sequences,
        random_state=seed,
        scenes=("random",),
        rate=rate,
        progress=False,
        cache_dir=cache,
    )
    X = [gesture_features(r) for r in recs]
    y = [
        np.where(np.isin(np.asarray(r.labels).astype(str), GESTURES), r.labels, GARBAGE).astype(str)
        for r in recs
    ]
    person = np.array([r.meta["person_info"]["person_id"] for r in recs])
    held = person.max()
    train = np.flatnonzero(person != held)
    test = np.flatnonzero(person == held)
    sp = GestureSpotter(n_states=5, garbage="gmm", random_state=seed)
    sp.fit([X[i] for i in train], [y[i] for i in train])
    return summary(sp, [X[i] for i in test], rate)


def speed(
    n_units: int = 20,
    n_states: int = 7,
    seconds: float = 120.0,
    chunks: tuple = (1, 10, 100),
    repeats: int = 3,
) -> dict[str, float]:
    """Real-time factor of OnlineDecoder on a 20-unit free network (100 Hz stream).

    Times are CPU seconds (median of `repeats` runs), so the load of a shared machine does
    not count; the real-time factor is stream seconds per CPU second.
    """
    rng = np.random.default_rng(0)
    rate, d = 100.0, 7
    units = {}
    for i in range(n_units):
        em = GaussianEmission(rng.normal(scale=2.0, size=(n_states, d)), np.ones((n_states, d)))
        units[f"U{i}"] = UnitHMM.linear(f"U{i}", em, self_loop=0.9)
    net = compile_network(free_network(list(units)), units)
    X = []
    name = "U0"
    while sum(len(x) for x in X) < seconds * rate:
        name = f"U{rng.integers(n_units)}"
        u = units[name]
        states = [0]
        while True:
            s = states[-1]
            nxt = rng.choice(n_states + 1, p=np.append(u.transmat[s], u.exitprob[s]))
            if nxt == n_states:
                break
            states.append(int(nxt))
        X.append(u.emission.sample(np.array(states), rng))
    stream = np.concatenate(X)[: int(seconds * rate)]
    want = net.viterbi(stream).segments
    out: dict[str, float] = {"n_states": float(net.n_emit), "stream_s": stream.shape[0] / rate}
    warm = OnlineDecoder(net)
    warm.update(stream[:50])
    warm.flush()  # compile the kernels
    # CPU time, median of `repeats` runs: the shared machine's wall clock measures its load
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        net.viterbi(stream)
        times.append(time.process_time() - t0)
    out["batch_realtime_factor"] = out["stream_s"] / float(np.median(times))
    for c in chunks:
        times = []
        for _ in range(repeats):
            dec = OnlineDecoder(net)
            segs: list[Any] = []
            t0 = time.process_time()
            for i in range(0, stream.shape[0], c):
                segs += dec.update(stream[i : i + c])
            segs += dec.flush()
            times.append(time.process_time() - t0)
            if segs != want:
                raise AssertionError("online segments differ from the batch decode")
        elapsed = float(np.median(times))
        out[f"chunk_{c}_realtime_factor"] = out["stream_s"] / elapsed
        out[f"chunk_{c}_us_per_update"] = 1e6 * elapsed / -(-stream.shape[0] // c)
    return out


def report(res: dict[str, Any]) -> None:
    print("| data | samples | rate | mean delay | 95th pct | max |")
    print("|---|---|---|---|---|---|")
    for key in ("peg_in_hole", "gestures"):
        r = res.get(key)
        if r is None:
            continue
        print(
            f"| {key} | {r['n_samples']:.0f} | {r['rate_hz']:.0f} Hz | "
            f"{r['mean_samples']:.1f} samples ({r['mean_s']:.3f} s) | "
            f"{r['p95_samples']:.0f} samples ({r['p95_s']:.3f} s) | {r['max_samples']:.0f} |"
        )
    print()
    print("| data | max_delay | mean delay (samples) | frames labelled as in batch |")
    print("|---|---|---|---|")
    for key in ("peg_in_hole", "gestures"):
        r = res.get(key)
        for d, b in ({} if r is None else r["bounded"]).items():
            print(f"| {key} | {d} | {b['mean_samples']:.1f} | {100 * b['agreement']:.1f} % |")
    s = res.get("speed")
    if s is not None:
        print()
        print(f"20-unit free network, {s['n_states']:.0f} states, {s['stream_s']:.0f} s at 100 Hz")
        print("| feed | real-time factor | CPU time per update |")
        print("|---|---|---|")
        print(f"| batch decode | {s['batch_realtime_factor']:.0f}x | |")
        for k, v in s.items():
            if k.startswith("chunk_") and k.endswith("_realtime_factor"):
                c = k.split("_")[1]
                us = s[f"chunk_{c}_us_per_update"]
                print(f"| online, chunks of {c} | {v:.0f}x | {us:.0f} us |")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default=None, help="folder caching the simulated recordings")
    ap.add_argument("--users", type=int, default=3)
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--people", type=int, default=3)
    ap.add_argument("--sequences", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip", nargs="*", default=(), choices=("peg_in_hole", "gestures", "speed"))
    ap.add_argument("--json", default=None, help="also write the results here")
    ap.add_argument("--seconds", type=float, default=120.0, help="length of the speed stream")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per speed entry")
    args = ap.parse_args(argv)
    import warnings

    warnings.simplefilter("ignore")
    res: dict[str, Any] = {}
    if "speed" not in args.skip:
        res["speed"] = speed(seconds=args.seconds, repeats=args.repeats)
    if "peg_in_hole" not in args.skip:
        res["peg_in_hole"] = peg_in_hole_delays(args.users, args.trials, args.seed, args.cache)
    if "gestures" not in args.skip:
        res["gestures"] = gesture_delays(args.people, args.sequences, args.seed, args.cache)
    report(res)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    main()
