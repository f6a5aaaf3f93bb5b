"""The bundle writer/reader: atomic pairs, concurrent saves, crashes, header checks, metadata."""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import re
import time

import numpy as np
import pytest

import bayes_intent
from bayes_intent import _atomic, _io
from bayes_intent._io import (
    BundleError,
    bundle_files,
    bundle_paths,
    read_bundle,
    read_header,
    write_bundle,
)
from bayes_intent._json import json_digest, to_json
from bayes_intent._registry import bundle_parts, load_part
from bayes_intent.data import Recording
from bayes_intent.hmm import GaussianHMM


def _model(value: float) -> GaussianHMM:
    """A one-state model whose mean and variance both encode ``value`` (so halves differ)."""
    return GaussianHMM.from_params([1.0], [[1.0]], [[value]], [[1.0 + abs(value)]])


def _value(model: GaussianHMM) -> float:
    """The value `_model` encoded, after checking the two arrays agree (a whole object)."""
    mean = float(model.emission_.to_arrays()["means"][0, 0])
    var = float(model.emission_.to_arrays()["covars"][0, 0])
    assert var == 1.0 + abs(mean), "arrays of two different saves were mixed"
    return mean


def _files(folder):
    return sorted(p.name for p in folder.iterdir())


# ------------------------------------------------------------------ concurrent processes
def _writer(folder: str, writer: int, n: int) -> list[str]:
    errors = []
    for i in range(n):
        try:
            _model(1000.0 * (writer + 1) + i).save(os.path.join(folder, "m"))
        except Exception as exc:  # every failure is reported to the parent
            errors.append(repr(exc))
    return errors


def _reader(folder: str, n: int) -> list[str]:
    errors = []
    for _ in range(n):
        try:
            value = _value(bayes_intent.load(os.path.join(folder, "m")))
            if not (value == -1.0 or (1000.0 <= value < 3000.0 and value % 1000 < 50)):
                errors.append(f"loaded a value no save wrote: {value}")
        except Exception as exc:
            errors.append(repr(exc))
    return errors


def test_concurrent_saves_and_loads_of_one_name(tmp_path):
    _model(-1.0).save(tmp_path / "m")
    n = 50
    ctx = multiprocessing.get_context("spawn")  # never fork a process that may hold threads
    with ctx.Pool(4) as pool:
        jobs = [pool.apply_async(_writer, (str(tmp_path), w, n)) for w in range(2)]
        jobs += [pool.apply_async(_reader, (str(tmp_path), n)) for _ in range(2)]
        # The timeout only turns a hang (a deadlock on the commit lock) into a failure.
        results = [job.get(timeout=600) for job in jobs]
    errors = [e for result in results for e in result]
    assert errors == [], f"{len(errors)} of {4 * n} saves/loads failed: {errors[:3]}"
    final = _value(bayes_intent.load(tmp_path / "m"))
    assert final in {1000.0 + n - 1, 2000.0 + n - 1}  # the last save of one of the writers
    # Every superseded array file was removed by the save that replaced it; no temporaries.
    assert _files(tmp_path) == sorted(["m.json", bundle_files(tmp_path / "m")[1].name])


def test_a_reader_retries_when_a_save_replaces_the_header_under_it(tmp_path, monkeypatch):
    _model(1.0).save(tmp_path / "m")
    parse = _io._parse_header
    calls = []

    def parse_then_resave(raw, path, *args):
        header = parse(raw, path, *args)
        if not calls:  # between reading the header and its array file, another save lands
            calls.append(1)
            _model(2.0).save(tmp_path / "m")
        return header

    monkeypatch.setattr(_io, "_parse_header", parse_then_resave)
    header, arrays = read_bundle(tmp_path / "m")
    assert arrays["emission.means"][0, 0] == 2.0
    assert header["npz"] == bundle_files(tmp_path / "m")[1].name


# ------------------------------------------------------------------ crashes
class _Crash(Exception):
    pass


