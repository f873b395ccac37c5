"""Ctrl-C (SIGINT) and SIGTERM turned into a flag that code reads when it is safe to stop.

A signal that lands inside native code (a solver, rerun's writer or its reading server)
can leave that code half-way: rerun's query engine then reports "DataFusion context not
available", a file is left unclosed. :class:`StopRequest` takes both signals for the time
of a ``with`` block and only records them; the code decides where to stop (the run loop
between ticks, the recording reader once its server is shut down).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """``with StopRequest().installed() as stop:`` ... ``stop.signum`` is the signal
    received (None if none). Outside the main thread signals are left alone, and so is a
    signal the process ignores (as Python itself leaves an ignored SIGINT ignored: a
    campaign's workers leave Ctrl-C to their parent)."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def _handler(self, signum, frame) -> None:  # noqa: ARG002
        self.signum = signum

    @contextmanager
    def installed(self) -> Iterator[StopRequest]:
        try:
            taken = [s for s in SIGNALS if signal.getsignal(s) is not signal.SIG_IGN]
            previous = {s: signal.signal(s, self._handler) for s in taken}
        except ValueError:  # not the main thread: leave signals alone
            yield self
            return
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
