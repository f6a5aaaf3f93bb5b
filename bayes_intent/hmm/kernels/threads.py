"""How many threads a batch of sequences may use, and the pool that runs its groups.

The mechanism only: the public, checked setting is ``bayes_intent.set_num_threads`` /
``bayes_intent.num_threads`` / ``bayes_intent.get_num_threads`` (``bayes_intent._threads``),
which passes integers >= 1 here.

:func:`get_num_threads` is the number of threads a batch may use.  In order of
precedence: a :func:`num_threads` block (this thread only), :func:`set_num_threads`
(process-wide), the environment variable ``BAYES_INTENT_NUM_THREADS``, and the default:
the cores this process may run on (``os.sched_getaffinity``) in the main thread of a
main process, and 1 in other threads and in child processes (the workers of an
``executor=``), so that parallel jobs do not multiply threads.  Work that does not gain
from a second thread asks :func:`run` for its own default (``default=1``), which only a
chosen count (:func:`chosen_threads`) overrides.

:func:`run` computes the groups of one call: the calling thread works on them itself and
``n - 1`` pool threads help it; a group running on a pool thread may split its own work
again (the class models of a classifier, then their E steps), and idle pool threads pick
those groups up, so no more than ``n`` threads compute at once for one call and no call
waits for a group that has not started.  How a batch of sequences is cut into groups is
``hmm.kernels.batching``.  :func:`trace` records when and where every group ran, and its
CPU time (``benchmarks/threads.py`` uses it to see where a second thread's time goes).

Examples
--------
>>> from bayes_intent.hmm.kernels.threads import get_num_threads, num_threads, run
>>> with num_threads(1):
...     get_num_threads()
1
>>> run(lambda i: i * i, 4)
[0, 1, 4, 9]
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

__all__ = [
    "ENV_VAR",
    "GroupTime",
    "available_cores",
    "chosen_threads",
    "get_num_threads",
    "in_batch",
    "num_threads",
    "run",
    "set_num_threads",
    "trace",
]

ENV_VAR = "BAYES_INTENT_NUM_THREADS"
"""Environment variable giving the default thread count (a positive integer)."""

_TLS = threading.local()
_LOCK = threading.Lock()
_setting: int | None = None
_env_cache: tuple[str | None, int | None] = (None, None)
_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_trace: list[GroupTime] | None = None
_calls = 0


class GroupTime(NamedTuple):
    """When, where and at what CPU cost one group of a :func:`run` call was computed.

    Attributes
    ----------
    call : int
        Number of the :func:`run` call in the trace, in the order the calls started.
    depth : int
        0 for a call made outside any group, 1 for a call made by a group, ...
    group : int
        Index of the group in its call.
    thread : str
        Name of the thread that computed it (the caller's, or a pool thread's).
    start, stop : float
        ``time.perf_counter()`` at its start and end, in seconds.
    cpu : float
        CPU time of its thread while it ran (``time.thread_time``), in seconds; it
        includes nested groups the same thread computed.
    """

    call: int
    depth: int
    group: int
    thread: str
    start: float
    stop: float
    cpu: float


@contextlib.contextmanager
def trace() -> Iterator[list[GroupTime]]:
    """Record every group computed by :func:`run` until the block ends.

    A diagnostic: the records show how evenly a batch's groups load the threads, how long
    a pool thread takes to join, and how much of a call runs outside its groups (compare
    the summed ``cpu`` with ``time.process_time``).  Not meant to be nested or used from
    several threads at once.

    Yields
    ------
    list of GroupTime
        Filled as groups finish (read it after the block).

    Examples
    --------
    >>> with trace() as records:
    ...     _ = run(lambda i: i, 3)
    >>> sorted(r.group for r in records)
    [0, 1, 2]
    """
    global _trace, _calls
    records: list[GroupTime] = []
    before = _trace
    _trace, _calls = records, 0
    try:
        yield records
    finally:
        _trace = before


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the system reports one).

    Returns
    -------
    int
    """
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except (AttributeError, OSError):  # pragma: no cover - platforms without affinity
        return max(os.cpu_count() or 1, 1)


