"""Per-person generators of isolated gestures and of continuous gesture sequences.

Each function makes a range of one person's recordings, the unit of parallel work and of
progress (a process builds its own DART skeleton and scenes; they cannot be pickled). Every
trial has its own seed and starts the skeleton afresh, so the chunking never shows in the
output.
"""

from __future__ import annotations

import itertools
from dataclasses import replace
from typing import Any

import numpy as np

from bayes_intent.data import Recording
from sim.human.gesture_plans import (
    DIRECTIONS,
    GESTURES,
    HAND_RADIUS,
    SPEEDS,
    add_gesture,
    add_non_gesture,
    home_position,
    sample_person,
)
from sim.human.layout import GOAL_X, TABLE_HEIGHT, ObjectSpec, default_objects, jitter_objects
from sim.human.motion import HandPlan
from sim.human.perform import build_skeleton, perform
from sim.human.tracker import Camera, TrackerNoise

__all__ = ["SCENES", "gesture_person", "n_gesture_trials", "n_sequence_trials", "sequence_person"]

#: Scripted sequence scenes: (gesture, object, direction) steps; the last grasp carries the
#: mug to the goal. The first order clears the mug past the obstacle before carrying it; the
#: second carries it straight into the obstacle.
SCENES: dict[str, tuple[tuple[str, str, str], ...]] = {
    "push_tap_grasp": (
        ("push", "mug", "front"),
        ("tap", "bottle", "front"),
        ("grasp", "mug", "right"),
    ),
    "tap_push_grasp": (
        ("tap", "mug", "front"),
        ("push", "bottle", "front"),
        ("grasp", "mug", "right"),
    ),
}


# Push amplitude in the scripted scenes: far enough to clear the mug past the obstacle, and
# low on the tall bottle so it slides rather than falls.
_SCRIPTED_PUSH = {"mug": "medium", "bottle": "narrow"}


# The tracker's camera; the object channels are mapped into the same frame as the joints.
_CAMERA = Camera()


def _noise(noisy: bool) -> TrackerNoise:
    return TrackerNoise() if noisy else TrackerNoise.none()


def _scene_meta(objects: tuple[ObjectSpec, ...]) -> list[dict[str, Any]]:
    return [o.features() for o in objects]


def _physics(objects: tuple[ObjectSpec, ...], plan: HandPlan, actions: list[dict[str, Any]]) -> Any:
    from sim.human.scene import TableScene  # the physics world only when asked for

    return TableScene(objects).run(plan, actions)


def _trial_rng(seq: np.random.SeedSequence, trial: int) -> np.random.Generator:
    """Independent generator of one trial of a person (so any range of trials can be made)."""
    return np.random.default_rng(
        np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, 1, int(trial)))
    )


def n_gesture_trials(config: dict[str, Any]) -> int:
    """Number of recordings `gesture_person` makes per person for ``config``."""
    n = len(config["gestures"]) * len(config["directions"]) * len(config["speeds"])
    n *= len(config["amplitudes"])
    return config["n_repetitions"] * (n + len(config["non_gestures"]) * len(config["speeds"]))


def n_sequence_trials(config: dict[str, Any]) -> int:
    """Number of recordings `sequence_person` makes per person for ``config``."""
    return len(config["scenes"]) * config["n_sequences"]


