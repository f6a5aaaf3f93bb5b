"""Continuous task recognition: unit HMMs under a grammar, trained from labelled frames."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import replace
from functools import partial
from typing import Any, Self

import numpy as np

from bayes_intent._estimator import Estimator
from bayes_intent._io import BundleError
from bayes_intent._registry import register
from bayes_intent._validation import (
    check_finite_float,
    check_positive_float,
    check_positive_int,
    check_random_state,
    split_frame_labels,
    split_recordings,
)
from bayes_intent.evaluation.metrics import sample_accuracy
from bayes_intent.network.compile import CompiledNetwork, Segment
from bayes_intent.network.duration import duration_floor, expand_min_duration
from bayes_intent.network.grammar import Alt, Grammar, Rep, Seq, Unit
from bayes_intent.network.graph import (
    WordNetwork,
    as_network,
    bigram_network,
    free_network,
    label_runs,
    linear_network,
)
from bayes_intent.network.nbest import Hypothesis
from bayes_intent.network.silence import insert_optional, quiescence_labels
from bayes_intent.network.training import embedded_reestimate, train_unit
from bayes_intent.network.units import UnitHMM, check_n_features
from bayes_intent.recognize.penalty import PENALTY_GRID, choose_penalty, penalty_scores

__all__ = ["TaskRecognizer"]

SCHEMA_VERSION = 1
PAUSE = "__sp__"


class TaskRecognizer(Estimator):
    """Segment and recognize a task as a sentence of units (HTK-style).

    Parameters
    ----------
    n_states : int, default 7
        Emitting states per unit (linear left-right).
    n_mix : int, default 1
        Gaussian components per state (grown by splitting).
    grammar : "free", "bigram", grammar text, Grammar or WordNetwork, default "free"
        Decoding network: any unit in any order; the same loop weighted by bigram
        unit-transition probabilities learned from the training label sequences; or a grammar.
        With ``silence`` on and every training recording starting and ending in silence, the
        free network starts and ends in the silence unit too, and keeps silence in its loop
        only if some training recording pauses (a silence run) between its first and last
        units.
    silence : bool, default True
        Give the ``silence_label`` unit ``silence_states`` states.
    silence_label : str, default "QUIESCENT"
    silence_states : int, default 3
    insertion_penalty : "auto" or float, default "auto"
        Log score added at each unit entry while decoding (negative: fewer, longer units).
        "auto" chooses it during `fit` from ``PENALTY_GRID`` (0, -25, ..., -800) by an inner
        cross-validation over the training recordings only: one recording held out at a time
        up to 10 recordings, else 5 interleaved folds
        (`bayes_intent.recognize.penalty.inner_folds`). Training never reads the penalty, so
        each inner fold trains once and decodes its held-out recordings with every penalty;
        the best (sequence accuracy, sample accuracy) wins, ties going to the middle of the
        tied penalties by magnitude (`bayes_intent.recognize.penalty.choose_penalty`). A
        float fixes it, also when set after `fit` (it affects decoding only).
    grammar_scale : float, default 1
        Weight (``>= 0``) of the grammar's log probabilities while decoding. It matters only
        with ``"bigram"`` or a weighted grammar (the free network's unit choices are equally
        likely, and ``insertion_penalty="auto"`` already sets the cost of a unit entry).
        Rule of thumb: 1 uses the learned probabilities as they are; raise it when the
        decoded unit orders are unlikely under the grammar, lower it towards 0 when the
        grammar overrides what the data show.
    min_duration : None, "auto" or int, default None
        Fewest frames a decoded unit may last (each unit's states are expanded into chains of
        copies that share their emissions, keeping each state's expected stay:
        `bayes_intent.network.duration`). None leaves the ``n_states`` frames the topology
        forces. "auto" takes, per unit, half of its shortest training segment
        (`bayes_intent.network.duration.duration_floor`), so a few frames of a long unit
        cannot be decoded as a brief visit to another. It removed such insertions when
        training and test recordings come from the same operator, but deleted whole units
        of new operators (the floor is shared out over a unit's states, so each state must
        last its share), which is why it is not the default: use it for per-operator
        models. An int applies to every unit. It affects decoding and alignment only, not
        training.
    beam : float, optional
        Beam width (log units) for decoding; no pruning if None.
    skip : bool, default False
        Allow skipping a state inside units.
    n_iter : int, default 10
        Baum-Welch iterations of isolated unit training (``>= 0``).
    n_embedded : int, default 2
        Embedded re-estimation iterations on whole recordings (``>= 0``).
    var_floor : float, default 1e-3
        Relative variance floor (``> 0``).
    quiescence_threshold : float, optional
        If given, frames whose motion (the ``quiescence_channels`` columns of the features)
        has an L2 norm below it, for at least ``quiescence_min_duration`` frames, are relabelled
        ``silence_label`` before training, so the quiescence unit is trained on the segments
        the threshold finds.
    quiescence_channels : sequence of int, optional
        Feature columns the threshold applies to (all if None).
    quiescence_min_duration : int, default 3
    short_pause : bool, default False
        Train a one-state short-pause unit on the silence frames and let it optionally follow
        every non-silence unit of the decoding network; its frames are reported as
        ``silence_label``. Forced alignment (`align`) follows the transcript without pauses.
    random_state : None, int, SeedSequence or Generator
    executor : concurrent.futures.Executor, optional
        Runs the inner folds of ``insertion_penalty="auto"``; sequentially if None.

    Every argument is checked when `fit` starts, before any training; Python and NumPy
    numbers are accepted alike.

    Attributes
    ----------
    units_ : dict of str to UnitHMM
    classes_ : list of str
    transcripts_ : list of list of str
        Training label sequences.
    network_ : CompiledNetwork
    pause_unit_ : UnitHMM or None
        The short-pause unit (``short_pause=True``).
    insertion_penalty_ : float
        The penalty chosen by ``insertion_penalty="auto"``, else ``insertion_penalty``.
    penalty_scores_ : dict of float to (float, float)
        With "auto": inner cross-validated (sequence, sample) accuracy of every penalty.
    min_duration_ : dict of str to int
        Minimum decoded duration (frames) of every unit (1 where ``min_duration=None``).
    """

    def __init__(
        self,
        n_states: int = 7,
        n_mix: int = 1,
        grammar: str | Grammar | WordNetwork = "free",
        silence: bool = True,
        *,
        silence_label: str = "QUIESCENT",
        silence_states: int = 3,
        insertion_penalty: float | str = "auto",
        grammar_scale: float = 1.0,
        min_duration: int | str | None = None,
        beam: float | None = None,
        skip: bool = False,
        n_iter: int = 10,
        n_embedded: int = 2,
        var_floor: float = 1e-3,
        quiescence_threshold: float | None = None,
        quiescence_channels: Sequence[int] | None = None,
        quiescence_min_duration: int = 3,
        short_pause: bool = False,
        random_state: Any = None,
        executor: Executor | None = None,
    ) -> None:
        self.n_states = n_states
        self.n_mix = n_mix
        self.grammar = grammar
        self.silence = silence
        self.silence_label = silence_label
        self.silence_states = silence_states
        self.insertion_penalty = insertion_penalty
        self.grammar_scale = grammar_scale
        self.min_duration = min_duration
        self.beam = beam
        self.skip = skip
        self.n_iter = n_iter
        self.n_embedded = n_embedded
        self.var_floor = var_floor
        self.quiescence_threshold = quiescence_threshold
        self.quiescence_channels = quiescence_channels
        self.quiescence_min_duration = quiescence_min_duration
        self.short_pause = short_pause
        self.random_state = random_state
        self.executor = executor

    _fitted_attr = "units_"
    _fit_call = "fit(sequences, frame_labels)"
    _bundle_version = SCHEMA_VERSION

    # ------------------------------------------------------------------ training
    def _check_settings(self) -> np.random.Generator:
        """Check every constructor argument before any work; return the seeded generator."""
        check_positive_int(self.n_states, "n_states")
        check_positive_int(self.n_mix, "n_mix")
        check_positive_int(self.silence_states, "silence_states")
        check_positive_int(self.n_iter, "n_iter", minimum=0)
        check_positive_int(self.n_embedded, "n_embedded", minimum=0)
        check_positive_int(self.quiescence_min_duration, "quiescence_min_duration")
        if isinstance(self.insertion_penalty, str):
            if self.insertion_penalty != "auto":
                raise ValueError(
                    "`insertion_penalty` must be 'auto' (chosen on the training recordings) or "
                    f"a finite number; got {self.insertion_penalty!r}"
                )
        else:
            check_finite_float(self.insertion_penalty, "insertion_penalty")
        check_positive_float(self.grammar_scale, "grammar_scale", allow_zero=True)
        if isinstance(self.min_duration, str):
            if self.min_duration != "auto":
                raise ValueError(
                    "`min_duration` must be 'auto' (from the training segments), a positive "
                    f"int or None; got {self.min_duration!r}"
                )
        elif self.min_duration is not None:
            check_positive_int(self.min_duration, "min_duration")
        check_positive_float(self.var_floor, "var_floor")
        if self.beam is not None:
            check_positive_float(self.beam, "beam")
        if self.quiescence_threshold is not None:
            check_positive_float(self.quiescence_threshold, "quiescence_threshold")
        if self.quiescence_channels is not None:
            channels = self.quiescence_channels
            if isinstance(channels, str) or not isinstance(channels, Sequence | np.ndarray):
                raise TypeError(
                    "`quiescence_channels` must be None or a sequence of feature column "
                    f"indices; got {channels!r}"
                )
            for i, c in enumerate(channels):
                check_positive_int(c, f"quiescence_channels[{i}]", minimum=0)
        if not isinstance(self.silence_label, str):
            raise TypeError(
                f"`silence_label` must be a str (a frame label); got {self.silence_label!r}"
            )
        return check_random_state(self.random_state)

    def _unit_states(self, label: str) -> int:
        return (
            self.silence_states if self.silence and label == self.silence_label else self.n_states
        )

    def fit(self, sequences: Any, frame_labels: Any, lengths: Any = None) -> Self:
        """Train the units from labelled frames, then re-estimate them on whole recordings.

        Parameters
        ----------
        sequences : list of array-like of shape (n_samples_i, n_features), or array-like of
            shape (n_samples, n_features) with `lengths`
        frame_labels : list of array-like of shape (n_samples_i,), or array-like of shape
            (n_samples,) for concatenated `sequences`
            The unit label of every frame.
        lengths : array-like of int, optional
            Length of each recording in a concatenated `sequences`.

        Returns
        -------
        self
        """
        rng = self._check_settings()
        seqs, single = split_recordings(sequences, lengths, name="sequences")
        frame_labels = split_frame_labels(frame_labels, seqs, single or lengths is not None)
        auto = isinstance(self.insertion_penalty, str)
        raw_labels = list(frame_labels)
        if self.quiescence_channels is not None:
            d = seqs[0].shape[1]
            bad = [int(c) for c in self.quiescence_channels if int(c) >= d]
            if bad:
                raise ValueError(
                    f"`quiescence_channels` must be feature columns below {d} (n_features); "
                    f"got {bad}"
                )
        if len(frame_labels) != len(seqs):
            raise ValueError(
                f"`frame_labels` must give one label array per sequence ({len(seqs)}); got "
                f"{len(frame_labels)}"
            )
        if self.quiescence_threshold is not None:
            cols = (
                slice(None) if self.quiescence_channels is None else list(self.quiescence_channels)
            )
            for i, (X, lab) in enumerate(zip(seqs, frame_labels, strict=True)):
                if np.shape(lab) != (X.shape[0],):
                    raise ValueError(
                        f"`frame_labels[{i}]` must have shape ({X.shape[0]},) like "
                        f"`sequences[{i}]`; got {np.shape(lab)}"
                    )
            frame_labels = quiescence_labels(
                [np.asarray(lab).astype(str) for lab in frame_labels],
                [X[:, cols] for X in seqs],
                self.quiescence_threshold,
                label=self.silence_label,
                min_duration=self.quiescence_min_duration,
            )
        segments: dict[str, list[np.ndarray]] = {}
        transcripts = []
        for i, (X, lab) in enumerate(zip(seqs, frame_labels, strict=True)):
            lab = np.asarray(lab)
            if lab.shape != (X.shape[0],):
                raise ValueError(
                    f"`frame_labels[{i}]` must have shape ({X.shape[0]},) like `sequences[{i}]`; "
                    f"got {lab.shape}"
                )
            names, bounds = label_runs(lab.astype(str))
            transcripts.append([str(n) for n in names])
            for n, a, b in zip(names, bounds[:-1], bounds[1:], strict=True):
                segments.setdefault(str(n), []).append(X[a:b])
        if auto and len(seqs) < 2:
            raise ValueError(
                "`insertion_penalty='auto'` holds training recordings out and needs at least 2; "
                "got 1: add recordings or pass a float `insertion_penalty`"
            )
        units = {}
        for name in sorted(segments):
            units[name] = train_unit(
                name,
                segments[name],
                self._unit_states(name),
                self.n_mix,
                skip=self.skip,
                n_iter=self.n_iter,
                var_floor=self.var_floor,
                random_state=rng,
            )
        self.pause_unit_: UnitHMM | None = None
        if self.short_pause:
            quiet = segments.get(self.silence_label, [])
            if not quiet:
                raise ValueError(
                    f"`short_pause=True` trains the pause on frames labelled "
                    f"{self.silence_label!r}, and there are none"
                )
            self.pause_unit_ = train_unit(
                PAUSE, quiet, 1, 1, n_iter=self.n_iter, var_floor=self.var_floor, random_state=rng
            )
        if self.n_embedded > 0:
            self.embedded_history_ = embedded_reestimate(units, seqs, transcripts, self.n_embedded)
        self.units_ = units
        self.classes_ = sorted(units)
        self.transcripts_ = transcripts
        self.min_duration_ = {name: self._floor(segments[name]) for name in units}
        self._build()
        if auto:
            # the inner recognizers train exactly like this one, on the recordings they get
            settings = self.get_params(deep=False) | {"insertion_penalty": 0.0, "executor": None}
            settings["random_state"] = int(rng.integers(2**32))
            self.penalty_scores_ = penalty_scores(
                partial(TaskRecognizer, **settings),
                seqs,
                raw_labels,
                PENALTY_GRID,
                self.executor,
            )
            self.insertion_penalty_ = float(choose_penalty(self.penalty_scores_))
        else:
            self.insertion_penalty_ = float(self.insertion_penalty)
        return self

    def _floor(self, segments: list[np.ndarray]) -> int:
        if self.min_duration is None:
            return 1
        if isinstance(self.min_duration, str):
            return duration_floor(segments)
        return int(self.min_duration)

    def _decoding_units(self) -> dict[str, UnitHMM]:
        """The units as decoded: each expanded to its minimum duration."""
        floors = getattr(self, "min_duration_", {})
        return {n: expand_min_duration(u, floors.get(n, 1)) for n, u in self.units_.items()}

    def _penalty(self) -> float:
        """The decoding penalty: a float setting (even one set after fit), else the fitted."""
        if isinstance(self.insertion_penalty, str):
            return self.insertion_penalty_
        return float(self.insertion_penalty)

    def replace_units(self, units: Mapping[str, UnitHMM]) -> Self:
        """Swap trained units for others of the same names and rebuild the network.

        For transfer tests (units trained on one task decode another) and for hand-made
        units.  The units are copied; the grammar, silence and pause stay as fitted.

        Parameters
        ----------
        units : mapping of str to UnitHMM
            Replacements keyed by unit name; every name must be one of ``classes_``.

        Returns
        -------
        self
        """
        self._check_fitted()
        if not isinstance(units, Mapping):
            raise TypeError(
                f"`units` must be a mapping of unit name to UnitHMM; got {type(units).__name__}"
            )
        d = next(iter(self.units_.values())).emission.n_features
        for name, unit in units.items():
            if name not in self.units_:
                raise ValueError(
                    f"`units` names {name!r}, which this recognizer has no unit for; its units "
                    f"are {self.classes_}"
                )
            if not isinstance(unit, UnitHMM):
                raise TypeError(f"`units[{name!r}]` must be a UnitHMM; got {type(unit).__name__}")
            if unit.emission.n_features != d:
                raise ValueError(
                    f"`units[{name!r}]` models {unit.emission.n_features} features but this "
                    f"recognizer's units have {d}"
                )
        for name, unit in units.items():
            self.units_[name] = unit.copy()
        self._build()
        return self

    def _build(self) -> None:
        spec = self.grammar
        if isinstance(spec, str) and spec == "free":
            net = self._free_network()
        elif isinstance(spec, str) and spec == "bigram":
            net = bigram_network(self.transcripts_, self.classes_)
        else:
            net = as_network(spec)
        table = self._decoding_units()
        pause = getattr(self, "pause_unit_", None)
        if pause is not None:
            net = insert_optional(net, PAUSE, exclude=[self.silence_label])
            table[PAUSE] = pause
        self.network_ = CompiledNetwork(net, table)

    def _free_network(self) -> WordNetwork:
        """Any unit in any order -- framed by silence when every training recording is.

        With ``silence`` on and every training transcript starting and ending with the
        silence unit, the network must start and end in it (``sil (any unit)+ sil``, as in the
        published task grammar), so the recording's ends are never decoded as short
        insertions of other units. Silence stays in the loop (for pauses between units) only
        when some training transcript has a silence run between its first and last units:
        where none has, a pause inside the task belongs to the unit it happens in, and a
        silence decoded there could only be an insertion.
        """
        sil = self.silence_label
        framed = (
            self.silence
            and sil in self.units_
            and all(t[0] == sil and t[-1] == sil for t in self.transcripts_)
        )
        if not framed:
            return free_network(self.classes_)
        pauses = any(sil in t[1:-1] for t in self.transcripts_)
        inner = [u for u in self.classes_ if pauses or u != sil]
        if not inner:
            return free_network(self.classes_)
        loop = Rep(Alt(tuple(Unit(u) for u in inner)), 1)
        return WordNetwork.from_expr(Seq((Unit(sil), loop, Unit(sil))))

    # ------------------------------------------------------------------ inference
    def _one(self, X: Any) -> np.ndarray:
        seqs, _ = split_recordings(X)
        if len(seqs) != 1:
            raise ValueError(f"`X` must be one recording; got a list of {len(seqs)}")
        return check_n_features(seqs[0], next(iter(self.units_.values())))

    def _recordings(self, X: Any, lengths: Any) -> tuple[list[np.ndarray], bool]:
        self._check_fitted()
        seqs, single = split_recordings(X, lengths)
        unit = next(iter(self.units_.values()))
        return [check_n_features(x, unit) for x in seqs], single

    def _decode_one(self, x: np.ndarray) -> list[Segment]:
        segs = self.network_.viterbi(x, self._penalty(), self.grammar_scale, self.beam).segments
        return [replace(s, label=self.silence_label) if s.label == PAUSE else s for s in segs]

    def decode(self, X: Any, lengths: Any = None) -> list[Segment] | list[list[Segment]]:
        """Recognized segments ``(label, start, end, score, log_likelihood)``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features), or list of such arrays
            One recording, several concatenated (with `lengths`), or a list of them.
        lengths : array-like of int, optional
            Length of each recording in a concatenated `X`.

        Returns
        -------
        list of Segment, or list of list of Segment
            For one recording given without `lengths`, its segments (empty if the network
            cannot explain it: too short for any path); else one such list per recording.
        """
        seqs, single = self._recordings(X, lengths)
        out = [self._decode_one(x) for x in seqs]
        return out[0] if single else out

    def decode_nbest(self, X: Any, n_best: int = 5) -> list[Hypothesis]:
        """The ``n_best`` best distinct label sequences of one recording, with scores.

        Short pauses are reported as ``silence_label`` (as in `decode`); sequences that then
        coincide are reported once, with the better score, so fewer than ``n_best`` may come
        back.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        n_best : int, default 5

        Returns
        -------
        list of Hypothesis
            Best first; the first matches `decode`.
        """
        self._check_fitted()
        hyps = self.network_.nbest(
            self._one(X), n_best, self._penalty(), self.grammar_scale, self.beam
        )
        out: dict[tuple[str, ...], Hypothesis] = {}
        for h in hyps:
            labels = tuple(self.silence_label if lab == PAUSE else lab for lab in h.labels)
            out.setdefault(labels, Hypothesis(labels, h.score))
        return list(out.values())

    def predict(self, X: Any, lengths: Any = None) -> np.ndarray | list[np.ndarray]:
        """Per-frame unit labels (None where no path exists).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features), or list of such arrays
            One recording, several concatenated (with `lengths`), or a list of them.
        lengths : array-like of int, optional

        Returns
        -------
        ndarray of object, shape (n_samples,), or list of them
            For one recording given without `lengths`, its labels; else one array per
            recording.
        """
        seqs, single = self._recordings(X, lengths)
        out = []
        for x in seqs:
            labels = self.network_.viterbi(
                x, self._penalty(), self.grammar_scale, self.beam
            ).frame_labels
            labels[labels == PAUSE] = self.silence_label
            out.append(labels)
        return out[0] if single else out

    def score(self, X: Any, frame_labels: Any, lengths: Any = None) -> float:
        """Share of frames `predict` labels as ``frame_labels`` (sample accuracy).

        Parameters
        ----------
        X, lengths
            As in `predict`.
        frame_labels : array-like of shape (n_samples,), or list of them
            The true unit of every frame, one array per recording.

        Returns
        -------
        float in [0, 1]
        """
        seqs, single = self._recordings(X, lengths)
        truth = split_frame_labels(frame_labels, seqs, single or lengths is not None)
        return sample_accuracy(truth, self.predict(seqs))

    def align(self, X: Any, transcript: Sequence[str]) -> np.ndarray:
        """Forced alignment: per-frame labels for a given unit sequence.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        transcript : sequence of str

        Returns
        -------
        ndarray of object, shape (n_samples,)
        """
        self._check_fitted()
        unknown = [u for u in transcript if u not in self.units_]
        if unknown:
            raise ValueError(f"`transcript` names unknown units {unknown}; known: {self.classes_}")
        net = CompiledNetwork(linear_network(list(transcript)), self._decoding_units())
        res = net.viterbi(self._one(X), beam=self.beam)
        if not np.isfinite(res.log_prob):
            raise ValueError(
                f"`X` ({len(res.state_path)} frames) is too short for the transcript "
                f"of {len(transcript)} units"
            )
        return res.frame_labels

    # ------------------------------------------------------------------ files
    _SETTINGS = (
        "n_states", "n_mix", "silence", "silence_label", "silence_states", "insertion_penalty",
        "grammar_scale", "min_duration", "beam", "skip", "n_iter", "n_embedded", "var_floor",
        "short_pause", "quiescence_threshold", "quiescence_channels", "quiescence_min_duration",
    )  # fmt: skip

    def _bundle_parts(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        if not isinstance(self.grammar, str):
            net = self.network_.network
            grammar: Any = {
                "labels": net.labels,
                "arcs": [list(a) for a in net.arcs],
                "start": net.start,
                "end": net.end,
            }
        else:
            grammar = self.grammar
        arrays: dict[str, np.ndarray] = {}
        for i, name in enumerate(self.classes_):
            arrays.update(self.units_[name].to_arrays(f"unit{i}."))
        if self.pause_unit_ is not None:
            arrays.update(self.pause_unit_.to_arrays("pause."))
        meta = {
            "settings": {k: getattr(self, k) for k in self._SETTINGS},
            "grammar": grammar,
            "units": [self.units_[n].config() for n in self.classes_],
            "transcripts": self.transcripts_,
            "pause": None if self.pause_unit_ is None else self.pause_unit_.config(),
            "insertion_penalty_": self._penalty(),
            "min_duration_": {n: int(v) for n, v in self.min_duration_.items()},
        }
        return meta, arrays

    @classmethod
    def _from_bundle(cls, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        meta = header["meta"]
        try:
            g = meta["grammar"]
            if isinstance(g, dict):
                g = WordNetwork(
                    list(g["labels"]), [tuple(a) for a in g["arcs"]], g["start"], g["end"]
                )
            rec = cls(grammar=g, **meta["settings"])
            units = [
                UnitHMM.from_arrays(c, arrays, f"unit{i}.") for i, c in enumerate(meta["units"])
            ]
            rec.units_ = {u.name: u for u in units}
            rec.classes_ = sorted(rec.units_)
            rec.transcripts_ = [list(t) for t in meta["transcripts"]]
            fixed = rec.insertion_penalty
            rec.insertion_penalty_ = float(
                meta.get("insertion_penalty_", 0.0 if isinstance(fixed, str) else fixed)
            )
            # bundles written before minimum durations decode as they did then
            rec.min_duration_ = {str(n): int(v) for n, v in meta.get("min_duration_", {}).items()}
            pause = meta.get("pause")
            rec.pause_unit_ = (
                None if pause is None else UnitHMM.from_arrays(pause, arrays, "pause.")
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise BundleError(f"the saved TaskRecognizer is damaged: {exc}") from exc
        rec._build()
        return rec


register("TaskRecognizer")(TaskRecognizer)
