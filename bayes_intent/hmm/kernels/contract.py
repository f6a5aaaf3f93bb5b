"""The backend contract of the HMM kernels: the functions a backend provides and their results.

Two backends implement it completely: the compiled kernels (``bayes_intent.hmm.kernels``)
and the NumPy reference (``bayes_intent.hmm.kernels.reference``).  Estimators choose one
by name (``implementation="numba"`` or ``"reference"``) and call it only through
:class:`KernelBackend`, so either can stand in for the other; the tests check that both
modules have every member with the same parameters, and compare their results.

Every batch function takes the same head of arguments: ``log_startprob`` (K,),
``log_transmat`` (K, K), ``log_endprob`` (K,), ``log_lik`` (N, K) and ``bounds``
(n_seq + 1,), the int64 row offsets of the concatenated sequences.  Results with more than
one array are named tuples (they still unpack like the plain tuples they replace); the
converted models of the streaming entries are records of each backend's own, passed back
unchanged.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from typing import Any, NamedTuple, Protocol

import numpy as np

__all__ = [
    "KERNEL_NAMES",
    "STREAM_NAMES",
    "BUFFER_NAMES",
    "ChunkViterbi",
    "Filtered",
    "KernelBackend",
    "Posteriors",
    "ViterbiPath",
]

KERNEL_NAMES = ("score", "forward", "backward", "posteriors", "viterbi", "sample_paths")
"""The six operations over concatenated sequences (plus :meth:`KernelBackend.posteriors_into`)."""

STREAM_NAMES = (
    "viterbi_chunk",
    "forward_carry_params",
    "forward_carry",
    "score_models_params",
    "score_models",
)
"""Entries for streams and windows: Viterbi and the forward pass carried from one chunk to
the next, and many models scored over the same short windows."""

BUFFER_NAMES = ("buffer", "release_buffers", "retain_buffers")
"""Work buffers the estimators borrow from the backend (the reference allocates fresh ones)."""


class Filtered(NamedTuple):
    """Result of ``forward``.

    Attributes
    ----------
    log_prob : ndarray of shape (n_seq,)
        ``log p(x, end)`` per sequence.
    filtered : ndarray of shape (N, K)
        ``P(z_t | x_{1:t})`` (the end vector not applied); zero rows once a prefix is
        impossible.
    """

    log_prob: np.ndarray
    filtered: np.ndarray


class Posteriors(NamedTuple):
    """Result of ``posteriors`` / ``posteriors_into`` (the E step).

    Attributes
    ----------
    log_prob : ndarray of shape (n_seq,)
    gamma : ndarray of shape (N, K)
        ``P(z_t | x, end)``; zero rows for impossible sequences.
    trans_counts : ndarray of shape (K, K)
        Expected transition counts summed over all steps and sequences.
    start_counts : ndarray of shape (K,)
        Sum of the first posterior row of every sequence.
    """

    log_prob: np.ndarray
    gamma: np.ndarray
    trans_counts: np.ndarray
    start_counts: np.ndarray


class ViterbiPath(NamedTuple):
    """Result of ``viterbi``.

    Attributes
    ----------
    log_prob : ndarray of shape (n_seq,)
        ``max_z log p(x, z, end)``.
    path : ndarray of shape (N,), int64
        The maximizing states (first maximal state on ties); -1 for impossible sequences.
    """

    log_prob: np.ndarray
    path: np.ndarray


class ChunkViterbi(NamedTuple):
    """Result of ``viterbi_chunk``: the state carried to the next chunk and the back pointers.

    Attributes
    ----------
    scores : ndarray of shape (K,)
        Scores after the chunk's last row, relative to `offset`.
    offset : float
    back : ndarray of shape (n, K), int64
        Best predecessor of each state at each row; -1 where there is none.
    """

    scores: np.ndarray
    offset: float
    back: np.ndarray


class KernelBackend(Protocol):
    """What an inference backend provides; both kernel modules satisfy it as modules.

    Examples
    --------
    >>> from bayes_intent.hmm import kernels
    >>> from bayes_intent.hmm.kernels import reference
    >>> backends: list[KernelBackend] = [kernels, reference]
    >>> all(callable(getattr(b, name)) for b in backends for name in KERNEL_NAMES)
    True
    """

    def score(
        self,
        log_startprob: np.ndarray,
        log_transmat: np.ndarray,
        log_endprob: np.ndarray,
        log_lik: np.ndarray,
        bounds: np.ndarray,
    ) -> np.ndarray:
        """Log probability of each sequence, shape (n_seq,)."""
        ...

    def forward(
        self,
        log_startprob: np.ndarray,
        log_transmat: np.ndarray,
        log_endprob: np.ndarray,
        log_lik: np.ndarray,
        bounds: np.ndarray,
    ) -> Filtered:
        """Log probabilities and filtered state probabilities."""
        ...

    def backward(
        self,
        log_startprob: np.ndarray,
        log_transmat: np.ndarray,
        log_endprob: np.ndarray,
        log_lik: np.ndarray,
        bounds: np.ndarray,
    ) -> np.ndarray:
        """Log backward variables, shape (N, K)."""
        ...

    def posteriors(
        self,
        log_startprob: np.ndarray,
        log_transmat: np.ndarray,
        log_endprob: np.ndarray,
        log_lik: np.ndarray,
        bounds: np.ndarray,
    ) -> Posteriors:
        """Smoothed posteriors and expected counts."""
        ...

    def posteriors_into(
        self,
        log_startprob: np.ndarray,
        log_transmat: np.ndarray,
        log_endprob: np.ndarray,
        log_lik: np.ndarray,
        bounds: np.ndarray,
        gamma: np.ndarray,
    ) -> Posteriors:
        """`posteriors` writing the posteriors into `gamma` (N, K)."""
        ...

    def viterbi(
        self,
        log_startprob: np.ndarray,
        log_transmat: np.ndarray,
        log_endprob: np.ndarray,
        log_lik: np.ndarray,
        bounds: np.ndarray,
    ) -> ViterbiPath:
        """Most probable state path of each sequence and its log probability."""
        ...

    def sample_paths(
        self,
        log_startprob: np.ndarray,
        log_transmat: np.ndarray,
        log_endprob: np.ndarray,
        log_lik: np.ndarray,
        bounds: np.ndarray,
        uniforms: np.ndarray,
    ) -> np.ndarray:
        """Posterior state paths drawn with the given uniforms, shape (n_draws, N)."""
        ...

    def viterbi_chunk(
        self,
        log_startprob: np.ndarray,
        log_transmat: np.ndarray,
        log_lik: np.ndarray,
        scores: np.ndarray,
        offset: float,
        start: bool,
    ) -> ChunkViterbi:
        """Viterbi over the next rows of one stream."""
        ...

    def forward_carry_params(self, log_startprob: np.ndarray, log_transmat: np.ndarray) -> Any:
        """A model converted once for `forward_carry` (a record of the backend's own)."""
        ...

    def forward_carry(
        self,
        params: Any,
        log_lik: np.ndarray,
        carry: np.ndarray,
        started: bool,
        filtered: np.ndarray,
    ) -> float:
        """Continue a forward pass over the next rows of one stream; returns log p(chunk | past)."""
        ...

    def score_models_params(
        self, log_startprobs: np.ndarray, log_transmats: np.ndarray, log_endprobs: np.ndarray
    ) -> Any:
        """M models converted once for `score_models` (a record of the backend's own)."""
        ...

    def score_models(
        self, params: Any, log_lik: np.ndarray, bounds: np.ndarray, group: np.ndarray
    ) -> np.ndarray:
        """Log probability of every sequence under every model, shape (n_seq, M)."""
        ...

    def buffer(self, name: str, rows: int, cols: int) -> np.ndarray:
        """A (rows, cols) float64 work array (1-D of length `rows` if ``cols = 0``)."""
        ...

    def release_buffers(self) -> None:
        """Free the work buffers kept for the calling thread."""
        ...

    def retain_buffers(self) -> AbstractContextManager[None]:
        """Keep the calling thread's work buffers of any size until the block ends."""
        ...
