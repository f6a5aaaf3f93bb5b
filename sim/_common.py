"""Shared helpers of the simulators: seeding, caching, parallel map with a progress bar."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from bayes_intent._validation import UNSET, check_random_state, renamed_argument
from bayes_intent.data import Recording

__all__ = ["SEED_UNSET", "check_count", "map_trials", "renamed_seed", "seed_sequence", "spec_key"]

T = TypeVar("T")


SEED_UNSET: Any = UNSET
"""Default of the deprecated ``seed`` keyword: not given."""


def renamed_seed(random_state: Any, seed: Any, func: str) -> Any:
    """The ``random_state`` in force, honouring the deprecated ``seed`` keyword of ``func``.

    ``seed=`` still works (it wins over ``random_state``) but warns `FutureWarning`: the
    scenario functions take ``random_state``, like the rest of the package.
    """
    return renamed_argument(random_state, seed, "seed", "random_state", func, stacklevel=4)


def seed_sequence(seed: Any, name: str = "random_state") -> np.random.SeedSequence:
    """Turn a user seed into a `numpy.random.SeedSequence`.

    Parameters
    ----------
    seed : int, SeedSequence, Generator or None
        The types `bayes_intent._validation.check_random_state` accepts. ``None`` draws fresh
        entropy (the run is then not reproducible); a Generator gives a seed drawn from it
        (which advances it).
    name : str
        Argument name for error messages.

    Returns
    -------
    numpy.random.SeedSequence
    """
    if isinstance(seed, np.random.Generator):
        check_random_state(seed, name)
        return np.random.SeedSequence(int(seed.integers(2**63)))
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if seed is None:
        return np.random.SeedSequence()
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise TypeError(
            f"`{name}` must be a non-negative int, a SeedSequence, a Generator or None; got "
            f"{seed!r}"
        )
    return np.random.SeedSequence(int(seed))


def check_count(value: Any, name: str, minimum: int = 1) -> int:
    """Validate a count argument such as ``n_users``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"`{name}` must be an integer >= {minimum}; got {value!r}")
    return int(value)


def spec_key(spec: Any, version: str) -> str:
    """Stable short hash of a JSON-serializable trial description and a generator version."""
    text = json.dumps({"spec": spec, "version": version}, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]


def map_trials(
    fn: Callable[[Any], Recording],
    specs: Sequence[Any],
    *,
    keys: Sequence[str] | None = None,
    executor: Executor | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
    description: str = "simulating",
) -> list[Recording]:
    """Run ``fn`` on every spec (in order), with an optional cache folder and executor.

    Parameters
    ----------
    fn : callable
        A picklable top-level function ``spec -> Recording``.
    specs : sequence
        Picklable trial descriptions.
    keys : sequence of str, optional
        Cache file stems, one per spec; required with ``cache_dir``.
    executor : concurrent.futures.Executor, optional
        Runs the trials; in-process and sequential when omitted.
    cache_dir : str or path-like, optional
        Recordings found here are loaded instead of simulated; new ones are saved here.
    progress : bool, default True
        Show a rich progress bar.
    description : str
        Progress bar label.

    Returns
    -------
    list of Recording
        In the order of ``specs``.
    """
    if executor is not None and not isinstance(executor, Executor):
        raise TypeError(
            f"`executor` must be a concurrent.futures.Executor or None; got "
            f"{type(executor).__name__}"
        )
    results: list[Recording | None] = [None] * len(specs)
    cache = Path(cache_dir) if cache_dir is not None else None
    todo = list(range(len(specs)))
    if cache is not None:
        if keys is None or len(keys) != len(specs):
            raise ValueError("`keys` must give one cache name per spec when caching")
        cache.mkdir(parents=True, exist_ok=True)
        todo = []
        for i, key in enumerate(keys):
            if (cache / f"{key}.json").is_file():
                try:
                    results[i] = Recording.load(cache / key)
                    continue
                except (ValueError, OSError):
                    pass  # a damaged cache entry is simply regenerated
            todo.append(i)

    def store(i: int, rec: Recording) -> None:
        results[i] = rec
        if cache is not None and keys is not None:
            rec.save(cache / keys[i])

    from rich.progress import Progress

    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task(description, total=len(specs), completed=len(specs) - len(todo))
        if executor is None:
            for i in todo:
                store(i, fn(specs[i]))
                bar.advance(task)
        else:
            futures = {i: executor.submit(fn, specs[i]) for i in todo}
            for i in todo:  # in order: results are deterministic whatever the scheduling
                store(i, futures[i].result())
                bar.advance(task)
    return [r for r in results if r is not None]
