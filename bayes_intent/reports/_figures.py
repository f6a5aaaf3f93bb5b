"""Matplotlib figures of a posterior report, from plain arrays (no pyplot, no display).

Plain matplotlib rather than ArviZ plots: the report's layout should not move with the next
ArviZ plotting API, and every figure here is a few lines over NumPy arrays. Figures are
made with `matplotlib.figure.Figure` directly, so rendering leaves the user's pyplot backend
and figure registry alone.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from scipy.stats import rankdata


def _subplots(*args: Any, figsize: tuple[float, float], **kwargs: Any) -> tuple[Figure, Any]:
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


__all__ = [
    "trace_figure",
    "rank_figure",
    "energy_figure",
    "count_figure",
    "transition_figure",
    "segmentation_figure",
    "ppc_figure",
]


def _grid(n: int, cols: int, width: float = 3.2, height: float = 2.2) -> tuple[Figure, Any]:
    rows = max(1, -(-n // cols))
    fig, axes = _subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def trace_figure(draws: Mapping[str, np.ndarray]) -> Figure:
    """Trace (left) and per-chain histogram (right) of each scalar.

    Parameters
    ----------
    draws : mapping of label to ndarray of shape (n_chains, n_draws)
    """
    fig, axes = _subplots(len(draws), 2, figsize=(9.0, 1.7 * len(draws) + 0.4), squeeze=False)
    for (label, x), (ax_t, ax_h) in zip(draws.items(), axes, strict=False):
        for c in range(x.shape[0]):
            ax_t.plot(x[c], lw=0.6, alpha=0.8)
            ax_h.hist(x[c], bins=30, histtype="step", density=True)
        ax_t.set_ylabel(label, fontsize=8)
        ax_h.set_yticks([])
    axes[0, 0].set_title("trace (one colour per chain)", fontsize=9)
    axes[0, 1].set_title("marginal per chain", fontsize=9)
    fig.tight_layout()
    return fig


def rank_figure(draws: Mapping[str, np.ndarray], bins: int = 20) -> Figure:
    """Rank histograms: ranks of the pooled draws, one histogram per chain.

    Well-mixed chains give flat histograms; a chain stuck in another mode (label switching)
    shows as a chain piled at one end.

    Parameters
    ----------
    draws : mapping of label to ndarray of shape (n_chains, n_draws)
    bins : int
    """
    fig, axes = _grid(len(draws), 3)
    for (label, x), ax in zip(draws.items(), axes, strict=False):
        c, s = x.shape
        ranks = rankdata(x.ravel()).reshape(c, s)
        edges = np.linspace(0.5, c * s + 0.5, bins + 1)
        height = 0.9 / c
        for i in range(c):
            h, _ = np.histogram(ranks[i], bins=edges)
            h = h / max(s / bins, 1e-12)  # 1 = uniform
            ax.stairs(i + h * height * 0.5, edges, baseline=i, fill=True)
            ax.axhline(i + 0.5 * height, color="k", lw=0.5, ls="--")
        ax.set_yticks(np.arange(c) + 0.25 * height, [f"chain {i}" for i in range(c)], fontsize=7)
        ax.set_title(label, fontsize=8)
        ax.set_xticks([])
    fig.tight_layout()
    return fig


def energy_figure(energy: np.ndarray | None, diverging: np.ndarray | None) -> Figure:
    """Marginal energy against energy transitions (E-BFMI), and divergences per chain.

    Parameters
    ----------
    energy : ndarray of shape (n_chains, n_draws) or None
    diverging : ndarray of shape (n_chains, n_draws) or None
    """
    fig, (ax_e, ax_d) = _subplots(1, 2, figsize=(9.0, 2.8))
    if energy is not None:
        e = energy - energy.mean(axis=1, keepdims=True)
        ax_e.hist(e.ravel(), bins=40, alpha=0.6, density=True, label="marginal energy")
        ax_e.hist(np.diff(energy, axis=1).ravel(), bins=40, alpha=0.6, density=True,
                  label="energy transition")  # fmt: skip
        ax_e.legend(fontsize=7)
    else:
        ax_e.text(0.5, 0.5, "no energy statistic (not an HMC sampler)", ha="center", va="center")
    ax_e.set_title("energy", fontsize=9)
    if diverging is not None:
        n = diverging.reshape(diverging.shape[0], -1).sum(axis=1)
        ax_d.bar(np.arange(n.size), n, color=["tab:red" if v else "tab:green" for v in n])
        ax_d.set_xticks(np.arange(n.size), [f"chain {i}" for i in range(n.size)], fontsize=7)
    else:
        ax_d.text(0.5, 0.5, "no divergence statistic", ha="center", va="center")
    ax_d.set_title("divergent transitions", fontsize=9)
    fig.tight_layout()
    return fig


def count_figure(pmf: np.ndarray, label: str) -> Figure:
    """Bar chart of a posterior over a count (number of states or clusters).

    Parameters
    ----------
    pmf : ndarray of shape (max_count + 1,)
    label : str
    """
    fig, ax = _subplots(figsize=(5.0, 2.8))
    ax.bar(np.arange(pmf.size), pmf)
    ax.set_xlabel(label)
    ax.set_ylabel("posterior probability")
    fig.tight_layout()
    return fig


def transition_figure(mean: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> Figure:
    """Heatmap of the posterior-mean transition matrix, each cell annotated with its interval.

    Parameters
    ----------
    mean, lower, upper : ndarray of shape (n_states, n_states)
    """
    k = mean.shape[0]
    fig, ax = _subplots(figsize=(1.3 * k + 2.0, 1.1 * k + 1.2))
    im = ax.imshow(mean, vmin=0.0, vmax=1.0, cmap="Blues")
    for i in range(k):
        for j in range(k):
            colour = "white" if mean[i, j] > 0.6 else "black"
            text = f"{mean[i, j]:.2f}\n[{lower[i, j]:.2f}, {upper[i, j]:.2f}]"
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color=colour)
    ax.set_xlabel("to state")
    ax.set_ylabel("from state")
    ax.set_xticks(range(k))
    ax.set_yticks(range(k))
    fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    return fig


def segmentation_figure(
    X: np.ndarray, occupancy: np.ndarray, start: np.ndarray, end: np.ndarray, prob: float
) -> Figure:
    """Data of one sequence, the posterior state occupancy over time and the phase bands.

    Parameters
    ----------
    X : ndarray of shape (n_timesteps, n_features)
    occupancy : ndarray of shape (n_timesteps, n_states)
    start, end : ndarray of shape (n_states, 3)
        Lower, median and upper quantiles of each state's first and last step.
    prob : float
        Probability of the bands.
    """
    t, k = occupancy.shape
    fig, (ax_x, ax_o, ax_b) = _subplots(
        3, 1, figsize=(9.0, 6.0), sharex=True, gridspec_kw={"height_ratios": [2, 2, 1.3]}
    )
    ax_x.plot(X[:, : min(X.shape[1], 6)], lw=0.8)
    ax_x.set_ylabel("features")
    ax_o.stackplot(np.arange(t), occupancy.T, labels=[f"state {i}" for i in range(k)])
    ax_o.set_ylim(0, 1)
    ax_o.set_ylabel("P(state)")
    ax_o.legend(fontsize=7, loc="upper right", ncol=min(k, 6))
    for i in range(k):
        if np.isfinite(start[i, 1]):
            ax_b.plot([start[i, 0], start[i, 2]], [i - 0.15] * 2, lw=4, color="tab:green")
            ax_b.plot([end[i, 0], end[i, 2]], [i + 0.15] * 2, lw=4, color="tab:red")
            ax_b.plot([start[i, 1], end[i, 1]], [i, i], lw=1, color="k")
    ax_b.set_yticks(range(k))
    ax_b.set_ylabel("state")
    ax_b.set_xlabel("time step")
    ax_b.set_title(f"{prob:.0%} bands: start (green) and end (red) of each phase", fontsize=8)
    fig.tight_layout()
    return fig


def ppc_figure(stats: Sequence[tuple[str, np.ndarray, float]]) -> Figure:
    """Histogram of each replicated statistic with the observed value as a line.

    Parameters
    ----------
    stats : sequence of (label, replicated values (n_draws,), observed value)
    """
    fig, axes = _grid(len(stats), 3)
    for (label, rep, obs), ax in zip(stats, axes, strict=False):
        ax.hist(rep, bins=20, color="tab:blue", alpha=0.7)
        ax.axvline(obs, color="k", lw=1.5)
        ax.set_title(label, fontsize=8)
        ax.set_yticks([])
    fig.tight_layout()
    return fig
