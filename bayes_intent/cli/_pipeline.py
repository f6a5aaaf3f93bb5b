"""What the command line's train, recognize and evaluate share: configs, features, models.

A *config* (TOML or JSON) says which features feed the model and how to build it::

    features = "force-translation"   # optional: the scenario's default otherwise
    label = "gesture"                # classifier only: the meta key holding the class
    [model]                          # constructor arguments of the recognizer
    n_states = 3
    [hmm]                            # classifier only: the per-class GaussianHMM
    n_states = 4

A trained *model folder* holds the library's own bundle (``model.json`` + its array file,
loadable with `bayes_intent.load`) and ``pipeline.json``: the kind, the features and the
config, so that `recognize` and `evaluate` compute exactly what training saw.
"""

from __future__ import annotations

import inspect
import json
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent._atomic import atomic_write
from bayes_intent._io import BundleError
from bayes_intent._json import json_digest, parse_json, to_json
from bayes_intent.data import Recording

__all__ = [
    "KINDS",
    "ConfigError",
    "Pipeline",
    "group_of",
    "load_config",
    "load_model",
    "save_model",
]

KINDS = ("task", "classifier", "activity", "affordance")
PIPELINE_FILE = "pipeline.json"
MODEL_STEM = "model"
_FORMAT = "bayes_intent-pipeline"
_VERSION = 1
_TOP_KEYS = {"features", "channels", "label", "model", "hmm"}
AFFORDANCE_COLUMNS = ("Action", "Shape", "Size", "Colour", "Effect")

# The features each scenario's recordings are usually modelled with.
_DEFAULT_FEATURES = {
    "peg_in_hole": "force-translation",
    "painting": "force-translation",
    "targeting": "position-force",
    "targeting_expert": "position-force",
    "gestures": "skeleton",
    "gesture_sequences": "skeleton",
    "affordances": "skeleton",
}


class ConfigError(ValueError):
    """A config file that cannot be used (reported as a usage error naming the file)."""


def _force_translation(rec: Recording, channels: Sequence[str]) -> np.ndarray:
    from bayes_intent.features import force_translation

    return force_translation(rec)


def _position_force(rec: Recording, channels: Sequence[str]) -> np.ndarray:
    from bayes_intent.features import position_force

    return position_force(rec)


def _skeleton(rec: Recording, channels: Sequence[str]) -> np.ndarray:
    from bayes_intent.features import skeleton_features

    return skeleton_features(rec)


def _channels(rec: Recording, channels: Sequence[str]) -> np.ndarray:
    return rec.data if not channels else rec.data[:, rec.index(list(channels))]


#: Feature name -> function of (recording, config ``channels``) giving (n_samples, d) rows.
FEATURES: dict[str, Callable[[Recording, Sequence[str]], np.ndarray]] = {
    "force-translation": _force_translation,
    "position-force": _position_force,
    "skeleton": _skeleton,
    "channels": _channels,
}


def load_config(path: str | Path | None) -> dict[str, Any]:
    """Read a TOML (``.toml``) or JSON config; None is the empty config.

    Raises
    ------
    ConfigError
        Unreadable, not a table, or with keys this command line does not know.
    """
    if path is None:
        return {}
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"--config {str(p)!r} is not a file; give a .toml or .json config")
    try:
        if p.suffix.lower() == ".toml":
            doc: Any = tomllib.loads(p.read_text(encoding="utf-8"))
        else:
            doc = json.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        kind = "TOML" if p.suffix.lower() == ".toml" else "JSON"
        raise ConfigError(f"--config {str(p)!r} is not valid {kind}: {exc}") from exc
    if not isinstance(doc, dict):
        raise ConfigError(f"--config {str(p)!r} must hold a table of settings; got {doc!r}")
    unknown = sorted(set(doc) - _TOP_KEYS)
    if unknown:
        raise ConfigError(
            f"--config {str(p)!r} has unknown keys {unknown}; known: {sorted(_TOP_KEYS)}"
        )
    for key in ("model", "hmm"):
        if not isinstance(doc.get(key, {}), dict):
            raise ConfigError(f"--config {str(p)!r}: [{key}] must be a table of settings")
    return doc


def group_of(rec: Recording, what: str) -> Any:
    """The user (``what="user"``) or trial of a recording, from its meta."""
    keys = ("user", "person", "operator") if what == "user" else ("trial",)
    for key in keys:
        if key in rec.meta:
            return rec.meta[key]
    raise ValueError(
        f"the recordings carry no {' / '.join(repr(k) for k in keys)} in their meta, so "
        f"they cannot be grouped by {what}; choose another --protocol"
    )


