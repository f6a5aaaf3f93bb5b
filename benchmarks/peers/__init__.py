"""Adapters that run each HMM library on the suite's cases, one fresh process per run."""
