"""The garbage collector during a tick loop.

A run's set-up leaves some 150,000 objects behind (the models, the compiled kernels, the
solvers' bindings) that live as long as the run. A collection that scans them inside a
tick costs milliseconds (measured: a first-generation collection of 4.3 ms, a second of
2.1 ms, against a tick of under one); frozen (``gc.freeze``), they are left out of every
collection, which then sees only what the loop itself allocated (0.35 ms at worst).
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def frozen_heap() -> Iterator[None]:
    """Leave every object alive now out of the collections until the block ends (they are
    collectable again after it). No collection first: a full one costs about 70 ms here,
    a tenth of a short campaign run, and what it would free waits for the block's end."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
