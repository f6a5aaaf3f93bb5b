"""The pipeline verbs: train, recognize, evaluate, decompose and posterior.

Each verb has ``add_<verb>(subparsers)`` (its flags, help and examples) and ``<verb>(args)``
(checks before any work, then the work; returns the exit code).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from bayes_intent.cli._common import UsageError, at_least, data_folder, free_file, free_folder
from bayes_intent.cli._pipeline import FEATURES, KINDS, ConfigError, Pipeline

__all__ = ["VERBS"]

_OVERWRITE = "replace what is there instead of refusing a non-empty output"
_RAW = argparse.RawDescriptionHelpFormatter


def _examples(*lines: str) -> str:
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)


def _config_help() -> str:
    return (
        "config (TOML or JSON, all keys optional):\n"
        '  features = "force-translation"   # one of ' + ", ".join(sorted(FEATURES)) + "\n"
        "                                   # default: the data set's scenario's usual ones\n"
        '  channels = ["tip_x", "tip_y"]    # for features = "channels" (default: all)\n'
        '  label = "gesture"                # classifier: meta key holding the class\n'
        "  [model]                          # constructor arguments of the recognizer\n"
        "  n_states = 5\n"
        "  [hmm]                            # classifier: arguments of its GaussianHMM\n"
        "  n_states = 4\n"
    )


def _parallel_flags(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--workers", type=int, default=1, help=f"{what} run in this many processes")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help=f"run the {what} on a Dask cluster (e.g. tcp://host:8786; needs the distributed "
        "extra)",
    )


def _progress_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")


def _load_data(folder: str) -> tuple[list[Any], list[str]]:
    from bayes_intent.data import load_dataset, read_manifest

    files = [e["file"] for e in read_manifest(folder)["recordings"]]
    recordings = load_dataset(folder)
    if not recordings:
        raise UsageError(f"DATA {folder!r} holds no recordings")
    return recordings, files


def _pipeline(kind: str, config_path: str | None, recordings: list[Any]) -> Pipeline:
    from bayes_intent.cli._pipeline import load_config

    try:
        config = load_config(config_path)
        return Pipeline.from_config(kind, config, recordings, config_path or "")
    except ConfigError as exc:
        raise UsageError(str(exc)) from exc


def _config_complaint(exc: Exception, pipe: Pipeline, config_path: str | None) -> None:
    """An estimator refusing a config setting is a usage error naming the file and key."""
    import re

    if not isinstance(exc, ValueError | TypeError):
        return
    first = re.match(r"\s*`(\w+)`", str(exc))
    if first is None:
        return
    for section, settings in (("model", pipe.model), ("hmm", pipe.hmm)):
        if first.group(1) in settings:
            where = f"--config {config_path!r}" if config_path else "the default config"
            raise UsageError(f"{where} [{section}]: {exc}") from exc


def _executor(workers: int, scheduler: str | None) -> tuple[Any, Any]:
    """(executor, what to close): a Dask client's executor, a process pool, or none."""
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError as exc:
            raise UsageError(
                "--scheduler needs Dask's distributed package; install "
                "bayes-intent[distributed] (pip install 'bayes-intent[distributed]')"
            ) from exc
        client = Client(scheduler)
        return client.get_executor(), client
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(workers) if workers > 1 else None
    return pool, pool


def _close(closing: Any) -> None:
    if hasattr(closing, "close"):  # a Dask client: disconnect, leave the cluster up
        closing.close()
    elif closing is not None:
        closing.shutdown()


def _write_json(path: Path, doc: dict[str, Any]) -> None:
    from bayes_intent._atomic import atomic_write
    from bayes_intent._json import to_json

    atomic_write(path, (json.dumps(to_json(doc, "results"), indent=2) + "\n").encode())


