"""A named pipe between rerun's file sink and the recording's file, copied by a thread.

rerun's file sink stops at the first failed write (a full disk, an I/O error) without
telling its flush: the next flush, ``disconnect()`` and rerun's own exit hook then wait for
it forever, and no signal ends the process. So the sink writes into a FIFO instead, and
:class:`FileRelay` copies the bytes into the real file. A failed write is kept in
:attr:`FileRelay.error`, the file is cut back to the last :meth:`sync` (a flush boundary:
every tick in it reads back) and the relay goes on reading and dropping what comes, so
rerun never blocks. The bytes on disk are the file sink's own.

Where there are no FIFOs (Windows) the sink writes the file itself (:attr:`sink_path` is
the file's path) and none of this applies.
"""

from __future__ import annotations

import os
import shutil
import threading
import time
from pathlib import Path

from wmm_qp.records.scratch import make_scratch

_CHUNK = 1 << 20
_PIPE_BYTES = 1 << 20  # a bigger pipe: fewer wake-ups of the copying thread


class FileRelay:
    """``FileRelay(path)``: rerun writes :attr:`sink_path`, the thread writes ``path``
    (an existing, empty file). :meth:`sync` after each rerun flush, :meth:`close` after
    rerun disconnected."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.error: OSError | None = None
        self.bytes_written = 0
        self._synced = 0
        self._lock = threading.Lock()  # held while a chunk is read and written
        if not hasattr(os, "mkfifo"):
            self.sink_path = str(self.path)
            self._thread = None
            return
        self._dir = make_scratch("sink")
        self.sink_path = os.path.join(self._dir, "sink.rrd")
        os.mkfifo(self.sink_path, 0o600)
        self._rfd = os.open(self.sink_path, os.O_RDONLY | os.O_NONBLOCK)
        # a write end of our own until rerun opens its: a FIFO without writers reads as EOF
        self._keepalive = os.open(self.sink_path, os.O_WRONLY | os.O_NONBLOCK)
        _grow_pipe(self._rfd)
        self._ofd = os.open(self.path, os.O_WRONLY | getattr(os, "O_NOFOLLOW", 0))
        self._thread = threading.Thread(target=self._copy, name="wmm-qp-rrd-relay", daemon=True)
        self._thread.start()

    def connected(self) -> None:
        """rerun has opened :attr:`sink_path` (call after its first flush)."""
        if self._thread is not None and self._keepalive is not None:
            os.close(self._keepalive)
            self._keepalive = None

    def _copy(self) -> None:
        import select

        while True:
            select.select([self._rfd], [], [])
            with self._lock:
                try:
                    data = os.read(self._rfd, _CHUNK)
                except BlockingIOError:
                    continue
                if not data:  # every writer closed: rerun disconnected
                    return
                if self.error is None:
                    self._write(data)

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        try:
            while view:
                n = os.write(self._ofd, view)
                view = view[n:]
                self.bytes_written += n
        except OSError as exc:
            self.error = exc
            try:  # back to the last flush boundary: a clean prefix, and the space freed
                os.ftruncate(self._ofd, self._synced)
            except OSError:
                pass

    def sync(self, timeout_s: float) -> bool:
        """Wait (at most ``timeout_s``) until what rerun flushed is in the file; False
        if the copy failed or did not finish in time."""
        if self._thread is None:
            return True
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:  # the pipe empty with the lock held: every byte is written
                if self.error is not None:
                    return False
                if not _pending(self._rfd):
                    self._synced = self.bytes_written
                    return True
            if time.monotonic() > deadline or not self._thread.is_alive():
                return False
            time.sleep(0.001)

    def close(self, timeout_s: float) -> None:
        """After rerun closed its end: wait for the copy, sync the file to disk, clean up."""
        if self._thread is None:
            return
        if self._keepalive is not None:
            os.close(self._keepalive)
            self._keepalive = None
        self._thread.join(timeout_s)
        if not self._thread.is_alive():
            if self.error is None:
                try:
                    os.fsync(self._ofd)
                except OSError as exc:
                    self.error = exc
            os.close(self._rfd)
            os.close(self._ofd)
        shutil.rmtree(self._dir, ignore_errors=True)
        self._thread = None


def _pending(fd: int) -> int:
    """Bytes waiting in a pipe (0 where the platform cannot tell)."""
    try:
        import fcntl
        import struct
        import termios

        return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0]
    except (ImportError, OSError):
        return 0


def _grow_pipe(fd: int) -> None:
    try:
        import fcntl

        fcntl.fcntl(fd, getattr(fcntl, "F_SETPIPE_SZ", 1031), _PIPE_BYTES)
    except (ImportError, OSError):
        pass
