"""The main job: the whole package on built-in simulated data, end to end.

Each stage is one short function that uses the public API as a user would:

1. `simulate`: DART peg-in-hole trials, brain-phantom targeting trials, tele-operated reaches
   and gesture/affordance table scenes (`sim.datasets`, cached so a second run reuses them);
2. `train_task_language`: a `TaskRecognizer` with its calibrated defaults
   (``insertion_penalty="auto"``) on the force/translation features of every user but one;
3. `evaluate_task_language`: leave-one-user-out (`bayes_intent.evaluation`), beside the
   published figures;
4. `decompose`: the Dirichlet-process proposal of the states of one unit
   (`bayes.decompose_task`);
5. `posterior`: the Bayesian posterior of one unit HMM (`bayes.build_bayesian_hmm`,
   `bayes.sample_posterior`) and its diagnostic report with verdicts (`reports`);
6. `replay`: a held-out recording streamed through `online.OnlineDecoder` (live
   segmentation), the `ActivityRecognizer`'s causal decisions on a targeting trial, and the
   tele-operation alarm of `online.EarlyPredictor`;
7. `anticipate`: an `AffordanceNetwork` learned from the table scenes and an
   `AffordanceAnticipator` that anticipates a gesture's effect while it unfolds.

Everything lands in one folder: ``index.html`` (self-contained: figures embedded, the
posterior report's verdicts, tables beside the published figures, links to the per-part
reports), ``results.json`` (every figure), ``models/`` (the saved models) and the
posterior's files.
"""

from __future__ import annotations

import base64
import html
import json
import time
import warnings
from collections.abc import Iterator
from concurrent.futures import Executor
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent.reports.page import Stage, label_strip, new_figure, png_base64, render_page

__all__ = ["FULL", "QUICK", "DemoSizes", "run_demo"]


@dataclass(frozen=True)
class DemoSizes:
    """How much the demo simulates and samples.

    Attributes
    ----------
    peg_users, peg_trials : int
        Peg-in-hole users (at least 2: one is held out) and trials per user.
    targeting_users : int
        Targeting users with one trial each (at least 2: the last one is replayed).
    teleop_trials : int
        Reaching trials of one tele-operator (two thirds train, the rest test).
    affordance_people, affordance_trials : int
        People of the table scenes (at least 2: the last one is held out) and trials each.
    dp_draws, draws, tune, chains : int
        Dirichlet-process draws per chain; NUTS draws, tuning steps and chains.
    stride : int
        Every ``stride``-th frame of a unit feeds the DP mixture and the posterior.
    """

    peg_users: int = 3
    peg_trials: int = 3
    targeting_users: int = 3
    teleop_trials: int = 24
    affordance_people: int = 2
    affordance_trials: int = 18
    dp_draws: int = 300
    draws: int = 500
    tune: int = 500
    chains: int = 4
    stride: int = 4


FULL = DemoSizes()
"""The sizes of ``make demo``."""
QUICK = DemoSizes(
    peg_users=2,
    peg_trials=2,
    targeting_users=2,
    teleop_trials=12,
    affordance_people=2,
    affordance_trials=9,
    dp_draws=100,
    draws=150,
    tune=150,
    chains=2,
    stride=8,
)
"""The sizes of ``demo --quick``."""

# What the published systems reported, shown beside the demo's own figures.
PUBLISHED = {
    "task_recognition": "84.3 % of frames (7 states, leave one trial out, 5 users × 10)",
    "task_sequence_accuracy": "97.62 %",
    "activity_accuracy": "0.892–0.913 per user (expert-trained)",
    "teleop_alarms": "0 false alarms / 0 missed, 4.1 s mean lead (distance features)",
}


