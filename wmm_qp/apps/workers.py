"""Worker processes that end with their parent and leave Ctrl-C to it.

A campaign's local workers are started with :func:`worker_init`: they ignore SIGINT and
SIGHUP (Ctrl-C and a closed terminal reach the whole process group; the parent decides
what to keep and stops them, :func:`stop_workers`), and they die with their parent,
whatever ends it (SIGTERM, SIGKILL): on Linux the kernel sends them SIGKILL
(``PR_SET_PDEATHSIG``); elsewhere a thread notices that the parent is gone within a second.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time

_PR_SET_PDEATHSIG = 1
WATCH_PERIOD_S = 1.0


def _kernel_kills_orphans() -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent_pid: int) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)
        time.sleep(WATCH_PERIOD_S)


def worker_init(parent_pid: int) -> None:
    """A pool's initializer: ignore Ctrl-C and SIGHUP, die with the parent ``parent_pid``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    if not _kernel_kills_orphans():
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before the line above
        os._exit(1)


def stop_workers() -> None:
    """Kill every worker process this process started (their runs are abandoned)."""
    for p in multiprocessing.active_children():
        p.kill()
    for p in multiprocessing.active_children():
        p.join(5.0)
