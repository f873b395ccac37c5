"""Compiled kernels, typed ahead: a kernel called from Python is compiled, or loaded from
numba's on-disk cache, when its module is imported, for the argument types it declares;
never in a control tick.

numba compiles a function without declared types on its first call. A kernel first
reached in the middle of a run (FEAE's value without its gradient, the hierarchy's
sequential fallback, a recovery level) took 5 to 30 ms loading from the cache in that
tick, and seconds compiling on a fresh install; the first tick of every run took 0.1 to
0.2 s loading the rest. Declared, that cost moves to the import, and a call with other
types is refused (``TypeError``, "No matching definition") instead of compiling a new
version in a tick. A kernel called only from other kernels needs no types: it is compiled into its
callers.

The types (``F8``, ``V``, ``M``, ...) are the C-contiguous arrays and scalars the package
passes; ``kernel(*signatures)`` takes one tuple of argument types per version (the return
type is inferred)::

    @kernel((M, V, F8))
    def _scaled_rows(A, b, s): ...
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager

import numba
from numba import types
from numba.core import event

F8 = types.float64
I8 = types.int64
B1 = types.boolean
V = types.float64[::1]  # a vector
M = types.float64[:, ::1]  # a matrix, row-major
M3 = types.float64[:, :, ::1]  # a stack of matrices
IV = types.int64[::1]
BV = types.boolean[::1]
RV = types.Array(types.float64, 1, "C", readonly=True)  # read only (a solver's x may be)
MA = types.float64[:, :]  # a matrix of any layout (a slice, an SVD's factor)
OV = types.Optional(V)  # a vector or None
OM = types.Optional(M)


def kernel(*signatures: tuple):
    """``numba.njit(cache=True)`` compiled ahead for each signature (a tuple of argument
    types)."""
    if not signatures:
        raise ValueError("kernel: declare at least one signature (a tuple of argument types)")
    return numba.njit(list(signatures), cache=True)


class _FirstCompile(event.Listener):
    """Calls ``callback`` once, as the first compilation starts."""

    def __init__(self, callback: Callable[[], None]) -> None:
        self.callback = callback
        self.called = False

    def on_start(self, ev: event.Event) -> None:
        if not self.called:
            self.called = True
            self.callback()

    def on_end(self, ev: event.Event) -> None:
        """Nothing at the end."""


@contextmanager
def first_compile_calls(callback: Callable[[], None]):
    """Within the block, ``callback()`` once if numba compiles anything (a kernel not in
    its on-disk cache: the first run after an install or a change), so a command can say
    why it pauses; nothing when every kernel loads from the cache."""
    listener = _FirstCompile(callback)
    with event.install_listener("numba:compile", listener):
        yield listener
