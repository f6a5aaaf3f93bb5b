"""Data-set folders: one bundle per recording plus a JSON manifest that lists them.

The manifest (version 2) carries a SHA-256 of a canonical serialization of its other fields,
so an edited or damaged manifest is refused rather than loading recordings in the wrong
order or with wrong metadata; version-1 manifests (no checksum) are still read.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from bayes_intent._atomic import atomic_write
from bayes_intent._io import BundleError, is_plain_name
from bayes_intent._json import json_digest, parse_json, to_json
from bayes_intent.data.recording import Recording

__all__ = ["MANIFEST", "load_dataset", "save_dataset"]

MANIFEST = "manifest.json"
FORMAT_NAME = "bayes_intent-dataset"
VERSION = 2


def save_dataset(
    recordings: Iterable[Recording],
    folder: str | os.PathLike[str],
    *,
    meta: Mapping[str, Any] | None = None,
    overwrite: bool = False,
) -> Path:
    """Write recordings to a folder with a manifest.

    Parameters
    ----------
    recordings : iterable of Recording
        The recordings, saved in order as ``rec_00000``, ``rec_00001`` ...
    folder : str or path-like
        Target folder; created if needed.
    meta : dict, optional
        JSON-serializable metadata of the whole data set (scenario, generator settings ...).
    overwrite : bool, default False
        Replace an existing manifest in ``folder``; otherwise that is an error.

    Returns
    -------
    Path
        The manifest's path.
    """
    recs = list(recordings)
    for i, r in enumerate(recs):
        if not isinstance(r, Recording):
            raise TypeError(
                f"`recordings` must hold Recording objects; item {i} is {type(r).__name__}"
            )
    if meta is None:
        meta = {}
    if not isinstance(meta, Mapping):
        raise TypeError(f"`meta` must be a dict; got {type(meta).__name__}")
    try:
        clean_meta = to_json(meta, "meta")
    except (TypeError, ValueError) as exc:
        raise TypeError(f"`meta` must be JSON-serializable; {exc}") from exc
    root = Path(folder)
    manifest = root / MANIFEST
    if manifest.exists() and not overwrite:
        raise FileExistsError(
            f"`folder` {str(root)!r} already holds a data set; pass overwrite=True to replace it"
        )
    root.mkdir(parents=True, exist_ok=True)
    entries: list[dict[str, Any]] = []
    for i, r in enumerate(recs):
        stem = f"rec_{i:05d}"
        r.save(root / stem)
        entries.append(
            {
                "file": stem,
                "n_samples": r.n_samples,
                **{k: r.meta[k] for k in ("scenario", "user", "trial") if k in r.meta},
            }
        )
    doc: dict[str, Any] = {
        "format": FORMAT_NAME,
        "version": VERSION,
        "n_recordings": len(recs),
        "meta": clean_meta,
        "recordings": to_json(entries, "recordings"),
    }
    doc["sha256"] = json_digest(doc, "sha256")
    atomic_write(manifest, (json.dumps(doc, indent=2) + "\n").encode("utf-8"))
    return manifest


def read_manifest(folder: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and check a data set's manifest.

    Parameters
    ----------
    folder : str or path-like
        The data-set folder.

    Returns
    -------
    dict
        The manifest (``version``, ``meta``, ``recordings`` ...).
    """
    root = Path(folder)
    if not root.is_dir():
        raise FileNotFoundError(f"`folder` {str(root)!r} does not exist or is not a folder")
    manifest = root / MANIFEST
    if not manifest.is_file():
        raise FileNotFoundError(
            f"`folder` {str(root)!r} has no {MANIFEST}; it is not a data set written by "
            "save_dataset"
        )
    doc = parse_json(manifest.read_bytes(), manifest)
    if not isinstance(doc, dict) or doc.get("format") != FORMAT_NAME:
        raise BundleError(f"{str(manifest)!r} is not a bayes_intent data-set manifest")
    version = doc.get("version")
    if (
        not isinstance(version, int)
        or isinstance(version, bool)
        or version < 1
        or not isinstance(doc.get("recordings"), list)
    ):
        raise BundleError(f"{str(manifest)!r} lacks a valid 'version' or 'recordings'; damaged")
    if version > VERSION:
        raise BundleError(
            f"{str(manifest)!r} has data-set version {version}, newer than this "
            f"bayes_intent reads ({VERSION}); upgrade bayes_intent"
        )
    if version >= 2 and doc.get("sha256") != json_digest(doc, "sha256"):
        raise BundleError(
            f"{str(manifest)!r} does not match its checksum (field 'sha256'); it was edited "
            "or is damaged. Save the data set again"
        )
    if not isinstance(doc.get("meta", {}), dict):
        raise BundleError(f"{str(manifest)!r} has a 'meta' that is not a JSON object; damaged")
    n = doc.get("n_recordings", len(doc["recordings"]))
    if isinstance(n, bool) or not isinstance(n, int) or n != len(doc["recordings"]):
        raise BundleError(f"{str(manifest)!r} lists fewer recordings than it declares; damaged")
    for e in doc["recordings"]:
        if (
            not isinstance(e, dict)
            or not isinstance(e.get("file"), str)
            or not is_plain_name(e["file"])
            or not (
                "n_samples" not in e
                or (isinstance(e["n_samples"], int) and not isinstance(e["n_samples"], bool))
            )
        ):
            raise BundleError(f"{str(manifest)!r} has an invalid recording entry {e!r}")
    return doc


def load_dataset(folder: str | os.PathLike[str]) -> list[Recording]:
    """Read every recording of a data-set folder, in manifest order.

    Parameters
    ----------
    folder : str or path-like
        A folder written by `save_dataset`.

    Returns
    -------
    list of Recording
    """
    root = Path(folder)
    doc = read_manifest(root)
    out = []
    for e in doc["recordings"]:
        stem = root / e["file"]
        try:
            rec = Recording.load(stem)
        except FileNotFoundError as exc:
            raise BundleError(
                f"data set {str(root)!r} lists {e['file']!r} but its files are missing"
            ) from exc
        if "n_samples" in e and rec.n_samples != e["n_samples"]:
            raise BundleError(
                f"{e['file']!r} has {rec.n_samples} samples, the manifest says {e['n_samples']}"
            )
        out.append(rec)
    return out
