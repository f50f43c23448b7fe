"""Compiled kernels: the per-tick arithmetic of a flight as machine code.

A simulated flight runs its tick (controller step, reference lookup, inner loop) 100 times
per simulated second; in the interpreter every float operation of it costs 30-50 ns, which
is most of a tick. :func:`kernel` compiles a function of floats, tuples and numpy arrays
with numba (nopython mode) and keeps the machine code on disk beside the module, so a
process pays the compilation once per source change, not once per start.

The kernels are written to give the interpreter's results to the last bit: numba does not
reorder or fuse floating-point operations without ``fastmath``, ``math`` functions call
the same C library, and ``x ** 3.0`` (a float exponent) is the C library's ``pow`` as in
Python. What differs is avoided in kernels: ``x ** 3`` with an integer exponent (numba
multiplies), ``x ** 2.0`` (LLVM turns it into ``x * x``), ``math.hypot`` (Python's own
algorithm, not the C library's), and ``math.sin``, ``cos`` and ``tan`` of an infinite
argument (NaN where Python raises; the inner loop's kernels raise as Python does).

Kernels keep the GIL while they run. They take microseconds, so releasing it gains
nothing, and every release lets another busy thread (a live flight's planner) take the
interpreter for its whole switch interval before the control loop gets it back (with the
GIL released, the paced recovery flights of tests/test_recovery_rejoin.py failed in 2 of
9 runs; kept, in none since).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar, cast

import numba
import numpy as np

F = TypeVar("F", bound=Callable[..., object])


def kernel(fn: F) -> F:
    """``fn`` compiled (nopython, cached on disk, keeping the GIL).

    Division by zero raises ``ZeroDivisionError`` as in Python (numba's ``python`` error
    model), so a kernel fails where its interpreted form would.
    """
    try:
        return cast(F, numba.njit(cache=True, error_model="python")(fn))
    except RuntimeError:
        # No writable place for the cache (a read-only install without a writable home):
        # compiled in each process instead, which costs seconds at the first step only.
        return cast(F, numba.njit(cache=False, error_model="python")(fn))


@kernel
def bisect_right(a: np.ndarray, lo: int, hi: int, x: float) -> int:
    """CPython's ``bisect.bisect_right(a, x, lo, hi)``: its algorithm, so the same index
    for any input, NaN included (kernels that must find what the interpreter found)."""
    while lo < hi:
        mid = (lo + hi) // 2
        if x < a[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@kernel
def bisect_left(a: np.ndarray, lo: int, hi: int, x: float) -> int:
    """CPython's ``bisect.bisect_left(a, x, lo, hi)`` (its algorithm)."""
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo
