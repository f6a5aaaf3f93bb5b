"""Reports: the posterior diagnostic report (HTML with embedded figures, PNGs beside it)."""

from bayes_intent.reports.files import (
    PosteriorFileError,
    load_posterior,
    posterior_digest,
    save_posterior,
)
from bayes_intent.reports.posterior import (
    SECTIONS,
    PosteriorReport,
    default_ci_prob,
    posterior_report,
    sampler_name,
)

__all__ = [
    "SECTIONS",
    "PosteriorFileError",
    "PosteriorReport",
    "default_ci_prob",
    "load_posterior",
    "posterior_digest",
    "posterior_report",
    "sampler_name",
    "save_posterior",
]
