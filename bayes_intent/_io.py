"""Versioned JSON + .npz bundles: the one file format for models and recordings.

Layout
------
A bundle named ``stem`` is a JSON header ``stem.json`` plus one array file beside it. The
header holds the format name and version, the object kind, its schema version, JSON
metadata, the list of arrays with their shapes and dtypes, the name of the array file
(``"npz"``), the SHA-256 of the array file (``"sha256"``) and, since format version 2, the
SHA-256 of a canonical serialization of every other header field (``"header_sha256"``).

* Format version 2 (written now) names the array file ``stem.<32 hex digits>.npz``: every
  save writes a new array file under a fresh random name.
* Format version 1 (still read) always used ``stem.npz`` and had no header checksum.

Guarantee
---------
Saving writes the array file under its fresh name through a temporary file (flushed and
fsynced, then renamed into place), then replaces the header the same way. Replacing the
header is the single commit point, so at every instant the header names a complete array
file whose checksum it carries: a reader sees either the whole old bundle or the whole new
one, never a mix, also while other processes save the same name. Temporary files have
unique names, so concurrent writers never collide. After the commit the array file the old
header named is removed; where the OS has ``flock`` the short commit step (read the old
header, replace it, remove its array file) holds an advisory lock on the folder, so racing
saves cannot leave superseded array files behind. Array files and temporaries left by a
writer that crashed are removed by a later save of the same name once they are older than
a minute (younger ones may belong to a save still in progress). Readers take no lock: one
that finds the array file gone (a save replaced the header and removed it meanwhile) reads
the new header again. The crash-safe replacement lives in `bayes_intent._atomic`, the JSON
rules (metadata conversion, strict parsing, canonical digests) in `bayes_intent._json`.

Loading checks every header field's type, the header checksum, the kind, the versions, the
array checksum and the array listing, so a damaged, truncated, edited, foreign or
newer-version file fails with a `BundleError` naming the file and what is wrong instead of
producing a half-loaded or wrong object.
"""

from __future__ import annotations

import hashlib
import io
import json
import numbers
import os
import re
import secrets
import time
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bayes_intent import _atomic
from bayes_intent._json import json_digest, parse_json, to_json
from bayes_intent.exceptions import BundleError

FORMAT_NAME = "bayes_intent-bundle"
FORMAT_VERSION = 2

__all__ = [
    "BundleError",
    "bundle_files",
    "bundle_paths",
    "is_plain_name",
    "read_bundle",
    "read_header",
    "write_bundle",
]

# Array files and temporaries of a crashed save are swept once older than this (seconds); a
# younger one may belong to a concurrent save between writing its arrays and its header.
_ORPHAN_AGE = 60.0
# A reader retries when the header changed under it (a concurrent save removed the array
# file it named); this bounds the retries.
_READ_ATTEMPTS = 8
_HEX64 = re.compile(r"[0-9a-f]{64}")
_TOKEN_HEX = 32
_FIELDS = {
    1: ("format_version", "kind", "version", "meta", "arrays", "sha256"),
    2: ("format_version", "kind", "version", "meta", "arrays", "npz", "sha256", "header_sha256"),
}