@dataclass
class Pipeline:
    """A model kind with its features and constructor settings.

    Attributes
    ----------
    kind : {"task", "classifier", "activity", "affordance"}
    features : str or None
        A name of `FEATURES` (None for the affordance network, which reads a table).
    channels : list of str
        Channels of ``features="channels"`` (all when empty).
    label : str or None
        Classifier: the meta key of each recording's class.
    model, hmm : dict
        Constructor settings of the recognizer and of a classifier's class HMM.
    """

    kind: str
    features: str | None
    channels: list[str] = field(default_factory=list)
    label: str | None = None
    model: dict[str, Any] = field(default_factory=dict)
    hmm: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_config(
        cls, kind: str, config: Mapping[str, Any], recordings: Sequence[Recording], source: str
    ) -> Pipeline:
        """Resolve a config against a data set (defaults from the recordings' scenario)."""
        where = f"--config {source!r}" if source else "the default config"
        scenario = recordings[0].meta.get("scenario") if recordings else None
        features = config.get("features")
        if kind == "affordance":
            if features is not None:
                raise ConfigError(f"{where}: an affordance network reads no features")
        elif features is None:
            features = (
                "position-force" if kind == "activity" else _DEFAULT_FEATURES.get(str(scenario))
            ) or "channels"
        if features is not None and features not in FEATURES:
            raise ConfigError(
                f"{where}: features must be one of {sorted(FEATURES)}; got {features!r}"
            )
        channels = config.get("channels", [])
        if not isinstance(channels, list) or not all(isinstance(c, str) for c in channels):
            raise ConfigError(f"{where}: channels must be a list of channel names")
        label = config.get("label")
        if kind == "classifier" and label is None:
            label = "gesture" if scenario in ("gestures", "affordances") else None
            if label is None:
                raise ConfigError(
                    f"{where}: a classifier needs `label`, the meta key holding each "
                    'recording\'s class (e.g. label = "gesture")'
                )
        pipe = cls(kind, features, list(channels), label, dict(config.get("model", {})),
                   dict(config.get("hmm", {})))  # fmt: skip
        pipe._check_settings(where)
        return pipe

    def _check_settings(self, where: str) -> None:
        """Unknown constructor settings are refused before any work."""
        from bayes_intent.hmm import GaussianHMM

        targets: list[tuple[str, dict[str, Any], type]] = [
            ("model", self.model, self.estimator_class())
        ]
        if self.kind == "classifier":
            targets.append(("hmm", self.hmm, GaussianHMM))
        elif self.hmm:
            raise ConfigError(f"{where}: [hmm] is for classifiers only")
        for section, settings, cls in targets:
            known = [n for n in inspect.signature(cls).parameters]
            known = [n for n in known if n not in ("estimator", "executor")]
            unknown = sorted(set(settings) - set(known))
            if unknown:
                raise ConfigError(
                    f"{where}: [{section}] has unknown settings {unknown} for "
                    f"{cls.__name__}; known: {known}"
                )

    def estimator_class(self) -> type:
        """The class this pipeline trains."""
        from bayes_intent.affordance import AffordanceNetwork
        from bayes_intent.recognize import ActivityRecognizer, HMMClassifier, TaskRecognizer

        return {
            "task": TaskRecognizer,
            "classifier": HMMClassifier,
            "activity": ActivityRecognizer,
            "affordance": AffordanceNetwork,
        }[self.kind]

    def estimator(self, executor: Any = None) -> Any:
        """A fresh, unfitted estimator with the config's settings."""
        from bayes_intent.hmm import GaussianHMM

        cls = self.estimator_class()
        if self.kind == "classifier":
            hmm = {"random_state": 0, **self.hmm}
            return cls(GaussianHMM(**hmm), executor=executor, **self.model)
        if self.kind == "task":
            return cls(**{"random_state": 0, "executor": executor, **self.model})
        if self.kind == "activity":
            return cls(**{"random_state": 0, **self.model})
        return cls(**self.model)

    # ------------------------------------------------------------------ data
    def inputs(self, rec: Recording) -> np.ndarray:
        """Model input rows of one recording."""
        assert self.features is not None
        return FEATURES[self.features](rec, self.channels)

    def target(self, rec: Recording) -> Any:
        """What a recording teaches: frame labels, its class, or its affordance row."""
        if self.kind == "classifier":
            assert self.label is not None
            if self.label not in rec.meta:
                raise ValueError(
                    f"recording {rec!r} has no meta key {self.label!r} (the config's `label`); "
                    f"its keys are {sorted(rec.meta)}"
                )
            return rec.meta[self.label]
        if self.kind == "affordance":
            row = rec.meta.get("affordance")
            if not isinstance(row, dict) or not all(c in row for c in AFFORDANCE_COLUMNS):
                raise ValueError(
                    "an affordance network trains on recordings whose meta holds an "
                    f"'affordance' row with {list(AFFORDANCE_COLUMNS)}; simulate them with "
                    "`bayes-intent simulate affordances`"
                )
            return dict(row)
        return np.asarray(rec.labels)

    def fit(self, recordings: Sequence[Recording], executor: Any = None) -> Any:
        """Train a fresh estimator on recordings."""
        model = self.estimator(executor)
        targets = [self.target(r) for r in recordings]
        if self.kind == "affordance":
            import pandas as pd

            return model.fit(pd.DataFrame(targets, columns=list(AFFORDANCE_COLUMNS)))
        return model.fit([self.inputs(r) for r in recordings], targets)

    def to_json(self) -> dict[str, Any]:
        """The settings as plain JSON."""
        return {
            "kind": self.kind,
            "features": self.features,
            "channels": self.channels,
            "label": self.label,
            "model": self.model,
            "hmm": self.hmm,
        }


