"""Reports: the posterior diagnostic report (HTML with embedded figures, PNGs beside it)."""

from bayes_intent.reports.posterior import (
    SECTIONS,
    PosteriorFileError,
    PosteriorReport,
    load_posterior,
    posterior_report,
)

__all__ = [
    "SECTIONS",
    "PosteriorFileError",
    "PosteriorReport",
    "load_posterior",
    "posterior_report",
]