def _env_threads() -> int | None:
    global _env_cache
    raw = os.environ.get(ENV_VAR)
    if raw == _env_cache[0]:
        return _env_cache[1]
    value = None
    if raw is not None and raw.strip():
        text = raw.strip()
        if not text.isdigit() or int(text) < 1:
            raise ValueError(
                f"environment variable `{ENV_VAR}` must be a positive integer (threads per "
                f"batch of sequences); got {raw!r}. Set it to e.g. 1 or 2, or unset it"
            )
        value = int(text)
    _env_cache = (raw, value)
    return value


def _default_threads() -> int:
    if multiprocessing.parent_process() is not None:
        return 1
    if threading.current_thread() is not threading.main_thread():
        return 1
    return available_cores()


def get_num_threads() -> int:
    """Threads a batch of sequences started from this thread may use.

    Returns
    -------
    int
        From a :func:`num_threads` block, else :func:`set_num_threads`, else the
        environment variable ``BAYES_INTENT_NUM_THREADS``, else the default (the available
        cores in the main thread of a main process, 1 elsewhere).

    Examples
    --------
    >>> from bayes_intent.hmm.kernels.threads import get_num_threads, num_threads
    >>> with num_threads(2):
    ...     get_num_threads()
    2
    """
    chosen = chosen_threads()
    return chosen if chosen is not None else _default_threads()


def chosen_threads() -> int | None:
    """The thread count chosen for this thread, or None where only the default applies.

    Chosen means a :func:`num_threads` block (or the group of a split batch, which carries
    its caller's count), :func:`set_num_threads`, or ``BAYES_INTENT_NUM_THREADS``.  Work
    that one thread does faster by default (``run(..., default=1)``) uses more threads only
    when they were chosen.

    Returns
    -------
    int or None

    Examples
    --------
    >>> from bayes_intent.hmm.kernels.threads import chosen_threads, num_threads
    >>> with num_threads(2):
    ...     chosen_threads()
    2
    """
    local = getattr(_TLS, "threads", None)
    if local is not None:
        return int(local)
    if _setting is not None:
        return _setting
    return _env_threads()


def set_num_threads(n: int | None) -> None:
    """Set the threads every batch of sequences may use, process-wide.

    Parameters
    ----------
    n : int >= 1, or None
        None returns to the environment variable or the default.

    Examples
    --------
    >>> from bayes_intent.hmm.kernels.threads import get_num_threads, set_num_threads
    >>> set_num_threads(1); get_num_threads()
    1
    >>> set_num_threads(None)
    """
    global _setting
    _setting = None if n is None else int(n)


@contextlib.contextmanager
def num_threads(n: int) -> Iterator[None]:
    """Use `n` threads for the batches started from this thread until the block ends.

    Parameters
    ----------
    n : int >= 1

    Examples
    --------
    >>> from bayes_intent.hmm.kernels.threads import get_num_threads, num_threads
    >>> with num_threads(1):
    ...     get_num_threads()
    1
    """
    before = getattr(_TLS, "threads", None)
    _TLS.threads = n
    try:
        yield
    finally:
        _TLS.threads = before


def in_batch() -> bool:
    """Whether this thread is running one group of a split batch of sequences.

    A kernel called from inside a group does not split its sequences again: the group
    already came from :func:`plan`.
    """
    return getattr(_TLS, "depth", 0) > 0


def _reset_after_fork() -> None:
    global _pool, _pool_size, _LOCK
    _pool, _pool_size, _LOCK = None, 0, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_reset_after_fork)


