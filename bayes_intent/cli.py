"""Command line: ``bayes-intent demo``, ``simulate SCENARIO`` and ``report POSTERIOR.nc``.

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
from typing import NoReturn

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
        },
    ),
    "assembly": ("assembly", {"n_positive": ("--trials", "correctly performed assemblies")}),
}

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


class _UsageError(Exception):
    """A bad command-line argument found after parsing (reported like argparse's own)."""


class _Parser(argparse.ArgumentParser):
    """Argparse with one-line errors: ``PROG: error: MESSAGE`` and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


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


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _scenario_help() -> str:
    lines = ["what --users and --trials count in each scenario:"]
    for name in sorted(_SCENARIOS):
        meaning = {flag: what for flag, what in _SCENARIOS[name][1].values()}
        users = meaning.get("--users", "not used")
        trials = meaning.get("--trials", "not used")
        lines.append(f"  {name:<18} --users: {users}; --trials: {trials}")
    return "\n".join(lines)


def _parser() -> tuple[_Parser, dict[str, _Parser]]:
    parser = _Parser(prog="bayes-intent", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback when an error occurs"
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    overwrite = "replace what is there instead of refusing a non-empty output"
    demo = sub.add_parser("demo", help="run the main job on built-in simulated data")
    demo.add_argument("--out", default="results/demo", help="output folder (default: %(default)s)")
    demo.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    demo.add_argument("--quiet", action="store_true", help="print nothing")
    demo.add_argument("--overwrite", action="store_true", help=overwrite)
    sim = sub.add_parser(
        "simulate",
        help="generate a simulated data set into a folder",
        epilog=_scenario_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sim.add_argument("scenario", choices=sorted(_SCENARIOS))
    sim.add_argument("--users", type=int, default=3, help="people in the scenario (see below)")
    sim.add_argument("--trials", type=int, default=2, help="recordings per person (see below)")
    sim.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    sim.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    sim.add_argument("--out", required=True, help="data-set folder to write")
    sim.add_argument("--overwrite", action="store_true", help=overwrite)
    rep = sub.add_parser("report", help="HTML diagnostic report of a saved posterior (netCDF)")
    rep.add_argument(
        "idata", help="posterior saved with reports.save_posterior (or idata.to_netcdf)"
    )
    rep.add_argument("--out", required=True, help="HTML file to write (figures beside it)")
    rep.add_argument("--sequence", type=int, default=0, help="sequence to show segmented")
    rep.add_argument("--rhat-max", type=float, default=1.01)
    rep.add_argument("--ess-min", type=float, default=400.0)
    rep.add_argument("--overwrite", action="store_true", help=overwrite)
    for p in (demo, sim, rep):  # `--debug` is accepted after the command as well
        p.add_argument(
            "--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS
        )
    return parser, {"demo": demo, "simulate": sim, "report": rep}


# ---------------------------------------------------------------------- checks before any work
def _at_least(flag: str, value: float, minimum: float) -> None:
    if not value >= minimum:  # also refuses NaN
        raise _UsageError(f"{flag} must be >= {minimum:g}; got {value:g}")


def _free_folder(path: str, overwrite: bool) -> None:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise _UsageError(f"--out {path!r} is a file, not a folder; choose another --out")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise _UsageError(
            f"--out {path!r} already exists and is not empty; pass --overwrite to write into "
            "it anyway, or choose another --out"
        )


def _free_file(path: str, overwrite: bool) -> None:
    out = Path(path)
    if out.is_dir():
        raise _UsageError(f"--out {path!r} is a folder; give the HTML file to write")
    if out.exists() and not overwrite:
        raise _UsageError(
            f"--out {path!r} already exists; pass --overwrite to replace it, or choose "
            "another --out"
        )


def _check(args: argparse.Namespace) -> None:
    if args.command in ("demo", "simulate"):
        _at_least("--seed", args.seed, 0)
        _free_folder(args.out, args.overwrite)
    if args.command == "simulate":
        flags = {flag for flag, _ in _SCENARIOS[args.scenario][1].values()}
        for flag in ("--users", "--trials"):
            if flag in flags:
                _at_least(flag, getattr(args, flag[2:]), 1)
    if args.command == "report":
        if not Path(args.idata).is_file():
            raise _UsageError(f"IDATA {args.idata!r} is not a file; give a saved posterior (.nc)")
        _at_least("--sequence", args.sequence, 0)
        _at_least("--rhat-max", args.rhat_max, 1)
        _at_least("--ess-min", args.ess_min, 0)
        _free_file(args.out, args.overwrite)


# ---------------------------------------------------------------------- the commands
def _demo(args: argparse.Namespace) -> int:
    from bayes_intent.demo import run_demo

    run_demo(args.out, random_state=args.seed, quiet=args.quiet)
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
    except _UsageError as exc:
        sub.error(str(exc))
    except Exception as exc:
        if getattr(args, "debug", False):
            raise
        message, names_argument = _in_flag_names(str(exc), scenario)
        if names_argument and isinstance(exc, ValueError | TypeError):
            sub.error(_one_line(message))
        if not isinstance(exc, ValueError | TypeError | OSError):
            message = f"{type(exc).__name__}: {message}"
        print(
            f"{sub.prog}: error: {_one_line(message)} (run with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
