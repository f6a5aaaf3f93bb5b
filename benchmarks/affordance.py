"""Affordance anticipation on simulated table trials (issue: the affordance layer).

Every trial is one person tapping, grasping or pushing one object drawn by shape, size,
colour and material (`sim.datasets.affordances`), with the effect measured by the physics.
The affordance network (Action, Shape, Size, Colour -> Effect, BDeu) is learned from the
training trials; the gesture units (tap, grasp, push and rest, linear left-right, one Gaussian
per state) are trained on the same trials' hand-only anticipation features
(`bayes_intent.features.anticipation_features`: the hand relative to where the target stood
at the first frame, and the hand's velocity; no object motion after the start), and
`AffordanceAnticipator` feeds their prefix posterior into the network frame by frame.

Held out: the people and the objects. The training set is seed 0 (2 people x 72 trials, every
design cell twice), development seeds 1 and 3 and test seed 8 (2 new people x 36 trials each,
every trial a newly drawn object; seeds 2 and 6, the earlier test sets, were run once each and
are burnt). The evidence scale is learned on the training trials (``evidence_scale="auto"`` and
`AffordanceAnticipator.calibrate`); the states per unit and the BDeu sample size were chosen
on development data earlier. The test seed was written here before any run on it and is run
once (``--look``).

Reported: effect accuracy given the true action and the features; given the recognizer's
posterior at 25/50/75/100 % of the gesture's duration (the anticipation curve); the first frame
at which the correct effect reaches p >= 0.8, as a fraction of the gesture's duration (the
strict mean, the goal's figure, counts a trial that never reaches it as 1.0); and
wrong-strategy flags: episodes of three held-out trials of one person, push-tap-grasp (the
goal's order) and tap-push-grasp (wrong from the first action), monitored against the goal
"push the first object, tap the second, grasp the third" (`StrategyMonitor` with its
defaults: threshold 0.95 held for 15 frames, ``on="action"``): the time of the flag and the
false flags; and the same episodes judged by the effects the physics measured
(``on="effect"``: moved far, not moved, lifted; judged against the best action for each
object), split into the tap-push-grasp episodes (the person's order misses the goal) and
the push-tap-grasp episodes that the physics made miss (not the person's fault). Figures
(in ``--out``): the anticipation curve, posteriors over time for a few trials, the network
with its CPTs.

Run ``python -m benchmarks.affordance`` (development seeds 1 and 3; the first time mostly the
simulation, cached under ``benchmarks/results/cache``), then once ``--look``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent.affordance import (
    AffordanceAnticipator,
    AffordanceNetwork,
    StrategyMonitor,
)
from bayes_intent.data import Recording
from bayes_intent.features.anticipation import anticipation_features
from bayes_intent.network import CompiledNetwork, free_network, label_runs, train_unit

GESTURES = ("tap", "grasp", "push")
FEATURES = ("Shape", "Size", "Colour")
# seeds 2 and 6 were the earlier test sets (each run once, then looked at), so they are burnt
# like seed 0; the third test seed, 8, was written here before any run on it
SETS = {
    "train": (0, 2, 72),
    "dev": (1, 2, 36),
    "dev3": (3, 2, 36),
    "old_test": (2, 2, 36),
    "old_test6": (6, 2, 36),
    "test": (8, 2, 36),
}
FRACTIONS = (0.25, 0.5, 0.75, 1.0)
THRESHOLD = 0.8
GRID = {"n_states": (8,), "ess": (1.0,), "scale": ("auto",)}
#: What each step of the goal needs the physics to do (the effect-based check)
GOAL_EFFECTS = {"push": "moved_far", "tap": "not_moved", "grasp": "lifted"}
CACHE = Path(__file__).resolve().parent / "results" / "cache"
OUT = Path(__file__).resolve().parent / "results"


def load(name: str) -> Any:
    """The simulated trials of one set (cached)."""
    from sim.datasets import affordances

    seed, people, trials = SETS[name]
    return affordances(
        n_people=people, n_trials=trials, random_state=seed, cache_dir=CACHE, progress=False
    )


def gesture_span(rec: Recording) -> tuple[int, int]:
    """First and one-past-last frame labelled with the trial's gesture."""
    idx = np.flatnonzero(np.asarray(rec.labels) == rec.meta["gesture"])
    return int(idx[0]), int(idx[-1]) + 1


