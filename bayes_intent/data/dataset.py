"""Data-set folders: one bundle per recording plus a JSON manifest that lists them."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from bayes_intent._io import BundleError
from bayes_intent.data.recording import Recording

__all__ = ["MANIFEST", "load_dataset", "save_dataset"]

MANIFEST = "manifest.json"
FORMAT_NAME = "bayes_intent-dataset"
VERSION = 1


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
    doc = {
        "format": FORMAT_NAME,
        "version": VERSION,
        "n_recordings": len(recs),
        "meta": dict(meta),
        "recordings": entries,
    }
    try:
        text = json.dumps(doc, indent=2, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"`meta` must be JSON-serializable; {exc}") from exc
    tmp = manifest.with_name(MANIFEST + ".tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    os.replace(tmp, manifest)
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
    try:
        doc = json.loads(manifest.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BundleError(f"{str(manifest)!r} is not valid JSON ({exc}); it is damaged") from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT_NAME:
        raise BundleError(f"{str(manifest)!r} is not a bayes_intent data-set manifest")
    if not isinstance(doc.get("version"), int) or not isinstance(doc.get("recordings"), list):
        raise BundleError(f"{str(manifest)!r} lacks a valid 'version' or 'recordings'; damaged")
    if doc["version"] > VERSION:
        raise BundleError(
            f"{str(manifest)!r} has data-set version {doc['version']}, newer than this "
            f"bayes_intent reads ({VERSION}); upgrade bayes_intent"
        )
    if doc.get("n_recordings", len(doc["recordings"])) != len(doc["recordings"]):
        raise BundleError(f"{str(manifest)!r} lists fewer recordings than it declares; damaged")
    for e in doc["recordings"]:
        if not isinstance(e, dict) or not isinstance(e.get("file"), str) or "/" in e["file"]:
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