# ---------------------------------------------------------------------- progress
class _Progress:
    """One line per stage (rich), timed; silent with ``show=False``."""

    def __init__(self, show: bool, quiet: bool) -> None:
        from rich.console import Console

        self.console = Console(quiet=quiet, stderr=False)
        self.show = show and not quiet
        self.seconds: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str, text: str) -> Iterator[None]:
        t0 = time.perf_counter()
        if self.show:
            with self.console.status(f"[bold]{text}"):
                yield
        else:
            yield
        self.seconds[name] = time.perf_counter() - t0
        self.console.print(f"[green]✓[/green] {text} ({self.seconds[name]:.1f} s)")

    def say(self, text: str) -> None:
        self.console.print(f"    {text}")


# ---------------------------------------------------------------------- 1. simulate
def simulate(
    sizes: DemoSizes, seed: int, cache: Path, executor: Executor | None, progress: bool
) -> dict[str, Any]:
    """Every data set of the demo (DART), from the cache when it is there."""
    import sim.datasets

    common: dict[str, Any] = {"cache_dir": cache, "executor": executor, "progress": progress}
    return {
        "peg": sim.datasets.peg_in_hole(sizes.peg_users, sizes.peg_trials, seed, **common),
        "targeting": sim.datasets.targeting(sizes.targeting_users, 1, seed, **common),
        "teleop": sim.datasets.teleop_reach(1, 1, sizes.teleop_trials, random_state=seed, **common),
        "affordances": sim.datasets.affordances(
            sizes.affordance_people, sizes.affordance_trials, random_state=seed, **common
        ),
    }


# ---------------------------------------------------------------------- 2-3. task language
def _peg_split(peg: list[Any]) -> tuple[list[Any], list[Any]]:
    """Training users and the held-out (last) user."""
    last = peg[-1].meta["user"]
    return [r for r in peg if r.meta["user"] != last], [r for r in peg if r.meta["user"] == last]


def train_task_language(peg: list[Any], seed: int, executor: Executor | None) -> Any:
    """Unit HMMs under the free task grammar, with the calibrated insertion penalty."""
    from bayes_intent.features import force_translation
    from bayes_intent.recognize import TaskRecognizer

    train, _ = _peg_split(peg)
    recognizer = TaskRecognizer(insertion_penalty="auto", random_state=seed, executor=executor)
    return recognizer.fit([force_translation(r) for r in train], [r.labels for r in train])


def evaluate_task_language(peg: list[Any], seed: int, executor: Executor | None) -> Stage:
    """Leave one user out: train on the other users, recognize the held-out one's trials."""
    from bayes_intent.evaluation import (
        cross_validate,
        htk_scores,
        leave_one_group_out,
        sample_accuracy,
        sequence_accuracy,
    )
    from bayes_intent.features import force_translation
    from bayes_intent.recognize import TaskRecognizer

    xs = [force_translation(r) for r in peg]
    ys = [np.asarray(r.labels) for r in peg]
    users = [r.meta["user"] for r in peg]
    folds = leave_one_group_out(users)
    cv = cross_validate(TaskRecognizer(random_state=seed), xs, ys, folds, executor=executor)

    def runs(lab: np.ndarray) -> list[str]:
        lab = np.asarray(lab).astype(str)
        return list(lab[np.r_[True, lab[1:] != lab[:-1]]])

    rows, per_fold = [], []
    for (_, te), score in zip(folds, cv.scores, strict=True):
        truth, pred = [ys[i] for i in te], [cv.predictions[i] for i in te]
        htk = htk_scores([runs(t) for t in truth], [runs(p) for p in pred])
        fold = {
            "user": users[te[0]],
            "n_test": len(te),
            "sample_accuracy": 100 * float(score),
            "sequence_accuracy": 100 * sequence_accuracy(truth, pred),
            "corr": float(htk.correct),
            "acc": float(htk.accuracy),
        }
        per_fold.append(fold)
        rows.append(
            [f"user {fold['user']}", str(len(te))]
            + [f"{fold[k]:.1f} %" for k in ("sample_accuracy", "sequence_accuracy", "corr", "acc")]
        )
    mean = {
        k: float(np.mean([f[k] for f in per_fold]))
        for k in per_fold[0]
        if k not in ("user", "n_test")
    }
    pooled = 100 * sample_accuracy(ys, cv.predictions)
    rows.append(
        ["mean over users", str(len(peg))]
        + [f"{mean[k]:.1f} %" for k in ("sample_accuracy", "sequence_accuracy", "corr", "acc")]
    )
    rows.append(
        [
            "published",
            "",
            PUBLISHED["task_recognition"],
            PUBLISHED["task_sequence_accuracy"],
            "",
            "",
        ]
    )
    stage = Stage("Task language, leave one user out")
    stage.figures = {"folds": per_fold, "mean": mean, "pooled_sample_accuracy": pooled}
    stage.tables.append(
        (
            "Peg-in-hole recognition through the free task network (per held-out user)",
            ["fold", "trials", "sample accuracy", "sequence accuracy", "%Corr", "%Acc"],
            rows,
        )
    )
    stage.notes.append(
        "The published figures are leave-one-trial-out on 5 users × 10 trials of real data; "
        "the demo holds out whole users of a small simulated set, a harder protocol on less data."
    )
    return stage