# ---------------------------------------------------------------------- train
def add_train(sub: Any) -> argparse.ArgumentParser:
    """Flags of ``train``."""
    p = sub.add_parser(
        "train",
        help="train a recognizer or the affordance network on a data set",
        description="Train a model on every recording of a data-set folder and save it.",
        epilog=_config_help()
        + "\n"
        + _examples(
            "bayes-intent train task data/peg --out models/peg",
            "bayes-intent train task data/peg --config task.toml --out models/peg",
            "bayes-intent train activity data/targeting --out models/activity",
            "bayes-intent train classifier data/gestures --out models/gestures",
            "bayes-intent train affordance data/affordances --out models/affordances",
        ),
        formatter_class=_RAW,
    )
    p.add_argument("kind", choices=KINDS, help="what to train")
    p.add_argument("data", metavar="DATA", help="data-set folder (from simulate)")
    p.add_argument("--config", help="TOML or JSON settings (see below)")
    p.add_argument("--out", required=True, help="model folder to write")
    p.add_argument("--overwrite", action="store_true", help=_OVERWRITE)
    _progress_flag(p)
    return p


def train(args: argparse.Namespace) -> int:
    """Run ``train``."""
    from bayes_intent.cli._pipeline import save_model

    data_folder(args.data)
    free_folder(args.out, args.overwrite)
    recordings, _ = _load_data(args.data)
    pipe = _pipeline(args.kind, args.config, recordings)
    from bayes_intent.cli._run import status

    try:
        with status(f"training a {args.kind} model", not args.no_progress):
            model = pipe.fit(recordings)
    except Exception as exc:
        _config_complaint(exc, pipe, args.config)
        raise
    info = {"data": str(Path(args.data).resolve()), "n_recordings": len(recordings)}
    save_model(model, pipe, Path(args.out), info)
    what = "the affordance network" if args.kind == "affordance" else f"a {args.kind} model"
    print(f"trained {what} on {len(recordings)} recordings; wrote {args.out}")
    return 0


# ---------------------------------------------------------------------- recognize
def add_recognize(sub: Any) -> argparse.ArgumentParser:
    """Flags of ``recognize``."""
    p = sub.add_parser(
        "recognize",
        help="run a trained model on every recording of a data set (or replay them live)",
        description=(
            "Recognize every recording of a data set with a model folder from train. Offline "
            "by default; --stream replays each recording chunk by chunk through the online "
            "layer and prints each decision as it is made (task models: a segment once it is "
            "final, the same segments as offline; activity and classifier models: the "
            "windowed label whenever it changes)."
        ),
        epilog=_examples(
            "bayes-intent recognize models/peg data/peg-test --out peg-test.json",
            "bayes-intent recognize models/peg data/peg-test --stream --chunk 10 --out live.json",
            "bayes-intent recognize models/gestures data/new --stream --window 40 --hop 5",
            "bayes-intent recognize models/peg data/peg-all --workers 2 --out all.json",
        ),
        formatter_class=_RAW,
    )
    p.add_argument("model", metavar="MODEL", help="model folder written by train")
    p.add_argument("data", metavar="DATA", help="data-set folder")
    p.add_argument("--out", help="JSON file for the results (default: print only)")
    p.add_argument("--stream", action="store_true", help="replay live through the online layer")
    p.add_argument("--chunk", type=int, default=10, help="samples per chunk with --stream")
    p.add_argument("--window", type=int, default=50, help="classifier window with --stream")
    p.add_argument("--hop", type=int, default=10, help="classifier hop with --stream")
    p.add_argument(
        "--max-delay",
        type=float,
        help="task models with --stream: commit every frame at most this many seconds late "
        "(default: when every surviving path agrees, so the segments equal the offline ones)",
    )
    _parallel_flags(p, "recordings")
    p.add_argument("--overwrite", action="store_true", help=_OVERWRITE)
    _progress_flag(p)
    return p


