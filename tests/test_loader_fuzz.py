"""Fuzz every loader: damaged files give a clear error naming the file, never a wrong object.

Each saved artifact is damaged many ways (random byte flips, truncations, JSON edits of its
headers) with a fixed seed. A load then either raises the loader's documented error, whose
message names the damaged file, or returns an object equal to the one that was saved (a
damage that changed nothing, such as a space turned into a tab). Any other exception, or a
different object, fails the test.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import bayes_intent
from bayes_intent._io import BundleError, read_bundle
from bayes_intent.data import Recording, load_dataset, save_dataset
from bayes_intent.hmm import GMMHMM, CategoricalHMM, GaussianHMM
from bayes_intent.recognize.classifier import HMMClassifier
from bayes_intent.recognize.spotting import GestureSpotter
from bayes_intent.recognize.task import TaskRecognizer
from bayes_intent.reports import (
    PosteriorFileError,
    load_posterior,
    posterior_digest,
    save_posterior,
)
from bayes_intent.reports.files import DIGEST_ATTR

SEED = 20261218
_ODD_VALUES = [None, -1, 0, 1.5, "abc", "", [], {}, True, "../x.npz", 10**20, [1, 2], {"a": 1}]


# ------------------------------------------------------------------ artifacts
def _labelled(rng, n_seq):
    """Sequences of 2-D frames from two well-separated units, with their frame labels."""
    seqs, labels = [], []
    for _ in range(n_seq):
        xs, labs = [], []
        for name in rng.permutation(["A", "B", "A"]):
            n = int(rng.integers(8, 12))
            xs.append(rng.normal(0.0 if name == "A" else 6.0, 0.5, size=(n, 2)))
            labs += [name] * n
        seqs.append(np.concatenate(xs))
        labels.append(np.array(labs))
    return seqs, labels


def _gaussian():
    return GaussianHMM.from_params(
        [0.6, 0.4], [[0.9, 0.1], [0.2, 0.8]], [[0.0, 1.0], [2.0, 3.0]], [[1.0, 2.0], [0.5, 0.5]]
    )


def _gmm():
    return GMMHMM.from_params(
        [1.0, 0.0],
        [[0.5, 0.5], [0.0, 1.0]],
        [[0.3, 0.7], [0.5, 0.5]],
        [[[0.0], [1.0]], [[2.0], [3.0]]],
        [[[1.0], [0.5]], [[0.2], [0.3]]],
    )


def _categorical():
    return CategoricalHMM.from_params(
        [0.5, 0.5], [[0.7, 0.3], [0.4, 0.6]], [[0.2, 0.8], [0.9, 0.1]]
    )


def _classifier():
    rng = np.random.default_rng(SEED)
    whole = [rng.normal(c, 0.5, size=(15, 2)) for c in (0.0, 6.0) for _ in range(2)]
    return HMMClassifier(GaussianHMM(2, n_iter=2, tol=0.0, random_state=0)).fit(
        whole, ["lo", "lo", "hi", "hi"]
    )


def _task():
    seqs, labels = _labelled(np.random.default_rng(SEED), 4)
    return TaskRecognizer(n_states=2, n_iter=1, n_embedded=1, random_state=0).fit(seqs, labels)


def _spotter():
    seqs, labels = _labelled(np.random.default_rng(SEED), 4)
    return GestureSpotter(2, garbage="threshold", n_iter=1, random_state=0).fit(seqs, labels)


def _mixture():
    from bayes_intent.mixture import GaussianMixture

    rng = np.random.default_rng(SEED)
    X = np.concatenate([rng.normal(c, 0.5, size=(30, 2)) for c in (0.0, 5.0)])
    return GaussianMixture(2, random_state=0).fit(X)


def _activity():
    from bayes_intent.recognize import ActivityRecognizer

    seqs, labels = _labelled(np.random.default_rng(SEED), 4)
    return ActivityRecognizer(2, window=5, hop=5, random_state=0).fit(seqs, labels)


def _affordance():
    from bayes_intent.affordance import AffordanceNetwork

    rng = np.random.default_rng(SEED)
    data = {
        "A": rng.choice(["x", "y"], 40),
        "B": rng.choice(["u", "v", "w"], 40),
    }
    return AffordanceNetwork([("A", "B")]).fit(data)


# Built inside the test, not at collection, so collecting the suite fits nothing.
_MODELS = {
    "GaussianMixture": _mixture,
    "ActivityRecognizer": _activity,
    "AffordanceNetwork": _affordance,
    "GaussianHMM": _gaussian,
    "GMMHMM": _gmm,
    "CategoricalHMM": _categorical,
    "HMMClassifier": _classifier,
    "TaskRecognizer": _task,
    "GestureSpotter": _spotter,
}


def _recording(seed):
    rng = np.random.default_rng(seed)
    n = 12
    return Recording(
        np.arange(n) / 10.0,
        rng.normal(size=(n, 2)),
        ["a", "b"],
        ["m", "N"],
        10.0,
        labels=np.where(np.arange(n) < 6, "reach", "grasp"),
        meta={"user": seed, "scenario": "fuzz", "gain": 0.5},
    )


def _posterior_tree() -> xr.DataTree:
    rng = np.random.default_rng(SEED)
    mu = rng.normal(size=(2, 20))
    mu[1, 7] = 1234.5678  # a value the tests can find in the file's bytes
    post = xr.Dataset(
        {"mu": (("chain", "draw"), mu), "p": (("chain", "draw", "state"), rng.random((2, 20, 3)))},
        coords={"state": ["rest", "reach", "grasp"]},
    )
    stats = xr.Dataset({"diverging": (("chain", "draw"), np.zeros((2, 20), dtype=bool))})
    return xr.DataTree.from_dict({"posterior": post, "sample_stats": stats})


# ------------------------------------------------------------------ damage
def _json_paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _json_paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _json_paths(v, (*prefix, i))


def _edit_json(raw: bytes, rng) -> bytes | None:
    """Replace, delete or add one value anywhere in a JSON document."""
    doc = json.loads(raw)
    paths = [p for p in _json_paths(doc) if p]
    path = paths[int(rng.integers(len(paths)))]
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    op = rng.choice(["replace", "delete", "add"])
    if op == "replace":
        parent[path[-1]] = _ODD_VALUES[int(rng.integers(len(_ODD_VALUES)))]
    elif op == "delete":
        del parent[path[-1]]
    elif isinstance(parent, dict):
        parent["extra"] = "x"
    else:
        parent.append(1)
    out = json.dumps(doc, indent=2, sort_keys=True).encode()
    return None if json.loads(out) == json.loads(raw) else out


def _damages(files: dict[Path, bytes], rng, n: int):
    """``n`` (file, description, damaged bytes) triples over ``files``."""
    names = sorted(files)
    out = []
    while len(out) < n:
        path = names[int(rng.integers(len(names)))]
        raw = files[path]
        op = rng.choice(
            ["flip", "truncate", "edit"] if path.suffix == ".json" else ["flip", "truncate"]
        )
        if op == "flip":
            at = int(rng.integers(len(raw)))
            bad = bytearray(raw)
            bad[at] ^= int(rng.integers(1, 256))
            out.append((path, f"flip byte {at}", bytes(bad)))
        elif op == "truncate":
            keep = int(rng.integers(len(raw)))
            out.append((path, f"truncate to {keep}", raw[:keep]))
        else:
            edited = _edit_json(raw, rng)
            if edited is not None:
                out.append((path, "edit JSON", edited))
    return out


def _snapshot(folder: Path) -> dict[Path, bytes]:
    return {p: p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _fuzz(folder: Path, load, same, error, n: int, seed: int) -> dict[str, int]:
    """Damage each case, load, check, restore; return how many cases ended each way."""
    files = _snapshot(folder)
    original = load()
    counts = {"refused": 0, "unchanged": 0}
    for path, what, bad in _damages(files, np.random.default_rng(seed), n):
        path.write_bytes(bad)
        try:
            try:
                obj = load()
            except error as exc:
                assert str(folder) in str(exc), (
                    f"{what} of {path.name}: message names no file: {exc}"
                )
                counts["refused"] += 1
            else:
                assert same(obj, original), f"{what} of {path.name} loaded a different object"
                counts["unchanged"] += 1
        finally:
            path.write_bytes(files[path])
        assert _snapshot(folder) == files
    return counts


# ------------------------------------------------------------------ oracles
def _contents(obj, folder: Path):
    """Kind, metadata and arrays an object saves: equal contents mean an equal object."""
    header, arrays = read_bundle(obj.save(folder / "again"))
    for p in folder.glob("again*"):
        p.unlink()
    return header["kind"], header["version"], header["meta"], arrays


def _same_bundle(a, b, scratch: Path) -> bool:
    ka, va, ma, xa = _contents(a, scratch)
    kb, vb, mb, xb = _contents(b, scratch)
    return (
        (ka, va, ma) == (kb, vb, mb)
        and xa.keys() == xb.keys()
        and all(xa[k].dtype == xb[k].dtype and np.array_equal(xa[k], xb[k]) for k in xa)
    )


# ------------------------------------------------------------------ tests
@pytest.mark.parametrize("kind", sorted(_MODELS))
def test_damaged_model_bundles_are_refused(tmp_path, kind):
    model = _MODELS[kind]()
    assert type(model).__name__ == kind
    folder, scratch = tmp_path / "saved", tmp_path / "scratch"
    scratch.mkdir()
    path = model.save(folder / "model")
    counts = _fuzz(
        folder,
        lambda: bayes_intent.load(path),
        lambda a, b: _same_bundle(a, b, scratch),
        BundleError,
        n=40,
        seed=SEED + sorted(_MODELS).index(kind),
    )
    assert counts["refused"] >= 36, counts  # only a harmless change may load


def test_damaged_recordings_are_refused(tmp_path):
    folder = tmp_path / "saved"
    _recording(0).save(folder / "rec")
    counts = _fuzz(
        folder, lambda: Recording.load(folder / "rec"), Recording.__eq__, BundleError, 60, SEED
    )
    assert counts["refused"] >= 55, counts


def test_damaged_datasets_are_refused(tmp_path):
    folder = tmp_path / "ds"
    save_dataset([_recording(i) for i in range(3)], folder, meta={"seed": 3})
    counts = _fuzz(folder, lambda: load_dataset(folder), list.__eq__, BundleError, 60, SEED + 1)
    assert counts["refused"] >= 55, counts


def _same_structure(a: xr.DataTree, b: xr.DataTree) -> bool:
    """Same groups, variables, dimensions, shapes and dtypes."""

    def shape(t):
        return {
            (g, v): (d.dims, d.shape, d.dtype)
            for g in t.children
            for v, d in t[g].to_dataset().data_vars.items()
        }

    return sorted(a.children) == sorted(b.children) and shape(a) == shape(b)


# h5netcdf's File.__del__ trips over a file it failed to open (AttributeError '_writable');
# that is reported as unraisable during garbage collection, after our error was raised.
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_damaged_posterior_files_are_refused(tmp_path):
    folder = tmp_path / "saved"
    folder.mkdir()
    tree = _posterior_tree()
    path = save_posterior(tree, folder / "post.nc")
    assert tree.attrs == {}  # the caller's tree is not changed
    back = load_posterior(path)
    assert back.attrs.pop(DIGEST_ATTR) == posterior_digest(tree)
    assert back.identical(tree)
    counts = _fuzz(
        folder,
        lambda: load_posterior(path),
        xr.DataTree.identical,
        PosteriorFileError,
        80,
        SEED + 2,
    )
    assert counts["refused"] >= 40, counts


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_damaged_plain_netcdf_posteriors_fail_clearly_or_keep_their_structure(tmp_path):
    folder = tmp_path / "saved"
    folder.mkdir()
    path = folder / "post.nc"
    _posterior_tree().to_netcdf(path, engine="h5netcdf")  # no checksum of the values

    def same(obj, orig):
        return obj.identical(orig) or _same_structure(obj, orig)

    counts = _fuzz(folder, lambda: load_posterior(path), same, PosteriorFileError, 40, SEED + 3)
    assert counts["refused"] >= 20, counts


def test_a_changed_value_in_a_saved_posterior_is_caught_by_its_checksum(tmp_path):
    path = save_posterior(_posterior_tree(), tmp_path / "post.nc")
    raw = path.read_bytes()
    marker = np.float64(1234.5678).tobytes()
    assert raw.count(marker) == 1
    path.write_bytes(raw.replace(marker, np.float64(1234.0).tobytes()))
    with pytest.raises(PosteriorFileError, match=f"{path}.*does not match its checksum"):
        load_posterior(path)
    plain = tmp_path / "plain.nc"  # the same damage in a plain file goes unnoticed
    _posterior_tree().to_netcdf(plain, engine="h5netcdf")
    plain.write_bytes(plain.read_bytes().replace(marker, np.float64(1234.0).tobytes()))
    assert float(load_posterior(plain)["posterior"]["mu"][1, 7]) == 1234.0


def test_a_posterior_file_without_a_posterior_group_is_refused(tmp_path):
    path = tmp_path / "other.nc"
    xr.DataTree.from_dict({"data": xr.Dataset({"x": ("i", np.arange(3))})}).to_netcdf(
        path, engine="h5netcdf"
    )
    with pytest.raises(PosteriorFileError, match=f"{path}.*has no 'posterior' group"):
        load_posterior(path)
    path.write_bytes(b"not a netCDF file")
    with pytest.raises(PosteriorFileError, match=f"{path}.*is not a readable netCDF posterior"):
        load_posterior(path)
    with pytest.raises(TypeError, match="`idata` must be an xarray.DataTree; got dict"):
        save_posterior({}, tmp_path / "x.nc")
