"""Rerun recordings of a run: the writer (:class:`Recorder`), and the reader and the
screenshots re-exported (:mod:`~wmm_qp.records.reader`, :mod:`~wmm_qp.records.screenshots`).

The package's rerun code lives in :mod:`wmm_qp.records` (rerun itself is imported through
:mod:`~wmm_qp.records.rrd`; rerun-sdk 0.41 is the pinned one). A recording is an ``.rrd``
file holding:

- ``/runlog/<column>``: every :data:`wmm_qp.records.runlog.COLUMNS` column as float64
  ``Scalars`` (``width`` instances per tick), on the timelines ``sim_time`` (duration,
  the simulation time; THE timeline) and ``tick`` (sequence, the row index). These are
  the data of record: :func:`read_recording` rebuilds the :class:`RunLog` from them bit
  for bit, so ``inspect`` computes the same metrics as the live run.
- ``/run/meta`` (static, JSON text): ``{"format": FORMAT, "meta": runlog meta, "robot":
  limits}``; ``/run/summary`` (static, JSON text: the summary, ``interrupted`` and the
  meta as it stood at the end, e.g. ``plant_diverged_s`` of a run stopped by an unstable
  simulation), written by :meth:`Recorder.close`; ``/run/summary_table``: the summary as
  markdown (:mod:`~wmm_qp.records.metric_text`), for the viewer.
  A recording without ``/run/summary`` was not closed (the process died or it was cut).
- ``/plots/...``: display-only series derived from the columns
  (:mod:`~wmm_qp.records.series`), and ``/world/...`` and ``/map/...``: the 3-D scene and
  the top-down map (:mod:`~wmm_qp.records.scene`).

The layout (:mod:`~wmm_qp.records.layout`) goes to a live viewer when the run starts and
to every stream at :meth:`Recorder.close`, framed by the data; the file holds only that
final one (a viewer takes a file's last default layout, and ``rerun rrd optimize``
reorders a file's layouts). The recording can be streamed live to a viewer besides the
file (:class:`~wmm_qp.records.live_stream.LiveStream`). A closed file's chunks are
compacted (``rerun rrd optimize``: one chunk per entity instead of one per batch).

Files are written through rerun's file sink and flushed after every batch sent (at most
``send_interval_s`` of wall time apart), so a killed process leaves a file that reads back
up to its last flushed batch. The file is created exclusively
(:func:`wmm_qp.records.output.create_exclusive`: an existing file is refused unless
``overwrite``) and the sink writes it through a :class:`~wmm_qp.records.file_relay.FileRelay`,
so a full disk or an I/O error stops the recording (:attr:`Recorder.failure`, the file cut
back to its last complete batch) instead of hanging the process; the run goes on.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wmm_qp.errors import RecordingError, WmmError
from wmm_qp.records.columns import SCALARS as _SCALARS
from wmm_qp.records.columns import ColumnFactory, column_spec
from wmm_qp.records.file_relay import FileRelay
from wmm_qp.records.layout import Layout
from wmm_qp.records.live_stream import (
    CONNECT_WAIT_S,
    SPAWN_WAIT_S,
    LiveStream,
    wait_listening,
)
from wmm_qp.records.metric_text import summary_markdown
from wmm_qp.records.output import create_exclusive
from wmm_qp.records.reader import RecordingContents, read_recording, read_recording_contents
from wmm_qp.records.rrd import (
    APPLICATION_ID,
    FORMAT,
    META_PATH,
    RRD_MAGIC,
    RUNLOG,
    SIM_TIME,
    SUMMARY_PATH,
    SUMMARY_TABLE_PATH,
    TICK,
    dumps,
    rr,
    rrb,
)
from wmm_qp.records.runlog import COLUMNS, RunLog
from wmm_qp.records.scene import ARROW_MIN_DRAWN_M, ARROW_MIN_N, FORCE_M_PER_N, Scene
from wmm_qp.records.screenshots import screenshot_recording
from wmm_qp.records.series import JOINT_COLORS, DisplaySeries
from wmm_qp.records.series import styles as series_styles
from wmm_qp.status import STATUS_CODES

if TYPE_CHECKING:
    from wmm_qp.robot import RobotModel

__all__ = [
    "FORMAT",
    "RRD_MAGIC",
    "Recorder",
    "RecordingContents",
    "read_recording",
    "read_recording_contents",
    "screenshot_recording",
]

FLUSH_TIMEOUT_S = 30.0  # a batch is on disk in milliseconds; past this the disk is stuck
LIVE_FLUSH_TIMEOUT_S = 5.0  # a viewer that does not take the end of a run in this is left
OPTIMIZE_TIMEOUT_S = 120.0


def _safety_m(meta: dict[str, Any]) -> float | None:
    """The collision constraint's safety distance d_s of the run's stack (None: none)."""
    stack = meta.get("stack") or {}
    for c in stack.get("constraints", ()):
        if c.get("type") == "collision":
            from wmm_qp.control.constraints.collision import CollisionAvoidance

            return float(c.get("safety_m", CollisionAvoidance.Options().safety_m))
    return None


SCENE_NAME = (f"robot (forces: {FORCE_M_PER_N * 1000:g} mm per N, at least"
              f" {ARROW_MIN_DRAWN_M * 100:g} cm, from {ARROW_MIN_N:g} N)")  # fmt: skip
_KEEP_MAX = ("status", "active_bounds", "solve_time_us", "estimate_held")
# the run-log columns that plots show as they are: their envelopes frame those plots
_ENVELOPED = ("tau_applied_nm", "tau_w_norm", "status", "active_bounds", "residual",
              "estimate_held")  # fmt: skip


def _runlog_names() -> dict[str, tuple[str, ...]]:
    """The series names of the run-log columns (name (unit), per value)."""
    out = {}
    for name, (width, unit, _) in COLUMNS.items():
        if name == "tau_applied_nm":
            names = [f"tau joint {j + 1}" for j in range(width)]
        elif name == "active_bounds":
            names = ["bounds active at the solution (count)"]
        elif width == 3:
            names = [f"{name} {a} ({unit})" for a in ("x", "y", "z")]
        else:
            names = (
                [f"{name} ({unit})"]
                if width == 1
                else [f"{name}[{i}] ({unit})" for i in range(width)]
            )
        out[f"{RUNLOG}/{name}"] = tuple(names)
    return out


class _Tee:
    """The file's stream and, when a run is watched live, the live one: every log and
    column batch goes to each."""

    def __init__(self, streams: list[rr.RecordingStream]) -> None:
        self.streams = streams

    def log(self, *args, **kwargs) -> None:
        for rec in self.streams:
            rec.log(*args, **kwargs)

    def send_columns(self, *args, **kwargs) -> None:
        for rec in self.streams:
            rec.send_columns(*args, **kwargs)


def _open_live(
    live: LiveStream, recording_id: str, layout: rrb.Blueprint
) -> tuple[rr.RecordingStream, str]:
    """The live stream of ``live`` (see :mod:`wmm_qp.records.live_stream`) and the URL a
    viewer connects to."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    try:
        if live.mode == "connect":
            url = live.url
            wait_listening(url, CONNECT_WAIT_S)
            rec.connect_grpc(url, default_blueprint=layout)
        elif live.mode == "spawn":
            url = live.grpc_url
            _spawn_viewer(url, live.port)
            rec.connect_grpc(url, default_blueprint=layout)
        else:  # serve: a gRPC server on 127.0.0.1 and a web viewer connected to it
            sink = rr.GrpcServerSink(bind_ip="127.0.0.1", port=live.port)
            rec.set_sinks(sink, default_blueprint=layout)
            url = sink.uri
            rr.serve_web_viewer(web_port=live.web_port, open_browser=False, connect_to=url)
            wait_listening(f"http://127.0.0.1:{live.web_port}", CONNECT_WAIT_S)
    except Exception as exc:  # noqa: BLE001 - rerun raises its own types: one line
        raise RecordingError(live.url or f"--{live.mode}", f"cannot stream live: {exc}") from exc
    if live.mode == "serve" and live.announce is not None:  # both servers listen now
        live.announce(f"web viewer: {live.web_url} (gRPC {url}; the page's files are served"
                      " on every interface, the data on 127.0.0.1 only)")  # fmt: skip
    return rec, url


