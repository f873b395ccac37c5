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
second Ctrl-C ends it. A block entered while an outer handler holds a signal it has only
noted (``held_signum``) starts with it: a signal that came just before the block is not
lost.

:class:`CommandSignals` is the one handler of a whole command (the command line's): it
interrupts at once, then, from :meth:`CommandSignals.defer` on (a run's last lines), notes
the first signal and interrupts at the second, and from :meth:`CommandSignals.leaving`
on (the command's last line is out) ends the process with the command's exit code.
"""

from __future__ import annotations

import os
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

    @property
    def held_signum(self) -> int | None:
        return self.signum

    @contextmanager
    def installed(self) -> Iterator[StopRequest]:
        try:
            taken = [s for s in SIGNALS if signal.getsignal(s) is not signal.SIG_IGN]
            previous = {s: signal.signal(s, self._handler) for s in taken}
        except ValueError:  # not the main thread: leave signals alone
            yield self
            return
        for handler in previous.values():  # an outer handler's signal, noted already
            held = getattr(getattr(handler, "__self__", handler), "held_signum", None)
            self.signum = self.signum or held
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)


class CommandSignals:
    """The handler of a whole command's Ctrl-C, SIGTERM and SIGHUP (see the module):
    ``with CommandSignals().installed() as signals:`` ... ``signals.defer()`` ...
    ``signals.leaving(code)``."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._defer = False
        self._exit_code: int | None = None

    def __call__(self, signum, frame) -> None:  # noqa: ARG002
        if self._exit_code is not None:
            os._exit(self._exit_code)  # the command is done: its results are out
        first, self.signum = self.signum is None, signum
        if not (self._defer and first):
            raise KeyboardInterrupt

    @property
    def held_signum(self) -> int | None:
        """The signal noted and not yet acted on (deferring), handed to an inner block."""
        return self.signum if self._defer else None

    def defer(self) -> CommandSignals:
        """From now on the first signal is only noted (``signum``); the next interrupts."""
        self._defer = True
        return self

    def leaving(self, code: int) -> None:
        """From now on any of the signals ends the process at once with ``code``."""
        self._exit_code = code

    @contextmanager
    def installed(self) -> Iterator[CommandSignals]:
        previous = {}
        try:
            for s in SIGNALS:
                if signal.getsignal(s) is not signal.SIG_IGN:  # as under nohup: left alone
                    previous[s] = signal.signal(s, self)
        except ValueError:  # not the main thread
            pass
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
