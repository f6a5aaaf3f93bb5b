import json

import numpy as np
import pytest

from bayes_intent._io import BundleError, bundle_files
from bayes_intent.data import Recording, load_dataset, read_manifest, save_dataset, segments


def make(n=20, c=3, seed=0, **kw):
    rng = np.random.default_rng(seed)
    args = dict(
        time=np.arange(n) / 100.0,
        data=rng.normal(size=(n, c)),
        channels=[f"c{i}" for i in range(c)],
        units=["m"] * c,
        rate=100.0,
        labels=np.array(["A"] * (n // 2) + ["BB"] * (n - n // 2)),
        operator_labels=np.array(["A"] * (n // 2 + 1) + ["BB"] * (n - n // 2 - 1)),
        meta={"scenario": "test", "user": 1, "trial": 2, "nested": {"x": [1, 2.5]}},
    )
    args.update(kw)
    return Recording(**args)


def test_fields_and_views():
    r = make()
    assert r.n_samples == 20 and r.n_channels == 3 and len(r) == 20
    assert r.duration == pytest.approx(0.19)
    assert r.labels.dtype.kind == "U" and r.operator_labels.dtype.kind == "U"
    np.testing.assert_array_equal(r.channel("c1"), r.data[:, 1])
    assert r.index(["c2", "c0"]) == [2, 0]
    assert r.segments() == [("A", 0, 10), ("BB", 10, 20)]
    assert r.segments("operator_labels") == [("A", 0, 11), ("BB", 11, 20)]
    assert "n_samples=20" in repr(r)
    with pytest.raises(KeyError, match="not in this recording"):
        r.index("nope")
    with pytest.raises(ValueError, match="`which`"):
        r.segments("x")


def test_default_labels_are_empty_strings():
    r = make(labels=None, operator_labels=None)
    assert r.labels.dtype.kind == "U" and set(r.labels.tolist()) == {""}


def test_object_labels_are_converted():
    r = make(labels=np.array(["A"] * 20, dtype=object))
    assert r.labels.dtype.kind == "U"


def test_segments_function_against_bruteforce():
    rng = np.random.default_rng(3)
    lab = rng.choice(["a", "b", "c"], size=200, p=[0.8, 0.1, 0.1])
    segs = segments(lab)
    rebuilt = np.concatenate([[s] * (b - a) for s, a, b in segs])
    np.testing.assert_array_equal(rebuilt, lab)
    assert all(segs[i][0] != segs[i + 1][0] for i in range(len(segs) - 1))
    assert segments(np.array([], dtype=str)) == []


@pytest.mark.parametrize(
    ("kw", "exc", "match"),
    [
        (dict(time=np.zeros((3, 2))), ValueError, "`time` must be a 1-D"),
        (dict(time=np.array([0.0, 0.0] + [1.0] * 18)), ValueError, "strictly increasing"),
        (dict(time=np.full(20, np.nan)), ValueError, "`time` must be finite"),
        (dict(data=np.zeros(20)), ValueError, "`data` must be a 2-D"),
        (dict(data=np.zeros((19, 3))), ValueError, "one row per time stamp"),
        (dict(data=np.full((20, 3), np.inf)), ValueError, "`data` must be finite"),
        (dict(channels=["a", "b"]), ValueError, "`channels` must have 3"),
        (dict(channels=["a", "a", "b"]), ValueError, "`channels` must be unique"),
        (dict(channels=["a", "", "b"]), ValueError, "non-empty"),
        (dict(channels="abc"), TypeError, "`channels` must be a sequence"),
        (dict(units=["m", 1, "m"]), TypeError, "`units` must hold strings"),
        (dict(rate=0.0), ValueError, "`rate` must be a positive"),
        (dict(rate="100"), TypeError, "`rate` must be a positive"),
        (dict(rate=True), TypeError, "`rate` must be a positive"),
        (dict(labels=np.zeros(20)), TypeError, "`labels` must hold strings"),
        (dict(labels=["a"] * 19), ValueError, "`labels` must be a 1-D"),
        (dict(operator_labels=["a"] * 21), ValueError, "`operator_labels` must be a 1-D"),
        (dict(meta=[1]), TypeError, "`meta` must be a dict"),
        (dict(meta={"x": object()}), TypeError, "`meta` must be JSON"),
        (dict(meta={"x": float("nan")}), TypeError, "`meta` must be JSON"),
    ],
)
def test_validation(kw, exc, match):
    with pytest.raises(exc, match=match):
        make(**kw)


def test_save_load_round_trip(tmp_path):
    r = make(meta={"scenario": "s", "user": 0, "trial": 1, "t": (1, 2)})
    path = r.save(tmp_path / "rec")
    assert path.name == "rec.json"
    back = Recording.load(tmp_path / "rec.npz")
    assert back == r
    assert back.data.tobytes() == r.data.tobytes()
    assert back.meta["t"] == [1, 2]  # JSON normalises tuples at construction already
    header = json.loads(path.read_text())
    assert header["kind"] == "Recording" and header["version"] == 1
    assert all(a["dtype"] != "|O" for a in header["arrays"].values())
    assert header["arrays"]["labels"]["dtype"].startswith("<U")


def test_equality_detects_differences():
    r = make()
    assert r != make(seed=1)
    assert r != make(meta={"a": 1})
    assert (r == 3) is False


def test_load_refuses_damage(tmp_path):
    r = make()
    r.save(tmp_path / "rec")
    npz = bundle_files(tmp_path / "rec")[1]
    raw = bytearray(npz.read_bytes())
    raw[-5] ^= 0xFF
    npz.write_bytes(bytes(raw))
    with pytest.raises(BundleError, match="checksum"):
        Recording.load(tmp_path / "rec")
    with pytest.raises(FileNotFoundError, match="no bundle header"):
        Recording.load(tmp_path / "missing")


def test_load_refuses_other_kind_and_newer_version(tmp_path):
    from bayes_intent._io import write_bundle

    write_bundle(tmp_path / "m", kind="GaussianHMM", version=1, meta={}, arrays={})
    with pytest.raises(BundleError, match="expected one of"):
        Recording.load(tmp_path / "m")
    write_bundle(tmp_path / "v", kind="Recording", version=2, meta={}, arrays={})
    with pytest.raises(BundleError, match="newer"):
        Recording.load(tmp_path / "v")
    write_bundle(tmp_path / "b", kind="Recording", version=1, meta={"rate": 1}, arrays={})
    with pytest.raises(BundleError, match="not a valid Recording"):
        Recording.load(tmp_path / "b")


def test_dataset_round_trip(tmp_path):
    recs = [make(seed=i, meta={"scenario": "s", "user": i // 2, "trial": i % 2}) for i in range(4)]
    m = save_dataset(recs, tmp_path / "ds", meta={"seed": 3})
    doc = read_manifest(tmp_path / "ds")
    assert m.name == "manifest.json" and doc["version"] == 2 and doc["meta"] == {"seed": 3}
    assert [e["user"] for e in doc["recordings"]] == [0, 0, 1, 1]
    back = load_dataset(tmp_path / "ds")
    assert back == recs
    with pytest.raises(FileExistsError, match="overwrite=True"):
        save_dataset(recs, tmp_path / "ds")
    save_dataset(recs[:1], tmp_path / "ds", overwrite=True)
    assert len(load_dataset(tmp_path / "ds")) == 1


def test_dataset_errors(tmp_path):
    with pytest.raises(TypeError, match="`recordings` must hold Recording"):
        save_dataset([1], tmp_path / "x")
    with pytest.raises(TypeError, match="`meta` must be a dict"):
        save_dataset([], tmp_path / "x", meta=[])
    with pytest.raises(TypeError, match="`meta` must be JSON"):
        save_dataset([], tmp_path / "y", meta={"a": object()})
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_dataset(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="has no manifest.json"):
        load_dataset(tmp_path / "empty")
    recs = [make(seed=i) for i in range(2)]
    save_dataset(recs, tmp_path / "ds")
    bundle_files(tmp_path / "ds" / "rec_00001")[1].unlink()
    with pytest.raises(BundleError, match="missing"):
        load_dataset(tmp_path / "ds")
    (tmp_path / "ds" / "rec_00001.json").unlink()
    with pytest.raises(BundleError, match="files are missing"):
        load_dataset(tmp_path / "ds")
    man = tmp_path / "ds" / "manifest.json"
    man.write_text("{broken")
    with pytest.raises(BundleError, match="not valid JSON"):
        load_dataset(tmp_path / "ds")
    man.write_text(json.dumps({"format": "other"}))
    with pytest.raises(BundleError, match="not a bayes_intent data-set"):
        load_dataset(tmp_path / "ds")
    man.write_text(json.dumps({"format": "bayes_intent-dataset", "version": 9, "recordings": []}))
    with pytest.raises(BundleError, match="newer"):
        load_dataset(tmp_path / "ds")
    man.write_text(json.dumps({"format": "bayes_intent-dataset", "version": 1}))
    with pytest.raises(BundleError, match="lacks a valid"):
        load_dataset(tmp_path / "ds")
    man.write_text(
        json.dumps({"format": "bayes_intent-dataset", "version": 1, "recordings": [{"f": 1}]})
    )
    with pytest.raises(BundleError, match="invalid recording entry"):
        load_dataset(tmp_path / "ds")
    man.write_text(
        json.dumps(
            {
                "format": "bayes_intent-dataset",
                "version": 1,
                "n_recordings": 2,
                "recordings": [{"file": "rec_00000"}],
            }
        )
    )
    with pytest.raises(BundleError, match="fewer recordings"):
        load_dataset(tmp_path / "ds")
    man.write_text(
        json.dumps(
            {
                "format": "bayes_intent-dataset",
                "version": 1,
                "recordings": [{"file": "rec_00000", "n_samples": 5}],
            }
        )
    )
    with pytest.raises(BundleError, match="the manifest says 5"):
        load_dataset(tmp_path / "ds")


def test_dataset_manifest_edits_fail_its_checksum(tmp_path):
    save_dataset([make(seed=i, meta={"user": i}) for i in range(2)], tmp_path / "ds")
    man = tmp_path / "ds" / "manifest.json"
    doc = json.loads(man.read_text())
    doc["recordings"] = doc["recordings"][::-1]  # would load the recordings swapped
    man.write_text(json.dumps(doc))
    with pytest.raises(BundleError, match="manifest.json' does not match its checksum"):
        load_dataset(tmp_path / "ds")
    man.write_text(
        json.dumps({"format": "bayes_intent-dataset", "version": 1, "meta": [], "recordings": []})
    )
    with pytest.raises(BundleError, match="has a 'meta' that is not a JSON object"):
        load_dataset(tmp_path / "ds")


def test_dataset_entries_cannot_point_outside_the_folder(tmp_path):
    save_dataset([make()], tmp_path / "ds")
    man = tmp_path / "ds" / "manifest.json"
    for name in ("..", "../rec_00000", "..\\rec", ""):
        man.write_text(
            json.dumps(
                {"format": "bayes_intent-dataset", "version": 1, "recordings": [{"file": name}]}
            )
        )
        with pytest.raises(BundleError, match="invalid recording entry"):
            load_dataset(tmp_path / "ds")