def gesture_person(
    seq: np.random.SeedSequence,
    person_index: int,
    config: dict[str, Any],
    start: int = 0,
    stop: int | None = None,
) -> list[Recording]:
    """Isolated gesture and non-gesture recordings of one person (trials ``start:stop``).

    Every trial draws from its own generator and starts the skeleton afresh, so a range of
    trials is the same whether it is made alone or as part of the whole design.

    Parameters
    ----------
    seq : numpy.random.SeedSequence
        The person's seed.
    person_index : int
        Index of the person.
    config : dict
        ``gestures``, ``directions``, ``speeds``, ``amplitudes``, ``objects``,
        ``non_gestures``, ``n_repetitions``, ``physics``, ``noise``, ``rate``, ``seed``.
    start, stop : int, optional
        Range of trials (design order) to make; default all.

    Returns
    -------
    list of Recording
    """
    person = sample_person(person_index, np.random.default_rng(seq))
    stop = n_gesture_trials(config) if stop is None else stop
    skel = build_skeleton(person)
    base = default_objects()
    by_name = {o.name: i for i, o in enumerate(base)}
    out: list[Recording] = []
    trial = 0
    for rep in range(config["n_repetitions"]):
        combos = list(
            itertools.product(
                config["gestures"], config["directions"], config["speeds"], config["amplitudes"]
            )
        )
        for k, (g, d, s, a) in enumerate(combos):
            if not start <= trial < stop:
                trial += 1
                continue
            rng = _trial_rng(seq, trial)
            objects = jitter_objects(base, rng, 0.015)
            target = config["objects"][(k + rep) % len(config["objects"])]
            plan = HandPlan(home_position(person))
            plan.hold(float(rng.uniform(0.4, 0.8)), "rest")
            info = add_gesture(
                plan,
                g,
                objects[by_name[target]],
                person=person,
                rng=rng,
                direction=d,
                speed=s,
                amplitude=a,
            )
            plan.hold(float(rng.uniform(0.4, 0.8)), "rest")
            meta = {
                "scenario": "gestures",
                "trial": trial,
                "repetition": rep,
                "seed": config["seed"],
                "gesture": g,
                "direction": d,
                "speed": s,
                "amplitude": a,
                "object": target,
                "objects": _scene_meta(objects),
                "person_info": person.to_dict(),
                "actions": [info],
            }
            extra = None
            if config["physics"]:
                result = _physics(objects, plan, [info])
                meta["effects"] = result.effects
                meta["physics_capped"] = result.n_capped
                extra = result.channel_block(_CAMERA.to_camera)
            rec, _ = perform(
                person,
                plan,
                rng=rng,
                noise=_noise(config["noise"]),
                rate=config["rate"],
                meta=meta,
                skeleton=skel,
                camera=_CAMERA,
                extra=extra,
            )
            out.append(rec)
            trial += 1
        for kind, speed in itertools.product(config["non_gestures"], config["speeds"]):
            if not start <= trial < stop:
                trial += 1
                continue
            rng = _trial_rng(seq, trial)
            side = "left" if kind in ("scratch", "adjust") and rng.random() < 0.3 else "right"
            moving = HandPlan(home_position(person, side))
            moving.hold(float(rng.uniform(0.4, 0.8)), "rest")
            info = add_non_gesture(moving, kind, person=person, rng=rng, side=side, speed=speed)
            moving.hold(float(rng.uniform(0.4, 0.8)), "rest")
            right, left = (
                (moving, None) if side == "right" else (HandPlan(home_position(person)), moving)
            )
            right.extend_to(moving.duration, "rest")  # the scene runs as long as the motion
            meta = {
                "scenario": "gestures",
                "trial": trial,
                "repetition": rep,
                "seed": config["seed"],
                "gesture": kind,
                "hand": side,
                "speed": speed,
                "objects": _scene_meta(base),
                "person_info": person.to_dict(),
                "actions": [info],
            }
            extra = None
            if config["physics"]:  # objects stay put, but the recording has their channels
                result = _physics(base, right, [])
                meta["effects"] = result.effects
                meta["physics_capped"] = result.n_capped
                extra = result.channel_block(_CAMERA.to_camera)
            rec, _ = perform(
                person,
                right,
                left,
                rng=rng,
                noise=_noise(config["noise"]),
                rate=config["rate"],
                meta=meta,
                skeleton=skel,
                camera=_CAMERA,
                extra=extra,
            )
            out.append(rec)
            trial += 1
    return out


def _moved(obj: ObjectSpec, info: dict[str, Any], amplitude_push: float) -> ObjectSpec:
    """Where the plan expects an object after an action (for planning the next one)."""
    if info["gesture"] == "push":
        d = np.asarray(info["push_direction"][:2]) * amplitude_push
        return replace(obj, xy=(obj.xy[0] + float(d[0]), obj.xy[1] + float(d[1])))
    if info["gesture"] == "grasp" and info.get("carried"):
        return replace(obj, xy=(GOAL_X, obj.xy[1]))
    return obj


