"""The affordance Bayesian network: Action and object features -> Effect, with CPT posteriors.

A discrete Bayesian network over named variables whose every CPT column keeps its Dirichlet
posterior (prior + counts), so answers come with their uncertainty. Exact answers come from
variable elimination (`bayes_intent.affordance.inference`), compiled once per question
signature and cached, so a recognizer can re-ask "what will the effect be?" every frame with
a new likelihood vector on the Action node at the cost of a few small einsums.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple, Self

import numpy as np
import pandas as pd
import xarray as xr

from bayes_intent._estimator import Estimator
from bayes_intent._registry import register
from bayes_intent._validation import check_positive_int, check_random_state
from bayes_intent.affordance._data import (
    MISSING,
    as_columns,
    check_label,
    encode,
    infer_states,
)
from bayes_intent.affordance._evidence import EvidenceChecks, names_message
from bayes_intent.affordance.compiled import CompiledQuery
from bayes_intent.affordance.estimation import em_fit
from bayes_intent.affordance.files import KIND, SCHEMA_VERSION, NetworkFiles
from bayes_intent.affordance.graph import check_edges, parents_of, topological_order
from bayes_intent.affordance.inference import EliminationPlan, compile_plan, run_plan
from bayes_intent.affordance.predictive import answer_draws
from bayes_intent.affordance.priors import prior_concentration
from bayes_intent.exceptions import NotFittedError

__all__ = [
    "DEFAULT_STATES",
    "DEFAULT_STRUCTURE",
    "ActionChoice",
    "AffordanceNetwork",
    "CompiledQuery",
]


#: States of the published network's variables. Action: the gestures of `sim.human`; Shape,
#: Size, Colour: object features (the scene's mug, bottle, box and obstacle are white, green,
#: brown and red cylinders and boxes); Effect: the scene's effect labels.
DEFAULT_STATES: dict[str, tuple[str, ...]] = {
    "Action": ("tap", "grasp", "push"),
    "Shape": ("cylinder", "box"),
    "Size": ("small", "medium", "large"),
    "Colour": ("white", "green", "brown", "red"),
    "Effect": ("knocked_over", "lifted", "moved_far", "moved_little", "not_moved"),
}

#: The published structure: the action and every object feature are parents of the effect.
DEFAULT_STRUCTURE: tuple[tuple[str, str], ...] = (
    ("Action", "Effect"),
    ("Shape", "Effect"),
    ("Size", "Effect"),
    ("Colour", "Effect"),
)

_PRIORS = ("bdeu", "k2")


class ActionChoice(NamedTuple):
    """The answer of `AffordanceNetwork.best_action`.

    Attributes
    ----------
    action : str or int or bool
        The action with the highest probability of the goal effect (the first on ties).
    probabilities : xarray.DataArray
        ``p(Effect = goal | Action = a, features)`` for every action, dim ``Action``.
    """

    action: Any
    probabilities: xr.DataArray


class AffordanceNetwork(EvidenceChecks, NetworkFiles, Estimator):
    """A discrete Bayesian network with Dirichlet posteriors on its CPT columns.

    Parameters
    ----------
    structure : sequence of (str, str), optional
        ``(parent, child)`` edges. ``None`` is the published affordance structure
        `DEFAULT_STRUCTURE`: ``Action``, ``Shape``, ``Size`` and ``Colour`` are the parents of
        ``Effect``, with the states of `DEFAULT_STATES` (Action: tap, grasp, push; Shape:
        cylinder, box; Size: small, medium, large; Colour: white, green, brown, red; Effect:
        knocked_over, lifted, moved_far, moved_little, not_moved).
    states : mapping of str to sequence, optional
        State labels (str, int or bool) of some or all variables, in table order; they
        override the defaults. A name not in ``structure`` adds a variable without edges.
        States not given here are inferred in `fit` from the data (sorted distinct values).
    prior : {"bdeu", "k2"} or mapping of str to array-like
        Dirichlet prior of every CPT cell: ``"bdeu"`` puts ``equivalent_sample_size / (r *
        q)`` in each cell of a table with ``r`` states and ``q`` parent configurations;
        ``"k2"`` puts 1. A mapping gives positive concentrations per variable (broadcast to
        that table's shape ``(r, *parent_cards)``); variables it omits get the BDeu prior.
    equivalent_sample_size : float
        The BDeu equivalent sample size.
    tol : float
        EM convergence threshold: stop when the penalized log-likelihood of the observed
        entries grows by less than ``tol`` per row (only used when entries are missing).
    max_iter : int
        Most EM iterations.

    Attributes
    ----------
    states_ : dict of str to list
        State labels of every variable (after `fit` or `from_cpts`).
    n_iter_ : int
        EM iterations run by the last `fit` (0 with complete data).
    converged_ : bool
        Whether that EM converged.
    log_likelihood_ : float
        Log-probability of the observed entries of the training data under the fitted
        (posterior-mean) tables.

    Notes
    -----
    Tables have the layout ``(node, *parents)``: axis 0 is the variable's state and the parent
    axes follow in the order the parents' edges are listed in ``structure``, the layout of a
    pgmpy ``TabularCPD`` with ``evidence=parents`` (pgmpy flattens the parent axes into
    columns). `cpt` is the posterior mean, which is what pgmpy's ``BayesianEstimator`` with
    ``prior_type="BDeu"`` returns.

    Examples
    --------
    >>> import pandas as pd
    >>> from bayes_intent.affordance import AffordanceNetwork
    >>> data = pd.DataFrame({"Action": ["tap", "grasp", "push", "grasp"],
    ...                      "Shape": ["box", "cylinder", "cylinder", "box"],
    ...                      "Size": ["small", "small", "large", "medium"],
    ...                      "Colour": ["red", "white", "green", "brown"],
    ...                      "Effect": ["not_moved", "lifted", "knocked_over", "lifted"]})
    >>> net = AffordanceNetwork().fit(data)
    >>> p = net.query("Effect", evidence={"Shape": "cylinder"},
    ...               virtual_evidence={"Action": [0.1, 0.8, 0.1]})
    >>> p.dims
    ('Effect',)
    """

    _tables: list[np.ndarray]
    _alpha: list[np.ndarray] | None

    def __init__(
        self,
        structure: Sequence[tuple[str, str]] | None = None,
        states: Mapping[str, Sequence[Any]] | None = None,
        prior: str | Mapping[str, Any] = "bdeu",
        equivalent_sample_size: float = 1.0,
        *,
        tol: float = 1e-8,
        max_iter: int = 200,
    ) -> None:
        self.structure = structure
        self.states = states
        self.prior = prior
        self.equivalent_sample_size = equivalent_sample_size
        self.tol = tol
        self.max_iter = max_iter
        edges = check_edges(DEFAULT_STRUCTURE if structure is None else structure)
        declared = {} if structure is not None else {k: list(v) for k, v in DEFAULT_STATES.items()}
        if states is not None:
            if not isinstance(states, Mapping):
                raise TypeError(
                    "`states` must be a mapping of variable name to a list of state labels; "
                    f"got {type(states).__name__}"
                )
            for name, labels in states.items():
                declared[name] = self._check_states(name, labels)
        names: list[str] = []
        for p, c in edges:
            for v in (p, c):
                if v not in names:
                    names.append(v)
        names += [v for v in declared if v not in names]
        if not names:
            raise ValueError(
                "`structure` and `states` name no variables; give edges or declare states"
            )
        if "draw" in names:
            raise ValueError(
                "`draw` is reserved for the draw dimension of `query(..., n_draws=...)`; "
                "rename that variable"
            )
        self._edges = edges
        self._names = tuple(names)
        self._index = {v: i for i, v in enumerate(names)}
        par = parents_of(names, edges)
        self._par = [tuple(self._index[p] for p in par[v]) for v in names]
        self._declared = declared
        if isinstance(prior, str):
            if prior not in _PRIORS:
                raise ValueError(
                    f"`prior` must be one of {list(_PRIORS)} or a mapping of variable name to "
                    f"concentrations; got {prior!r}"
                )
        elif isinstance(prior, Mapping):
            unknown = [k for k in prior if k not in self._index]
            if unknown:
                raise ValueError(
                    f"`prior` names unknown variables {unknown}; {names_message(names)}"
                )
        else:
            raise TypeError(
                f"`prior` must be 'bdeu', 'k2' or a mapping of variable name to concentrations; "
                f"got {type(prior).__name__}"
            )
        if (
            isinstance(equivalent_sample_size, bool)
            or not isinstance(equivalent_sample_size, numbers.Real)
            or not np.isfinite(equivalent_sample_size)
            or equivalent_sample_size <= 0
        ):
            raise ValueError(
                "`equivalent_sample_size` must be a positive finite number; got "
                f"{equivalent_sample_size!r}"
            )
        if isinstance(tol, bool) or not isinstance(tol, numbers.Real) or not tol >= 0:
            raise ValueError(f"`tol` must be a non-negative number; got {tol!r}")
        check_positive_int(max_iter, "max_iter")
        self._plans: dict[tuple, EliminationPlan] = {}

    # ------------------------------------------------------------------ structure
    @staticmethod
    def _check_states(name: str, labels: Any) -> list[Any]:
        if isinstance(labels, str | bytes) or not isinstance(labels, Sequence | np.ndarray):
            raise TypeError(f"`states[{name!r}]` must be a list of state labels; got {labels!r}")
        out = [check_label(s, f"states[{name!r}] entry") for s in labels]
        if len(out) < 1:
            raise ValueError(f"`states[{name!r}]` must list at least one state; got none")
        if len(set(out)) != len(out):
            raise ValueError(f"`states[{name!r}]` lists a state twice; got {out}")
        return out

    @property
    def variables(self) -> tuple[str, ...]:
        """Variable names, in the order of their first appearance in the structure."""
        return self._names

    @property
    def edges(self) -> list[tuple[str, str]]:
        """The ``(parent, child)`` edges."""
        return list(self._edges)

    def parents(self, node: str) -> tuple[str, ...]:
        """Parents of ``node``, in the order of its table's parent axes.

        Parameters
        ----------
        node : str

        Returns
        -------
        tuple of str
        """
        return tuple(self._names[p] for p in self._par[self._var(node, "node")])

    _fitted_attr = "_tables"

    def set_params(self, **params: Any) -> Self:
        """Set constructor arguments (scikit-learn convention).

        ``tol`` and ``max_iter`` only affect the next `fit`; changing ``structure``,
        ``states``, ``prior`` or ``equivalent_sample_size`` declares a new network, so the
        fitted tables are dropped (call `fit` again).

        Parameters
        ----------
        **params
            New values by name.

        Returns
        -------
        self
        """
        if not set(params) <= set(self._param_names()):
            return super().set_params(**params)  # its message names the unknown one
        # the constructor checks every setting (before anything changes) and derives the
        # variables from them
        fresh = type(self)(**(self.get_params(deep=False) | params))
        super().set_params(**params)
        if set(params) - {"tol", "max_iter"}:
            self.__dict__ = fresh.__dict__
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "_tables"):
            raise NotFittedError(
                "this AffordanceNetwork has no CPTs yet; call fit(data) first (or build it with "
                "AffordanceNetwork.from_cpts)"
            )

    def _set_states(self, labels: list[list[Any]]) -> None:
        self._labels = labels
        self._lookup = [{s: k for k, s in enumerate(ls)} for ls in labels]
        self._card = [len(ls) for ls in labels]
        self.states_ = {v: list(ls) for v, ls in zip(self._names, labels, strict=True)}
        self._plans = {}
        self._templates: dict[tuple[int, ...], xr.DataArray] = {}

    def _shape(self, i: int) -> tuple[int, ...]:
        return tuple(self._card[v] for v in (i, *self._par[i]))

    def _prior_tables(self) -> list[np.ndarray]:
        out = []
        for i, name in enumerate(self._names):
            shape = self._shape(i)
            if isinstance(self.prior, Mapping) and name in self.prior:
                raw = np.asarray(self.prior[name])
                if raw.dtype.kind not in "biuf":
                    raise TypeError(f"`prior[{name!r}]` must be numeric; got dtype {raw.dtype}")
                try:
                    a = np.broadcast_to(raw.astype(np.float64), shape).copy()
                except ValueError:
                    raise ValueError(
                        f"`prior[{name!r}]` must broadcast to the table shape {shape} (states of "
                        f"{name!r}, then of its parents {list(self.parents(name))}); got shape "
                        f"{raw.shape}"
                    ) from None
                if not np.all(np.isfinite(a)) or np.any(a <= 0):
                    raise ValueError(
                        f"`prior[{name!r}]` must hold positive finite concentrations; got "
                        f"minimum {float(a.min())!r}"
                    )
                out.append(a)
            else:
                kind = self.prior if isinstance(self.prior, str) else "bdeu"
                out.append(prior_concentration(kind, shape, float(self.equivalent_sample_size)))
        return out

    # ------------------------------------------------------------------ fitting
    def fit(self, data: Any) -> Self:
        """Dirichlet posteriors of every CPT column from discrete observations.

        Parameters
        ----------
        data : pandas.DataFrame or mapping of str to sequence
            One column per variable (every variable must have one), one row per case.
            None / NaN mark missing entries; they are filled in by EM (``tol``,
            ``max_iter``), and a column of only missing entries is a hidden variable (its
            states must be declared). Labels must be among the declared states.

        Returns
        -------
        AffordanceNetwork
            ``self``, fitted.

        Examples
        --------
        >>> from bayes_intent.affordance import AffordanceNetwork
        >>> net = AffordanceNetwork([("A", "B")]).fit({"A": [0, 1, 1], "B": ["x", "y", None]})
        >>> net.states_
        {'A': [0, 1], 'B': ['x', 'y']}
        """
        cols = as_columns(data)
        unknown = [c for c in cols if c not in self._index]
        if unknown:
            raise ValueError(
                f"`data` has columns {unknown} that are not variables of the network; "
                f"{names_message(self._names)}. Drop them or add them to the structure"
            )
        absent = [v for v in self._names if v not in cols]
        if absent:
            raise ValueError(
                f"`data` lacks columns for the variables {absent}; give every variable a column "
                "(all None for a hidden variable whose states are declared)"
            )
        labels = [
            self._declared[v] if v in self._declared else infer_states(cols[v], v)
            for v in self._names
        ]
        codes = np.stack(
            [encode(cols[v], ls, v) for v, ls in zip(self._names, labels, strict=True)], axis=1
        )
        self._set_states(labels)
        alpha = self._prior_tables()
        result = em_fit(codes, self._par, self._card, alpha, tol=self.tol, max_iter=self.max_iter)
        self._alpha = [a + n for a, n in zip(alpha, result.counts, strict=True)]
        self._tables = [a / a.sum(axis=0, keepdims=True) for a in self._alpha]
        self.n_iter_ = result.n_iter
        self.converged_ = result.converged
        self.log_likelihood_ = result.log_likelihood
        self.n_missing_ = int(np.count_nonzero(codes == MISSING))
        return self

    @classmethod
    def from_cpts(
        cls,
        structure: Sequence[tuple[str, str]] | None,
        cpts: Mapping[str, Any],
        states: Mapping[str, Sequence[Any]] | None = None,
    ) -> Self:
        """A network with given (point) CPTs and no posterior.

        Parameters
        ----------
        structure : sequence of (str, str) or None
            ``(parent, child)`` edges; ``None`` for the published structure.
        cpts : mapping of str to array-like
            The table of every variable, shape ``(r, *parent_cards)`` (see `parents`), each
            column summing to one.
        states : mapping of str to sequence, optional
            State labels; variables without them get ``0 .. r - 1``.

        Returns
        -------
        AffordanceNetwork
            Ready for `query` (but not for ``predictive=True`` or ``n_draws``, which need a
            posterior).

        Examples
        --------
        >>> from bayes_intent.affordance import AffordanceNetwork
        >>> net = AffordanceNetwork.from_cpts(
        ...     [("A", "B")], {"A": [0.3, 0.7], "B": [[0.9, 0.2], [0.1, 0.8]]})
        >>> round(float(net.query("B").sel(B=0)), 6)
        0.41
        """
        net = cls(structure, states)
        if not isinstance(cpts, Mapping):
            raise TypeError(f"`cpts` must be a mapping of variable name to table; got {cpts!r}")
        unknown = [k for k in cpts if k not in net._index]
        if unknown:
            raise ValueError(
                f"`cpts` names unknown variables {unknown}; {names_message(net._names)}"
            )
        absent = [v for v in net._names if v not in cpts]
        if absent:
            raise ValueError(f"`cpts` lacks the tables of {absent}; give one for every variable")
        arrays = {}
        for v in net._names:
            arr = np.asarray(cpts[v])
            if arr.dtype.kind not in "biuf":
                raise TypeError(f"`cpts[{v!r}]` must be numeric; got dtype {arr.dtype}")
            arrays[v] = arr.astype(np.float64)
        card = {v: arrays[v].shape[0] if arrays[v].ndim else 0 for v in net._names}
        labels = []
        for v in net._names:
            ls = net._declared.get(v, list(range(card[v])))
            labels.append(ls)
        net._set_states(labels)
        tables = []
        for i, v in enumerate(net._names):
            shape = net._shape(i)
            t = arrays[v]
            if t.shape != shape:
                raise ValueError(
                    f"`cpts[{v!r}]` must have shape {shape} (states of {v!r}, then of its parents "
                    f"{list(net.parents(v))}); got {t.shape}"
                )
            if not np.all(np.isfinite(t)) or np.any(t < 0):
                raise ValueError(f"`cpts[{v!r}]` must hold finite non-negative probabilities")
            sums = t.sum(axis=0)
            if np.any(np.abs(sums - 1.0) > 1e-8):
                raise ValueError(
                    f"every column of `cpts[{v!r}]` must sum to 1 over the states of {v!r} "
                    f"(axis 0); got sums between {float(sums.min())!r} and {float(sums.max())!r}"
                )
            tables.append(t)
        net._tables = tables
        net._alpha = None
        return net

    # ------------------------------------------------------------------ tables
    def _table_array(self, i: int, values: np.ndarray) -> xr.DataArray:
        fam = (i, *self._par[i])
        return xr.DataArray(
            values.copy(),
            dims=tuple(self._names[v] for v in fam),
            coords={self._names[v]: list(self._labels[v]) for v in fam},
        )

    def cpt(self, node: str) -> xr.DataArray:
        """Posterior-mean table ``p(node | parents)``.

        Parameters
        ----------
        node : str

        Returns
        -------
        xarray.DataArray of shape (r, *parent_cards)
            Dims ``(node, *parents)`` with the state labels as coordinates; sums to one over
            ``node``.

        Examples
        --------
        >>> from bayes_intent.affordance import AffordanceNetwork
        >>> net = AffordanceNetwork([("A", "B")]).fit({"A": [0, 1], "B": [0, 1]})
        >>> net.cpt("B").dims
        ('B', 'A')
        """
        i = self._var(node, "node")
        self._check_fitted()
        return self._table_array(i, self._tables[i])

    def cpt_posterior(self, node: str) -> xr.DataArray:
        """Dirichlet concentrations (prior + counts) of every column of ``node``'s table.

        Parameters
        ----------
        node : str

        Returns
        -------
        xarray.DataArray of shape (r, *parent_cards)
            Same layout as `cpt`; column ``[:, j]`` is the posterior ``Dirichlet(alpha[:, j])``.

        Examples
        --------
        >>> from bayes_intent.affordance import AffordanceNetwork
        >>> net = AffordanceNetwork([("A", "B")], prior="k2").fit({"A": [0, 1], "B": [0, 1]})
        >>> net.cpt_posterior("A").values.tolist()
        [2.0, 2.0]
        """
        i = self._var(node, "node")
        self._check_fitted()
        self._check_posterior("cpt_posterior")
        assert self._alpha is not None
        return self._table_array(i, self._alpha[i])

    def _check_posterior(self, what: str) -> None:
        if self._alpha is None:
            raise ValueError(
                f"`{what}` needs the CPTs' Dirichlet posteriors, but this network was built "
                "from point tables (from_cpts); fit it to data instead"
            )

    # ------------------------------------------------------------------ queries
    def _plan(self, q: tuple[int, ...], ev: tuple[int, ...], vv: tuple[int, ...]) -> Any:
        key = (q, ev, vv)
        plan = self._plans.get(key)
        if plan is None:
            plan = compile_plan(self._par, self._card, q, ev, vv)
            self._plans[key] = plan
        return plan

    def query(
        self,
        variables: str | Sequence[str],
        evidence: Mapping[str, Any] | None = None,
        virtual_evidence: Mapping[str, Any] | None = None,
        predictive: bool = False,
        n_draws: int | None = None,
        random_state: Any = None,
    ) -> xr.DataArray:
        """Exact posterior of ``variables`` given the evidence.

        Parameters
        ----------
        variables : str or sequence of str
            One name (a marginal) or several (their joint, axes in this order).
        evidence : mapping of str to label, optional
            Observed states.
        virtual_evidence : mapping of str to array-like of shape (r,), optional
            Likelihood vectors (Pearl's virtual evidence): ``p[k]`` multiplies every term in
            which the variable is in state ``k``, as if a child with these likelihoods had
            been observed. A gesture recognizer's posterior over actions (divided by its prior,
            or as is under a uniform one) enters this way. Non-negative, not all zero; only
            ratios matter.
        predictive : bool
            Return the exact posterior predictive of one new case, ``p(variables | evidence,
            data)`` with every CPT integrated over its Dirichlet posterior. Each CPT column
            enters ``p(variables, evidence | tables)`` at most once per term, and the columns
            are independent, so that integral is the answer with the posterior-mean tables:
            the same numbers as ``predictive=False``, which is defined as inference with the
            posterior-mean tables (`cpt`). ``True`` also checks there is a posterior (it is
            refused for `from_cpts` networks). For several new cases at once (not offered
            here) the two would differ. After a fit with missing entries the posterior is the
            Dirichlet summary `fit` keeps (prior + expected counts), not the exact mixture.
        n_draws : int, optional
            Instead, return this many draws of the answer, each computed with tables drawn
            from the CPTs' Dirichlet posteriors (an extra leading dim ``draw``), for
            credible intervals. Coordinate ``evidence_likelihood`` along ``draw`` holds each
            draw's probability of the evidence: the predictive is the mean of the draws
            weighted by it (without evidence, the plain mean).
        random_state : None, int, SeedSequence or Generator
            Randomness for ``n_draws``.

        Returns
        -------
        xarray.DataArray
            Dims ``variables`` (``("draw", *variables)`` with ``n_draws``), state labels as
            coordinates, summing to one over the query variables. ``attrs["evidence_likelihood"]``
            is the probability of the evidence (times the likelihood vectors).

        Examples
        --------
        >>> from bayes_intent.affordance import AffordanceNetwork
        >>> net = AffordanceNetwork.from_cpts(
        ...     [("A", "B")], {"A": [0.5, 0.5], "B": [[0.9, 0.2], [0.1, 0.8]]})
        >>> net.query("A", evidence={"B": 1}).values.round(4).tolist()
        [0.1111, 0.8889]
        >>> net.query("B", virtual_evidence={"A": [1.0, 3.0]}).values.round(4).tolist()
        [0.375, 0.625]
        """
        self._check_fitted()
        q = self._parse_query(variables)
        ev = self._parse_evidence(evidence, q)
        vv = self._parse_virtual(virtual_evidence, ev)
        if not isinstance(predictive, bool):
            raise TypeError(f"`predictive` must be True or False; got {predictive!r}")
        if predictive:
            self._check_posterior("query(predictive=True)")
        ev_vars = tuple(sorted(ev))
        vv_vars = tuple(sorted(vv))
        plan = self._plan(q, ev_vars, vv_vars)
        ev_codes = [ev[i] for i in ev_vars]
        lik = [vv[i] for i in vv_vars]
        dims = tuple(self._names[i] for i in q)
        coords: dict[str, Any] = {self._names[i]: list(self._labels[i]) for i in q}
        if n_draws is not None:
            n = check_positive_int(n_draws, "n_draws")
            self._check_posterior("query(n_draws=...)")
            rng = check_random_state(random_state)
            assert self._alpha is not None
            values, zs = answer_draws(
                plan, self._tables, self._alpha, self._card, ev_codes, lik, n, rng
            )
            if np.any(zs == 0):
                raise self._impossible(ev, vv)
            coords["draw"] = np.arange(n)
            coords["evidence_likelihood"] = ("draw", zs)
            return xr.DataArray(values, dims=("draw", *dims), coords=coords)
        joint = run_plan(plan, self._tables, ev_codes, lik)
        z = float(joint.sum())
        if not z > 0:
            raise self._impossible(ev, vv)
        # building coordinates is most of the cost of a small answer: copy a template instead
        template = self._templates.get(q)
        if template is None:
            template = xr.DataArray(np.zeros(joint.shape), dims=dims, coords=coords)
            self._templates[q] = template
        out = template.copy(deep=False, data=joint / z)
        out.attrs = {"evidence_likelihood": z}
        return out

    def compile_query(
        self,
        variables: str | Sequence[str],
        evidence: Sequence[str] = (),
        virtual_evidence: Sequence[str] = (),
    ) -> CompiledQuery:
        """A fast callable for one question asked many times with new evidence values.

        Parameters
        ----------
        variables : str or sequence of str
            Query variables.
        evidence : sequence of str
            Names of the variables that will have hard evidence.
        virtual_evidence : sequence of str
            Names of the variables that will have likelihood vectors.

        Returns
        -------
        CompiledQuery

        Examples
        --------
        >>> from bayes_intent.affordance import AffordanceNetwork
        >>> net = AffordanceNetwork.from_cpts(
        ...     [("A", "B")], {"A": [0.5, 0.5], "B": [[0.9, 0.2], [0.1, 0.8]]})
        >>> ask = net.compile_query("B", virtual_evidence=["A"])
        >>> ask(virtual_evidence={"A": [1.0, 3.0]}).round(4).tolist()
        [0.375, 0.625]
        """
        self._check_fitted()
        q = self._parse_query(variables)
        for arg, names in (("evidence", evidence), ("virtual_evidence", virtual_evidence)):
            if isinstance(names, str) or not isinstance(names, Sequence):
                raise TypeError(f"`{arg}` must be a list of variable names; got {names!r}")
        ev = tuple(self._var(v, "evidence") for v in evidence)
        vv = tuple(self._var(v, "virtual_evidence") for v in virtual_evidence)
        both = set(ev) & (set(q) | set(vv))
        if both:
            raise ValueError(
                f"{[self._names[i] for i in sorted(both)]} cannot have hard evidence and be "
                "queried or have virtual evidence too; give each variable one role"
            )
        return CompiledQuery(self, q, ev, vv)

    def best_action(
        self,
        goal_effect: Any,
        features: Mapping[str, Any] | None = None,
        *,
        action: str = "Action",
        effect: str = "Effect",
    ) -> ActionChoice:
        """The action most likely to produce ``goal_effect`` on an object with ``features``.

        Parameters
        ----------
        goal_effect : label
            The wanted state of ``effect``.
        features : mapping of str to label, optional
            Observed object features (any variables other than ``action`` and ``effect``);
            unobserved ones are summed out.
        action, effect : str
            Names of the action and effect variables.

        Returns
        -------
        ActionChoice
            The argmax over actions of ``p(effect = goal | action, features)`` (the first on
            ties) and that table over actions.

        Examples
        --------
        >>> from bayes_intent.affordance import AffordanceNetwork
        >>> net = AffordanceNetwork.from_cpts(
        ...     [("Action", "Effect")],
        ...     {"Action": [0.5, 0.5], "Effect": [[0.9, 0.2], [0.1, 0.8]]},
        ...     states={"Action": ["tap", "grasp"], "Effect": ["not_moved", "lifted"]})
        >>> net.best_action("lifted").action
        'grasp'
        """
        self._check_fitted()
        a = self._var(action, "action")
        e = self._var(effect, "effect")
        if goal_effect not in self._lookup[e]:
            raise ValueError(
                f"`goal_effect` is the unknown state {goal_effect!r}; the states of {effect!r} "
                f"are {self._labels[e]}"
            )
        feats = dict(features or {})
        for role, name in (("action", action), ("effect", effect)):
            if name in feats:
                raise ValueError(
                    f"`features` must not observe the {role} variable {name!r}; it is what "
                    "best_action varies or predicts"
                )
        probs = np.empty(self._card[a])
        for k, label in enumerate(self._labels[a]):
            post = self.query(effect, evidence={**feats, action: label})
            probs[k] = float(post.values[self._lookup[e][goal_effect]])
        table = xr.DataArray(probs, dims=(action,), coords={action: list(self._labels[a])})
        return ActionChoice(self._labels[a][int(np.argmax(probs))], table)

    # ------------------------------------------------------------------ sampling
    def sample(self, n_samples: int, random_state: Any = None) -> pd.DataFrame:
        """Forward-sample complete cases from the posterior-mean tables.

        Parameters
        ----------
        n_samples : int
        random_state : None, int, SeedSequence or Generator

        Returns
        -------
        pandas.DataFrame of shape (n_samples, n_variables)
            One column per variable, holding state labels.

        Examples
        --------
        >>> from bayes_intent.affordance import AffordanceNetwork
        >>> net = AffordanceNetwork.from_cpts([("A", "B")], {"A": [0.5, 0.5],
        ...                                   "B": [[1.0, 0.0], [0.0, 1.0]]})
        >>> df = net.sample(5, random_state=0)
        >>> bool((df["A"] == df["B"]).all())
        True
        """
        self._check_fitted()
        n = check_positive_int(n_samples, "n_samples")
        rng = check_random_state(random_state)
        codes = np.zeros((n, len(self._names)), dtype=np.int64)
        for v in topological_order({i: self._par[i] for i in range(len(self._names))}):
            table = self._tables[v]
            if self._par[v]:
                cols = table[(slice(None), *(codes[:, p] for p in self._par[v]))]  # (r, n)
            else:
                cols = np.broadcast_to(table[:, None], (self._card[v], n))
            cdf = np.cumsum(cols, axis=0)
            u = rng.random(n) * cdf[-1]
            codes[:, v] = np.minimum((u[None, :] >= cdf).sum(axis=0), self._card[v] - 1)
        return pd.DataFrame(
            {
                name: pd.Series(np.asarray(self._labels[i], dtype=object)[codes[:, i]])
                for i, name in enumerate(self._names)
            }
        )


register(KIND, SCHEMA_VERSION)(AffordanceNetwork)