def _inject(monkeypatch, crash_at: int | None, log: list):
    """Count os.open/write/fsync/replace; at step ``crash_at`` fail (a write tears halfway)."""
    real = {name: getattr(os, name) for name in ("open", "write", "fsync", "replace")}

    def wrap(name):
        def step(*args, **kwargs):
            log.append((name, args))
            if len(log) - 1 == crash_at:
                if name == "write":
                    real["write"](args[0], bytes(args[1][: len(args[1]) // 2]))
                raise _Crash(f"crash at step {crash_at} ({name})")
            return real[name](*args, **kwargs)

        return step

    for name in real:
        monkeypatch.setattr(os, name, wrap(name))


def _steps_of_a_save(tmp_path, monkeypatch):
    _model(1.0).save(tmp_path / "m")
    log: list = []
    with monkeypatch.context() as m:
        _inject(m, None, log)
        _model(2.0).save(tmp_path / "m")
    commit = next(
        i
        for i, (name, args) in enumerate(log)
        if name == "replace" and str(args[1]) == str(tmp_path / "m.json")
    )
    return len(log), commit


@pytest.mark.parametrize("hard", [False, True], ids=["error", "hard-crash"])
def test_a_crash_at_any_step_keeps_a_whole_model(tmp_path, monkeypatch, hard):
    n_steps, commit = _steps_of_a_save(tmp_path / "dry", monkeypatch)
    # open, write, fsync, replace for each file (13 on Linux: also folder fsyncs and the lock)
    assert n_steps >= 8 and commit < n_steps - 1  # crashes after the commit are tried too
    for k in range(n_steps):
        folder = tmp_path / f"k{k}"
        _model(1.0).save(folder / "m")
        with monkeypatch.context() as m:
            if hard:  # a killed process cleans nothing up
                m.setattr(_atomic, "unlink_quietly", lambda path: None)
            _inject(m, k, [])
            with pytest.raises(_Crash):
                _model(2.0).save(folder / "m")
        expected = 2.0 if k > commit else 1.0  # the header replace itself fails at k == commit
        assert _value(bayes_intent.load(folder / "m")) == expected, f"crash at step {k}"
        named = bundle_files(folder / "m")[1].name
        if not hard:
            assert _files(folder) == sorted(["m.json", named]), f"crash at step {k}"
        # A later save neither trips on what is left nor keeps it once it is old.
        assert _value(bayes_intent.load(_model(2.5).save(folder / "m"))) == 2.5
        with monkeypatch.context() as m:
            m.setattr(_io, "_ORPHAN_AGE", -1.0)
            path = _model(3.0).save(folder / "m")
        assert _value(bayes_intent.load(path)) == 3.0
        assert _files(folder) == sorted(["m.json", bundle_files(path)[1].name]), k


def test_young_leftovers_are_kept_for_a_save_in_progress(tmp_path):
    path = _model(1.0).save(tmp_path / "m")
    foreign = tmp_path / f"m.{'a' * 32}.npz"  # as if another process is about to commit it
    foreign.write_bytes(b"x")
    _model(2.0).save(path)
    assert foreign.exists()
    os.utime(foreign, (time.time() - 3600, time.time() - 3600))
    _model(3.0).save(path)
    assert not foreign.exists()


def test_a_save_never_removes_files_that_are_not_its_own(tmp_path):
    keep = [tmp_path / "notes.npz", tmp_path / "m.backup.npz", tmp_path / "mm.npz"]
    for p in keep:
        p.write_bytes(b"x")
        os.utime(p, (0, 0))
    for v in (1.0, 2.0, 3.0):
        _model(v).save(tmp_path / "m")
    assert all(p.exists() for p in keep)


def test_a_failed_save_writes_nothing(tmp_path):
    _model(1.0).save(tmp_path / "m")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    with pytest.raises(TypeError, match=r"`meta\['bad'\]\[1\]` must be JSON-serializable"):
        write_bundle(tmp_path / "m", kind="X", version=1, meta={"bad": [1, object()]}, arrays={})
    with pytest.raises(TypeError, match="dtype object"):
        write_bundle(tmp_path / "m", kind="X", version=1, meta={}, arrays={"a": np.array([None])})
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


# ------------------------------------------------------------------ layout and format 1
def test_all_names_of_a_bundle_load_it(tmp_path):
    path = _model(4.0).save(tmp_path / "m")
    npz = bundle_files(path)[1]
    assert npz.parent == path.parent and npz.name.startswith("m.") and npz.name != "m.npz"
    for name in ("m", "m.json", "m.npz", npz.name):
        assert bundle_paths(tmp_path / name)[0] == path
        assert _value(bayes_intent.load(tmp_path / name)) == 4.0


def _write_format_1(stem, model):
    """A bundle exactly as format version 1 wrote it: stem.npz, no header checksum."""
    meta, arrays = model._bundle_parts()
    with open(stem.with_name(stem.name + ".npz"), "wb") as fh:
        np.savez(fh, **arrays)
    header = {
        "format": _io.FORMAT_NAME,
        "format_version": 1,
        "kind": type(model).__name__,
        "version": 1,
        "meta": meta,
        "arrays": {k: {"shape": list(v.shape), "dtype": v.dtype.str} for k, v in arrays.items()},
        "npz": stem.name + ".npz",
        "sha256": hashlib.sha256(stem.with_name(stem.name + ".npz").read_bytes()).hexdigest(),
    }
    stem.with_name(stem.name + ".json").write_text(json.dumps(header, indent=2, sort_keys=True))


def test_format_1_bundles_still_load_and_are_replaced_cleanly(tmp_path):
    _write_format_1(tmp_path / "m", _model(7.0))
    assert _value(bayes_intent.load(tmp_path / "m")) == 7.0
    path = _model(8.0).save(tmp_path / "m")
    assert _value(bayes_intent.load(path)) == 8.0
    assert _files(tmp_path) == sorted(["m.json", bundle_files(path)[1].name])  # m.npz removed


# ------------------------------------------------------------------ header checks
def _header(tmp_path):
    path = _model(1.0).save(tmp_path / "m")
    return path, json.loads(path.read_text())


def _edit(path, header, **changes):
    header.update(changes)
    path.write_text(json.dumps(header))


def test_changed_kind_fails_the_header_checksum(tmp_path):
    path, header = _header(tmp_path)
    _edit(path, header, kind="GMMHMM")
    with pytest.raises(BundleError, match=f"{path}.*'header_sha256'"):
        bayes_intent.load(path)


def test_changed_kind_with_a_valid_checksum_is_refused_by_the_class(tmp_path):
    path, header = _header(tmp_path)
    header["kind"] = "GMMHMM"
    header["header_sha256"] = json_digest(header, "header_sha256")
    path.write_text(json.dumps(header))
    with pytest.raises(
        BundleError, match="a GMMHMM has a 'gmm' emission; the file holds a 'gaussian'"
    ):
        bayes_intent.load(path)
    with pytest.raises(BundleError, match="expected one of \\['Recording'\\]"):
        Recording.load(path)


def test_any_edited_value_fails_the_header_checksum(tmp_path):
    path, header = _header(tmp_path)
    header["meta"]["params"]["n_iter"] = 11
    path.write_text(json.dumps(header))
    with pytest.raises(BundleError, match="does not match its checksum"):
        bayes_intent.load(path)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("version", "abc"),
        ("version", None),
        ("version", -1),
        ("version", 1.5),
        ("version", True),
        ("format_version", "2"),
        ("format_version", None),
        ("kind", 3),
        ("kind", ""),
        ("meta", [1]),
        ("arrays", []),
        ("npz", "../m.npz"),
        ("npz", "/tmp/m.npz"),
        ("npz", "sub/m.npz"),
        ("npz", "..\\m.npz"),
        ("npz", ".."),
        ("npz", 5),
        ("npz", "m.json"),
        ("sha256", 123),
        ("sha256", ["a"]),
        ("sha256", "abc"),
        ("header_sha256", None),
        ("header_sha256", "F" * 64),
    ],
)
def test_bad_header_fields_name_the_file_and_field(tmp_path, field, value):
    path, header = _header(tmp_path)
    _edit(path, header, **{field: value})
    with pytest.raises(BundleError, match=f"{path}.*header field '{field}' must be"):
        bayes_intent.load(path)


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ({"shape": [-1], "dtype": "<f8"}, "['shape']"),
        ({"shape": [1.0], "dtype": "<f8"}, "['shape']"),
        ({"shape": "1", "dtype": "<f8"}, "['shape']"),
        ({"shape": [1], "dtype": "|O"}, "['dtype']"),
        ({"shape": [1], "dtype": "nonsense"}, "['dtype']"),
        ({"shape": [1], "dtype": 8}, "['dtype']"),
        ({"shape": [1]}, ""),
        ([1], ""),
    ],
)
def test_bad_array_specs_name_the_array(tmp_path, spec, field):
    path, header = _header(tmp_path)
    header["arrays"]["startprob"] = spec
    path.write_text(json.dumps(header))
    with pytest.raises(BundleError, match=re.escape(f"header field \"arrays['startprob']{field}")):
        read_header(path)


