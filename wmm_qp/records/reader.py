"""Reading a recording back: the run log bit for bit, the meta and the summary.

:func:`read_recording_contents` queries the file through rerun's local server (bound to
127.0.0.1): every :data:`~wmm_qp.records.runlog.COLUMNS` column comes back as it was
logged, so ``wmm-qp inspect`` computes the same metrics as the live run.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from wmm_qp.errors import RecordingError
from wmm_qp.records.columns import column_spec
from wmm_qp.records.memory import check_log_fits
from wmm_qp.records.meta_check import check_columns, check_meta
from wmm_qp.records.rrd import FORMAT, META_PATH, RUNLOG, SUMMARY_PATH, TICK, check_header, rr
from wmm_qp.records.runlog import COLUMNS, RunLog
from wmm_qp.records.scratch import private_tmpdir
from wmm_qp.signals import StopRequest


@dataclass
class RecordingContents:
    """What :func:`read_recording_contents` found in a file."""

    runlog: RunLog
    summary: dict[str, Any] | None  # Recorder.close's summary; None if never closed
    interrupted: bool  # closed with interrupted=True, or never closed
    complete: bool  # close() was reached (a /run/summary document exists)
    robot: dict[str, Any]


def _text_cell(table: pa.Table, entity: str) -> str | None:
    name = f"{entity}:TextDocument:text"
    if name not in table.column_names:
        return None
    for cell in table.column(name).to_pylist():
        if cell:
            return cell[0] if isinstance(cell, list) else cell
    return None


def _column_values(table: pa.Table, name: str, width: int) -> np.ndarray:
    """Rows of a ``Scalars`` list column as float64 (n, width); NaN rows where absent."""
    n = table.num_rows
    col_name = f"{RUNLOG}/{name}:Scalars:scalars"
    out = np.full((n, width), np.nan)
    if col_name not in table.column_names:
        return out
    arr = table.column(col_name).combine_chunks()
    valid = arr.is_valid().to_numpy(zero_copy_only=False)
    lengths = arr.value_lengths().fill_null(0).to_numpy(zero_copy_only=False)
    if np.any(lengths[valid] != width):
        raise ValueError(f"column {name}: expected {width} values per tick")
    flat = arr.flatten().to_numpy(zero_copy_only=False).astype(np.float64, copy=False)
    out[valid] = flat.reshape(-1, width)
    return out


def read_recording_contents(path: str | Path) -> RecordingContents:
    """Read a recording with rerun's query API (a local server bound to 127.0.0.1).

    Every RunLog column comes back bit-identical (float64). A recording cut short (a
    killed process, a truncated copy) is read up to its last complete tick: the rows where
    every column is present; ``complete`` is then False. Raises :class:`RecordingError`
    (one line) for anything that is not a wmm_qp recording, or whose meta does not match
    this run log (:mod:`wmm_qp.records.meta_check`), before allocating from it; rows that
    would not fit in memory raise :class:`~wmm_qp.errors.ResourceError`.

    The server keeps its temporary files in a private folder, and Ctrl-C / SIGTERM wait
    for it to shut down (then KeyboardInterrupt): nothing is left in ``$TMPDIR``.
    """
    path = Path(path)
    check_header(path)
    with StopRequest().installed() as stop:
        with private_tmpdir("read"):
            meta_text, summary_text, ticks = _query(path)
        if stop.signum is not None:
            raise KeyboardInterrupt
    return _contents(path, meta_text, summary_text, ticks)


def _query(path: Path) -> tuple[str, str | None, pa.Table]:
    """The meta and summary documents and the runlog's table, from rerun's local server."""
    try:
        with rr.server.Server(host="127.0.0.1", datasets={"runs": [str(path)]}) as server:
            dataset = server.client().get_dataset("runs")
            if not dataset.segment_ids():
                raise RecordingError(path, "corrupt .rrd: rerun could not load any data from it")
            static = dataset.filter_contents(["/run/**"]).reader(index=None).to_arrow_table()
            meta_text = _text_cell(static, META_PATH)
            if meta_text is None:
                raise RecordingError(
                    path, "a rerun recording, but not a wmm_qp run (no /run/meta; or cut before it)"
                )
            summary_text = _text_cell(static, SUMMARY_PATH)
            if TICK in {c.name for c in dataset.schema().index_columns()}:
                reader = dataset.filter_contents([f"{RUNLOG}/**"]).reader(index=TICK)
                ticks = reader.to_arrow_table()
            else:  # opened and closed without a single appended tick
                ticks = pa.table({TICK: pa.array([], pa.int64())})
    except RecordingError:
        raise
    except Exception as exc:  # rerun / datafusion raise their own types for unreadable data
        raise RecordingError(path, f"unreadable recording: {exc}") from exc
    return meta_text, summary_text, ticks


def _contents(
    path: Path, meta_text: str, summary_text: str | None, ticks: pa.Table
) -> RecordingContents:
    try:
        doc = json.loads(meta_text)
    except json.JSONDecodeError as exc:
        raise RecordingError(path, f"/run/meta is not JSON: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        fmt = doc.get("format") if isinstance(doc, dict) else None
        raise RecordingError(path, f"recording format {str(fmt)[:60]!r}, expected {FORMAT!r}")
    check_columns(doc.get("columns", column_spec()), path)
    check_meta(doc.get("meta"), path, "/run/meta")
    check_log_fits(ticks.num_rows, "rows in the recording")
    if TICK in ticks.column_names and ticks.num_rows:
        ticks = ticks.sort_by(TICK)
        tick = ticks.column(TICK).to_numpy()
    else:
        tick = np.zeros(0, dtype=np.int64)
    spec = doc.get("columns", column_spec())
    try:
        columns = {name: _column_values(ticks, name, int(width)) for name, width in spec.items()}
    except ValueError as exc:
        raise RecordingError(path, str(exc)) from exc
    # the complete prefix: ticks 0, 1, 2 ... with every column present
    present = np.ones(len(tick), dtype=bool)
    for name in spec:
        col_name = f"{RUNLOG}/{name}:Scalars:scalars"
        if col_name in ticks.column_names:
            present &= ticks.column(col_name).is_valid().to_numpy(zero_copy_only=False)
        else:
            present[:] = False
    good = present & (tick == np.arange(len(tick)))
    n = len(good) if good.all() else int(np.argmin(good))
    cols = {
        name: (v[:n, 0] if COLUMNS.get(name, (v.shape[1],))[0] == 1 else v[:n])
        for name, v in columns.items()
    }
    if n == 0:
        cols = {name: np.zeros((0,) if w == 1 else (0, w)) for name, (w, _, _) in COLUMNS.items()}
    try:
        summary_doc = json.loads(summary_text) if summary_text else None
    except json.JSONDecodeError as exc:
        raise RecordingError(path, f"/run/summary is not JSON: {exc}") from exc
    complete = summary_doc is not None
    if complete and not isinstance(summary_doc, dict):
        raise RecordingError(path, "/run/summary is not a table")
    meta = summary_doc.get("meta") if complete and "meta" in summary_doc else doc.get("meta")
    check_meta(meta, path, "/run/summary" if complete and "meta" in summary_doc else "/run/meta")
    runlog = RunLog.from_columns(cols, meta or {})
    return RecordingContents(
        runlog=runlog,
        summary=summary_doc.get("summary") if complete else None,
        interrupted=bool(summary_doc.get("interrupted")) if complete else True,
        complete=complete,
        robot=doc.get("robot", {}),
    )


def read_recording(path: str | Path) -> RunLog:
    """The :class:`RunLog` of a recording (see :func:`read_recording_contents`)."""
    return read_recording_contents(path).runlog
