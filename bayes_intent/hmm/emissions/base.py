"""The emission interface every HMM estimator talks to, and the checks shared by its families.

An emission turns observations into the ``(n_samples, n_states)`` matrix of
``log p(x_t | z_t = k)`` that the kernels consume, and re-estimates its own parameters from
state posteriors: ``new_stats`` -> ``accumulate`` (once per block of rows) -> ``m_step``.
Statistics are plain dicts of arrays and are additive, so blocks or workers are merged by
summing each array (`Emission.merge_stats`).
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Iterator
from typing import Any, ClassVar, Self

import numpy as np

from bayes_intent._validation import check_random_state

__all__ = ["Emission", "DeclaredFiles", "EMPTY_RELATIVE", "EMPTY_ABSOLUTE"]

#: A state or component whose total posterior weight is below ``EMPTY_RELATIVE`` times the
#: total weight of the data (or below ``EMPTY_ABSOLUTE``) is "empty" and keeps its parameters.
EMPTY_RELATIVE = 1e-10
EMPTY_ABSOLUTE = 1e-12

# Row blocks keep temporaries of shape (rows, components, features) near this many elements.
_BLOCK_ELEMENTS = 1 << 22


class Emission(abc.ABC):
    """Observation model of an HMM: one distribution per hidden state.

    Attributes
    ----------
    n_states : int
        Number of hidden states ``K``.
    n_features : int
        Number of columns ``D`` of the observations (1 for categorical symbols).
    kind : str
        Family name (class attribute): ``"gaussian"``, ``"gmm"``, ``"tied"``,
        ``"categorical"`` or ``"frozen"``.
    """

    kind: ClassVar[str] = ""
    n_states: int
    n_features: int

    # ------------------------------------------------------------------ inference
    @abc.abstractmethod
    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """Log-density of every row under every state.

        Parameters
        ----------
        X : ndarray of shape (n_samples, n_features)
            Observations.

        Returns
        -------
        ndarray of shape (n_samples, n_states)
            ``log p(x_t | z_t = k)``, float64; ``-inf`` where the density is zero, never NaN.
        """

    def log_likelihood_into(self, X: np.ndarray, out: np.ndarray) -> np.ndarray:
        """`log_likelihood` written into the caller's array.

        Reusing one buffer across calls saves allocating (and first touching) a fresh
        ``(n_samples, n_states)`` matrix each time, which costs as much as computing it for
        long sequences. The Gaussian families write into ``out`` directly; the default
        copies.

        Parameters
        ----------
        X : ndarray of shape (n_samples, n_features)
        out : ndarray of shape (n_samples, n_states)
            C-contiguous float64; overwritten.

        Returns
        -------
        ndarray
            ``out``.
        """
        X = self._check_X(X)
        out = self._check_out(out, X.shape[0])
        out[...] = self.log_likelihood(X)
        return out

    def log_likelihood_for_stats(self, X: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """`log_likelihood` of an E-step block that `accumulate` will be given next.

        Families with costly per-component work (Gaussian mixtures) keep what `accumulate`
        needs from this pass, so ``log_likelihood_for_stats(X)`` followed by
        ``accumulate(stats, X, gamma)`` on the same rows does that work once. The result is
        the same as `log_likelihood`; accumulating other rows, or after a parameter change,
        is still correct (the kept values are then ignored). The default calls
        `log_likelihood`, or `log_likelihood_into` when given `out`.

        Parameters
        ----------
        X : ndarray of shape (n_samples, n_features)
        out : ndarray of shape (n_samples, n_states), optional
            A buffer the result may be written into (C-contiguous float64); families that
            keep per-component work may return a new array instead.

        Returns
        -------
        ndarray of shape (n_samples, n_states)
        """
        return self.log_likelihood(X) if out is None else self.log_likelihood_into(X, out)

    def frozen_log_likelihood(self) -> Callable[[np.ndarray], np.ndarray]:
        """`log_likelihood` with the current parameters fixed, for many small calls.

        Streaming recognizers evaluate a few rows at a time, where per-call checks of the
        parameters cost more than the densities. The returned function skips them: it
        expects a checked C-contiguous float64 ``(n, n_features)`` array, and after a
        parameter change it must be fetched again (whether it sees in-place edits is
        unspecified). The default returns `log_likelihood` itself.

        Returns
        -------
        callable
            ``X -> ndarray of shape (n, n_states)``, as `log_likelihood`.
        """
        return self.log_likelihood

    # ------------------------------------------------------------------ learning
    @abc.abstractmethod
    def new_stats(self) -> dict[str, np.ndarray]:
        """Zeroed sufficient statistics for one EM iteration.

        The statistics are additive (merge blocks or workers by summing each array) and are
        taken about a reference point fixed by the current parameters, so call `m_step`
        before changing the parameters in any other way.

        Returns
        -------
        dict of str to ndarray
        """

    @abc.abstractmethod
    def accumulate(self, stats: dict[str, np.ndarray], X: np.ndarray, gamma: np.ndarray) -> None:
        """Add the statistics of one block of rows to ``stats`` (in place).

        Parameters
        ----------
        stats : dict of str to ndarray
            From `new_stats`.
        X : ndarray of shape (n_rows, n_features)
            Observations of the block.
        gamma : ndarray of shape (n_rows, n_states)
            State posteriors ``p(z_t = k | X)`` of the same rows.
        """

    @abc.abstractmethod
    def m_step(self, stats: dict[str, np.ndarray]) -> list[str]:
        """Re-estimate the parameters in place from accumulated statistics.

        Parameters
        ----------
        stats : dict of str to ndarray
            Accumulated over all the training data.

        Returns
        -------
        list of str
            Notes on numerical trouble that was handled (empty states kept their parameters,
            covariances were floored); the estimator turns them into ``NumericalWarning``.
        """

    @abc.abstractmethod
    def init_from_assignments(self, X: np.ndarray, state_of_row: np.ndarray, rng: Any) -> None:
        """Set initial parameters from a hard segmentation of the data.

        Parameters
        ----------
        X : ndarray of shape (n_samples, n_features)
            All training observations.
        state_of_row : ndarray of shape (n_samples,) of int
            State of every row (a uniform segmentation or k-means labels).
        rng : None, int, SeedSequence or Generator
            Randomness for the offsets given to states without rows.
        """

    # ------------------------------------------------------------------ generation, size
    @abc.abstractmethod
    def sample(self, states: np.ndarray, rng: Any) -> np.ndarray:
        """Draw one observation per entry of ``states``.

        Parameters
        ----------
        states : ndarray of shape (n_samples,) of int
            Hidden state of every draw.
        rng : None, int, SeedSequence or Generator
            Random source.

        Returns
        -------
        ndarray of shape (n_samples, n_features)
        """

    @abc.abstractmethod
    def n_parameters(self) -> int:
        """Count the free parameters (for BIC/AIC)."""

    # ------------------------------------------------------------------ checks, files
    @abc.abstractmethod
    def validate(self) -> None:
        """Raise ValueError (or TypeError) if the current parameters are not usable."""

    @abc.abstractmethod
    def to_arrays(self) -> dict[str, np.ndarray]:
        """Parameter arrays for saving (no pickle needed)."""

    @abc.abstractmethod
    def config(self) -> dict[str, Any]:
        """JSON-serializable settings that, with `to_arrays`, rebuild the emission."""

    @classmethod
    @abc.abstractmethod
    def from_arrays(cls, config: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        """Rebuild an emission saved with `config` and `to_arrays`."""

    def copy(self) -> Self:
        """Deep copy (through `to_arrays` / `from_arrays`, so it is exactly what a file holds)."""
        arrays = {k: np.array(v, copy=True) for k, v in self.to_arrays().items()}
        return type(self).from_arrays(self.config(), arrays)

    @staticmethod
    def merge_stats(into: dict[str, np.ndarray], other: dict[str, np.ndarray]) -> None:
        """Add ``other``'s statistics to ``into`` in place (e.g. from parallel workers)."""
        for key, value in other.items():
            into[key] += value

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_states={self.n_states}, n_features={self.n_features})"

    # ------------------------------------------------------------------ shared input checks
    def _check_X(self, X: Any, name: str = "X") -> np.ndarray:
        arr = np.asarray(X, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self.n_features:
            raise ValueError(
                f"`{name}` must have shape (n_samples, {self.n_features}) for this emission; "
                f"got {arr.shape}"
            )
        return arr

    def _check_gamma(self, gamma: Any, n_rows: int) -> np.ndarray:
        arr = np.asarray(gamma, dtype=np.float64)
        if arr.shape != (n_rows, self.n_states):
            raise ValueError(
                f"`gamma` must have shape ({n_rows}, {self.n_states}) = (rows of X, n_states); "
                f"got {arr.shape}"
            )
        return arr

    def _check_out(self, out: Any, n_rows: int) -> np.ndarray:
        if not isinstance(out, np.ndarray) or out.dtype != np.float64:
            raise TypeError(
                f"`out` must be a float64 numpy array; got {type(out).__name__}"
                + (f" of dtype {out.dtype}" if isinstance(out, np.ndarray) else "")
            )
        if out.shape != (n_rows, self.n_states) or not out.flags.c_contiguous:
            raise ValueError(
                f"`out` must be C-contiguous of shape ({n_rows}, {self.n_states}) = "
                f"(rows of X, n_states); got shape {out.shape}"
                + ("" if out.flags.c_contiguous else " (not C-contiguous)")
            )
        return out

    def _check_states(self, states: Any) -> np.ndarray:
        arr = np.asarray(states)
        if arr.dtype.kind not in "iu" or arr.ndim != 1:
            raise TypeError(
                f"`states` must be a 1-D integer array; got dtype {arr.dtype} and shape {arr.shape}"
            )
        if arr.size and (arr.min() < 0 or arr.max() >= self.n_states):
            raise ValueError(
                f"`states` must hold states in [0, {self.n_states}); got values from "
                f"{int(arr.min())} to {int(arr.max())}"
            )
        return arr.astype(np.intp)

    def _check_assignments(self, X: Any, state_of_row: Any) -> tuple[np.ndarray, np.ndarray]:
        X = self._check_X(X)
        if X.shape[0] == 0:
            raise ValueError("`X` must contain at least one row to initialize from")
        if not np.all(np.isfinite(X)):
            raise ValueError("`X` must be finite to initialize an emission from it")
        labels = np.asarray(state_of_row)
        if labels.dtype.kind not in "iu":
            raise TypeError(f"`state_of_row` must be an integer array; got dtype {labels.dtype}")
        if labels.shape != (X.shape[0],):
            raise ValueError(
                f"`state_of_row` must have shape ({X.shape[0]},) (one state per row of X); "
                f"got {labels.shape}"
            )
        if labels.size and (labels.min() < 0 or labels.max() >= self.n_states):
            raise ValueError(
                f"`state_of_row` must hold states in [0, {self.n_states}); got values from "
                f"{int(labels.min())} to {int(labels.max())}"
            )
        return X, labels.astype(np.intp)


# ---------------------------------------------------------------------- helpers
def as_rng(rng: Any) -> np.random.Generator:
    """Random generator from None / int / SeedSequence / Generator (never global state)."""
    return check_random_state(rng, "rng")


def as_float_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a new float64 array; TypeError for non-numeric input."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged nested lists and the like
        raise TypeError(f"`{name}` must be a numeric array; could not convert it: {exc}") from exc
    if arr.dtype.kind not in "iuf":
        raise TypeError(
            f"`{name}` must be a numeric (integer or float) array; got dtype {arr.dtype}. "
            "Convert it with np.asarray(..., dtype=float)"
        )
    return np.array(arr, dtype=np.float64)


def check_shape(name: str, arr: np.ndarray, expected: tuple[int, ...], meaning: str) -> None:
    """ValueError naming the expected and received shapes."""
    if arr.shape != expected:
        raise ValueError(f"`{name}` must have shape {expected} = {meaning}; got {arr.shape}")


def check_finite(name: str, arr: np.ndarray) -> None:
    """ValueError at the first non-finite entry."""
    if not np.all(np.isfinite(arr)):
        where = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(
            f"`{name}` must be finite; got {arr[where]} at index {where}. Replace NaN/inf values"
        )


def check_var_floor(var_floor: Any) -> float:
    """Check the relative variance floor and return it as a positive float."""
    try:
        value = float(var_floor)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"`var_floor` must be a positive number; got {var_floor!r}") from exc
    if not np.isfinite(value) or value <= 0:
        raise ValueError(
            f"`var_floor` must be a positive finite number (relative to the data variance); "
            f"got {var_floor!r}. Use a small value such as 1e-6 for almost no flooring"
        )
    return value


def check_weights(name: str, weights: np.ndarray, label: str, atol: float = 1e-8) -> None:
    """Rows of ``weights`` must be non-negative and sum to one."""
    if np.any(weights < 0):
        row = int(np.argwhere(weights < 0)[0][0])
        raise ValueError(
            f"`{name}` must be non-negative; {label} {row} has {weights[row].tolist()}"
        )
    sums = weights.sum(axis=-1)
    bad = np.flatnonzero(np.abs(sums - 1.0) > atol)
    if bad.size:
        raise ValueError(
            f"`{name}` rows must sum to 1 (tolerance {atol:g}); {label} {int(bad[0])} sums to "
            f"{float(sums[bad[0]])!r}. Normalize with w / w.sum(axis=-1, keepdims=True)"
        )


def logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    """``log(sum(exp(a)))`` along ``axis``; rows of only ``-inf`` give ``-inf`` without NaN."""
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(np.exp(a - m), axis=axis)) + np.squeeze(m, axis=axis)
    return out


def logsumexp_middle(a: np.ndarray) -> np.ndarray:
    """`logsumexp` over axis 1 of an (n, m, k) array with a short axis 1.

    One elementwise pass per slice ``a[:, j]`` instead of reductions over a short axis,
    which NumPy runs several times slower.
    """
    top = a[:, 0].copy()
    for j in range(1, a.shape[1]):
        np.maximum(top, a[:, j], out=top)
    top[~np.isfinite(top)] = 0.0
    acc = np.zeros_like(top)
    tmp = np.empty_like(top)
    for j in range(a.shape[1]):
        np.subtract(a[:, j], top, out=tmp)
        acc += np.exp(tmp, out=tmp)
    with np.errstate(divide="ignore"):
        np.log(acc, out=acc)
    acc += top
    return acc


