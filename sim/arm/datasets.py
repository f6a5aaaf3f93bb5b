"""Scenario functions: seeded data sets of simulated cooperative-manipulation trials.

Every function returns a list of `bayes_intent.data.Recording` ordered by user then trial.
Generation is deterministic for a given ``random_state`` (bit-identical arrays, whatever the
executor), user ``u``'s style does not depend on how many users are drawn, trials can run in
parallel through any `concurrent.futures.Executor`, finished trials are cached in
``cache_dir``, and a progress bar shows while they run.
"""

from __future__ import annotations

import os
from concurrent.futures import Executor
from typing import Any

import numpy as np

from bayes_intent.data import Recording
from sim._common import SEED_UNSET, check_count, map_trials, renamed_seed, seed_sequence, spec_key
from sim.arm.episode import GENERATOR_VERSION, TrialSpec, simulate_trial
from sim.arm.operator import OperatorStyle, sample_population

__all__ = ["EXPERT_STYLE", "painting", "peg_in_hole", "targeting", "targeting_expert"]

_SCENARIO_IDS = {"peg_in_hole": 1, "painting": 2, "targeting": 3, "targeting_expert": 4}

#: The expert of the activity study's training set: quick, decided and precise. Expertise
#: shows in the plan (speed, few hesitations and corrections, precision); the hand's
#: physiological tremor and force noise are the population's medians
#: (`sim.arm.operator.sample_population`), not two standard deviations below them: the
#: published models trained on one expert recognized every other user at 0.89-0.91, which a
#: training hand twice as steady as everyone else's would not allow (at rest, the compliant
#: robot's drift and the force increments scale with the tremor and noise).
EXPERT_STYLE = OperatorStyle(
    speed=0.85,
    force=3.0,
    tremor=0.12,
    tremor_freq=10.0,
    noise=0.08,
    hesitation=0.05,
    corrections=1,
    approach=0.0,
    reaction=0.25,
    stiffness=350.0,
    precision=0.0001,
    grasp=(0.0, 0.0, 0.06),
)


def _check_rate(rate: float) -> float:
    if (
        isinstance(rate, bool)
        or not isinstance(rate, int | float)
        or rate
        not in (
            50,
            100,
            200,
        )
    ):
        raise ValueError(
            f"`rate` must be 50, 100 or 200 Hz (a divisor of the 200 Hz controller); got {rate!r}"
        )
    return float(rate)


def _specs(
    scenario: str,
    n_users: int,
    n_trials: int,
    random_state: Any,
    rate: float,
    pedal_pause: bool,
) -> list[TrialSpec]:
    n_users = check_count(n_users, "n_users")
    n_trials = check_count(n_trials, "n_trials")
    rate = _check_rate(rate)
    if not isinstance(pedal_pause, bool):
        raise TypeError(f"`pedal_pause` must be True or False; got {pedal_pause!r}")
    root = seed_sequence(random_state)
    sid = _SCENARIO_IDS[scenario]
    prefix = tuple(root.spawn_key)
    entropy = int(root.entropy)  # type: ignore[arg-type]
    pop_rng = np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=(*prefix, sid, 0)))
    styles = sample_population(n_users, pop_rng)
    return [
        TrialSpec(
            scenario=scenario,
            user=u,
            trial=t,
            style=styles[u].to_dict(),
            entropy=entropy,
            spawn_key=(*prefix, sid, 1, u, t),
            rate=rate,
            pedal_pause=pedal_pause,
        )
        for u in range(n_users)
        for t in range(n_trials)
    ]


def _run(
    specs: list[TrialSpec],
    executor: Executor | None,
    cache_dir: str | os.PathLike[str] | None,
    progress: bool,
    description: str,
) -> list[Recording]:
    keys = [f"{s.scenario}_{spec_key(s.to_json(), GENERATOR_VERSION)}" for s in specs]
    return map_trials(
        simulate_trial,
        specs,
        keys=keys,
        executor=executor,
        cache_dir=cache_dir,
        progress=progress,
        description=description,
    )


