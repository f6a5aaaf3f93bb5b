"""Posteriors of many unit HMMs, one job per unit, on an executor."""

from __future__ import annotations

import pickle
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from bayes_intent.bayes import build_bayesian_hmm, sample_posterior, sample_unit_posteriors
from bayes_intent.bayes.units import _sample_unit

SAMPLE = {"draws": 40, "tune": 40, "chains": 2, "cores": 1}
BUILD = {"topology": "left-right", "priors": "default"}


def _units():
    rng = np.random.default_rng(5)
    return {  # two left-right units: a step up, a step down
        name: [np.r_[rng.normal(a, 0.5, (12, 1)), rng.normal(b, 0.5, (12, 1))] for _ in range(2)]
        for name, (a, b) in {"up": (0.0, 3.0), "down": (2.0, -1.0)}.items()
    }


@pytest.fixture(scope="module")
def sequential():
    return sample_unit_posteriors(_units(), 2, build=BUILD, sample=SAMPLE, random_seed=11)


def test_each_unit_is_sample_posterior_with_its_own_child_seed(sequential):
    units = _units()
    assert list(sequential) == ["up", "down"]
    seeds = np.random.SeedSequence(11).spawn(2)
    for (name, seqs), seed in zip(units.items(), seeds, strict=True):
        alone = sample_posterior(build_bayesian_hmm(seqs, 2, **BUILD), random_seed=seed, **SAMPLE)
        for v in ("means", "transmat", "sigma"):
            np.testing.assert_array_equal(sequential[name].posterior[v], alone.posterior[v])
    # each unit's posterior saw its own data: the step's direction is recovered
    means = {u: sequential[u].posterior["means"].values[..., 0].mean(axis=(0, 1)) for u in units}
    assert means["up"][1] - means["up"][0] > 2 and means["down"][1] - means["down"][0] < -2


def test_a_thread_pool_gives_the_sequential_draws(sequential):
    with ThreadPoolExecutor(2) as pool:
        got = sample_unit_posteriors(
            _units(), {"up": 2, "down": 2}, build=BUILD, sample=SAMPLE, random_seed=11,
            executor=pool,
        )  # fmt: skip
    assert list(got) == list(sequential)
    for u in got:
        np.testing.assert_array_equal(got[u].posterior["means"], sequential[u].posterior["means"])
        assert got[u]["constant_data"]["bounds"].values.tolist() == [0, 24, 48]


def test_a_job_and_its_result_cross_a_process_boundary(sequential):
    # what a process pool or a cluster pickles: the job's callable and arguments, the result
    job = (_units()["up"], 2, BUILD, np.random.SeedSequence(11).spawn(2)[0], SAMPLE)
    fn, args = pickle.loads(pickle.dumps((_sample_unit, job)))
    assert fn is _sample_unit and args[3].entropy == 11
    back = pickle.loads(pickle.dumps(sequential["up"]))
    np.testing.assert_array_equal(back.posterior["means"], sequential["up"].posterior["means"])


class _Refuses:
    def submit(self, *args, **kwargs):
        raise AssertionError("no job may be sent before every unit's data are checked")


def test_errors_name_the_argument():
    units = _units()
    with pytest.raises(TypeError, match="`units` must be a dict"):
        sample_unit_posteriors([units["up"]], 2)
    with pytest.raises(ValueError, match="`units` must hold at least one unit"):
        sample_unit_posteriors({}, 2)
    with pytest.raises(ValueError, match=r"`n_states` must give .* missing \['down'\]"):
        sample_unit_posteriors(units, {"up": 2})
    with pytest.raises(ValueError, match=r"`n_states\['up'\]`"):
        sample_unit_posteriors(units, {"up": 0, "down": 2})
    with pytest.raises(TypeError, match="`build` must be a dict"):
        sample_unit_posteriors(units, 2, build=["left-right"])
    with pytest.raises(ValueError, match=r"`sample` must not set \['random_seed'\]"):
        sample_unit_posteriors(units, 2, sample={"random_seed": 1})
    with pytest.raises(TypeError, match="`executor` must be a concurrent.futures.Executor"):
        sample_unit_posteriors(units, 2, build=BUILD, executor=4)
    # a unit's bad data fail before any job runs, with the unit's name
    bad = {**units, "down": [np.array([[0.0], [np.nan], [1.0]])]}
    with pytest.raises(ValueError, match="unit 'down': `sequences"):
        sample_unit_posteriors(bad, 2, build=BUILD, executor=_Refuses())
