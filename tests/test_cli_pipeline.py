"""The pipeline verbs end to end on tiny data: train, recognize, evaluate, decompose, posterior.

The recordings are synthetic (phases with well-separated force levels, arm channels named as
the simulations name them) so that every verb runs in seconds; the DART simulations
themselves are exercised by tests/test_cli.py. `simulate` is run here with its scenario
function replaced by these recordings, so the round trip goes through the real command.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import bayes_intent
from bayes_intent.cli import main
from bayes_intent.data import Recording, load_dataset, save_dataset

PHASES = ("QUIESCENT", "PLACE", "POSITION", "INSERT", "QUIESCENT")
LEVELS = {"QUIESCENT": 0.0, "PLACE": 4.0, "POSITION": -4.0, "INSERT": 8.0}
ARM = [
    "tip_x", "tip_y", "tip_z", "force_x", "force_y", "force_z",
    "torque_x", "torque_y", "torque_z", "translation",
]  # fmt: skip
UNITS = ["m"] * 3 + ["N"] * 3 + ["N m"] * 3 + ["m"]

TASK_TOML = """
[model]
n_states = 2
n_iter = 3
n_embedded = 1
silence_states = 1
insertion_penalty = -20.0
"""


def _task_recording(user, trial, rng):
    labels = np.concatenate([[p] * int(rng.integers(25, 40)) for p in PHASES])
    n = labels.size
    data = rng.normal(0.0, 0.4, size=(n, len(ARM)))
    level = np.array([LEVELS[p] for p in labels])
    data[:, 3:6] += level[:, None]  # force follows the phase
    data[:, 9] = np.abs(data[:, 9])
    return Recording(
        np.arange(n) / 50.0, data, ARM, UNITS, 50.0, labels=labels,
        meta={"scenario": "peg_in_hole", "user": user, "trial": trial},
    )  # fmt: skip


def _task_recordings(n_users=3, n_trials=2, seed=0):
    rng = np.random.default_rng(seed)
    return [_task_recording(u, t, rng) for u in range(n_users) for t in range(n_trials)]


def _gesture_recording(user, trial, gesture, rng):
    n = int(rng.integers(30, 45))
    data = rng.normal(0.0, 0.5, size=(n, 3))
    data[:, 0] += np.linspace(0, 3, n) if gesture == "push" else np.linspace(3, 0, n)
    data[:, 1] += 2.0 if gesture == "push" else -2.0
    return Recording(
        np.arange(n) / 30.0, data, ["a", "b", "c"], ["1"] * 3, 30.0,
        labels=[gesture] * n, meta={"scenario": "toy", "person": user, "trial": trial,
                                    "gesture": gesture},
    )  # fmt: skip


EFFECT = {"push": "moved_far", "tap": "not_moved", "grasp": "lifted"}


def _affordance_recording(user, trial, rng):
    # a balanced design: any 72 consecutive trials hold every action on every kind of object
    action = ("push", "tap", "grasp")[trial % 3]
    row = {
        "Action": action,
        "Shape": ("cylinder", "box")[(trial // 3) % 2],
        "Size": ("small", "medium", "large")[(trial // 6) % 3],
        "Colour": ("white", "green", "brown", "red")[(trial // 18) % 4],
        "Effect": EFFECT[action],
    }
    return Recording(
        [0.0, 0.1], np.zeros((2, 1)), ["x"], ["1"], 10.0,
        meta={"scenario": "affordances", "person": user, "trial": trial, "affordance": row},
    )  # fmt: skip


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Data-set folders: task (3 users x 2 trials), gestures and affordances."""
    root = tmp_path_factory.mktemp("data")
    rng = np.random.default_rng(1)
    save_dataset(_task_recordings(), root / "task")
    gestures = [
        _gesture_recording(u, t, g, rng) for u in range(2) for t in range(3) for g in EFFECT
        if g != "grasp"
    ]  # fmt: skip
    save_dataset(gestures, root / "gestures")
    save_dataset([_affordance_recording(u, t, rng) for u in range(2) for t in range(72)],
                 root / "affordances")  # fmt: skip
    save_dataset(_task_recordings(n_users=1, n_trials=2, seed=3), root / "one_user")
    save_dataset(_task_recordings(n_users=2, n_trials=1, seed=4), root / "one_trial")
    (root / "task.toml").write_text(TASK_TOML)
    return root