def empty_threshold(total_weight: float) -> float:
    """Total posterior weight below which a state or component counts as empty."""
    return max(EMPTY_RELATIVE * float(total_weight), EMPTY_ABSOLUTE)


def format_indices(idx: np.ndarray | list[int], limit: int = 10) -> str:
    """``[0, 3, 7]`` or ``[0, 1, ..., (25 in all)]`` for notes and messages."""
    items = [int(i) for i in idx]
    if len(items) <= limit:
        return str(items)
    return "[" + ", ".join(map(str, items[:limit])) + f", ... ({len(items)} in all)]"


def require_arrays(arrays: dict[str, np.ndarray], names: tuple[str, ...], kind: str) -> None:
    """ValueError if a saved emission lacks one of its arrays."""
    missing = [n for n in names if n not in arrays]
    if missing:
        raise ValueError(
            f"the saved {kind} emission lacks the array(s) {missing}; got {sorted(arrays)}"
        )


def check_floor_vector(floor: Any, n_features: int) -> np.ndarray:
    """Check the absolute floor ``variance_floor_``: positive, finite, shape (n_features,)."""
    arr = as_float_array("variance_floor_", floor)
    check_shape("variance_floor_", arr, (n_features,), "(n_features,)")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"`variance_floor_` must be positive and finite; got {arr.tolist()}")
    return arr