def _helpers(n: int) -> ThreadPoolExecutor:
    """The shared pool, with at least `n` threads (grown, never shrunk)."""
    global _pool, _pool_size
    with _LOCK:
        if _pool is None or _pool_size < n:
            old = _pool
            _pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="bayes_intent")
            _pool_size = n
            if old is not None:
                old.shutdown(wait=False)
        return _pool


class _Job:
    """Groups of one call, taken in index order by the caller and its helpers."""

    def __init__(self, fn: Callable[[int], object], n: int, threads: int, batch: bool) -> None:
        global _calls
        self.fn, self.n, self.threads, self.batch = fn, n, threads, batch
        self.call = -1
        # nesting of groups of any kind (batches and independent jobs), for the trace
        self.nest = getattr(_TLS, "nest", 0)
        if _trace is not None:
            with _LOCK:
                self.call, _calls = _calls, _calls + 1
        self.results: list[object] = [None] * n
        self.errors: dict[int, BaseException] = {}
        self.next = 0
        self.running = 0
        self.cond = threading.Condition()

    def work(self) -> None:
        before = (getattr(_TLS, "threads", None), getattr(_TLS, "depth", 0))
        # a helper's own nested batches see the caller's thread count
        _TLS.threads = self.threads
        try:
            while True:
                with self.cond:
                    if self.next >= self.n or self.errors:
                        return
                    i = self.next
                    self.next += 1
                    self.running += 1
                try:
                    _TLS.depth = before[1] + (1 if self.batch else 0)
                    if _trace is None:
                        self.results[i] = self.fn(i)
                    else:
                        self.results[i] = self._timed(i)
                except BaseException as exc:  # re-raised by the caller, in group order
                    with self.cond:
                        self.errors[i] = exc
                finally:
                    _TLS.depth = before[1]
                    with self.cond:
                        self.running -= 1
                        self.cond.notify_all()
        finally:
            _TLS.threads = before[0]

    def _timed(self, i: int) -> object:
        outer = getattr(_TLS, "nest", 0)
        _TLS.nest = self.nest + 1
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            out = self.fn(i)
        finally:
            _TLS.nest = outer
        t1, c1 = time.perf_counter(), time.thread_time()
        records = _trace
        if records is not None:
            name = threading.current_thread().name
            records.append(GroupTime(self.call, self.nest, i, name, t0, t1, c1 - c0))
        return out

    def wait(self) -> None:
        with self.cond:
            while self.running:
                self.cond.wait()


def run[T](
    fn: Callable[[int], T], n: int, *, batch: bool = True, default: int | None = None
) -> list[T]:
    """``[fn(0), ..., fn(n - 1)]``, on up to :func:`get_num_threads` threads.

    The calling thread computes groups too; exceptions propagate to it (the one of the
    lowest index when several groups fail; groups not yet started are skipped).

    Parameters
    ----------
    fn : callable
        ``fn(i)`` computes group `i`; groups must not write to shared memory except their
        own slices.
    n : int
        Number of groups.
    batch : bool, default True
        The groups are parts of one batch of sequences (kernels inside them do not split
        again); False for independent jobs (class models), whose own batches may split.
    default : int, optional
        Threads to use when no count was chosen (:func:`chosen_threads`), instead of the
        default of :func:`get_num_threads`: 1 for work that does not gain from a second
        thread (most of it holds the GIL).

    Returns
    -------
    list
        The results in group order.

    Examples
    --------
    >>> run(lambda i: 2 * i, 3)
    [0, 2, 4]
    """
    count = get_num_threads()
    threads = min(count if default is None else chosen_threads() or default, n)
    # the groups' own batches see the count of the calling thread, not the one of this call
    job = _Job(fn, n, count, batch)
    if threads > 1:
        pool = _helpers(threads - 1)
        for _ in range(threads - 1):
            pool.submit(job.work)
    job.work()
    job.wait()
    if job.errors:
        raise job.errors[min(job.errors)]
    return job.results  # type: ignore[return-value]
