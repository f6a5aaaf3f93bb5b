"""Versioned JSON + .npz bundles: the one file format for models and recordings.

A bundle named ``stem`` is two files side by side: ``stem.json`` (a header with the format
name, the object kind, its schema version, JSON metadata, the list of arrays with their shapes
and dtypes, and a SHA-256 of the array file) and ``stem.npz`` (the arrays, written and read
without pickle). Loading checks every one of these, so a damaged, truncated, foreign or
newer-version file fails with a clear error instead of producing a half-loaded object.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

FORMAT_NAME = "bayes_intent-bundle"
FORMAT_VERSION = 1

__all__ = ["BundleError", "bundle_paths", "read_bundle", "write_bundle"]


class BundleError(ValueError):
    """A file is not a readable bayes_intent bundle (damaged, foreign or too new)."""


def bundle_paths(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Return the ``(json_path, npz_path)`` pair for a bundle path with or without suffix.

    Parameters
    ----------
    path : str or path-like
        ``"model"``, ``"model.json"`` or ``"model.npz"``: all name the same bundle.

    Returns
    -------
    json_path, npz_path : Path
    """
    p = Path(path)
    if p.suffix in (".json", ".npz"):
        p = p.with_suffix("")
    return p.with_name(p.name + ".json"), p.with_name(p.name + ".npz")


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def write_bundle(
    path: str | os.PathLike[str],
    *,
    kind: str,
    version: int,
    meta: dict[str, Any],
    arrays: dict[str, np.ndarray],
) -> Path:
    """Write a bundle atomically (temporary files, then rename).

    Parameters
    ----------
    path : str or path-like
        Bundle stem; ``.json`` / ``.npz`` suffixes are accepted and normalized.
    kind : str
        What the bundle holds, e.g. ``"GaussianHMM"`` or ``"Recording"``.
    version : int
        Schema version of ``kind``; readers refuse versions newer than they know.
    meta : dict
        JSON-serializable metadata (constructor arguments, names, units, ...).
    arrays : dict of str to ndarray
        Numeric or fixed-width string arrays; object arrays are refused (they need pickle).

    Returns
    -------
    Path
        The path of the JSON header.
    """
    json_path, npz_path = bundle_paths(path)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    clean: dict[str, np.ndarray] = {}
    for name, value in arrays.items():
        arr = np.asarray(value)
        if arr.dtype.hasobject:
            raise TypeError(
                f"array `{name}` has dtype object, which cannot be saved without pickle; "
                "convert it to a numeric or string dtype first"
            )
        clean[name] = arr
    tmp_npz = npz_path.with_name(npz_path.name + ".tmp")
    with open(tmp_npz, "wb") as fh:
        np.savez(fh, **clean)  # type: ignore[arg-type]
    header = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "version": int(version),
        "meta": meta,
        "arrays": {k: {"shape": list(v.shape), "dtype": v.dtype.str} for k, v in clean.items()},
        "npz": npz_path.name,
        "sha256": _sha256(tmp_npz),
    }
    text = json.dumps(header, indent=2, sort_keys=True, allow_nan=False)
    tmp_json = json_path.with_name(json_path.name + ".tmp")
    tmp_json.write_text(text + "\n", encoding="utf-8")
    os.replace(tmp_npz, npz_path)
    os.replace(tmp_json, json_path)
    return json_path


def read_header(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and check a bundle's JSON header without loading its arrays.

    Parameters
    ----------
    path : str or path-like
        Bundle stem or either of its two files.

    Returns
    -------
    dict
        The header (``kind``, ``version``, ``meta``, ``arrays``, ...).
    """
    json_path, _ = bundle_paths(path)
    if not json_path.is_file():
        raise FileNotFoundError(f"no bundle header at {str(json_path)!r}")
    try:
        header = json.loads(json_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BundleError(
            f"{str(json_path)!r} is not valid JSON ({exc}); the file is damaged or not a "
            "bayes_intent file"
        ) from exc
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise BundleError(
            f"{str(json_path)!r} is not a bayes_intent file (its 'format' field is "
            f"{header.get('format') if isinstance(header, dict) else None!r}, expected "
            f"{FORMAT_NAME!r})"
        )
    for key in ("format_version", "kind", "version", "meta", "arrays", "sha256"):
        if key not in header:
            raise BundleError(f"{str(json_path)!r} lacks the header field {key!r}; it is damaged")
    if int(header["format_version"]) > FORMAT_VERSION:
        raise BundleError(
            f"{str(json_path)!r} uses bundle format version {header['format_version']}, newer "
            f"than this bayes_intent reads ({FORMAT_VERSION}); upgrade bayes_intent"
        )
    return header


def read_bundle(
    path: str | os.PathLike[str],
    *,
    kinds: tuple[str, ...] | None = None,
    max_version: int | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a bundle, checking format, kind, version, checksum and array listing.

    Parameters
    ----------
    path : str or path-like
        Bundle stem or either of its two files.
    kinds : tuple of str, optional
        Accepted values of the header's ``kind``; anything else raises `BundleError`.
    max_version : int, optional
        Newest schema version the caller understands.

    Returns
    -------
    header : dict
        The checked JSON header.
    arrays : dict of str to ndarray
        The arrays, loaded without pickle.
    """
    header = read_header(path)
    json_path, npz_path = bundle_paths(path)
    if kinds is not None and header["kind"] not in kinds:
        raise BundleError(
            f"{str(json_path)!r} holds a {header['kind']!r}, expected one of {list(kinds)}"
        )
    if max_version is not None and int(header["version"]) > max_version:
        raise BundleError(
            f"{str(json_path)!r} holds {header['kind']} version {header['version']}, newer than "
            f"this bayes_intent reads ({max_version}); upgrade bayes_intent"
        )
    if not npz_path.is_file():
        raise BundleError(f"the array file {str(npz_path)!r} of this bundle is missing")
    if _sha256(npz_path) != header["sha256"]:
        raise BundleError(
            f"the array file {str(npz_path)!r} does not match its header's checksum; it is "
            "damaged or belongs to another bundle"
        )
    try:
        with np.load(npz_path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (ValueError, OSError, zipfile.BadZipFile) as exc:
        raise BundleError(f"cannot read the array file {str(npz_path)!r}: {exc}") from exc
    listed = header["arrays"]
    if set(listed) != set(arrays):
        raise BundleError(
            f"{str(npz_path)!r} holds arrays {sorted(arrays)}, its header lists {sorted(listed)}"
        )
    for name, spec in listed.items():
        arr = arrays[name]
        if list(arr.shape) != list(spec["shape"]) or arr.dtype.str != spec["dtype"]:
            raise BundleError(
                f"array {name!r} in {str(npz_path)!r} has shape {arr.shape} and dtype "
                f"{arr.dtype.str}, its header says {tuple(spec['shape'])} and {spec['dtype']}"
            )
    return header, arrays