def recognizer(recs: list[Recording], n_states: int, seed: int = 0) -> CompiledNetwork:
    """Gesture and rest units trained on their labelled segments, in one free loop."""
    pieces: dict[str, list[np.ndarray]] = {}
    for rec in recs:
        x = anticipation_features(rec)
        names, bounds = label_runs(np.asarray(rec.labels))
        for n, a, b in zip(names, bounds[:-1], bounds[1:], strict=True):
            key = str(n) if str(n) in GESTURES else "rest"
            pieces.setdefault(key, []).append(x[a:b])
    rng = np.random.default_rng(seed)
    units = {g: train_unit(g, pieces[g], n_states, random_state=rng) for g in GESTURES}
    units["rest"] = train_unit("rest", pieces["rest"], 3, random_state=rng)
    return CompiledNetwork(free_network(sorted(units)), units)


def features_of(row: Any) -> dict[str, str]:
    return {f: str(row[f]) for f in FEATURES}


def run_trials(ant: AffordanceAnticipator, data: Any) -> list[dict[str, Any]]:
    """Every trial streamed through the anticipator (in chunks of 10 frames, as live)."""
    out = []
    for rec, (_, row) in zip(data.recordings, data.table.iterrows(), strict=True):
        x = anticipation_features(rec)
        ant.reset()
        parts = [ant.update(x[i : i + 10], features_of(row)) for i in range(0, len(x), 10)]
        out.append(
            {
                "action": np.concatenate([p.action.values for p in parts]),
                "effect": np.concatenate([p.effect.values for p in parts]),
                "span": gesture_span(rec),
                "true_action": str(row["Action"]),
                "true_effect": str(row["Effect"]),
                "features": features_of(row),
                "object_id": rec.meta["object_id"],
                "x": x,
            }
        )
    return out


def frame_at(span: tuple[int, int], frac: float) -> int:
    a, b = span
    return a + max(int(np.ceil(frac * (b - a))) - 1, 0)


def scores(net: AffordanceNetwork, trials: list[dict[str, Any]]) -> dict[str, Any]:
    effects = list(net.states_["Effect"])
    actions = list(net.states_["Action"])
    truth_e = np.array([effects.index(t["true_effect"]) for t in trials])
    truth_a = np.array([actions.index(t["true_action"]) for t in trials])
    given = np.array(
        [
            np.argmax(net.query("Effect", {**t["features"], "Action": t["true_action"]}).values)
            for t in trials
        ]
    )
    prior = np.array([np.argmax(net.query("Effect", t["features"]).values) for t in trials])
    curve = {}
    for f in FRACTIONS:
        rows = [frame_at(t["span"], f) for t in trials]
        eff = np.array([np.argmax(t["effect"][r]) for t, r in zip(trials, rows, strict=True)])
        act = np.array([np.argmax(t["action"][r]) for t, r in zip(trials, rows, strict=True)])
        curve[f] = {
            "effect": float(np.mean(eff == truth_e)),
            "action": float(np.mean(act == truth_a)),
        }
    first = []
    for t, k in zip(trials, truth_e, strict=True):
        a, b = t["span"]
        hit = np.flatnonzero(t["effect"][:, k] >= THRESHOLD)
        hit = hit[hit < b]  # by the end of the gesture
        first.append((hit[0] - a) / (b - a) if hit.size else np.nan)
    first_arr = np.array(first)
    reached = ~np.isnan(first_arr)
    return {
        "n_trials": len(trials),
        "effect_given_true_action": float(np.mean(given == truth_e)),
        "effect_given_features_only": float(np.mean(prior == truth_e)),
        "curve": curve,
        "reached_share": float(reached.mean()),
        # a trial whose correct effect is already likely before the gesture starts (every
        # action does the same to that object) counts from the gesture's start: 0
        "first_fraction_mean": float(np.mean(np.clip(first_arr[reached], 0, None))),
        "first_fraction_median": float(np.median(np.clip(first_arr[reached], 0, None))),
        "before_start_share": float(np.mean(first_arr[reached] < 0)),
        # the goal's definition: a trial that never reaches p >= 0.8 during the gesture
        # counts as the whole duration (1.0)
        "first_fraction_strict": float(
            np.mean(np.where(reached, np.clip(first_arr, 0, None), 1.0))
        ),
    }


