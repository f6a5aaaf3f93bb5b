"""Posterior files: netCDF written with a checksum of every value, read with clear errors.

`save_posterior` stores a SHA-256 of every variable (names, dimensions, dtype, shape,
values) as a root attribute, since netCDF itself checksums nothing; `load_posterior` turns
any failure to read a file into `PosteriorFileError` naming it, verifies that checksum when
present and requires a ``posterior`` group. Plain ``idata.to_netcdf`` files still load, with
only their structure checked.
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
from pathlib import Path

import numpy as np
import xarray as xr

from bayes_intent.bayes import _arviz

__all__ = [
    "DIGEST_ATTR",
    "PosteriorFileError",
    "load_posterior",
    "posterior_digest",
    "save_posterior",
]


class PosteriorFileError(ValueError):
    """A posterior file cannot be read: damaged, truncated, not netCDF, or without a posterior."""


#: Root attribute in which `save_posterior` stores the checksum of every variable.
DIGEST_ATTR = "bayes_intent_sha256"


def posterior_digest(idata: xr.DataTree) -> str:
    """SHA-256 over every variable of every group: names, dimensions, dtype, shape, values.

    Attributes are left out (netCDF may rewrite them); strings are hashed as text so a
    fixed-width and a variable-length string array with the same text agree.

    Parameters
    ----------
    idata : xarray.DataTree

    Returns
    -------
    str
        64 lowercase hex digits.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t = xr.DataTree.from_dict({"posterior": xr.Dataset({"mu": ("draw", np.zeros(3))})})
    >>> len(posterior_digest(t))
    64
    """
    digest = hashlib.sha256()
    for node in sorted(idata.subtree, key=lambda n: n.path):
        ds = node.to_dataset()
        for name in sorted(str(v) for v in ds.variables):
            values = np.asarray(ds.variables[name].values)
            text = values.dtype.kind in "OSU"
            head = [node.path, name, list(map(str, ds.variables[name].dims)), list(values.shape)]
            head.append("text" if text else values.dtype.str)
            digest.update(json.dumps(head).encode("utf-8"))
            if text:
                # netCDF stores a missing string (None, e.g. nutpie's divergence_message of a
                # draw that did not diverge) as "", so both hash as ""
                flat = ["" if v is None else str(v) for v in values.ravel().tolist()]
                digest.update(json.dumps(flat).encode())
            else:
                digest.update(np.ascontiguousarray(values).tobytes())
    return digest.hexdigest()


def _strings_without_none(tree: xr.DataTree) -> xr.DataTree:
    """``tree`` with missing strings (None) in text variables written as "".

    netCDF has no missing string: nutpie's ``divergence_message`` is None for every draw that
    did not diverge, and an all-None variable would come back as float NaN, so the file would
    not match its checksum.
    """
    for node in tree.subtree:
        for name, var in list(node.data_vars.items()):
            if var.dtype.kind == "O":
                text = np.array(["" if v is None else str(v) for v in var.values.ravel()])
                node[str(name)] = var.copy(data=text.reshape(var.shape).astype(str))
    return tree


def save_posterior(idata: xr.DataTree, path: str | Path) -> Path:
    """Write ArviZ data to netCDF with a checksum that `load_posterior` verifies.

    netCDF itself carries no checksum of the values, so a file damaged inside its numbers
    would otherwise load with wrong draws; this one is refused instead. The file is
    written under a temporary name and renamed into place.

    Parameters
    ----------
    idata : xarray.DataTree
        The sampler's result (at least a ``posterior`` group).
    path : str or Path
        Target ``.nc`` file.

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> save_posterior(idata, "post.nc")  # doctest: +SKIP
    """
    if not isinstance(idata, xr.DataTree):
        raise TypeError(f"`idata` must be an xarray.DataTree; got {type(idata).__name__}")
    target = Path(path)
    tree = _strings_without_none(idata.copy())
    tree.attrs[DIGEST_ATTR] = posterior_digest(tree)
    tmp = target.with_name(f".{target.name}.{secrets.token_hex(8)}.tmp")
    try:
        tree.to_netcdf(tmp, engine="h5netcdf")
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return target


def load_posterior(path: str | Path) -> xr.DataTree:
    """Read ArviZ data from a netCDF file (`save_posterior` or ``idata.to_netcdf`` writes one).

    A file written by `save_posterior` has its values checked against its checksum; a
    plain ``to_netcdf`` file has only its structure checked.

    Parameters
    ----------
    path : str or Path
        A netCDF-4 (HDF5) file holding at least a ``posterior`` group.

    Returns
    -------
    xarray.DataTree
        Fully loaded; the file is closed.

    Raises
    ------
    PosteriorFileError
        The file is damaged, truncated, not netCDF, or has no ``posterior`` group; the
        message names the file.

    Examples
    --------
    >>> idata = load_posterior("post.nc")  # doctest: +SKIP
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"`idata` file {str(p)!r} does not exist; pass a netCDF file or DataTree")
    try:
        tree = _arviz.load(p)
    # h5py, h5netcdf and xarray raise many unrelated types on a damaged file (OSError,
    # KeyError, TypeError, RuntimeError, ...); all of them mean the same thing here.
    except Exception as exc:
        raise PosteriorFileError(
            f"`idata` file {str(p)!r} is not a readable netCDF posterior "
            f"({type(exc).__name__}: {str(exc)[:200]}); it is damaged, truncated or not a "
            "netCDF-4 file. Write it again with idata.to_netcdf(path)"
        ) from exc
    expected = tree.attrs.get(DIGEST_ATTR)
    if expected is not None and expected != posterior_digest(tree):
        raise PosteriorFileError(
            f"`idata` file {str(p)!r} does not match its checksum (attribute {DIGEST_ATTR!r}); "
            "it is damaged. Write it again with save_posterior"
        )
    if "posterior" not in tree.children:
        raise PosteriorFileError(
            f"`idata` file {str(p)!r} has no 'posterior' group (it has "
            f"{sorted(tree.children)}); pass the file written from sample_posterior's result"
        )
    return tree