def _spawn_viewer(url: str, port: int) -> None:
    """A rerun viewer listening at ``url`` (127.0.0.1:``port``): the one already there, or
    a new one, detached (its own session, outliving the run) with its output to /dev/null
    (inherited, it held a pipe of ours open: ``wmm-qp run --spawn --json | jq`` waited
    for the viewer to close), once it listens."""
    try:
        wait_listening(url, 0.0)
        return
    except WmmError:
        pass
    beside = Path(sys.executable).parent / "rerun"  # a virtual environment's, not on PATH
    exe = str(beside) if beside.is_file() else shutil.which("rerun")
    if exe is None:
        raise WmmError("no rerun viewer (rerun-sdk's `rerun`) beside this Python or on PATH")
    args = [exe, f"--port={port}", "--expect-data-soon", "--hide-welcome-screen"]
    devnull = subprocess.DEVNULL
    subprocess.Popen(args, stdin=devnull, stdout=devnull, stderr=devnull,
                     start_new_session=True)  # fmt: skip
    try:
        wait_listening(url, SPAWN_WAIT_S)
    except WmmError as exc:
        raise WmmError(f"the viewer did not start ({exc}; `rerun` alone says why)") from exc


class Recorder:
    """Streams a :class:`RunLog` into an ``.rrd`` file, batch by batch.

    ``Recorder(path, robot, meta)`` opens the file and logs the static scene and styling;
    ``append(runlog, start, stop)`` hands over rows ``[start, stop)``; ``close(summary)``
    sends what is pending, logs the final metrics and closes the file. Nothing is done per
    tick: the loop only writes into the RunLog's preallocated arrays.

    Sending costs a roughly fixed ~5-10 ms per batch (about 45 entities), whatever its
    length, so appended rows are sent together once ``send_interval_s`` of wall time has
    passed since the last send (or ``max_batch_rows`` are pending), then flushed to disk.
    The first append is sent at once (the file, and a viewer, hold the run's start from
    its first batch). A killed process thus loses at most the last ``send_interval_s`` of
    wall time; 0 sends and flushes on every append. :meth:`flush` sends at once.

    The file is created exclusively: an existing ``path`` is refused
    (:class:`~wmm_qp.errors.OutputPathError`) unless ``overwrite``; ``unique`` takes the
    first free name ``<stem>-2.rrd``, ... instead; ``protected`` files are never written.
    A file that cannot be written (full disk, I/O error) sets :attr:`failure` and the
    recorder drops what comes after; nothing raises once the first batch is on disk.
    """

    def __init__(
        self,
        path: str | Path,
        robot: RobotModel,
        meta: dict[str, Any],
        send_interval_s: float = 0.5,
        max_batch_rows: int = 20_000,
        *,
        overwrite: bool = False,
        unique: bool = False,
        protected: tuple = (),
        live: LiveStream | None = None,
        optimize: bool = True,
    ) -> None:
        if not send_interval_s >= 0.0:
            raise ValueError(f"send_interval_s must be >= 0, got {send_interval_s!r}")
        if max_batch_rows < 1:
            raise ValueError(f"max_batch_rows must be >= 1, got {max_batch_rows!r}")
        self.send_interval_s = float(send_interval_s)
        self.optimize = optimize  # compact the chunks at close (rerun rrd optimize)
        self.max_batch_rows = int(max_batch_rows)
        self._pending: tuple[RunLog, int, int] | None = None
        self.rows_appended = 0  # rows [0, rows_appended) of the run's log were handed over
        self._last_send = -float("inf")  # the first rows go out at once: the run's start
        self.path = Path(path)
        self.failure: RecordingError | None = None  # why the file stopped short, if it did
        self.rows_on_disk = 0  # rows [0, rows_on_disk) are in the file
        self._closed = False
        self._runlog: RunLog | None = None  # the log handed over (its data frame the layout)
        self._views(robot, meta)
        # an explicit id: rerun's default is one id per process, which would merge the
        # recordings of a `compare` run into one when opened together
        recording_id = str(uuid.uuid4())
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
        self._open_file(overwrite, unique, protected)
        self._open_streams(live, recording_id, meta)
        # kept by reference: the loop may complete the meta (e.g. "interrupted") before
        # close(), which logs it again; the reader prefers that final version
        self._meta = meta
        self._scene = Scene(self._out, robot, meta, self._layout.scene_aspect)
        self._log_static(meta)
        self._sync()
        self._relay.connected()
        if self.failure is not None:  # not even the scene fits: leave no file behind
            self._close_sink()
            self.path.unlink(missing_ok=True)
            raise self.failure

    def _views(self, robot: RobotModel, meta: dict[str, Any]) -> None:
        """The robot's model, the plots' series and the layout the recording opens on."""
        self.robot = robot
        self._model = robot.mj_model
        if self._model.nq != robot.nq:
            raise RecordingError(
                self.path, f"MuJoCo model has nq={self._model.nq}, expected {robot.nq}"
            )
        self._tau_lim = np.asarray(robot.params.tau_lim_nm, dtype=float)
        self._col = ColumnFactory()
        self._series = DisplaySeries(meta, self._tau_lim, robot.q_lower, robot.q_upper,
                                     robot.n_arm, _safety_m(meta))  # fmt: skip
        styles = series_styles(robot.n_arm)
        self._layout = Layout(meta, styles, SCENE_NAME, _runlog_names())
        self._styles = styles

    def _open_file(self, overwrite: bool, unique: bool, protected: tuple) -> None:
        """The file, created exclusively, and the stream's sink writing to it."""
        self.path = create_exclusive(
            self.path, overwrite=overwrite, unique=unique, protected=protected
        )
        self._relay = FileRelay(self.path)
        # the file gets its one layout at close, framed by the data: a viewer takes a file's
        # last default layout, and `rerun rrd optimize` reorders a file's layouts, so a
        # first one could come last and win; a file cut short opens on rerun's own layout
        self.rec.save(self._relay.sink_path)

    def _open_streams(self, live: LiveStream | None, recording_id: str, meta: dict) -> None:
        """The streams every entity goes to: the file's, and a live viewer's if asked for
        (without a live stream, no file is left behind either)."""
        layout = self._layout.blueprint()
        # the live stream is a second stream of the same recording id, so a viewer that is
        # slow or gone never holds back the file's flushes
        self.live_url: str | None = None
        self._live = None
        if live is not None:
            try:
                self._live, self.live_url = _open_live(live, recording_id, layout)
            except RecordingError:
                self._close_sink()
                self.path.unlink(missing_ok=True)
                raise
        self._out = _Tee([self.rec] if self._live is None else [self.rec, self._live])
        name = " / ".join(str(meta[k]) for k in ("task", "controller", "solver") if meta.get(k))
        if name:
            for rec in self._out.streams:
                rec.send_recording_name(name)

    # ---- static ------------------------------------------------------------------
    def _log_static(self, meta: dict[str, Any]) -> None:
        robot_info = {
            "tau_lim_nm": self._tau_lim,
            "w_tau": np.asarray(self.robot.params.w_tau, dtype=float),
            "dq_max_rad_s": np.asarray(self.robot.params.dq_max_rad_s, dtype=float),
            "q_lower": np.where(np.isfinite(self.robot.q_lower), self.robot.q_lower, None),
            "q_upper": np.where(np.isfinite(self.robot.q_upper), self.robot.q_upper, None),
            "status_codes": STATUS_CODES,
        }
        doc = {"format": FORMAT, "meta": meta, "robot": robot_info, "columns": column_spec()}
        self._out.log(META_PATH, rr.TextDocument(dumps(doc), media_type="text/plain"),
                      static=True)  # fmt: skip
        self._scene.log_static(meta)
        self._log_series_styles()

    def _log_series_styles(self) -> None:
        log = self._out.log
        for entity, st in self._styles.items():
            log(entity, rr.SeriesLines(names=list(st.names), colors=list(st.colors),
                widths=list(st.widths) if st.widths else None,
                aggregation_policy="Max" if st.keep_max else None), static=True)  # fmt: skip
        for name, names in _runlog_names().items():
            # events of a few ticks (status, bounds) stay visible when zoomed out
            column = name.rsplit("/", 1)[-1]
            policy = "Max" if column in _KEEP_MAX else None
            colors = JOINT_COLORS[: len(names)] if column == "tau_applied_nm" else None
            log(name, rr.SeriesLines(names=list(names), colors=colors, aggregation_policy=policy),
                static=True)  # fmt: skip

    # ---- per batch -----------------------------------------------------------------
    def append(self, runlog: RunLog, start: int, stop: int) -> None:
        """Hand over rows ``[start, stop)`` of ``runlog`` (complete ticks, not changed later).

        Consecutive ranges of one log are sent together (see the class docstring)."""
        if self._closed:
            raise RecordingError(self.path, "recording already closed")
        if not 0 <= start <= stop <= runlog.n:
            raise ValueError(f"rows [{start}, {stop}) outside the filled log (n = {runlog.n})")
        if stop == start:
            return
        self.rows_appended = stop
        if self.failure is not None:  # the file stopped: the rows are not sent
            return
        pending = self._pending
        if pending is not None and (pending[0] is not runlog or pending[2] != start):
            self.flush()  # not a continuation: send what is pending first
            pending = None
        self._pending = (runlog, start, stop) if pending is None else (runlog, pending[1], stop)
        due = time.monotonic() - self._last_send >= self.send_interval_s
        if due or self._pending[2] - self._pending[1] >= self.max_batch_rows:
            self.flush()

    def flush(self) -> None:
        """Send the pending rows now and flush the file."""
        stop = self.rows_on_disk
        if self._pending is not None:
            runlog, start, stop = self._pending
            self._pending = None
            if self.failure is None:
                self._send(runlog, start, stop)
        if self.failure is None:
            self._sync(stop)
        self._last_send = time.monotonic()

    def _sync(self, rows: int = 0) -> None:
        """rerun's flush, then the relay's: what was sent is in the file (``rows`` rows)."""
        try:
            self.rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
            on_disk = self._relay.sync(FLUSH_TIMEOUT_S)
        except RuntimeError:  # rerun's flush timed out
            on_disk = False
        if on_disk:
            self.rows_on_disk = max(self.rows_on_disk, rows)
        else:
            self._failed()

    def _failed(self) -> None:
        if self.failure is not None:
            return
        err = self._relay.error
        why = err.strerror if err is not None else f"the disk took over {FLUSH_TIMEOUT_S:g} s"
        self.failure = RecordingError(
            self.path,
            f"could not write the recording ({why}); it keeps the first"
            f" {self.rows_on_disk} ticks, readable",
        )

    def _close_sink(self) -> None:
        self.rec.disconnect()  # the relay keeps reading: this never waits on the disk
        self._relay.close(FLUSH_TIMEOUT_S)

    def _send(self, runlog: RunLog, start: int, stop: int) -> None:
        m = stop - start
        if m == 0:
            return
        self._runlog = runlog
        col = self._col
        t_s = runlog.data["t_s"][start:stop]
        ticks = np.arange(start, stop, dtype=np.int64)
        idx = [rr.TimeColumn(SIM_TIME, duration=t_s), rr.TimeColumn(TICK, sequence=ticks)]
        send = self._out.send_columns
        for name, (width, _, _) in COLUMNS.items():
            send(f"{RUNLOG}/{name}", indexes=idx,
                 columns=[col(_SCALARS, runlog.data[name][start:stop], width)])  # fmt: skip
        for entity, (rows, values) in self._series.batch(runlog, start, stop).items():
            at = idx if rows is None else [rr.TimeColumn(SIM_TIME, duration=t_s[rows]),
                                           rr.TimeColumn(TICK, sequence=ticks[rows])]  # fmt: skip
            send(entity, indexes=at, columns=[col(_SCALARS, values, values.shape[1])])
        for name in _ENVELOPED:
            self._series.add_column(f"{RUNLOG}/{name}", t_s, runlog.data[name][start:stop])
        ends = [0, m - 1] if m > 1 else [0]
        end_idx = [rr.TimeColumn(SIM_TIME, duration=t_s[ends]),
                   rr.TimeColumn(TICK, sequence=ticks[ends])]  # fmt: skip
        for entity, level in (("torque_ratio", [1.0]), ("joint_range", [0.0, 1.0])):
            lines = np.tile(level, (len(ends), 1))
            send(f"/plots/{entity}/limit", indexes=end_idx,
                 columns=[col(_SCALARS, lines, len(level))])  # fmt: skip
            self._series.add_column(f"/plots/{entity}/limit", t_s[ends], lines)
        self._scene.append(runlog, start, stop)

    # ---- end -------------------------------------------------------------------------
    def close(self, summary: dict[str, Any] | None, interrupted: bool = False) -> None:
        """Log the final metrics (JSON) and close the file. Safe to call twice."""
        if self._closed:
            return
        if self._pending is not None:
            self.flush()
        if self.failure is None:
            doc = {"summary": summary, "interrupted": bool(interrupted), "meta": self._meta}
            self._out.log(
                SUMMARY_PATH, rr.TextDocument(dumps(doc), media_type="text/plain"), static=True
            )
            table = rr.TextDocument(summary_markdown(summary, interrupted),
                                    media_type=rr.MediaType.MARKDOWN)  # fmt: skip
            self._out.log(SUMMARY_TABLE_PATH, table, static=True)
            final = self._final_layout(summary)
            for rec in self._out.streams:
                rec.send_blueprint(final, make_active=True, make_default=True)
            self._sync(self.rows_on_disk)
        self._close_sink()
        if self._live is not None:
            self._live.flush(timeout_sec=LIVE_FLUSH_TIMEOUT_S)
            self._live.disconnect()
        if self._relay.error is not None:  # e.g. the file's footer did not fit
            self._failed()
        if self.failure is None and self.optimize:
            _optimize(self.path)
        self._closed = True

    def _final_layout(self, summary: dict[str, Any] | None) -> rrb.Blueprint:
        """The layout again, framed by the data: each plot's axis and legend corner, the
        map's bounds, the telling view of each tab group in front (a viewer takes the
        last blueprint a stream or file holds)."""
        layout = self._layout
        log = self._runlog
        t_end = float(log.data["t_s"][log.n - 1]) if log is not None and log.n else 0.0
        layout.frame_plots(self._series.envelopes, t_end)
        trails = self._scene.trails
        if layout.obstacles:
            layout.frame_map(
                [np.asarray(t)[:, :2] for t in trails.values() if t],
                [o for _, o in self._scene.camera.surroundings.outlines_xy()],
            )
            layout.front["motion"] = "clearance"
        elif summary and summary.get("support_mode_triggers"):
            layout.front["motion"] = "support"
        if summary and any(
            summary.get(k) for k in ("fault_ticks", "fallback_ticks", "safety_stops")
        ):
            layout.front["run"] = "status"  # the faults', the fallbacks' and the stops' trace
        return layout.blueprint()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if not self._closed:
            self.close(None, interrupted=exc_type is not None)


def _optimize(path: Path) -> bool:
    """Compact a closed recording's chunks (``rerun rrd optimize``: one chunk per entity
    and timeline instead of one per batch sent; the data are the same) in place, through
    a temporary file beside it that replaces it only when complete. A failure leaves the
    file as it was (it was complete already); returns whether it was compacted."""
    exe = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if exe is None:
        return False
    tmp = path.with_name(f".{path.name}.optimize-{uuid.uuid4().hex[:8]}")
    try:
        done = subprocess.run([exe, "rrd", "optimize", str(path), "-o", str(tmp)],
                              capture_output=True, timeout=OPTIMIZE_TIMEOUT_S,
                              env={**os.environ, "RERUN_ANALYTICS": "false"})  # fmt: skip
        if done.returncode != 0 or not tmp.is_file() or tmp.stat().st_size == 0:
            return False
        os.replace(tmp, path)
        return True
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        tmp.unlink(missing_ok=True)