def strategy(ant: AffordanceAnticipator, data: Any, trials: list[dict[str, Any]]) -> dict:
    """Push-tap-grasp and tap-push-grasp episodes of held-out trials, monitored online."""
    persons = data.table.index.get_level_values("person").to_numpy()
    by: dict[tuple[int, str], list[int]] = {}
    for i, t in enumerate(trials):
        by.setdefault((int(persons[i]), t["true_action"]), []).append(i)
    episodes = []
    for p in sorted(set(persons.tolist())):
        n = min(len(by.get((p, g), [])) for g in GESTURES)
        for k in range(n):
            push, tap, grasp = (by[(p, g)][k] for g in ("push", "tap", "grasp"))
            episodes.append(("push_tap_grasp", [push, tap, grasp]))
            episodes.append(("tap_push_grasp", [tap, push, grasp]))
    out: dict[str, list[Any]] = {"push_tap_grasp": [], "tap_push_grasp": []}
    by_effect: list[tuple[Any, Any]] = []  # (first step the physics missed, first flag)
    for kind, idx in episodes:
        objects = {trials[i]["object_id"]: trials[i]["features"] for i in idx}
        goal = [
            (trials[i]["object_id"], g) for i, g in zip(idx, ("push", "tap", "grasp"), strict=True)
        ]
        monitor = StrategyMonitor(ant, goal, objects, on="action")
        flag = None
        for i in idx:
            monitor.begin(trials[i]["object_id"])
            x = trials[i]["x"]
            for c in range(0, len(x), 10):
                monitor.update(x[c : c + 10])
            if monitor.flags_ and flag is None:
                f = monitor.flags_[0]
                a, b = trials[idx[f.step]]["span"]
                flag = {"step": f.step, "fraction": (f.frame - a) / (b - a)}
        out[kind].append(flag)
        # the same episode judged by effects: the goal's steps need moved_far, not_moved,
        # lifted; the truth is what the physics measured on each trial
        wanted = [GOAL_EFFECTS[g] for g in ("push", "tap", "grasp")]
        goal_e = [(trials[i]["object_id"], w) for i, w in zip(idx, wanted, strict=True)]
        mon = StrategyMonitor(ant, goal_e, objects, on="effect")
        flag = None
        for i in idx:
            mon.begin(trials[i]["object_id"])
            x = trials[i]["x"]
            for c in range(0, len(x), 10):
                mon.update(x[c : c + 10])
            if mon.flags_ and flag is None:
                f = mon.flags_[0]
                a, b = trials[idx[f.step]]["span"]
                flag = {"step": f.step, "fraction": (f.frame - a) / (b - a)}
        missed = [trials[i]["true_effect"] != w for i, w in zip(idx, wanted, strict=True)]
        first_miss = missed.index(True) if any(missed) else None
        by_effect.append((first_miss, flag))
    bad = [(m, f) for m, f in by_effect if m is not None]
    good = [f for m, f in by_effect if m is None]
    # a flag is in time when it comes during (or before) the first step the physics missed
    in_time = [f is not None and f["step"] <= m for m, f in bad]
    frac = [f["fraction"] for m, f in bad if f is not None and f["step"] == m]
    # a push-tap-grasp episode that misses the goal does so because the physics did not do
    # what the right actions usually do (a heavy object that did not slide far): not the
    # person's fault, so a conservative monitor should not flag it
    kinds = [kind for kind, _ in episodes]
    physics = [
        f
        for k, (m, f) in zip(kinds, by_effect, strict=True)
        if k == "push_tap_grasp" and m is not None
    ]
    order = [(m, f) for k, (m, f) in zip(kinds, by_effect, strict=True) if k == "tap_push_grasp"]
    effect_check = {
        # (a tap never moved an object far in these trials, so every such episode misses)
        "tpg_flagged_in_time": float(
            np.mean([m is not None and f is not None and f["step"] <= m for m, f in order])
        ),
        "tpg_flag_fraction_mean": float(
            np.mean(
                [f["fraction"] for m, f in order if f is not None and f["step"] == m] or [np.nan]
            )
        ),
        "n_ptg_missed_by_physics": len(physics),
        "ptg_missed_by_physics_flagged": float(np.mean([f is not None for f in physics]))
        if physics
        else float("nan"),
        "n_episodes": len(by_effect),
        "n_missed": len(bad),
        "missed_flagged": float(np.mean([f is not None for _, f in bad])) if bad else float("nan"),
        "missed_flagged_in_time": float(np.mean(in_time)) if bad else float("nan"),
        "flag_fraction_mean": float(np.mean(frac)) if frac else float("nan"),
        "n_met": len(good),
        "met_false_flags": float(np.mean([f is not None for f in good])) if good else float("nan"),
    }
    wrong = out["tap_push_grasp"]
    right = out["push_tap_grasp"]
    fr = [f["fraction"] for f in wrong if f is not None and f["step"] == 0]
    return {
        "n_episodes": len(right),
        "tpg_flagged": float(np.mean([f is not None for f in wrong])),
        "tpg_flagged_first_action": float(
            np.mean([f is not None and f["step"] == 0 for f in wrong])
        ),
        "tpg_flag_fraction_mean": float(np.mean(fr)) if fr else float("nan"),
        "tpg_flag_fraction_median": float(np.median(fr)) if fr else float("nan"),
        "ptg_false_flags": float(np.mean([f is not None for f in right])),
        "by_effect": effect_check,
    }