# ---------------------------------------------------------------------- 4-5. Bayesian layer
def _unit_rows(
    peg: list[Any], unit: str, stride: int, columns: slice = slice(None)
) -> list[np.ndarray]:
    """Every ``stride``-th force/translation row (``columns`` of it) of every ``unit`` run."""
    from bayes_intent.features import force_translation

    out = []
    for rec in peg:
        x = force_translation(rec)[:, columns]
        out += [x[a:b:stride] for lab, a, b in rec.segments() if lab == unit and b - a > stride]
    return out


# The posterior models force and torque only. The seventh feature, the translation magnitude,
# is exactly zero up to rounding (1e-9 m) while the peg rests at the end of INSERT; EM keeps
# a variance floor, the Bayesian model has none, so that state's standard deviation slides
# toward the rounding noise, chains drift along it and never agree (R-hat 1.44, E-BFMI 0.11
# at the full sizes). Without it the same sampler passes every gate.
_POSTERIOR_COLUMNS = slice(0, 6)


def decompose(peg: list[Any], sizes: DemoSizes, seed: int) -> tuple[Any, Stage]:
    """How many states does the POSITION unit need? The Dirichlet process proposes."""
    from bayes_intent.bayes import decompose_task

    seqs = _unit_rows(peg, "POSITION", sizes.stride)
    dec = decompose_task(
        seqs,
        covariance_type="diag",
        random_state=seed,
        draws=sizes.dp_draws,
        tune=sizes.dp_draws // 2,
        chains=2,
    )
    stage = Stage("Dirichlet-process decomposition of the POSITION unit")
    pmf = dec.n_states_pmf
    stage.figures = {
        "unit": "POSITION",
        "n_rows": int(sum(len(s) for s in seqs)),
        "n_states": int(dec.n_states),
        "n_states_pmf": [float(p) for p in pmf],
    }
    fig, ax = new_figure(1, 1, size=(5.0, 2.6))
    ax[0, 0].bar(np.arange(len(pmf)), pmf, color="tab:blue")
    ax[0, 0].set(
        xlabel="occupied components",
        ylabel="posterior probability",
        title=f"proposed: {dec.n_states} states",
    )
    stage.images["number of states"] = png_base64(fig)
    stage.notes.append(
        f"{stage.figures['n_rows']} feature rows of the POSITION runs; the proposal is a "
        f"{dec.n_states}-state GaussianHMM (saved as models/position_dp_hmm.json)."
    )
    return dec, stage


