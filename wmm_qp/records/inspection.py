"""Offline inspection: a recording back into a RunLog, and the run's metrics from it alone.

``inspect_recording(path)`` reads the ``.rrd`` (through :mod:`wmm_qp.records.recording`, the only
module that talks to rerun) and hands the rebuilt :class:`RunLog` to
:func:`wmm_qp.records.metrics.compute_metrics`, the same function the live run calls, so
``inspect --json`` and ``run --json`` agree. Files that are not wmm_qp recordings are
refused with a one-line :class:`~wmm_qp.errors.RecordingError`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from wmm_qp.errors import RecordingError
from wmm_qp.records.metrics import compute_metrics
from wmm_qp.records.recording import RecordingContents, read_recording_contents
from wmm_qp.records.runlog import RunLog


def load_recording(path: str | Path) -> RecordingContents:
    """Everything a recording holds: the RunLog, the closing summary, completeness.

    A recording that was cut short (killed process, truncated copy) is read up to its last
    complete tick and reported with ``complete = False``; a recording with no complete tick
    at all is refused.
    """
    contents = read_recording_contents(path)
    if contents.runlog.n == 0:
        raise RecordingError(path, "the recording holds no complete control tick")
    return contents


def inspect_recording(path: str | Path) -> tuple[RunLog, dict[str, Any]]:
    """The RunLog of a recording and its metrics (``METRIC_KEYS``), from the file alone."""
    contents = load_recording(path)
    runlog = contents.runlog
    # the meta was logged when the run started; whether it ended cleanly is known only
    # from close() (or its absence: a killed process, a truncated file)
    if contents.interrupted:
        runlog.meta["interrupted"] = True
    return runlog, compute_metrics(runlog)
