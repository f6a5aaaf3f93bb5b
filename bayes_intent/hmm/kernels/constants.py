"""Thresholds of the fast kernels: precision bounds and the choice of path.

The precision constants are explained in :mod:`bayes_intent.hmm.kernels.scaled` (why a
dropped product or transition is safe, and when a sequence must be redone in log space);
the path thresholds in :mod:`bayes_intent.hmm.kernels.drivers`.  They live here, below
every kernel module, so the vector kernels of ``simd`` and the recursions read the same
values without importing each other.
"""

from __future__ import annotations

# ---------------------------------------------------------------------------------------
# precision of the scaled recursions

TINY = 1e-250
"""Products below this (in per-step normalized units) are dropped to exact zero.

Keeping every stored probability either 0 or >= TINY keeps the arithmetic out of the
slow subnormal range; the kernels account for what is dropped (see ``kernels.scaled``).
"""

EXP_FLOOR = -700.0
"""Arguments below this give exp = 0 (``exp(-700) ~ 1e-304``, still a normal number)."""

DENSE_MIN = 1e-30
TRANS_DROP = 1e-58  # transitions below this are bounded, not multiplied (see model())
CMIN = 1e-200
SMIN = 1e-150
CEND_MIN = 1e-200
DTOL = 1e-13
ABSORB = 1e-30
ZTOL = 1e-8
RATIO_TOL = 1e-11  # sparse models: bound on |prod of identity ratios - 1| (docstring)
RATIO_CMIN = 1e-100  # sparse models: smallest step factor for which that bound holds
EXP_FLUSH_BOUND = 1e-304  # > exp(-700): bound on a flushed shifted emission
SAMPLE_MIN = 1e-200
BOUND_FLUSH = 1e-260  # smallest dropped-mass bound entry kept (relative to the step's mass)
XI_BLOCK = 64  # time steps per block of the transition-count product

# ---------------------------------------------------------------------------------------
# choice of path (measured; see ``kernels.drivers``)

DROP_MIN_K = 40
"""Fewest states for which transitions below ``TRANS_DROP`` are left out (see `model`)."""

CHUNK_MIN = 4096
"""Sequences at least this long (k <= 5, dense) are scored as 8 chunks in parallel."""
LANES_MIN = 3
"""Fewest sequences worth a lane-parallel pass; fewer run one at a time."""
LANE_MAX_T = 16384
"""Longer sequences run one at a time in posteriors / Viterbi (bounds the lane buffers)."""
LANES_MIN_GENERIC = 6
"""Fewest sequences worth a posteriors lane pass with more than 8 states.

A pass costs the same however many of its 8 lanes are used; with more than 8 states it is
only 1.1-2x faster than 8 sequences one at a time, so fewer than 6 run one at a time.
"""
LANES_KP_MAX = 24
"""Posteriors of models with up to this many (padded) states run eight sequences per pass.

Measured against one sequence at a time (CPU time, 8-200 sequences of 50-12,000 rows):
1.4-2x faster at 9-16 states, 1.1-1.7x at 20-24, 0.9-1.1x at 32 (no padding to save and
lane buffers beyond L2).
"""
