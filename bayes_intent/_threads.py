"""The thread-count setting of batches of sequences: how many threads one call may use.

Batches of sequences (scoring, posteriors and EM, Viterbi, the class models of a
classifier, batch recognition) are split into groups that run on several threads; the
result does not depend on the thread count (bit for bit).  The count is, in order of
precedence: a :func:`num_threads` block (the calling thread only), :func:`set_num_threads`
(the whole process), the environment variable ``BAYES_INTENT_NUM_THREADS``, and the
default: the cores the process may run on (``os.sched_getaffinity``) in the main thread
of a main process, 1 in other threads and in child processes (``executor=`` workers), so
that parallel jobs do not multiply threads.  Batches too small to gain from a thread run
whole on the calling thread whatever the setting, and work that one thread does faster
uses one unless a count is set (the rule: :func:`set_num_threads`).

Examples
--------
>>> import bayes_intent
>>> with bayes_intent.num_threads(1):
...     bayes_intent.get_num_threads()
1
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from bayes_intent._validation import check_positive_int
from bayes_intent.hmm.kernels import threads

__all__ = ["get_num_threads", "num_threads", "set_num_threads"]


def get_num_threads() -> int:
    """Threads a batch of sequences started from this thread may use.

    Returns
    -------
    int
        From a :func:`num_threads` block, else :func:`set_num_threads`, else
        ``BAYES_INTENT_NUM_THREADS``, else the default (the available cores in the main
        thread of a main process, 1 elsewhere).

    Raises
    ------
    ValueError
        If ``BAYES_INTENT_NUM_THREADS`` is set and is not a positive integer.

    Examples
    --------
    >>> import bayes_intent
    >>> bayes_intent.get_num_threads() >= 1
    True
    """
    return threads.get_num_threads()


def set_num_threads(n: int | None) -> None:
    """Set the threads every batch of sequences may use, for the whole process.

    Where no count is set (here, by :func:`num_threads` or by ``BAYES_INTENT_NUM_THREADS``)
    the default is one thread wherever one thread is faster, the available cores elsewhere:

    - scoring, posteriors, Viterbi and EM over a batch, and a classifier's class models,
      use the available cores (in the main thread of a main process; one thread in other
      threads and in ``executor=`` workers);
    - a batch with too little work for two groups (less than twice
      ``hmm.kernels.batching.GROUP_WORK``, about 5 ms of posteriors on one core: e.g.
      fewer than 16 sequences of 500 samples at 20 states) runs whole on the calling
      thread whatever the count;
    - ``recognize.recognize_batch`` without an executor (the network decoders, which hold
      the GIL for most of a recording) uses one thread.

    A count set here, by :func:`num_threads` or by the environment variable applies to all
    of them.  The results are the same, bit for bit, with any count.

    Parameters
    ----------
    n : int >= 1, or None
        None returns to ``BAYES_INTENT_NUM_THREADS`` or the default.

    Examples
    --------
    >>> import bayes_intent
    >>> bayes_intent.set_num_threads(1)
    >>> bayes_intent.get_num_threads()
    1
    >>> bayes_intent.set_num_threads(None)
    """
    threads.set_num_threads(None if n is None else check_positive_int(n, "n"))


@contextlib.contextmanager
def num_threads(n: int) -> Iterator[None]:
    """Use `n` threads for the batches started from this thread until the block ends.

    Parameters
    ----------
    n : int >= 1

    Examples
    --------
    >>> import numpy as np
    >>> import bayes_intent
    >>> from bayes_intent.hmm import GaussianHMM
    >>> hmm = GaussianHMM.from_params([1.0, 0.0], [[0.9, 0.1], [0.0, 1.0]], [[0.0], [3.0]],
    ...                               [[1.0], [1.0]])
    >>> X = np.zeros((40, 1))
    >>> with bayes_intent.num_threads(2):
    ...     two = hmm.score_sequences(X, [10, 10, 20])
    >>> with bayes_intent.num_threads(1):
    ...     one = hmm.score_sequences(X, [10, 10, 20])
    >>> bool(np.array_equal(one, two))
    True
    """
    with threads.num_threads(check_positive_int(n, "n")):
        yield