# ---------------------------------------------------------------------------------- names
def bundle_paths(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Return the ``(json_path, npz_path)`` pair for a bundle path with or without suffix.

    Parameters
    ----------
    path : str or path-like
        ``"model"``, ``"model.json"`` or ``"model.npz"``: all name the same bundle (so does
        the array file name ``"model.<token>.npz"`` of a format-2 bundle).

    Returns
    -------
    json_path : Path
        The header, ``stem.json``.
    npz_path : Path
        ``stem.npz``, the array file of a format-1 bundle. Format-2 bundles name their
        array file in the header; `bundle_files` returns it.

    Examples
    --------
    >>> bundle_paths("out/model.npz")[0].as_posix()
    'out/model.json'
    """
    p = Path(path)
    m = re.fullmatch(rf"(.+)\.[0-9a-f]{{{_TOKEN_HEX}}}\.npz", p.name)
    if m:
        p = p.with_name(m.group(1))
    elif p.suffix in (".json", ".npz"):
        p = p.with_suffix("")
    return p.with_name(p.name + ".json"), p.with_name(p.name + ".npz")


def bundle_files(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Return the header and the array file that header currently names.

    Parameters
    ----------
    path : str or path-like
        Bundle stem or either of its files.

    Returns
    -------
    json_path, npz_path : Path
        Both in the same folder.

    Examples
    --------
    >>> bundle_files("model")  # doctest: +SKIP
    (PosixPath('model.json'), PosixPath('model.5f0c...e1.npz'))
    """
    json_path, _ = bundle_paths(path)
    header = read_header(json_path)
    return json_path, _array_path(header, json_path)


def _stem(json_path: Path) -> str:
    return json_path.name[: -len(".json")]


def is_plain_name(name: str) -> bool:
    """True for a file name without folder parts, so a header cannot point elsewhere."""
    return (
        bool(name)
        and name not in (".", "..")
        and "/" not in name
        and "\\" not in name
        and "\0" not in name
        and ":" not in name
        and Path(name).name == name
    )


def _is_ours(stem: str, name: str) -> bool:
    """True for array-file names a save of ``stem`` writes (format 1 or 2)."""
    return (
        name == f"{stem}.npz"
        or re.fullmatch(rf"{re.escape(stem)}\.[0-9a-f]{{{_TOKEN_HEX}}}\.npz", name) is not None
    )


def _array_path(header: dict[str, Any], json_path: Path) -> Path:
    if header["format_version"] == 1:
        return bundle_paths(json_path)[1]
    return json_path.parent / header["npz"]


# ---------------------------------------------------------------------------------- writing
def _check_arrays(arrays: Mapping[str, Any]) -> dict[str, np.ndarray]:
    if not isinstance(arrays, Mapping):
        raise TypeError(f"`arrays` must be a dict of name to array; got {type(arrays).__name__}")
    clean: dict[str, np.ndarray] = {}
    for name, value in arrays.items():
        if not isinstance(name, str) or not name:
            raise TypeError(f"`arrays` must have non-empty string names; got the name {name!r}")
        arr = np.asarray(value)
        if arr.dtype.hasobject:
            raise TypeError(
                f"array `{name}` has dtype object, which cannot be saved without pickle; "
                "convert it to a numeric or string dtype first"
            )
        clean[name] = arr
    return clean


def _named_array(json_path: Path) -> str | None:
    """The array-file name the current header at ``json_path`` names, if it is ours."""
    try:
        header = json.loads(json_path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        return None
    name = header.get("npz") if header.get("format_version") != 1 else f"{_stem(json_path)}.npz"
    if isinstance(name, str) and is_plain_name(name) and _is_ours(_stem(json_path), name):
        return name
    return None


def _sweep(json_path: Path, previous: str | None) -> None:
    """Remove the superseded array file and old leftovers of crashed saves of this stem."""
    folder, stem = json_path.parent, _stem(json_path)
    current = _named_array(json_path)
    if previous is not None and previous != current:
        _atomic.unlink_quietly(folder / previous)
    leftovers = re.compile(
        rf"{re.escape(stem)}\.[0-9a-f]{{{_TOKEN_HEX}}}\.npz"
        rf"|\.{re.escape(stem)}(\.[0-9a-f]{{{_TOKEN_HEX}}}\.npz|\.json)\.[0-9a-f]{{16}}\.tmp"
    )
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    prefixes = (f"{stem}.", f".{stem}.")  # cheap test first: data-set folders hold many files
    for entry in entries:
        if not entry.name.startswith(prefixes) or entry.name == current:
            continue
        if not leftovers.fullmatch(entry.name):
            continue
        try:
            if now - entry.stat(follow_symlinks=False).st_mtime > _ORPHAN_AGE:
                _atomic.unlink_quietly(Path(entry.path))
        except OSError:
            pass


def write_bundle(
    path: str | os.PathLike[str],
    *,
    kind: str,
    version: int,
    meta: Mapping[str, Any],
    arrays: Mapping[str, Any],
) -> Path:
    """Write a bundle so that readers see the whole old one or the whole new one.

    Everything is checked before any file is written; on any error no file is left behind
    and a previous bundle of the same name stays loadable.

    Parameters
    ----------
    path : str or path-like
        Bundle stem; ``.json`` / ``.npz`` suffixes are accepted and normalized.
    kind : str
        What the bundle holds, e.g. ``"GaussianHMM"`` or ``"Recording"``.
    version : int
        Schema version of ``kind`` (>= 1); readers refuse versions newer than they know.
    meta : dict
        Metadata for the header; NumPy scalars and tuples are converted (see `to_json`).
    arrays : dict of str to ndarray
        Numeric or fixed-width string arrays; object arrays are refused (they need pickle).

    Returns
    -------
    Path
        The path of the JSON header.

    Examples
    --------
    >>> import numpy as np
    >>> write_bundle("m", kind="Demo", version=1, meta={"n": np.int64(2)},
    ...              arrays={"x": np.zeros(2)})  # doctest: +SKIP
    PosixPath('m.json')
    """
    json_path, _ = bundle_paths(path)
    if not isinstance(kind, str) or not kind:
        raise TypeError(f"`kind` must be a non-empty string; got {kind!r}")
    if isinstance(version, bool) or not isinstance(version, numbers.Integral):
        raise TypeError(f"`version` must be an integer >= 1; got {version!r}")
    if version < 1:
        raise ValueError(f"`version` must be an integer >= 1; got {version!r}")
    if not isinstance(meta, Mapping):
        raise TypeError(f"`meta` must be a dict; got {type(meta).__name__}")
    clean_meta = to_json(meta, "meta")
    clean = _check_arrays(arrays)
    buffer = io.BytesIO()
    np.savez(buffer, **clean)  # type: ignore[arg-type]
    payload = buffer.getvalue()
    npz_name = f"{_stem(json_path)}.{secrets.token_hex(_TOKEN_HEX // 2)}.npz"
    header: dict[str, Any] = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "version": int(version),
        "meta": clean_meta,
        "arrays": {k: {"shape": list(v.shape), "dtype": v.dtype.str} for k, v in clean.items()},
        "npz": npz_name,
        "sha256": hashlib.sha256(payload).hexdigest(),
    }
    header["header_sha256"] = json_digest(header, "header_sha256")
    text = json.dumps(header, indent=2, sort_keys=True) + "\n"

    folder = json_path.parent
    folder.mkdir(parents=True, exist_ok=True)
    npz_path = folder / npz_name
    committed = False
    try:
        _atomic.atomic_write(npz_path, payload)
        _atomic.fsync_dir(folder)  # the array file is durable before a header can name it
        with _atomic.commit_lock(folder):
            previous = _named_array(json_path)
            _atomic.atomic_write(json_path, text.encode("utf-8"))  # the commit point
            committed = True
            try:
                _atomic.fsync_dir(folder)
            finally:  # the superseded array file goes even if the folder sync failed
                _sweep(json_path, previous)
    except BaseException:
        if not committed:
            _atomic.unlink_quietly(npz_path)
        raise
    return json_path


# ---------------------------------------------------------------------------------- reading
def _field_error(path: Path, field: str, requirement: str, value: Any) -> BundleError:
    text = repr(value)
    return BundleError(
        f"{str(path)!r}: header field {field!r} must be {requirement}; got "
        f"{text[:80]}. The file is damaged or was edited; save the object again"
    )


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_fields(header: dict[str, Any], path: Path) -> None:
    """Type-check every header field (the format name and version are checked already)."""
    fv = header["format_version"]
    if not isinstance(header["kind"], str) or not header["kind"]:
        raise _field_error(path, "kind", "a non-empty string", header["kind"])
    if not _is_int(header["version"]) or header["version"] < 1:
        raise _field_error(path, "version", "an integer >= 1", header["version"])
    if not isinstance(header["meta"], dict):
        raise _field_error(path, "meta", "a JSON object", header["meta"])
    arrays = header["arrays"]
    if not isinstance(arrays, dict):
        raise _field_error(path, "arrays", "a JSON object of array specs", arrays)
    for name, spec in arrays.items():
        field = f"arrays[{name!r}]"
        if not isinstance(spec, dict) or set(spec) != {"shape", "dtype"}:
            raise _field_error(path, field, "an object with exactly 'shape' and 'dtype'", spec)
        shape = spec["shape"]
        if not isinstance(shape, list) or not all(_is_int(n) and n >= 0 for n in shape):
            raise _field_error(path, f"{field}['shape']", "a list of integers >= 0", shape)
        dtype = spec["dtype"]
        try:
            ok = isinstance(dtype, str) and not np.dtype(dtype).hasobject
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise _field_error(path, f"{field}['dtype']", "a NumPy dtype string", dtype)
    if fv >= 2 or "npz" in header:
        npz = header["npz"]
        if not isinstance(npz, str) or not is_plain_name(npz) or not npz.endswith(".npz"):
            raise _field_error(
                path, "npz", "the name of a .npz file in the header's own folder", npz
            )
    for field in ("sha256", "header_sha256") if fv >= 2 else ("sha256",):
        if not isinstance(header[field], str) or not _HEX64.fullmatch(header[field]):
            raise _field_error(path, field, "64 lowercase hex digits", header[field])


def _check_kind(
    header: dict[str, Any], path: Path, kinds: tuple[str, ...] | None, max_version: int | None
) -> None:
    if kinds is not None and header["kind"] not in kinds:
        raise BundleError(
            f"{str(path)!r} holds a {header['kind']!r}, expected one of {list(kinds)}"
        )
    if max_version is not None and header["version"] > max_version:
        raise BundleError(
            f"{str(path)!r} holds {header['kind']} version {header['version']}, newer than "
            f"this bayes_intent reads ({max_version}); upgrade bayes_intent"
        )


def _parse_header(
    raw: bytes,
    path: Path,
    kinds: tuple[str, ...] | None = None,
    max_version: int | None = None,
) -> dict[str, Any]:
    header = parse_json(raw, path)
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise BundleError(
            f"{str(path)!r} is not a bayes_intent file (its 'format' field is "
            f"{header.get('format') if isinstance(header, dict) else None!r}, expected "
            f"{FORMAT_NAME!r})"
        )
    if "format_version" not in header:
        raise BundleError(f"{str(path)!r} lacks the header field 'format_version'; it is damaged")
    fv = header["format_version"]
    if not isinstance(fv, int) or isinstance(fv, bool) or fv < 1:
        raise _field_error(path, "format_version", "an integer >= 1", fv)
    if fv > FORMAT_VERSION:
        raise BundleError(
            f"{str(path)!r} uses bundle format version {fv}, newer than this bayes_intent "
            f"reads ({FORMAT_VERSION}); upgrade bayes_intent"
        )
    for key in _FIELDS[fv]:
        if key not in header:
            raise BundleError(f"{str(path)!r} lacks the header field {key!r}; it is damaged")
    _check_fields(header, path)
    if fv >= 2 and json_digest(header, "header_sha256") != header["header_sha256"]:
        raise BundleError(
            f"{str(path)!r}: the header does not match its checksum (field 'header_sha256'); "
            "a field was edited or the file is damaged. Save the object again"
        )
    _check_kind(header, path, kinds, max_version)
    return header


def _read_bytes(json_path: Path) -> bytes:
    try:
        return json_path.read_bytes()
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError) as exc:
        raise FileNotFoundError(f"no bundle header at {str(json_path)!r}") from exc


