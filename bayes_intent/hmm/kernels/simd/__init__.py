"""Vector code of the HMM kernels, emitted as LLVM IR through numba intrinsics.

``primitives``
    512-bit building blocks (masked loads, exp, row products, FMA folds, FTZ control) and
    aligned buffers; everything else here is made of them.
``ir``
    scaffolding shared by the fused kernels (lane gathers, count-down loops, the common
    end of a lane forward pass).
``small``
    whole-sequence kernels for k <= 8 states, the state vector in one register.
``lanes8``
    eight sequences at once for k <= 8 (lane l holds sequence l), states unrolled.
``lanes`` and ``lanes_smooth``
    eight sequences at once for any k: forward / score passes and the backward pass with
    expected counts, in runtime loops over the states.

These are compile-time helpers of the recursions in ``kernels.scaled`` and the drivers in
``kernels.drivers``; none of them checks its arguments.
"""