def recognize(args: argparse.Namespace) -> int:
    """Run ``recognize``."""
    from bayes_intent.cli import _run
    from bayes_intent.cli._pipeline import group_of as _group
    from bayes_intent.cli._pipeline import load_model

    if not Path(args.model).is_dir():
        raise UsageError(f"MODEL {args.model!r} is not a folder; give one written by train")
    data_folder(args.data)
    for flag in ("--chunk", "--window", "--hop", "--workers"):
        at_least(flag, getattr(args, flag[2:]), 1)
    if args.max_delay is not None:
        at_least("--max-delay", args.max_delay, 0)
    if args.out is not None:
        free_file(args.out, args.overwrite, "the JSON file")
    try:
        model, pipe, _ = load_model(args.model)
    except ConfigError as exc:
        raise UsageError(str(exc)) from exc
    if args.stream and pipe.kind == "affordance":
        raise UsageError(
            "--stream replays recordings through a recognizer; MODEL is an affordance network"
        )
    if args.stream and (args.workers > 1 or args.scheduler is not None):
        raise UsageError(
            "--stream replays one recording after another; drop --workers / --scheduler"
        )
    if args.scheduler is not None and args.workers > 1:
        raise UsageError("give --workers or --scheduler, not both")
    recordings, files = _load_data(args.data)
    if args.stream:
        outs = []
        for name, rec in zip(files, recordings, strict=True):
            print(f"{name}:")
            delay = None if args.max_delay is None else round(args.max_delay * rec.rate)
            outs.append(_run.stream(
                model, pipe, rec, args.chunk, args.window, args.hop,
                lambda line: print("  " + line), max_delay=delay,
            ))  # fmt: skip
    else:
        executor, closing = _executor(args.workers, args.scheduler)
        try:
            outs = _run.recognize_all(
                model, pipe, recordings, executor, not args.no_progress and executor is None
            )
        finally:
            _close(closing)
        for name, out in zip(files, outs, strict=True):
            shown = out.get("label", out.get("effect"))
            if shown is None:
                shown = " ".join(s[0] for s in out["segments"])
            print(f"{name}: {shown}")
    results = []
    for name, rec, out in zip(files, recordings, outs, strict=True):
        entry: dict[str, Any] = {"file": name}
        for key in ("user", "trial"):
            try:
                entry[key] = _group(rec, key)
            except ValueError:
                pass
        results.append({**entry, **out})
    if args.out is not None:
        doc = {"model": str(args.model), "kind": pipe.kind, "stream": bool(args.stream)}
        _write_json(Path(args.out), {**doc, "recordings": results})
        print(f"wrote {args.out}")
    return 0


# ---------------------------------------------------------------------- evaluate
def add_evaluate(sub: Any) -> argparse.ArgumentParser:
    """Flags of ``evaluate``."""
    p = sub.add_parser(
        "evaluate",
        help="cross-validate a model kind on a data set (leave one user or trial out)",
        description=(
            "Train a fresh model per fold with the config's settings and score the held-out "
            "recordings. leave-one-user-out: train on every other user, test on one. "
            "leave-one-trial-out (per user, as in the benchmarks): train on the user's other "
            "trials, test on one. Task and activity models are scored by sample and sequence "
            "accuracy and HTK's %%Corr / %%Acc; classifiers and the affordance network "
            "(the effect, given the action and the object) by accuracy."
        ),
        epilog=_config_help()
        + "\n"
        + _examples(
            "bayes-intent evaluate task data/peg --config task.toml",
            "bayes-intent evaluate task data/peg --protocol leave-one-trial-out --out loto.json",
            "bayes-intent evaluate affordance data/affordances --workers 2",
            "bayes-intent evaluate task data/peg --scheduler tcp://scheduler:8786",
        ),
        formatter_class=_RAW,
    )
    p.add_argument("kind", choices=KINDS, help="what to train in each fold")
    p.add_argument("data", metavar="DATA", help="data-set folder")
    p.add_argument("--config", help="TOML or JSON settings (see below)")
    p.add_argument(
        "--protocol", choices=("leave-one-user-out", "leave-one-trial-out"),
        default="leave-one-user-out", help="folds (default: %(default)s)",
    )  # fmt: skip
    _parallel_flags(p, "folds")
    p.add_argument("--out", help="JSON file for the per-fold results")
    p.add_argument("--overwrite", action="store_true", help=_OVERWRITE)
    _progress_flag(p)
    return p


