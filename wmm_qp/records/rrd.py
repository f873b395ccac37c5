"""rerun, imported once with the package's settings, and what every part of a recording
shares: the file format's names, the timelines, the JSON of the documents, the header check.

The modules of :mod:`wmm_qp.records` that talk to rerun import it from here (``from
wmm_qp.records.rrd import rr, rrb``); nothing outside :mod:`wmm_qp.records` imports rerun
(the SDK's API moves between versions; rerun-sdk 0.41 is the pinned one).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

# The local reading server logs a multi-line WARN for every file it cannot load (the
# reader turns that into one RecordingError line instead), and --serve-web's gRPC server
# one whenever a browser viewer falls behind the stream (it catches up; the file is not
# affected). Read by rerun at import, so set before it; a user's own RUST_LOG wins.
os.environ.setdefault("RUST_LOG", "warn,re_server=error,re_quota_channel=error")

import rerun as rr  # noqa: E402
import rerun.blueprint as rrb  # noqa: E402

from wmm_qp.errors import RecordingError  # noqa: E402

__all__ = ["rr", "rrb"]

FORMAT = "wmm_qp.run/1"
APPLICATION_ID = "wmm_qp"
SIM_TIME = "sim_time"  # THE timeline: the simulation time (a duration)
TICK = "tick"  # the run log's row index (a sequence)
RUNLOG = "/runlog"
META_PATH = "/run/meta"
SUMMARY_PATH = "/run/summary"
SUMMARY_TABLE_PATH = "/run/summary_table"
RRD_MAGIC = b"RRF2"  # the FourCC an .rrd file starts with (rerun >= 0.23)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def dumps(obj: Any) -> str:
    """JSON text of a recording's documents (numpy arrays and paths as lists and text)."""
    return json.dumps(obj, indent=2, sort_keys=True, default=_json_default)


def check_header(path: Path) -> None:
    """Raise :class:`RecordingError` (one line) unless ``path`` is a file that starts
    like an .rrd file."""
    if not path.is_file():
        raise RecordingError(path, "no such file")
    size = path.stat().st_size
    if size == 0:
        raise RecordingError(path, "empty file, not a rerun recording")
    with path.open("rb") as fh:
        head = fh.read(len(RRD_MAGIC))
    if head != RRD_MAGIC:
        raise RecordingError(
            path, f"not a rerun .rrd file (header {head!r}, expected {RRD_MAGIC!r})"
        )


def one_line(exc: BaseException) -> str:
    """An exception's text on one line (rerun's errors span several), at most 200 chars."""
    text = " ".join(str(exc).split())
    return text[:200] or type(exc).__name__
