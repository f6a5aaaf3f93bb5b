"""Benchmark cases: model parameters and data sampled from them with fixed seeds.

Every library is given the same parameters and the same data, written once per case to an
.npz file (X, lengths and the parameters as p_startprob, p_transmat, p_means, p_covars and,
for mixtures, p_weights).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Case:
    """One benchmark configuration."""

    kind: str  # "gaussian" or "gmm"
    K: int
    D: int
    n_seq: int
    seq_len: int
    M: int = 1  # mixture components per state ("gmm" only)

    @property
    def T(self) -> int:
        return self.n_seq * self.seq_len

    @property
    def layout(self) -> str:
        return f"{self.n_seq}x{self.seq_len}"

    @property
    def name(self) -> str:
        emis = f"gmm{self.M}" if self.kind == "gmm" else "diag"
        return f"{emis}-K{self.K}-D{self.D}-{self.layout}"

    @property
    def seed(self) -> int:
        return zlib.crc32(self.name.encode())


def full_cases() -> list[Case]:
    """The issue's grid, the EM-memory case and the mixture cases."""
    cases = [
        Case("gaussian", K, D, n_seq, seq_len)
        for K in (5, 20, 60)
        for D in (3, 7)
        for n_seq, seq_len in ((20, 500), (1, 200_000))
    ]
    cases.append(Case("gaussian", 60, 7, 400, 500))
    cases += [Case("gmm", 7, 7, n, L, M=8) for n, L in ((20, 500), (1, 200_000))]
    return cases


def quick_cases() -> list[Case]:
    """A smoke-test subset (small data, every code path)."""
    return [
        Case("gaussian", 5, 3, 20, 500),
        Case("gaussian", 20, 7, 1, 5_000),
        Case("gmm", 7, 7, 4, 500, M=8),
    ]


def make_params(case: Case) -> dict[str, np.ndarray]:
    """Well-separated, sticky model; variances are per feature ("diag")."""
    rng = np.random.default_rng(case.seed)
    K, D = case.K, case.D
    startprob = rng.dirichlet(np.ones(K))
    # Sticky rows: 0.8 on the diagonal, the rest spread by a Dirichlet draw.
    off = rng.dirichlet(np.ones(K - 1), size=K) * 0.2
    transmat = np.empty((K, K))
    for k in range(K):
        transmat[k] = np.insert(off[k], k, 0.8)
    spread = 3.0 * K ** (1.0 / D)
    if case.kind == "gmm":
        M = case.M
        centres = rng.normal(0.0, spread, size=(K, 1, D))
        means = centres + rng.normal(0.0, 1.5, size=(K, M, D))
        covars = rng.uniform(0.3, 1.5, size=(K, M, D))
        weights = rng.dirichlet(2.0 * np.ones(M), size=K)
        return dict(
            startprob=startprob, transmat=transmat, weights=weights, means=means, covars=covars
        )
    means = rng.normal(0.0, spread, size=(K, D))
    covars = rng.uniform(0.5, 2.0, size=(K, D))
    return dict(startprob=startprob, transmat=transmat, means=means, covars=covars)


def sample(case: Case, params: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Draw (X, lengths) from the model; X has shape (n_seq * seq_len, D)."""
    rng = np.random.default_rng(case.seed + 1)
    K = case.K
    cdf_start = np.cumsum(params["startprob"])
    cdf_trans = np.cumsum(params["transmat"], axis=1)
    cdf_start[-1] = cdf_trans[:, -1] = 1.0
    states = np.empty(case.T, dtype=np.int64)
    u = rng.random(case.T)
    rows = [row.tolist() for row in cdf_trans]
    import bisect

    pos = 0
    for _ in range(case.n_seq):
        s = int(np.searchsorted(cdf_start, u[pos], side="right"))
        states[pos] = s
        for t in range(pos + 1, pos + case.seq_len):
            s = bisect.bisect_right(rows[s], u[t])
            states[t] = s
        pos += case.seq_len
    noise = rng.standard_normal((case.T, case.D))
    if case.kind == "gmm":
        cdf_w = np.cumsum(params["weights"], axis=1)
        cdf_w[:, -1] = 1.0
        comp = (rng.random(case.T)[:, None] > cdf_w[states]).sum(axis=1)
        mu = params["means"][states, comp]
        var = params["covars"][states, comp]
    else:
        mu = params["means"][states]
        var = params["covars"][states]
    X = mu + np.sqrt(var) * noise
    assert states.max() < K
    return X, np.full(case.n_seq, case.seq_len, dtype=np.int64)


def write_case(case: Case, path: str) -> None:
    """Sample the case and write it for the workers."""
    params = make_params(case)
    X, lengths = sample(case, params)
    arrays: dict[str, Any] = {f"p_{k}": v for k, v in params.items()}
    np.savez(path, X=X, lengths=lengths, **arrays)