def peg_in_hole(
    n_users: int = 5,
    n_trials: int = 10,
    random_state: Any = 0,
    *,
    seed: Any = SEED_UNSET,
    executor: Executor | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
    pedal_pause: bool = False,
    rate: float = 100.0,
) -> list[Recording]:
    """Peg-in-hole trials: a 5 mm peg into the 1 cm bore of a 2 cm cylinder 30 cm away.

    Phases (ground truth ``labels``): QUIESCENT, PLACE, POSITION, INSERT, WITHDRAW, REMOVE,
    QUIESCENT. ``operator_labels`` switch a reaction delay after each true change.

    Parameters
    ----------
    n_users : int, default 5
        Simulated users, each with a style drawn from the seeded population.
    n_trials : int, default 10
        Trials per user (the hole moves by a few mm, the speed varies).
    random_state : int, SeedSequence, Generator or None, default 0
        Root seed; ``None`` is not reproducible (a Generator gives a seed drawn from it).
    seed : int, SeedSequence or None
        Deprecated name of ``random_state`` (warns `FutureWarning`).
    executor : concurrent.futures.Executor, optional
        Runs trials in parallel (e.g. a ``ProcessPoolExecutor``); sequential when omitted.
    cache_dir : str or path-like, optional
        Folder of cached trials, reused across calls.
    progress : bool, default True
        Show a progress bar.
    pedal_pause : bool, default False
        The hand pauses briefly at each pedal press.
    rate : {50, 100, 200}, default 100
        Sample rate (Hz).

    Returns
    -------
    list of Recording
        ``n_users * n_trials`` recordings, user-major.
    """
    random_state = renamed_seed(random_state, seed, "peg_in_hole")
    specs = _specs("peg_in_hole", n_users, n_trials, random_state, rate, pedal_pause)
    return _run(specs, executor, cache_dir, progress, "peg-in-hole")


def painting(
    n_users: int = 3,
    n_trials: int = 5,
    random_state: Any = 0,
    *,
    seed: Any = SEED_UNSET,
    executor: Executor | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
    pedal_pause: bool = False,
    rate: float = 100.0,
) -> list[Recording]:
    """Painting trials: four parallel 6 cm lines (two each way) with a needle on a plate.

    Phases: QUIESCENT, PLACE, POSITION, PAINT, REMOVE, QUIESCENT; PLACE, POSITION and REMOVE
    are generated exactly as in `peg_in_hole`. Parameters as in `peg_in_hole`.

    Returns
    -------
    list of Recording
    """
    random_state = renamed_seed(random_state, seed, "painting")
    specs = _specs("painting", n_users, n_trials, random_state, rate, pedal_pause)
    return _run(specs, executor, cache_dir, progress, "painting")


def targeting(
    n_users: int = 5,
    n_trials: int = 3,
    random_state: Any = 0,
    *,
    seed: Any = SEED_UNSET,
    executor: Executor | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
    pedal_pause: bool = False,
    rate: float = 200.0,
) -> list[Recording]:
    """Brain-phantom targeting toward 5 points on a dome, 200 Hz.

    Protocol (labels): IDLE, WANDERING, POINTING, IDLE, POINTING, WANDERING, IDLE; trial ``k``
    points at targets ``k mod 5`` and ``(k + 2) mod 5``. Parameters as in `peg_in_hole`.

    Returns
    -------
    list of Recording
    """
    random_state = renamed_seed(random_state, seed, "targeting")
    specs = _specs("targeting", n_users, n_trials, random_state, rate, pedal_pause)
    return _run(specs, executor, cache_dir, progress, "targeting")


def targeting_expert(
    n_trials: int = 30,
    random_state: Any = 0,
    *,
    seed: Any = SEED_UNSET,
    executor: Executor | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
    rate: float = 200.0,
) -> list[Recording]:
    """Simulate the expert training set: single-activity IDLE, WANDERING and POINTING trials.

    Parameters
    ----------
    n_trials : int, default 30
        Trials per activity.
    random_state, seed, executor, cache_dir, progress, rate
        As in `peg_in_hole`.

    Returns
    -------
    list of Recording
        ``3 * n_trials`` recordings (all IDLE trials, then WANDERING, then POINTING); each has
        ``meta["activity"]`` and ``meta["role"] == "expert"``.
    """
    n_trials = check_count(n_trials, "n_trials")
    rate = _check_rate(rate)
    root = seed_sequence(renamed_seed(random_state, seed, "targeting_expert"))
    prefix = tuple(root.spawn_key)
    entropy = int(root.entropy)  # type: ignore[arg-type]
    sid = _SCENARIO_IDS["targeting_expert"]
    specs = [
        TrialSpec(
            scenario="targeting_expert",
            user=-1,
            trial=t,
            style=EXPERT_STYLE.to_dict(),
            entropy=entropy,
            spawn_key=(*prefix, sid, a, t),
            rate=rate,
            activity=act,
        )
        for a, act in enumerate(("IDLE", "WANDERING", "POINTING"))
        for t in range(n_trials)
    ]
    return _run(specs, executor, cache_dir, progress, "targeting (expert)")