def save_model(model: Any, pipeline: Pipeline, folder: Path, info: Mapping[str, Any]) -> Path:
    """Write the model bundle and ``pipeline.json`` (checksummed) into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    model.save(folder / MODEL_STEM)
    doc: dict[str, Any] = {
        "format": _FORMAT,
        "version": _VERSION,
        "pipeline": to_json(pipeline.to_json(), "config"),
        "info": to_json(dict(info), "info"),
    }
    doc["sha256"] = json_digest(doc, "sha256")
    return atomic_write(folder / PIPELINE_FILE, (json.dumps(doc, indent=2) + "\n").encode())


def load_model(folder: str | Path) -> tuple[Any, Pipeline, dict[str, Any]]:
    """Read a model folder written by `save_model`: (estimator, pipeline, info)."""
    import bayes_intent

    root = Path(folder)
    path = root / PIPELINE_FILE
    if not path.is_file():
        raise ConfigError(
            f"MODEL {str(root)!r} has no {PIPELINE_FILE}; give a folder written by "
            "`bayes-intent train`"
        )
    doc = parse_json(path.read_bytes(), path)
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise BundleError(f"{str(path)!r} is not a bayes_intent pipeline file")
    if doc.get("sha256") != json_digest(doc, "sha256"):
        raise BundleError(f"{str(path)!r} does not match its checksum; train the model again")
    if not isinstance(doc.get("version"), int) or doc["version"] > _VERSION:
        raise BundleError(f"{str(path)!r} has a version this bayes_intent cannot read")
    p = doc["pipeline"]
    pipe = Pipeline(p["kind"], p["features"], p["channels"], p["label"], p["model"], p["hmm"])
    model = bayes_intent.load(root / f"{MODEL_STEM}.json")
    if not isinstance(model, pipe.estimator_class()):
        raise BundleError(
            f"{str(root)!r} holds a {type(model).__name__}, but its pipeline says {pipe.kind!r}"
        )
    return model, pipe, dict(doc.get("info", {}))


def default_features(recordings: Sequence[Recording]) -> str:
    """The usual features of the recordings' scenario (``"channels"`` when unknown)."""
    scenario = recordings[0].meta.get("scenario") if recordings else None
    return _DEFAULT_FEATURES.get(str(scenario), "channels")


def feature_sequences(
    recordings: Sequence[Recording], features: str, label: str | None, stride: int
) -> list[np.ndarray]:
    """Feature rows of every recording, or of every run of frames labelled ``label``.

    Every ``stride``-th row is kept (a DP mixture or a posterior on fewer rows is faster).
    """
    out = []
    for rec in recordings:
        x = FEATURES[features](rec, [])
        if label is None:
            out.append(x[::stride])
            continue
        out.extend(x[a:b:stride] for lab, a, b in rec.segments() if lab == label)
    if not out:
        known = sorted({str(v) for r in recordings for v in np.unique(r.labels)})
        raise ValueError(f"--label {label!r} labels no frame of the data set; its labels: {known}")
    return [x for x in out if x.shape[0] > 0]