def calibrated(units: Any, net: AffordanceNetwork, train: Any, scale: Any) -> AffordanceAnticipator:
    """The anticipator; with ``scale="auto"`` its evidence scale learned on the training trials
    (`AffordanceAnticipator.calibrate`, scored over every training gesture's own frames)."""
    ant = AffordanceAnticipator(units, net, evidence_scale=scale)
    if scale == "auto":
        ant.calibrate(
            [anticipation_features(r) for r in train.recordings],
            [str(a) for a in train.table["Action"]],
            spans=[gesture_span(r) for r in train.recordings],
        )
    return ant


def evaluate(
    name: str, n_states: int, ess: float, scale: Any, train: Any, units: Any = None
) -> tuple[dict, list, Any]:
    """Every figure of one set with one setting (``units``: a trained recognizer to reuse)."""
    t0 = time.perf_counter()
    data = load(name)
    net = AffordanceNetwork(equivalent_sample_size=ess).fit(train.table)
    if units is None:
        units = recognizer(train.recordings, n_states)
    ant = calibrated(units, net, train, scale)
    trials = run_trials(ant, data)
    res = scores(net, trials)
    res["strategy"] = strategy(ant, data, trials)
    res["settings"] = {
        "n_states": n_states,
        "ess": ess,
        "evidence_scale": scale,
        "evidence_scale_": ant.evidence_scale_,
    }
    res["seconds"] = time.perf_counter() - t0
    return res, trials, net


