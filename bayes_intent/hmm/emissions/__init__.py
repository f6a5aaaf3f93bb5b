"""Emission models: per-state observation densities that feed the HMM kernels.

Every family implements `Emission`: a ``(n_samples, n_states)`` log-likelihood matrix,
additive sufficient statistics from state posteriors, a closed-form M-step that reports the
numerical trouble it handled, sampling, parameter checks and array-based save/load.

================================  ========  ==============================================
class                             ``kind``  density of state ``k``
================================  ========  ==============================================
`GaussianEmission`                gaussian  one Gaussian, diagonal or full covariance
`GaussianMixtureEmission`         gmm       a mixture of ``n_mix`` Gaussians of its own
`TiedMixtureEmission`             tied      weights over one codebook shared by all states
`CategoricalEmission`             categorical  a distribution over discrete symbols
`FrozenEmission`                  frozen    any of the above, kept fixed in training
================================  ========  ==============================================

Gaussian families use a relative variance floor (``var_floor`` times the data variance of
each feature, HTK ``HCompV -f`` style); see `bayes_intent.hmm.emissions.gaussian`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bayes_intent.hmm.emissions.base import Emission
from bayes_intent.hmm.emissions.categorical import CategoricalEmission
from bayes_intent.hmm.emissions.frozen import FrozenEmission
from bayes_intent.hmm.emissions.gaussian import GaussianEmission
from bayes_intent.hmm.emissions.mixture import GaussianMixtureEmission
from bayes_intent.hmm.emissions.tied import TiedMixtureEmission

__all__ = [
    "EMISSION_KINDS",
    "CategoricalEmission",
    "Emission",
    "FrozenEmission",
    "GaussianEmission",
    "GaussianMixtureEmission",
    "TiedMixtureEmission",
    "emission_from_arrays",
]

#: Emission class of every ``kind`` string.
EMISSION_KINDS: dict[str, type[Emission]] = {
    cls.kind: cls
    for cls in (
        GaussianEmission,
        GaussianMixtureEmission,
        TiedMixtureEmission,
        CategoricalEmission,
        FrozenEmission,
    )
}


def emission_from_arrays(config: dict[str, Any], arrays: dict[str, np.ndarray]) -> Emission:
    """Rebuild any emission from its `Emission.config` and `Emission.to_arrays`.

    Parameters
    ----------
    config : dict
        Holds ``"kind"`` and the family's settings.
    arrays : dict of str to ndarray
        The saved parameter arrays.

    Returns
    -------
    Emission
    """
    kind = config.get("kind")
    if kind not in EMISSION_KINDS:
        raise ValueError(
            f"unknown emission kind {kind!r}; expected one of {sorted(EMISSION_KINDS)}"
        )
    return EMISSION_KINDS[kind].from_arrays(config, arrays)
