"""`Recording`: one time series of named channels with per-sample labels and metadata."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent._io import BundleError, read_bundle, write_bundle
from bayes_intent._registry import register

__all__ = ["Recording", "segments"]

KIND = "Recording"
VERSION = 1


def _string_array(value: Any, name: str, n: int) -> np.ndarray:
    """Return a fixed-width unicode copy of ``value`` of length ``n`` (never object dtype)."""
    if value is None:
        return np.full(n, "", dtype="<U1")
    arr = np.asarray(value)
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ValueError(f"`{name}` must be a 1-D sequence of {n} strings; got shape {arr.shape}")
    if arr.dtype.kind != "U":
        if arr.dtype.kind == "O" and all(isinstance(v, str) for v in arr.tolist()):
            arr = arr.astype(str)
        elif arr.size == 0:
            arr = arr.astype("<U1")
        else:
            raise TypeError(
                f"`{name}` must hold strings; got dtype {arr.dtype}. Convert the labels with "
                "str() first"
            )
    if arr.dtype.itemsize == 0:
        arr = arr.astype("<U1")
    return arr.copy()


def _names(value: Any, name: str, n: int) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
        raise TypeError(f"`{name}` must be a sequence of {n} strings; got {value!r}")
    out = tuple(value)
    if len(out) != n:
        raise ValueError(f"`{name}` must have {n} entries (one per data column); got {len(out)}")
    for v in out:
        if not isinstance(v, str):
            raise TypeError(f"`{name}` must hold strings; got {v!r}")
    return out


def segments(labels: np.ndarray) -> list[tuple[str, int, int]]:
    """Split a label sequence into runs of equal labels.

    Parameters
    ----------
    labels : ndarray of shape (n_samples,)
        Per-sample labels.

    Returns
    -------
    list of (label, start, stop)
        Half-open index ranges ``[start, stop)``, in order.
    """
    labels = np.asarray(labels)
    if labels.size == 0:
        return []
    change = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    starts = np.concatenate([[0], change])
    stops = np.concatenate([change, [labels.size]])
    return [(str(labels[a]), int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


@register(KIND, VERSION)
class Recording:
    """A multichannel time series with ground-truth and operator labels.

    Parameters
    ----------
    time : array-like of shape (n_samples,)
        Sample times in seconds, strictly increasing.
    data : array-like of shape (n_samples, n_channels)
        Finite sample values.
    channels : sequence of str, length n_channels
        Unique channel names (see `bayes_intent.data.channels` for the standard ones).
    units : sequence of str, length n_channels
        Unit of each channel (``"m"``, ``"N"``, ``"rad"``, ``"1"`` for dimensionless ...).
    rate : float
        Nominal sample rate in Hz.
    labels : array-like of str, shape (n_samples,), optional
        Ground-truth label of each sample; empty strings when absent.
    operator_labels : array-like of str, shape (n_samples,), optional
        Labels as an operator marked them (delayed, imperfect); empty strings when absent.
    meta : dict, optional
        JSON-serializable metadata (scenario, user, trial, seed, simulator settings ...).

    Attributes
    ----------
    n_samples, n_channels : int
    duration : float
        ``time[-1] - time[0]`` in seconds (0 for an empty recording).
    """

    __slots__ = ("time", "data", "channels", "units", "rate", "labels", "operator_labels", "meta")

    def __init__(
        self,
        time: Any,
        data: Any,
        channels: Sequence[str],
        units: Sequence[str],
        rate: float,
        labels: Any = None,
        operator_labels: Any = None,
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        t = np.asarray(time)
        if t.ndim != 1 or t.dtype.kind not in "iuf":
            raise ValueError(
                f"`time` must be a 1-D numeric array; got shape {t.shape} and dtype {t.dtype}"
            )
        t = t.astype(np.float64)
        if not np.all(np.isfinite(t)):
            raise ValueError("`time` must be finite; it holds NaN or infinite values")
        if t.size > 1 and not np.all(np.diff(t) > 0):
            raise ValueError("`time` must be strictly increasing; sort or deduplicate it first")
        n = t.shape[0]
        x = np.asarray(data)
        if x.ndim != 2 or x.dtype.kind not in "iufb":
            raise ValueError(
                f"`data` must be a 2-D numeric array (n_samples, n_channels); got shape "
                f"{x.shape} and dtype {x.dtype}"
            )
        if x.shape[0] != n:
            raise ValueError(
                f"`data` must have one row per time stamp ({n}); got {x.shape[0]} rows"
            )
        x = x.astype(np.float64)
        if not np.all(np.isfinite(x)):
            raise ValueError("`data` must be finite; it holds NaN or infinite values")
        c = x.shape[1]
        chans = _names(channels, "channels", c)
        if len(set(chans)) != c:
            dup = sorted({v for v in chans if chans.count(v) > 1})
            raise ValueError(f"`channels` must be unique; repeated: {dup}")
        if any(not v for v in chans):
            raise ValueError("`channels` must be non-empty strings")
        unit_names = _names(units, "units", c)
        if isinstance(rate, bool) or not isinstance(rate, int | float | np.integer | np.floating):
            raise TypeError(f"`rate` must be a positive number of Hz; got {rate!r}")
        if not (np.isfinite(rate) and rate > 0):
            raise ValueError(f"`rate` must be a positive finite number of Hz; got {rate!r}")
        if meta is None:
            meta = {}
        if not isinstance(meta, Mapping):
            raise TypeError(f"`meta` must be a dict; got {type(meta).__name__}")
        try:
            # Round-trip through JSON so the object holds exactly what a reload gives back.
            clean_meta: dict[str, Any] = json.loads(json.dumps(dict(meta), allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise TypeError(
                f"`meta` must be JSON-serializable (str keys; str, numbers, bools, None, lists, "
                f"dicts); {exc}"
            ) from exc
        self.time = t
        self.data = x
        self.channels = chans
        self.units = unit_names
        self.rate = float(rate)
        self.labels = _string_array(labels, "labels", n)
        self.operator_labels = _string_array(operator_labels, "operator_labels", n)
        self.meta: dict[str, Any] = clean_meta

    # ------------------------------------------------------------------ views
    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.data.shape[0])

    @property
    def n_channels(self) -> int:
        """Number of channels."""
        return int(self.data.shape[1])

    @property
    def duration(self) -> float:
        """Time from the first to the last sample in seconds."""
        return float(self.time[-1] - self.time[0]) if self.time.size else 0.0

    def index(self, names: str | Sequence[str]) -> list[int]:
        """Column indices of the named channels.

        Parameters
        ----------
        names : str or sequence of str
            Channel names.

        Returns
        -------
        list of int
        """
        if isinstance(names, str):
            names = [names]
        missing = [n for n in names if n not in self.channels]
        if missing:
            raise KeyError(
                f"channels {missing} are not in this recording; it has {list(self.channels)}"
            )
        return [self.channels.index(n) for n in names]

    def channel(self, name: str) -> np.ndarray:
        """Values of one channel, shape (n_samples,)."""
        return self.data[:, self.index(name)[0]]

    def segments(self, which: str = "labels") -> list[tuple[str, int, int]]:
        """Return runs of equal labels as ``(label, start, stop)``; ``which`` names the field."""
        if which not in ("labels", "operator_labels"):
            raise ValueError(f"`which` must be 'labels' or 'operator_labels'; got {which!r}")
        return segments(getattr(self, which))

    def __len__(self) -> int:
        return self.n_samples

    def __repr__(self) -> str:
        keys = {k: self.meta[k] for k in ("scenario", "user", "trial") if k in self.meta}
        return (
            f"Recording(n_samples={self.n_samples}, n_channels={self.n_channels}, "
            f"rate={self.rate:g}, duration={self.duration:.3f}, meta={keys})"
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Recording):
            return NotImplemented
        return (
            self.channels == other.channels
            and self.units == other.units
            and self.rate == other.rate
            and self.meta == other.meta
            and np.array_equal(self.time, other.time)
            and np.array_equal(self.data, other.data)
            and np.array_equal(self.labels, other.labels)
            and np.array_equal(self.operator_labels, other.operator_labels)
        )

    __hash__ = None  # type: ignore[assignment]

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the recording as a bundle (``path.json`` + the array file it names).

        Parameters
        ----------
        path : str or path-like
            Bundle stem; ``.json`` / ``.npz`` suffixes are accepted.

        Returns
        -------
        Path
            The JSON header's path.

        Raises
        ------
        ValueError, TypeError
            The recording was edited in place into something `load` would refuse (a NaN in
            ``data``, a ``time`` no longer increasing, mismatched lengths ...); nothing is
            written.
        """
        # Re-run the constructor's checks: attributes may have been edited in place since,
        # and a file that `load` refuses must never be written.
        try:
            rec = Recording(
                self.time,
                self.data,
                self.channels,
                self.units,
                self.rate,
                labels=self.labels,
                operator_labels=self.operator_labels,
                meta=self.meta,
            )
        except (TypeError, ValueError) as exc:
            raise (TypeError if isinstance(exc, TypeError) else ValueError)(
                f"this Recording cannot be saved, it no longer passes the checks `load` "
                f"applies: {exc}. Fix the attribute named or rebuild the Recording"
            ) from exc
        return write_bundle(
            path,
            kind=KIND,
            version=VERSION,
            meta={
                "channels": list(rec.channels),
                "units": list(rec.units),
                "rate": rec.rate,
                "meta": rec.meta,
            },
            arrays={
                "time": rec.time,
                "data": rec.data,
                "labels": rec.labels,
                "operator_labels": rec.operator_labels,
            },
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Recording:
        """Read a recording written by `save`.

        Parameters
        ----------
        path : str or path-like
            Bundle stem or either of its files.

        Returns
        -------
        Recording
        """
        header, arrays = read_bundle(path, kinds=(KIND,), max_version=VERSION)
        try:
            return cls._from_bundle(header, arrays)
        except BundleError as exc:
            raise BundleError(f"{str(path)!r} is not a valid Recording bundle: {exc!s}") from exc

    @classmethod
    def _from_bundle(cls, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Recording:
        """Build a recording from a checked bundle (used by `bayes_intent.load`)."""
        m = header["meta"]
        try:
            return cls(
                arrays["time"],
                arrays["data"],
                m["channels"],
                m["units"],
                m["rate"],
                labels=arrays["labels"],
                operator_labels=arrays["operator_labels"],
                meta=m["meta"],
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise BundleError(f"the saved Recording is damaged: {exc!s}") from exc
