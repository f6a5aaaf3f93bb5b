"""Scenario functions of the human simulations: seeded lists of `Recording`.

Every function is deterministic for a seed (whatever the executor), can run its people or
operators on a `concurrent.futures.Executor`, can cache its output in a data-set folder, and
shows a rich progress bar unless ``progress=False``.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from bayes_intent.data import Recording
from sim._common import SEED_UNSET, renamed_seed
from sim.human._runner import (
    cached,
    check_count,
    chunked,
    random_state_seed,
    run_tasks,
    scenario_seeds,
    stream_sequences,
)
from sim.human.gesture_plans import AMPLITUDES, DIRECTIONS, GESTURES, NON_GESTURES, SPEEDS

__all__ = [
    "AffordanceData",
    "affordances",
    "assembly",
    "gesture_sequences",
    "gestures",
    "teleop_reach",
]

if TYPE_CHECKING:
    import pandas as pd

# Recordings per task: small enough for a live progress bar and parallel work.
_GESTURE_CHUNK = 8
_SEQUENCE_CHUNK = 2
_AFFORDANCE_CHUNK = 6


def _choices(value: Any, allowed: Sequence[str], name: str) -> list[str]:
    if isinstance(value, str) or not isinstance(value, Sequence):
        raise TypeError(
            f"`{name}` must be a sequence of names from {tuple(allowed)}; got {value!r}"
        )
    bad = [v for v in value if v not in allowed]
    if bad:
        raise ValueError(f"`{name}` holds unknown names {bad}; choose from {tuple(allowed)}")
    return list(value)


def gestures(
    n_people: int = 4,
    n_repetitions: int = 1,
    *,
    random_state: Any = 0,
    seed: Any = SEED_UNSET,
    gestures: Sequence[str] = GESTURES,
    directions: Sequence[str] = DIRECTIONS,
    speeds: Sequence[str] = tuple(SPEEDS),
    amplitudes: Sequence[str] = tuple(AMPLITUDES),
    objects: Sequence[str] = ("mug", "bottle", "box"),
    non_gestures: Sequence[str] = NON_GESTURES,
    physics: bool = True,
    noise: bool = True,
    rate: float = 30.0,
    executor: Executor | None = None,
    cache_dir: str | Path | None = None,
    progress: bool = True,
) -> list[Recording]:
    """Isolated gestures toward table objects, seen by an RGB-D skeleton tracker.

    Each person performs every combination of gesture, direction, speed and amplitude once
    per repetition (the target object cycles through ``objects``), plus each non-gesture at
    each speed. A recording is rest - motion - rest at ``rate`` Hz: 33 channels
    ``<joint>_x/_y/_z`` (camera frame, m) for the joints in `sim.human.skeleton.JOINT_NAMES`,
    labels per frame (``"rest"`` or the motion's name), and meta with the person, the
    factors, the scene's objects and (with ``physics``) the effect of the action on its
    object. With ``physics`` 20 more channels follow the joints: per object (mug, bottle,
    box, obstacle) its simulated centre ``object_<name>_x/_y/_z`` (camera frame, m, exact),
    ``object_<name>_tilt`` (rad) and ``object_<name>_contact`` (1 while the hand touches or
    holds it); see `sim.human.scene.object_channels`.

    Parameters
    ----------
    n_people : int, default 4
        Number of people (they differ in body size and habits).
    n_repetitions : int, default 1
        Repetitions of the whole design per person.
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator, default 0
        Seed of everything (a Generator gives a seed drawn from it).
    seed : int
        Deprecated name of ``random_state`` (warns `FutureWarning`).
    gestures, directions, speeds, amplitudes, objects, non_gestures : sequence of str
        The factors to include (defaults: all).
    physics : bool, default True
        Simulate the object's response in the DART table scene (``meta["effects"]`` and the
        object channels).
    noise : bool, default True
        Tracker noise, glitches and dropped frames (False: exact joint positions).
    rate : float, default 30.0
        Frame rate, Hz.
    executor : concurrent.futures.Executor, optional
        Runs chunks of each person's recordings in parallel (each task builds its own
        DART objects); the output does not depend on it.
    cache_dir : str or path-like, optional
        Folder for cached data sets.
    progress : bool, default True
        Show a progress bar.

    Returns
    -------
    list of Recording
        Ordered by person, then repetition, then design order.
    """
    from sim.human.gesture_data import gesture_person, n_gesture_trials

    n_people = check_count(n_people, "n_people")
    config: dict[str, Any] = {
        "n_repetitions": check_count(n_repetitions, "n_repetitions"),
        "seed": None,
        "gestures": _choices(gestures, GESTURES, "gestures"),
        "directions": _choices(directions, DIRECTIONS, "directions"),
        "speeds": _choices(speeds, tuple(SPEEDS), "speeds"),
        "amplitudes": _choices(amplitudes, tuple(AMPLITUDES), "amplitudes"),
        "objects": _choices(objects, ("mug", "bottle", "box"), "objects"),
        "non_gestures": _choices(non_gestures, NON_GESTURES, "non_gestures"),
        "physics": bool(physics),
        "noise": bool(noise),
        "rate": float(rate),
    }
    if not config["objects"] and config["gestures"]:
        raise ValueError("`objects` must name at least one object when gestures are requested")
    seqs, config["seed"] = scenario_seeds(
        renamed_seed(random_state, seed, "gestures"), "gestures", n_people
    )
    tasks = chunked(seqs, config, n_gesture_trials(config), _GESTURE_CHUNK)
    return cached(
        "gestures",
        {"n_people": n_people, **config},
        cache_dir,
        lambda: run_tasks(
            gesture_person, tasks, executor=executor, progress=progress, description="gestures"
        ),
    )


def gesture_sequences(
    n_people: int = 3,
    n_sequences: int = 4,
    *,
    random_state: Any = 0,
    seed: Any = SEED_UNSET,
    scenes: Sequence[str] = ("push_tap_grasp", "tap_push_grasp", "random"),
    p_non_gesture: float = 0.3,
    physics: bool = True,
    noise: bool = True,
    rate: float = 30.0,
    executor: Executor | None = None,
    cache_dir: str | Path | None = None,
    progress: bool = True,
) -> list[Recording]:
    """Continuous gesture sequences with natural transitions, per-frame labels.

    The scripted scenes act on the standard layout: ``push_tap_grasp`` pushes the mug past
    the obstacle, taps the bottle and carries the mug to the goal (the goal is achieved);
    ``tap_push_grasp`` performs the same gestures in the other order, so the mug is carried
    straight into the obstacle (a constraint is violated). ``random`` scenes chain 3-5
    random gestures with occasional non-gestures. Between gestures the hand either rests at
    home or heads straight for the next object.

    Parameters
    ----------
    n_people : int, default 3
        Number of people.
    n_sequences : int, default 4
        Sequences per person and scene.
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator, default 0
        Seed of everything (a Generator gives a seed drawn from it).
    seed : int
        Deprecated name of ``random_state`` (warns `FutureWarning`).
    scenes : sequence of str
        Any of ``"push_tap_grasp"``, ``"tap_push_grasp"``, ``"random"``.
    p_non_gesture : float, default 0.3
        Probability of a non-gesture before each gesture of a random scene.
    physics : bool, default True
        Simulate the objects; object channels as in `gestures`, ``meta["effects"]`` per
        action, and for the scripted scenes
        ``meta["goal_achieved"]`` and ``meta["constraint_violated"]`` from the simulation.
    noise, rate, executor, cache_dir, progress
        As in `gestures`.

    Returns
    -------
    list of Recording
        Tracker data as in `gestures`; ``meta["plan"]`` lists the motions in order.
    """
    from sim.human.gesture_data import SCENES, n_sequence_trials, sequence_person

    n_people = check_count(n_people, "n_people")
    if not (isinstance(p_non_gesture, int | float) and 0.0 <= p_non_gesture <= 1.0):
        raise ValueError(f"`p_non_gesture` must be a probability in [0, 1]; got {p_non_gesture!r}")
    config: dict[str, Any] = {
        "n_sequences": check_count(n_sequences, "n_sequences"),
        "seed": None,
        "scenes": _choices(scenes, (*SCENES, "random"), "scenes"),
        "p_non_gesture": float(p_non_gesture),
        "physics": bool(physics),
        "noise": bool(noise),
        "rate": float(rate),
    }
    seqs, config["seed"] = scenario_seeds(
        renamed_seed(random_state, seed, "gesture_sequences"), "gesture_sequences", n_people
    )
    tasks = chunked(seqs, config, n_sequence_trials(config), _SEQUENCE_CHUNK)
    return cached(
        "gesture_sequences",
        {"n_people": n_people, **config},
        cache_dir,
        lambda: run_tasks(
            sequence_person,
            tasks,
            executor=executor,
            progress=progress,
            description="gesture sequences",
        ),
    )


class AffordanceData(NamedTuple):
    """What `affordances` returns.

    Attributes
    ----------
    recordings : list of Recording
        One per trial, ordered by person, then trial.
    table : pandas.DataFrame of shape (n_recordings, 5)
        The trials as `AffordanceNetwork` data (`sim.human.affordance_data.affordance_table`):
        columns ``Action``, ``Shape``, ``Size``, ``Colour``, ``Effect``; index ``person``,
        ``trial``, ``object``; row ``i`` is ``recordings[i]``.
    """

    recordings: list[Recording]
    table: pd.DataFrame


def affordances(
    n_people: int = 4,
    n_trials: int = 18,
    *,
    random_state: Any = 0,
    hand_force: float = 10.0,
    noise: bool = True,
    rate: float = 30.0,
    executor: Executor | None = None,
    cache_dir: str | Path | None = None,
    progress: bool = True,
) -> AffordanceData:
    """Actions on objects of many kinds, with the effect measured by the physics.

    Every trial puts one object on the table: its shape (cylinder, box), size label (small,
    medium, large; `sim.human.layout.size_label` maps metres to labels) and colour (white,
    green, brown, red) come from the balanced design
    `sim.human.affordance_data.AFFORDANCE_DESIGN` (every action on every kind of object),
    and its dimensions, mass and friction are drawn within the kind
    (the colour names the material: white foam, green plastic, brown wood, red metal;
    `sim.human.layout.MATERIALS`). The person taps, grasps or pushes it (direction, speed and
    amplitude drawn per trial) and the DART table scene, with a palm of bounded force
    ``hand_force``, measures the effect as in `gestures` (`sim.human.scene.classify_effect`):
    a light object pushed slides far or tips over, a heavy high-friction one moves little,
    a heavy one cannot be lifted. Recordings are as in `gestures` with the object channels
    ``object_target_x/_y/_z/_tilt/_contact`` after the 33 joint channels; meta adds
    ``affordance`` (the table row), ``object_id``, ``objects`` (the drawn object with its
    dimensions, mass and friction), ``effects`` and the trial's factors.

    Parameters
    ----------
    n_people : int, default 4
        Number of people (they differ in body size and habits).
    n_trials : int, default 18
        Trials per person, each one action on one new object. The design's 72 cells run on
        across people (trial ``t`` of person ``p`` is cell ``p * n_trials + t``), so any 18
        consecutive trials hold every action on every shape and size, and any 72 every
        colour of each too.
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator, default 0
        Seed of everything (a Generator is advanced by one draw).
    hand_force : float, default 10.0
        Largest force of the palm, N per axis (`sim.human.affordance_data.HAND_FORCE`; see
        `sim.human.scene.TableScene`).
    noise : bool, default True
        Tracker noise, glitches and dropped frames (False: exact joint positions).
    rate : float, default 30.0
        Frame rate, Hz.
    executor, cache_dir, progress
        As in `gestures`.

    Returns
    -------
    AffordanceData
        ``(recordings, table)``; ``AffordanceNetwork().fit(table)`` works directly.

    Examples
    --------
    >>> from bayes_intent.affordance import AffordanceNetwork
    >>> data = affordances(n_people=1, n_trials=3, progress=False)  # doctest: +SKIP
    >>> net = AffordanceNetwork().fit(data.table)                   # doctest: +SKIP
    """
    from sim.human.affordance_data import affordance_person, affordance_table

    n_people = check_count(n_people, "n_people")
    root, seed_name = random_state_seed(random_state)
    if not (isinstance(hand_force, int | float) and not isinstance(hand_force, bool)) or not (
        0.0 < hand_force < float("inf")
    ):
        raise ValueError(f"`hand_force` must be a positive finite force in N; got {hand_force!r}")
    config: dict[str, Any] = {
        "n_trials": check_count(n_trials, "n_trials"),
        "seed": seed_name,
        "hand_force": float(hand_force),
        "noise": bool(noise),
        "rate": float(rate),
    }
    seqs = stream_sequences(root, "affordances", n_people)
    tasks = chunked(seqs, config, config["n_trials"], _AFFORDANCE_CHUNK)
    recordings = cached(
        "affordances",
        {"n_people": n_people, **config},
        cache_dir,
        lambda: run_tasks(
            affordance_person,
            tasks,
            executor=executor,
            progress=progress,
            description="affordances",
        ),
    )
    return AffordanceData(recordings, affordance_table(recordings))


def teleop_reach(
    n_operators: int = 4,
    n_days: int = 2,
    n_trials: int = 10,
    *,
    random_state: Any = 0,
    seed: Any = SEED_UNSET,
    rate: float = 15.0,
    executor: Executor | None = None,
    cache_dir: str | Path | None = None,
    progress: bool = True,
) -> list[Recording]:
    """Tele-operators reaching for a vertical or horizontal hand rail (command stream).

    See `sim.human.teleop` for the channels, the task phases and their timing (a reach
    takes 10-20 s, as in tele-operation); every recording's ``meta["generator"]`` names the
    generator version (`sim.human.teleop.GENERATOR_VERSION`).

    Parameters
    ----------
    n_operators : int, default 4
        Operators; their experience alternates between inexperienced and experienced.
    n_days : int, default 2
        Sessions on different days (shifted initial conditions, slowly changing habits).
    n_trials : int, default 10
        Trials per operator and day; the target rail alternates randomly.
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator, default 0
        Seed of everything (a Generator gives a seed drawn from it).
    seed : int
        Deprecated name of ``random_state`` (warns `FutureWarning`).
    rate : float, default 15.0
        Command rate, Hz.
    executor, cache_dir, progress
        As in `gestures`.

    Returns
    -------
    list of Recording
        Ordered by operator, day, trial.
    """
    from sim.human.teleop import GENERATOR_VERSION, operator_recordings

    n_operators = check_count(n_operators, "n_operators")
    config: dict[str, Any] = {
        "n_days": check_count(n_days, "n_days"),
        "n_trials": check_count(n_trials, "n_trials"),
        "seed": None,
        "rate": float(rate),
    }
    seqs, config["seed"] = scenario_seeds(
        renamed_seed(random_state, seed, "teleop_reach"), "teleop_reach", n_operators
    )
    tasks = [(seqs[k], k, config) for k in range(n_operators)]
    return cached(
        "teleop_reach",
        # the generator version keys the cache: data of an older timing are never reused
        {"n_operators": n_operators, "generator": GENERATOR_VERSION, **config},
        cache_dir,
        lambda: run_tasks(
            operator_recordings,
            tasks,
            executor=executor,
            progress=progress,
            description="tele-operation",
        ),
    )


def assembly(
    n_positive: int = 20,
    n_imprecise: int = 10,
    n_differing: int = 10,
    n_random: int = 10,
    *,
    random_state: Any = 0,
    seed: Any = SEED_UNSET,
    rate: float = 30.0,
    cache_dir: str | Path | None = None,
    progress: bool = True,
) -> list[Recording]:
    """Assembly workers with a pressure glove moving three bricks (8 channels).

    ``n_positive`` recordings of each workflow (``"stack"`` and ``"side_by_side"``) with
    parabola-like carries, then ``n_imprecise`` imprecise ones per workflow (straight
    up-across-down carries reaching the same goal), ``n_differing`` of other arrangements and
    ``n_random`` of random handling. See `sim.human.workbench` for the channels.

    Parameters
    ----------
    n_positive, n_imprecise, n_differing, n_random : int
        Counts (``n_positive`` >= 1, the others >= 0).
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator, default 0
        Seed of everything (a Generator gives a seed drawn from it).
    seed : int
        Deprecated name of ``random_state`` (warns `FutureWarning`).
    rate : float, default 30.0
        Sample rate, Hz.
    cache_dir, progress
        As in `gestures`.

    Returns
    -------
    list of Recording
        ``meta["workflow"]`` and ``meta["kind"]`` name what each recording shows.
    """
    from sim.human.workbench import assembly_recordings

    config: dict[str, Any] = {
        "n_positive": check_count(n_positive, "n_positive"),
        "n_imprecise": check_count(n_imprecise, "n_imprecise", 0),
        "n_differing": check_count(n_differing, "n_differing", 0),
        "n_random": check_count(n_random, "n_random", 0),
        "seed": None,
        "rate": float(rate),
    }
    seqs, config["seed"] = scenario_seeds(
        renamed_seed(random_state, seed, "assembly"), "assembly", 1
    )
    return cached(
        "assembly",
        config,
        cache_dir,
        lambda: run_tasks(
            assembly_recordings,
            [(seqs[0], config)],
            executor=None,
            progress=progress,
            description="assembly",
        ),
    )
