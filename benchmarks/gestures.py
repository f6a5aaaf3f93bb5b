"""Continuous gesture recognition on simulated skeleton sequences (issue: task language).

Three model types decode whole recordings of gesture sequences (push, tap, grasp with rest
and non-gesture motion between them):

* ``gmm``: the gesture units and a one-state GMM garbage filler trained on non-gesture frames;
* ``hmm``: the gesture units and a 3-state ergodic HMM garbage filler;
* ``merged``: gesture, rest and non-gesture units merged into one loop network (entry into
  the first state of any unit from the last state of any other), decoded by Viterbi.

Protocol: leave-one-person-out over the simulated people (default 5 people, 8 sequences per
scene each; ``--people 8 --sequences 6`` is the larger run reported too, and ``--seed 2
--people 8 --sequences 6`` the set held out until the configuration was frozen).
``--extra 1 8 6`` also trains every fold on the development people (seed 1), who are never
tested. The insertion penalty is chosen per fold by an inner leave-one-person-out over the
fold's tested-set training people only; the features, the unit structure, the states per
gesture and the mixtures were fixed on development people (seeds 1 and 3), never on tested
people (seeds 0, 2 and 4; seed 4 was first run with both feature sets). ``--phases reach
retract`` splits every gesture into a reach, the gesture proper and a retraction, the first
and last shared by all gestures (tried on the development people, not adopted).

A sequence counts as correct when its decoded gesture sequence (every gesture occurrence,
in order) equals the performed one. The wrong strategy check parses the required order
``push tap grasp`` as a grammar and flags every decoded sequence the grammar rejects.

Two feature sets (``--features``): ``object`` (the default, `gesture_features`) watches what
the objects do near the hand (their lift and slide since the start), so it partly observes
an action's effect; ``hand`` keeps the objects' starting positions only, the set an
anticipation claim must use (the affordance benchmark's own recognizer uses the hand-only
`bayes_intent.features.anticipation_features`).

Run ``python -m benchmarks.gestures`` (1-2 minutes on two cores for 5 people, 3-4 for 8,
plus 2-3 minutes to simulate the data the first time; they are cached under
``benchmarks/results/cache``).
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
from bayes_intent.features.skeleton import skeleton_features
from bayes_intent.network import (
    CompiledNetwork,
    as_network,
    free_network,
    gmm_garbage,
    hmm_garbage,
    label_runs,
    parse,
    spotting_network,
    train_unit,
)
from bayes_intent.network.units import UnitHMM

GESTURES = ("tap", "grasp", "push")
OBJECTS = ("mug", "bottle", "box")
REQUIRED = "push tap grasp"
GARBAGE = "__garbage__"
PHASES = ("reach", "retract")  # shared by every gesture
# Nominal durations of a gesture's pieces as the simulation plans them
# (``sim.human.gesture_plans.add_gesture``): reach, gesture proper, retraction; a grasp that
# carries the object to the goal takes `_CARRY` longer.
_PLAN = {"reach": 1.0, "tap": 0.22 + 0.25, "push": 0.8 + 0.12 + 0.3, "retract": 0.9}
_PLAN["grasp"] = 0.35 + 0.5 + 0.3 + 0.5 + 0.3 + 0.3
_CARRY = 0.9 - 0.3
KINDS = ("gmm", "hmm", "merged")
PENALTIES = (0.0, -15.0, -30.0, -60.0, -100.0)
CACHE = Path(__file__).resolve().parent / "results" / "cache"
# the development people (seed 1), which ``--extra 1 8 6`` adds to every fold's training data
EXTRA = (1, 8, 6)
N_PHASE = 4  # states of the shared reach and retract units


def _smooth(x: np.ndarray, width: int = 5) -> np.ndarray:
    """Centred moving average per column (edges padded with the edge value)."""
    k = np.ones(width) / width
    xp = np.pad(x, ((width // 2, width // 2), (0, 0)), mode="edge")
    return np.stack([np.convolve(xp[:, j], k, mode="valid") for j in range(x.shape[1])], 1)


def _cols(rec: Recording, names: Sequence[str]) -> np.ndarray:
    return rec.data[:, [rec.channels.index(n) for n in names]]


def gesture_features(rec: Recording, object_motion: bool = True) -> np.ndarray:
    """Right-arm skeleton features plus what the tracked objects do near the hand.

    Columns: torso-centred, shoulder-scaled elbow/wrist/hand positions and velocities (18),
    the log distance from the hand to the nearest object, and that object's lift along the
    body's up axis and horizontal slide from where it started (both arcsinh-compressed at
    1 cm), so a lift, a slide and a touch without motion look different; the hand's way
    from rest toward the nearest object (`rest_path_features`, 3: progress, height, side);
    last, the hand's position relative to the nearest object in the body frame (3, in
    shoulder widths, tanh-compressed beyond about 0.3), so the approach and the contact
    look alike wherever the person sits and whichever object is acted on.

    With ``object_motion=False`` (the hand-only set, for anticipating an effect rather than
    observing it), every object is where it stood at the first frame: the nearest object,
    the distance, the rest path and the relative position use those starting positions, and
    the lift and slide columns are left out (25 columns), so nothing the objects do after
    the start enters.

    Parameters
    ----------
    rec : Recording
        A tracker recording with object channels (``physics=True``).
    object_motion : bool, default True
        Whether the objects' motion enters (False: the hand-only set).

    Returns
    -------
    ndarray of shape (n_samples, 27), or (n_samples, 25) with ``object_motion=False``
    """
    arm = skeleton_features(rec, ("elbow_right", "wrist_right", "hand_right"), velocities=True)
    hand = _cols(rec, ["hand_right_x", "hand_right_y", "hand_right_z"])
    pos = np.stack([_cols(rec, [f"object_{o}_{a}" for a in "xyz"]) for o in OBJECTS], 1)
    if not object_motion:
        pos = np.broadcast_to(pos[:1], pos.shape)
    up = _cols(rec, ["neck_x", "neck_y", "neck_z"]) - _cols(rec, ["spine_x", "spine_y", "spine_z"])
    up = up[:10].mean(0)
    up /= np.linalg.norm(up)
    dist = np.linalg.norm(hand[:, None, :] - pos, axis=2)
    near = np.argmin(dist, 1)
    rows = np.arange(rec.n_samples)
    moved = pos - pos[0]
    lift = moved @ up
    slide = np.linalg.norm(moved - lift[..., None] * up, axis=2)
    extra = np.stack(
        [
            np.log(dist.min(1) + 0.02),
            np.arcsinh(lift[rows, near] / 0.01),
            np.arcsinh(slide[rows, near] / 0.01),
        ],
        1,
    )
    if not object_motion:
        extra = extra[:, :1]
    rel = (hand - pos[rows, near]) @ _body_axes(rec, up).T
    width = _shoulder_width(rec)
    rel = 0.3 * np.tanh(rel / (0.3 * width))
    path = rest_path_features(hand, pos[rows, near], up, width)
    return np.concatenate([arm, extra, path, rel], 1)


def rest_path_features(
    hand: np.ndarray, target: np.ndarray, up: np.ndarray, scale: float, n_rest: int = 10
) -> np.ndarray:
    """Where the hand is on its way from rest to an object.

    The rest position is the mean of the first ``n_rest`` frames (every recording starts at
    rest). Columns: the progress along the straight line from rest to the target (0 at rest,
    1 at the target, clipped to [-1, 2]), the height gained since rest along ``up``, and the
    horizontal distance from that line (both in units of ``scale``). Unlike positions
    relative to the torso or to the object, these depend little on where the person sits
    relative to the objects, so a tap and a push of an object close to the hand's rest
    position differ by how the hand gets there (over the top or straight in) for everyone.

    Parameters
    ----------
    hand : ndarray of shape (n_samples, 3)
        Hand positions.
    target : ndarray of shape (n_samples, 3)
        The object of each frame (e.g. the nearest one).
    up : ndarray of shape (3,)
        Unit vertical axis.
    scale : float
        Length unit of the height and side columns (e.g. the shoulder width).
    n_rest : int, default 10
        Frames averaged for the rest position.

    Returns
    -------
    ndarray of shape (n_samples, 3)
    """
    hand = np.asarray(hand, dtype=float)
    target = np.asarray(target, dtype=float)
    if hand.ndim != 2 or hand.shape[1] != 3 or target.shape != hand.shape:
        raise ValueError(
            f"`hand` and `target` must both have shape (n_samples, 3); got {hand.shape} and "
            f"{target.shape}"
        )
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"`scale` must be a positive length; got {scale!r}")
    start = hand[:n_rest].mean(0)
    to_obj = target - start
    off = hand - start
    frac = np.einsum("ij,ij->i", off, to_obj) / np.maximum(
        np.einsum("ij,ij->i", to_obj, to_obj), 1e-12
    )
    side = off - frac[:, None] * to_obj
    side = side - (side @ up)[:, None] * up
    return np.stack(
        [np.clip(frac, -1.0, 2.0), (off @ up) / scale, np.linalg.norm(side, axis=1) / scale], 1
    )


def _shoulder_width(rec: Recording) -> float:
    left = _cols(rec, ["shoulder_left_x", "shoulder_left_y", "shoulder_left_z"])[:10].mean(0)
    right = _cols(rec, ["shoulder_right_x", "shoulder_right_y", "shoulder_right_z"])[:10].mean(0)
    return float(np.linalg.norm(right - left))


def _body_axes(rec: Recording, up: np.ndarray) -> np.ndarray:
    """Rows: left-to-right shoulder axis, forward, up (from the first frames, orthonormal)."""
    left = _cols(rec, ["shoulder_left_x", "shoulder_left_y", "shoulder_left_z"])[:10].mean(0)
    right = _cols(rec, ["shoulder_right_x", "shoulder_right_y", "shoulder_right_z"])[:10].mean(0)
    ex = right - left
    ex = ex - (ex @ up) * up
    ex /= np.linalg.norm(ex)
    return np.stack([ex, np.cross(up, ex), up])


def action_labels(rec: Recording) -> np.ndarray:
    """Frame labels with every gesture occurrence made distinct (``name#k``).

    Two gestures of the same kind performed back to back form one run of frame labels; the
    action times in the meta split them, so each training segment is one gesture.
    """
    lab = np.asarray(rec.labels).astype(object).copy()
    k = 0
    for a in rec.meta["actions"]:
        if a["gesture"] not in GESTURES:
            continue
        m = (rec.time >= a["t0"] - 1e-9) & (rec.time < a["t1"]) & (lab == a["gesture"])
        lab[m] = f"{a['gesture']}#{k}"
        k += 1
    return lab.astype(str)


def phase_labels(rec: Recording, split: Sequence[str] = PHASES) -> np.ndarray:
    """Frame labels with every gesture split into ``reach``, the gesture proper, ``retract``.

    The simulation plans each gesture as a reach toward the object, the gesture proper and a
    retraction, with nominal durations in fixed proportion (`_PLAN`; every piece of one
    gesture is scaled by the same speed and tempo, with a few per cent of jitter), so the
    proportions split the action's time span (``meta["actions"]``) into its phases. The
    reach and the retraction look alike for every gesture; shared units for them leave a
    gesture's identity to what the hand does at the object. (The hand-object distance is
    no use for this: the objects sit a few centimetres from the hand's rest position and the
    tracker noise is about as large.)

    Parameters
    ----------
    rec : Recording
        A gesture-sequence recording with ``meta["actions"]``.
    split : sequence of str, default `PHASES`
        The phases to label (``reach``, ``retract`` or both); the others stay part of the
        gesture proper.

    Returns
    -------
    ndarray of str, shape (n_samples,)
        ``reach``, ``retract``, ``name#k`` for the gesture proper of the k-th gesture, and
        the recording's own labels elsewhere.
    """
    lab = action_labels(rec).astype(object)
    k = 0
    for a in rec.meta["actions"]:
        if a["gesture"] not in GESTURES:
            continue
        idx = np.flatnonzero(lab == f"{a['gesture']}#{k}")
        k += 1
        proper = _PLAN[a["gesture"]] + (_CARRY if a.get("carried") else 0.0)
        total = _PLAN["reach"] + proper + _PLAN["retract"]
        n_reach = round(idx.size * _PLAN["reach"] / total)
        n_retract = round(idx.size * _PLAN["retract"] / total)
        if "reach" in split:
            lab[idx[:n_reach]] = "reach"
        if "retract" in split:
            lab[idx[idx.size - n_retract :]] = "retract"
    return lab.astype(str)


def performed(rec: Recording) -> list[str]:
    """The gestures performed, in order."""
    return [a["gesture"] for a in rec.meta["actions"] if a["gesture"] in GESTURES]


def _pieces(Z: Sequence[np.ndarray], labels: Sequence[np.ndarray]) -> dict[str, list[np.ndarray]]:
    """Training segments per unit: gestures, ``rest`` and ``other`` (non-gestures)."""
    out: dict[str, list[np.ndarray]] = {}
    for x, lab in zip(Z, labels, strict=True):
        names, b = label_runs(lab)
        for n, a, c in zip(names, b[:-1], b[1:], strict=True):
            base = str(n).split("#")[0]
            key = base if base in GESTURES or base in ("rest", *PHASES) else "other"
            out.setdefault(key, []).append(x[a:c])
    return out


def build(
    kind: str,
    pieces: dict[str, list[np.ndarray]],
    n_states: int,
    n_mix: int,
    seed: int,
    n_phase: int = N_PHASE,
) -> CompiledNetwork:
    """Train the units of one model type and compile its decoding network.

    With ``reach`` and ``retract`` pieces (`phase_labels`) those shared units, of
    ``n_phase`` states, join the gestures in the loop.
    """
    rng = np.random.default_rng(seed)
    units: dict[str, UnitHMM] = {
        g: train_unit(g, pieces[g], n_states, n_mix, random_state=rng) for g in GESTURES
    }
    for n in PHASES:
        if n in pieces:
            units[n] = train_unit(n, pieces[n], n_phase, n_mix, random_state=rng)
    phased = [n for n in PHASES if n in units]
    if kind == "merged":
        for n in ("rest", "other"):
            units[n] = train_unit(n, pieces[n], 3, n_mix, random_state=rng)
        if phased:
            return CompiledNetwork(as_network(gesture_loop(("rest", "other"), phased)), units)
        return CompiledNetwork(free_network(sorted(units)), units)
    junk = pieces["rest"] + pieces["other"]
    units[GARBAGE] = (
        gmm_garbage(junk, 4, random_state=rng)
        if kind == "gmm"
        else hmm_garbage(junk, 3, random_state=rng)
    )
    if phased:
        return CompiledNetwork(as_network(gesture_loop((GARBAGE,), phased)), units)
    return CompiledNetwork(spotting_network(list(GESTURES), GARBAGE), units)


def gesture_loop(fillers: Sequence[str], phases: Sequence[str] = PHASES) -> str:
    """Grammar of a free loop over the gestures and fillers, any of them in any order.

    Every gesture is the shared reach, the gesture proper and the shared retraction; the
    loop does not constrain the order of the gestures, so a wrong strategy stays decodable.

    Parameters
    ----------
    fillers : sequence of str
        Non-gesture units of the loop (rest and other motion, or one garbage unit).
    phases : sequence of str, default `PHASES`
        The shared phases around every gesture proper (``reach`` before, ``retract`` after).

    Returns
    -------
    str
        The grammar, e.g. ``<(reach tap retract) | ... | rest | other>``.
    """
    pre = "reach " if "reach" in phases else ""
    post = " retract" if "retract" in phases else ""
    words = [f"({pre}{g}{post})" for g in GESTURES] + list(fillers)
    return "<" + " | ".join(words) + ">"


def decoded_gestures(net: CompiledNetwork, log_lik: np.ndarray, penalty: float) -> list[str]:
    """The gesture occurrences on the best path, in order."""
    res = net.viterbi_loglik(log_lik, penalty)
    return [s.label for s in res.segments if s.label in GESTURES]


def _standardize(train: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    cat = np.concatenate(train)
    return cat.mean(0), cat.std(0) + 1e-9


def _fold(
    kind: str,
    X: list[np.ndarray],
    labels: list[np.ndarray],
    tr: np.ndarray,
    te: np.ndarray,
    n_states: int,
    n_mix: int,
    penalty: float,
    seed: int,
    n_phase: int,
) -> list[list[str]]:
    mu, sd = _standardize([X[i] for i in tr])
    Z = [(X[i] - mu) / sd for i in range(len(X))]
    pieces = _pieces([Z[i] for i in tr], [labels[i] for i in tr])
    net = build(kind, pieces, n_states, n_mix, seed, n_phase)
    return [decoded_gestures(net, net.log_likelihood(Z[i]), penalty) for i in te]


def tune_penalty(
    kind: str,
    X: list[np.ndarray],
    labels: list[np.ndarray],
    truth: list[list[str]],
    person: np.ndarray,
    train: np.ndarray,
    n_states: int,
    n_mix: int,
    seed: int,
    n_phase: int,
) -> float:
    """Insertion penalty with the best inner leave-one-person-out order accuracy.

    Only the tested set's training people are held out in turn (``person >= 0``); extra
    training people (negative ids) are always trained on, never scored.
    """
    hits = np.zeros(len(PENALTIES))
    for p in np.unique(person[train][person[train] >= 0]):
        tr, te = train[person[train] != p], train[person[train] == p]
        mu, sd = _standardize([X[i] for i in tr])
        Z = {i: (X[i] - mu) / sd for i in np.concatenate([tr, te])}
        pieces = _pieces([Z[i] for i in tr], [labels[i] for i in tr])
        net = build(kind, pieces, n_states, n_mix, seed, n_phase)
        for i in te:
            ll = net.log_likelihood(Z[i])
            for k, pen in enumerate(PENALTIES):
                hits[k] += decoded_gestures(net, ll, pen) == truth[i]
    return float(PENALTIES[int(np.argmax(hits))])  # ties: the first, the mildest penalty


def run(
    n_people: int = 5,
    n_sequences: int = 8,
    seed: int = 0,
    n_states: int = 8,
    n_mix: int = 1,
    kinds: Sequence[str] = KINDS,
    cache_dir: Path | None = CACHE,
    extra: tuple[int, int, int] | None = None,
    phases: Sequence[str] = (),
    n_phase: int = N_PHASE,
    object_motion: bool = True,
) -> dict[str, Any]:
    """Leave-one-person-out continuous recognition with each model type.

    Parameters
    ----------
    n_people, n_sequences, seed
        The tested data set: people, sequences per person and scene, simulation seed.
    n_states, n_mix
        States per gesture unit and Gaussians per state.
    kinds : sequence of str
        Model types among ``KINDS``.
    cache_dir : Path, optional
        Where simulated data are cached.
    extra : (seed, n_people, n_sequences), optional
        Other simulated people added to every fold's training data (never tested); their
        seed must differ from ``seed`` so that they are different people.
    phases : sequence of str, default ()
        Phases among ``PHASES`` split off every gesture into units shared by all gestures
        (`phase_labels`, `gesture_loop`); empty: whole-gesture units.
    n_phase : int, default `N_PHASE`
        States of the shared phase units.
    object_motion : bool, default True
        The feature set: with the objects' lift and slide (`gesture_features`), or the
        hand-only set (``False``: the objects' starting positions only).

    Returns
    -------
    dict
        Per kind: per scene the fraction of sequences with the right gesture order, the
        wrong-strategy flags, the penalties chosen, and the decoded sequences.
    """
    from sim.human import gesture_sequences

    recs = gesture_sequences(
        n_people=n_people,
        n_sequences=n_sequences,
        random_state=seed,
        progress=False,
        cache_dir=cache_dir,
    )
    n_tested = len(recs)
    person = np.array([r.meta["person_info"]["person_id"] for r in recs])
    if extra is not None:
        if extra[0] == seed:
            raise ValueError(
                f"`extra` must use a seed other than the tested one ({seed}); got {extra!r}"
            )
        more = gesture_sequences(
            n_people=extra[1],
            n_sequences=extra[2],
            random_state=extra[0],
            progress=False,
            cache_dir=cache_dir,
        )
        recs = recs + more
        # negative ids: training-only people, never held out
        person = np.concatenate([person, [-1 - r.meta["person_info"]["person_id"] for r in more]])
    X = [gesture_features(r, object_motion) for r in recs]
    labels = [phase_labels(r, phases) if phases else action_labels(r) for r in recs]
    truth = [performed(r) for r in recs]
    scene = np.array([r.meta["scene"] for r in recs[:n_tested]])
    grammar = parse(REQUIRED)
    out: dict[str, Any] = {
        "scenes": sorted(set(scene)),
        "n": {s: int(np.sum(scene == s)) for s in set(scene)},
    }
    for kind in kinds:
        t0 = time.perf_counter()
        hyp: list[list[str]] = [[] for _ in range(n_tested)]
        chosen = []
        for p in np.unique(person[person >= 0]):
            tr, te = np.flatnonzero(person != p), np.flatnonzero(person == p)
            pen = tune_penalty(kind, X, labels, truth, person, tr, n_states, n_mix, seed, n_phase)
            chosen.append(pen)
            found = _fold(kind, X, labels, tr, te, n_states, n_mix, pen, seed, n_phase)
            for i, h in zip(te, found, strict=True):
                hyp[i] = h
        ok = np.array([h == t for h, t in zip(hyp, truth[:n_tested], strict=True)])
        flagged = np.array([not grammar.accepts(h) for h in hyp])
        out[kind] = {
            "order": {s: float(ok[scene == s].mean()) for s in set(scene)},
            "order_all": float(ok.mean()),
            "flagged": {s: float(flagged[scene == s].mean()) for s in set(scene)},
            "penalties": chosen,
            "seconds": time.perf_counter() - t0,
            "hyp": hyp,
        }
    out["truth"] = truth[:n_tested]
    out["person"] = person[:n_tested].tolist()
    out["extra"] = extra
    out["scene"] = scene.tolist()
    out["features"] = "object motion" if object_motion else "hand only"
    return out


def _pct(v: float) -> str:
    return f"{100 * v:5.1f} %"


def table(result: dict[str, Any]) -> str:
    """Markdown tables of one run beside the published figures."""
    kinds = [k for k in KINDS if k in result]
    scripted = ["push_tap_grasp", "tap_push_grasp"]
    lines = [
        "Correct gesture order (leave-one-person-out; sequences per scene: "
        + ", ".join(f"{s} {result['n'][s]}" for s in result["scenes"])
        + ")",
        "",
        "| model | push-tap-grasp | tap-push-grasp | scripted (target >= 90 %) | random scenes "
        "| penalties chosen |",
        "|---|---|---|---|---|---|",
    ]
    for k in kinds:
        r = result[k]
        sc = np.array(result["scene"])
        ok = np.array([h == t for h, t in zip(r["hyp"], result["truth"], strict=True)])
        scr = float(ok[np.isin(sc, scripted)].mean())
        lines.append(
            f"| {k} | {_pct(r['order'].get('push_tap_grasp', np.nan))} | "
            f"{_pct(r['order'].get('tap_push_grasp', np.nan))} | {_pct(scr)} | "
            f"{_pct(r['order'].get('random', np.nan))} | {sorted(set(r['penalties']))} |"
        )
    lines += [
        "",
        f"Wrong strategy flagged (decoded sequence rejected by the grammar `{REQUIRED}`)",
        "",
        "| model | tap-push-grasp flagged (should be 100 %) "
        "| push-tap-grasp flagged (false alarms) |",
        "|---|---|---|",
    ]
    for k in kinds:
        f = result[k]["flagged"]
        lines.append(
            f"| {k} | {_pct(f.get('tap_push_grasp', np.nan))} "
            f"| {_pct(f.get('push_tap_grasp', np.nan))} |"
        )
    lines += [
        "",
        "Published (the original gesture study): continuous recognition with all three model "
        "types; the merged model recognized the right order; the wrong strategy "
        "(Tap-Push-Grasp where Push-Tap-Grasp is required) was detected.",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--people", type=int, default=5)
    ap.add_argument("--sequences", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--states", type=int, default=8)
    ap.add_argument("--mix", type=int, default=1)
    ap.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    ap.add_argument(
        "--phases",
        nargs="*",
        default=[],
        choices=PHASES,
        help="split these phases off every gesture into shared units (tried, not adopted)",
    )
    ap.add_argument("--phase-states", type=int, default=N_PHASE)
    ap.add_argument(
        "--extra",
        type=int,
        nargs=3,
        default=None,
        metavar=("SEED", "PEOPLE", "SEQUENCES"),
        help=f"other simulated people added to the training data of every fold, e.g. "
        f"{' '.join(map(str, EXTRA))} (the development people)",
    )
    ap.add_argument(
        "--features",
        default="object",
        choices=("object", "hand"),
        help="object: with the objects' lift and slide; hand: objects' starting positions only",
    )
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()
    extra = None if args.extra is None else (args.extra[0], args.extra[1], args.extra[2])
    res = run(
        args.people,
        args.sequences,
        args.seed,
        args.states,
        args.mix,
        args.kinds,
        extra=extra,
        phases=tuple(args.phases),
        n_phase=args.phase_states,
        object_motion=args.features == "object",
    )
    print(f"features: {res['features']}\n")
    print(table(res))
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