def posterior(peg: list[Any], sizes: DemoSizes, seed: int, out: Path) -> Stage:
    """The posterior of a 2-state INSERT unit (force and torque), diagnostics and verdicts."""
    from bayes_intent import bayes
    from bayes_intent.features import FORCE_TRANSLATION_NAMES
    from bayes_intent.reports import posterior_report, save_posterior

    seqs = _unit_rows(peg, "INSERT", sizes.stride, _POSTERIOR_COLUMNS)
    model = bayes.build_bayesian_hmm(seqs, 2, topology="left-right", priors="default")
    idata = bayes.sample_posterior(
        model,
        draws=sizes.draws,
        tune=sizes.tune,
        chains=sizes.chains,
        random_seed=seed,
        progressbar=False,
    )
    folder = out / "posterior"
    folder.mkdir(parents=True, exist_ok=True)
    save_posterior(idata, folder / "insert.nc")
    report = posterior_report(idata, folder / "report.html", title="INSERT unit, 2 states")
    stage = Stage("Bayesian posterior of the INSERT unit")
    stage.figures = {
        "n_rows": int(sum(len(s) for s in seqs)),
        "features": list(FORCE_TRANSLATION_NAMES[_POSTERIOR_COLUMNS]),
        "sampler": str(idata.posterior.attrs.get("sampler", "")),
        "passed": bool(report.passed),
        "reasons": list(report.reasons),
        "notes": list(report.notes),
        "diagnostics": _plain(report.diagnostics),
    }
    verdict = "PASS" if report.passed else "FAIL"
    stage.notes.append(
        f"Convergence verdict: <b>{verdict}</b>"
        + ("" if report.passed else " — " + "; ".join(html.escape(r) for r in report.reasons))
    )
    stage.notes += [html.escape(n) for n in report.notes]
    stage.notes.append(
        "Features: force and torque (6). The translation magnitude is left out here: it is "
        "zero up to rounding while the peg rests, and with no variance floor in the Bayesian "
        "model that state's standard deviation has no lower bound the data can fix, so chains "
        "do not agree on it (R-hat 1.44 at these sizes with it)."
    )
    for name, png in report.figures.items():
        if name in ("trace", "segmentation", "rank"):
            stage.images[f"report: {name}"] = base64.b64encode(Path(png).read_bytes()).decode()
    stage.links = {
        "full posterior report": "posterior/report.html",
        "posterior draws (netCDF)": "posterior/insert.nc",
    }
    return stage