def sequence_person(
    seq: np.random.SeedSequence,
    person_index: int,
    config: dict[str, Any],
    start: int = 0,
    stop: int | None = None,
) -> list[Recording]:
    """Continuous gesture sequences of one person (trials ``start:stop``).

    As in `gesture_person`, every trial has its own generator and a fresh skeleton start.

    Parameters
    ----------
    seq : numpy.random.SeedSequence
        The person's seed.
    person_index : int
        Index of the person.
    config : dict
        ``scenes``, ``n_sequences``, ``physics``, ``noise``, ``rate``, ``seed``,
        ``p_non_gesture``.
    start, stop : int, optional
        Range of trials (scene-major order) to make; default all.

    Returns
    -------
    list of Recording
    """
    from sim.human.gesture_plans import _PUSH  # push distance per amplitude

    person = sample_person(person_index, np.random.default_rng(seq))
    stop = n_sequence_trials(config) if stop is None else stop
    skel = build_skeleton(person)
    out: list[Recording] = []
    trial = 0
    for scene, n in itertools.product(config["scenes"], range(config["n_sequences"])):
        if not start <= trial < stop:
            trial += 1
            continue
        rng = _trial_rng(seq, trial)
        objects = list(jitter_objects(default_objects(), rng, 0.01))
        initial = tuple(objects)
        by_name = {o.name: i for i, o in enumerate(objects)}
        if scene in SCENES:
            steps = [
                (
                    g,
                    o,
                    d,
                    str(rng.choice(["slow", "medium", "fast"])),
                    _SCRIPTED_PUSH[o]
                    if g == "push"
                    else str(rng.choice(["wide", "medium", "narrow"])),
                    g == "grasp",
                )
                for g, o, d in SCENES[scene]
            ]
        elif scene == "random":
            steps = []
            for _ in range(int(rng.integers(3, 6))):
                if rng.random() < config["p_non_gesture"]:
                    steps.append(
                        (
                            str(rng.choice(["scratch", "adjust", "reach_elsewhere"])),
                            "",
                            "",
                            "medium",
                            "",
                            False,
                        )
                    )
                steps.append(
                    (
                        str(rng.choice(GESTURES)),
                        str(rng.choice(["mug", "bottle", "box"])),
                        str(rng.choice(DIRECTIONS)),
                        str(rng.choice(list(SPEEDS))),
                        str(rng.choice(["wide", "medium", "narrow"])),
                        False,
                    )
                )
        else:
            raise ValueError(f"`scenes` entries must be {(*SCENES, 'random')}; got {scene!r}")
        plan = HandPlan(home_position(person))
        plan.hold(float(rng.uniform(0.5, 1.0)), "rest")
        actions: list[dict[str, Any]] = []
        home = home_position(person)
        for i, (g, o, d, s, a, carry) in enumerate(steps):
            if g not in GESTURES:
                actions.append(add_non_gesture(plan, g, person=person, rng=rng, speed=s))
                continue
            nxt = steps[i + 1] if i + 1 < len(steps) else None
            end = home
            co_articulate = nxt is not None and nxt[0] in GESTURES and rng.random() < 0.6
            if co_articulate:
                # Natural transition: head for the next object without going home first.
                nxt_obj = objects[by_name[nxt[1]]]  # type: ignore[index]
                end = 0.5 * (home + nxt_obj.top) + np.array([0.0, 0.0, 0.06])
                end[2] = max(end[2], TABLE_HEIGHT + HAND_RADIUS + 0.05)
            obj = objects[by_name[o]]
            info = add_gesture(
                plan,
                g,
                obj,
                person=person,
                rng=rng,
                direction=d,
                speed=s,
                amplitude=a,
                end=end,
                carry_to_goal=carry,
            )
            info["carried"] = carry
            actions.append(info)
            objects[by_name[o]] = _moved(obj, info, _PUSH.get(a, 0.0))
            if not co_articulate:
                plan.hold(float(rng.uniform(0.3, 0.8)), "rest")
        plan.hold(float(rng.uniform(0.4, 0.8)), "rest")
        meta: dict[str, Any] = {
            "scenario": "gesture_sequences",
            "scene": scene,
            "trial": trial,
            "sequence": n,
            "seed": config["seed"],
            "plan": [a["gesture"] for a in actions],
            "actions": actions,
            "objects": _scene_meta(initial),
            "person_info": person.to_dict(),
        }
        extra = None
        if config["physics"]:
            result = _physics(initial, plan, actions)
            meta["effects"] = result.effects
            meta["physics_capped"] = result.n_capped
            extra = result.channel_block(_CAMERA.to_camera)
            if scene in SCENES:
                k = by_name["mug"]
                final = result.positions[-1, k]
                hit = any("obstacle" in e["hits"] for e in result.effects if e["object"] == "mug")
                meta["constraint_violated"] = bool(hit)
                meta["goal_achieved"] = bool(
                    not hit and abs(final[0] - GOAL_X) < 0.05 and result.tilt[-1, k] < 0.3
                )
        elif scene in SCENES:
            meta["constraint_violated"] = scene == "tap_push_grasp"
            meta["goal_achieved"] = scene == "push_tap_grasp"
        rec, _ = perform(
            person,
            plan,
            rng=rng,
            noise=_noise(config["noise"]),
            rate=config["rate"],
            meta=meta,
            skeleton=skel,
            camera=_CAMERA,
            extra=extra,
        )
        out.append(rec)
        trial += 1
    return out
