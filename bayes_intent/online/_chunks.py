"""Checks for the chunks fed to streaming objects: one mechanism for every `update(X)`.

A streaming object must lose nothing on bad input: the whole chunk is checked before any
state changes, and a row with NaN or inf either raises (naming its index in the stream) or is
skipped and counted, as the caller chose with ``on_invalid``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from bayes_intent._validation import as_real_array

__all__ = ["check_state", "ON_INVALID", "check_on_invalid", "check_chunk"]

ON_INVALID = ("raise", "skip")


@njit(cache=True)
def _all_finite(arr):  # noqa: ANN001, ANN202
    """Whether every entry of the 2-D array is finite (neither NaN nor inf)."""
    for i in range(arr.shape[0]):
        for j in range(arr.shape[1]):
            if not np.isfinite(arr[i, j]):
                return False
    return True


def check_on_invalid(on_invalid: Any) -> str:
    """Return ``on_invalid`` if it is ``"raise"`` or ``"skip"``, else raise ValueError."""
    if not isinstance(on_invalid, str) or on_invalid not in ON_INVALID:
        raise ValueError(
            f"`on_invalid` must be one of {list(ON_INVALID)}; got {on_invalid!r}. Use 'skip' "
            "to ignore (and count) samples with NaN or inf"
        )
    return on_invalid


def check_state(state: Any, kind: str, version: int) -> None:
    """Raise ValueError unless `state` is a `kind` state dict of schema `version`.

    Parameters
    ----------
    state : object
        What a caller passed to ``from_state``.
    kind : str
        The class whose ``state_dict()`` it must come from.
    version : int
        The state schema this release reads.
    """
    if not isinstance(state, dict) or state.get("kind") != kind:
        raise ValueError(
            f"`state` must be the dict returned by {kind}.state_dict(); got "
            f"{type(state).__name__}"
            + (f" of kind {state.get('kind')!r}" if isinstance(state, dict) else "")
        )
    if int(state.get("version", -1)) != version:
        raise ValueError(
            f"`state` has version {state.get('version')!r}; this release reads version {version}"
        )


def check_chunk(
    X: Any, n_features: int, *, n_seen: int, on_invalid: str = "raise", name: str = "X"
) -> tuple[np.ndarray, int]:
    """Validate the next chunk of a stream; nothing is changed by a chunk that fails.

    Parameters
    ----------
    X : array-like of shape (n, n_features), or (n_features,) for one sample
        The next samples of the stream; a chunk of zero rows is allowed.
    n_features : int
        Feature count the model was fitted with.
    n_seen : int
        Samples the stream has taken so far, so that messages name the sample's index in
        the whole stream, not in the chunk.
    on_invalid : {"raise", "skip"}
        What to do with a sample holding NaN or inf.
    name : str
        Argument name used in messages.

    Returns
    -------
    rows : ndarray of shape (m, n_features), float64, C-contiguous
        The samples to process (``m < n`` when invalid ones were skipped).
    n_skipped : int
        Samples dropped because they held NaN or inf.

    Examples
    --------
    >>> rows, skipped = check_chunk([[0.0, 1.0], [np.nan, 2.0]], 2, n_seen=10, on_invalid="skip")
    >>> rows.shape, skipped
    ((1, 2), 1)
    """
    arr = as_real_array(X, name)
    if arr.ndim == 1:
        if arr.shape[0] != n_features:
            raise ValueError(
                f"`{name}` as one sample must have {n_features} features; got shape {arr.shape}"
            )
        arr = arr.reshape(1, n_features)
    if arr.ndim != 2 or arr.shape[1] != n_features:
        raise ValueError(
            f"`{name}` must have shape (n, {n_features}) (the model's feature count); got "
            f"shape {arr.shape}"
        )
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if _all_finite(arr):  # one compiled pass: a live system calls this for every sample
        return arr, 0
    finite = np.isfinite(arr).all(axis=1)
    bad = np.flatnonzero(~finite)
    if on_invalid == "raise":
        raise ValueError(
            f"`{name}` holds NaN or inf in {bad.size} sample(s), first at stream index "
            f"{n_seen + int(bad[0])} (row {int(bad[0])} of this chunk); nothing was updated. "
            "Clean the samples, or pass on_invalid='skip' to ignore and count them"
        )
    return np.ascontiguousarray(arr[finite]), int(bad.size)
