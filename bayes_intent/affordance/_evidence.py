"""Reading and checking questions put to a network: variable names, states, likelihood vectors.

`EvidenceChecks` is the part of `AffordanceNetwork` that turns user-facing names and labels
into indices, with one message per mistake (each names the argument, what was received and
the known alternatives). It relies on the network's variable names (``_names``, ``_index``),
state labels (``_labels``, ``_lookup``) and cardinalities (``_card``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["EvidenceChecks", "names_message"]


def names_message(known: Sequence[str]) -> str:
    """The "known variables" part of a message about an unknown name."""
    return f"the known variables are {list(known)}"


class EvidenceChecks:
    """Name, state and likelihood checks shared by `query`, `compile_query` and friends."""

    _names: tuple[str, ...]
    _index: dict[str, int]
    _labels: list[list[Any]]
    _lookup: list[dict[Any, int]]
    _card: list[int]

    def _var(self, name: Any, arg: str) -> int:
        try:
            return self._index[name]
        except (KeyError, TypeError):
            raise ValueError(
                f"`{arg}` names the unknown variable {name!r}; {names_message(self._names)}"
            ) from None

    def _parse_evidence(self, evidence: Any, query: Sequence[int]) -> dict[int, int]:
        if evidence is None:
            return {}
        if not isinstance(evidence, Mapping):
            raise TypeError(
                f"`evidence` must be a mapping of variable name to state; got {evidence!r}"
            )
        out = {}
        for name, value in evidence.items():
            i = self._var(name, "evidence")
            if i in query:
                raise ValueError(
                    f"`evidence` observes {name!r}, which is also a query variable; drop it from "
                    "one of them"
                )
            try:
                out[i] = self._lookup[i][value]
            except (KeyError, TypeError):
                raise ValueError(
                    f"`evidence[{name!r}]` is the unknown state {value!r}; the states of {name!r} "
                    f"are {self._labels[i]}"
                ) from None
        return out

    def _parse_virtual(self, virtual: Any, evidence: Mapping[int, int]) -> dict[int, np.ndarray]:
        if virtual is None:
            return {}
        if not isinstance(virtual, Mapping):
            raise TypeError(
                "`virtual_evidence` must be a mapping of variable name to likelihood vector; "
                f"got {virtual!r}"
            )
        out = {}
        for name, vec in virtual.items():
            i = self._var(name, "virtual_evidence")
            if i in evidence:
                raise ValueError(
                    f"{name!r} has both hard evidence and virtual evidence; give one of them"
                )
            out[i] = self._check_likelihood(name, i, vec)
        return out

    def _check_likelihood(self, name: str, i: int, vec: Any) -> np.ndarray:
        if isinstance(vec, np.ndarray):
            arr = vec
        else:
            try:
                arr = np.asarray(vec)
            except ValueError as exc:  # ragged nested lists
                raise TypeError(
                    f"`virtual_evidence[{name!r}]` must be a 1-D numeric array; could not convert "
                    f"it: {exc}"
                ) from exc
        r = self._card[i]
        if arr.shape != (r,):
            raise ValueError(
                f"`virtual_evidence[{name!r}]` must be a likelihood vector of shape ({r},), one "
                f"entry per state {self._labels[i]}; got shape {arr.shape}"
            )
        if arr.dtype != np.float64:
            if arr.dtype.kind not in "biuf":
                raise TypeError(
                    f"`virtual_evidence[{name!r}]` must be numeric; got dtype {arr.dtype}"
                )
            arr = arr.astype(np.float64)
        lo = arr.min()
        if not lo >= 0 or not np.isfinite(arr.max()):
            raise ValueError(
                f"`virtual_evidence[{name!r}]` must hold finite non-negative likelihoods; got "
                f"{arr.tolist()}"
            )
        if not arr.max() > 0:
            raise ValueError(
                f"`virtual_evidence[{name!r}]` is all zeros, which rules out every state of "
                f"{name!r}; give at least one positive likelihood"
            )
        return arr

    def _parse_query(self, variables: Any) -> tuple[int, ...]:
        names = [variables] if isinstance(variables, str) else variables
        if not isinstance(names, Sequence) or len(names) == 0:
            raise ValueError(
                "`variables` must be a variable name or a non-empty list of names; got "
                f"{variables!r}"
            )
        q = tuple(self._var(v, "variables") for v in names)
        if len(set(q)) != len(q):
            raise ValueError(f"`variables` lists a variable twice; got {list(names)}")
        return q

    def _impossible(self, evidence: Mapping[int, int], virtual: Iterable[int]) -> ValueError:
        shown = {self._names[i]: self._labels[i][k] for i, k in evidence.items()}
        extra = f" with virtual evidence on {[self._names[i] for i in virtual]}" if virtual else ""
        return ValueError(
            f"the evidence {shown}{extra} has probability zero under this network, so the "
            "posterior is undefined; check the evidence (or the CPTs' zero entries)"
        )
