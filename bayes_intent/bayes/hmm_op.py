"""The HMM marginal likelihood as a pytensor Op, with its exact gradient, and a scan reference.

`HMMLogLikOp` sums the hidden states out with the forward algorithm of the HMM kernels. Its
gradient needs no extra pass: for log-space parameters,

- d log p / d log_lik[t, k]       = gamma[t, k]            (smoothed state posteriors),
- d log p / d log_transmat[i, j]  = E[#transitions i -> j],
- d log p / d log_startprob[k]    = P(z_0 = k | x),

which forward-backward returns (`bayes_intent.hmm.kernels.posteriors`). So the Op has four
outputs (the log-likelihood and those three statistics) and the gradient of the first is
the product of the output gradient with the other three: a logp+gradient evaluation runs
forward-backward once. Structural zeros (-inf) get zero expected counts.

A numba implementation is registered for the Op, so pytensor's numba mode (and nutpie)
call the same compiled kernels as the object mode (``kernels.posteriors_compiled``) instead
of falling back to object mode. It calls them through one compiled entry point known to
LLVM by name (`_ENTRY_SYMBOL`), compiled once and kept in numba's on-disk cache, so a new
graph compiles in seconds instead of optimizing the kernels again. The sequence offsets are
either fixed in the Op or a fourth, integer input (`hmm_loglik` with a symbolic ``bounds``):
then one compiled graph serves any data set with the same parameters' shapes.

`scan_loglik` is an independent pure-pytensor forward algorithm used to check the Op; its
log-sum-exp shifts by a maximum held under `disconnected_grad` and forbidden moves use a
large negative number rather than -inf, which keeps its gradient finite far in the tails.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytensor
import pytensor.tensor as pt
from llvmlite import binding as llvm
from llvmlite import ir as lir
from numba import carray, cfunc, njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from pytensor.gradient import DisconnectedType, disconnected_grad
from pytensor.graph.basic import Apply
from pytensor.graph.op import Op

from bayes_intent.hmm import kernels
from bayes_intent.hmm.kernels import bounds_fault, posteriors_compiled

__all__ = ["HMMLogLikOp", "hmm_loglik", "scan_loglik"]

_FORBIDDEN = -1e30  # stands for log(0) inside the scan reference


class HMMLogLikOp(Op):
    """Total log-likelihood of concatenated sequences under an HMM, summing out the states.

    Parameters
    ----------
    bounds : tuple of int or None
        Sequence offsets ``(0, l0, l0 + l1, ..., N)`` into the rows of ``log_lik``; ``None``
        makes them a fourth (integer, non-differentiable) input, so one compiled graph serves
        data sets of any length and number of sequences.
    log_endprob : tuple of float
        Log exit probabilities per state (0 where a sequence may end, -inf where not).

    Notes
    -----
    Inputs: ``log_startprob`` (K,), ``log_transmat`` (K, K), ``log_lik`` (N, K)
    [, ``bounds`` (n_sequences + 1,)]. Outputs: ``log_prob`` (scalar), ``start_counts`` (K,),
    ``trans_counts`` (K, K), ``gamma`` (N, K). Only ``log_prob`` is differentiable.
    """

    __props__ = ("bounds", "log_endprob")

    def __init__(self, bounds: tuple[int, ...] | None, log_endprob: tuple[float, ...]) -> None:
        self.bounds = None if bounds is None else tuple(int(b) for b in bounds)
        if self.bounds is not None:
            b = np.asarray(self.bounds, dtype=np.int64)
            # the row count is unknown until evaluation (checked then): here only the shape
            if b.size < 2 or bounds_fault(b, int(b[-1])) >= 0:
                raise ValueError(
                    "`bounds` must be sequence offsets (0, l0, l0 + l1, ..., N) of positive "
                    f"lengths; got {self.bounds[:8]!r}{'...' if b.size > 8 else ''}. Build "
                    "them with np.concatenate([[0], np.cumsum(lengths)])"
                )
        self.log_endprob = tuple(float(v) for v in log_endprob)

    def make_node(self, log_startprob: Any, log_transmat: Any, log_lik: Any, *bounds: Any) -> Apply:  # type: ignore[override]
        """Build the apply node (inputs cast to float64 tensors, bounds to int64)."""
        lpi = pt.as_tensor_variable(log_startprob).astype("float64")
        la = pt.as_tensor_variable(log_transmat).astype("float64")
        ll = pt.as_tensor_variable(log_lik).astype("float64")
        if lpi.ndim != 1 or la.ndim != 2 or ll.ndim != 2:
            raise TypeError(
                "HMMLogLikOp takes log_startprob (K,), log_transmat (K, K) and log_lik (N, K); "
                f"got {lpi.ndim}-D, {la.ndim}-D and {ll.ndim}-D inputs"
            )
        inputs = [lpi, la, ll]
        if (self.bounds is None) != (len(bounds) == 1) or len(bounds) > 1:
            raise TypeError(
                "HMMLogLikOp takes `bounds` as a fourth input exactly when it was built with "
                f"bounds=None; built with bounds={self.bounds!r}, got {len(bounds)} extra inputs"
            )
        if bounds:
            b = pt.as_tensor_variable(bounds[0])
            if b.ndim != 1 or not b.dtype.startswith("int"):
                raise TypeError(f"`bounds` must be a 1-D integer tensor; got {b.type}")
            inputs.append(b.astype("int64"))
        outputs = [pt.dscalar(), pt.dvector(), pt.dmatrix(), pt.dmatrix()]
        return Apply(self, inputs, outputs)

    def perform(self, node: Apply, inputs: Any, output_storage: Any) -> None:
        """Evaluate with the fast kernels (object / C modes)."""
        lpi, la, ll = (np.ascontiguousarray(x, dtype=np.float64) for x in inputs[:3])
        lend = np.asarray(self.log_endprob, dtype=np.float64)
        bounds = np.asarray(self.bounds if self.bounds is not None else inputs[3], np.int64)
        if self.bounds is not None and self.bounds[-1] != ll.shape[0]:
            # the usual way here: pm.set_data with data of another length than the model's
            raise ValueError(
                f"`log_lik` must have the {self.bounds[-1]} rows this HMMLogLikOp was built "
                f"for; got {ll.shape[0]}. Build the model again for new data, or pass `bounds` "
                "as a symbolic input (hmm_loglik with a pm.Data bounds)"
            )
        # `kernels.posteriors` checks the offsets and shapes before any compiled code runs
        post = kernels.posteriors(lpi, la, lend, ll, bounds)
        output_storage[0][0] = np.asarray(post.log_prob.sum())
        output_storage[1][0] = post.start_counts
        output_storage[2][0] = post.trans_counts
        output_storage[3][0] = post.gamma

    def infer_shape(self, node: Apply, input_shapes: list[Any]) -> list[Any]:
        """Output shapes from input shapes."""
        k = input_shapes[0][0]
        return [(), (k,), (k, k), input_shapes[2]]

    def pullback(self, inputs: Any, outputs: Any, cotangents: Any) -> list[Any]:
        """Gradient of ``log_prob`` from the expected statistics of the same node."""
        for g in cotangents[1:]:
            if not isinstance(g.type, DisconnectedType):
                raise NotImplementedError(
                    "HMMLogLikOp is differentiable through its log_prob output only"
                )
        _, start, trans, gamma = outputs
        g = cotangents[0]
        grads = [g * start, g * trans, g * gamma]
        if len(inputs) == 4:  # integer offsets carry no gradient
            grads.append(DisconnectedType()())
        return grads

    def connection_pattern(self, node: Apply) -> list[list[bool]]:
        """Every float input influences every output; the offsets are not differentiable."""
        pattern = [[True] * 4 for _ in range(3)]
        if len(node.inputs) == 4:
            pattern.append([False] * 4)
        return pattern


def hmm_loglik(
    log_startprob: Any, log_transmat: Any, log_lik: Any, bounds: Any, log_endprob: Any = None
) -> pt.TensorVariable:
    """Symbolic total HMM log-likelihood (scalar) through `HMMLogLikOp`.

    Parameters
    ----------
    log_startprob : tensor of shape (K,)
    log_transmat : tensor of shape (K, K)
    log_lik : tensor of shape (N, K)
        Emission log-likelihoods of every row under every state.
    bounds : array-like of int or integer tensor, shape (n_sequences + 1,)
        Cumulative sequence offsets. A symbolic tensor (e.g. ``pm.Data``) keeps them out of
        the graph's constants, so a compiled model can be reused with new data.
    log_endprob : array-like of shape (K,), optional
        Log exit probabilities; default 0 (any state may end a sequence).

    Returns
    -------
    TensorVariable
        Scalar log p(x).
    """
    if log_endprob is None:
        k = int(pt.as_tensor_variable(log_startprob).type.shape[0] or 0)
        if k == 0:
            raise ValueError("`log_endprob` is required when the number of states is not static")
        log_endprob = np.zeros(k)
    lend = tuple(np.asarray(log_endprob, float).tolist())
    if isinstance(bounds, pytensor.graph.basic.Variable):
        return HMMLogLikOp(None, lend)(log_startprob, log_transmat, log_lik, bounds)[0]  # type: ignore[index,return-value]
    b = np.asarray(bounds, dtype=np.int64)
    return HMMLogLikOp(tuple(b.tolist()), lend)(log_startprob, log_transmat, log_lik)[0]  # type: ignore[index,return-value]


_NUMBA_VERSION = 4
"""Salt of pytensor's on-disk cache key for the numba implementation (the Op's class and
props otherwise): raise it whenever `_register_numba` changes, or stale compiled code from an
older version keeps being used (version 2 checks the offsets and shapes; version 3 runs the
fast kernels, ``kernels.posteriors_compiled``, instead of the log-space recursion; version 4
calls them through the compiled entry point `_ENTRY_SYMBOL`)."""

_ENTRY_SYMBOL = "bayes_intent_hmm_op_posteriors_v1"
"""Name under which the compiled entry point of the fast kernels is known to LLVM. The numba
implementation of the Op calls the kernels by this name rather than compiling them in: a
numba function that calls another one links the callee's whole call tree into its own
module and optimizes it again, and pytensor (and nutpie on top of it) nests three or four
such functions, so the kernels' code was optimized once per level (≈ 100 s of a first
compile). Called by name, the kernels are compiled once, into numba's on-disk cache, and
every compiled graph only links a call. Raise the version with the entry's signature."""

