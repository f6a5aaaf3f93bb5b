"""The one check at the boundary of the compiled kernels: shapes, dtypes and sequence offsets.

The compiled code indexes the rows of ``log_lik`` with ``bounds`` and the states with K
without checks of its own, so every public kernel passes its arguments through
:func:`check_inputs` first; :func:`bounds_fault` is the same offset test, callable from
compiled code (the PyMC Op's numba mode).
"""

from __future__ import annotations

import numpy as np
from numba import float64, int64, njit

__all__ = ["bounds_fault", "check_inputs", "float_array", "longest_sequence"]


@njit(cache=True, nogil=True)
def bounds_fault(bounds, n_rows):  # noqa: ANN001, ANN201
    """First index at which `bounds` fails to be sequence offsets of `n_rows` rows; -1 if none.

    Valid offsets have at least two entries, start at 0, increase strictly (every sequence
    has a row) and end at `n_rows`; the compiled kernels index rows with them unchecked.
    Also called inside compiled code (the PyMC Op's numba mode), hence a plain loop.

    Parameters
    ----------
    bounds : ndarray of shape (n_seq + 1,), int64
    n_rows : int

    Returns
    -------
    int
        0 for too few entries or a nonzero start, ``i`` where ``bounds[i] <= bounds[i - 1]``,
        ``len(bounds) - 1`` for a wrong end, -1 when the offsets are valid.
    """
    n = bounds.shape[0]
    if n < 2 or bounds[0] != 0:
        return 0
    for i in range(1, n):
        if bounds[i] <= bounds[i - 1]:
            return i
    if bounds[n - 1] != n_rows:
        return n - 1
    return -1


@njit(cache=True, nogil=True)
def longest_sequence(bounds):  # noqa: ANN001, ANN201
    """Length of the longest sequence of valid offsets `bounds`; 1 for fewer than two entries.

    The kernels size their work buffers with it on every call: one compiled pass costs a
    fraction of NumPy's ``diff`` and ``max`` (two arrays and two calls).

    Parameters
    ----------
    bounds : ndarray of shape (n_seq + 1,), int64
        Offsets already checked by :func:`check_inputs`.

    Returns
    -------
    int
        ``max(bounds[i + 1] - bounds[i])``, at least 1.
    """
    best = 1
    for i in range(1, bounds.shape[0]):
        best = max(best, bounds[i] - bounds[i - 1])
    return best


@njit(int64(float64[::1], float64[:, ::1], float64[::1], float64[:, ::1], int64[::1]), cache=True)
def _valid_fast(lpi, la, lend, ll, bounds):  # noqa: ANN001, ANN202
    """1 if C-contiguous float64 / int64 arguments have consistent shapes and offsets, else 0.

    One compiled call (a quarter of the cost of the attribute checks in Python, which
    matters for small kernel calls); arguments of any other type or layout are refused by
    the signature itself (TypeError) and take the converting path of :func:`check_inputs`.
    """
    k = ll.shape[1]
    if k == 0 or lpi.shape[0] != k or la.shape[0] != k or la.shape[1] != k:
        return 0
    if lend.shape[0] != k:
        return 0
    return 1 if bounds_fault(bounds, ll.shape[0]) < 0 else 0


_F64 = np.dtype(np.float64)
_I64 = np.dtype(np.int64)


