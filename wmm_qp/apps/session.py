"""What every command shares: the exit codes (README, "Commands"), the one-line messages
on stderr, and the command's signal handling once a run has started (``last_lines``)."""

from __future__ import annotations

import os
import sys

from wmm_qp.apps.terminal import plain
from wmm_qp.signals import CommandSignals, StopRequest

EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT, EXIT_WRITE_FAILED, EXIT_RUNS_FAILED = 0, 1, 2, 3, 4
EXIT_SAFETY_STOP = 5
EXIT_INTERRUPTED, EXIT_PIPE_CLOSED = 130, 141


def say(line: str) -> None:
    """One line on stderr, without escape sequences or control characters; nothing where
    stderr is gone (a closed terminal)."""
    try:
        print(plain(line), file=sys.stderr, flush=True)
    except (OSError, ValueError, AttributeError):
        silence(sys.stderr)


def first_code(a: int, b: int) -> int:
    """The exit code that wins (130, then 3, then 4, then 1, then 5, then 0)."""
    order = (
        EXIT_INTERRUPTED,
        EXIT_WRITE_FAILED,
        EXIT_RUNS_FAILED,
        EXIT_FAIL,
        EXIT_SAFETY_STOP,
        EXIT_OK,
    )
    return min(a, b, key=lambda c: order.index(c) if c in order else len(order))


def silence(*streams) -> None:
    """Point the streams' descriptors at /dev/null: nothing more can be said there, and the
    interpreter's own flush at exit must not fail either."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    for stream in streams:
        try:
            os.dup2(devnull, stream.fileno())
        except (OSError, ValueError, AttributeError):
            pass
    os.close(devnull)


# the handler of the command that runs (cli.main sets it)
command_signals: CommandSignals | None = None

# what the command that runs leaves to its end (keep_to_exit); cli.main drops it
kept: list[object] = []


def keep_to_exit(*objects: object) -> None:
    """Hold ``objects`` until the command has returned: where freeing one is only work
    before the process exits (MuJoCo's viewer: its 100000-geom scene, 0.1 s of munmap,
    more under load), the console script leaves with ``os._exit`` without freeing it; an
    in-process ``cli.main`` frees it once the command has returned."""
    kept.extend(objects)


def last_lines() -> CommandSignals | StopRequest:
    """Called before a run: from then on the command's first signal is only noted (the run
    stops at its next tick and its recording closes, the metrics and last lines are
    printed in full; the exit code is the run's own), a second one interrupts at once."""
    return command_signals.defer() if command_signals is not None else StopRequest()