def evaluate(args: argparse.Namespace) -> int:
    """Run ``evaluate``."""
    from bayes_intent.cli import _run

    data_folder(args.data)
    at_least("--workers", args.workers, 1)
    if args.out is not None:
        free_file(args.out, args.overwrite, "the JSON file")
    recordings, _ = _load_data(args.data)
    pipe = _pipeline(args.kind, args.config, recordings)
    try:
        _run.splits_for(args.protocol, recordings)
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    if args.scheduler is not None and args.workers > 1:
        raise UsageError("give --workers or --scheduler, not both")
    executor, closing = _executor(args.workers, args.scheduler)
    try:
        result = _run.evaluate(
            pipe, recordings, args.protocol, executor=executor,
            show_progress=not args.no_progress,
        )  # fmt: skip
    except Exception as exc:
        _config_complaint(exc, pipe, args.config)
        raise
    finally:
        _close(closing)
    print(f"{args.kind} model, {args.protocol}, {len(recordings)} recordings")
    for line in _run.table(result):
        print(line)
    if args.out is not None:
        _write_json(Path(args.out), result)
        print(f"wrote {args.out}")
    return 0


# ---------------------------------------------------------------------- decompose / posterior
def _rows_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", metavar="DATA", help="data-set folder")
    p.add_argument(
        "--features", choices=sorted(FEATURES), help="default: the scenario's usual ones"
    )
    p.add_argument("--label", help="only the runs of frames with this label (one unit)")
    p.add_argument("--stride", type=int, default=1, help="keep every N-th frame (default 1)")
    p.add_argument("--draws", type=int, default=1000, help="draws per chain")
    p.add_argument("--tune", type=int, default=500, help="tuning steps per chain")
    p.add_argument("--chains", type=int, default=4)
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    p.add_argument("--overwrite", action="store_true", help=_OVERWRITE)
    _progress_flag(p)


def _check_rows(args: argparse.Namespace) -> None:
    data_folder(args.data)
    for flag, low in (("--stride", 1), ("--draws", 1), ("--tune", 0), ("--chains", 1),
                      ("--seed", 0)):  # fmt: skip
        at_least(flag, getattr(args, flag[2:]), low)


def _sequences(args: argparse.Namespace) -> list[Any]:
    from bayes_intent.cli._pipeline import default_features, feature_sequences

    recordings, _ = _load_data(args.data)
    features = args.features or default_features(recordings)
    try:
        return feature_sequences(recordings, features, args.label, args.stride)
    except ValueError as exc:
        raise UsageError(str(exc)) from exc


def add_decompose(sub: Any) -> argparse.ArgumentParser:
    """Flags of ``decompose``."""
    p = sub.add_parser(
        "decompose",
        help="propose the states of a task with a Dirichlet-process mixture",
        description=(
            "Fit a Dirichlet-process Gaussian mixture to the feature rows of a data set (or "
            "of one label's runs) and propose an HMM from it. Writes decomposition.json (the "
            "number of states, its posterior and the proposed parameters), hmm.json (a "
            "GaussianHMM to refine with fit) and posterior.nc (the DP posterior, for report)."
        ),
        epilog=_examples(
            "bayes-intent decompose data/peg --label POSITION --stride 5 --out dp/position",
            "bayes-intent decompose data/teleop --label reach --method per-feature --out dp/reach",
            "bayes-intent report dp/position/posterior.nc --out dp/position/report.html",
        ),
        formatter_class=_RAW,
    )
    _rows_flags(p)
    p.add_argument("--covariance", choices=("diag", "full"), default="diag")
    p.add_argument(
        "--method",
        choices=("multivariate", "per-feature"),
        default="multivariate",
        help=(
            "multivariate: the large clusters of one DP over all features (separated "
            "poses); per-feature: the peaks of the most multimodal feature, one DP per "
            "feature, as the original study (smooth movements such as a reach); "
            "default: %(default)s"
        ),
    )
    p.add_argument("--out", required=True, help="folder to write")
    return p


