"""The EM loop of every HMM: the starts `fit` tries, Baum–Welch iterations, convergence.

`EMTraining` is a mixin of `BaseHMM`: it needs the estimator's inference over blocks of
sequences (`_posteriors_blocks`, `_per_sequence`) and its emission, and gives it `fit`.
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, Self

import numpy as np

from bayes_intent._validation import check_random_state, check_scale
from bayes_intent.exceptions import ConvergenceWarning, NumericalWarning
from bayes_intent.hmm.initialization import (
    changepoint_segmentation,
    kmeans_assignments,
    segment_durations,
    time_ordered_labels,
    uniform_segmentation,
    viterbi_resegmentation,
)
from bayes_intent.hmm.topology import Topology

if TYPE_CHECKING:
    from collections.abc import Iterator

    from bayes_intent.hmm.emissions import Emission
    from bayes_intent.hmm.kernels import KernelBackend, Posteriors

__all__ = ["ConvergenceMonitor", "EMTraining"]


@dataclass
class ConvergenceMonitor:
    """Log-likelihood history of an EM fit (hmmlearn users know it as ``monitor_``).

    Attributes
    ----------
    tol : float
        Convergence threshold on the gain in total log-likelihood per iteration.
    n_iter : int
        Iteration limit.
    history : list of float
        Total log-likelihood of the training data before each M-step.
    converged : bool
        Whether the last gain fell below ``tol`` before the limit.
    """

    tol: float
    n_iter: int
    history: list[float] = field(default_factory=list)
    converged: bool = False

    @property
    def iter(self) -> int:
        """Number of EM iterations run."""
        return len(self.history)

    def report(self, log_prob: float) -> bool:
        """Record one iteration's log-likelihood; return True when converged."""
        self.history.append(float(log_prob))
        if len(self.history) >= 2 and self.history[-1] - self.history[-2] < self.tol:
            self.converged = True
        return self.converged


