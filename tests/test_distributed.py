"""Scale-out on Dask: a distributed client's executor wherever the package takes executor=.

Skipped when dask/distributed is not installed (the ``bayes-intent[distributed]`` extra).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from bayes_intent.cli import main  # noqa: E402
from bayes_intent.evaluation import cross_validate, leave_one_group_out  # noqa: E402
from bayes_intent.hmm import GaussianHMM  # noqa: E402
from bayes_intent.recognize import HMMClassifier, recognize_batch  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    with (
        distributed.LocalCluster(
            processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        yield cluster, client.get_executor()


def _data():
    rng = np.random.default_rng(0)
    xs, ys, groups = [], [], []
    for g in range(3):
        for label, level in (("low", -2.0), ("high", 2.0)):
            for _ in range(2):
                xs.append(rng.normal(level, 1.0, size=(int(rng.integers(20, 30)), 2)))
                ys.append(label)
                groups.append(g)
    return xs, ys, groups


def test_cross_validation_folds_on_dask_equal_the_sequential_ones(cluster):
    _, executor = cluster
    xs, ys, groups = _data()
    template = HMMClassifier(GaussianHMM(2, random_state=0))
    splits = leave_one_group_out(groups)
    local = cross_validate(template, xs, ys, splits, predict="batch")
    remote = cross_validate(template, xs, ys, splits, predict="batch", executor=executor)
    assert np.array_equal(local.scores, remote.scores)
    assert [str(p) for p in local.predictions] == [str(p) for p in remote.predictions]


def test_per_class_fitting_and_batch_recognition_on_dask(cluster):
    _, executor = cluster
    xs, ys, _ = _data()
    local = HMMClassifier(GaussianHMM(2, random_state=0)).fit(xs, ys)
    remote = HMMClassifier(GaussianHMM(2, random_state=0), executor=executor).fit(xs, ys)
    for a, b in zip(local.models_, remote.models_, strict=True):
        assert np.array_equal(a.means_, b.means_) and np.array_equal(a.transmat_, b.transmat_)
    model = local.models_[0]
    loop = [model.predict(x) for x in xs]
    got = recognize_batch(model, xs, executor=executor, chunk_size=3)
    assert all(np.array_equal(a, b) for a, b in zip(got, loop, strict=True))


def test_command_line_evaluate_on_a_scheduler(cluster, tmp_path):
    from bayes_intent.data import Recording, save_dataset

    local_cluster, _ = cluster
    xs, ys, groups = _data()
    recs = [
        Recording(np.arange(len(x)) / 10.0, x, ["a", "b"], ["1", "1"], 10.0,
                  meta={"user": g, "trial": i, "kind": y})
        for i, (x, y, g) in enumerate(zip(xs, ys, groups, strict=True))
    ]  # fmt: skip
    save_dataset(recs, tmp_path / "data")
    (tmp_path / "c.toml").write_text('label = "kind"\n[hmm]\nn_states = 2\n')
    docs = []
    for extra in ([], ["--scheduler", local_cluster.scheduler_address]):
        out = tmp_path / f"r{len(extra)}.json"
        argv = ["evaluate", "classifier", str(tmp_path / "data"), "--config",
                str(tmp_path / "c.toml"), "--out", str(out), "--no-progress", *extra]  # fmt: skip
        assert main(argv) == 0
        docs.append(json.loads(out.read_text()))
    assert docs[0] == docs[1] and docs[0]["pooled"]["accuracy"] == 100.0


def test_command_line_recognize_on_a_scheduler(cluster, tmp_path):
    from bayes_intent.data import Recording, save_dataset

    local_cluster, _ = cluster
    xs, ys, groups = _data()
    recs = [
        Recording(np.arange(len(x)) / 10.0, x, ["a", "b"], ["1", "1"], 10.0,
                  meta={"user": g, "trial": i, "kind": y})
        for i, (x, y, g) in enumerate(zip(xs, ys, groups, strict=True))
    ]  # fmt: skip
    save_dataset(recs, tmp_path / "data")
    (tmp_path / "c.toml").write_text('label = "kind"\n[hmm]\nn_states = 2\n')
    model = tmp_path / "m"
    assert main(["train", "classifier", str(tmp_path / "data"), "--config",
                 str(tmp_path / "c.toml"), "--out", str(model)]) == 0  # fmt: skip
    docs = []
    for extra in ([], ["--scheduler", local_cluster.scheduler_address]):
        out = tmp_path / f"r{len(extra)}.json"
        argv = ["recognize", str(model), str(tmp_path / "data"), "--out", str(out), *extra]
        assert main(argv) == 0
        docs.append(json.loads(out.read_text()))
    assert docs[0] == docs[1]
    assert [r["label"] for r in docs[0]["recordings"]] == ys


def test_unit_posteriors_on_dask_equal_the_sequential_ones(cluster):
    from bayes_intent.bayes import sample_unit_posteriors

    _, executor = cluster
    rng = np.random.default_rng(3)
    units = {
        name: [np.r_[rng.normal(a, 0.5, (12, 1)), rng.normal(b, 0.5, (12, 1))] for _ in range(2)]
        for name, (a, b) in {"reach": (0.0, 3.0), "insert": (2.0, -1.0)}.items()
    }
    kw = {
        "build": {"topology": "left-right", "priors": "default"},
        "sample": {"draws": 30, "tune": 30, "chains": 2, "cores": 1},
        "random_seed": 5,
    }
    local = sample_unit_posteriors(units, 2, **kw)
    remote = sample_unit_posteriors(units, 2, executor=executor, **kw)
    assert list(remote) == ["reach", "insert"]
    for u in units:
        np.testing.assert_array_equal(remote[u].posterior["means"], local[u].posterior["means"])