def _changed(json_path: Path, raw: bytes) -> bool:
    try:
        return json_path.read_bytes() != raw
    except OSError:
        return True


def read_header(
    path: str | os.PathLike[str],
    *,
    kinds: tuple[str, ...] | None = None,
    max_version: int | None = None,
) -> dict[str, Any]:
    """Read and check a bundle's JSON header without loading its arrays.

    Parameters
    ----------
    path : str or path-like
        Bundle stem or either of its files.
    kinds : tuple of str, optional
        Accepted values of the header's ``kind``; anything else raises `BundleError`.
    max_version : int, optional
        Newest schema version the caller understands.

    Returns
    -------
    dict
        The header (``kind``, ``version``, ``meta``, ``arrays``, ...), every field checked.

    Examples
    --------
    >>> read_header("model")["kind"]  # doctest: +SKIP
    'GaussianHMM'
    """
    json_path, _ = bundle_paths(path)
    return _parse_header(_read_bytes(json_path), json_path, kinds, max_version)


def read_bundle(
    path: str | os.PathLike[str],
    *,
    kinds: tuple[str, ...] | None = None,
    max_version: int | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a bundle, checking header fields, checksums, kind, version and array listing.

    A concurrent save of the same name is tolerated: the reader returns the bundle as it
    was before or after that save.

    Parameters
    ----------
    path : str or path-like
        Bundle stem or either of its files.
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

    Examples
    --------
    >>> header, arrays = read_bundle("model")  # doctest: +SKIP
    """
    json_path, _ = bundle_paths(path)
    for _ in range(_READ_ATTEMPTS):
        raw = _read_bytes(json_path)
        header = _parse_header(raw, json_path, kinds, max_version)
        npz_path = _array_path(header, json_path)
        try:
            # One read: the bytes checked are the bytes parsed, whatever happens to the file.
            payload = npz_path.read_bytes()
        except FileNotFoundError:
            if _changed(json_path, raw):
                continue
            raise BundleError(
                f"the array file {str(npz_path)!r} of this bundle is missing"
            ) from None
        if hashlib.sha256(payload).hexdigest() != header["sha256"]:
            if _changed(json_path, raw):
                continue
            raise BundleError(
                f"the array file {str(npz_path)!r} does not match its header's checksum; it is "
                "damaged or belongs to another bundle"
            )
        break
    else:
        raise BundleError(
            f"{str(json_path)!r} changed {_READ_ATTEMPTS} times while it was being read; "
            "another process keeps saving it. Load it again when that is done"
        )
    try:
        with np.load(io.BytesIO(payload), allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as exc:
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
