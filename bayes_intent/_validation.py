"""Checks shared by the public entry points: one place for every input message."""

from __future__ import annotations

import numbers
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "UNSET",
    "check_random_state",
    "renamed_argument",
    "check_positive_int",
    "COVARIANCE_TYPES",
    "check_covariance_type",
    "check_sequences",
    "split_recordings",
    "split_sequences",
    "split_frame_labels",
    "check_stochastic",
    "bounds_from_lengths",
    "as_real_array",
    "check_finite_float",
    "check_positive_float",
    "check_probability",
    "check_positive_array",
    "check_scale",
    "SCALE_LIMITS",
]

COVARIANCE_TYPES = ("diag", "full")
"""Gaussian covariance shapes every estimator and builder accepts."""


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


class _Unset:
    def __repr__(self) -> str:
        return "<unset>"


UNSET: Any = _Unset()
"""Default of a deprecated keyword: not given."""


def renamed_argument(
    new_value: Any, old_value: Any, old: str, new: str, func: str, stacklevel: int = 3
) -> Any:
    """The value in force when keyword ``old`` of ``func`` was renamed ``new``.

    The old keyword still works (it wins over the new one) but warns `FutureWarning`.

    Parameters
    ----------
    new_value : object
        The value of the new keyword.
    old_value : object
        The value of the old keyword, `UNSET` when not given.
    old, new, func : str
        The keywords' and the function's names, for the warning.
    stacklevel : int, default 3
        Of the warning: 3 points at the caller of the function that calls this one.

    Returns
    -------
    object
    """
    if old_value is UNSET:
        return new_value
    warnings.warn(
        f"`{old}` of {func} is renamed `{new}` (the name the whole package uses); pass "
        f"{new}={old_value!r}. `{old}=` will stop working in a later version",
        FutureWarning,
        stacklevel=stacklevel,
    )
    return old_value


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


def bounds_from_lengths(lengths: np.ndarray) -> np.ndarray:
    """Cumulative offsets ``[0, l0, l0 + l1, ...]`` of shape (n_sequences + 1,), int64."""
    bounds = np.zeros(len(lengths) + 1, dtype=np.int64)
    np.cumsum(lengths, out=bounds[1:])
    return bounds


def as_real_array(X: Any, name: str) -> np.ndarray:
    """``X`` as an array of real numbers (any shape), or a TypeError naming `name`.

    Parameters
    ----------
    X : array-like
        Numbers (bools and integers included).
    name : str
        Argument name used in messages.

    Returns
    -------
    ndarray
        ``np.asarray(X)``, not yet converted to float64.

    Examples
    --------
    >>> as_real_array([[1, 2], [3, 4]], "X").shape
    (2, 2)
    """
    try:
        arr = np.asarray(X)
    except Exception as exc:  # ragged nested lists and the like
        raise TypeError(f"`{name}` must be a numeric array; could not convert it: {exc}") from exc
    if arr.dtype.kind not in "biuf":
        raise TypeError(
            f"`{name}` must hold real numbers; got an array of dtype {arr.dtype}. Convert it "
            "with np.asarray(..., dtype=float)"
        )
    return arr


def _as_2d_float(X: Any, name: str) -> np.ndarray:
    arr = as_real_array(X, name)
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


def split_sequences(
    X: Any,
    lengths: Any = None,
    *,
    n_features: int | None = None,
    name: str = "X",
) -> tuple[list[np.ndarray], bool]:
    """Validate sequences given as ``(X, lengths)`` or as a list, and return them one by one.

    The input forms of `check_sequences`, for callers that work recording by recording
    (recognizers, classifiers).

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features) or list of such arrays
    lengths : array-like of int, optional
        Length of each sequence in a concatenated `X` (None: one sequence).
    n_features : int, optional
        Expected number of features.
    name : str
        Argument name used in messages.

    Returns
    -------
    sequences : list of ndarray of shape (n_samples_i, n_features), float64
    single : bool
        True when `X` was one sequence given without `lengths`: a recognizer then returns
        one result rather than a list of them.

    Examples
    --------
    >>> import numpy as np
    >>> seqs, single = split_sequences(np.zeros((5, 2)), [3, 2])
    >>> [s.shape for s in seqs], single
    ([(3, 2), (2, 2)], False)
    >>> split_sequences(np.zeros((4, 1)))[1]
    True
    """
    single = lengths is None and not _is_list_of_sequences(X)
    arr, bounds = check_sequences(X, lengths, n_features=n_features, name=name)
    return [arr[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)], single


