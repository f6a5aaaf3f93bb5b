"""Per-person generator of affordance trials: one action on one drawn object, effect by physics.

Every trial puts one object on the table, drawn from the balanced design (`AFFORDANCE_DESIGN`:
every action on every shape, size and colour), with its dimensions, mass and friction drawn
within the kind (`sim.human.layout.sample_object`). The person performs the action toward it
(direction, speed and amplitude drawn per trial) and the DART table scene measures what
happens to it. The palm exerts a bounded force (`HAND_FORCE`), so a heavy or high-friction
object resists a push or a lift while a light one slides, lifts or falls. `affordance_table`
turns the recordings into the (Action, Shape, Size, Colour, Effect) table of the affordance
network.
"""

from __future__ import annotations

import itertools
from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd

from bayes_intent.data import Recording
from sim.human.gesture_data import _CAMERA, _noise, _trial_rng
from sim.human.gesture_plans import (
    AMPLITUDES,
    DIRECTIONS,
    GESTURES,
    SPEEDS,
    add_gesture,
    home_position,
    sample_person,
)
from sim.human.layout import COLOURS, SHAPES, SIZES, ObjectSpec, sample_object, size_label
from sim.human.motion import HandPlan
from sim.human.perform import build_skeleton, perform

__all__ = [
    "AFFORDANCE_DESIGN",
    "HAND_FORCE",
    "TABLE_COLUMNS",
    "affordance_person",
    "affordance_table",
    "design_cell",
]

#: Largest force the palm exerts (N per axis, see `sim.human.scene.TableScene`): what a hand
#: pushes or lifts with in passing, while gesturing. With the palm's own 0.4 kg, objects
#: above about 0.6 kg cannot be lifted, and a push stalls on objects of about 2 kg or more.
HAND_FORCE = 10.0

#: The balanced design: 72 cells (action, shape, size, colour) in an order where every 18
#: consecutive cells hold every action on every shape and size once, each object kind
#: (shape, size, colour) with all three actions in a row, and every 72 every colour too.
AFFORDANCE_DESIGN: tuple[tuple[str, str, str, str], ...] = tuple(
    (action, shape, size, COLOURS[(block + kind) % len(COLOURS)])
    for block in range(len(COLOURS))
    for kind, (shape, size) in enumerate(itertools.product(SHAPES, SIZES))
    for action in GESTURES
)

#: Columns of the trial table: the affordance network's variable names.
TABLE_COLUMNS: tuple[str, ...] = ("Action", "Shape", "Size", "Colour", "Effect")

# Where the object's near face sits (world y, m) and its centre's x; jittered per trial.
_NEAR_FACE_Y = 0.36
_OBJECT_X = 0.15


def design_cell(person_index: int, trial: int, n_trials: int) -> tuple[str, str, str, str]:
    """The design cell of a trial: the design runs on across people.

    Trial ``t`` of person ``p`` is cell ``(p * n_trials + t) % 72`` of `AFFORDANCE_DESIGN`.

    Parameters
    ----------
    person_index, trial, n_trials : int
        Person, trial within the person, trials per person.

    Returns
    -------
    tuple of str
        (action, shape, size, colour).
    """
    return AFFORDANCE_DESIGN[(person_index * n_trials + trial) % len(AFFORDANCE_DESIGN)]


def _place(obj: ObjectSpec, rng: np.random.Generator) -> ObjectSpec:
    dx, dy = rng.normal(0.0, 0.01, 2)
    y = _NEAR_FACE_Y + float(obj.half_extent[1]) + float(dy)
    return replace(obj, xy=(_OBJECT_X + float(dx), y))


