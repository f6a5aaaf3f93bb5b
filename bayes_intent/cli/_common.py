"""Pieces every command shares: one-line usage errors and the checks made before any work."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import NoReturn

__all__ = ["Parser", "UsageError", "at_least", "free_file", "free_folder", "one_line"]


class UsageError(Exception):
    """A bad command-line argument found after parsing (reported like argparse's own)."""


class Parser(argparse.ArgumentParser):
    """Argparse with one-line errors: ``PROG: error: MESSAGE`` and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)}\n")


def one_line(text: str) -> str:
    """``text`` with every run of white space (newlines too) made one space."""
    return " ".join(text.split())


def at_least(flag: str, value: float, minimum: float) -> None:
    """Refuse ``value`` below ``minimum`` (and NaN) for ``flag``."""
    if not value >= minimum:  # also refuses NaN
        raise UsageError(f"{flag} must be >= {minimum:g}; got {value:g}")


def free_folder(path: str, overwrite: bool, flag: str = "--out") -> None:
    """Refuse a file, or a non-empty folder unless ``overwrite``."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{flag} {path!r} is a file, not a folder; choose another {flag}")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise UsageError(
            f"{flag} {path!r} already exists and is not empty; pass --overwrite to write into "
            f"it anyway, or choose another {flag}"
        )


def free_file(path: str, overwrite: bool, what: str = "the HTML file") -> None:
    """Refuse a folder, or an existing file unless ``overwrite``."""
    out = Path(path)
    if out.is_dir():
        raise UsageError(f"--out {path!r} is a folder; give {what} to write")
    if out.exists() and not overwrite:
        raise UsageError(
            f"--out {path!r} already exists; pass --overwrite to replace it, or choose "
            "another --out"
        )


def data_folder(path: str, flag: str = "DATA") -> None:
    """Refuse a path that is not a data-set folder (one with a manifest)."""
    from bayes_intent.data.dataset import MANIFEST

    p = Path(path)
    if not p.is_dir():
        raise UsageError(f"{flag} {path!r} is not a folder; give a data set written by simulate")
    if not (p / MANIFEST).is_file():
        raise UsageError(
            f"{flag} {path!r} has no {MANIFEST}; give a data set written by `bayes-intent simulate`"
        )