def split_recordings(
    X: Any, lengths: Any = None, *, name: str = "X"
) -> tuple[list[np.ndarray], bool]:
    """`split_sequences` for recognizers: an empty list is refused as "no recording".

    Parameters
    ----------
    X : array-like of shape (n_samples, n_features) or list of such arrays
    lengths : array-like of int, optional
    name : str
        Argument name used in messages.

    Returns
    -------
    sequences : list of ndarray of shape (n_samples_i, n_features), float64
    single : bool
        As in `split_sequences`.

    Examples
    --------
    >>> import numpy as np
    >>> split_recordings([np.zeros((3, 2))])[1]
    False
    """
    if isinstance(X, Sequence) and not isinstance(X, str) and not X:
        raise ValueError(f"`{name}` must hold at least one recording; got an empty list")
    return split_sequences(X, lengths, name=name)


def split_frame_labels(
    frame_labels: Any, sequences: Sequence[np.ndarray], concatenated: bool
) -> list[Any]:
    """Frame labels one array per sequence, also when given concatenated like ``(X, lengths)``.

    Parameters
    ----------
    frame_labels : list of array-like of shape (n_samples_i,), or array-like of shape (n_samples,)
    sequences : list of ndarray
        The sequences the labels belong to (from `split_sequences`).
    concatenated : bool
        The sequences came as one array (with or without ``lengths``): one label array of
        their total length is then split like them; a list of label arrays is kept as is.

    Returns
    -------
    list
        One label array per sequence when split; else ``frame_labels`` as a list (the
        caller checks each item's shape).
    """
    flat = (isinstance(frame_labels, np.ndarray) and frame_labels.ndim == 1) or (
        isinstance(frame_labels, Sequence)
        and not isinstance(frame_labels, str)
        and len(frame_labels) > 0
        and np.ndim(frame_labels[0]) == 0
    )
    if concatenated and flat:
        labels = np.asarray(frame_labels)
        total = sum(x.shape[0] for x in sequences)
        if labels.shape != (total,):
            raise ValueError(
                f"`frame_labels` must have one label per frame ({total}); got shape {labels.shape}"
            )
        cuts = np.cumsum([x.shape[0] for x in sequences])[:-1]
        return list(np.split(labels, cuts))
    if isinstance(frame_labels, str) or not isinstance(frame_labels, Sequence | np.ndarray):
        raise TypeError(
            "`frame_labels` must be a list with one label array per sequence; got "
            f"{type(frame_labels).__name__}"
        )
    return list(frame_labels)


def check_covariance_type(value: Any, name: str = "covariance_type") -> str:
    """Return `value` if it is one of `COVARIANCE_TYPES` ("diag" or "full").

    Parameters
    ----------
    value : object
    name : str
        Argument name used in the message.

    Returns
    -------
    str
    """
    if not isinstance(value, str) or value not in COVARIANCE_TYPES:
        raise ValueError(
            f"`{name}` must be one of {list(COVARIANCE_TYPES)}; got {value!r}. Use "
            "'diag' for a variance per feature or 'full' for a covariance matrix"
        )
    return str(value)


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


def _as_real(value: Any, name: str, requirement: str) -> float:
    """``value`` as a float if it is a real number (NumPy scalars included, bools not)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"`{name}` must be {requirement}; got {type(value).__name__} {value!r}")
    try:
        return float(value)
    except OverflowError:  # an int beyond the float range
        raise ValueError(f"`{name}` must be {requirement}; got {value!r}") from None


def check_finite_float(value: Any, name: str) -> float:
    """Return ``value`` as a float, raising unless it is a finite real number.

    Parameters
    ----------
    value : object
        The value to check; Python and NumPy integers and floats are accepted.
    name : str
        Argument name used in the error message.

    Returns
    -------
    float

    Examples
    --------
    >>> check_finite_float(np.float32(0.5), "margin")
    0.5
    """
    number = _as_real(value, name, "a finite number")
    if not np.isfinite(number):
        raise ValueError(f"`{name}` must be a finite number; got {value!r}")
    return number


def check_positive_float(value: Any, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, raising unless it is finite and ``> 0`` (``>= 0``).

    Parameters
    ----------
    value : object
        The value to check; Python and NumPy integers and floats are accepted.
    name : str
        Argument name used in the error message.
    allow_zero : bool, default False
        Accept zero as well.

    Returns
    -------
    float

    Examples
    --------
    >>> check_positive_float(1e-3, "var_floor")
    0.001
    >>> check_positive_float(0, "tol", allow_zero=True)
    0.0
    """
    requirement = "a finite number >= 0" if allow_zero else "a finite number > 0"
    number = _as_real(value, name, requirement)
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        raise ValueError(f"`{name}` must be {requirement}; got {value!r}")
    return number