def decompose(args: argparse.Namespace) -> int:
    """Run ``decompose``."""
    from bayes_intent.bayes import decompose_task
    from bayes_intent.reports import save_posterior

    _check_rows(args)
    free_folder(args.out, args.overwrite)
    from bayes_intent.cli._run import status

    seqs = _sequences(args)
    with status("sampling the Dirichlet-process mixture", not args.no_progress):
        dec = decompose_task(
            seqs,
            method=args.method,
            covariance_type=args.covariance,
            random_state=args.seed,
            draws=args.draws,
            tune=args.tune,
            chains=args.chains,
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dec.to_hmm().save(out / "hmm")
    save_posterior(dec.idata, out / "posterior.nc")
    _write_json(
        out / "decomposition.json",
        {
            "n_states": dec.n_states,
            "method": dec.method,
            # per-feature: which feature's peaks are the states, and every feature's count
            "feature": dec.feature,
            "peaks_per_feature": None if dec.peaks is None else dec.peaks.n_peaks.tolist(),
            "n_states_pmf": dec.n_states_pmf.tolist(),
            "covariance_type": dec.covariance_type,
            "startprob": dec.startprob.tolist(),
            "transmat": dec.transmat.tolist(),
            "means": dec.means.tolist(),
            "covars": dec.covars.tolist(),
            "label": args.label,
            "n_rows": int(sum(x.shape[0] for x in seqs)),
        },
    )
    best = int(dec.n_states_pmf.argmax())
    print(
        f"proposed {dec.n_states} states (posterior mode {best}, "
        f"p = {dec.n_states_pmf[best]:.2f}); wrote {out}"
    )
    return 0


def add_posterior(sub: Any) -> argparse.ArgumentParser:
    """Flags of ``posterior``."""
    p = sub.add_parser(
        "posterior",
        help="sample the Bayesian posterior of an HMM and save it (netCDF)",
        description=(
            "Build the Bayesian HMM of the feature rows of a data set (or of one label's "
            "runs: one unit), sample it with NUTS from EM starts and save the draws with "
            "their checksum. Prints the convergence verdict; `report` renders the file."
        ),
        epilog=_examples(
            "bayes-intent posterior data/peg --label INSERT --states 3 --stride 5 --out insert.nc",
            "bayes-intent report insert.nc --out insert.html",
        ),
        formatter_class=_RAW,
    )
    _rows_flags(p)
    p.add_argument("--states", type=int, required=True, help="hidden states of the HMM")
    p.add_argument("--topology", choices=("left-right", "ergodic", "linear"), default="left-right")
    p.add_argument("--sampler", choices=("auto", "nutpie", "pymc"), default="auto")
    p.add_argument("--out", required=True, help="netCDF file to write (.nc)")
    return p


def posterior(args: argparse.Namespace) -> int:
    """Run ``posterior``."""
    from bayes_intent import bayes
    from bayes_intent.reports import save_posterior

    _check_rows(args)
    at_least("--states", args.states, 1)
    free_file(args.out, args.overwrite, "the .nc file")
    seqs = _sequences(args)
    model = bayes.build_bayesian_hmm(seqs, args.states, topology=args.topology, priors="default")
    idata = bayes.sample_posterior(
        model,
        draws=args.draws,
        tune=args.tune,
        chains=args.chains,
        random_seed=args.seed,
        sampler=args.sampler,
        progressbar=not args.no_progress,
    )
    save_posterior(idata, args.out)
    verdict = bayes.convergence_report(idata)
    print(f"{'PASS' if verdict['passed'] else 'FAIL'}: wrote {args.out}")
    for reason in verdict["reasons"]:
        print(f"  {reason}")
    return 0


VERBS = {
    "train": (add_train, train),
    "recognize": (add_recognize, recognize),
    "evaluate": (add_evaluate, evaluate),
    "decompose": (add_decompose, decompose),
    "posterior": (add_posterior, posterior),
}
