"""Checks shared by the public entry points: one place for every input message."""

from __future__ import annotations

import contextlib
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "check_random_state",
    "check_positive_int",
    "check_real",
    "check_sequences",
    "check_stochastic",
    "bounds_from_lengths",
]


def check_random_state(random_state: Any, name: str = "random_state") -> np.random.Generator:
    """Turn an int, SeedSequence, Generator or None into a `numpy.random.Generator`.

    Parameters
    ----------
    random_state : None, int, numpy.random.SeedSequence or numpy.random.Generator
        ``None`` draws fresh entropy; anything else gives reproducible results.
    name : str
        Argument name used in the error message.

    Returns
    -------
    numpy.random.Generator
    """
    if random_state is None or isinstance(random_state, np.random.SeedSequence):
        return np.random.default_rng(random_state)
    if isinstance(random_state, np.random.Generator):
        return random_state
    if isinstance(random_state, numbers.Integral) and not isinstance(random_state, bool):
        if int(random_state) < 0:
            raise ValueError(f"`{name}` must be a non-negative integer; got {random_state!r}")
        return np.random.default_rng(int(random_state))
    raise TypeError(
        f"`{name}` must be None, an int, a numpy SeedSequence or a numpy Generator; got "
        f"{type(random_state).__name__} {random_state!r}. The global numpy random state is never "
        "used: pass a seed for reproducible results"
    )