def check_probability(
    value: Any, name: str, *, open_low: bool = False, open_high: bool = False
) -> float:
    """Return ``value`` as a float, raising unless it lies in the unit interval.

    Parameters
    ----------
    value : object
        The value to check; Python and NumPy numbers are accepted.
    name : str
        Argument name used in the error message.
    open_low, open_high : bool, default False
        Exclude 0 (``open_low``) or 1 (``open_high``) from the accepted interval.

    Returns
    -------
    float

    Examples
    --------
    >>> check_probability(0.6, "self_loop", open_low=True, open_high=True)
    0.6
    """
    interval = f"{'(' if open_low else '['}0, 1{')' if open_high else ']'}"
    number = _as_real(value, name, f"a probability in {interval}")
    if not (
        (number > 0 if open_low else number >= 0) and (number < 1 if open_high else number <= 1)
    ):
        raise ValueError(f"`{name}` must be a probability in {interval}; got {value!r}")
    return number


# Data magnitudes the Gaussian algorithms handle in float64. They square the data (variances,
# squared distances, sums of squares over up to ~1e8 samples): |x| <= 1e150 keeps those below
# the largest double (1.8e308), and a spread of at least 1e-150 keeps variances (~1e-300, floored
# at var_floor times that) above the smallest normal double (2.2e-308), where precision ends.
SCALE_LIMITS = (1e-150, 1e150)


def check_scale(
    X: np.ndarray, name: str = "X", *, limits: tuple[float, float] = SCALE_LIMITS
) -> None:
    """Raise if the data's magnitude is outside the range its squares can be computed in.

    The magnitude is the largest absolute value; the spread of a feature is its largest
    absolute deviation from the feature mean (features that do not vary are exempt).

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
        Finite data (already checked by `check_sequences` or similar).
    name : str
        Argument name used in the error message.
    limits : (float, float)
        Smallest accepted spread and largest accepted magnitude.

    Raises
    ------
    ValueError
        Naming the magnitude or the spread found and the rescaling to apply.

    Examples
    --------
    >>> check_scale(np.array([[1.0], [2.0]]))
    >>> check_scale(np.array([[1e200], [2e200]]))
    Traceback (most recent call last):
    ...
    ValueError: `X` has magnitude 2e+200 (largest |value|), beyond the 1e+150 ...
    """
    low, high = limits
    if X.size == 0:
        return
    # per-feature extremes and means over a transposed copy: NumPy reduces the long
    # contiguous rows of X.T several times faster than the narrow columns of X, and the
    # largest |x - mean| of a feature is max(max - mean, mean - min)
    columns = np.ascontiguousarray(np.atleast_2d(X.T))
    lo, hi = columns.min(axis=1), columns.max(axis=1)
    magnitude = max(float(-lo.min()), float(hi.max()))
    if magnitude > high:
        raise ValueError(
            f"`{name}` has magnitude {magnitude:.3g} (largest |value|), beyond the {high:.0e} "
            "up to which its squares and variances fit in float64; rescale it, e.g. divide "
            f"by 1e{int(np.floor(np.log10(magnitude)))} or standardize each feature with "
            "(X - X.mean(0)) / X.std(0)"
        )
    width = hi - lo
    # the spread is at least half the width: features at least 4 `low` wide (or constant)
    # pass without their means, which is every feature of data on a usual scale
    if np.all((width >= 4.0 * low) | (width == 0.0)):
        return
    mean = np.add.reduce(columns, axis=1) / columns.shape[1]
    spread = np.where(width > 0, np.maximum(hi - mean, mean - lo), 0.0)
    tiny = np.flatnonzero((spread > 0) & (spread < low))
    if tiny.size:
        j = int(tiny[np.argmin(spread[tiny])])
        raise ValueError(
            f"`{name}` feature {j} varies by only {float(spread[j]):.3g} (largest deviation "
            f"from its mean), below the {low:.0e} down to which its variances stay accurate in "
            f"float64; rescale it, e.g. multiply by 1e{-int(np.floor(np.log10(spread[j])))} or "
            "standardize each feature with (X - X.mean(0)) / X.std(0)"
        )


def check_positive_array(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """Broadcast ``value`` to ``shape``, raising unless every entry is finite and ``> 0``.

    Parameters
    ----------
    value : array-like
        A scalar or an array broadcastable to ``shape`` (scales, concentrations ...).
    name : str
        Argument name used in the error message.
    shape : tuple of int
        Shape of the result.

    Returns
    -------
    ndarray of float64 of shape ``shape``

    Examples
    --------
    >>> check_positive_array(2.0, "sigma", (3,))
    array([2., 2., 2.])
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"`{name}` must be positive numbers; got {value!r}") from exc
    try:
        arr = np.broadcast_to(arr, shape)
    except ValueError:
        raise ValueError(
            f"`{name}` must be a scalar or an array broadcastable to shape {shape}; got shape "
            f"{arr.shape}"
        ) from None
    bad = ~(np.isfinite(arr) & (arr > 0))
    if np.any(bad):
        raise ValueError(
            f"`{name}` must be finite and > 0 everywhere; got {np.asarray(value).tolist()!r} "
            f"({int(bad.sum())} bad entries). A zero or negative scale gives a log-density of "
            "-inf everywhere"
        )
    return np.array(arr)
