"""Bayesian layer: Dirichlet-process task decomposition and HMM parameter posteriors.

`dp_mixture` samples a Dirichlet-process Gaussian mixture (collapsed Gibbs with split-merge
moves, in numba); `decompose_task` turns its posterior into a proposal for an HMM.
`build_bayesian_hmm` makes a PyMC model whose hidden states are summed out by the HMM
kernels (`HMMLogLikOp`); `sample_posterior` samples it from EM starts and
`convergence_report` gates the result on R-hat, ESS, divergences and E-BFMI;
`sample_unit_posteriors` samples one HMM per unit, each unit a job on an executor.
`bayes_intent.bayes.predictive` runs the HMM kernels per posterior draw: log-likelihoods for
PSIS-LOO/WAIC, posterior-predictive recognition, segmentation bands and replicated data.
"""

from bayes_intent.bayes.decompose import (
    PeaksResult,
    TaskDecomposition,
    cluster_count_pmf,
    coassignment,
    decompose_task,
    n_clusters,
    peaks_baseline,
    point_partition,
)
from bayes_intent.bayes.dp import DPPrior, GammaPrior, dp_mixture, make_prior
from bayes_intent.bayes.hmm_model import build_bayesian_hmm, model_info
from bayes_intent.bayes.hmm_op import HMMLogLikOp, hmm_loglik, scan_loglik
from bayes_intent.bayes.posterior import convergence_report, sample_posterior
from bayes_intent.bayes.predictive import (
    add_log_likelihood,
    log_likelihood,
    phase_bands,
    posterior_predictive,
    predictive_classify,
    predictive_score,
    segmentation_draws,
    waic,
)
from bayes_intent.bayes.units import sample_unit_posteriors

__all__ = [
    "DPPrior",
    "GammaPrior",
    "HMMLogLikOp",
    "PeaksResult",
    "TaskDecomposition",
    "add_log_likelihood",
    "build_bayesian_hmm",
    "cluster_count_pmf",
    "coassignment",
    "convergence_report",
    "decompose_task",
    "dp_mixture",
    "hmm_loglik",
    "log_likelihood",
    "make_prior",
    "model_info",
    "peaks_baseline",
    "phase_bands",
    "n_clusters",
    "point_partition",
    "posterior_predictive",
    "predictive_classify",
    "predictive_score",
    "sample_posterior",
    "sample_unit_posteriors",
    "scan_loglik",
    "segmentation_draws",
    "waic",
]
