"""`Emission.frozen_log_likelihood`: the same numbers as `log_likelihood`, parameters fixed."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_intent.hmm.emissions import (
    CategoricalEmission,
    FrozenEmission,
    GaussianEmission,
    GaussianMixtureEmission,
    TiedMixtureEmission,
)


def _emissions(rng: np.random.Generator) -> dict[str, object]:
    k, d, m = 3, 2, 4
    spd = np.stack([np.cov(rng.normal(size=(d, 10))) + np.eye(d) for _ in range(k)])
    return {
        "gauss-diag": GaussianEmission(rng.normal(size=(k, d)), rng.uniform(0.5, 2, (k, d))),
        "gauss-full": GaussianEmission(rng.normal(size=(k, d)), spd, "full"),
        "gmm": GaussianMixtureEmission(
            rng.dirichlet(np.ones(m), size=k),
            rng.normal(size=(k, m, d)),
            rng.uniform(0.5, 2, (k, m, d)),
        ),
        "tied": TiedMixtureEmission(
            rng.dirichlet(np.ones(m), size=k), rng.normal(size=(m, d)), np.ones((m, d))
        ),
        "frozen": FrozenEmission(GaussianEmission(rng.normal(size=(k, d)), np.ones((k, d)))),
    }


@pytest.mark.parametrize("name", ["gauss-diag", "gauss-full", "gmm", "tied", "frozen"])
def test_frozen_equals_log_likelihood(name: str) -> None:
    rng = np.random.default_rng(7)
    em = _emissions(rng)[name]
    X = np.ascontiguousarray(rng.normal(size=(9, 2)))
    fn = em.frozen_log_likelihood()  # type: ignore[attr-defined]
    np.testing.assert_allclose(fn(X), em.log_likelihood(X), rtol=1e-13)  # type: ignore[attr-defined]
    np.testing.assert_allclose(fn(X[:1]), em.log_likelihood(X[:1]), rtol=1e-13)  # type: ignore[attr-defined]


def test_a_new_frozen_function_sees_new_parameters() -> None:
    em = GaussianEmission(np.zeros((2, 1)), np.ones((2, 1)))
    em.frozen_log_likelihood()
    em.means = np.array([[5.0], [0.0]])
    X = np.zeros((1, 1))
    np.testing.assert_allclose(em.frozen_log_likelihood()(X), em.log_likelihood(X), rtol=1e-14)
    assert em.frozen_log_likelihood()(X)[0, 0] < -12.0


def test_default_is_log_likelihood() -> None:
    em = CategoricalEmission([[0.5, 0.5], [0.9, 0.1]])
    np.testing.assert_array_equal(
        em.frozen_log_likelihood()(np.array([[1.0], [0.0]])), em.log_likelihood([[1], [0]])
    )
