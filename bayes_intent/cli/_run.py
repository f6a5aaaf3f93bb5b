"""The work behind train, recognize and evaluate: per-recording results and fold tables."""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np

from bayes_intent.cli._pipeline import Pipeline, group_of
from bayes_intent.data import Recording, segments

__all__ = [
    "evaluate",
    "progress",
    "recognize",
    "recognize_all",
    "splits_for",
    "status",
    "stream",
]

PROTOCOLS = ("leave-one-user-out", "leave-one-trial-out")


def progress[T](items: Sequence[T], description: str, show: bool) -> Iterator[T]:
    """Iterate with a progress bar on stderr (stdout stays for results)."""
    from rich.console import Console
    from rich.progress import track

    yield from track(
        items,
        description=description,
        total=len(items),
        disable=not show,
        console=Console(stderr=True),
        transient=True,
    )


@contextlib.contextmanager
def status(text: str, show: bool) -> Iterator[None]:
    """A spinner with ``text`` on stderr while the block runs (nothing when ``show`` is off)."""
    if not show:
        yield
        return
    from rich.console import Console

    with Console(stderr=True).status(text):
        yield


def _segments(labels: np.ndarray) -> list[list[Any]]:
    return [[lab, a, b] for lab, a, b in segments(np.asarray(labels).astype(str))]