def check_positive_int(value: Any, name: str, minimum: int = 1) -> int:
    """Return ``value`` as an int, raising if it is not an integer ``>= minimum``.

    Parameters
    ----------
    value : object
        The value to check.
    name : str
        Argument name used in the error message.
    minimum : int
        Smallest accepted value.

    Returns
    -------
    int
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"`{name}` must be an integer >= {minimum}; got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"`{name}` must be an integer >= {minimum}; got {value!r}")
    return int(value)


def check_real(
    value: Any, name: str, *, minimum: float | None = None, positive: bool = False, remedy: str = ""
) -> float:
    """Return ``value`` as a float, raising if it is not a finite real number in range.

    Python ints and floats and every real NumPy scalar (``np.float32(1e-3)``,
    ``np.int64(2)``) are accepted; bools, strings, arrays and complex numbers are not.

    Parameters
    ----------
    value : object
        The value to check.
    name : str
        Argument name used in the error message.
    minimum : float, optional
        Smallest accepted value (inclusive).
    positive : bool
        Require ``value > 0``.
    remedy : str
        Appended to the message, e.g. ``"Use 1e-6 for almost no flooring"``.

    Returns
    -------
    float

    Examples
    --------
    >>> check_real(np.float32(0.5), "tol")
    0.5
    """
    requirement = "a positive finite number" if positive else "a finite number"
    if minimum is not None:
        requirement += f" >= {minimum}"
    number = np.nan
    if isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_):
        with contextlib.suppress(OverflowError):  # an int beyond the float range
            number = float(value)
    if not (
        np.isfinite(number)
        and (minimum is None or number >= minimum)
        and (not positive or number > 0)
    ):
        raise ValueError(
            f"`{name}` must be {requirement}; got {value!r}" + (f". {remedy}" if remedy else "")
        )
    return number


def bounds_from_lengths(lengths: np.ndarray) -> np.ndarray:
    """Cumulative offsets ``[0, l0, l0 + l1, ...]`` of shape (n_sequences + 1,), int64."""
    bounds = np.zeros(len(lengths) + 1, dtype=np.int64)
    np.cumsum(lengths, out=bounds[1:])
    return bounds


def _as_2d_float(X: Any, name: str) -> np.ndarray:
    try:
        arr = np.asarray(X)
    except Exception as exc:  # ragged nested lists and the like
        raise TypeError(f"`{name}` must be a numeric array; could not convert it: {exc}") from exc
    if arr.dtype.kind not in "biuf":
        raise TypeError(
            f"`{name}` must hold real numbers; got an array of dtype {arr.dtype}. Convert it "
            "with np.asarray(..., dtype=float)"
        )
    if arr.ndim == 1:
        raise ValueError(
            f"`{name}` must be 2-D of shape (n_samples, n_features); got a 1-D array of shape "
            f"{arr.shape}. Use X.reshape(-1, 1) for a single feature"
        )
    if arr.ndim != 2:
        raise ValueError(
            f"`{name}` must be 2-D of shape (n_samples, n_features); got shape {arr.shape}"
        )
    return np.ascontiguousarray(arr, dtype=np.float64)


def _is_list_of_sequences(X: Any) -> bool:
    """Whether a Python sequence `X` holds several sequences rather than the rows of one.

    Its first item decides: 2-D or more (an array of rows) makes `X` a list of sequences;
    a row of numbers (or a number) makes `X` itself one array, as scikit-learn and hmmlearn
    read ``X.tolist()``.
    """
    if not isinstance(X, Sequence) or isinstance(X, str) or len(X) == 0:
        return False
    first = X[0]
    if isinstance(first, np.ndarray):
        return first.ndim >= 2
    try:
        return np.ndim(first) >= 2
    except ValueError:  # a ragged item: report it as that sequence's problem
        return True


def _rows_as_2d_float(X: Any, name: str) -> np.ndarray:
    """`_as_2d_float`, saying how a Python list was read when it cannot be converted."""
    try:
        return _as_2d_float(X, name)
    except (TypeError, ValueError) as exc:
        if not isinstance(X, Sequence) or isinstance(X, str) or len(X) == 0:
            raise
        raise type(exc)(
            f"{str(exc).rstrip('.')}. A list whose first item is a row of numbers is read as "
            "the rows of one sequence; to pass several sequences make each a 2-D array "
            "(x.reshape(-1, 1) for one feature)"
        ) from exc


def _check_lengths(lengths: Any, n_rows: int, name: str) -> np.ndarray:
    """`lengths` as int64, each in ``[1, n_rows]`` and summing exactly to `n_rows`."""
    raw = np.asarray(lengths)
    if (
        raw.ndim != 1
        or raw.dtype.kind not in "iu"
        and not (raw.dtype.kind == "f" and np.all(np.isfinite(raw)) and np.all(np.mod(raw, 1) == 0))
    ):
        raise TypeError(f"`lengths` must be a 1-D sequence of integers; got {raw!r}")
    if raw.size == 0:
        raise ValueError("`lengths` must name at least one sequence; got an empty list")
    # compared in their own dtype before any cast, so huge values cannot wrap around
    if np.any(raw <= 0):
        bad = np.flatnonzero(raw <= 0)
        raise ValueError(
            f"`lengths` must be positive; entries {bad[:10].tolist()} are "
            f"{raw[bad][:10].tolist()}. Drop empty sequences before calling"
        )
    if np.any(raw > n_rows):
        bad = np.flatnonzero(raw > n_rows)
        raise ValueError(
            f"`lengths` must each be at most the number of rows of `{name}` ({n_rows}); "
            f"entries {bad[:10].tolist()} are {raw[bad][:10].tolist()}"
        )
    lens = raw.astype(np.int64)
    if lens.size > n_rows:
        raise ValueError(
            f"`lengths` must sum to the number of rows of `{name}` ({n_rows}); got "
            f"{lens.size} positive lengths, more than the rows"
        )
    # at most n_rows terms of at most n_rows each, so the int64 sum is below n_rows**2, which
    # fits in int64 up to 3e9 rows; beyond that Python ints cannot overflow
    total = int(lens.sum()) if n_rows < 3_000_000_000 else sum(int(v) for v in lens)
    if total != n_rows:
        raise ValueError(
            f"`lengths` must sum to the number of rows of `{name}` ({n_rows}); they sum to {total}"
        )
    return lens


def check_sequences(
    X: Any,
    lengths: Any = None,
    *,
    n_features: int | None = None,
    name: str = "X",
) -> tuple[np.ndarray, np.ndarray]:
    """Validate observations given as ``(X, lengths)`` or as a list of arrays.

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features) or list of such arrays
        Observations; several sequences are concatenated along the first axis. A list
        (or tuple) is read by its first item: if that is 2-D (an array or a list of rows),
        `X` is a list of sequences, each 2-D with at least one row; if it is a row of
        numbers, `X` is one sequence given row by row (``X.tolist()``), as scikit-learn
        and hmmlearn read it. So a list of 1-D arrays of equal length is one sequence
        with that many features; reshape each to (-1, 1) for several univariate ones.
    lengths : array-like of int, optional
        Length of each sequence in ``X``: each positive, summing to ``n_samples``.
        ``None`` means one sequence (or, for a list of sequences, the lengths of its
        items; then `lengths` must be None).
    n_features : int, optional
        Expected number of features (for an already fitted model).
    name : str
        Argument name used in messages.

    Returns
    -------
    X : ndarray of shape (n_samples, n_features), float64, C-contiguous
    bounds : ndarray of shape (n_sequences + 1,), int64
        Cumulative sequence offsets: ``bounds[0] = 0``, strictly increasing,
        ``bounds[-1] = n_samples``.

    Examples
    --------
    >>> import numpy as np
    >>> X, bounds = check_sequences([np.zeros((3, 2)), np.ones((2, 2))])
    >>> X.shape, bounds.tolist()
    ((5, 2), [0, 3, 5])
    >>> check_sequences([[0.0, 1.0], [2.0, 3.0]])[1].tolist()  # rows of one sequence
    [0, 2]
    """
    if _is_list_of_sequences(X):
        if lengths is not None:
            raise ValueError(
                f"`lengths` must be None when `{name}` is a list of sequences (their lengths "
                "are taken from the list); got both"
            )
        parts = [_as_2d_float(x, f"{name}[{i}]") for i, x in enumerate(X)]
        for i, p in enumerate(parts):
            if p.shape[0] == 0:
                raise ValueError(
                    f"`{name}[{i}]` must contain at least one sample; got shape {p.shape}. "
                    "Drop empty sequences before calling"
                )
        widths = {p.shape[1] for p in parts}
        if len(widths) > 1:
            raise ValueError(
                f"every sequence in `{name}` must have the same number of features; got "
                f"{sorted(widths)}"
            )
        lens = np.array([p.shape[0] for p in parts], dtype=np.int64)
        arr = np.concatenate(parts, axis=0)
    else:
        arr = _rows_as_2d_float(X, name)
        if arr.shape[0] == 0:
            raise ValueError(f"`{name}` must contain at least one sample; got shape {arr.shape}")
        lens = (
            np.array([arr.shape[0]], dtype=np.int64)
            if lengths is None
            else _check_lengths(lengths, arr.shape[0], name)
        )
    if arr.shape[1] == 0:
        raise ValueError(f"`{name}` must have at least one feature; got shape {arr.shape}")
    # a finite sum proves every entry finite (NaN and inf propagate) at a fraction of the
    # cost of the elementwise test, which runs only if the sum is not finite
    if not np.isfinite(arr.sum()) and not np.all(np.isfinite(arr)):
        bad_rows = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        raise ValueError(
            f"`{name}` contains NaN or infinite values in {bad_rows.size} rows (first at row "
            f"{int(bad_rows[0])}); remove or interpolate them first"
        )
    if n_features is not None and arr.shape[1] != n_features:
        raise ValueError(
            f"`{name}` has {arr.shape[1]} features but the model was fitted with {n_features}"
        )
    return arr, bounds_from_lengths(lens)


def check_stochastic(
    value: Any, name: str, shape: tuple[int, ...], atol: float = 1e-8
) -> np.ndarray:
    """Check that ``value`` is a probability vector / row-stochastic matrix of ``shape``.

    Parameters
    ----------
    value : array-like
        Probabilities; the last axis must sum to one.
    name : str
        Argument name used in messages.
    shape : tuple of int
        Expected shape.
    atol : float
        Tolerance on the row sums.

    Returns
    -------
    ndarray of float64
    """
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"`{name}` must be a numeric array; got dtype {arr.dtype}")
    arr = np.array(arr, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"`{name}` must have shape {shape}; got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"`{name}` must hold finite non-negative probabilities; got {arr!r}")
    sums = arr.sum(axis=-1)
    bad = np.abs(sums - 1.0) > atol
    if np.any(bad):
        where = np.flatnonzero(np.atleast_1d(bad))
        raise ValueError(
            f"`{name}` must be stochastic (each row sums to 1); row(s) {where.tolist()} sum to "
            f"{np.atleast_1d(sums)[where].tolist()}. Normalize it, e.g. p / p.sum(axis=-1, "
            "keepdims=True)"
        )
    return arr
