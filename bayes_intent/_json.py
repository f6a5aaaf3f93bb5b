"""Plain JSON for bayes_intent files: metadata conversion, strict parsing, canonical digests.

Writers convert metadata with `to_json` (NumPy scalars and tuples become plain values, and
the first entry that cannot be written is named before any file is touched); readers parse
with `parse_json`, which refuses NaN/Infinity and repeated keys; `json_digest` is the
SHA-256 of a canonical serialization, so a header or manifest can carry its own checksum.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent.exceptions import BundleError

__all__ = ["json_digest", "parse_json", "to_json"]


def to_json(value: Any, name: str = "meta") -> Any:
    """Convert metadata to plain JSON values, naming the first entry that cannot be.

    NumPy scalars become Python ``bool`` / ``int`` / ``float`` / ``str`` and tuples become
    lists, so what is written is exactly what a reload gives back.

    Parameters
    ----------
    value : object
        ``None``, bool, str, int, float (finite), NumPy scalars of those, and lists, tuples
        and dicts with string keys of those.
    name : str
        How the value is named in messages, e.g. ``"meta"``.

    Returns
    -------
    object
        The same data as plain JSON values.

    Examples
    --------
    >>> import numpy as np
    >>> to_json({"n": np.int64(3), "shape": (2, np.float32(0.5)), "ok": np.bool_(True)})
    {'n': 3, 'shape': [2, 0.5], 'ok': True}
    """
    if value is None or type(value) in (bool, str, int):
        return value
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, str):
        return str(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        if not math.isfinite(f):
            raise ValueError(
                f"`{name}` must be a finite number to be saved as JSON; got {value!r}. "
                "Replace it with None or a finite value"
            )
        return f
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise TypeError(
                    f"`{name}` must have string keys to be saved as JSON; got the key {key!r} "
                    f"of type {type(key).__name__}. Convert the keys with str()"
                )
            out[str(key)] = to_json(item, f"{name}[{key!r}]")
        return out
    if isinstance(value, list | tuple):
        return [to_json(item, f"{name}[{i}]") for i, item in enumerate(value)]
    text = repr(value)
    raise TypeError(
        f"`{name}` must be JSON-serializable (None, bool, str, int, float, or a list, tuple or "
        f"dict of those); got {type(value).__name__} {text[:80]}. Save arrays as bundle "
        "arrays and convert other objects to plain values first"
    )


def json_digest(doc: Mapping[str, Any], exclude: str) -> str:
    """SHA-256 of a canonical serialization of ``doc`` without its field ``exclude``.

    Parameters
    ----------
    doc : dict
        Plain JSON data (as `to_json` returns or `json.loads` gives).
    exclude : str
        The field that will hold the digest.

    Returns
    -------
    str
        64 lowercase hex digits.

    Examples
    --------
    >>> json_digest({"a": 1, "sum": "x"}, "sum") == json_digest({"a": 1}, "sum")
    True
    """
    body = {k: v for k, v in doc.items() if k != exclude}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def _strict_object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def _reject_constant(token: str) -> Any:
    raise ValueError(f"non-finite number {token}")


def parse_json(raw: bytes, path: Path) -> Any:
    """Decode strict JSON (no NaN/Infinity, no repeated keys) or raise `BundleError`.

    Parameters
    ----------
    raw : bytes
        The file's content.
    path : Path
        The file, named in the error.

    Returns
    -------
    object
        The decoded JSON value.
    """
    try:
        return json.loads(
            raw.decode("utf-8"),
            object_pairs_hook=_strict_object,
            parse_constant=_reject_constant,
        )
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise BundleError(
            f"{str(path)!r} is not valid JSON ({exc}); the file is damaged or not a "
            "bayes_intent file"
        ) from exc
