"""A query signature compiled for per-frame use: new likelihood vectors at the cost of a matvec.

The answer is multilinear in the likelihood vectors, so for fixed hard-evidence values the
network can be reduced once to a table over the query and virtual-evidence variables
(``p(query, virtual variables, evidence)``); each call then only contracts that table with the
new likelihood vectors and normalizes. The reduced tables are cached per tuple of
hard-evidence values (object features change far less often than the recognizer's posterior).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from bayes_intent.affordance.inference import compile_plan, run_plan

__all__ = ["CompiledQuery"]

# Reduced tables kept per compiled query; the cache is emptied when it grows past this.
_CACHE_SIZE = 4096


class CompiledQuery:
    """One query signature of a network, compiled for repeated calls.

    Build it with `AffordanceNetwork.compile_query`. It uses the network's posterior-mean
    tables as they were when it was compiled (refitting the network does not change it), and
    returns plain arrays, so it is the cheap way to re-query every frame.

    Parameters
    ----------
    network : AffordanceNetwork
        A fitted network.
    query, evidence, virtual : tuple of int
        Variable indices of the query, hard-evidence and virtual-evidence variables.

    Attributes
    ----------
    variables, evidence, virtual_evidence : tuple of str
        The signature's variable names.

    Examples
    --------
    >>> from bayes_intent.affordance import AffordanceNetwork
    >>> net = AffordanceNetwork.from_cpts(
    ...     [("A", "B")], {"A": [0.5, 0.5], "B": [[0.9, 0.2], [0.1, 0.8]]})
    >>> ask = net.compile_query("B", virtual_evidence=["A"])
    >>> ask(virtual_evidence={"A": [1.0, 3.0]}).round(4).tolist()
    [0.375, 0.625]
    """

    def __init__(
        self,
        network: Any,
        query: tuple[int, ...],
        evidence: tuple[int, ...],
        virtual: tuple[int, ...],
    ) -> None:
        self._net = network
        self._tables = network._tables
        self._query = query
        self._evidence = evidence
        self._virtual = virtual
        kept = query + tuple(v for v in virtual if v not in query)
        self._plan = compile_plan(network._par, network._card, kept, evidence, ())
        letters = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXY"
        axis = {v: letters[a] for a, v in enumerate(kept)}
        spec = "".join(axis[v] for v in kept)
        out = "".join(axis[v] for v in query)
        self._spec = spec + "".join("," + axis[v] for v in virtual) + "->" + out
        # the same with a leading frame axis (Z) on every likelihood and on the answer
        self._frame_spec = spec + "".join(",Z" + axis[v] for v in virtual) + "->Z" + out
        # the frequent case (one likelihood on a summed-out variable, one query variable) is a
        # matrix-vector product
        self._matvec = len(query) == 1 and len(virtual) == 1 and virtual[0] not in query
        self._cache: dict[tuple[int, ...], np.ndarray] = {}
        names = network._names
        self.variables = tuple(names[i] for i in query)
        self.evidence = tuple(names[i] for i in evidence)
        self.virtual_evidence = tuple(names[i] for i in virtual)

    def _reduced(self, codes: tuple[int, ...]) -> np.ndarray:
        table = self._cache.get(codes)
        if table is None:
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.clear()
            table = run_plan(self._plan, self._tables, codes)
            self._cache[codes] = table
        return table

    def _mismatch(self, ev: Mapping[str, Any], vv: Mapping[str, Any]) -> ValueError:
        return ValueError(
            f"this compiled query needs evidence on exactly {list(self.evidence)} and "
            f"virtual evidence on exactly {list(self.virtual_evidence)}; got {list(ev)} and "
            f"{list(vv)}"
        )

    def __call__(
        self,
        evidence: Mapping[str, Any] | None = None,
        virtual_evidence: Mapping[str, Any] | None = None,
    ) -> np.ndarray:
        """Posterior of the query variables for these evidence values.

        Parameters
        ----------
        evidence : mapping of str to label
            A state for each compiled evidence variable.
        virtual_evidence : mapping of str to array-like of shape (r,)
            A likelihood vector for each compiled virtual-evidence variable.

        Returns
        -------
        ndarray
            The normalized posterior, axes in the order of ``variables``.
        """
        net = self._net
        names = net._names
        ev = evidence or {}
        vv = virtual_evidence or {}
        if len(ev) != len(self._evidence) or len(vv) != len(self._virtual):
            raise self._mismatch(ev, vv)
        try:
            codes = tuple(net._lookup[i][ev[names[i]]] for i in self._evidence)
            lik = [net._check_likelihood(names[i], i, vv[names[i]]) for i in self._virtual]
        except (KeyError, TypeError):
            given = net._parse_evidence(ev, self._query)  # names a bad variable or state
            net._parse_virtual(vv, given)
            raise self._mismatch(ev, vv) from None
        table = self._reduced(codes)
        if self._matvec:
            joint = table @ lik[0]
        elif lik:
            joint = np.einsum(self._spec, table, *lik)
        else:
            joint = table
        z = joint.sum()
        if not z > 0:
            raise net._impossible(dict(zip(self._evidence, codes, strict=True)), self._virtual)
        return joint / z

    def frames(
        self,
        evidence: Mapping[str, Any] | None = None,
        virtual_evidence: Mapping[str, Any] | None = None,
    ) -> np.ndarray:
        """Posteriors for a whole sequence of likelihood vectors at once.

        Parameters
        ----------
        evidence : mapping of str to label
            A state for each compiled evidence variable (the same for every frame).
        virtual_evidence : mapping of str to array-like of shape (n_samples, r)
            One likelihood vector per frame for each compiled virtual-evidence variable (e.g.
            a recognizer's (T, K) posterior over actions); the same ``n_samples`` for all.

        Returns
        -------
        ndarray of shape (n_samples, *query_cards)
            Row ``t`` equals ``self(evidence, {name: lik[t], ...})``.

        Examples
        --------
        >>> from bayes_intent.affordance import AffordanceNetwork
        >>> net = AffordanceNetwork.from_cpts(
        ...     [("A", "B")], {"A": [0.5, 0.5], "B": [[0.9, 0.2], [0.1, 0.8]]})
        >>> ask = net.compile_query("B", virtual_evidence=["A"])
        >>> ask.frames(virtual_evidence={"A": [[1.0, 3.0], [1.0, 0.0]]}).round(4).tolist()
        [[0.375, 0.625], [0.9, 0.1]]
        """
        net = self._net
        names = net._names
        ev = evidence or {}
        vv = virtual_evidence or {}
        if not self._virtual:
            raise ValueError(
                "`frames` needs virtual-evidence variables; this query was compiled without "
                "them, so call it directly"
            )
        if len(ev) != len(self._evidence) or len(vv) != len(self._virtual):
            raise self._mismatch(ev, vv)
        try:
            codes = tuple(net._lookup[i][ev[names[i]]] for i in self._evidence)
            raw = [vv[names[i]] for i in self._virtual]
        except (KeyError, TypeError):
            net._parse_evidence(ev, self._query)  # names a bad variable or state
            for name in vv:
                net._var(name, "virtual_evidence")
            raise self._mismatch(ev, vv) from None
        lik = [
            self._check_frames(names[i], net._card[i], x)
            for i, x in zip(self._virtual, raw, strict=True)
        ]
        lengths = {names[i]: x.shape[0] for i, x in zip(self._virtual, lik, strict=True)}
        if len(set(lengths.values())) > 1:
            raise ValueError(
                f"every `virtual_evidence` array must have the same number of frames; got {lengths}"
            )
        table = self._reduced(codes)
        if self._matvec:
            joint = lik[0] @ table.T
        else:
            joint = np.einsum(self._frame_spec, table, *lik)
        z = joint.reshape(joint.shape[0], -1).sum(axis=1)
        bad = np.flatnonzero(~(z > 0))
        if bad.size:
            raise ValueError(
                f"at frame {int(bad[0])} (and {bad.size - 1} others) the evidence has probability "
                "zero under this network, so the posterior is undefined; check the evidence "
                "and the likelihoods"
            )
        return joint / z.reshape((-1,) + (1,) * (joint.ndim - 1))

    @staticmethod
    def _check_frames(name: str, r: int, value: Any) -> np.ndarray:
        arr = np.asarray(value)
        if arr.dtype.kind not in "biuf":
            raise TypeError(f"`virtual_evidence[{name!r}]` must be numeric; got dtype {arr.dtype}")
        if arr.ndim != 2 or arr.shape[1] != r or arr.shape[0] == 0:
            raise ValueError(
                f"`virtual_evidence[{name!r}]` must have shape (n_samples, {r}) with "
                f"n_samples >= 1; got shape {arr.shape}"
            )
        arr = arr.astype(np.float64, copy=False)
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            row = int(np.flatnonzero(~np.all(np.isfinite(arr) & (arr >= 0), axis=1))[0])
            raise ValueError(
                f"`virtual_evidence[{name!r}]` must hold finite non-negative likelihoods; frame "
                f"{row} is {arr[row].tolist()}"
            )
        zero = np.flatnonzero(~np.any(arr > 0, axis=1))
        if zero.size:
            raise ValueError(
                f"`virtual_evidence[{name!r}]` is all zeros at frame {int(zero[0])} ({zero.size} "
                f"frames in all), which rules out every state of {name!r}; give each frame at "
                "least one positive likelihood"
            )
        return arr
