"""Offline inspection: a recording back into a RunLog, and the run's metrics from it alone.

``inspect_recording(path)`` reads the ``.rrd`` (through :mod:`wmm_qp.records.recording`, the only
module that talks to rerun) and hands the rebuilt :class:`RunLog` to
:func:`wmm_qp.records.metrics.compute_metrics`, the same function the live run calls, so
``inspect --json`` and ``run --json`` agree. Files that are not wmm_qp recordings are
refused with a one-line :class:`~wmm_qp.errors.RecordingError`.

Memory is bounded before rerun reads anything: a file's tail that is no stream (the zeros
a power cut leaves, :mod:`wmm_qp.records.rrd_extent`) is not handed to the reader, which
gets a private copy of the stream before it instead; and a stream that would need more
memory to read than this machine has (``READ_BYTES_PER_BYTE`` times its size) is refused
with the size it needs.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from wmm_qp.errors import RecordingError, ResourceError
from wmm_qp.records.memory import available_bytes, size_text
from wmm_qp.records.metrics import compute_metrics
from wmm_qp.records.recording import RecordingContents, read_recording_contents
from wmm_qp.records.rrd_extent import CUT, RrdExtent, readable_extent
from wmm_qp.records.runlog import RunLog
from wmm_qp.records.scratch import make_scratch

# peak memory of a read per byte of stream: 239 MB and 281 MB for `inspect --json` of
# 0.78 MB and 4.4 MB recordings (stumble.toml, 0.5 s and 20 s), 11.6 per byte beyond the
# 230 MB the process takes anyway; rounded up
READ_BYTES_PER_BYTE = 12
COPY_CHUNK_BYTES = 1 << 26


def extent(path: str | Path) -> RrdExtent:
    """The readable extent of a recording (RecordingError where it cannot be read)."""
    try:
        return readable_extent(path)
    except OSError as exc:
        raise RecordingError(path, f"cannot read it: {exc.strerror or exc}") from exc


def load_recording(path: str | Path) -> RecordingContents:
    """Everything a recording holds: the RunLog, the closing summary, completeness.

    A recording that was cut short (killed process, truncated copy) is read up to its last
    complete tick and reported with ``complete = False``; so is one whose tail is zeros or
    garbage (read up to it); a recording with no complete tick at all is refused.
    """
    path = Path(path)
    if not path.is_file():
        return read_recording_contents(path)  # its own one-line refusal
    span = extent(path)
    need = READ_BYTES_PER_BYTE * span.end
    free = available_bytes()
    if free is not None and need > free:
        raise ResourceError(
            f"{path}: reading its {size_text(span.end)} of stream needs about"
            f" {size_text(need)} of memory; {size_text(free)} is available"
        )
    with _stream_only(path, span) as readable:
        try:
            contents = read_recording_contents(readable)
        except RecordingError as exc:
            raise RecordingError(path, exc.reason) from exc
        except RecursionError as exc:  # a document nested past the JSON reader's depth
            raise RecordingError(path, "its meta or summary is nested too deeply") from exc
    if contents.runlog.n == 0:
        raise RecordingError(path, "the recording holds no complete control tick")
    return contents


@contextmanager
def _stream_only(path: Path, span: RrdExtent):
    """``path`` itself, or where its tail is no stream, a private copy of the stream
    before it (removed afterwards)."""
    if span.whole or span.why == CUT or span.end == 0:
        yield path
        return
    import shutil

    from wmm_qp.signals import StopRequest

    folder = make_scratch("tail")
    copy = Path(folder) / path.name
    try:
        with StopRequest().installed() as stop:
            _copy_prefix(path, copy, span.end, stop)
        yield copy
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _copy_prefix(path: Path, copy: Path, n: int, stop) -> None:
    """The first ``n`` bytes of ``path`` into ``copy``, in the kernel where it can, a chunk
    at a time (a signal stops it between chunks: KeyboardInterrupt)."""
    src = os.open(path, os.O_RDONLY)
    dst = os.open(copy, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        done, kernel = 0, hasattr(os, "copy_file_range")
        while done < n:
            if stop.signum is not None:
                raise KeyboardInterrupt
            chunk = min(n - done, COPY_CHUNK_BYTES)
            moved = 0
            if kernel:
                try:
                    moved = os.copy_file_range(src, dst, chunk, done, done)
                except OSError:
                    kernel = False
            if not kernel:
                data = os.pread(src, chunk, done)
                moved = os.pwrite(dst, data, done) if data else 0
            if moved <= 0:
                break
            done += moved
    finally:
        os.close(src)
        os.close(dst)


def inspect_recording(path: str | Path) -> tuple[RunLog, dict[str, Any]]:
    """The RunLog of a recording and its metrics (``METRIC_KEYS``), from the file alone."""
    contents = load_recording(path)
    runlog = contents.runlog
    # the meta was logged when the run started; whether it ended cleanly is known only
    # from close() (or its absence: a killed process, a truncated file)
    if contents.interrupted:
        runlog.meta["interrupted"] = True
    return runlog, compute_metrics(runlog)