def _plain(value: Any) -> Any:
    """Plain JSON values (numpy scalars and arrays made Python)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


# ---------------------------------------------------------------------- 6. online replay
def replay_task(task: Any, peg: list[Any]) -> Stage:
    """A held-out trial streamed in 0.1 s chunks: each segment is reported once it is final."""
    from bayes_intent.features import force_translation
    from bayes_intent.online import OnlineDecoder

    _, held_out = _peg_split(peg)
    rec = held_out[0]
    x, chunk = force_translation(rec), max(int(rec.rate // 10), 1)
    decoder = OnlineDecoder(task)
    live = []  # (time the segment became final, segment)
    for a in range(0, len(x), chunk):
        live += [(min(a + chunk, len(x)), s) for s in decoder.update(x[a : a + chunk])]
    live += [(len(x), s) for s in decoder.flush()]
    frames = np.concatenate([[s.label] * (s.end - s.start) for _, s in live])
    accuracy = float(np.mean(frames == np.asarray(rec.labels).astype(str)))
    latency = [(now - s.end) / rec.rate for now, s in live]
    stage = Stage("Online replay: live segmentation of a held-out peg-in-hole trial")
    stage.figures = {
        "recording": f"user {rec.meta['user']} trial {rec.meta['trial']}",
        "sample_accuracy": 100 * accuracy,
        "segments": [
            {
                "label": s.label,
                "start_s": s.start / rec.rate,
                "end_s": s.end / rec.rate,
                "final_at_s": now / rec.rate,
            }
            for now, s in live
        ],
        "median_latency_s": float(np.median(latency)),
    }
    names = list(dict.fromkeys(str(v) for v in rec.labels))
    fig, ax = new_figure(3, 1, size=(8.0, 3.6))
    ax[0, 0].plot(np.arange(len(x)) / rec.rate, x, lw=0.7)
    ax[0, 0].set(ylabel="features", xticks=[])
    label_strip(ax[1, 0], rec.labels, rec.rate, names)
    ax[1, 0].set_ylabel("truth", rotation=0, ha="right")
    label_strip(ax[2, 0], frames, rec.rate, names)
    ax[2, 0].set_ylabel("live", rotation=0, ha="right")
    ax[2, 0].set_xlabel("time (s)")
    for now, _ in live:
        ax[2, 0].axvline(now / rec.rate, color="k", lw=0.5, alpha=0.4)
    stage.images["live segmentation (lines: when each segment became final)"] = png_base64(fig)
    stage.tables.append(
        (
            "Segments as they were committed",
            ["unit", "from (s)", "to (s)", "final at (s)"],
            [
                [
                    s.label,
                    f"{s.start / rec.rate:.2f}",
                    f"{s.end / rec.rate:.2f}",
                    f"{now / rec.rate:.2f}",
                ]
                for now, s in live
            ],
        )
    )
    stage.notes.append(
        f"{100 * accuracy:.1f} % of the frames right; median latency "
        f"{stage.figures['median_latency_s']:.2f} s after a segment's end."
    )
    return stage


def replay_activity(targeting: list[Any], seed: int) -> tuple[Any, Stage]:
    """The activity recognizer trained on the other users, its causal decisions on one trial."""
    from bayes_intent.evaluation import confusion_matrix, sample_accuracy
    from bayes_intent.recognize import ActivityRecognizer

    train, rec = targeting[:-1], targeting[-1]
    # 20 components at most: the demo's few trials do not support the default 50
    recognizer = ActivityRecognizer(max_components=20, random_state=seed).fit(train)
    stream = recognizer.stream()
    decisions = stream.update(recognizer.transform(rec))
    frames = recognizer.predict(rec)
    accuracy = sample_accuracy([rec.labels], [frames])
    counts, names = confusion_matrix([rec.labels], [frames])
    changes = [
        (d.index + recognizer.lag_, d.label, d.confidence)
        for k, d in enumerate(decisions)
        if k == 0 or d.label != decisions[k - 1].label
    ]
    stage = Stage("Online replay: the activity recognizer on a held-out targeting trial")
    stage.figures = {
        "components": int(recognizer.n_components_),
        "sample_accuracy": float(accuracy),
        "confusion": {"labels": [str(n) for n in names], "counts": counts.tolist()},
        "changes": [
            {"time_s": i / rec.rate, "label": str(lab), "confidence": float(c)}
            for i, lab, c in changes
        ],
    }
    fig, ax = new_figure(2, 1, size=(8.0, 1.8))
    order = [str(n) for n in names]
    label_strip(ax[0, 0], rec.labels, rec.rate, order)
    ax[0, 0].set_ylabel("truth", rotation=0, ha="right")
    label_strip(ax[1, 0], frames, rec.rate, order)
    ax[1, 0].set_ylabel("decided", rotation=0, ha="right")
    ax[1, 0].set_xlabel("time (s)")
    stage.images["activities (" + ", ".join(order) + " in the colours' order)"] = png_base64(fig)
    rows = [[order[i], *(str(int(c)) for c in counts[i])] for i in range(len(order))]
    stage.tables.append(("Confusion (frames; rows: truth)", ["truth \\ decided", *order], rows))
    stage.notes.append(
        f"{recognizer.n_components_} mixture components; {accuracy:.3f} of the frames right "
        f"(published: {PUBLISHED['activity_accuracy']}); {len(changes)} decision changes."
    )
    return recognizer, stage


def _reach(rec: Any) -> tuple[np.ndarray, tuple[float, str]]:
    """Distances to both rails up to the grasp (relative to the start), and the event."""
    cols = [rec.channels.index(c) for c in ("dist_rail_vertical", "dist_rail_horizontal")]
    stop = max(int(np.searchsorted(rec.time, rec.meta["grasp_time"])), 2)
    x = rec.data[:stop, cols]
    return x - x[0], (float(rec.meta["grasp_time"] - rec.time[0]), str(rec.meta["target"]))


def replay_alarm(teleop: list[Any], seed: int) -> Stage:
    """Early prediction of the rail a tele-operator reaches for, and its alarms."""
    from bayes_intent.hmm import GaussianHMM
    from bayes_intent.online import EarlyPredictor

    n_train = 2 * len(teleop) // 3
    reaches = [_reach(r) for r in teleop]
    train, test = reaches[:n_train], reaches[n_train:]
    models = {}
    for k, target in enumerate(("vertical", "horizontal")):
        seqs = [x for x, (_, t) in train if t == target]
        models[target] = GaussianHMM(3, topology="left-right", random_state=seed + k).fit(seqs)
    rate = float(teleop[0].rate)
    predictor = EarlyPredictor(models, "viterbi", votes=3, rate=rate)
    predictor.tune([x for x, _ in train], [e for _, e in train])
    stats = predictor.statistics([x for x, _ in test], [e for _, e in test])
    x, (grasp, target) = test[0]
    predictor.reset()
    step = predictor.update(x)
    stage = Stage("Online replay: the tele-operation alarm")
    stage.figures = {
        "n_train": len(train),
        "n_test": len(test),
        "statistics": _plain(stats.to_dict()),
        "replayed": {
            "target": target,
            "grasp_s": grasp,
            "alarms": [{"time_s": a.time, "target": str(a.target)} for a in step.alarms],
        },
    }
    fig, ax = new_figure(1, 1, size=(6.5, 2.6))
    t = np.arange(len(x)) / rate
    for j, name in enumerate(predictor.targets):
        ax[0, 0].plot(t, step.confidence[:, j], label=f"{name} rail")
    for a in step.alarms:
        ax[0, 0].axvline(a.time, color="r", ls="--", lw=1)
    ax[0, 0].axvline(grasp, color="k", lw=1)
    ax[0, 0].set(
        xlabel="time (s)",
        ylabel="confidence",
        title=f"reach for the {target} rail (black: grasp, red: alarm)",
    )
    ax[0, 0].legend(loc="lower right")
    stage.images["alarm on a held-out reach"] = png_base64(fig)
    s = stats
    lead = "–" if s.mean_lead is None else f"{s.mean_lead:.2f} s"
    stage.tables.append(
        (
            "Alarms on the held-out reaches",
            ["", "trials", "hits", "false alarms", "missed", "mean lead"],
            [
                ["demo", str(s.n_trials), str(s.n_hits), str(s.n_false), str(s.n_missed), lead],
                ["published", "", "", "", "", PUBLISHED["teleop_alarms"]],
            ],
        )
    )
    return stage


# ---------------------------------------------------------------------- 7. affordances
def anticipate(affordances: Any, seed: int) -> tuple[Any, Any, Stage]:
    """Learn the network from the scenes of all but the last person; anticipate on theirs."""
    from bayes_intent.affordance import (
        DEFAULT_STATES,
        AffordanceAnticipator,
        AffordanceNetwork,
    )
    from bayes_intent.features import anticipation_features
    from bayes_intent.recognize import TaskRecognizer

    recs, table = affordances.recordings, affordances.table
    last = recs[-1].meta["person"]
    train = [i for i, r in enumerate(recs) if r.meta["person"] != last]
    test = [i for i, r in enumerate(recs) if r.meta["person"] == last]
    # Action and Size -> Effect: a few dozen scenes cannot fill the default network's 72
    # parent configurations (Shape and Colour too); the benchmark learns that one from more
    features = ("Size",)
    structure = [("Action", "Effect"), *((f, "Effect") for f in features)]
    states = {v: DEFAULT_STATES[v] for v in ("Action", *features, "Effect")}  # all, seen or not
    network = AffordanceNetwork(structure, states).fit(
        table.iloc[train][["Action", *features, "Effect"]]
    )
    actions = [str(a) for a in network.states_["Action"]]

    def unit_labels(rec: Any) -> np.ndarray:  # the gesture's frames, and rest around them
        lab = np.asarray(rec.labels).astype(str)
        return np.where(np.isin(lab, actions), lab, "rest")

    gestures = TaskRecognizer(4, silence=False, insertion_penalty=0.0, random_state=seed)
    gestures.fit(
        [anticipation_features(recs[i]) for i in train], [unit_labels(recs[i]) for i in train]
    )
    anticipator = AffordanceAnticipator(gestures, network, evidence_scale=0.1)
    hits, curves = [], []
    for i in test:
        row = table.iloc[i]
        anticipator.reset()
        out = anticipator.update(anticipation_features(recs[i]), {f: row[f] for f in features})
        effect = out.effect.values
        hits.append(str(out.effect.Effect.values[effect[-1].argmax()]) == str(row["Effect"]))
        curves.append((i, out))
    i, out = curves[0]
    row, rec = table.iloc[i], recs[i]
    stage = Stage("Affordances: anticipating a gesture's effect")
    stage.figures = {
        "n_train": len(train),
        "n_test": len(test),
        "effect_accuracy_at_end": float(np.mean(hits)),
        "structure": [list(edge) for edge in structure],
        "shown": {
            "action": str(row["Action"]),
            "effect": str(row["Effect"]),
            **{f: str(row[f]) for f in features},
        },
    }
    fig, ax = new_figure(2, 1, size=(8.0, 4.2))
    t = np.arange(out.effect.shape[0]) / rec.rate
    for name in out.action.coords[out.action.dims[1]].values:
        ax[0, 0].plot(t, out.action.sel({out.action.dims[1]: name}), label=str(name))
    ax[0, 0].set(ylabel="p(action)", xticks=[])
    ax[0, 0].legend(loc="upper left", fontsize=7)
    for name in out.effect.Effect.values:
        ax[1, 0].plot(t, out.effect.sel(Effect=name), label=str(name))
    ax[1, 0].set(xlabel="time (s)", ylabel="p(effect)")
    ax[1, 0].legend(loc="upper left", fontsize=7)
    span = np.flatnonzero(np.asarray(rec.labels).astype(str) == str(row["Action"]))
    for a in ax[:, 0]:
        if span.size:
            a.axvspan(span[0] / rec.rate, span[-1] / rec.rate, color="0.9")
    title = (
        f"{row['Action']} on a {row['Size']} {row['Colour']} {row['Shape']}: "
        f"effect {row['Effect']} (grey: the gesture)"
    )
    ax[0, 0].set_title(title)
    stage.images["anticipation while the gesture unfolds"] = png_base64(fig)
    stage.notes.append(
        f"Network learned from {len(train)} scenes; on the held-out person's {len(test)} "
        f"trials the effect most probable at the last frame is right in "
        f"{100 * np.mean(hits):.0f} %."
    )
    return network, gestures, stage


def _save_models(out: Path, models: dict[str, Any]) -> list[str]:
    """Each model in its own save format under ``models/``; the header files, relative."""
    folder = out / "models"
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, model in models.items():
        path = model.save(folder / name)
        written.append(Path(path).relative_to(out).as_posix())
    return written


def run_demo(
    out_dir: str | Path = "results/demo",
    *,
    quick: bool = False,
    sizes: DemoSizes | None = None,
    random_state: int = 0,
    progress: bool = True,
    quiet: bool = False,
    cache_dir: str | Path | None = None,
    executor: Executor | None = None,
) -> dict[str, Any]:
    """Run the main job and write ``index.html``, ``results.json`` and the models.

    Parameters
    ----------
    out_dir : str or Path
        Output folder.
    quick : bool
        The smaller `QUICK` sizes (about a minute once the data are simulated).
    sizes : DemoSizes, optional
        Other sizes (overrides ``quick``).
    random_state : int
        Seed of the simulations and of every fit.
    progress : bool
        Show a spinner per stage and the simulators' progress bars.
    quiet : bool
        Print nothing.
    cache_dir : str or Path, optional
        Simulated data sets are cached here (default ``<out_dir>/cache``), so a second run
        does not simulate again.
    executor : concurrent.futures.Executor, optional
        Runs the simulations, the folds and the inner penalty folds in parallel.

    Returns
    -------
    dict
        What ``results.json`` holds: every stage's figures, the timings and the files.

    Examples
    --------
    >>> results = run_demo("results/demo", quick=True)  # doctest: +SKIP
    >>> results["task_language"]["mean"]["sample_accuracy"]  # doctest: +SKIP
    """
    sizes = sizes or (QUICK if quick else FULL)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(cache_dir) if cache_dir is not None else out / "cache"
    p = _Progress(progress, quiet)
    seed = int(random_state)
    p.console.rule("[bold]bayes_intent demo" + (" (quick)" if quick else ""))
    with warnings.catch_warnings():
        # short EM runs on small sets warn that they stopped at n_iter; the demo's figures
        # already show how good the fits are
        warnings.simplefilter("ignore")
        with p.stage(
            "simulate", "simulating (DART) peg-in-hole, targeting, tele-operation and table scenes"
        ):
            data = simulate(sizes, seed, cache, executor, progress and not quiet)
        with p.stage("train", "training the task language (insertion penalty: auto)"):
            task = train_task_language(data["peg"], seed, executor)
        p.say(f"units {sorted(task.units_)}; insertion penalty {task.insertion_penalty_:g}")
        with p.stage("evaluate", "leave-one-user-out evaluation"):
            evaluation = evaluate_task_language(data["peg"], seed, executor)
        p.say(f"mean sample accuracy {evaluation.figures['mean']['sample_accuracy']:.1f} %")
        with p.stage("decompose", "Dirichlet-process decomposition of POSITION"):
            dec, decomposition = decompose(data["peg"], sizes, seed)
        with p.stage("posterior", "Bayesian posterior of the INSERT unit and its report"):
            bayesian = posterior(data["peg"], sizes, seed, out)
        p.say(f"posterior: {'PASS' if bayesian.figures['passed'] else 'FAIL'}")
        with p.stage("online", "online replay: live segmentation, activities, alarms"):
            live = replay_task(task, data["peg"])
            activity, activities = replay_activity(data["targeting"], seed)
            alarm = replay_alarm(data["teleop"], seed)
        with p.stage("affordance", "affordance anticipation"):
            network, gestures, afford = anticipate(data["affordances"], seed)
    stages = [evaluation, decomposition, bayesian, live, activities, alarm, afford]
    models = _save_models(
        out,
        {
            "task_recognizer": task,
            "position_dp_hmm": dec.to_hmm(),
            "activity_recognizer": activity,
            "affordance_network": network,
            "gesture_recognizer": gestures,
        },
    )
    summary = {
        "description": (
            f"Seed {seed}, {'quick' if quick else 'full'} sizes: {asdict(sizes)}. Every "
            "data set is simulated with DART by sim.datasets; every model is the package's "
            "public API."
        ),
        "seconds": dict(p.seconds),
        "models": models,
    }
    keys = [
        "task_language",
        "decomposition",
        "posterior",
        "online_segmentation",
        "activity",
        "teleop_alarm",
        "affordance",
    ]
    results = {
        "seed": seed,
        "quick": quick,
        "sizes": asdict(sizes),
        "seconds": dict(p.seconds),
        "models": models,
        "training": {
            "units": sorted(task.units_),
            "insertion_penalty": float(task.insertion_penalty_),
            "n_train": len(_peg_split(data["peg"])[0]),
        },
        **{k: st.figures for k, st in zip(keys, stages, strict=True)},
    }
    results = _plain(results)  # plain JSON values: what the file holds is what is returned
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    (out / "index.html").write_text(render_page(stages, summary), encoding="utf-8")
    p.console.rule("[bold]done")
    p.console.print(f"total {sum(p.seconds.values()):.0f} s; wrote")
    for name in ["index.html", "results.json", "posterior/report.html", *models]:
        p.console.print(f"  {out / name}")
    return results
