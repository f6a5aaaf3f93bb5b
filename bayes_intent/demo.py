"""The main job on built-in simulated data: learn task phases and classify gestures.

Steps (each timed): sample recordings from known left-right HMMs, fit left-right Gaussian HMMs
by Baum–Welch, segment held-out recordings by Viterbi, and classify whole sequences with one HMM
per class. Results go to ``results.json`` and a short ``report.md`` with a figure.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent._validation import check_random_state
from bayes_intent.hmm import GaussianHMM
from bayes_intent.recognize import HMMClassifier

__all__ = ["run_demo"]


def _true_model(n_states: int, n_features: int, rng: np.random.Generator) -> GaussianHMM:
    """A left-right phase model: states stay ~40 samples, means drift across the task."""
    stay = 1.0 - 1.0 / 40.0
    transmat = np.eye(n_states) * stay + np.eye(n_states, k=1) * (1 - stay)
    transmat[-1, -1] = 1.0
    startprob = np.eye(n_states)[0]
    means = np.cumsum(rng.normal(0.0, 1.5, size=(n_states, n_features)), axis=0)
    covars = rng.uniform(0.5, 1.5, size=(n_states, n_features))
    return GaussianHMM.from_params(startprob, transmat, means, covars, topology="left-right")


def _sample_many(model: GaussianHMM, n: int, duration: tuple[int, int], rng: np.random.Generator):
    """Recordings that pass through every phase in order, each phase lasting ``duration``."""
    seqs, states = [], []
    for _ in range(n):
        z = np.repeat(np.arange(model.n_states), rng.integers(*duration, size=model.n_states))
        seqs.append(model.emission_.sample(z, rng))
        states.append(z)
    return seqs, states


def _timed(fn: Any, *args: Any) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


def run_demo(
    out_dir: str | Path = "results/demo", *, random_state: Any = 0, quiet: bool = False
) -> dict[str, Any]:
    """Run the demo pipeline and write its results.

    Parameters
    ----------
    out_dir : str or Path
        Folder for ``results.json``, ``report.md``, ``segmentation.png`` and the saved model.
    random_state : None, int, SeedSequence or Generator
        Seed of the whole run.
    quiet : bool
        Print nothing.

    Returns
    -------
    dict
        The figures written to ``results.json``.
    """
    from rich.console import Console

    console = Console(quiet=quiet)
    rng = check_random_state(random_state)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n_states, n_features = 5, 7

    console.rule("[bold]bayes_intent demo: task phases with a left-right HMM")
    truth = _true_model(n_states, n_features, rng)
    train, _ = _sample_many(truth, 40, (20, 60), rng)
    test, test_states = _sample_many(truth, 10, (20, 60), rng)
    lengths = [len(x) for x in train]
    model = GaussianHMM(n_states, topology="left-right", n_iter=50, random_state=rng)
    _, fit_time = _timed(model.fit, np.concatenate(train), lengths)
    X_test = np.concatenate(test)
    test_lengths = [len(x) for x in test]
    (log_prob, path), decode_time = _timed(model.decode, X_test, test_lengths)
    state_accuracy = float(np.mean(path == np.concatenate(test_states)))
    ll_model = model.score(X_test, test_lengths)
    ll_truth = truth.score(X_test, test_lengths)
    console.print(
        f"fit {len(train)} sequences ({sum(lengths)} samples) in {fit_time:.2f} s, "
        f"{model.monitor_.iter} EM iterations, converged={model.converged_}"
    )
    console.print(
        f"held-out Viterbi state accuracy {state_accuracy:.3f}; log-likelihood per sample "
        f"{ll_model / X_test.shape[0]:.4f} (true model {ll_truth / X_test.shape[0]:.4f})"
    )
    model.save(out / "phase_model")

    console.rule("[bold]gesture classification with one HMM per class")
    gestures = {name: _true_model(4, 3, rng) for name in ("tap", "push", "grasp")}
    seqs, labels = [], []
    for name, g in gestures.items():
        s, _ = _sample_many(g, 30, (10, 30), rng)
        seqs += s
        labels += [name] * len(s)
    order = rng.permutation(len(seqs))
    split = int(0.7 * len(seqs))
    tr, te = order[:split], order[split:]
    clf = HMMClassifier(GaussianHMM(4, topology="left-right", n_iter=30, random_state=rng))
    _, clf_fit_time = _timed(clf.fit, [seqs[i] for i in tr], [labels[i] for i in tr])
    pred, clf_predict_time = _timed(clf.predict, [seqs[i] for i in te])
    gesture_accuracy = float(np.mean(pred == np.asarray(labels)[te]))
    console.print(
        f"{len(tr)} training / {len(te)} test gestures: accuracy {gesture_accuracy:.3f} "
        f"(fit {clf_fit_time:.2f} s, predict {clf_predict_time:.3f} s)"
    )

    results = {
        "phase_model": {
            "n_train_sequences": len(train),
            "n_train_samples": int(sum(lengths)),
            "em_iterations": model.monitor_.iter,
            "converged": model.converged_,
            "fit_seconds": fit_time,
            "decode_seconds": decode_time,
            "viterbi_log_prob": log_prob,
            "heldout_state_accuracy": state_accuracy,
            "heldout_loglik_per_sample": ll_model / X_test.shape[0],
            "true_model_loglik_per_sample": ll_truth / X_test.shape[0],
        },
        "gesture_classifier": {
            "n_train": len(tr),
            "n_test": len(te),
            "accuracy": gesture_accuracy,
            "fit_seconds": clf_fit_time,
            "predict_seconds": clf_predict_time,
        },
    }
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    _write_report(out, results, X_test[: test_lengths[0]], path[: test_lengths[0]], test_states[0])
    console.print(f"results written to {out}/results.json and {out}/report.md")
    return results


def _write_report(
    out: Path, results: dict[str, Any], X: np.ndarray, path: np.ndarray, truth: np.ndarray
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True)
    axes[0].plot(X)
    axes[0].set_ylabel("features")
    axes[1].step(np.arange(len(truth)), truth, where="post", label="true phase")
    axes[1].step(np.arange(len(path)), path, where="post", linestyle="--", label="Viterbi")
    axes[1].set_ylabel("state")
    axes[1].set_xlabel("sample")
    axes[1].legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "segmentation.png", dpi=100)
    plt.close(fig)
    pm, gc = results["phase_model"], results["gesture_classifier"]
    lines = [
        "# bayes_intent demo report",
        "",
        "## Task phases (5-state left-right Gaussian HMM, 7 features)",
        f"- training: {pm['n_train_sequences']} sequences, {pm['n_train_samples']} samples, "
        f"{pm['em_iterations']} EM iterations in {pm['fit_seconds']:.2f} s",
        f"- held-out Viterbi state accuracy: {pm['heldout_state_accuracy']:.3f}",
        f"- held-out log-likelihood per sample: {pm['heldout_loglik_per_sample']:.4f} "
        f"(true model: {pm['true_model_loglik_per_sample']:.4f})",
        "",
        "![segmentation](segmentation.png)",
        "",
        "## Gesture classification (one 4-state HMM per class)",
        f"- {gc['n_train']} training and {gc['n_test']} test sequences; "
        f"accuracy {gc['accuracy']:.3f}",
        "",
    ]
    (out / "report.md").write_text("\n".join(lines))
