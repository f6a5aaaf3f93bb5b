"""Seeding, parallel execution, caching and progress shared by the scenario functions."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent.data import Recording, load_dataset, save_dataset

__all__ = [
    "CACHE_VERSION",
    "cached",
    "check_count",
    "check_seed",
    "chunked",
    "random_state_seed",
    "run_tasks",
    "seed_sequences",
    "stream_sequences",
]

#: Bumped whenever the generators change what they produce, so old caches are not reused.
CACHE_VERSION = 2


def check_count(value: Any, name: str, minimum: int = 1) -> int:
    """Validate a count argument."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"`{name}` must be an integer >= {minimum}; got {value!r}")
    return int(value)


def check_seed(seed: Any, name: str = "random_state") -> int:
    """Validate a seed: a non-negative integer (kept so caches and metadata can name it)."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"`{name}` must be a non-negative integer; got {seed!r}")
    return int(seed)


def scenario_seeds(
    random_state: Any, stream: str, n: int
) -> tuple[list[np.random.SeedSequence], Any]:
    """``n`` seed sequences of one named stream from ``random_state``, and its JSON name.

    An int gives `seed_sequences` (the data of the integer seeds stay what they always
    were); a SeedSequence or Generator gives `stream_sequences` from `random_state_seed`.

    Parameters
    ----------
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator
    stream : str
    n : int

    Returns
    -------
    seqs : list of numpy.random.SeedSequence
    name : int or list
        For caches and the recordings' ``meta["seed"]``.
    """
    if isinstance(random_state, int | np.integer) and not isinstance(random_state, bool):
        seed = check_seed(random_state)
        return seed_sequences(seed, stream, n), seed
    root, name = random_state_seed(random_state)
    return stream_sequences(root, stream, n), name


def random_state_seed(random_state: Any) -> tuple[np.random.SeedSequence, Any]:
    """A root seed sequence from ``random_state`` and a JSON-able name of it.

    Parameters
    ----------
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator
        An int or a SeedSequence is used as is; a Generator gives a seed drawn from it
        (which advances it).

    Returns
    -------
    seq : numpy.random.SeedSequence
    name : int or list
        The int, or ``[entropy, spawn_key]`` of the sequence as lists of ints (for caches
        and metadata).
    """
    if isinstance(random_state, np.random.Generator):
        random_state = np.random.SeedSequence(int(random_state.integers(2**63)))
    if isinstance(random_state, np.random.SeedSequence):
        entropy = np.atleast_1d(np.asarray(random_state.entropy, dtype=object))
        name = [[int(v) for v in entropy], [int(k) for k in random_state.spawn_key]]
        return random_state, name
    if (
        isinstance(random_state, bool)
        or not isinstance(random_state, int | np.integer)
        or random_state < 0
    ):
        raise TypeError(
            "`random_state` must be a non-negative int, a numpy SeedSequence or a numpy "
            f"Generator; got {type(random_state).__name__} {random_state!r}. Pass a seed for "
            "reproducible data"
        )
    return np.random.SeedSequence(int(random_state)), int(random_state)


def stream_sequences(
    root: np.random.SeedSequence, stream: str, n: int
) -> list[np.random.SeedSequence]:
    """As `seed_sequences`, from a root SeedSequence instead of an int seed."""
    tag = int.from_bytes(hashlib.sha256(stream.encode()).digest()[:4], "little")
    return [
        np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, tag, i)) for i in range(n)
    ]


def seed_sequences(seed: int, stream: str, n: int) -> list[np.random.SeedSequence]:
    """``n`` independent seed sequences for one named stream of a scenario.

    The stream name keeps, e.g., the people of `gestures` and of `gesture_sequences` with
    the same seed independent of each other, and item ``i`` never depends on ``n``.
    """
    tag = int.from_bytes(hashlib.sha256(stream.encode()).digest()[:4], "little")
    return [np.random.SeedSequence([seed, tag, i]) for i in range(n)]


def chunked(
    seqs: Sequence[np.random.SeedSequence], config: dict[str, Any], n_trials: int, size: int
) -> list[tuple[Any, ...]]:
    """Tasks ``(seq, person, config, start, stop)`` covering each person's trials in chunks."""
    return [
        (seq, p, config, a, min(a + size, n_trials))
        for p, seq in enumerate(seqs)
        for a in range(0, n_trials, size)
    ]


def run_tasks(
    fn: Callable[..., list[Recording]],
    tasks: Sequence[tuple[Any, ...]],
    *,
    executor: Executor | None,
    progress: bool,
    description: str,
) -> list[Recording]:
    """Run ``fn(*task)`` for each task, in order, optionally on an executor, with progress.

    Each task returns a list of recordings; the lists are concatenated in task order, so
    the result does not depend on the executor or on scheduling.
    """
    if executor is not None and not isinstance(executor, Executor):
        raise TypeError(
            f"`executor` must be a concurrent.futures.Executor or None; got "
            f"{type(executor).__name__}"
        )
    results: list[list[Recording] | None] = [None] * len(tasks)
    from rich.progress import Progress

    with Progress(disable=not progress, transient=True) as bar:
        job = bar.add_task(description, total=len(tasks))
        if executor is None:
            for i, task in enumerate(tasks):
                results[i] = fn(*task)
                bar.advance(job)
        else:
            futures = {executor.submit(fn, *task): i for i, task in enumerate(tasks)}
            from concurrent.futures import as_completed

            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                bar.advance(job)
    out: list[Recording] = []
    for r in results:
        assert r is not None
        out.extend(r)
    return out


def cached(
    name: str,
    params: dict[str, Any],
    cache_dir: str | Path | None,
    build: Callable[[], list[Recording]],
) -> list[Recording]:
    """Return ``build()``, through a data-set folder under ``cache_dir`` keyed by the params.

    Parameters
    ----------
    name : str
        Scenario name (the folder prefix).
    params : dict
        Every argument that changes the output (JSON-serializable).
    cache_dir : str, path-like or None
        Cache root; None disables caching.
    build : callable
        Produces the recordings when the cache has no copy.

    Returns
    -------
    list of Recording
    """
    if cache_dir is None:
        return build()
    doc = json.dumps({"name": name, "version": CACHE_VERSION, **params}, sort_keys=True)
    key = hashlib.sha256(doc.encode()).hexdigest()[:16]
    folder = Path(cache_dir) / f"{name}-{key}"
    if (folder / "manifest.json").is_file():
        return load_dataset(folder)
    recs = build()
    save_dataset(recs, folder, meta={"scenario": name, "params": params}, overwrite=True)
    return recs