def affordance_person(
    seq: np.random.SeedSequence,
    person_index: int,
    config: dict[str, Any],
    start: int = 0,
    stop: int | None = None,
) -> list[Recording]:
    """Affordance trials of one person (trials ``start:stop``).

    As in `sim.human.gesture_data.gesture_person`, every trial has its own generator and a
    fresh skeleton start, so the chunking never shows in the output.

    Parameters
    ----------
    seq : numpy.random.SeedSequence
        The person's seed.
    person_index : int
        Index of the person.
    config : dict
        ``n_trials``, ``hand_force``, ``noise``, ``rate``, ``seed`` (a JSON-able name of the
        seed, stored in meta).
    start, stop : int, optional
        Range of trials to make; default all.

    Returns
    -------
    list of Recording
        Object channels ``object_target_*`` after the joints; meta as described in
        `sim.human.datasets.affordances`.
    """
    from sim.human.scene import TableScene  # the physics world only when asked for

    person = sample_person(person_index, np.random.default_rng(seq))
    n_trials = config["n_trials"]
    stop = n_trials if stop is None else stop
    skel = build_skeleton(person)
    out: list[Recording] = []
    for trial in range(start, stop):
        rng = _trial_rng(seq, trial)
        action, shape, size, colour = design_cell(person_index, trial, n_trials)
        obj = _place(sample_object(shape, size, colour, rng), rng)
        assert size_label(obj) == size
        direction = str(rng.choice(DIRECTIONS))
        speed = str(rng.choice(list(SPEEDS)))
        amplitude = str(rng.choice(list(AMPLITUDES)))
        plan = HandPlan(home_position(person))
        plan.hold(float(rng.uniform(0.4, 0.8)), "rest")
        info = add_gesture(
            plan,
            action,
            obj,
            person=person,
            rng=rng,
            direction=direction,
            speed=speed,
            amplitude=amplitude,
        )
        plan.hold(float(rng.uniform(0.4, 0.8)), "rest")
        result = TableScene([obj], hand_force=config["hand_force"]).run(plan, [info])
        effect = result.effects[0]["effect"]
        meta = {
            "scenario": "affordances",
            "trial": trial,
            "seed": config["seed"],
            "gesture": action,
            "direction": direction,
            "speed": speed,
            "amplitude": amplitude,
            "object": obj.name,
            "object_id": f"p{person_index:02d}_t{trial:04d}",
            "objects": [obj.features()],
            "affordance": {
                "Action": action,
                "Shape": shape,
                "Size": size,
                "Colour": colour,
                "Effect": effect,
            },
            "hand_force": config["hand_force"],
            "person_info": person.to_dict(),
            "actions": [info],
            "effects": result.effects,
            "physics_capped": result.n_capped,
        }
        rec, _ = perform(
            person,
            plan,
            rng=rng,
            noise=_noise(config["noise"]),
            rate=config["rate"],
            meta=meta,
            skeleton=skel,
            camera=_CAMERA,
            extra=result.channel_block(_CAMERA.to_camera),
        )
        out.append(rec)
    return out


def affordance_table(recordings: Any) -> pd.DataFrame:
    """The trial table of affordance recordings, ready for ``AffordanceNetwork().fit``.

    Parameters
    ----------
    recordings : sequence of Recording
        Recordings of `sim.datasets.affordances` (``meta["affordance"]``).

    Returns
    -------
    pandas.DataFrame of shape (n_recordings, 5)
        Columns ``Action``, ``Shape``, ``Size``, ``Colour``, ``Effect`` (categorical, with
        the network's state labels); index levels ``person`` (int), ``trial`` (int, within
        the person) and ``object`` (the drawn object's id), so the ids travel with the rows
        but are not variables.

    Examples
    --------
    >>> table = affordance_table(recordings)     # doctest: +SKIP
    >>> AffordanceNetwork().fit(table)           # doctest: +SKIP
    """
    rows, index = [], []
    for i, r in enumerate(recordings):
        if not isinstance(r, Recording) or "affordance" not in r.meta:
            raise ValueError(
                f"`recordings[{i}]` must be a Recording of the affordances scenario (with "
                f"meta['affordance']); got {type(r).__name__}. Make them with "
                "sim.datasets.affordances"
            )
        rows.append([r.meta["affordance"][c] for c in TABLE_COLUMNS])
        index.append((int(r.meta["person"]), int(r.meta["trial"]), str(r.meta["object_id"])))
    from sim.human.scene import EFFECTS

    states = {
        "Action": GESTURES,
        "Shape": SHAPES,
        "Size": SIZES,
        "Colour": COLOURS,
        "Effect": EFFECTS,
    }
    table = pd.DataFrame(
        rows,
        columns=list(TABLE_COLUMNS),
        index=pd.MultiIndex.from_tuples(index, names=["person", "trial", "object"]),
    )
    for c in TABLE_COLUMNS:
        table[c] = pd.Categorical(table[c], categories=list(states[c]))
    return table
