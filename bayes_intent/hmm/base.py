"""The public estimator shared by every HMM: settings, checks, inference, sampling, selection.

Subclasses only say which emission they use (`_make_emission`); everything else lives once
in `BaseHMM` and its two mixins: the EM loop and its starts (`hmm.training`) and save/load
(`hmm.files`). Inference runs on the kernels over blocks of sequences, with bounded memory.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, Literal, NamedTuple

import numpy as np

from bayes_intent._numeric import safe_log
from bayes_intent._validation import (
    check_positive_float,
    check_positive_int,
    check_random_state,
    check_sequences,
    check_stochastic,
)
from bayes_intent.hmm import kernels
from bayes_intent.hmm.emissions import Emission
from bayes_intent.hmm.files import HMMFiles
from bayes_intent.hmm.kernels import KernelBackend, Posteriors, ViterbiPath, batching, reference
from bayes_intent.hmm.topology import Topology, custom, resolve
from bayes_intent.hmm.training import ConvergenceMonitor, EMTraining

__all__ = ["BaseHMM", "ConvergenceMonitor"]

_BACKENDS: dict[str, KernelBackend] = {"numba": kernels, "reference": reference}
_INIT_METHODS = ("auto", "kmeans", "changepoint", "uniform", "keep")


def _sequence_blocks(bounds: np.ndarray, max_rows: int) -> list[tuple[int, int]]:
    """Split sequences into consecutive groups of at most ``max_rows`` rows (long ones alone)."""
    n_seq = len(bounds) - 1
    if bounds[-1] <= max_rows:  # the usual case: everything fits in one block
        return [(0, n_seq)]
    blocks: list[tuple[int, int]] = []
    start = 0
    while start < n_seq:
        stop = start + 1
        while stop < n_seq and bounds[stop + 1] - bounds[start] <= max_rows:
            stop += 1
        blocks.append((start, stop))
        start = stop
    return blocks


class _Block(NamedTuple):
    """Sequences ``s0 .. s1 - 1`` (rows ``r0 .. r1 - 1``) and the groups they run as."""

    s0: int
    s1: int
    r0: int
    r1: int
    groups: list[batching.Group]


class BaseHMM(EMTraining, HMMFiles):
    """Common base of the HMM estimators; not used directly.

    Parameters
    ----------
    n_states : int
        Number of hidden states.
    topology : {"ergodic", "left-right", "linear"} or Topology
        Allowed starts, transitions and ends; forbidden ones stay exactly zero through training.
    n_iter : int
        Maximum number of EM iterations.
    tol : float
        Stop when an iteration gains less than ``tol`` (``>= 0``) in total log-likelihood.
        ``tol=0`` runs until the log-likelihood stops increasing or ``n_iter`` is reached,
        without a `ConvergenceWarning`.
    init : {"auto", "kmeans", "changepoint", "uniform", "keep"}
        How `fit` starts: k-means clustering of all samples ("kmeans", the "auto" choice for
        models with backward transitions); each sequence cut into the states at its largest
        mean shifts, then Viterbi re-segmentation until the alignment stops changing
        ("changepoint", the "auto" choice for left-to-right models; the segmentation is
        not random); uniform segmentation of each sequence into the states ("uniform", HTK's
        HInit start, which gets stuck when the states last very differently); or the current
        parameters ("keep", e.g. after `from_params`).
    n_init : "auto" or int
        Number of starts. Each start gets a few EM iterations and the one with the highest
        training log-likelihood is trained to convergence. The first start is `init`'s; the
        others are random: k-means labels drawn from ``random_state`` (put in time order for
        left-to-right models). "auto" (the default): with ``init="auto"``, left-to-right
        models try three starts (change points, uniform segmentation, time-ordered k-means),
        other models one; with any other `init`, one start. ``init="keep"`` has one start.
    var_floor : float
        Relative variance floor: state variances never fall below ``var_floor`` times the
        variance of the training data in that feature (HTK's ``-f`` floor). Default 1e-3.
    block_rows : int
        EM and scoring process sequences in groups of about this many samples, bounding peak
        memory at a few (block_rows, n_states) arrays whatever the size of the data set.
    implementation : {"numba", "reference"}
        Compiled kernels, or the plain NumPy log-space reference (slow; for checking).
    random_state : None, int, SeedSequence or Generator
        Seed for initialization and sampling.
    verbose : bool
        Print the log-likelihood of every iteration.
    """

    emission_: Emission
    startprob_: np.ndarray
    transmat_: np.ndarray
    monitor_: ConvergenceMonitor

    def __init__(
        self,
        n_states: int = 1,
        *,
        topology: str | Topology = "ergodic",
        n_iter: int = 100,
        tol: float = 1e-4,
        init: str = "auto",
        n_init: int | str = "auto",
        var_floor: float = 1e-3,
        block_rows: int = 65536,
        implementation: str = "numba",
        random_state: Any = None,
        verbose: bool = False,
    ) -> None:
        self.n_states = n_states
        self.topology = topology
        self.n_iter = n_iter
        self.tol = tol
        self.init = init
        self.n_init = n_init
        self.var_floor = var_floor
        self.block_rows = block_rows
        self.implementation = implementation
        self.random_state = random_state
        self.verbose = verbose

    # ------------------------------------------------------------------ hooks for subclasses
    def _make_emission(self, n_features: int) -> Emission:
        raise NotImplementedError

    def _check_X(self, X: Any, lengths: Any, fitting: bool) -> tuple[np.ndarray, np.ndarray]:
        n_features = None if fitting or not self._is_fitted() else self.n_features_
        return check_sequences(X, lengths, n_features=n_features)

    # ------------------------------------------------------------------ checks
    _fitted_attr = "emission_"

    def _not_fitted_message(self) -> str:
        name = type(self).__name__
        return (
            f"this {name} is not fitted yet; call fit(X, lengths) or build it with "
            f"{name}.from_params(...)"
        )

    def _kernels(self) -> KernelBackend:
        """The inference backend named by `implementation` (both implement the contract)."""
        if self.implementation not in _BACKENDS:
            raise ValueError(
                f"`implementation` must be one of {sorted(_BACKENDS)}; got {self.implementation!r}"
            )
        return _BACKENDS[self.implementation]

    def _check_settings(self) -> None:
        """Check every constructor argument, before `fit` does any work."""
        check_positive_int(self.n_states, "n_states")
        check_positive_int(self.n_iter, "n_iter", minimum=0)
        check_positive_int(self.block_rows, "block_rows")
        if self.init not in _INIT_METHODS:
            raise ValueError(f"`init` must be one of {list(_INIT_METHODS)}; got {self.init!r}")
        # a negative tolerance would declare convergence after a decrease and hide the
        # ConvergenceWarning; 0 is the documented "run to n_iter" setting
        check_positive_float(self.tol, "tol", allow_zero=True)
        check_positive_float(self.var_floor, "var_floor")
        self._kernels()

    def _resolve_topology(self) -> Topology:
        # a named topology is built (masks, reachability checks) once per name and size:
        # each fit resolves it several times and the build costs about a millisecond
        key = (self.topology, self.n_states) if isinstance(self.topology, str) else None
        cached = getattr(self, "_named_topology", None)
        if key is not None and cached is not None and cached[0] == key:
            return cached[1]
        topo = resolve(self.topology, self.n_states)
        if topo.n_states != self.n_states:
            raise ValueError(
                f"`topology` has {topo.n_states} states but `n_states` is {self.n_states}"
            )
        if key is not None:
            self._named_topology = (key, topo)
        return topo

    @property
    def topology_(self) -> Topology:
        """The structural masks in force (resolved from ``topology``)."""
        self._check_fitted()
        return self._topology

    @property
    def n_features_(self) -> int:
        """Number of features the model was fitted with."""
        self._check_fitted()
        return int(self.emission_.n_features)

    # ------------------------------------------------------------------ parameters as logs
    def _log_params(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        topo = self._topology
        cached = getattr(self, "_log_end", None)
        # the end mask is fixed with the topology: its logs are taken once per topology
        if cached is None or cached[0] is not topo:
            log_end = np.ascontiguousarray(topo.log_endprob(), dtype=np.float64)
            cached = self._log_end = (topo, log_end)
        return safe_log(self.startprob_), safe_log(self.transmat_), cached[1]

    def _set_chain(self, startprob: np.ndarray, transmat: np.ndarray, topology: Topology) -> None:
        self._topology = topology
        self.startprob_ = np.ascontiguousarray(startprob, dtype=np.float64)
        self.transmat_ = np.ascontiguousarray(transmat, dtype=np.float64)

    # ------------------------------------------------------------------ inference over blocks
    def _zero_probability_message(self, X: np.ndarray, bounds: np.ndarray, bad: np.ndarray) -> str:
        """Say why sequences ``bad`` have zero probability: the data's range, or the topology.

        Emission log-likelihoods that are -inf for every state (or NaN) at some sample mean
        that float64 could not evaluate the densities there, typically data far outside the
        scale the emissions were fitted on; only when they are finite is the topology to blame.
        """
        first = int(bad[0])
        r0, r1 = int(bounds[first]), int(bounds[first + 1])
        with np.errstate(all="ignore"):
            log_lik = np.asarray(self.emission_.log_likelihood(X[r0:r1]))
        broken = np.isnan(log_lik).any(axis=1) | ~np.isfinite(log_lik).any(axis=1)
        if not broken.any():
            return self._too_short_message(bounds, bad)
        row = r0 + int(np.flatnonzero(broken)[0])
        magnitude = float(np.max(np.abs(X[r0:r1])))
        return (
            f"{bad.size} sequence(s) have zero probability under the model (indices "
            f"{bad[:10].tolist()}{'...' if bad.size > 10 else ''}): at row {row} the emission "
            f"log-likelihood of every state is -inf or NaN in float64, because the data (magnitude "
            f"{magnitude:.3g}, largest |value|) lie too far from every state on their scale. "
            "Rescale the data to the scale the model was fitted on (or standardize features)"
        )

    def _too_short_message(self, bounds: np.ndarray, bad: np.ndarray) -> str:
        lengths = np.diff(bounds)
        need = self._topology.min_length()
        first = int(bad[0])
        detail = f"sequence {first} has {int(lengths[first])} samples" + (
            f" and the {self._topology.name} topology needs at least {need}"
            if lengths[first] < need
            else ""
        )
        return (
            f"{bad.size} sequence(s) have zero probability under the model (indices "
            f"{bad[:10].tolist()}{'...' if bad.size > 10 else ''}); {detail}. Drop sequences the "
            "topology cannot emit, or allow more transitions/end states"
        )

    def _work(self, kern: KernelBackend, name: str, rows: int) -> np.ndarray:
        """A reusable (rows, n_states) work array of the calling thread.

        The compiled kernels keep bounded per-thread buffers (``kernels.buffer``; freed by
        ``kernels.release_buffers``): a fresh multi-MiB emission matrix per call costs page
        faults comparable to a small kernel call. Only internal arrays live there, never
        anything returned: here the emission log-likelihoods (``"loglik"``) and EM's E-step
        posteriors (``"posteriors"``). The reference kernels allocate a fresh array.
        """
        return kern.buffer(name, rows, self.emission_.n_states)

    def _log_lik(self, kern: KernelBackend, X: np.ndarray, for_stats: bool = False) -> np.ndarray:
        """Emission log-likelihoods of `X`, in the thread's work buffer when that saves work.

        Valid until the next call on this thread. Emissions without their own
        `log_likelihood_into` (whose default would allocate and copy) allocate as before.
        With `for_stats` (an E-step block) the emission may keep per-component work for
        the `accumulate` that follows (`Emission.log_likelihood_for_stats`).
        """
        emission = self.emission_
        own_into = type(emission).log_likelihood_into is not Emission.log_likelihood_into
        out = self._work(kern, "loglik", X.shape[0]) if own_into else None
        if for_stats:
            return emission.log_likelihood_for_stats(X, out)
        return emission.log_likelihood(X) if out is None else emission.log_likelihood_into(X, out)

    def _block_plan(self, bounds: np.ndarray, op: batching.Op = "posteriors") -> list[_Block]:
        """The blocks of sequences of `bounds` and the groups each block runs as for `op`.

        Depends only on the sequence lengths, the state count and `block_rows`, so EM
        builds it once per fit and reuses it in every iteration.
        """
        plan = []
        for s0, s1 in _sequence_blocks(bounds, self.block_rows):
            r0, r1 = int(bounds[s0]), int(bounds[s1])
            local = bounds[s0 : s1 + 1] - r0
            plan.append(_Block(s0, s1, r0, r1, batching.plan(local, self.n_states, op)))
        return plan

    def _posteriors_blocks(
        self,
        X: np.ndarray,
        bounds: np.ndarray,
        reuse: bool = False,
        plan: list[_Block] | None = None,
    ) -> Iterator[tuple[tuple[int, int], int, Posteriors, dict[str, np.ndarray] | None]]:
        """Yield ``((first_row, end_row), first_sequence, posteriors, stats)`` per block.

        Each block runs as groups of sequences (``kernels.batching.plan``) on up to
        ``kernels.get_num_threads()`` threads: a group computes its emission
        log-likelihoods (in its thread's reused buffer), its posteriors and, with `reuse`
        (the EM E-step), its emission statistics; the block's counts and statistics are
        the groups' summed in group order, so they do not depend on the thread count.
        With `reuse`, every block's `gamma` is a view of one array kept through the fit,
        valid only until the next block is produced (EM consumes it at once), and `stats`
        holds the block's emission statistics; else `stats` is None. `plan` is
        `_block_plan(bounds)` when the caller keeps it (EM); else it is built here.
        """
        kern = self._kernels()
        log_start, log_trans, log_end = self._log_params()
        if plan is None:
            plan = self._block_plan(bounds)
        emission = self.emission_
        k = self.n_states
        buf = None
        if reuse:
            # The thread's pooled buffer (EM consumes each block's posteriors at once): a fresh
            # (rows, n_states) array per iteration costs page faults comparable to a small
            # E-step. Buffers too large for the pool allocate.
            rows = max(b.r1 - b.r0 for b in plan)
            buf = self._work(kern, "posteriors", rows)
        for s0, s1, r0, r1, groups in plan:
            X_block = X[r0:r1]
            gamma = buf[: r1 - r0] if buf is not None else np.empty((r1 - r0, k))

            def group(
                g: int,
                X_block: np.ndarray = X_block,
                gamma: np.ndarray = gamma,
                groups: Any = groups,
            ) -> tuple[Posteriors, dict[str, np.ndarray] | None]:
                grp = groups[g]
                X_g = batching.gather(X_block, grp)
                log_lik = self._log_lik(kern, X_g, for_stats=reuse)
                adjacent = isinstance(grp.rows, slice)
                # others' rows go through the thread's buffer, scattered below
                out = gamma[grp.rows] if adjacent else kern.buffer("batch_out", X_g.shape[0], k)
                post = kern.posteriors_into(log_start, log_trans, log_end, log_lik, grp.bounds, out)
                stats = None
                if reuse:
                    stats = emission.new_stats()
                    emission.accumulate(stats, X_g, post.gamma)
                if not adjacent:
                    batching.scatter(gamma, grp, post.gamma)
                return post, stats

            parts = batching.run(group, len(groups))
            if len(parts) == 1:
                post, stats = parts[0]
                yield (r0, r1), s0, post._replace(gamma=gamma), stats
                continue
            log_prob = np.empty(s1 - s0)
            for grp, (post, _) in zip(groups, parts, strict=True):
                log_prob[grp.seqs] = post.log_prob
            trans, start = parts[0][0].trans_counts, parts[0][0].start_counts
            stats = parts[0][1]
            for post, more in parts[1:]:
                trans = trans + post.trans_counts
                start = start + post.start_counts
                if stats is not None and more is not None:
                    stats = {name: stats[name] + more[name] for name in stats}
            yield (r0, r1), s0, Posteriors(log_prob, gamma, trans, start), stats

    def _per_sequence(
        self, op: Literal["score", "viterbi"], X: np.ndarray, bounds: np.ndarray
    ) -> list[Any]:
        """Scores or Viterbi paths per block, each block run as groups on several threads.

        A split block's groups write their scores and paths into the block's arrays on
        their own threads (disjoint sequences and rows), not after the groups on one.
        """
        kern = self._kernels()
        fn = kern.score if op == "score" else kern.viterbi
        log_start, log_trans, log_end = self._log_params()
        results: list[Any] = []
        for s0, s1, r0, r1, groups in self._block_plan(bounds, op):
            X_block = X[r0:r1]
            if len(groups) == 1:
                log_lik = self._log_lik(kern, X_block)
                results.append(fn(log_start, log_trans, log_end, log_lik, groups[0].bounds))
                continue
            log_prob = np.empty(s1 - s0)
            path = np.empty(r1 - r0 if op == "viterbi" else 0, dtype=np.int64)

            def group(
                g: int,
                X_block: np.ndarray = X_block,
                groups: Any = groups,
                log_prob: np.ndarray = log_prob,
                path: np.ndarray = path,
            ) -> None:
                grp = groups[g]
                log_lik = self._log_lik(kern, batching.gather(X_block, grp))
                part: Any = fn(log_start, log_trans, log_end, log_lik, grp.bounds)
                if op == "score":
                    log_prob[grp.seqs] = part
                    return
                log_prob[grp.seqs] = part.log_prob
                batching.scatter(path, grp, part.path)

            batching.run(group, len(groups))
            results.append(log_prob if op == "score" else ViterbiPath(log_prob, path))
        return results

    # ------------------------------------------------------------------ public inference
    def score_sequences(self, X: Any, lengths: Any = None) -> np.ndarray:
        """Log-likelihood of each sequence.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or list of arrays
        lengths : array-like of int, optional

        Returns
        -------
        ndarray of shape (n_sequences,)
            ``-inf`` for sequences the model cannot emit (e.g. too short for the topology).
        """
        self._check_fitted()
        X, bounds = self._check_X(X, lengths, fitting=False)
        parts = self._per_sequence("score", X, bounds)
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def score(self, X: Any, lengths: Any = None) -> float:
        """Total log-likelihood of all sequences, ``log p(X)``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or list of arrays
            Observations, sequences concatenated.
        lengths : array-like of int, optional
            Sequence lengths; ``None`` for one sequence.

        Returns
        -------
        float
            ``-inf`` when some sequence is impossible under the model.
        """
        return float(np.sum(self.score_sequences(X, lengths)))

    def _posteriors(self, X: np.ndarray, bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        blocks = self._posteriors_blocks(X, bounds)
        if X.shape[0] <= self.block_rows or len(bounds) == 2:
            # one block (the usual case): the kernel's arrays are the result, no copy
            _, _, post, _ = next(blocks)
            log_probs, gamma = post.log_prob, post.gamma
        else:
            gamma = np.empty((X.shape[0], self.n_states))
            log_probs = np.empty(len(bounds) - 1)
            for (r0, r1), s0, post, _ in blocks:
                gamma[r0:r1] = post.gamma
                log_probs[s0 : s0 + post.log_prob.size] = post.log_prob
        # a finite sum proves every sequence possible, without a mask over the sequences
        if not np.isfinite(log_probs.sum()):
            bad = np.flatnonzero(~np.isfinite(log_probs))
            if bad.size:
                raise ValueError(self._zero_probability_message(X, bounds, bad))
        return log_probs, gamma

    def score_samples(self, X: Any, lengths: Any = None) -> tuple[float, np.ndarray]:
        """Total log-likelihood and smoothed state posteriors.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or list of arrays
        lengths : array-like of int, optional

        Returns
        -------
        log_prob : float
        posteriors : ndarray of shape (n_samples, n_states)
            ``P(z_t = k | x_{1:T})`` within each sequence.
        """
        self._check_fitted()
        X, bounds = self._check_X(X, lengths, fitting=False)
        log_probs, gamma = self._posteriors(X, bounds)
        return float(log_probs.sum()), gamma

    def predict_proba(self, X: Any, lengths: Any = None) -> np.ndarray:
        """Smoothed state posteriors, shape (n_samples, n_states)."""
        return self.score_samples(X, lengths)[1]

    def decode(
        self, X: Any, lengths: Any = None, algorithm: str = "viterbi"
    ) -> tuple[float, np.ndarray]:
        """Most likely state sequence.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or list of arrays
        lengths : array-like of int, optional
        algorithm : {"viterbi", "map"}
            "viterbi": the jointly most likely path; "map": the most likely state at each time
            (argmax of the posteriors; the path may use forbidden transitions).

        Returns
        -------
        log_prob : float
            Viterbi: log-probability of the best path (summed over sequences); MAP: the total
            log-likelihood.
        states : ndarray of shape (n_samples,), int
        """
        self._check_fitted()
        X, bounds = self._check_X(X, lengths, fitting=False)
        if algorithm == "map":
            log_probs, gamma = self._posteriors(X, bounds)
            return float(log_probs.sum()), np.argmax(gamma, axis=1)
        if algorithm != "viterbi":
            raise ValueError(f"`algorithm` must be 'viterbi' or 'map'; got {algorithm!r}")
        parts = self._per_sequence("viterbi", X, bounds)
        if len(parts) == 1:
            log_probs, path = parts[0]
        else:
            log_probs = np.concatenate([p[0] for p in parts])
            path = np.concatenate([p[1] for p in parts])
        bad = np.flatnonzero(~np.isfinite(log_probs))
        if bad.size:
            raise ValueError(self._zero_probability_message(X, bounds, bad))
        return float(log_probs.sum()), path

    def predict(self, X: Any, lengths: Any = None) -> np.ndarray:
        """Viterbi state sequence, shape (n_samples,)."""
        return self.decode(X, lengths)[1]

    def sample_posterior(
        self, X: Any, lengths: Any = None, n_draws: int = 1, random_state: Any = None
    ) -> np.ndarray:
        """Draw state paths from ``p(z | X)`` by forward filtering, backward sampling.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or list of arrays
        lengths : array-like of int, optional
        n_draws : int
            Number of paths to draw.
        random_state : None, int, SeedSequence or Generator
            Defaults to the model's ``random_state``.

        Returns
        -------
        ndarray of shape (n_draws, n_samples), int
        """
        self._check_fitted()
        X, bounds = self._check_X(X, lengths, fitting=False)
        n_draws = check_positive_int(n_draws, "n_draws")
        rng = check_random_state(self.random_state if random_state is None else random_state)
        log_start, log_trans, log_end = self._log_params()
        uniforms = rng.random((n_draws, X.shape[0]))
        kern = self._kernels()
        log_lik = self._log_lik(kern, X)
        paths = kern.sample_paths(log_start, log_trans, log_end, log_lik, bounds, uniforms)
        if np.any(paths < 0):
            bad = np.unique(np.searchsorted(bounds, np.flatnonzero(paths[0] < 0), side="right") - 1)
            raise ValueError(self._zero_probability_message(X, bounds, bad))
        return paths

    def sample(
        self, n_samples: int = 1, random_state: Any = None, currstate: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Generate one sequence from the model.

        Parameters
        ----------
        n_samples : int
            Length of the sequence.
        random_state : None, int, SeedSequence or Generator
            Defaults to the model's ``random_state``.
        currstate : int, optional
            Start in this state instead of drawing from ``startprob_``.

        Returns
        -------
        X : ndarray of shape (n_samples, n_features)
        states : ndarray of shape (n_samples,), int
        """
        self._check_fitted()
        n_samples = check_positive_int(n_samples, "n_samples")
        rng = check_random_state(self.random_state if random_state is None else random_state)
        cum_start = np.cumsum(self.startprob_)
        cum_trans = np.cumsum(self.transmat_, axis=1)
        u = rng.random(n_samples)
        states = np.empty(n_samples, dtype=np.int64)
        if currstate is None:
            state = int(np.searchsorted(cum_start, u[0] * cum_start[-1], side="right"))
        else:
            state = check_positive_int(currstate, "currstate", minimum=0)
            if state >= self.n_states:
                raise ValueError(f"`currstate` must be < n_states={self.n_states}; got {state}")
        states[0] = min(state, self.n_states - 1)
        for t in range(1, n_samples):
            row = cum_trans[states[t - 1]]
            states[t] = min(
                int(np.searchsorted(row, u[t] * row[-1], side="right")), self.n_states - 1
            )
        return self.emission_.sample(states, rng), states

    # ------------------------------------------------------------------ model selection
    def n_parameters(self) -> int:
        """Number of free parameters (allowed start/transition probabilities and emissions)."""
        self._check_fitted()
        topo = self._topology
        n_start = max(int(topo.start_mask.sum()) - 1, 0)
        n_trans = int(np.maximum(topo.trans_mask.sum(axis=1) - 1, 0).sum())
        return n_start + n_trans + int(self.emission_.n_parameters())

    def bic(self, X: Any, lengths: Any = None) -> float:
        """Bayesian information criterion, ``-2 log p(X) + n_parameters * log(n_samples)``."""
        X, bounds = self._check_X(X, lengths, fitting=False)
        return -2.0 * self.score(X, np.diff(bounds)) + self.n_parameters() * np.log(X.shape[0])

    def aic(self, X: Any, lengths: Any = None) -> float:
        """Akaike information criterion, ``-2 log p(X) + 2 n_parameters``."""
        return -2.0 * self.score(X, lengths) + 2.0 * self.n_parameters()

    # ------------------------------------------------------------------ fitting
    # ------------------------------------------------------------------ building from parameters
    def _adopt_chain(self, startprob: Any, transmat: Any, topology: str | Topology | None) -> None:
        transmat = np.asarray(transmat)
        if transmat.ndim != 2 or transmat.shape[0] != transmat.shape[1]:
            raise ValueError(
                f"`transmat` must be square (n_states, n_states); got shape {transmat.shape}"
            )
        n = transmat.shape[0]
        transmat = check_stochastic(transmat, "transmat", (n, n))
        startprob = check_stochastic(startprob, "startprob", (n,))
        self.n_states = n
        if topology is None:
            topo = custom(startprob > 0, transmat > 0, name="from-params")
        else:
            topo = resolve(topology, n)
            if np.any((startprob > 0) & ~topo.start_mask) or np.any(
                (transmat > 0) & ~topo.trans_mask
            ):
                raise ValueError(
                    f"`startprob`/`transmat` put probability on moves the {topo.name} topology "
                    "forbids; zero them or choose a topology that allows them"
                )
        self.topology = topo
        self._set_chain(startprob, transmat, topo)

    # ------------------------------------------------------------------ files
