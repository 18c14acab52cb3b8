"""`jit`: the one way this package compiles its numerical kernels (numba, cached on disk).

A control step runs a thousand times a second or more; written with numpy calls it spends most
of its time in the interpreter (about 0.3–1 µs a call, dozens of calls a step). The arithmetic
of a step (the reference of eq. 6, the law of eqs. 8–31, the damped inverse) is written once, as
loops over small arrays, and compiled by numba to machine code on first use; the compiled code
is cached beside the sources, so later processes load it in milliseconds.

`NUMBA_DISABLE_JIT=1` runs the same kernels as plain Python (slow, but steppable in a debugger).
Kernels use numpy's error model: a division by zero gives inf or NaN, never an exception.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

__all__ = ["jit", "jit_inline"]

F = TypeVar("F", bound=Callable[..., Any])


def jit(fn: F) -> F:
    """Compile `fn` with numba in nopython mode, cached on disk, without the GIL."""
    return cast(F, numba.njit(cache=True, nogil=True, error_model="numpy")(fn))


def jit_inline(fn: F) -> F:
    """`jit`, and inlined into the compiled functions that call it (numba's `inline="always"`).

    For the pieces of one kernel split for reading: the compiled kernel is one function again.
    Called from Python, it is an ordinary compiled function.
    """
    return cast(F, numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")(fn))
