"""Online Viterbi decoding: commit each decision as soon as every surviving path agrees on it.

The decoder runs the batch Viterbi kernels chunk by chunk (``viterbi_chunk`` of the HMM
kernels, ``network_viterbi_chunk`` of the task networks), keeps the best predecessors of the
frames not yet decided, and after every chunk traces back from every surviving state: where
all those paths meet, everything up to there is final (partial trace-back). Without a
latency bound the concatenated output therefore equals the batch decode exactly. With
``max_delay=D`` a frame still undecided ``D`` samples after it arrived takes the state of the
current best path, and every survivor not passing through that state is dropped, so later
decisions always continue what was committed.
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np

from bayes_intent._estimator import StreamEstimator
from bayes_intent.hmm.emissions import GaussianEmission, GaussianMixtureEmission
from bayes_intent.hmm.emissions.gaussian_bank import (
    bank_arrays,
    log_density_bank,
    mixture_log_likelihood,
)
from bayes_intent.hmm.kernels import density as dk
from bayes_intent.network._decode import (
    network_finish,
    network_trace,
)
from bayes_intent.network.compile import CompiledNetwork, Segment
from bayes_intent.online._chunks import check_chunk, check_on_invalid
from bayes_intent.online._step import network_segments, network_step
from bayes_intent.online._traceback import ancestors, meeting_point, path_back

__all__ = ["OnlineDecoder"]

_I64 = np.int64


def _as_network(obj: Any) -> tuple[CompiledNetwork, dict[str, Any]] | None:
    """The compiled network of a recognizer and how its decode reports segments."""
    from bayes_intent.network.garbage import GARBAGE
    from bayes_intent.recognize.spotting import GestureSpotter
    from bayes_intent.recognize.task import PAUSE, TaskRecognizer

    if isinstance(obj, CompiledNetwork):
        return obj, {"penalty": 0.0, "scale": 1.0, "beam": None, "labels": {}, "merge": None}
    if isinstance(obj, TaskRecognizer):
        obj._check_fitted()
        opts = {
            # the penalty decode uses: a float setting, else the one fit chose ("auto")
            "penalty": obj._penalty(),
            "scale": obj.grammar_scale,
            "beam": obj.beam,
            "labels": {PAUSE: obj.silence_label},
            "merge": None,
        }
        return obj.network_, opts
    if isinstance(obj, GestureSpotter):
        obj._check_fitted()
        opts = {
            "penalty": obj.insertion_penalty,
            "scale": 1.0,
            "beam": obj.beam,
            "labels": {GARBAGE: obj.garbage_label},
            "merge": obj.garbage_label,
        }
        return obj.network_, opts
    return None


class OnlineDecoder(StreamEstimator):
    """Online Viterbi with partial trace-back and an optional latency bound.

    Parameters
    ----------
    model : fitted HMM estimator, TaskRecognizer, GestureSpotter or CompiledNetwork
        What to decode with; its parameters are read when the decoder is created.
    max_delay : int, optional
        Largest commit delay in samples. A sample still undecided ``max_delay`` samples
        after it arrived takes the state of the current best path, and survivors that do
        not pass through it are dropped (``0`` commits every sample on arrival). None:
        decisions wait until all survivors agree, and the output equals the batch decode.
    on_invalid : {"raise", "skip"}, default "raise"
        What to do with samples holding NaN or inf (skipped samples are counted in
        ``n_skipped_`` and take no frame index).

    Attributes
    ----------
    n_seen_ : int
        Samples decoded so far (frame indices of the output count these).
    n_skipped_ : int
        Samples dropped because they held NaN or inf.
    n_committed_ : int
        Samples whose state is final.
    delays_ : ndarray of int64, shape (n,)
        Commit delay of each sample committed by the latest `update` or `flush` (samples
        ``n_committed_ - n .. n_committed_ - 1``): how many samples arrived after it
        before its decision, in samples (divide by the sampling rate for seconds).
    states_ : ndarray of int64, shape (n,)
        Their states (emitting network nodes for networks).
    log_prob_ : float or None
        Score of the whole decoded path, set by `flush`.

    Notes
    -----
    Output of `update` and `flush`:

    * HMM estimators: the newly committed entries of the state path, an int64 array
      (concatenated they are ``model.decode(X)[1]``);
    * networks: a list of :class:`~bayes_intent.network.compile.Segment` with the labels
      and scores of the object's own ``decode``: a segment is returned once its last frame
      and the first frame of the next segment are committed (the last one by `flush`); a
      GestureSpotter's filler segment waits for the next segment too, because consecutive
      fillers are merged. Concatenated they are ``model.decode(X)`` exactly.

    Memory holds the undecided frames only: with ``max_delay`` at most ``max_delay + 1``
    of them (in reused buffers of at least 256 rows, so a call allocates almost nothing;
    the cost of a call is a fixed few tens of microseconds plus the frames). Without
    ``max_delay``, ``flush`` raises ValueError, changing nothing, if the stream cannot end
    where it is (no surviving path may end there); batch decoding then reports an
    impossible sequence, or, for a network decoded with a beam, decodes again without it.
    With ``max_delay`` the committed decisions may have ruled out every path that ends
    properly (a left-right unit not yet in its last state): the path then ends at the best
    surviving state, without the end probabilities or exit arcs, and ``log_prob_`` is its
    score.

    Examples
    --------
    >>> from bayes_intent.hmm import GaussianHMM
    >>> rng = np.random.default_rng(0)
    >>> X = np.concatenate([rng.normal(m, 0.3, (20, 1)) for m in (0.0, 3.0, 0.0)])
    >>> model = GaussianHMM(n_states=2, random_state=0).fit(X)
    >>> dec = OnlineDecoder(model)
    >>> parts = [dec.update(X[i : i + 7]) for i in range(0, len(X), 7)] + [dec.flush()]
    >>> bool(np.array_equal(np.concatenate(parts), model.decode(X)[1]))
    True
    """

    def __init__(self, model: Any, max_delay: int | None = None, on_invalid: str = "raise"):
        if max_delay is not None and (
            isinstance(max_delay, bool)
            or not isinstance(max_delay, int | np.integer)
            or max_delay < 0
        ):
            raise ValueError(
                f"`max_delay` must be None or an integer >= 0 (samples); got {max_delay!r}"
            )
        self.model = model
        self.max_delay = None if max_delay is None else int(max_delay)
        self.on_invalid = check_on_invalid(on_invalid)
        self._engine: _HMMEngine | _NetworkEngine = _engine_for(model)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> Self:
        """Forget the stream: the next `update` starts a new one.

        Returns
        -------
        self
        """
        self._state: dict[str, Any] = {
            "n_seen": 0,
            "n_skipped": 0,
            "n_committed": 0,
            "ended": False,
            **_tables_in(self._engine, self._engine.initial()),
        }
        self._engine.anchor(self._state)
        self.delays_ = _NONE
        self.states_ = _NONE
        self.log_prob_: float | None = None
        return self

    @property
    def n_seen_(self) -> int:
        """Samples decoded so far."""
        return int(self._state["n_seen"])

    @property
    def n_skipped_(self) -> int:
        """Samples dropped because they held NaN or inf."""
        return int(self._state["n_skipped"])

    @property
    def n_committed_(self) -> int:
        """Samples whose state is final."""
        return int(self._state["n_committed"])

    @property
    def prefix_log_prob_(self) -> float:
        """Score of the best partial path over the samples so far (HMM estimators).

        ``max_z log p(x_1..t, z_1..t)``: the Viterbi score of the stream's prefix, without
        the model's end probabilities (the stream has not ended); ``-inf`` before the first
        sample. With ``max_delay`` it is the best path among those that continue the
        committed decisions. This is what Viterbi recall compares between models while a
        movement is under way (`EarlyPredictor`).

        Raises
        ------
        TypeError
            For task networks and recognizers (their token scores carry grammar weights
            and insertion penalties, not a prefix likelihood).
        """
        if not isinstance(self._engine, _HMMEngine):
            raise TypeError(
                "`prefix_log_prob_` is defined for HMM estimators only; decode a network's "
                "units one by one to compare their prefix scores"
            )
        st = self._state
        if st["n_seen"] == 0:
            return -np.inf
        return float(st["offset"] + np.max(st["scores"]))

    def state_dict(self) -> dict[str, np.ndarray]:
        """The decoder's state as plain arrays (for `from_state`; save them with np.savez).

        Returns
        -------
        dict of str to ndarray
        """
        st = self._state
        out = {k: np.array(v, copy=True) for k, v in st.items() if k not in _BOOKKEEPING}
        for name, extra in self._engine.tables:
            out[name] = st["_" + name][st["lo"] : st["hi"] + extra].copy()
        out["max_delay"] = np.array(-1 if self.max_delay is None else self.max_delay)
        out["on_invalid"] = np.array(self.on_invalid)
        out["kind"] = np.array(self._engine.kind)
        return out

    @classmethod
    def from_state(cls, model: Any, state: dict[str, Any]) -> OnlineDecoder:
        """A decoder that continues the stream `state` was saved from, with `model`.

        Parameters
        ----------
        model : the model the state was saved with
        state : dict of str to ndarray
            From :meth:`state_dict`.

        Returns
        -------
        OnlineDecoder
            Continuing it gives what the saved decoder would have given.
        """
        if not isinstance(state, dict):
            raise TypeError(
                f"`state` must be the dict returned by state_dict(); got {type(state).__name__}"
            )
        missing = [k for k in ("max_delay", "on_invalid", "kind") if k not in state]
        if missing:
            raise ValueError(
                f"`state` lacks the entries {missing}; pass the dict returned by state_dict()"
            )
        md = int(state["max_delay"])
        dec = cls(model, None if md < 0 else md, str(state["on_invalid"]))
        if str(state["kind"]) != dec._engine.kind:
            raise ValueError(
                f"`state` was saved from a decoder of a {state['kind']}, and `model` needs a "
                f"{dec._engine.kind} decoder"
            )
        dec._load_state(state)
        return dec

    def _load_state(self, state: dict[str, Any]) -> None:
        new = _load(self._engine.initial(), state)
        for k in ("n_seen", "n_skipped", "n_committed", "ended"):
            if k not in state:
                raise ValueError(f"`state` lacks the entry {k!r}; pass a state_dict() result")
            new[k] = bool(state[k]) if k == "ended" else int(state[k])
        self._state = _tables_in(self._engine, new)
        self._engine.anchor(self._state)

    # ------------------------------------------------------------------ streaming
    def update(self, X: Any) -> Any:
        """Decode the next samples; returns what became final.

        Parameters
        ----------
        X : array-like of shape (n, n_features), or (n_features,) for one sample

        Returns
        -------
        ndarray of int64 (HMM estimators) or list of Segment (networks)
            The newly committed states or segments (see Notes of the class).
        """
        st = self._state
        if st["ended"]:
            raise ValueError(
                "the stream has ended (flush was called); call reset() to start a new one"
            )
        eng = self._engine
        rows, skipped = check_chunk(
            X, eng.n_features, n_seen=st["n_seen"] + st["n_skipped"], on_invalid=self.on_invalid
        )
        n_rows = rows.shape[0]
        if n_rows == 0:
            st["n_skipped"] += skipped
            self.delays_ = self.states_ = _NONE
            return eng.empty()
        md = self.max_delay
        # The state is updated in place. A chunk run in one piece changes nothing when it
        # turns out impossible (the step leaves the carried state alone); one split by the
        # latency bound may fail after a piece was committed, so its state is kept first.
        saved = None
        if md is not None and n_rows > st["n_committed"] + md - st["n_seen"] + 1:
            saved = self.state_dict()
        if st["hi"] + n_rows + 1 > st["_pred"].shape[0]:
            _reserve(eng, st, n_rows)
        lik = eng.log_likelihood(st, rows)
        out: list[Any] = []
        delays: list[np.ndarray] = []
        states: list[np.ndarray] = []
        done = 0
        while done < n_rows:
            n = n_rows - done
            if md is not None:
                # stop where the oldest undecided sample reaches its deadline
                n = min(n, st["n_committed"] + md - st["n_seen"] + 1)
            meet = eng.advance(st, lik, done, n)
            if meet is None:
                index = st["n_seen"] + n + st["n_skipped"] + skipped - 1
                if saved is not None:
                    self._load_state(saved)
                raise ValueError(
                    f"`X` makes the stream impossible: no path of the model explains the "
                    f"samples up to stream index {index}; nothing was updated. Check the "
                    "samples, or reset() to start over"
                )
            st["n_seen"] += n
            done += n
            # without a bound, frames become final only where the survivors meet after the
            # last committed frame (table row 1; row 0 before the first commit)
            if md is not None or meet[0] >= min(st["n_committed"], 1):
                self._commit(st, meet, out, delays, states)
        st["n_skipped"] += skipped
        self.delays_ = _joined(delays)
        self.states_ = _joined(states)
        return eng.collect(out)

    def flush(self) -> Any:
        """End the stream and return everything not yet returned.

        Returns
        -------
        ndarray of int64 or list of Segment
            As `update`; with ``max_delay=None`` all outputs concatenated equal the batch
            decode of the whole stream.
        """
        st = self._state
        if st["ended"]:
            raise ValueError(
                "the stream has ended (flush was called); call reset() to start a new one"
            )
        out: list[Any] = []
        delays: list[np.ndarray] = []
        states: list[np.ndarray] = []
        if st["n_seen"] > 0:
            # raises, changing nothing, if the stream cannot end here
            log_prob, first, path = self._engine.finish(st, self.max_delay is not None)
            a = st["n_committed"]
            self._engine.commit(st, first, path, out, final=True)
            n = st["n_seen"]
            delays.append(n - 1 - np.arange(a, n, dtype=_I64))
            states.append(path[a - first :])
            st["n_committed"] = n
        else:
            log_prob = -np.inf
        st["ended"] = True
        self.log_prob_ = float(log_prob)
        self.delays_ = _joined(delays)
        self.states_ = _joined(states)
        return self._engine.collect(out)

    def _commit(
        self,
        st: dict[str, Any],
        meet: tuple[int, int],
        out: list[Any],
        delays: list[np.ndarray],
        states: list[np.ndarray],
    ) -> None:
        """Commit what the survivors, meeting at `meet`, agree on and what the bound forces."""
        eng = self._engine
        r, node = meet
        p0 = max(st["n_committed"] - 1, 0)  # frame of the table's row 0
        last = st["n_seen"] - 1
        decided = p0 + r if r >= 0 else -1
        if (
            self.max_delay is not None
            and max(decided, st["n_committed"] - 1) < last - self.max_delay
        ):
            # the oldest undecided sample is due: follow the current best path there and
            # keep only the survivors that pass through its state
            pred = _rows(st, "pred")
            due = last - self.max_delay - p0
            anc = ancestors(pred, due)
            keep = anc == anc[eng.best(st)]
            eng.restrict(st, keep)
            r, node = meeting_point(pred, eng.alive(st))
        a = st["n_committed"]
        if r < 0 or p0 + r < a:
            return
        path = path_back(_rows(st, "pred"), r, node, a - p0)
        eng.commit(st, a, path, out, final=False)
        f = p0 + r
        delays.append(last - np.arange(a, f + 1, dtype=_I64))
        states.append(path)
        st["n_committed"] = f + 1
        st["lo"] += f - p0  # the frames before f are final: drop their rows
        eng.anchor(st)


_NONE = np.zeros(0, dtype=_I64)
_NONE.flags.writeable = False
_BOOKKEEPING = ("lo", "hi", "_pred", "_back", "_loglik", "_anc")


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    if not parts:
        return _NONE
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


# The tables of the undecided frames (predecessors; for networks also back pointers and
# emissions) live in buffers that are appended to at row ``hi`` and dropped from at row
# ``lo`` without copying: buffer row ``lo`` is frame ``max(n_committed - 1, 0)``, and a
# table with ``extra`` rows holds ``hi - lo + extra`` live rows. When a chunk does not fit,
# the live rows move to the front, or, if they fill half the buffer, into one four times
# their size.


def _rows(st: dict[str, Any], name: str, extra: int = 0) -> np.ndarray:
    """The live rows of table `name`."""
    return st["_" + name][st["lo"] : st["hi"] + extra]


def _tables_in(eng: Any, state: dict[str, Any]) -> dict[str, Any]:
    """`state` with its tables moved into buffers (``state`` as `state_dict` gives it)."""
    new = dict(state)
    n_rows = {name: new[name].shape[0] - extra for name, extra in eng.tables}
    if len(set(n_rows.values())) > 1:
        raise ValueError(
            f"`state` holds tables of different lengths {n_rows}; pass a state_dict() result"
        )
    live = next(iter(n_rows.values()))
    for name, _ in eng.tables:
        arr = new.pop(name)
        buf = np.empty((max(256, 4 * arr.shape[0]),) + arr.shape[1:], dtype=arr.dtype)
        buf[: arr.shape[0]] = arr
        new["_" + name] = buf
    new["lo"], new["hi"] = 0, live
    return new


def _reserve(eng: Any, st: dict[str, Any], n: int) -> None:
    """Make room for `n` more rows after ``hi`` in every table (the live rows are kept)."""
    lo, hi = st["lo"], st["hi"]
    cap = st["_pred"].shape[0]
    if hi + n + 1 <= cap:
        return
    live = hi - lo
    if live + n + 1 <= cap // 2:
        # the live rows are few: move them to the front (a copy of those rows only; numpy
        # copies overlapping slices correctly)
        for name, extra in eng.tables:
            buf = st["_" + name]
            buf[: live + extra] = buf[lo : hi + extra]
    else:
        cap = max(256, 4 * (live + n + 1))
        for name, extra in eng.tables:
            old = st["_" + name]
            buf = np.empty((cap,) + old.shape[1:], dtype=old.dtype)
            buf[: live + extra] = old[lo : hi + extra]
            st["_" + name] = buf
    st["lo"], st["hi"] = 0, live


def _load(initial: dict[str, Any], state: dict[str, Any]) -> dict[str, Any]:
    """Copy the engine's arrays out of `state`, checking them against a fresh state."""
    new: dict[str, Any] = {}
    for key, ref in initial.items():
        if key not in state:
            raise ValueError(f"`state` lacks the entry {key!r}; pass a state_dict() result")
        ref = np.asarray(ref)
        arr = np.array(state[key], dtype=ref.dtype, copy=True)
        if (
            arr.ndim != ref.ndim
            or (ref.ndim == 1 and arr.shape != ref.shape)
            or (arr.shape[1:] != ref.shape[1:])
        ):
            raise ValueError(
                f"`state[{key!r}]` has shape {arr.shape}, and this model needs "
                f"{'(n, ' + str(ref.shape[1]) + ')' if ref.ndim == 2 else ref.shape}; was the "
                "state saved with another model?"
            )
        new[key] = float(arr) if key == "offset" else arr
    return new


def _engine_for(model: Any) -> _HMMEngine | _NetworkEngine:
    from bayes_intent.hmm.base import BaseHMM

    if isinstance(model, BaseHMM):
        model._check_fitted()
        return _HMMEngine(model)
    found = _as_network(model)
    if found is None:
        raise TypeError(
            "`model` must be a fitted HMM estimator (e.g. GaussianHMM), TaskRecognizer, "
            f"GestureSpotter or CompiledNetwork; got {type(model).__name__}"
        )
    return _NetworkEngine(*found)


class _HMMEngine:
    """Carries the scores of an HMM estimator's Viterbi from chunk to chunk."""

    kind = "hmm"
    tables = (("pred", 0),)

    def __init__(self, model: Any) -> None:
        self.model = model
        self.kern = model._kernels()
        self.log_start, self.log_trans, self.log_end = model._log_params()
        self.n_states = int(self.log_start.shape[0])
        self.n_features = int(model.n_features_)

    def initial(self) -> dict[str, Any]:
        k = self.n_states
        return {
            "scores": np.full(k, -np.inf),
            "offset": 0.0,
            "pred": np.zeros((0, k), dtype=_I64),
        }

    def empty(self) -> np.ndarray:
        return np.zeros(0, dtype=_I64)

    def collect(self, out: list[Any]) -> np.ndarray:
        return np.concatenate(out) if out else self.empty()

    def log_likelihood(self, st: dict[str, Any], rows: np.ndarray) -> np.ndarray:
        # the estimator's own emission path, as in its batch decode (copied: it may be a
        # reused work buffer)
        return np.array(self.model._log_lik(self.kern, rows), dtype=np.float64, copy=True)

    def advance(
        self, st: dict[str, Any], lik: np.ndarray | None, done: int, n: int
    ) -> tuple[int, int] | None:
        """Viterbi over rows ``done..done + n - 1`` of `lik`; None if no state survives."""
        assert lik is not None  # the estimator returns its chunk's emissions
        piece = lik[done : done + n]
        scores, offset, back = self.kern.viterbi_chunk(
            self.log_start, self.log_trans, piece, st["scores"], st["offset"], st["n_seen"] == 0
        )
        alive = scores > -np.inf
        if not alive.any():
            return None
        lo, hi = st["lo"], st["hi"]
        st["_pred"][hi : hi + n] = back
        st["scores"], st["offset"], st["hi"] = scores, offset, hi + n
        r, node = meeting_point(st["_pred"][lo : hi + n], alive)
        return int(r), int(node)

    def alive(self, st: dict[str, Any]) -> np.ndarray:
        return st["scores"] > -np.inf

    def best(self, st: dict[str, Any]) -> int:
        return int(np.argmax(st["scores"]))

    def restrict(self, st: dict[str, Any], keep: np.ndarray) -> None:
        st["scores"] = np.where(keep, st["scores"], -np.inf)

    def anchor(self, st: dict[str, Any]) -> None:
        """Nothing to keep: the meeting point is searched after every chunk."""

    def finish(self, st: dict[str, Any], open_end: bool) -> tuple[float, int, np.ndarray]:
        final = st["scores"] + self.log_end
        z = int(np.argmax(final))  # first maximal, as the batch kernels choose
        if final[z] == -np.inf:
            if not open_end:
                raise ValueError(
                    "the stream cannot end here: no surviving state may end the sequence "
                    "under the model's topology; nothing was changed. Feed more samples, or "
                    "reset()"
                )
            final = st["scores"]
            z = int(np.argmax(final))
        p0 = max(st["n_committed"] - 1, 0)
        pred = _rows(st, "pred")
        path = path_back(pred, pred.shape[0] - 1, z, 0)
        return st["offset"] + float(final[z]), p0, path

    def commit(
        self, st: dict[str, Any], first: int, path: np.ndarray, out: list[Any], final: bool
    ) -> None:
        out.append(path[st["n_committed"] - first :].copy())


class _NetworkEngine:
    """Carries the tokens of a task network's token passing from chunk to chunk."""

    kind = "network"
    tables = (("pred", 0), ("loglik", 0), ("back", 1))

    def __init__(self, net: CompiledNetwork, opts: dict[str, Any]) -> None:
        self.net = net
        beam = opts["beam"]
        if beam is None:
            self.beam = np.inf
        elif isinstance(beam, int | float | np.number) and beam > 0:
            self.beam = float(beam)
        else:
            raise ValueError(f"`beam` must be a positive number or None; got {beam!r}")
        self.w = net.arc_weights(opts["penalty"], opts["scale"])
        self.relabel: dict[str, Any] = opts["labels"]
        self.merge = opts["merge"]
        self.n_features = int(net.units[0].emission.n_features)
        self.names = [u.name for u in net.units]
        # The Gaussian and Gaussian-mixture units' densities in one stacked bank per kind,
        # covariance type and component count: one kernel call per chunk instead of one per
        # unit, whose fixed cost dominates small chunks. Every column is computed by the same
        # per-state arithmetic as the unit's own `log_likelihood` (the mixture kernel works
        # state by state on a state-major bank), so the values are those of the batch decode.
        self.n_cols = int(net.col_offsets[-1])
        self.seg_int = np.empty((64, 3), dtype=_I64)  # segments closed by a commit
        self.seg_val = np.empty((64, 2))
        stacks: dict[tuple[str, str, int], list[tuple[np.ndarray, tuple[np.ndarray, ...]]]] = {}
        self.others: list[tuple[int, Any]] = []
        for a, unit in zip(net.col_offsets[:-1], net.units, strict=True):
            em = unit.emission
            cols = np.arange(a, a + unit.n_states)
            if type(em) is GaussianEmission:
                bank = bank_arrays(em.means, em.covars, em.covariance_type)
                stacks.setdefault(("gauss", em.covariance_type, 1), []).append((cols, tuple(bank)))
            elif type(em) is GaussianMixtureEmission:
                key = ("mix", em.covariance_type, int(em.n_mix))
                stacks.setdefault(key, []).append((cols, tuple(np.copy(b) for b in em._bank())))
            else:
                self.others.append((int(a), unit))
        self.banks: list[tuple[tuple[str, str, int], np.ndarray, Any]] = []
        for key, parts in stacks.items():
            stacked = tuple(
                np.ascontiguousarray(np.concatenate([b[i] for _, b in parts])) for i in range(3)
            )
            self.banks.append((key, np.concatenate([c for c, _ in parts]), stacked))
        # one bank in column order (the usual case) is written straight into the table
        self.direct = (
            len(self.banks) == 1
            and not self.others
            and np.array_equal(self.banks[0][1], np.arange(self.n_cols))
        )
        # diagonal Gaussians: the kernel's layout of the bank, made once
        self.layout = None
        if self.direct and self.banks[0][0][:2] == ("gauss", "diag"):
            self.layout = dk.diag_bank_layout(*self.banks[0][2])

    def initial(self) -> dict[str, Any]:
        net = self.net
        null_in = np.full(net.n_null, -np.inf)
        null_in[net.start - net.n_emit] = 0.0
        return {
            "cur": np.full(net.n_emit, -np.inf),
            "null_in": null_in,
            "back": np.full((1, net.n_nodes), -1, dtype=np.int32),
            "loglik": np.zeros((0, int(net.col_offsets[-1]))),
            "pred": np.zeros((0, net.n_emit), dtype=_I64),
            # running path score and emission sums over the final frames, the open segment
            # (start, unit, sums at its start) and the last committed frame, whose score is
            # final once another frame is committed after it
            "sums": np.zeros(2),
            "open": np.array([-1, -1], dtype=_I64),
            "open_sums": np.zeros(2),
            "last": np.zeros(2),
            "held": np.zeros(4),
            "held_unit": np.array(-1, dtype=_I64),
        }

    def empty(self) -> list[Segment]:
        return []

    def collect(self, out: list[Any]) -> list[Segment]:
        return out

    def log_likelihood(self, st: dict[str, Any], rows: np.ndarray) -> None:
        """Write the rows' emissions into the table rows after ``hi``."""
        hi = st["hi"]
        out = st["_loglik"][hi : hi + rows.shape[0]]
        if self.layout is not None:
            dk.diag_bank_rows(rows, *self.layout, out)
            return
        if self.direct:
            (kind, ct, n_mix), _, bank = self.banks[0]
            if kind == "gauss":
                log_density_bank(rows, bank, ct, out=out)
            else:
                mixture_log_likelihood(rows, bank, ct, n_mix, out=out)
            return
        for (kind, ct, n_mix), cols, bank in self.banks:
            if kind == "gauss":
                out[:, cols] = log_density_bank(rows, bank, ct)
            else:
                out[:, cols] = mixture_log_likelihood(rows, bank, ct, n_mix)
        for a, unit in self.others:
            out[:, a : a + unit.n_states] = unit.emission.log_likelihood(rows)

    def advance(
        self, st: dict[str, Any], lik: np.ndarray | None, done: int, n: int
    ) -> tuple[int, int] | None:
        """Token passing over the next `n` table rows; None if no token survives."""
        net = self.net
        lo, hi = st["lo"], st["hi"]
        n_alive, r, node = network_step(
            st["_loglik"][hi : hi + n], st["_back"][lo : hi + n + 1], st["_pred"][lo : hi + n],
            st["n_seen"], net.state_col, net.n_emit, net.ptr, net.arc_src, net.arc_dst, self.w,
            self.beam, st["cur"], st["null_in"], st["_anc"], min(st["n_committed"], 1),
        )  # fmt: skip
        if n_alive == 0:
            return None
        st["hi"] = hi + n
        return r, node

    def alive(self, st: dict[str, Any]) -> np.ndarray:
        return st["cur"] > -np.inf

    def anchor(self, st: dict[str, Any]) -> None:
        """Each last-row state's ancestor at the first undecided frame (see `network_step`)."""
        pred = _rows(st, "pred")
        a_row = min(st["n_committed"], 1)
        if a_row < pred.shape[0]:
            st["_anc"] = ancestors(pred, a_row)
        else:  # that frame has not arrived: the next chunk sets it
            st["_anc"] = np.arange(self.net.n_emit, dtype=_I64)

    def best(self, st: dict[str, Any]) -> int:
        return int(np.argmax(st["cur"]))

    def restrict(self, st: dict[str, Any], keep: np.ndarray) -> None:
        st["cur"] = np.where(keep, st["cur"], -np.inf)

    def finish(self, st: dict[str, Any], open_end: bool) -> tuple[float, int, np.ndarray]:
        net = self.net
        last_row = st["_back"][st["hi"]].copy()
        log_prob = network_finish(
            st["cur"], st["null_in"], last_row, net.n_emit, net.n_nodes, net.ptr, net.arc_dst,
            self.w, net.end,
        )  # fmt: skip
        self.exit_node = net.end
        if log_prob == -np.inf:
            if not open_end:
                how = " within the beam" if np.isfinite(self.beam) else ""
                raise ValueError(
                    f"the stream cannot end here: no surviving path reaches the network's end"
                    f"{how}; nothing was changed. Feed more samples, or reset()"
                )
            self.exit_node = self.best(st)
            log_prob = st["cur"][self.exit_node]
        else:
            st["_back"][st["hi"]] = last_row
        p0 = max(st["n_committed"] - 1, 0)
        return float(log_prob), p0, self._trace(st, self.exit_node, st["n_seen"] - 1, p0)[0]

    def _trace(
        self, st: dict[str, Any], node: int, t: int, t_stop: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        net = self.net
        p0 = max(st["n_committed"] - 1, 0)
        n = t - t_stop + 1
        path = np.full(n, -1, dtype=_I64)
        entered = np.zeros(n, dtype=np.bool_)
        score = np.zeros(n)
        network_trace(
            _rows(st, "back", 1), p0, _rows(st, "loglik"), p0, net.state_col, net.n_emit,
            net.arc_src, self.w, node, t, t_stop, path, entered, score,
        )  # fmt: skip
        return path, entered, score

    def commit(
        self, st: dict[str, Any], first: int, path: np.ndarray, out: list[Any], final: bool
    ) -> None:
        net = self.net
        a = st["n_committed"]
        p0 = max(a - 1, 0)
        if final:
            # the last frame's score takes the exit arcs first, as in the batch trace-back;
            # the trace from the end re-derives the last committed frame's score too
            node, t_stop = self.exit_node, p0
        else:
            node, t_stop = int(path[-1]), a
        new = path[a - first :]
        if self.seg_int.shape[0] < new.shape[0] + 1:
            self.seg_int = np.empty((2 * new.shape[0] + 1, 3), dtype=_I64)
            self.seg_val = np.empty((2 * new.shape[0] + 1, 2))
        k = network_segments(
            _rows(st, "back", 1), _rows(st, "loglik"), p0, net.state_col, net.n_emit,
            net.arc_src, self.w, net.state_unit, node, t_stop, a, new, final, st["sums"],
            st["open"], st["open_sums"], st["last"], self.seg_int, self.seg_val,
        )  # fmt: skip
        if k == 0:
            return
        held: list[float] = st["held"].tolist()
        held_unit = int(st["held_unit"])
        for (start, end, unit), (score, ll) in zip(
            self.seg_int[:k].tolist(), self.seg_val[:k].tolist(), strict=True
        ):
            held, held_unit = self._close(unit, [start, end, score, ll], held, held_unit, out)
        if final and held_unit >= 0:
            out.append(self._segment(held_unit, held))
            held_unit = -1
        st["held"] = np.array(held, dtype=np.float64)
        st["held_unit"] = np.array(held_unit, dtype=_I64)

    def _segment(self, unit: int, vals: list[float]) -> Segment:
        name = self.names[unit]
        label = self.relabel.get(name, name)
        return Segment(label, int(vals[0]), int(vals[1]), float(vals[2]), float(vals[3]))

    def _close(
        self, unit: int, vals: list[float], held: list[float], held_unit: int, out: list[Any]
    ) -> tuple[list[float], int]:
        """Report a finished segment; fillers wait to be merged with a following filler."""
        seg = self._segment(unit, vals)
        if self.merge is None:
            out.append(seg)
            return held, -1
        if held_unit >= 0:
            if seg.label == self.merge:
                return [held[0], vals[1], held[2] + vals[2], held[3] + vals[3]], held_unit
            out.append(self._segment(held_unit, held))
        if seg.label == self.merge:
            return vals, unit
        out.append(seg)
        return [0.0, 0.0, 0.0, 0.0], -1