# ---------------------------------------------------------------------- figures
def plot_curve(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fr = [0.0, *FRACTIONS]
    curve = res["curve"]
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    base = res["effect_given_features_only"]
    ax.plot(fr, [base] + [curve[f]["effect"] for f in FRACTIONS], "o-", label="effect")
    ax.plot(fr, [1 / 3] + [curve[f]["action"] for f in FRACTIONS], "s--", label="action")
    ax.axhline(res["effect_given_true_action"], color="gray", ls=":", label="effect, true action")
    ax.axhline(base, color="gray", ls="-.", lw=0.8, label="effect, features only")
    ax.set_xlabel("fraction of the gesture's duration")
    ax.set_ylabel("accuracy (held-out people and objects)")
    ax.set_ylim(0, 1.02)
    ax.set_xticks(fr)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_trials(trials: list, net: AffordanceNetwork, path: Path, n: int = 4) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    picks: list[int] = []
    for g in GESTURES:
        picks += [i for i, t in enumerate(trials) if t["true_action"] == g][:1]
    picks.append(
        next(i for i, t in enumerate(trials) if t["true_action"] == "push" and i not in picks)
    )
    picks = picks[:n]
    fig, axes = plt.subplots(2, len(picks), figsize=(3.2 * len(picks), 4.6), sharex="col")
    for j, i in enumerate(picks):
        t = trials[i]
        a, b = t["span"]
        for row, key in enumerate(("action", "effect")):
            ax = axes[row, j]
            for k, lab in enumerate(net.states_["Action" if key == "action" else "Effect"]):
                ax.plot(t[key][:, k], label=str(lab))
            ax.axvspan(a, b, color="0.9", zorder=0)
            ax.set_ylim(-0.02, 1.02)
            if row == 0:
                ax.set_title(f"{t['true_action']} -> {t['true_effect']}", fontsize=9)
            if j == 0:
                ax.set_ylabel(f"p({key})")
            if j == len(picks) - 1:
                ax.legend(fontsize=6, loc="center right")
        axes[1, j].set_xlabel("frame (grey: the gesture)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_network(net: AffordanceNetwork, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cpt = net.cpt("Effect")  # (Effect, Action, Shape, Size, Colour)
    fig = plt.figure(figsize=(11, 5.2))
    g = fig.add_axes((0.01, 0.55, 0.22, 0.42))
    g.axis("off")
    pos = {"Action": (0.1, 0.8), "Shape": (0.4, 0.95), "Size": (0.7, 0.8), "Colour": (0.9, 0.55)}
    for name, (x, y) in pos.items():
        g.annotate("", (0.5, 0.2), (x, y - 0.05), arrowprops={"arrowstyle": "-|>", "color": "0.4"})
        g.text(x, y, name, ha="center", va="center", bbox={"boxstyle": "round", "fc": "w"})
    g.text(0.5, 0.15, "Effect", ha="center", va="center", bbox={"boxstyle": "round", "fc": "w"})
    g.set_xlim(0, 1)
    g.set_ylim(0, 1)
    for k, root in enumerate(("Action", "Shape", "Size", "Colour")):
        ax = fig.add_axes((0.03 + 0.055 * k, 0.08, 0.04, 0.38))
        p = net.cpt(root).values
        ax.bar(range(len(p)), p, color="C0")
        ax.set_xticks(
            range(len(p)), [str(s)[:3] for s in net.states_[root]], rotation=90, fontsize=6
        )
        ax.set_ylim(0, 1)
        ax.set_title(root, fontsize=7)
        ax.tick_params(labelsize=6)
    for k, a in enumerate(net.states_["Action"]):
        ax = fig.add_axes((0.36 + 0.2 * k, 0.1, 0.18, 0.8))
        table = cpt.sel(Action=a).values.reshape(cpt.shape[0], -1)
        im = ax.imshow(table, aspect="auto", vmin=0, vmax=1, cmap="viridis")
        ax.set_title(f"p(Effect | Action={a}, features)", fontsize=8)
        labels = [str(e) for e in net.states_["Effect"]] if k == 0 else []
        ax.set_yticks(range(cpt.shape[0]) if k == 0 else [], labels, fontsize=7)
        ax.set_xlabel("Shape x Size x Colour (24 kinds)", fontsize=7)
        ax.set_xticks([])
    fig.colorbar(im, cax=fig.add_axes((0.96, 0.1, 0.01, 0.8)))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--look", action="store_true", help="run the test set (once)")
    parser.add_argument("--n-states", type=int, default=None, help="fix the states per unit")
    parser.add_argument("--ess", type=float, default=None, help="fix the BDeu sample size")
    parser.add_argument(
        "--scale", type=float, default=None, help="fix the evidence scale (default: learned)"
    )
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    train = load("train")
    results: dict[str, Any] = {}
    grid = [
        (n, e, c)
        for n in ([args.n_states] if args.n_states else GRID["n_states"])
        for e in ([args.ess] if args.ess else GRID["ess"])
        for c in ([args.scale] if args.scale else GRID["scale"])
    ]
    names = ["dev", "dev3", "test"] if args.look else ["dev", "dev3"]
    if args.look and len(grid) != 1:
        parser.error(
            "--look needs the settings chosen on the development set: --n-states, --ess, --scale"
        )
    trained: dict[int, CompiledNetwork] = {}
    for name in names:
        for n, e, c in grid:
            if n not in trained:
                trained[n] = recognizer(train.recordings, n)
            res, trials, net = evaluate(name, n, e, c, train, trained[n])
            results[f"{name} n_states={n} ess={e:g} scale={c}"] = res
            print(json.dumps({"set": name, **res}, default=float), flush=True)
            if len(grid) == 1:
                plot_curve(res, args.out / f"affordance_curve_{name}.png")
                plot_trials(trials, net, args.out / f"affordance_trials_{name}.png")
                plot_network(net, args.out / f"affordance_network_{name}.png")
    name = "test" if args.look else "dev"
    with open(args.out / f"affordance_{name}.json", "w") as fh:
        json.dump(results, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