def row_blocks(n_rows: int, per_row: int, budget: int = _BLOCK_ELEMENTS) -> Iterator[slice]:
    """Slices of rows whose temporaries hold about ``budget`` numbers."""
    step = max(1, budget // max(1, per_row))
    for start in range(0, n_rows, step):
        yield slice(start, min(start + step, n_rows))


def group_rows(labels: np.ndarray, n_groups: int) -> list[np.ndarray]:
    """Row indices of each label ``0 .. n_groups - 1`` (empty arrays for absent labels)."""
    order = np.argsort(labels, kind="stable")
    cuts = np.searchsorted(labels[order], np.arange(1, n_groups))
    return np.split(order, cuts)


class DeclaredFiles:
    """`to_arrays` / `config` / `from_arrays` of an emission, from what it declares.

    A file holds the arrays the constructor takes, in order (`_array_args`), then the
    settings it takes after them (`_setting_args`); the sizes (`_size_names`) are written
    for readers of the file. Gaussian families also keep the absolute variance floor learned
    from the training data (`_saves_floor`), which the constructor cannot know. Put it before
    `Emission` in the bases.
    """

    kind: ClassVar[str]
    _array_args: ClassVar[tuple[str, ...]]
    _setting_args: ClassVar[tuple[str, ...]] = ()
    _size_names: ClassVar[tuple[str, ...]] = ("n_states", "n_features")
    _saves_floor: ClassVar[bool] = False
    n_features: int
    variance_floor_: np.ndarray

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The constructor's arrays (copies), and ``variance_floor`` for Gaussian families."""
        arrays = {name: np.array(getattr(self, name), copy=True) for name in self._array_args}
        if self._saves_floor:
            arrays["variance_floor"] = self.variance_floor_.copy()
        return arrays

    def config(self) -> dict[str, Any]:
        """Kind, sizes and the constructor's settings (JSON-serializable)."""
        config: dict[str, Any] = {"kind": self.kind}
        for name in self._size_names + self._setting_args:
            config[name] = getattr(self, name)
        return config

    @classmethod
    def from_arrays(cls, config: dict[str, Any], arrays: dict[str, np.ndarray]) -> Self:
        """Rebuild from `config` and `to_arrays` output; ValueError names a missing array."""
        floor = ("variance_floor",) if cls._saves_floor else ()
        require_arrays(arrays, cls._array_args + floor, cls.kind)
        args = [arrays[name] for name in cls._array_args]
        args += [config[name] for name in cls._setting_args]
        em = cls(*args)
        if cls._saves_floor:
            em.variance_floor_ = check_floor_vector(arrays["variance_floor"], em.n_features)
        return em