def _usage_error(capsys, argv):
    """Run ``argv``; it must exit with 2 and one stderr line. Returns that line."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    return err.strip()


@pytest.fixture(scope="module")
def task_model(data, tmp_path_factory):
    out = tmp_path_factory.mktemp("models") / "task"
    argv = ["train", "task", str(data / "task"), "--config", str(data / "task.toml")]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 0
    return out


# ---------------------------------------------------------------- the round trip
def test_simulate_train_recognize_evaluate_round_trip(tmp_path, capsys, monkeypatch, data):
    import sim.datasets

    recordings = _task_recordings(seed=7)
    monkeypatch.setattr(sim.datasets, "peg_in_hole", lambda **kwargs: recordings)
    folder, model = tmp_path / "peg", tmp_path / "model"
    assert main(["simulate", "peg-in-hole", "--users", "3", "--trials", "2",
                 "--out", str(folder), "--no-progress"]) == 0  # fmt: skip
    assert load_dataset(folder) == recordings
    config = tmp_path / "task.json"  # a JSON config works like the TOML one
    config.write_text(
        json.dumps(
            {
                "features": "force-translation",
                "model": {
                    "n_states": 2,
                    "n_iter": 3,
                    "n_embedded": 1,
                    "silence_states": 1,
                    "insertion_penalty": -20.0,
                },
            }
        )
    )
    assert main(["train", "task", str(folder), "--config", str(config), "--out", str(model),
                 "--no-progress"]) == 0  # fmt: skip
    recognizer = bayes_intent.load(model / "model.json")
    assert recognizer.classes_ == ["INSERT", "PLACE", "POSITION", "QUIESCENT"]
    # offline recognition of new recordings of the same task: the phases come back
    fresh = tmp_path / "fresh"
    save_dataset(_task_recordings(n_users=1, n_trials=2, seed=11), fresh)
    offline, live = tmp_path / "offline.json", tmp_path / "live.json"
    assert main(["recognize", str(model), str(fresh), "--out", str(offline),
                 "--no-progress"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "rec_00000: QUIESCENT PLACE POSITION INSERT QUIESCENT" in out
    got = json.loads(offline.read_text())["recordings"]
    truth = load_dataset(fresh)
    for entry, rec in zip(got, truth, strict=True):
        labels = np.concatenate([[lab] * (b - a) for lab, a, b in entry["segments"]])
        assert np.mean(labels == rec.labels) > 0.9
    # live replay through the online decoder gives the same segments, decided on the way
    assert main(["recognize", str(model), str(fresh), "--stream", "--chunk", "7",
                 "--out", str(live)]) == 0  # fmt: skip
    assert [e["segments"] for e in json.loads(live.read_text())["recordings"]] == [
        e["segments"] for e in got
    ]
    # evaluation, both protocols, with the table printed
    capsys.readouterr()
    assert main(["evaluate", "task", str(folder), "--config", str(config),
                 "--no-progress"]) == 0  # fmt: skip
    table = capsys.readouterr().out.splitlines()
    assert table[0] == "task model, leave-one-user-out, 6 recordings"
    assert [line.split()[:2] for line in table[3:6]] == [["user", "0"], ["user", "1"],
                                                          ["user", "2"]]  # fmt: skip
    pooled = table[-1].split()
    assert pooled[:2] == ["pooled", "6"] and float(pooled[2]) > 90.0
    res = tmp_path / "loto.json"
    assert main(["evaluate", "task", str(folder), "--config", str(config), "--protocol",
                 "leave-one-trial-out", "--out", str(res), "--no-progress"]) == 0  # fmt: skip
    doc = json.loads(res.read_text())
    assert [f["fold"] for f in doc["folds"]] == [
        f"user {u} trial {t}" for u in range(3) for t in range(2)
    ]
    assert doc["pooled"]["sample_accuracy"] > 90.0 and doc["pooled"]["corr"] <= 100.0


def test_stream_with_a_latency_bound_commits_during_the_recording(task_model, data, capsys):
    assert main(["recognize", str(task_model), str(data / "task"), "--stream",
                 "--chunk", "5", "--max-delay", "0.2"]) == 0  # fmt: skip
    lines = [x.split() for x in capsys.readouterr().out.splitlines() if x.startswith("   ")]
    # every decision is made at most 0.2 s (+ one chunk) after the end of its segment
    for line in lines:
        decided, end = float(line[0]), float(line[5])
        assert decided - end <= 0.2 + 5 / 50.0 + 1e-9
    assert any(float(line[0]) < 1.0 for line in lines)


def test_classifier_train_recognize_evaluate(tmp_path, capsys, data):
    config = tmp_path / "clf.toml"
    config.write_text('features = "channels"\nlabel = "gesture"\n[hmm]\nn_states = 2\n'
                      'n_iter = 5\n')  # fmt: skip
    model = tmp_path / "clf"
    assert main(["train", "classifier", str(data / "gestures"), "--config", str(config),
                 "--out", str(model)]) == 0  # fmt: skip
    out = tmp_path / "r.json"
    assert main(["recognize", str(model), str(data / "gestures"), "--out", str(out)]) == 0
    entries = json.loads(out.read_text())["recordings"]
    truth = [r.meta["gesture"] for r in load_dataset(data / "gestures")]
    assert [e["label"] for e in entries] == truth
    assert all(abs(sum(e["proba"].values()) - 1) < 1e-9 for e in entries)
    assert main(["recognize", str(model), str(data / "gestures"), "--stream", "--window", "20",
                 "--hop", "5"]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["evaluate", "classifier", str(data / "gestures"), "--config", str(config),
                 "--no-progress"]) == 0  # fmt: skip
    table = capsys.readouterr().out.splitlines()
    assert table[1].split()[-1] == "%" and table[-1].split()[:3] == ["pooled", "12", "100.0"]


def test_affordance_train_recognize_evaluate(tmp_path, capsys, data):
    model = tmp_path / "aff"
    assert main(["train", "affordance", str(data / "affordances"), "--out", str(model)]) == 0
    net = bayes_intent.load(model / "model.json")
    assert net.edges == [("Action", "Effect"), ("Shape", "Effect"), ("Size", "Effect"),
                         ("Colour", "Effect")]  # fmt: skip
    out = tmp_path / "r.json"
    assert main(["recognize", str(model), str(data / "affordances"), "--out", str(out)]) == 0
    for e, rec in zip(json.loads(out.read_text())["recordings"],
                      load_dataset(data / "affordances"), strict=True):  # fmt: skip
        assert e["effect"] == rec.meta["affordance"]["Effect"]
        assert e["user"] == rec.meta["person"]
    capsys.readouterr()
    assert main(["evaluate", "affordance", str(data / "affordances"), "--no-progress"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].split() == ["pooled", "144", "100.0"]


def test_activity_train_and_stream(tmp_path, capsys, data):
    config = tmp_path / "act.toml"
    config.write_text("[model]\nn_components = 3\nn_iter = 5\nwindow = 10\nhop = 5\n"
                      "operator_gains = [1.0]\n")  # fmt: skip
    model = tmp_path / "act"
    argv = ["train", "activity", str(data / "task"), "--config", str(config), "--out"]
    assert main([*argv, str(model), "--no-progress"]) == 0
    offline, live = tmp_path / "o.json", tmp_path / "l.json"
    assert main(["recognize", str(model), str(data / "task"), "--out", str(offline)]) == 0
    assert main(["recognize", str(model), str(data / "task"), "--stream", "--out",
                 str(live)]) == 0  # fmt: skip
    for path in (offline, live):
        for e, rec in zip(json.loads(path.read_text())["recordings"],
                          load_dataset(data / "task"), strict=True):  # fmt: skip
            assert e["segments"][-1][2] == rec.n_samples
            assert {s[0] for s in e["segments"]} <= set(LEVELS)


def test_decompose_writes_a_proposal_its_posterior_and_an_hmm(tmp_path, capsys, data):
    from bayes_intent.reports import load_posterior

    out = tmp_path / "dp"
    argv = ["decompose", str(data / "task"), "--stride", "3", "--draws", "40", "--tune", "20",
            "--chains", "2", "--seed", "1", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads((out / "decomposition.json").read_text())
    # four force levels: the DP finds four states
    assert doc["n_states"] == 4 and len(doc["transmat"]) == 4
    assert doc["method"] == "multivariate" and doc["peaks_per_feature"] is None
    assert np.isclose(sum(doc["n_states_pmf"]), 1.0)
    hmm = bayes_intent.load(out / "hmm.json")
    assert hmm.n_states == 4
    assert "n_occupied" in load_posterior(out / "posterior.nc")["posterior"]
    assert "proposed 4 states" in capsys.readouterr().out


def test_decompose_per_feature_reports_the_feature_whose_peaks_are_the_states(tmp_path, data):
    out = tmp_path / "dp"
    argv = ["decompose", str(data / "task"), "--stride", "6", "--draws", "40", "--tune", "20",
            "--chains", "2", "--seed", "1", "--method", "per-feature", "--out", str(out),
            "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads((out / "decomposition.json").read_text())
    assert doc["method"] == "per-feature"
    peaks = doc["peaks_per_feature"]
    # the states are the peaks of the first feature with the most of them
    assert doc["feature"] == int(np.argmax(peaks))
    assert doc["n_states"] <= max(max(peaks), 1) and len(doc["transmat"]) == doc["n_states"]
    assert bayes_intent.load(out / "hmm.json").n_states == doc["n_states"]


def test_posterior_samples_one_unit_and_saves_it(tmp_path, capsys, monkeypatch, data):
    from bayes_intent import bayes
    from bayes_intent.bayes.hmm_model import model_info
    from bayes_intent.reports import load_posterior
    from tests.reports.test_posterior_report import _hmm_idata

    seen = {}

    # NUTS on a compiled model takes minutes on a cold cache; the sampler is tested in
    # tests/bayes. Here: which data reach it, with which settings, and what is saved.
    def fake(model, **kwargs):
        info = model_info(model)
        seen.update(kwargs, n_states=info.topology.n_states, bounds=info.bounds.tolist())
        return _hmm_idata(chains=2, draws=50)

    monkeypatch.setattr(bayes, "sample_posterior", fake)
    out = tmp_path / "insert.nc"
    argv = ["posterior", str(data / "task"), "--label", "INSERT", "--states", "3", "--draws",
            "50", "--chains", "2", "--seed", "4", "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    insert_runs = [b - a for r in load_dataset(data / "task") for lab, a, b in r.segments()
                   if lab == "INSERT"]  # fmt: skip
    assert np.diff(seen["bounds"]).tolist() == insert_runs
    assert seen["n_states"] == 3 and seen["draws"] == 50 and seen["random_seed"] == 4
    assert seen["progressbar"] is False
    assert "posterior" in load_posterior(out).children
    assert capsys.readouterr().out.split(":")[0] in ("PASS", "FAIL")


# ---------------------------------------------------------------- help and errors
@pytest.mark.parametrize(
    "verb", ["simulate", "train", "recognize", "evaluate", "decompose", "posterior", "report",
             "demo"],
)  # fmt: skip
def test_every_verb_has_help_with_examples(capsys, verb):
    with pytest.raises(SystemExit) as info:
        main([verb, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "examples:" in out and f"bayes-intent {verb} " in out.split("examples:")[1]


@pytest.fixture
def bad_configs(tmp_path):
    files = {
        "bad.toml": "[model\nn_states = 2",
        "list.json": "[1, 2]",
        "keys.toml": 'featurez = "channels"',
        "setting.toml": "[model]\nn_statez = 2",
        "features.toml": 'features = "pixels"',
        "hmm.toml": "[hmm]\nn_states = 2",
        "zero.toml": "[model]\nn_states = 0\ninsertion_penalty = -1.0",
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    return tmp_path


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ("missing.toml", "is not a file; give a .toml or .json config"),
        ("bad.toml", "is not valid TOML"),
        ("list.json", "must hold a table of settings; got [1, 2]"),
        ("keys.toml", "has unknown keys ['featurez']"),
        ("setting.toml", "[model] has unknown settings ['n_statez'] for TaskRecognizer"),
        ("features.toml", "features must be one of"),
        ("hmm.toml", "[hmm] is for classifiers only"),
        ("zero.toml", "[model]: `n_states` must be"),
    ],
)
def test_train_config_errors(capsys, data, bad_configs, tmp_path, config, message):
    out = tmp_path / "m"
    argv = ["train", "task", str(data / "task"), "--config", str(bad_configs / config)]
    line = _usage_error(capsys, [*argv, "--out", str(out), "--no-progress"])
    assert line.startswith("bayes-intent train: error: ") and message in line
    assert not out.exists()


def test_classifier_needs_a_label(capsys, data, tmp_path):
    line = _usage_error(capsys, ["train", "classifier", str(data / "task"), "--out",
                                 str(tmp_path / "m")])  # fmt: skip
    assert "a classifier needs `label`, the meta key holding each recording's class" in line


@pytest.mark.parametrize(
    ("make", "message"),
    [
        ("missing", "DATA '{p}' is not a folder; give a data set written by simulate"),
        ("empty", "DATA '{p}' has no manifest.json; give a data set written by"),
    ],
)
def test_data_folder_errors(capsys, tmp_path, make, message):
    p = tmp_path / "d"
    if make == "empty":
        p.mkdir()
    line = _usage_error(capsys, ["train", "task", str(p), "--out", str(tmp_path / "m")])
    assert message.format(p=p) in line


def test_train_refuses_a_non_empty_out_folder(capsys, data, tmp_path):
    (tmp_path / "keep.txt").write_text("x")
    line = _usage_error(capsys, ["train", "task", str(data / "task"), "--out", str(tmp_path)])
    assert "already exists and is not empty; pass --overwrite" in line
    assert (tmp_path / "keep.txt").read_text() == "x"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--chunk", "0"], "--chunk must be >= 1; got 0"),
        (["--window", "0"], "--window must be >= 1; got 0"),
        (["--max-delay", "-1"], "--max-delay must be >= 0; got -1"),
    ],
)
def test_recognize_flag_errors(capsys, task_model, data, extra, message):
    argv = ["recognize", str(task_model), str(data / "task"), *extra]
    assert _usage_error(capsys, argv) == f"bayes-intent recognize: error: {message}"


def test_recognize_model_errors(capsys, tmp_path, data, task_model):
    line = _usage_error(capsys, ["recognize", str(tmp_path / "none"), str(data / "task")])
    assert "MODEL" in line and "is not a folder; give one written by train" in line
    line = _usage_error(capsys, ["recognize", str(tmp_path), str(data / "task")])
    assert "has no pipeline.json; give a folder written by `bayes-intent train`" in line
    (tmp_path / "r.json").write_text("{}")
    argv = ["recognize", str(task_model), str(data / "task"), "--out", str(tmp_path / "r.json")]
    assert "already exists; pass --overwrite" in _usage_error(capsys, argv)


def test_stream_needs_a_recognizer(capsys, tmp_path, data):
    model = tmp_path / "aff"
    assert main(["train", "affordance", str(data / "affordances"), "--out", str(model)]) == 0
    line = _usage_error(capsys, ["recognize", str(model), str(data / "affordances"), "--stream"])
    assert "--stream replays recordings through a recognizer; MODEL is an affordance" in line


@pytest.mark.parametrize(
    ("folder", "protocol", "message"),
    [
        ("one_user", "leave-one-user-out", "needs recordings of at least 2 users; got ['0']"),
        ("one_trial", "leave-one-trial-out", "needs at least 2 trials per user; user 0 has 1"),
    ],
)
def test_evaluate_protocol_errors(capsys, data, folder, protocol, message):
    argv = ["evaluate", "task", str(data / folder), "--protocol", protocol]
    assert message in _usage_error(capsys, argv)


def test_evaluate_workers_error(capsys, data):
    argv = ["evaluate", "task", str(data / "task"), "--workers", "0"]
    assert (
        _usage_error(capsys, argv) == "bayes-intent evaluate: error: --workers must be >= 1; got 0"
    )


@pytest.mark.parametrize(
    ("verb", "extra", "message"),
    [
        ("decompose", ["--label", "JUGGLE"], "--label 'JUGGLE' labels no frame of the data set"),
        ("decompose", ["--stride", "0"], "--stride must be >= 1; got 0"),
        ("posterior", ["--states", "0"], "--states must be >= 1; got 0"),
        ("posterior", ["--states", "2", "--chains", "0"], "--chains must be >= 1; got 0"),
    ],
)
def test_decompose_and_posterior_errors(capsys, data, tmp_path, verb, extra, message):
    argv = [verb, str(data / "task"), *extra, "--out", str(tmp_path / "o.nc")]
    if verb == "posterior" and "--states" not in extra:
        argv += ["--states", "2"]
    assert message in _usage_error(capsys, argv)


def test_evaluate_folds_in_worker_processes_give_the_same_table(tmp_path, capsys, data):
    config = tmp_path / "clf.toml"
    config.write_text('features = "channels"\nlabel = "gesture"\n[hmm]\nn_states = 2\n')
    docs = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}.json"
        argv = ["evaluate", "classifier", str(data / "gestures"), "--config", str(config)]
        assert main([*argv, "--workers", workers, "--out", str(out), "--no-progress"]) == 0
        docs.append(json.loads(out.read_text()))
    assert docs[0] == docs[1] and len(docs[0]["folds"]) == 2


def test_evaluate_workers_and_scheduler_exclude_each_other(capsys, data):
    argv = ["evaluate", "task", str(data / "task"), "--workers", "2", "--scheduler", "x:1"]
    assert _usage_error(capsys, argv).endswith("give --workers or --scheduler, not both")


def test_evaluate_scheduler_without_dask(capsys, data, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # as if it were not installed
    argv = ["evaluate", "task", str(data / "task"), "--scheduler", "tcp://nowhere:8786"]
    assert "--scheduler needs Dask's distributed package; install bayes-intent[distributed]" in (
        _usage_error(capsys, argv)
    )


def test_recognize_in_worker_processes_gives_the_same_results(tmp_path, task_model, data):
    docs = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}.json"
        argv = ["recognize", str(task_model), str(data / "task"), "--workers", workers]
        assert main([*argv, "--out", str(out), "--no-progress"]) == 0
        docs.append(json.loads(out.read_text()))
    assert docs[0] == docs[1] and len(docs[0]["recordings"]) == 6


def test_stream_is_one_recording_after_another(capsys, task_model, data):
    argv = ["recognize", str(task_model), str(data / "task"), "--stream", "--workers", "2"]
    assert "--stream replays one recording after another" in _usage_error(capsys, argv)
