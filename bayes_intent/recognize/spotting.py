"""Continuous gesture spotting: gesture units and a filler in one loop network.

`GestureSpotter` trains the gestures and the filler (`bayes_intent.network.spotting_network`)
from labelled frames and reports the gestures found in a stream with their start and end
frames; everything the filler explains is rejected.
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np

from bayes_intent._estimator import Estimator
from bayes_intent._io import BundleError
from bayes_intent._registry import register
from bayes_intent._validation import check_random_state, split_frame_labels, split_recordings
from bayes_intent.evaluation.metrics import sample_accuracy
from bayes_intent.network.compile import CompiledNetwork, Segment
from bayes_intent.network.garbage import GARBAGE, gmm_garbage, hmm_garbage
from bayes_intent.network.graph import label_runs
from bayes_intent.network.spotting import spotting_network
from bayes_intent.network.threshold import ThresholdModel
from bayes_intent.network.training import train_unit
from bayes_intent.network.units import UnitHMM, check_n_features

__all__ = ["GestureSpotter"]

SCHEMA_VERSION = 1


_GARBAGE_KINDS = ("threshold", "gmm", "hmm", None)


class GestureSpotter(Estimator):
    """Spot gestures in continuous streams: gesture units and a filler in one loop network.

    Parameters
    ----------
    n_states : int, default 5
        Emitting states per gesture unit (linear left-right).
    n_mix : int, default 1
        Gaussian components per gesture state.
    garbage : {"threshold", "gmm", "hmm", None}, default "threshold"
        The filler: Lee & Kim's threshold model built from the gesture units, a GMM garbage
        model or an HMM garbage model trained on the frames labelled ``garbage_label``, or no
        filler (the merged gesture models alone must explain the whole stream).
    garbage_label : object, default "__garbage__"
        Label of non-gesture frames in the training labels; predicted for rejected frames.
    garbage_states : int, default 3
        States of the HMM garbage model.
    garbage_mix : int, default 4
        Mixture components of the GMM garbage model (and per state of the HMM one: 1).
    filler_log_weight : float, default 0
        Log weight on entering the filler (negative favours gestures). Rule of thumb: leave
        it at 0 and tune ``filler_bias`` instead, which acts per frame and so does not
        depend on how often the filler is entered.
    filler_bias : float, default 0
        Log score added for every frame the filler explains: the rejection threshold of
        Lee & Kim moved up (positive values reject more) or down. Rule of thumb: 0 is Lee &
        Kim's threshold and suits filler models trained on the same data; if non-gesture
        motion is spotted as gestures, raise it in steps of about 0.5 per frame, if gestures
        are missed, lower it, judging on training streams (`score`), never on test ones.
    insertion_penalty : float, default 0
        Log score added at every unit entry. Rule of thumb: 0; make it negative (tens of log
        units, about the log-likelihood of a few frames) when one gesture comes out as
        several short detections.
    beam : float, optional
        Beam width in log units; no pruning if None.
    skip : bool, default False
    n_iter : int, default 10
    var_floor : float, default 1e-3
    random_state : None, int, SeedSequence or Generator

    Attributes
    ----------
    units_ : dict of str to UnitHMM
        The gesture units.
    filler_ : UnitHMM or None
    classes_ : list of str
        Gesture names.
    network_ : CompiledNetwork
    """

    def __init__(
        self,
        n_states: int = 5,
        n_mix: int = 1,
        garbage: str | None = "threshold",
        *,
        garbage_label: Any = GARBAGE,
        garbage_states: int = 3,
        garbage_mix: int = 4,
        filler_log_weight: float = 0.0,
        filler_bias: float = 0.0,
        insertion_penalty: float = 0.0,
        beam: float | None = None,
        skip: bool = False,
        n_iter: int = 10,
        var_floor: float = 1e-3,
        random_state: Any = None,
    ) -> None:
        self.n_states = n_states
        self.n_mix = n_mix
        self.garbage = garbage
        self.garbage_label = garbage_label
        self.garbage_states = garbage_states
        self.garbage_mix = garbage_mix
        self.filler_log_weight = filler_log_weight
        self.filler_bias = filler_bias
        self.insertion_penalty = insertion_penalty
        self.beam = beam
        self.skip = skip
        self.n_iter = n_iter
        self.var_floor = var_floor
        self.random_state = random_state

    _fitted_attr = "network_"
    _fit_call = "fit(sequences, frame_labels)"
    _bundle_version = SCHEMA_VERSION

    def fit(self, sequences: Any, frame_labels: Any, lengths: Any = None) -> Self:
        """Train gesture units from their labelled segments and the filler.

        Parameters
        ----------
        sequences : list of array-like of shape (n_samples_i, n_features), or array-like of
            shape (n_samples, n_features) with `lengths`
        frame_labels : list of array-like of shape (n_samples_i,), or array-like of shape
            (n_samples,) for concatenated `sequences`
            Gesture name of each frame, or ``garbage_label`` for non-gesture motion.
        lengths : array-like of int, optional
            Length of each recording in a concatenated `sequences`.

        Returns
        -------
        self
        """
        if self.garbage not in _GARBAGE_KINDS:
            raise ValueError(
                f"`garbage` must be one of 'threshold', 'gmm', 'hmm' or None; got {self.garbage!r}"
            )
        seqs, single = split_recordings(sequences, lengths, name="sequences")
        frame_labels = split_frame_labels(frame_labels, seqs, single or lengths is not None)
        if len(frame_labels) != len(seqs):
            raise ValueError(f"`frame_labels` must give one label array per sequence ({len(seqs)})")
        rng = check_random_state(self.random_state)
        garbage_key = str(self.garbage_label)
        pieces: dict[str, list[np.ndarray]] = {}
        for i, (X, lab) in enumerate(zip(seqs, frame_labels, strict=True)):
            lab = np.asarray(lab).astype(str)
            if lab.shape != (X.shape[0],):
                raise ValueError(
                    f"`frame_labels[{i}]` must have shape ({X.shape[0]},); got {lab.shape}"
                )
            names, bounds = label_runs(lab)
            for n, a, b in zip(names, bounds[:-1], bounds[1:], strict=True):
                pieces.setdefault(str(n), []).append(X[a:b])
        junk = pieces.pop(garbage_key, [])
        if not pieces:
            raise ValueError("`frame_labels` hold no gesture frames (only `garbage_label`)")
        if self.garbage in ("gmm", "hmm") and not junk:
            raise ValueError(
                f"`garbage={self.garbage!r}` is trained on frames labelled "
                f"{self.garbage_label!r}, and there are none; label non-gesture frames or use "
                "garbage='threshold'"
            )
        units = {
            name: train_unit(
                name,
                pieces[name],
                self.n_states,
                self.n_mix,
                skip=self.skip,
                n_iter=self.n_iter,
                var_floor=self.var_floor,
                random_state=rng,
            )
            for name in sorted(pieces)
        }
        filler: UnitHMM | None
        if self.garbage == "threshold":
            filler = ThresholdModel(list(units.values())).as_unit(GARBAGE)
        elif self.garbage == "gmm":
            filler = gmm_garbage(junk, self.garbage_mix, var_floor=self.var_floor, random_state=rng)
        elif self.garbage == "hmm":
            filler = hmm_garbage(
                junk, self.garbage_states, var_floor=self.var_floor, random_state=rng
            )
        else:
            filler = None
        self.units_ = units
        self.filler_ = filler
        self._build()
        return self

    def _build(self) -> None:
        self.classes_ = sorted(self.units_)
        table = dict(self.units_)
        if self.filler_ is not None:
            table[GARBAGE] = self.filler_
        net = spotting_network(
            self.classes_, None if self.filler_ is None else GARBAGE, self.filler_log_weight
        )
        network = CompiledNetwork(net, table)
        if self.filler_ is not None and self.filler_bias != 0.0:
            if not np.isfinite(self.filler_bias):
                raise ValueError(f"`filler_bias` must be finite; got {self.filler_bias!r}")
            # every frame in the filler leaves one of its states by exactly one arc
            filler_idx = [u.name for u in network.units].index(GARBAGE)
            in_filler = network.state_unit == filler_idx
            src = network.arc_src
            from_filler = (src < network.n_emit) & in_filler[np.minimum(src, network.n_emit - 1)]
            network.arc_logp = network.arc_logp + np.where(from_filler, self.filler_bias, 0.0)
        self.network_ = network

    # ------------------------------------------------------------------ files
    _SETTINGS = (
        "n_states", "n_mix", "garbage", "garbage_states", "garbage_mix", "filler_log_weight",
        "filler_bias",
        "insertion_penalty", "beam", "skip", "n_iter", "var_floor",
    )  # fmt: skip

    def _bundle_parts(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The bundle (the garbage label must be JSON-able).

        A threshold filler is not saved: loading rebuilds it from the gesture units.
        """
        arrays: dict[str, np.ndarray] = {}
        for i, name in enumerate(self.classes_):
            arrays.update(self.units_[name].to_arrays(f"unit{i}."))
        trained_filler = self.filler_ is not None and self.garbage in ("gmm", "hmm")
        if trained_filler and self.filler_ is not None:
            arrays.update(self.filler_.to_arrays("filler."))
        meta = {
            "settings": {k: getattr(self, k) for k in self._SETTINGS},
            "garbage_label": self.garbage_label,
            "units": [self.units_[n].config() for n in self.classes_],
            "filler": self.filler_.config() if trained_filler and self.filler_ else None,
        }
        return meta, arrays

    @classmethod
    def _from_bundle(cls, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        meta = header["meta"]
        try:
            sp = cls(garbage_label=meta["garbage_label"], **meta["settings"])
            units = [
                UnitHMM.from_arrays(c, arrays, f"unit{i}.") for i, c in enumerate(meta["units"])
            ]
            sp.units_ = {u.name: u for u in units}
            if meta["filler"] is not None:
                sp.filler_ = UnitHMM.from_arrays(meta["filler"], arrays, "filler.")
            elif sp.garbage == "threshold":
                sp.filler_ = ThresholdModel(units).as_unit(GARBAGE)
            else:
                sp.filler_ = None
        except (KeyError, TypeError, ValueError) as exc:
            raise BundleError(f"the saved GestureSpotter is damaged: {exc}") from exc
        sp._build()
        return sp

    def _recordings(self, X: Any, lengths: Any) -> tuple[list[np.ndarray], bool]:
        self._check_fitted()
        seqs, single = split_recordings(X, lengths)
        unit = self.units_[self.classes_[0]]
        return [check_n_features(x, unit) for x in seqs], single

    def _viterbi(self, x: np.ndarray) -> Any:
        return self.network_.viterbi(x, self.insertion_penalty, 1.0, self.beam)

    def _decode_one(self, x: np.ndarray) -> list[Segment]:
        out = []
        for s in self._viterbi(x).segments:
            label = self.garbage_label if s.label == GARBAGE else s.label
            out.append(Segment(label, s.start, s.end, s.score, s.log_likelihood))
        return _merge_adjacent(out, self.garbage_label)

    def decode(self, X: Any, lengths: Any = None) -> list[Segment] | list[list[Segment]]:
        """All segments of the best path, fillers included (labelled ``garbage_label``).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features), or list of such arrays
            One recording, several concatenated (with `lengths`), or a list of them.
        lengths : array-like of int, optional

        Returns
        -------
        list of Segment, or list of list of Segment
            For one recording given without `lengths`, its segments; else one list per
            recording.
        """
        seqs, single = self._recordings(X, lengths)
        out = [self._decode_one(x) for x in seqs]
        return out[0] if single else out

    def spot(self, X: Any, lengths: Any = None) -> list[Segment] | list[list[Segment]]:
        """The gestures found in a stream, with start and end frames (end exclusive).

        Parameters
        ----------
        X, lengths
            As in `decode`.

        Returns
        -------
        list of Segment, or list of list of Segment
            As `decode`, leaving out everything the filler explains.
        """
        seqs, single = self._recordings(X, lengths)
        out = [[s for s in self._decode_one(x) if s.label != self.garbage_label] for x in seqs]
        return out[0] if single else out

    def predict(self, X: Any, lengths: Any = None) -> np.ndarray | list[np.ndarray]:
        """Per-frame gesture labels, ``garbage_label`` where rejected.

        Parameters
        ----------
        X, lengths
            As in `decode`.

        Returns
        -------
        ndarray of object, shape (n_samples,), or list of them
            For one recording given without `lengths`, its labels; else one array per
            recording.
        """
        seqs, single = self._recordings(X, lengths)
        out = []
        for x in seqs:
            labels = self._viterbi(x).frame_labels.copy()
            labels[labels == GARBAGE] = self.garbage_label
            out.append(labels)
        return out[0] if single else out

    def score(self, X: Any, frame_labels: Any, lengths: Any = None) -> float:
        """Share of frames `predict` labels as ``frame_labels`` (sample accuracy).

        Parameters
        ----------
        X, lengths
            As in `decode`.
        frame_labels : array-like of shape (n_samples,), or list of them

        Returns
        -------
        float in [0, 1]
        """
        seqs, single = self._recordings(X, lengths)
        truth = split_frame_labels(frame_labels, seqs, single or lengths is not None)
        return sample_accuracy(truth, self.predict(seqs))


register("GestureSpotter")(GestureSpotter)


def _merge_adjacent(segments: list[Segment], label: Any) -> list[Segment]:
    """Join consecutive filler segments (the filler loop may re-enter itself)."""
    out: list[Segment] = []
    for s in segments:
        if out and s.label == label and out[-1].label == label:
            p = out[-1]
            out[-1] = Segment(
                label, p.start, s.end, p.score + s.score, p.log_likelihood + s.log_likelihood
            )
        else:
            out.append(s)
    return out