_entry: Any = None  # the compiled entry point, kept alive while its address is in use


def _posteriors_entry(lpi_p, la_p, lend_p, ll_p, bounds_p, gamma_p, trans_p, start_p,
                      total_p, k, n_rows, n_bounds):  # fmt: skip  # noqa: ANN001, ANN202
    # C-contiguous views of the caller's buffers: the caller has checked every shape and
    # the offsets (`bounds_fault`), so the kernels may index them unchecked
    lpi = carray(lpi_p, (k,))
    la = carray(la_p, (k, k))
    lend = carray(lend_p, (k,))
    ll = carray(ll_p, (n_rows, k))
    bounds = carray(bounds_p, (n_bounds,))
    gamma = carray(gamma_p, (n_rows, k))
    trans = carray(trans_p, (k, k))
    start = carray(start_p, (k,))
    total = carray(total_p, (2,))
    total[0] = posteriors_compiled(lpi, la, lend, ll, bounds, gamma, trans, start).sum()
    total[1] = 1.0  # done: an exception in the kernels leaves it 0 (numba prints it)
    return 0


def _entry_address() -> int:
    """Compile (or load from numba's cache) the entry point and register its name with LLVM."""
    global _entry
    if _entry is None:
        f64p, i64p = types.CPointer(types.float64), types.CPointer(types.int64)
        sig = types.int64(f64p, f64p, f64p, f64p, i64p, f64p, f64p, f64p, f64p,
                          types.int64, types.int64, types.int64)  # fmt: skip
        _entry = cfunc(sig, cache=True, error_model="numpy")(_posteriors_entry)
        llvm.add_symbol(_ENTRY_SYMBOL, _entry.address)
    return int(_entry.address)


