"""Every ArviZ call of the Bayesian layer, so that the next ArviZ API change lands here only.

ArviZ 1.x returns `xarray.DataTree` objects (as PyMC 6's `pm.sample` does); diagnostics run on
``idata.posterior.to_dataset()``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

__all__ = ["to_datatree", "rhat", "ess", "summary", "posterior_dataset", "set_group", "loo", "load"]


def to_datatree(
    groups: Mapping[str, Mapping[str, np.ndarray]],
    *,
    dims: Mapping[str, Sequence[str]] | None = None,
    coords: Mapping[str, Any] | None = None,
    attrs: Mapping[str, Any] | None = None,
) -> xr.DataTree:
    """Build ArviZ data from plain arrays.

    Parameters
    ----------
    groups : mapping of group name to mapping of variable name to ndarray
        Sampled groups (``posterior``, ``sample_stats``) have leading (chain, draw) axes.
    dims, coords : mapping, optional
        Dimension names per variable (after chain and draw) and their coordinates.
    attrs : mapping, optional
        Attributes stored on the root and on the posterior group.

    Returns
    -------
    xarray.DataTree
    """
    import arviz as az

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        tree = az.from_dict(
            {name: dict(group) for name, group in groups.items()},
            dims={k: list(v) for k, v in (dims or {}).items()},
            coords=dict(coords or {}),
        )
    clean = {k: _attr_value(v) for k, v in (attrs or {}).items()}
    tree.attrs.update(clean)
    if "posterior" in tree.children:
        tree["posterior"].attrs.update(clean)
    return tree


def _attr_value(value: Any) -> Any:
    # netCDF attributes take numbers, strings and 1-D arrays only
    if value is None:
        return "None"
    if isinstance(value, bool | np.bool_):
        return int(value)
    if isinstance(value, np.ndarray):
        return value.ravel()
    return value


def posterior_dataset(idata: xr.DataTree, group: str = "posterior") -> xr.Dataset:
    """The ``group`` of ``idata`` as an `xarray.Dataset`."""
    if group not in idata.children:
        raise ValueError(
            f"`idata` has no {group!r} group; it has {sorted(idata.children)}. Pass the result "
            "of a sampler of this package or of `pm.sample`"
        )
    return idata[group].to_dataset()


def _quiet_stat(func: Any, data: xr.Dataset, var_names: Sequence[str] | None, **kw: Any) -> Any:
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        # constant chains (a structural zero, an always-equal count) give 0/0 -> NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        return func(data, var_names=list(var_names) if var_names is not None else None, **kw)


def rhat(
    idata: xr.DataTree, var_names: Sequence[str] | None = None, group: str = "posterior"
) -> xr.Dataset:
    """Rank-normalized split R-hat of every variable (NaN for constant variables).

    Parameters
    ----------
    idata : xarray.DataTree
    var_names : sequence of str, optional
    group : str

    Returns
    -------
    xarray.Dataset
    """
    import arviz as az

    return _quiet_stat(az.rhat, posterior_dataset(idata, group), var_names)


def ess(
    idata: xr.DataTree,
    var_names: Sequence[str] | None = None,
    method: str = "bulk",
    group: str = "posterior",
) -> xr.Dataset:
    """Effective sample size (``method`` "bulk" or "tail") of every variable.

    Parameters
    ----------
    idata : xarray.DataTree
    var_names : sequence of str, optional
    method : {"bulk", "tail"}
    group : str

    Returns
    -------
    xarray.Dataset
    """
    import arviz as az

    return _quiet_stat(az.ess, posterior_dataset(idata, group), var_names, method=method)


def mcse(
    idata: xr.DataTree, var_names: Sequence[str] | None = None, group: str = "posterior"
) -> xr.Dataset:
    """Monte Carlo standard error of the posterior mean of every variable."""
    import arviz as az

    return _quiet_stat(az.mcse, posterior_dataset(idata, group), var_names)


def summary(idata: xr.DataTree, var_names: Sequence[str] | None = None) -> Any:
    """ArviZ summary table (pandas DataFrame) of ``var_names``."""
    import arviz as az

    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        return az.summary(idata, var_names=list(var_names) if var_names is not None else None)


def bfmi(idata: xr.DataTree) -> np.ndarray:
    """E-BFMI per chain from the ``energy`` sample statistic."""
    import arviz as az

    out = az.bfmi(idata)
    # ArviZ 1.x returns the sample_stats group with one energy value per chain
    if isinstance(out, xr.DataTree):
        out = out.to_dataset()["energy"]
    return np.asarray(out)


def set_group(idata: xr.DataTree, name: str, data: xr.Dataset) -> xr.DataTree:
    """Add (or replace) group ``name`` of ``idata`` in place; returns ``idata``."""
    idata[name] = xr.DataTree(data)
    return idata


def loo(idata: xr.DataTree, var_name: str | None = None) -> dict[str, Any]:
    """PSIS-LOO on the ``log_likelihood`` group.

    Returns
    -------
    dict
        ``elpd_loo``, ``se``, ``p_loo``, ``pareto_k`` (ndarray, one per observation) and
        ``warning`` (bool: some Pareto k too high for a reliable estimate).
    """
    import arviz as az

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        res = az.loo(idata, pointwise=True, var_name=var_name)
    return {
        "elpd_loo": float(res.elpd),
        "se": float(res.se),
        "p_loo": float(res.p),
        "pareto_k": np.asarray(res.pareto_k).ravel(),
        "warning": bool(res.warning),
    }


def load(path: Any) -> xr.DataTree:
    """Read ArviZ data written by ``DataTree.to_netcdf`` (fully loaded, file closed)."""
    tree = xr.open_datatree(path)
    loaded = tree.load()
    tree.close()
    return loaded