@pytest.mark.parametrize(
    "field",
    ["format_version", "kind", "version", "meta", "arrays", "npz", "sha256", "header_sha256"],
)
def test_missing_header_fields_are_named(tmp_path, field):
    path, header = _header(tmp_path)
    del header[field]
    path.write_text(json.dumps(header))
    with pytest.raises(BundleError, match=f"{path}.*lacks the header field '{field}'"):
        read_header(path)


def test_newer_format_and_non_json_constants_are_refused(tmp_path):
    path, header = _header(tmp_path)
    _edit(path, header, format_version=3)
    with pytest.raises(BundleError, match="bundle format version 3, newer"):
        read_header(path)
    path.write_text(path.read_text().replace('"format_version": 3', '"format_version": NaN'))
    with pytest.raises(BundleError, match="not valid JSON .*non-finite number NaN"):
        read_header(path)
    path.write_text('{"format": "bayes_intent-bundle", "format": "bayes_intent-bundle"}')
    with pytest.raises(BundleError, match="not valid JSON .*duplicate key 'format'"):
        read_header(path)


# ------------------------------------------------------------------ metadata and seeds
def test_numpy_scalars_and_tuples_become_plain_json(tmp_path):
    meta = {
        "i": np.int64(3),
        "f": np.float32(0.5),
        "b": np.bool_(True),
        "t": (1, np.int8(2)),
        "s": np.str_("x"),
    }
    path = write_bundle(tmp_path / "x", kind="X", version=1, meta=meta, arrays={})
    back = read_header(path)["meta"]
    assert back == {"i": 3, "f": 0.5, "b": True, "t": [1, 2], "s": "x"}
    assert [type(back[k]) for k in ("i", "f", "b", "s")] == [int, float, bool, str]