@intrinsic
def _call_entry(typingctx, lpi, la, lend, ll, bounds, gamma, trans, start, total, k, n, nb):  # noqa: ANN001, ANN202, ARG001
    """Call the entry point `_ENTRY_SYMBOL` with the data pointers of C-contiguous arrays."""
    arrays = (lpi, la, lend, ll, bounds, gamma, trans, start, total)
    if not all(isinstance(a, types.Array) and a.layout == "C" for a in arrays):
        return None  # no typing: only C-contiguous arrays are passed as raw pointers
    sig = types.int64(*arrays, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        ptrs = [
            context.make_array(ty)(context, builder, value).data
            for ty, value in zip(signature.args[:9], args[:9], strict=True)
        ]
        i64 = lir.IntType(64)
        fnty = lir.FunctionType(i64, [p.type for p in ptrs] + [i64, i64, i64])
        fn = cgutils.get_or_insert_function(builder.module, fnty, _ENTRY_SYMBOL)
        return builder.call(fn, [*ptrs, *args[9:]])

    return sig, codegen


def _register_numba() -> None:
    from pytensor.link.numba.dispatch.basic import register_funcify_default_op_cache_key

    @register_funcify_default_op_cache_key(HMMLogLikOp)
    def _funcify(op: HMMLogLikOp, node: Any = None, **kwargs: Any) -> Any:
        # the compiled code below calls the entry point by name: it must be known first
        _entry_address()
        lend = np.asarray(op.log_endprob, dtype=np.float64)

        @njit
        def run(lpi, la, ll, bounds):  # noqa: ANN001, ANN202
            k = lpi.shape[0]
            # the same check as the object-mode kernels (`kernels.check_inputs`): the compiled
            # kernels index rows and states unchecked, and new data can shrink `ll`
            if la.shape[0] != k or la.shape[1] != k or ll.shape[1] != k or lend.shape[0] != k:
                raise ValueError(
                    "HMMLogLikOp: `log_startprob` (K,), `log_transmat` (K, K), `log_lik` "
                    "(N, K) and `log_endprob` (K,) must agree on the number of states K"
                )
            if bounds_fault(bounds, ll.shape[0]) >= 0:
                raise ValueError(
                    "HMMLogLikOp: `bounds` must start at 0, increase strictly and end at the "
                    "number of rows of `log_lik`; rebuild them (or the model) for the new data"
                )
            # the fast kernels of the object mode (scaled recursions, lanes, log-space
            # fallback), with their work buffers allocated in compiled code
            gamma = np.zeros(ll.shape)
            trans = np.zeros((k, k))
            start = np.zeros(k)
            total = np.zeros(2)
            # an intrinsic: numba passes the typing context, the call has one argument less
            _call_entry(  # type: ignore[call-arg]
                np.ascontiguousarray(lpi), np.ascontiguousarray(la), lend,
                np.ascontiguousarray(ll), np.ascontiguousarray(bounds), gamma, trans, start,
                total, k, ll.shape[0], bounds.shape[0],
            )  # fmt: skip
            if total[1] != 1.0:
                raise RuntimeError("HMMLogLikOp: the HMM kernels failed (message above)")
            return np.asarray(total[0]), start, trans, gamma

        if op.bounds is None:

            @njit
            def hmm_loglik_numba_data(lpi, la, ll, bounds):  # noqa: ANN001, ANN202
                return run(lpi, la, ll, bounds)

            return hmm_loglik_numba_data, _NUMBA_VERSION

        fixed = np.asarray(op.bounds, dtype=np.int64)

        @njit
        def hmm_loglik_numba(lpi, la, ll):  # noqa: ANN001, ANN202
            return run(lpi, la, ll, fixed)

        return hmm_loglik_numba, _NUMBA_VERSION


_register_numba()


def _stable_lse(x: pt.TensorVariable, axis: int) -> pt.TensorVariable:
    """log-sum-exp whose gradient stays finite: the shift carries no gradient."""
    m = disconnected_grad(pt.max(x, axis=axis, keepdims=True))
    return pt.squeeze(m, axis=axis) + pt.log(pt.sum(pt.exp(x - m), axis=axis))


def scan_loglik(
    log_startprob: Any, log_transmat: Any, log_lik: Any, bounds: Any, log_endprob: Any = None
) -> pt.TensorVariable:
    """Reference forward algorithm in pure pytensor (`pytensor.scan`), one scan per sequence.

    Same arguments and result as `hmm_loglik`; -inf entries become -1e30.

    Returns
    -------
    TensorVariable
        Scalar log p(x).
    """
    bounds = np.asarray(bounds, dtype=np.int64)
    lpi = pt.maximum(pt.as_tensor_variable(log_startprob), _FORBIDDEN)
    la = pt.maximum(pt.as_tensor_variable(log_transmat), _FORBIDDEN)
    ll = pt.as_tensor_variable(log_lik)
    k = int(pt.as_tensor_variable(log_startprob).type.shape[0] or 0)
    lend_np = np.zeros(k) if log_endprob is None else np.asarray(log_endprob, float)
    lend = pt.as_tensor_variable(np.maximum(lend_np, _FORBIDDEN))

    def step(ll_t: Any, log_alpha: Any, la_: Any) -> Any:
        return _stable_lse(log_alpha[:, None] + la_, axis=0) + ll_t

    total = pt.as_tensor_variable(0.0)
    for s, f in zip(bounds[:-1], bounds[1:], strict=False):
        first = lpi + ll[s]
        if f - s > 1:
            # pytensor.scan returns the sequence of forward messages
            alphas = pytensor.scan(
                step,
                sequences=[ll[s + 1 : f]],
                outputs_info=[first],
                non_sequences=[la],
                return_updates=False,
            )
            last = alphas[-1]
        else:
            last = first
        total = total + _stable_lse(last + lend, axis=0)
    return total
