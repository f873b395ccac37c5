"""Ctrl-C (SIGINT), SIGTERM and SIGHUP turned into a flag that code reads when it is safe to
stop.

A signal that lands inside native code (a solver, rerun's writer or its reading server)
can leave that code half-way: rerun's query engine then reports "DataFusion context not
available", a file is left unclosed. :class:`StopRequest` takes the signals for the time
of a ``with`` block and only records them; the code decides where to stop (the run loop
between ticks, the recording reader once its server is shut down). SIGHUP (the terminal
closed, an SSH session dropped) is taken like SIGTERM.

With ``second_interrupts``, a second signal raises KeyboardInterrupt at once: whatever
the code is stuck in (a tick that takes too long, a write to a stalled pipe), the user's
second Ctrl-C ends it. A block entered while an outer StopRequest already holds a signal
starts with it: a signal that came just before the block is not lost.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager

SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class StopRequest:
    """``with StopRequest().installed() as stop:`` ... ``stop.signum`` is the signal
    received (None if none). Outside the main thread signals are left alone, and so is a
    signal the process ignores (as Python itself leaves an ignored SIGINT ignored: a
    campaign's workers leave Ctrl-C to their parent)."""

    def __init__(self, second_interrupts: bool = False) -> None:
        self.signum: int | None = None
        self.second_interrupts = second_interrupts

    def _handler(self, signum, frame) -> None:  # noqa: ARG002
        if self.signum is not None and self.second_interrupts:
            raise KeyboardInterrupt
        self.signum = signum

    @contextmanager
    def installed(self) -> Iterator[StopRequest]:
        try:
            taken = [s for s in SIGNALS if signal.getsignal(s) is not signal.SIG_IGN]
            previous = {s: signal.signal(s, self._handler) for s in taken}
        except ValueError:  # not the main thread: leave signals alone
            yield self
            return
        for handler in previous.values():  # an outer request's signal, received already
            outer = getattr(handler, "__self__", None)
            if isinstance(outer, StopRequest) and outer.signum is not None:
                self.signum = self.signum or outer.signum
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
