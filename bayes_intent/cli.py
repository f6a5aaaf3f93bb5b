"""Command line: ``bayes-intent demo``, ``simulate SCENARIO`` and ``report POSTERIOR.nc``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

__all__ = ["main"]

# Scenario name -> (function in sim.datasets, {its argument: command-line option}).
_SCENARIOS = {
    "peg-in-hole": ("peg_in_hole", {"n_users": "users", "n_trials": "trials"}),
    "painting": ("painting", {"n_users": "users", "n_trials": "trials"}),
    "targeting": ("targeting", {"n_users": "users", "n_trials": "trials"}),
    "gestures": ("gestures", {"n_people": "users", "n_repetitions": "trials"}),
    "gesture-sequences": ("gesture_sequences", {"n_people": "users", "n_sequences": "trials"}),
    "teleop-reach": ("teleop_reach", {"n_operators": "users", "n_trials": "trials"}),
    "assembly": ("assembly", {"n_positive": "trials"}),
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bayes-intent", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="run the main job on built-in simulated data")
    demo.add_argument("--out", default="results/demo", help="output folder (default: %(default)s)")
    demo.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    demo.add_argument("--quiet", action="store_true", help="print nothing")
    sim = sub.add_parser("simulate", help="generate a simulated data set into a folder")
    sim.add_argument("scenario", choices=sorted(_SCENARIOS))
    sim.add_argument("--users", type=int, default=3, help="users, people or operators")
    sim.add_argument("--trials", type=int, default=2, help="trials (repetitions) per user")
    sim.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--out", required=True, help="data-set folder to write")
    rep = sub.add_parser("report", help="HTML diagnostic report of a saved posterior (netCDF)")
    rep.add_argument(
        "idata", help="posterior saved with reports.save_posterior (or idata.to_netcdf)"
    )
    rep.add_argument("--out", required=True, help="HTML file to write (figures beside it)")
    rep.add_argument("--sequence", type=int, default=0, help="sequence to show segmented")
    rep.add_argument("--rhat-max", type=float, default=1.01)
    rep.add_argument("--ess-min", type=float, default=400.0)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    args = _parser().parse_args(argv)
    if args.command == "demo":
        from bayes_intent.demo import run_demo

        run_demo(args.out, random_state=args.seed, quiet=args.quiet)
        return 0
    if args.command == "simulate":
        import importlib

        from bayes_intent.data import save_dataset

        datasets = importlib.import_module("sim.datasets")  # the library itself never imports sim
        func_name, arg_map = _SCENARIOS[args.scenario]
        kwargs = {name: getattr(args, attr) for name, attr in arg_map.items()}
        recordings = getattr(datasets, func_name)(
            seed=args.seed, progress=not args.no_progress, **kwargs
        )
        save_dataset(recordings, args.out)
        print(f"wrote {len(recordings)} recordings to {args.out}")
        return 0
    if args.command == "report":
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
    return 2  # pragma: no cover - argparse rejects unknown commands


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