class EMTraining:
    """`fit` by expectation–maximization, for `BaseHMM` (which provides inference and settings)."""

    n_states: int
    n_iter: int
    tol: float
    init: str
    n_init: int | str
    random_state: Any
    verbose: bool
    emission_: Emission
    startprob_: np.ndarray
    transmat_: np.ndarray
    monitor_: ConvergenceMonitor
    _topology: Topology
    # Gaussian emissions square the data: `fit` checks its scale (`check_scale`) first
    _gaussian_data = False

    # Lloyd tolerance of the k-means state clustering (see `kmeans_assignments`): EM moves
    # the states anyway, and 1e-3 gave the same fitted likelihoods as running to a fixed
    # point on the Gaussian benchmark cases at half the passes
    _kmeans_tol = 1e-3
    # Viterbi re-segmentation rounds of the change-point start: on eleven simulated left-right
    # data sets (K = 3 to 20) the Gaussian alignments stopped changing after 2 to 10 rounds;
    # mixtures, whose k-means inside the states moves a few samples every round, use all 10
    _resegment_rounds = 10
    # EM iterations each of several starts gets before the best one is continued: on the
    # same eleven data sets the ranking of the starts after 5 iterations was already their
    # ranking after convergence
    _screen_iter = 5

    if TYPE_CHECKING:  # provided by BaseHMM and Estimator

        @property
        def n_features_(self) -> int:
            """Number of features the model was fitted with."""

        def _is_fitted(self) -> bool: ...
        def _check_settings(self) -> None: ...
        def _kernels(self) -> KernelBackend: ...
        def _resolve_topology(self) -> Topology: ...
        def _make_emission(self, n_features: int) -> Emission: ...
        def _check_X(
            self, X: Any, lengths: Any, fitting: bool
        ) -> tuple[np.ndarray, np.ndarray]: ...
        def _set_chain(
            self, startprob: np.ndarray, transmat: np.ndarray, topology: Topology
        ) -> None: ...
        def _per_sequence(
            self, op: Literal["score", "viterbi"], X: np.ndarray, bounds: np.ndarray
        ) -> list[Any]: ...
        def _block_plan(self, bounds: np.ndarray, op: Any = ...) -> list[Any]: ...
        def _posteriors_blocks(
            self,
            X: np.ndarray,
            bounds: np.ndarray,
            reuse: bool = False,
            plan: list[Any] | None = None,
        ) -> Iterator[tuple[tuple[int, int], int, Posteriors, dict[str, np.ndarray] | None]]: ...
        def _zero_probability_message(
            self, X: np.ndarray, bounds: np.ndarray, bad: np.ndarray
        ) -> str: ...
        def score(self, X: Any, lengths: Any = None) -> float:
            """Total log-likelihood of `X`."""

    def _start_methods(self, topo: Topology) -> list[str]:
        """The starts `fit` tries, in order: `init`'s, then the random ones `n_init` asks for.

        ``n_init="auto"`` with ``init="auto"`` tries three starts on left-to-right models
        (change points, uniform segmentation, time-ordered k-means), one elsewhere.
        """
        n_init = self.n_init
        message = (
            f"`n_init` must be 'auto' or an integer >= 1 (the number of starts); got {n_init!r}"
        )
        if isinstance(n_init, bool) or not (
            isinstance(n_init, numbers.Integral) or isinstance(n_init, str) and n_init == "auto"
        ):
            raise TypeError(message)
        if n_init != "auto" and int(n_init) < 1:
            raise ValueError(message)
        if self.init == "keep":
            return ["keep"]
        forward = topo.is_left_to_right
        first = self.init if self.init != "auto" else "changepoint" if forward else "kmeans"
        if n_init == "auto":
            if self.init == "auto" and forward:
                return ["changepoint", "uniform", "ordered-kmeans"]
            return [first]
        random_start = "ordered-kmeans" if forward else "kmeans"
        return [first] + [random_start] * (int(n_init) - 1)

    def _initialize(
        self, X: np.ndarray, bounds: np.ndarray, rng: np.random.Generator | None, method: str
    ) -> None:
        """Set the starting parameters of one of `_start_methods`' starts.

        `rng` None: seeded here if anything is drawn.
        """
        topo = self._resolve_topology()
        if method == "keep":
            if not self._is_fitted():
                raise ValueError(
                    "`init='keep'` needs current parameters; build the model with from_params(...) "
                    "or fit it once with another `init`"
                )
            if X.shape[1] != self.n_features_:
                raise ValueError(
                    f"`X` has {X.shape[1]} features but the model has {self.n_features_}"
                )
            return
        if rng is None:
            rng = check_random_state(self.random_state)
        lengths = np.diff(bounds)
        if method in ("kmeans", "ordered-kmeans"):
            labels = kmeans_assignments(X, self.n_states, rng, tol=self._kmeans_tol)
            if method == "ordered-kmeans":
                # cluster numbers are arbitrary; a left-right chain needs them in time order
                labels = time_ordered_labels(labels, lengths, self.n_states)
        elif method == "changepoint":
            features = self._segmentation_features(X)
            labels = changepoint_segmentation(features, lengths, self.n_states)
        else:
            labels = uniform_segmentation(lengths, self.n_states)
        emission = self._make_emission(X.shape[1])
        self.emission_ = emission
        # plain k-means labels jump back and forth in time: no durations to read from them
        durations_known = method != "kmeans"

        def refit(state_of_row: np.ndarray) -> None:
            if emission.kind != "frozen":
                emission.init_from_assignments(X, state_of_row, rng)
            durations = segment_durations(state_of_row, lengths, self.n_states)
            transmat = topo.initial_transmat(durations if durations_known else None)
            self._set_chain(topo.initial_startprob(), transmat, topo)

        def align() -> np.ndarray | None:
            parts = self._per_sequence("viterbi", X, bounds)
            if not all(np.all(np.isfinite(lp)) for lp, _ in parts):
                return None  # some sequence has no path; `_check_trainable` says which
            return np.concatenate([path for _, path in parts]).astype(np.intp)

        if method == "changepoint" and emission.kind != "frozen":
            viterbi_resegmentation(labels, refit, align, max_rounds=self._resegment_rounds)
        else:
            refit(labels)

    def _segmentation_features(self, X: np.ndarray) -> np.ndarray:
        """The features whose mean shifts `changepoint_segmentation` looks for (here `X`)."""
        return X

    def _check_trainable(self, X: np.ndarray, bounds: np.ndarray) -> None:
        lengths = np.diff(bounds)
        # A shortest start-to-end path visits each state at most once, so sequences of at
        # least n_states samples pass without the path search (run once per new topology).
        if lengths.min() >= self.n_states:
            return
        need = self._topology.min_length()
        short = np.flatnonzero(lengths < need)
        if short.size:
            raise ValueError(
                f"{short.size} training sequence(s) are shorter than the {need} samples the "
                f"{self._topology.name} topology needs to reach an end state (indices "
                f"{short[:10].tolist()}); they would score -inf. Drop them or allow earlier ends"
            )

    def fit(self, X: Any, lengths: Any = None) -> Self:
        """Estimate parameters by expectation–maximization (Baum–Welch).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or list of arrays
            Training sequences, concatenated.
        lengths : array-like of int, optional
            Sequence lengths; ``None`` for one sequence.

        Returns
        -------
        self
        """
        self._check_settings()
        X, bounds = self._check_X(X, lengths, fitting=self.init != "keep")
        if self._gaussian_data:
            check_scale(X, "X")
        # "keep" draws nothing: skip seeding a generator from fresh OS entropy
        keep_unseeded = self.init == "keep" and self.random_state is None
        rng = None if keep_unseeded else check_random_state(self.random_state)
        methods = self._start_methods(self._resolve_topology())
        n_iter = int(self.n_iter)
        # the kernels keep their work buffers of any size across the iterations
        with self._kernels().retain_buffers():
            if len(methods) == 1:
                self._initialize(X, bounds, rng, methods[0])
                self._check_trainable(X, bounds)
                self.monitor_ = ConvergenceMonitor(tol=float(self.tol), n_iter=n_iter)
                notes = self._em_iterations(X, bounds)
            else:
                notes = self._screen_starts(X, bounds, rng, methods)
                if n_iter > self.monitor_.iter and not self.monitor_.converged:
                    notes += self._em_iterations(X, bounds, n_iter - self.monitor_.iter)
        for note in dict.fromkeys(notes):
            warnings.warn(note, NumericalWarning, stacklevel=2)
        if self.n_iter > 0 and not self.monitor_.converged and self.tol > 0:
            warnings.warn(
                f"{type(self).__name__} did not converge in {self.n_iter} iterations (last gain "
                f"{self._last_gain():.3g} >= tol={self.tol}); raise `n_iter` or `tol`",
                ConvergenceWarning,
                stacklevel=2,
            )
        return self

    def _screen_starts(
        self, X: np.ndarray, bounds: np.ndarray, rng: np.random.Generator | None, methods: list[str]
    ) -> list[str]:
        """Run a few EM iterations from each start and keep the best; return its notes.

        The best is the start with the highest training log-likelihood after
        ``_screen_iter`` iterations; `fit` continues it to convergence.
        """
        best: tuple[float, dict[str, Any], list[str]] | None = None
        fitted = ("emission_", "startprob_", "transmat_", "monitor_")
        for method in methods:
            self._initialize(X, bounds, rng, method)
            self._check_trainable(X, bounds)
            self.monitor_ = ConvergenceMonitor(tol=float(self.tol), n_iter=int(self.n_iter))
            notes = self._em_iterations(X, bounds, min(self._screen_iter, int(self.n_iter)))
            history = self.monitor_.history
            log_prob = history[-1] if history else self.score(X, np.diff(bounds))
            if best is None or log_prob > best[0]:
                best = (log_prob, {name: getattr(self, name) for name in fitted}, notes)
        assert best is not None
        for name, value in best[1].items():
            setattr(self, name, value)
        return best[2]

    def _em_iterations(
        self, X: np.ndarray, bounds: np.ndarray, n_iter: int | None = None
    ) -> list[str]:
        """Run up to `n_iter` (default ``self.n_iter``) EM iterations; return the notes."""
        topo = self._topology
        notes: list[str] = []
        done = self.monitor_.iter
        # the blocks and groups depend only on the sequence lengths: planned once per fit
        plan = self._block_plan(bounds)
        for iteration in range(done, done + int(self.n_iter if n_iter is None else n_iter)):
            stats: dict[str, np.ndarray] | None = None
            trans_counts = start_counts = np.empty(0)
            total = 0.0
            blocks = self._posteriors_blocks(X, bounds, reuse=True, plan=plan)
            for _, s0, post, block_stats in blocks:
                log_prob = post.log_prob
                block_total = float(log_prob.sum())
                # a finite sum proves every term finite (NaN and -inf propagate)
                if not np.isfinite(block_total):
                    bad = s0 + np.flatnonzero(~np.isfinite(log_prob))
                    if bad.size:
                        raise ValueError(
                            f"at EM iteration {iteration}: "
                            + self._zero_probability_message(X, bounds, bad)
                        )
                total += block_total
                assert block_stats is not None
                if stats is None:
                    # the first block's arrays are fresh: they become the totals (the same
                    # values as adding them to zeros)
                    stats = block_stats
                    trans_counts, start_counts = post.trans_counts, post.start_counts
                    continue
                trans_counts = trans_counts + post.trans_counts
                start_counts = start_counts + post.start_counts
                for name, value in block_stats.items():
                    stats[name] = stats[name] + value
            history = self.monitor_.history
            if history and total < history[-1] - 1e-8 * abs(history[-1]) - 1e-8:
                notes.append(
                    f"log-likelihood decreased from {history[-1]:.6g} to {total:.6g} at "
                    f"iteration {iteration} (variance floors or empty states were active)"
                )
            if self.verbose:
                print(f"{type(self).__name__} iteration {iteration}: log-likelihood {total:.6f}")
            converged = self.monitor_.report(total)
            assert stats is not None  # every fit has at least one block
            self._m_step_chain(start_counts, trans_counts, topo)
            notes.extend(self.emission_.m_step(stats))
            if converged:
                break
        return notes

    def _last_gain(self) -> float:
        h = self.monitor_.history
        return h[-1] - h[-2] if len(h) >= 2 else float("inf")

    @property
    def converged_(self) -> bool:
        """Whether the last `fit` met its tolerance."""
        return bool(getattr(self, "monitor_", None) and self.monitor_.converged)

    def _m_step_chain(
        self, start_counts: np.ndarray, trans_counts: np.ndarray, topo: Topology
    ) -> None:
        start = np.where(topo.start_mask, start_counts, 0.0)
        total = start.sum()
        if total > 0:
            self.startprob_ = start / total
        counts = np.where(topo.trans_mask, trans_counts, 0.0)
        row_sums = counts.sum(axis=1, keepdims=True)
        visited = row_sums[:, 0] > 0
        if visited.all():  # the usual case: every state was left, no row to keep
            self.transmat_ = counts / row_sums
            return
        # A state never left keeps its previous row rather than becoming 0/0.
        self.transmat_ = np.where(
            visited[:, None], counts / np.where(row_sums > 0, row_sums, 1.0), self.transmat_
        )
