"""Command line: one verb per step of the pipeline.

``simulate`` (a data-set folder of DART recordings), ``train`` (a recognizer or the
affordance network from a data set and a config), ``recognize`` (offline, or ``--stream``
for live replay), ``evaluate`` (leave-one-user-out / leave-one-trial-out tables),
``decompose`` (DP-mixture states of a task), ``posterior`` (sample and save a Bayesian HMM),
``report`` (HTML diagnostics of a saved posterior) and ``demo`` (the main job).

Exit codes: 0 success (``report``: the posterior passed), 1 a runtime error (or a failed
report), 2 a usage error. Errors are one line on stderr naming the command-line flag; the
global ``--debug`` flag shows the full traceback instead.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from bayes_intent.cli._common import (
    Parser,
    UsageError,
    at_least,
    free_file,
    free_folder,
    one_line,
)
from bayes_intent.cli._verbs import VERBS

__all__ = ["main"]

# Scenario name -> (function in sim.datasets, {its argument: (command-line flag, what the
# flag counts in this scenario)}). The one place that ties API arguments to flags. A scenario
# whose function takes ``random_state`` gets ``--seed`` as that; one that returns
# ``(recordings, table)`` (affordances) also writes the table as ``trials.csv`` in the folder.
_SCENARIOS: dict[str, tuple[str, dict[str, tuple[str, str]]]] = {
    "peg-in-hole": (
        "peg_in_hole",
        {"n_users": ("--users", "simulated users"), "n_trials": ("--trials", "trials per user")},
    ),
    "painting": (
        "painting",
        {"n_users": ("--users", "simulated users"), "n_trials": ("--trials", "trials per user")},
    ),
    "targeting": (
        "targeting",
        {"n_users": ("--users", "simulated users"), "n_trials": ("--trials", "trials per user")},
    ),
    "gestures": (
        "gestures",
        {
            "n_people": ("--users", "people"),
            "n_repetitions": ("--trials", "repetitions of the whole gesture design per person"),
        },
    ),
    "gesture-sequences": (
        "gesture_sequences",
        {
            "n_people": ("--users", "people"),
            "n_sequences": ("--trials", "gesture sequences per person and scene"),
        },
    ),
    "affordances": (
        "affordances",
        {
            "n_people": ("--users", "people"),
            "n_trials": ("--trials", "trials per person, each one action on one new object"),
        },
    ),
    "teleop-reach": (
        "teleop_reach",
        {
            "n_operators": ("--users", "tele-operators"),
            "n_trials": ("--trials", "reaching trials per operator and day"),
            "n_days": ("--days", "sessions per operator, on different days"),
        },
    ),
    "assembly": ("assembly", {"n_positive": ("--trials", "correctly performed assemblies")}),
}

# Flags every scenario has; the others (--days) belong to one scenario.
_SHARED_FLAGS = ("--users", "--trials")

# API argument -> flag, for the arguments every command shares (scenarios add theirs).
_COMMON_FLAGS = {
    "seed": "--seed",
    "random_state": "--seed",
    "progress": "--no-progress",
    "folder": "--out",
    "out": "--out",
    "overwrite": "--overwrite",
    "sequence": "--sequence",
    "rhat_max": "--rhat-max",
    "ess_min": "--ess-min",
    "idata": "IDATA",
}


def _flag_map(scenario: str | None) -> dict[str, str]:
    flags = dict(_COMMON_FLAGS)
    if scenario in _SCENARIOS:
        flags.update({arg: flag for arg, (flag, _) in _SCENARIOS[scenario][1].items()})
    return flags


def _in_flag_names(message: str, scenario: str | None) -> tuple[str, bool]:
    """``message`` with backquoted API argument names replaced by their flags.

    Returns the new message and whether it starts by naming an argument (then it is a
    complaint about that argument: a usage error).
    """
    flags = _flag_map(scenario)

    def swap(match: re.Match[str]) -> str:
        return flags.get(match.group(1), match.group(0))

    stripped = message.lstrip()
    first = re.match(r"`(\w+)`", stripped)
    names_argument = bool(first and first.group(1) in flags)
    message = re.sub(r"`(\w+)`", swap, message)
    message = message.replace("overwrite=True", "--overwrite")
    return message, names_argument


def _scenario_help() -> str:
    lines = ["what --users and --trials (and a scenario's own flags) count in each scenario:"]
    for name in sorted(_SCENARIOS):
        meaning = {flag: what for flag, what in _SCENARIOS[name][1].values()}
        users = meaning.get("--users", "not used")
        trials = meaning.get("--trials", "not used")
        extra = "".join(f"; {f}: {w}" for f, w in meaning.items() if f not in _SHARED_FLAGS)
        lines.append(f"  {name:<18} --users: {users}; --trials: {trials}{extra}")
    return "\n".join(lines)


def _examples(*lines: str) -> str:
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)


def _parser() -> tuple[Parser, dict[str, argparse.ArgumentParser]]:
    parser = Parser(
        prog="bayes-intent",
        description=(
            "One verb per step of the pipeline: simulate a data set, train a model, "
            "recognize (offline or live), evaluate (leave one user or trial out), decompose "
            "a task, sample a posterior, report on it; demo runs the main job."
        ),
        epilog="run `bayes-intent VERB --help` for a verb's flags and examples",
    )
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback when an error occurs"
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    overwrite = "replace what is there instead of refusing a non-empty output"
    raw = argparse.RawDescriptionHelpFormatter
    sim = sub.add_parser(
        "simulate",
        help="generate a simulated data set into a folder",
        description="Simulate recordings of a scenario (DART) into a data-set folder.",
        epilog=_scenario_help()
        + "\n\n"
        + _examples(
            "bayes-intent simulate peg-in-hole --users 5 --trials 10 --out data/peg",
            "bayes-intent simulate affordances --users 2 --trials 18 --out data/aff",
            "bayes-intent simulate assembly --trials 20 --seed 3 --out data/assembly",
        ),
        formatter_class=raw,
    )
    sim.add_argument("scenario", choices=sorted(_SCENARIOS))
    sim.add_argument("--users", type=int, default=3, help="people in the scenario (see below)")
    sim.add_argument("--trials", type=int, default=2, help="recordings per person (see below)")
    sim.add_argument("--days", type=int, default=2, help="teleop-reach: sessions per operator")
    sim.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    sim.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    sim.add_argument("--out", required=True, help="data-set folder to write")
    sim.add_argument("--overwrite", action="store_true", help=overwrite)
    parsers: dict[str, argparse.ArgumentParser] = {"simulate": sim}
    for name, (add, _) in VERBS.items():
        parsers[name] = add(sub)
    rep = sub.add_parser(
        "report",
        help="HTML diagnostic report of a saved posterior (netCDF)",
        description="Write the HTML diagnostic report of a saved posterior; exit 1 if it fails.",
        epilog=_examples(
            "bayes-intent report insert.nc --out insert.html",
            "bayes-intent report dp/position/posterior.nc --out dp.html --ess-min 200",
        ),
        formatter_class=raw,
    )
    rep.add_argument(
        "idata", help="posterior saved with reports.save_posterior (or idata.to_netcdf)"
    )
    rep.add_argument("--out", required=True, help="HTML file to write (figures beside it)")
    rep.add_argument("--sequence", type=int, default=0, help="sequence to show segmented")
    rep.add_argument("--rhat-max", type=float, default=1.01)
    rep.add_argument("--ess-min", type=float, default=400.0)
    rep.add_argument("--overwrite", action="store_true", help=overwrite)
    demo = sub.add_parser(
        "demo",
        help="run the main job on built-in simulated data",
        description=(
            "The whole package on simulated data: simulate (DART) peg-in-hole, targeting, "
            "tele-operation and table scenes; train the task language; evaluate it leaving "
            "one user out; decompose a unit with a Dirichlet process; sample a unit's "
            "Bayesian posterior and report on it; replay held-out recordings live "
            "(segmentation, activities, the tele-operation alarm); anticipate a gesture's "
            "effect. Writes index.html (self-contained), results.json and models/ into "
            "--out; simulated data are cached (--cache) so a second run does not simulate."
        ),
        epilog=_examples(
            "bayes-intent demo                      # results/demo/index.html",
            "bayes-intent demo --quick --out /tmp/demo --overwrite",
            "bayes-intent demo --workers 2 --no-progress",
        ),
        formatter_class=raw,
    )
    demo.add_argument("--out", default="results/demo", help="output folder (default: %(default)s)")
    demo.add_argument("--quick", action="store_true", help="smaller sizes: about a minute")
    demo.add_argument("--cache", help="folder of cached simulated data (default: OUT/cache)")
    demo.add_argument(
        "--workers", type=int, default=1, help="simulate and fit folds in this many processes"
    )
    demo.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    demo.add_argument("--no-progress", action="store_true", help="hide the progress display")
    demo.add_argument("--quiet", action="store_true", help="print nothing")
    demo.add_argument("--overwrite", action="store_true", help=overwrite)
    parsers.update({"report": rep, "demo": demo})
    for p in parsers.values():  # `--debug` is accepted after the command as well
        p.add_argument(
            "--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS
        )
    return parser, parsers


# ---------------------------------------------------------------------- checks before any work
def _check(args: argparse.Namespace) -> None:
    if args.command in ("demo", "simulate"):
        at_least("--seed", args.seed, 0)
        free_folder(args.out, args.overwrite)
    if args.command == "demo":
        at_least("--workers", args.workers, 1)
        if args.cache is not None and Path(args.cache).exists() and not Path(args.cache).is_dir():
            raise UsageError(f"--cache {args.cache!r} is a file, not a folder; choose another")
    if args.command == "simulate":
        flags = {flag for flag, _ in _SCENARIOS[args.scenario][1].values()}
        for flag in ("--users", "--trials", "--days"):
            if flag in flags:
                at_least(flag, getattr(args, flag[2:]), 1)
    if args.command == "report":
        if not Path(args.idata).is_file():
            raise UsageError(f"IDATA {args.idata!r} is not a file; give a saved posterior (.nc)")
        at_least("--sequence", args.sequence, 0)
        at_least("--rhat-max", args.rhat_max, 1)
        at_least("--ess-min", args.ess_min, 0)
        free_file(args.out, args.overwrite)


# ---------------------------------------------------------------------- the commands
def _demo(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from bayes_intent.demo import run_demo

    pool = ProcessPoolExecutor(args.workers) if args.workers > 1 else None
    try:
        run_demo(
            args.out,
            quick=args.quick,
            random_state=args.seed,
            progress=not args.no_progress,
            quiet=args.quiet,
            cache_dir=args.cache,
            executor=pool,
        )
    finally:
        if pool is not None:
            pool.shutdown()
    return 0


def _simulate(args: argparse.Namespace) -> int:
    import importlib
    import inspect

    from bayes_intent.data import save_dataset

    datasets = importlib.import_module("sim.datasets")  # the library itself never imports sim
    func_name, arg_map = _SCENARIOS[args.scenario]
    kwargs = {name: getattr(args, flag[2:]) for name, (flag, _) in arg_map.items()}
    func = getattr(datasets, func_name)
    seed_arg = "random_state" if "random_state" in inspect.signature(func).parameters else "seed"
    kwargs[seed_arg] = args.seed
    result = func(progress=not args.no_progress, **kwargs)
    table = None
    if isinstance(result, tuple):  # (recordings, table of trials)
        result, table = result
    save_dataset(result, args.out, overwrite=args.overwrite)
    if table is not None:
        table.to_csv(Path(args.out) / "trials.csv")
    print(f"wrote {len(result)} recordings to {args.out}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from bayes_intent.reports import posterior_report

    report = posterior_report(
        args.idata,
        args.out,
        sequence=args.sequence,
        rhat_max=args.rhat_max,
        ess_min=args.ess_min,
    )
    print(f"{'PASS' if report.passed else 'FAIL'}: {report.html}")
    for reason in report.reasons:
        print(f"  {reason}")
    return 0 if report.passed else 1


_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "demo": _demo,
    "simulate": _simulate,
    "report": _report,
    **{name: run for name, (_, run) in VERBS.items()},
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        0 on success, 1 on a runtime error or a failed report. Usage errors exit with 2
        (`SystemExit`), as argparse does.

    Examples
    --------
    >>> main(["simulate", "gestures", "--users", "0", "--out", "data"])  # doctest: +SKIP
    bayes-intent simulate: error: --users must be >= 1; got 0
    """
    parser, commands = _parser()
    args = parser.parse_args(argv)
    sub = commands[args.command]
    scenario = getattr(args, "scenario", None)
    try:
        _check(args)
        return _COMMANDS[args.command](args)
    except UsageError as exc:
        sub.error(str(exc))
    except Exception as exc:
        if getattr(args, "debug", False):
            raise
        message, names_argument = _in_flag_names(str(exc), scenario)
        if names_argument and isinstance(exc, ValueError | TypeError):
            sub.error(one_line(message))
        if not isinstance(exc, ValueError | TypeError | OSError):
            message = f"{type(exc).__name__}: {message}"
        print(
            f"{sub.prog}: error: {one_line(message)} (run with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