def _plain(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


# ---------------------------------------------------------------------- offline recognition
def recognize(model: Any, pipe: Pipeline, rec: Recording) -> dict[str, Any]:
    """The model's answer for one recording, as plain JSON values."""
    if pipe.kind == "affordance":
        row = pipe.target(rec)
        evidence = {k: row[k] for k in ("Action", "Shape", "Size", "Colour")}
        p = model.query("Effect", evidence=evidence)
        proba = {str(s): float(v) for s, v in zip(p["Effect"].values, p.values, strict=True)}
        return {"effect": max(proba, key=proba.__getitem__), "proba": proba}
    x = pipe.inputs(rec)
    if pipe.kind == "classifier":
        proba_row = model.predict_proba([x])[0]
        label = _plain(model.predict([x])[0])
        proba = {str(c): float(v) for c, v in zip(model.classes_, proba_row, strict=True)}
        return {"label": label, "proba": proba}
    return {"segments": _segments(model.predict(x))}


class _Recognition:
    """A model with its pipeline, as one picklable object with a per-recording method."""

    def __init__(self, model: Any, pipe: Pipeline) -> None:
        self.model, self.pipe = model, pipe

    def one(self, rec: Recording) -> dict[str, Any]:
        return recognize(self.model, self.pipe, rec)


def recognize_all(
    model: Any,
    pipe: Pipeline,
    recordings: Sequence[Recording],
    executor: Executor | None,
    show_progress: bool,
) -> list[dict[str, Any]]:
    """`recognize` for every recording: in order here, or as jobs on ``executor``."""
    from bayes_intent.recognize import recognize_batch

    if executor is None:
        return [recognize(model, pipe, r) for r in progress(recordings, "recognizing",
                                                             show_progress)]  # fmt: skip
    return recognize_batch(_Recognition(model, pipe), recordings, method="one",
                           executor=executor)  # fmt: skip


# ---------------------------------------------------------------------- live replay
def _frames_from_decisions(n_samples: int, frames: list[int], labels: list[Any]) -> np.ndarray:
    """Each frame takes the last decision at or before it (earlier frames the first)."""
    if not frames:
        return np.full(n_samples, "", dtype=object)
    which = np.searchsorted(np.asarray(frames), np.arange(n_samples), side="right") - 1
    return np.asarray(labels, dtype=object)[np.maximum(which, 0)]


def stream(
    model: Any,
    pipe: Pipeline,
    rec: Recording,
    chunk: int,
    window: int,
    hop: int,
    say: Any,
    max_delay: int | None = None,
) -> dict[str, Any]:
    """Replay one recording chunk by chunk through the online layer; ``say`` gets live lines.

    Task recognizers stream through `bayes_intent.online.OnlineDecoder` (a segment is
    reported once it is final; concatenated they equal the offline decode); activity
    recognizers through their `stream` window classifier on the increments; classifiers
    through a `bayes_intent.online.WindowClassifier` of ``window`` samples every ``hop``.
    ``max_delay`` (samples) bounds a task decoder's latency; the segments may then differ
    from the offline ones. Each line says when (stream time) a decision was made.
    """
    from bayes_intent.online import OnlineDecoder, WindowClassifier

    x = pipe.inputs(rec)
    rate = rec.rate
    if pipe.kind == "task":
        dec = OnlineDecoder(model, max_delay=max_delay)
        frame_labels = np.full(x.shape[0], "", dtype=object)

        def tell(now: int, segs: list[Any]) -> None:
            for seg in segs:
                span = f"{seg.start / rate:7.2f} - {seg.end / rate:.2f} s"
                say(f"{now / rate:8.2f} s  {seg.label:<14} {span}")
                frame_labels[seg.start : seg.end] = seg.label

        for a in range(0, x.shape[0], chunk):
            now = min(a + chunk, x.shape[0])
            tell(now, dec.update(x[a:now]))
        tell(x.shape[0], dec.flush())
        return {"segments": _segments(frame_labels)}
    if pipe.kind == "activity":
        clf = model.stream()
        feed = model.transform(x)
        offset = model.lag_
    else:
        clf = WindowClassifier(model, window=window, hop=hop)
        feed, offset = x, 0
    frames: list[int] = []
    labels: list[Any] = []
    for a in range(0, feed.shape[0], chunk):
        for d in clf.update(feed[a : a + chunk]):
            label = _plain(d.label)
            if not labels or label != labels[-1]:
                say(
                    f"{(d.index + offset) / rate:8.2f} s  {label!s:<14} "
                    f"confidence {d.confidence:.2f}"
                )
            frames.append(int(d.index) + offset)
            labels.append(label)
    return {"segments": _segments(_frames_from_decisions(x.shape[0], frames, labels))}


# ---------------------------------------------------------------------- evaluation
def splits_for(
    protocol: str, recordings: Sequence[Recording]
) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[str]]:
    """Folds of a protocol and the name of each fold's held-out group.

    ``leave-one-user-out``: train on every other user, test on one. ``leave-one-trial-out``
    (per user, as in the benchmarks): train on the user's other trials, test on one.
    """
    from bayes_intent.evaluation import leave_one_group_out

    users = np.array([str(group_of(r, "user")) for r in recordings])
    if protocol == "leave-one-user-out":
        if np.unique(users).size < 2:
            raise ValueError(
                f"--protocol leave-one-user-out needs recordings of at least 2 users; got "
                f"{np.unique(users).tolist()}"
            )
        out = leave_one_group_out(users.tolist())
        return out, [f"user {users[te[0]]}" for _, te in out]
    trials = np.array([str(group_of(r, "trial")) for r in recordings])
    folds, names = [], []
    for u in np.unique(users):
        idx = np.flatnonzero(users == u)
        if np.unique(trials[idx]).size < 2:
            raise ValueError(
                f"--protocol leave-one-trial-out needs at least 2 trials per user; user {u} "
                f"has {np.unique(trials[idx]).size}"
            )
        for tr, te in leave_one_group_out(trials[idx].tolist()):
            folds.append((idx[tr], idx[te]))
            names.append(f"user {u} trial {trials[idx[te[0]]]}")
    return folds, names


def _runs(labels: Any) -> list[Any]:
    lab = np.asarray(labels)
    if lab.size == 0:
        return []
    keep = np.concatenate([[True], lab[1:] != lab[:-1]])
    return list(lab[keep])


