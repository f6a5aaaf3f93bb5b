"""Save/load round trips and damaged or foreign files."""

from __future__ import annotations

import json

import numpy as np
import pytest

import bayes_intent
from bayes_intent._io import BundleError, bundle_files
from bayes_intent._json import json_digest
from bayes_intent.hmm import GMMHMM, CategoricalHMM, GaussianHMM


def _fitted_models():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(400, 2))
    yield GaussianHMM(3, n_iter=3, tol=0.0, random_state=0).fit(X)
    yield GaussianHMM(3, "full", topology="left-right", n_iter=3, tol=0.0, random_state=0).fit(
        X, [200, 200]
    )
    yield GMMHMM(2, 2, n_iter=3, tol=0.0, random_state=0).fit(X)
    yield CategoricalHMM(2, n_iter=3, tol=0.0, random_state=0).fit(
        rng.integers(0, 4, size=(300, 1))
    )


@pytest.mark.parametrize("model", list(_fitted_models()), ids=lambda m: type(m).__name__)
def test_round_trip_is_exact(tmp_path, model):
    path = model.save(tmp_path / "m")
    loaded = bayes_intent.load(path)
    assert type(loaded) is type(model)
    assert loaded.get_params().keys() == model.get_params().keys()
    np.testing.assert_array_equal(loaded.startprob_, model.startprob_)
    np.testing.assert_array_equal(loaded.transmat_, model.transmat_)
    for name, arr in model.emission_.to_arrays().items():
        np.testing.assert_array_equal(loaded.emission_.to_arrays()[name], arr)
    X = model.sample(50, random_state=1)[0]
    assert loaded.score(X) == model.score(X)
    assert loaded.monitor_.history == model.monitor_.history
    np.testing.assert_array_equal(loaded.topology_.trans_mask, model.topology_.trans_mask)


def _write_signed(path, header):
    """Write an edited header with a valid checksum, as a (future) writer would."""
    header["header_sha256"] = json_digest(header, "header_sha256")
    path.write_text(json.dumps(header))


def _saved(tmp_path):
    model = GaussianHMM.from_params([1.0], [[1.0]], [[0.0]], [[1.0]])
    return model.save(tmp_path / "m")


def test_damaged_array_file(tmp_path):
    path = _saved(tmp_path)
    npz = bundle_files(path)[1]
    npz.write_bytes(npz.read_bytes()[:-10] + b"0123456789")
    with pytest.raises(BundleError, match="does not match its header's checksum"):
        bayes_intent.load(path)


def test_damaged_header(tmp_path):
    path = _saved(tmp_path)
    path.write_text(path.read_text()[:40])
    with pytest.raises(BundleError, match="is not valid JSON"):
        bayes_intent.load(path)


def test_foreign_json(tmp_path):
    path = tmp_path / "other.json"
    path.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(BundleError, match="is not a bayes_intent file"):
        bayes_intent.load(path)


def test_missing_array_file(tmp_path):
    path = _saved(tmp_path)
    bundle_files(path)[1].unlink()
    with pytest.raises(BundleError, match="is missing"):
        bayes_intent.load(path)


def test_newer_schema_version(tmp_path):
    path = _saved(tmp_path)
    header = json.loads(path.read_text())
    header["version"] = 99
    _write_signed(path, header)
    with pytest.raises(BundleError, match="version 99, newer than this bayes_intent reads"):
        from bayes_intent._io import read_bundle

        read_bundle(path, max_version=1)


def test_unknown_kind(tmp_path):
    path = _saved(tmp_path)
    header = json.loads(path.read_text())
    header["kind"] = "Teleporter"
    _write_signed(path, header)
    with pytest.raises(
        BundleError, match="holds a 'Teleporter', which this version of bayes_intent cannot load"
    ):
        bayes_intent.load(path)


def test_inconsistent_parameters_in_file(tmp_path):
    model = GaussianHMM.from_params(
        [1.0, 0.0], [[0.5, 0.5], [0.0, 1.0]], [[0.0], [1.0]], [[1.0], [1.0]]
    )
    path = model.save(tmp_path / "m")
    from bayes_intent._io import read_bundle, write_bundle

    header, arrays = read_bundle(path)
    arrays["transmat"] = np.array([[0.5, 0.4], [0.0, 1.0]])
    write_bundle(
        tmp_path / "m",
        kind=header["kind"],
        version=header["version"],
        meta=header["meta"],
        arrays=arrays,
    )
    with pytest.raises(BundleError, match="damaged or inconsistent.*`transmat` must be stochastic"):
        bayes_intent.load(path)


def test_pickle_is_never_used(tmp_path):
    path = _saved(tmp_path)
    with np.load(bundle_files(path)[1], allow_pickle=False) as npz:
        assert all(npz[name].dtype != object for name in npz.files)


def test_object_arrays_are_refused(tmp_path):
    from bayes_intent._io import write_bundle

    with pytest.raises(TypeError, match="dtype object, which cannot be saved without pickle"):
        write_bundle(
            tmp_path / "x", kind="k", version=1, meta={}, arrays={"a": np.array([{}], dtype=object)}
        )


def test_load_dispatches_recordings_too(tmp_path):
    from bayes_intent.data import Recording

    rec = Recording(np.arange(4) / 10.0, np.ones((4, 2)), ["a", "b"], ["N", "m"], 10.0)
    loaded = bayes_intent.load(rec.save(tmp_path / "rec"))
    assert isinstance(loaded, Recording)
    np.testing.assert_array_equal(loaded.data, rec.data)


def test_registered_newer_version_is_refused_by_load(tmp_path):
    path = _saved(tmp_path)
    header = json.loads(path.read_text())
    header["version"] = 2
    _write_signed(path, header)
    with pytest.raises(
        BundleError, match="GaussianHMM version 2, newer than this bayes_intent reads \\(1\\)"
    ):
        bayes_intent.load(path)
