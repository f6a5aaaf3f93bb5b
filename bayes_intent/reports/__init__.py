"""Reports: the posterior diagnostic report (HTML with embedded figures, PNGs beside it)."""

from bayes_intent.reports.files import (
    PosteriorFileError,
    load_posterior,
    posterior_digest,
    save_posterior,
)
from bayes_intent.reports.posterior import SECTIONS, PosteriorReport, posterior_report

__all__ = [
    "SECTIONS",
    "PosteriorFileError",
    "PosteriorReport",
    "load_posterior",
    "posterior_digest",
    "posterior_report",
    "save_posterior",
]