def test_metadata_errors_name_the_key():
    with pytest.raises(
        TypeError, match=r"`meta\['a'\]` must have string keys .*; got the key 1 of type int"
    ):
        to_json({"a": {1: 2}})
    with pytest.raises(ValueError, match=r"`meta\['x'\]` must be a finite number"):
        to_json({"x": np.float64("nan")})
    with pytest.raises(
        TypeError, match=r"`meta\['c'\]` must be JSON-serializable .*; got complex 1j"
    ):
        to_json({"c": 1j})


def test_write_bundle_checks_kind_and_version(tmp_path):
    with pytest.raises(TypeError, match="`kind` must be a non-empty string; got 3"):
        write_bundle(tmp_path / "x", kind=3, version=1, meta={}, arrays={})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="`version` must be an integer >= 1; got '1'"):
        write_bundle(tmp_path / "x", kind="X", version="1", meta={}, arrays={})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="`version` must be an integer >= 1; got 0"):
        write_bundle(tmp_path / "x", kind="X", version=0, meta={}, arrays={})
    with pytest.raises(TypeError, match="`meta` must be a dict; got list"):
        write_bundle(tmp_path / "x", kind="X", version=1, meta=[], arrays={})  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_numpy_integer_hyperparameters_and_seed_round_trip(tmp_path):
    X = np.random.default_rng(0).normal(size=(60, 2))
    model = GaussianHMM(np.int64(2), n_iter=np.int64(2), tol=0.0, random_state=np.int64(7)).fit(X)
    path = model.save(tmp_path / "m")
    assert _files(tmp_path) == sorted(["m.json", bundle_files(path)[1].name])
    params = read_header(path)["meta"]["params"]
    assert params["random_state"] == 7 and type(params["random_state"]) is int
    loaded = bayes_intent.load(path)
    assert loaded.random_state == 7 and loaded.n_states == 2 and loaded.n_iter == 2
    assert loaded.score(X) == model.score(X)


