"""Discrete observation tables: columns of labels to integer state codes (-1 = missing)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["MISSING", "as_columns", "check_label", "encode", "infer_states", "is_missing"]

#: Code of a missing entry.
MISSING = -1


def is_missing(value: Any) -> bool:
    """Whether ``value`` marks a missing entry (None, NaN, pandas NA/NaT)."""
    if value is None:
        return True
    if isinstance(value, float | np.floating):
        return bool(math.isnan(value))
    try:
        return bool(pd.isna(value))
    except (TypeError, ValueError):
        return False


def check_label(value: Any, name: str) -> str | int | bool:
    """Return a state label as a plain JSON-able value (str, int or bool).

    Integral floats become ints (a pandas column of integer codes with a missing entry has a
    float dtype), numpy scalars become Python scalars.
    """
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool | str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, float) and value.is_integer():
        return int(value)
    raise TypeError(
        f"`{name}` must be a str, int or bool state label; got {type(value).__name__} "
        f"{value!r}. Bin continuous values into labelled states first"
    )


def as_columns(data: Any, name: str = "data") -> dict[str, np.ndarray]:
    """Columns of a DataFrame or a mapping of name to sequence, as object arrays.

    Parameters
    ----------
    data : pandas.DataFrame or mapping of str to sequence
        One column per variable, all of the same length (at least one row).
    name : str
        Argument name used in messages.

    Returns
    -------
    dict of str to ndarray of shape (n_rows,), dtype object
    """
    if isinstance(data, pd.DataFrame):
        items = [(c, data[c].to_numpy(dtype=object)) for c in data.columns]
    elif isinstance(data, Mapping):
        items = []
        for c, col in data.items():
            if isinstance(col, str | bytes) or not isinstance(col, Sequence | np.ndarray):
                raise TypeError(
                    f"`{name}[{c!r}]` must be a sequence of state labels; got "
                    f"{type(col).__name__} {col!r}"
                )
            arr = np.empty(len(col), dtype=object)
            arr[:] = list(col)
            items.append((c, arr))
    else:
        raise TypeError(
            f"`{name}` must be a pandas DataFrame or a mapping of column name to sequence; got "
            f"{type(data).__name__}"
        )
    if not items:
        raise ValueError(f"`{name}` must have at least one column; got none")
    for c, _ in items:
        if not isinstance(c, str):
            raise TypeError(f"`{name}` column names must be strings; got {c!r}")
    lengths = {c: len(col) for c, col in items}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"every column of `{name}` must have the same length; got {lengths}")
    if next(iter(lengths.values())) == 0:
        raise ValueError(f"`{name}` must have at least one row; got none")
    return dict(items)


def infer_states(column: np.ndarray, name: str) -> list[Any]:
    """Sorted distinct non-missing labels of a column (order of appearance if unsortable)."""
    labels: dict[Any, None] = {}
    for v in column:
        if not is_missing(v):
            labels.setdefault(check_label(v, f"{name} label"), None)
    if not labels:
        raise ValueError(
            f"column {name!r} has no observed values, so its states cannot be inferred; "
            "declare them with `states={...}`"
        )
    out = list(labels)
    try:
        return sorted(out)
    except TypeError:
        return out


def encode(column: np.ndarray, states: Sequence[Any], name: str) -> np.ndarray:
    """State codes of a column of labels; missing entries become `MISSING`.

    Parameters
    ----------
    column : ndarray of shape (n_rows,)
        Labels (or None / NaN for missing).
    states : sequence
        The variable's state labels.
    name : str
        Variable name used in messages.

    Returns
    -------
    ndarray of shape (n_rows,), int64
    """
    lookup = {s: k for k, s in enumerate(states)}
    codes = np.empty(len(column), dtype=np.int64)
    for i, v in enumerate(column):
        if is_missing(v):
            codes[i] = MISSING
            continue
        try:
            codes[i] = lookup[v]
        except (KeyError, TypeError):
            raise ValueError(
                f"column {name!r} has the unknown state {v!r} (first at row {i}); the known "
                f"states of {name!r} are {list(states)}. Declare it with `states={{...}}` or fix "
                "the data"
            ) from None
    return codes