def _scores(kind: str, truth: list[Any], pred: list[Any]) -> dict[str, float]:
    from bayes_intent.evaluation import htk_scores, sample_accuracy, sequence_accuracy

    if kind in ("classifier", "affordance"):
        hits = [str(t) == str(p) for t, p in zip(truth, pred, strict=True)]
        return {"accuracy": 100.0 * float(np.mean(hits))}
    # the recognizers label every frame; None marks frames no path explains
    pred = [np.asarray(p, dtype=object).astype(str) for p in pred]
    truth = [np.asarray(t).astype(str) for t in truth]
    counts = htk_scores([_runs(t) for t in truth], [_runs(p) for p in pred])
    return {
        "sample_accuracy": 100.0 * sample_accuracy(truth, pred),
        "sequence_accuracy": 100.0 * sequence_accuracy(truth, pred),
        "corr": float(counts.correct),  # HTK percentages already
        "acc": float(counts.accuracy),
    }


def evaluate(
    pipe: Pipeline,
    recordings: Sequence[Recording],
    protocol: str,
    *,
    executor: Executor | None = None,
    show_progress: bool = True,
) -> dict[str, Any]:
    """Train a fresh model per fold and score its held-out recordings.

    Returns
    -------
    dict
        ``folds`` (name, n_test and the scores of each fold), ``mean`` (mean of each score
        over folds) and ``pooled`` (every held-out recording at once).
    """
    from bayes_intent.evaluation import cross_validate

    folds, names = splits_for(protocol, recordings)
    truth = [pipe.target(r) for r in recordings]
    if pipe.kind == "affordance":
        preds: list[Any] = [None] * len(recordings)
        for tr, te in progress(folds, "folds", show_progress):
            model = pipe.fit([recordings[i] for i in tr])
            for i in te:
                preds[i] = recognize(model, pipe, recordings[i])["effect"]
        truth = [t["Effect"] for t in truth]
    else:
        xs = [pipe.inputs(r) for r in progress(recordings, "features", show_progress)]
        res = cross_validate(
            pipe.estimator(),
            xs,
            truth,
            folds,
            scoring=lambda t, p: 0.0,  # scored below, with every metric
            predict="batch" if pipe.kind == "classifier" else "each",
            executor=executor,
        )
        preds = [_plain(p) if pipe.kind == "classifier" else p for p in res.predictions]
    rows = []
    for name, (_, te) in zip(names, folds, strict=True):
        rows.append(
            {
                "fold": name,
                "n_test": int(te.size),
                **_scores(pipe.kind, [truth[i] for i in te], [preds[i] for i in te]),
            }
        )
    metrics = [k for k in rows[0] if k not in ("fold", "n_test")]
    return {
        "protocol": protocol,
        "kind": pipe.kind,
        "folds": rows,
        "mean": {k: float(np.mean([r[k] for r in rows])) for k in metrics},
        "pooled": _scores(pipe.kind, truth, preds),
    }


_TITLES = {
    "sample_accuracy": "sample acc %",
    "sequence_accuracy": "sequence acc %",
    "corr": "%Corr",
    "acc": "%Acc",
    "accuracy": "accuracy %",
}


def table(result: dict[str, Any]) -> Iterable[str]:
    """Lines of a plain-text table of `evaluate`'s result."""
    metrics = list(result["mean"])
    head = ["fold", "n", *(_TITLES[m] for m in metrics)]
    body = [[r["fold"], str(r["n_test"]), *(f"{r[m]:.1f}" for m in metrics)]
            for r in result["folds"]]  # fmt: skip
    body.append(["mean over folds", "", *(f"{result['mean'][m]:.1f}" for m in metrics)])
    n = sum(r["n_test"] for r in result["folds"])
    body.append(["pooled", str(n), *(f"{result['pooled'][m]:.1f}" for m in metrics)])
    widths = [max(len(row[j]) for row in [head, *body]) for j in range(len(head))]

    def line(row: list[str]) -> str:
        first = row[0].ljust(widths[0])
        return "  ".join([first, *(c.rjust(w) for c, w in zip(row[1:], widths[1:], strict=True))])

    yield line(head)
    yield "  ".join("-" * w for w in widths)
    for row in body:
        yield line(row)