def test_a_generator_seed_is_saved_as_none(tmp_path):
    model = _model(1.0)
    model.random_state = np.random.default_rng(1)
    assert read_header(model.save(tmp_path / "m"))["meta"]["params"]["random_state"] is None


# ------------------------------------------------------------------ recordings
def _recording():
    return Recording(np.arange(5) / 10.0, np.ones((5, 2)), ["a", "b"], ["N", "m"], 10.0)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda r: r.data.__setitem__((0, 0), np.nan), "`data` must be finite"),
        (lambda r: r.time.__setitem__(2, 0.0), "`time` must be strictly increasing"),
        (lambda r: setattr(r, "labels", r.labels[:2]), "`labels` must be a 1-D sequence of 5"),
        (lambda r: setattr(r, "rate", -1.0), "`rate` must be a positive finite number"),
        (lambda r: r.meta.__setitem__("x", object()), "`meta` must be JSON-serializable"),
    ],
)
def test_a_recording_edited_into_an_invalid_one_is_not_saved(tmp_path, edit, message):
    good = _recording()
    good.save(tmp_path / "rec")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    rec = _recording()
    edit(rec)
    with pytest.raises((ValueError, TypeError), match=f"this Recording cannot be saved.*{message}"):
        rec.save(tmp_path / "rec")
    with pytest.raises((ValueError, TypeError), match=message):
        rec.save(tmp_path / "other")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert Recording.load(tmp_path / "rec") == good


def test_write_bundle_checks_the_arrays_mapping(tmp_path):
    with pytest.raises(TypeError, match="`arrays` must be a dict of name to array; got list"):
        write_bundle(tmp_path / "x", kind="X", version=1, meta={}, arrays=[])  # type: ignore[arg-type]
    with pytest.raises(
        TypeError, match="`arrays` must have non-empty string names; got the name 3"
    ):
        write_bundle(tmp_path / "x", kind="X", version=1, meta={}, arrays={3: np.zeros(1)})  # type: ignore[dict-item]
    assert list(tmp_path.iterdir()) == []


def test_a_header_that_keeps_changing_is_given_up_on(tmp_path, monkeypatch):
    path = _model(1.0).save(tmp_path / "m")
    bundle_files(path)[1].unlink()
    monkeypatch.setattr(_io, "_changed", lambda json_path, raw: True)
    with pytest.raises(BundleError, match=f"{path}.*changed 8 times while it was being read"):
        read_bundle(path)


def _forge(path, payload: bytes, arrays: dict):
    """Replace a bundle's array file by ``payload`` with a header that vouches for it."""
    header = json.loads(path.read_text())
    npz = path.parent / header["npz"]
    npz.write_bytes(payload)
    header["sha256"] = hashlib.sha256(payload).hexdigest()
    header["arrays"] = arrays
    header["header_sha256"] = json_digest(header, "header_sha256")
    path.write_text(json.dumps(header))
    return npz


def test_array_files_that_match_their_checksum_are_still_checked(tmp_path):
    import io

    path = _model(1.0).save(tmp_path / "m")
    npz = _forge(path, b"not a zip file", {})
    with pytest.raises(BundleError, match=f"cannot read the array file '{npz}'"):
        read_bundle(path)
    buf = io.BytesIO()
    np.savez(buf, a=np.zeros(2))
    _forge(path, buf.getvalue(), {"b": {"shape": [2], "dtype": "<f8"}})
    with pytest.raises(BundleError, match=r"holds arrays \['a'\], its header lists \['b'\]"):
        read_bundle(path)
    _forge(path, buf.getvalue(), {"a": {"shape": [3], "dtype": "<f8"}})
    with pytest.raises(
        BundleError, match=r"array 'a' .* has shape \(2,\) and dtype <f8, its header says \(3,\)"
    ):
        read_bundle(path)


def test_bundle_parts_round_trip_through_load_part_for_containers():
    model = _model(2.5)
    meta, arrays = bundle_parts(model)
    assert _value(load_part("GaussianHMM", meta, arrays)) == 2.5
    with pytest.raises(BundleError, match="`kind` must be a registered bundle kind; got 'Nope'"):
        load_part("Nope", meta, arrays)