def float_array(value: object, name: str) -> np.ndarray:
    """`value` as a C-contiguous float64 array (no copy if it is one); TypeError if not real."""
    # identity tests on the dtype singletons: this runs several times per kernel call
    if type(value) is np.ndarray and value.dtype is _F64 and value.flags.c_contiguous:
        return value
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"`{name}` must be a real float64 array; got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def check_inputs(
    log_startprob: object,
    log_transmat: object,
    log_endprob: object,
    log_lik: object,
    bounds: object,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The kernel arguments as C-contiguous arrays, after checking shapes and offsets.

    Every public kernel calls this first (a few microseconds): the compiled code indexes the
    rows of `log_lik` with `bounds` and the states with K without checks of its own, so
    memory safety must not depend on the caller. Floats are converted to C-contiguous
    float64 (no copy when they already are); `bounds` must already hold integers.

    Parameters
    ----------
    log_startprob, log_transmat, log_endprob, log_lik, bounds
        As in :func:`bayes_intent.hmm.kernels.score`.

    Returns
    -------
    log_startprob, log_transmat, log_endprob, log_lik, bounds
        Float64 arrays and int64 `bounds`, all C-contiguous.

    Raises
    ------
    ValueError
        If a shape disagrees with K (the columns of `log_lik`) or `bounds` are not
        offsets ``0 < ... < N`` of the N rows of `log_lik`.
    TypeError
        If an argument is not numeric or `bounds` not integer.

    Examples
    --------
    >>> import numpy as np
    >>> lpi, la, lend = np.log([0.5, 0.5]), np.log([[0.9, 0.1], [0.2, 0.8]]), np.zeros(2)
    >>> check_inputs(lpi, la, lend, np.zeros((5, 2)), np.array([0, 5, 9]))
    Traceback (most recent call last):
    ...
    ValueError: `bounds` must end at the number of rows of `log_lik` (5); got [0, 5, 9]...
    """
    try:
        if _valid_fast(log_startprob, log_transmat, log_endprob, log_lik, bounds):
            return log_startprob, log_transmat, log_endprob, log_lik, bounds  # type: ignore[return-value]
    except TypeError:  # not all C-contiguous float64 (int64 bounds): convert, then check
        pass
    ll = float_array(log_lik, "log_lik")
    if ll.ndim != 2 or ll.shape[1] == 0:
        raise ValueError(
            f"`log_lik` must be 2-D of shape (n_rows, n_states) with n_states >= 1; got shape "
            f"{ll.shape}"
        )
    k = ll.shape[1]
    lpi = float_array(log_startprob, "log_startprob")
    la = float_array(log_transmat, "log_transmat")
    lend = float_array(log_endprob, "log_endprob")
    for name, arr, shape in (
        ("log_startprob", lpi, (k,)),
        ("log_transmat", la, (k, k)),
        ("log_endprob", lend, (k,)),
    ):
        if arr.shape != shape:
            raise ValueError(
                f"`{name}` must have shape {shape} to match the {k} columns (states) of "
                f"`log_lik`; got shape {arr.shape}"
            )
    b = bounds if isinstance(bounds, np.ndarray) else np.asarray(bounds)
    if b.dtype is not _I64 and b.dtype.kind not in "iu":
        raise TypeError(f"`bounds` must be a 1-D array of integer offsets; got dtype {b.dtype}")
    if b.ndim != 1:
        raise ValueError(f"`bounds` must be 1-D; got shape {b.shape}")
    if b.dtype is not _I64 or not b.flags.c_contiguous:
        if b.dtype.kind == "u" and b.size and int(b.max()) > np.iinfo(np.int64).max:
            raise ValueError(f"`bounds` must fit in int64; got maximum {int(b.max())}")
        b = np.ascontiguousarray(b, dtype=np.int64)
    fault = int(bounds_fault(b, ll.shape[0]))
    if fault >= 0:
        raise ValueError(_bounds_message(b, ll.shape[0], fault))
    return lpi, la, lend, ll, b


def _bounds_message(b: np.ndarray, n_rows: int, fault: int) -> str:
    shown = f"{b[:8].tolist()}{'...' if b.size > 8 else ''}"
    if b.size < 2:
        what = "name at least one sequence (two offsets or more)"
    elif b[0] != 0:
        what = "start at 0"
    elif fault < b.size - 1 or b[-1] <= b[-2]:
        what = (
            f"increase strictly (every sequence has a row); offset {fault} is {int(b[fault])} "
            f"after {int(b[fault - 1])}"
        )
    else:
        what = f"end at the number of rows of `log_lik` ({n_rows})"
    return (
        f"`bounds` must {what}; got {shown} for {n_rows} rows. Build them from positive "
        "lengths: np.concatenate([[0], np.cumsum(lengths)])"
    )
