"""Rerun recordings of a run: write them while the loop runs, read them back afterwards.

This is the only module of the package that imports rerun (the SDK's API moves between
versions; rerun-sdk 0.41 is the pinned one). A recording is an ``.rrd`` file holding:

- ``/runlog/<column>``: every :data:`wmm_qp.records.runlog.COLUMNS` column as float64
  ``Scalars`` (``width`` instances per tick), on the timelines ``sim_time`` (duration,
  the simulation time; THE timeline) and ``tick`` (sequence, the row index). These are
  the data of record: :func:`read_recording` rebuilds the :class:`RunLog` from them bit
  for bit, so ``inspect`` computes the same metrics as the live run.
- ``/run/meta`` (static, JSON text): ``{"format": FORMAT, "meta": runlog meta, "robot":
  limits}``; ``/run/summary`` (static, JSON text: the summary, ``interrupted`` and the
  meta as it stood at the end, e.g. ``plant_diverged_s`` of a run stopped by an unstable
  simulation), written by :meth:`Recorder.close`.
  A recording without ``/run/summary`` was not closed (the process died or it was cut).
- ``/plots/...``: display-only series derived from the columns (per-axis estimate, true
  and payload force, the force error, the handle's height against the reference x_d and
  its speed against F/B_d, |tau| / tau_lim per joint, the joints in their ranges, wheel
  speeds, H x 100) and ``/world/...``: the 3-D scene (robot geometry posed at
  ``VIS_RATE_HZ``, the end-effector frame, the user's push (ending at the grip), the
  payload and the estimate as three arrows, red markers on joints at their torque limit,
  the base's and the handle's trails, the force manipulability ellipsoid of
  :func:`wmm_qp.control.feae.force_ellipsoid` (torque-limit scaled, centred on the gravity
  load) drawn for the external force on the handle, so a force arrow whose tip leaves it
  loads a joint beyond its limit in the 2-norm sense). Arrows and ellipsoid share the scale
  ``FORCE_M_PER_N`` (m/N). ``/run/summary_table``: the summary as markdown, for the view.

The layout (:func:`blueprint`) is built in code; the recording can be streamed live to a
viewer besides the file (:class:`~wmm_qp.records.live_stream.LiveStream`), and
:func:`screenshot_recording` renders it to PNG through rerun's own viewer. A closed file's
chunks are compacted (``rerun rrd optimize``: one chunk per entity instead of one per batch).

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

from wmm_qp.control.status import STATUS_CODES, legend
from wmm_qp.errors import RecordingError, WmmError
from wmm_qp.records.columns import SCALARS as _SCALARS
from wmm_qp.records.columns import ColumnFactory, column_spec
from wmm_qp.records.file_relay import FileRelay
from wmm_qp.records.live_stream import (
    CONNECT_WAIT_S,
    SPAWN_WAIT_S,
    LiveStream,
    wait_listening,
)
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
    TICK,
    dumps,
    rr,
    rrb,
)
from wmm_qp.records.runlog import COLUMNS, RunLog
from wmm_qp.records.screenshots import screenshot_recording

if TYPE_CHECKING:
    import mujoco

    from wmm_qp.robot import RobotModel

__all__ = [
    "FORMAT",
    "RRD_MAGIC",
    "Recorder",
    "RecordingContents",
    "blueprint",
    "read_recording",
    "read_recording_contents",
    "screenshot_recording",
]

VIS_RATE_HZ = 30.0
ELLIPSOID_EVERY = 3  # display frames per force-ellipsoid update (10 Hz)
FORCE_M_PER_N = 0.01  # arrows and ellipsoid: 10 N is drawn 10 cm long
ARROW_MIN_N = 0.5  # smaller forces are not drawn (the estimate's noise)
PAYLOAD_OFFSET_M = (0.05, 0.0, 0.0)  # the payload arrow hangs beside the estimate's
ESTIMATE_OFFSET_M = (0.0, 0.0, 0.06)  # the estimate starts above the grip: labels apart
TRAIL_STEP_M = 0.01  # a trail gets a point where it moved this far from its last one
TRAIL_EVERY_S = 0.25  # and is logged at most this often (simulated time)
EYE_OFFSET_M = (1.5, -1.8, 0.8)  # the camera, from the handle at the start (follows the base)
_SOLID = rr.components.FillMode.Solid
FLUSH_TIMEOUT_S = 30.0  # a batch is on disk in milliseconds; past this the disk is stuck
LIVE_FLUSH_TIMEOUT_S = 5.0  # a viewer that does not take the end of a run in this is left
OPTIMIZE_TIMEOUT_S = 120.0

_AXES = ("x", "y", "z")
_RGB = {"x": (230, 60, 60), "y": (60, 170, 60), "z": (60, 90, 230)}
_EST_COLOR = (255, 150, 30)  # the estimate: orange, everywhere
_PUSH_COLOR = (90, 220, 255)  # the user's push (true): light cyan, readable on the dark theme
_PAYLOAD_COLOR = (235, 90, 235)  # the payload (true): magenta
_LIMIT_COLOR = (230, 50, 50)
_REFERENCE_COLOR = (200, 200, 200)
_OBSTACLE_COLOR = (165, 145, 120)
_CLEARANCE_COLOR = (230, 40, 40)
_SUPPORT_COLOR = (250, 200, 30)
_TRUE_COLOR = _PUSH_COLOR  # the true force (push + payload) in the plots
_HELD_COLOR = (230, 40, 40)
_JOINT_COLORS = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
]


def _quat_xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions are (w, x, y, z); rerun's are (x, y, z, w)."""
    return np.asarray(q_wxyz)[..., [1, 2, 3, 0]]


def _rotation_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return _quat_xyzw(q)


def _geom_archetype(model: mujoco.MjModel, g: int) -> Any | None:
    """A rerun primitive for MuJoCo geom ``g`` in the geom's own frame (None if unsupported)."""
    import mujoco

    size = model.geom_size[g]
    rgba = (np.clip(model.geom_rgba[g], 0.0, 1.0) * 255).astype(np.uint8)
    kind = model.geom_type[g]
    G = mujoco.mjtGeom
    if kind == G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode=_SOLID)
    if kind == G.mjGEOM_PLANE:
        # a plane of half-extent size[0] x size[1] (0 means infinite in MuJoCo: draw 5 m)
        hx, hy = (s if s > 0 else 5.0 for s in size[:2])
        return rr.Boxes3D(
            half_sizes=[(hx, hy, 0.0005)],
            centers=[(0, 0, -0.0005)],
            colors=[rgba],
            fill_mode=_SOLID,
        )
    if kind == G.mjGEOM_CAPSULE:
        # MuJoCo: centred, half-length size[1] along z; rerun: from the origin along +z
        return rr.Capsules3D(
            lengths=[2 * size[1]], radii=[size[0]], translations=[(0, 0, -size[1])], colors=[rgba]
        )
    if kind == G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2 * size[1]], radii=[size[0]], colors=[rgba], fill_mode=_SOLID
        )
    if kind == G.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[(size[0],) * 3], colors=[rgba], fill_mode=_SOLID)
    if kind == G.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[rgba], fill_mode=_SOLID)
    return None


def _body_path(model: mujoco.MjModel, b: int) -> str:
    return "/world" if b == 0 else f"/world/robot/{model.body(b).name or f'body_{b}'}"


def _base_body(model: mujoco.MjModel) -> int:
    """The body the base's heading joint (qpos index 2) moves: the whole base."""
    j = int(np.flatnonzero(model.jnt_qposadr == 2)[0])
    return int(model.jnt_bodyid[j])


def _arm_joint_bodies(model: mujoco.MjModel, n_arm: int) -> list[int]:
    """The body each arm joint moves (joint i: the i-th of the last ``n_arm`` qpos)."""
    first = model.nq - n_arm
    return [int(model.jnt_bodyid[np.flatnonzero(model.jnt_qposadr == first + i)[0]])
            for i in range(n_arm)]  # fmt: skip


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
            url = f"rerun+http://127.0.0.1:{live.port}/proxy"
            _spawn_viewer(url, live.port)
            rec.connect_grpc(url, default_blueprint=layout)
        else:  # serve: a gRPC server on 127.0.0.1 and a web viewer connected to it
            sink = rr.GrpcServerSink(bind_ip="127.0.0.1", port=live.port)
            rec.set_sinks(sink, default_blueprint=layout)
            url = sink.uri
            rr.serve_web_viewer(web_port=live.web_port, open_browser=False, connect_to=url)
    except Exception as exc:  # noqa: BLE001 - rerun raises its own types: one line
        raise RecordingError(live.url or f"--{live.mode}", f"cannot stream live: {exc}") from exc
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


def _whole_run() -> rrb.VisibleTimeRange:
    """Plots show the whole run, not a sliding window."""
    inf = rrb.TimeRangeBoundary.infinite()
    return rrb.VisibleTimeRange(SIM_TIME, start=inf, end=inf)


def _plot(origin: str, name: str, *, contents=None, y_range=None, legend=True, span_s=None):
    axis_x = None
    if span_s:  # the x axis spans the whole run from the start, linked across the plots
        b = rrb.TimeRangeBoundary
        # the view's own range: linking to the global one would replace it
        axis_x = rrb.TimeAxis(view_range=rrb.TimeRange(start=b.infinite(), end=b.infinite()))
    return rrb.TimeSeriesView(
        origin=origin if contents is None else "/",
        contents=contents if contents is not None else "$origin/**",
        name=name,
        time_ranges=_whole_run(),
        axis_x=axis_x,
        axis_y=rrb.ScalarAxis(range=y_range) if y_range is not None else None,
        plot_legend=rrb.PlotLegend(rrb.components.Corner2D.LeftTop, visible=legend),
    )


def blueprint(
    eye_target_m=(0.6, 0.0, 0.9),
    control_dt_s: float = 0.01,
    track: str | None = None,
    duration_s: float | None = None,
) -> rrb.Blueprint:
    """The viewer layout a recording opens on: the robot (the camera aimed at the handle,
    following the base ``track``), the forces per axis, the motion against the admittance,
    the torque ratios and limits, and the run's status and summary; every plot over the
    whole run. The solve-time axis is the control period (an outlier goes off the top
    instead of flattening the rest)."""
    target = np.asarray(eye_target_m, dtype=float)
    eye = rrb.EyeControls3D(
        position=target + np.asarray(EYE_OFFSET_M),
        look_target=target,
        eye_up=(0.0, 0.0, 1.0),
        tracking_entity=track,
    )
    import functools

    _p = functools.partial(_plot, span_s=duration_s)
    scene = rrb.Spatial3DView(
        origin="/world",
        name=f"robot (forces and ellipsoid: {FORCE_M_PER_N * 1000:g} mm per N)",
        eye_controls=eye,
    )
    forces = [_p(f"/plots/force_{a}", f"force {a} (N)") for a in _AXES]
    forces.append(_p("/plots/force_error_n", "|estimate - true| (N)", legend=False))
    motion = rrb.Tabs(
        _p("/plots/handle_z_m", "handle height vs reference (m)"),
        _p("/plots/velocity", "handle speed vs F/B_d (m/s)"),
        _p("/plots/trail_xy", "base and handle x, y (m)"),
        name="motion",
    )
    joints = rrb.Tabs(
        _p("/plots/torque_ratio", "|tau| / tau_lim (1 = saturated)", y_range=(0.0, 1.1)),
        _p("/plots/joint_range", "joint position in its range (0..1)", y_range=(-0.05, 1.05)),
        _p("/plots/wheel_speed", "wheel speed command (rad/s)"),
        _p(f"{RUNLOG}/tau_applied_nm", "joint torques (Nm)"),
        name="joints",
    )
    feae = rrb.Tabs(
        _p("/plots/feae_h_x100", "FEAE H (x 1e-2)", legend=False),
        _p(f"{RUNLOG}/tau_w_norm", "||W_tau g|| (Nm)", legend=False),
        name="FEAE",
    )
    status = rrb.Tabs(
        rrb.TextDocumentView(origin="/run/summary_table", name="summary"),
        _p(f"{RUNLOG}/status", f"status ({legend()})", legend=False),
        _p(
            f"{RUNLOG}/solve_time_us",
            "solve time (us; axis: the control period)",
            y_range=(0.0, control_dt_s * 1e6),
            legend=False,
        ),
        _p(f"{RUNLOG}/active_bounds", "active bounds", legend=False),
        _p(
            "/",
            "estimate check: residual (x tau_lim), held",
            contents=[f"{RUNLOG}/residual", f"{RUNLOG}/estimate_held"],
        ),
        name="run",
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, status, row_shares=[3, 1]),
            rrb.Vertical(*forces, row_shares=[3, 3, 3, 2]),
            rrb.Vertical(motion, joints, feae, row_shares=[3, 3, 2]),
            column_shares=[5, 3, 3],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=SIM_TIME, state="collapsed"),
    )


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
        self.robot = robot
        self._model = robot.mj_model
        if self._model.nq != robot.nq:
            raise RecordingError(
                self.path, f"MuJoCo model has nq={self._model.nq}, expected {robot.nq}"
            )
        import mujoco

        self._data = mujoco.MjData(self._model)  # private: never touches the loop's state
        self._handle_body = self._model.body(robot.params.handle_body).id
        self._w_tau = np.asarray(robot.params.w_tau, dtype=float)
        self._tau_lim = np.asarray(robot.params.tau_lim_nm, dtype=float)
        self._arm_bodies = _arm_joint_bodies(self._model, robot.n_arm)
        self._base_body = _base_body(self._model)
        b_d = meta.get("B_d")
        self._b_d = np.asarray(b_d, dtype=float) if b_d is not None else None
        q_lo, q_hi = np.asarray(robot.q_lower, float), np.asarray(robot.q_upper, float)
        self._q_lo, self._q_span = q_lo, np.where(np.isfinite(q_hi - q_lo), q_hi - q_lo, np.nan)
        self._trails: dict[str, list[np.ndarray]] = {"base": [], "handle": []}
        self._trail_t: float | None = None  # when the trails were last logged
        self._trail_moved = False
        self._x_prev: tuple[float, np.ndarray] | None = None  # last row's (t, x_ee): speed
        self._vis_dt = 1.0 / VIS_RATE_HZ
        self._vis_frame = 0
        self._last_vis_k: int | None = None
        self._closed = False
        self._col = ColumnFactory()
        self._shown_before = False  # the last frame showed one
        self._marker_before = {"support_mode": False, "estimate_held": False}
        self._saturated_before = False

        # an explicit id: rerun's default is one id per process, which would merge the
        # recordings of a `compare` run into one when opened together
        recording_id = str(uuid.uuid4())
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
        self.path = create_exclusive(
            self.path, overwrite=overwrite, unique=unique, protected=protected
        )
        self._relay = FileRelay(self.path)
        layout = self._blueprint(meta)
        self.rec.save(self._relay.sink_path, default_blueprint=layout)
        # the live stream is a second stream of the same recording id, so a viewer that is
        # slow or gone never holds back the file's flushes
        self.live_url: str | None = None
        self._live = None
        if live is not None:
            try:
                self._live, self.live_url = _open_live(live, recording_id, layout)
            except RecordingError:  # no stream: leave no file behind either
                self._close_sink()
                self.path.unlink(missing_ok=True)
                raise
        self._out = _Tee([self.rec] if self._live is None else [self.rec, self._live])
        name = " / ".join(str(meta[k]) for k in ("task", "controller", "solver") if meta.get(k))
        if name:
            for rec in self._out.streams:
                rec.send_recording_name(name)
        # kept by reference: the loop may complete the meta (e.g. "interrupted") before
        # close(), which logs it again; the reader prefers that final version
        self._meta = meta
        self._log_static(meta)
        self._sync()
        self._relay.connected()
        if self.failure is not None:  # not even the scene fits: leave no file behind
            self._close_sink()
            self.path.unlink(missing_ok=True)
            raise self.failure

    # ---- static ------------------------------------------------------------------
    def _blueprint(self, meta: dict[str, Any]) -> rrb.Blueprint:
        """The layout, its camera aimed at the handle at the run's start."""
        import mujoco

        q0 = meta.get("q0")
        q0 = np.asarray(q0 if q0 is not None else self.robot.q0, dtype=float)
        self._data.qpos[:] = q0
        mujoco.mj_kinematics(self._model, self._data)
        target = 0.5 * (self._data.xpos[self._handle_body] + self._data.xpos[self._base_body])
        target[2] = 0.6 * self._data.xpos[self._handle_body][2]
        track = _body_path(self._model, self._base_body)
        duration = meta.get("duration_s")
        return blueprint(target, float(meta.get("control_dt_s") or 0.01), track,
                         float(duration) if duration else None)  # fmt: skip

    def _log_static(self, meta: dict[str, Any]) -> None:
        log = self._out.log
        robot_info = {
            "tau_lim_nm": self._tau_lim,
            "w_tau": self._w_tau,
            "dq_max_rad_s": np.asarray(self.robot.params.dq_max_rad_s, dtype=float),
            "q_lower": np.where(np.isfinite(self.robot.q_lower), self.robot.q_lower, None),
            "q_upper": np.where(np.isfinite(self.robot.q_upper), self.robot.q_upper, None),
            "status_codes": STATUS_CODES,
        }
        doc = {"format": FORMAT, "meta": meta, "robot": robot_info, "columns": column_spec()}
        log(META_PATH, rr.TextDocument(dumps(doc), media_type="text/plain"), static=True)
        log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_geometry()
        log(
            f"{_body_path(self._model, self._model.body(self.robot.params.ee_frame).id)}/ee_axes",
            rr.TransformAxes3D(0.1),
            static=True,
        )
        self._log_series_styles()
        # colours and labels of the time-varying scene, once: the push ends at the grip
        # (the hand pushes it), the estimate starts there, the payload hangs beside it
        for name, color, label in (
            ("push", _PUSH_COLOR, "push (true)"),
            ("payload", _PAYLOAD_COLOR, "payload (true)"),
            ("estimated", _EST_COLOR, "estimate"),
        ):
            log(
                f"/world/forces/{name}",
                rr.Arrows3D.from_fields(colors=[color], labels=[label], radii=[0.008]),
                static=True,
            )
        log(
            "/world/force_ellipsoid",
            rr.Ellipsoids3D.from_fields(
                colors=[(90, 160, 230, 80)],
                fill_mode=rr.components.FillMode.MajorWireframe,
            ),
            static=True,
        )
        for name, color in (("base", (120, 200, 120)), ("handle", _PUSH_COLOR)):
            log(
                f"/world/trails/{name}",
                rr.LineStrips3D.from_fields(colors=[color], radii=[0.006]),
                static=True,
            )
        log(
            "/world/saturated",
            rr.Points3D.from_fields(colors=[_LIMIT_COLOR], radii=[0.05]),
            static=True,
        )
        self._log_obstacles(meta.get("obstacles") or [])
        log(
            "/world/clearance/closest",
            rr.Arrows3D.from_fields(colors=[_CLEARANCE_COLOR], labels=["closest"], radii=[0.004]),
            static=True,
        )
        log(
            "/world/support_mode",
            rr.Points3D.from_fields(
                colors=[_SUPPORT_COLOR], labels=["support mode"], radii=[0.035]
            ),
            static=True,
        )
        log(
            "/world/estimate_held",
            rr.Points3D.from_fields(
                colors=[_HELD_COLOR], labels=["estimate check: held"], radii=[0.045]
            ),
            static=True,
        )

    def _log_obstacles(self, obstacles: list[dict[str, Any]]) -> None:
        """The surroundings (the task's [[obstacles]]), once."""
        for ob in obstacles:
            size = ob["size_m"]
            if ob["shape"] == "box":
                shape = rr.Boxes3D(half_sizes=[size], colors=[_OBSTACLE_COLOR], fill_mode=_SOLID)
            elif ob["shape"] == "cylinder":
                shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]],
                                       colors=[_OBSTACLE_COLOR], fill_mode=_SOLID)  # fmt: skip
            else:  # a plane: a patch of it, seen from its free side
                shape = rr.Boxes3D(half_sizes=[(1.5, 1.5, 0.002)], centers=[(0, 0, -0.002)],
                                   colors=[_OBSTACLE_COLOR], fill_mode=_SOLID)  # fmt: skip
            self._out.log(
                f"/world/obstacles/{ob['name']}",
                rr.Transform3D(translation=ob["pos_m"], quaternion=_quat_xyzw(ob["quat_wxyz"])),
                shape,
                static=True,
            )

    def _log_geometry(self) -> None:
        m = self._model
        used = set()
        for g in range(m.ngeom):
            arche = _geom_archetype(m, g)
            if arche is None:
                continue
            b = int(m.geom_bodyid[g])
            name = m.geom(g).name or f"geom_{g}"
            path = f"{_body_path(m, b)}/{name}"
            if path in used:
                path = f"{path}_{g}"
            used.add(path)
            self._out.log(
                path,
                rr.Transform3D(translation=m.geom_pos[g], quaternion=_quat_xyzw(m.geom_quat[g])),
                arche,
                static=True,
            )
        self._posed_bodies = sorted({int(b) for b in m.geom_bodyid if b != 0} | {self._handle_body})
        self._posed_bodies.append(self._model.body(self.robot.params.ee_frame).id)
        self._posed_bodies = sorted(set(self._posed_bodies))

    def _log_series_styles(self) -> None:
        log = self._out.log
        thick = [2.0, 2.0, 1.5]
        for a in _AXES:
            log(
                f"/plots/force_{a}",
                rr.SeriesLines(
                    names=[f"estimate f_{a}", f"true f_{a} (push + payload)", f"payload f_{a}"],
                    colors=[_EST_COLOR, _PUSH_COLOR, _PAYLOAD_COLOR],
                    widths=thick,
                ),
                static=True,
            )
        log("/plots/force_error_n", rr.SeriesLines(names=["|f_est - f_true|"],
            colors=[_EST_COLOR]), static=True)  # fmt: skip
        log("/plots/handle_z_m", rr.SeriesLines(names=["handle z", "reference z (x_d)"],
            colors=[_PUSH_COLOR, _REFERENCE_COLOR], widths=[2.0, 1.5]), static=True)  # fmt: skip
        log("/plots/velocity", rr.SeriesLines(
            names=["handle v_x", "F_x/B_d", "handle v_y", "F_y/B_d"],
            colors=[_RGB["x"], (255, 170, 170), _RGB["y"], (170, 240, 170)],
            widths=[2.0, 1.2, 2.0, 1.2]), static=True)  # fmt: skip
        log("/plots/trail_xy", rr.SeriesLines(names=["base x", "base y", "handle x", "handle y"],
            colors=[_RGB["x"], _RGB["y"], (255, 170, 170), (170, 240, 170)]),
            static=True)  # fmt: skip
        joints = [f"joint {j + 1}" for j in range(self.robot.n_arm)]
        log(f"{RUNLOG}/tau_applied_nm", rr.SeriesLines(names=[f"tau {j}" for j in joints],
            colors=_JOINT_COLORS), static=True)  # fmt: skip
        log("/plots/torque_ratio/joints", rr.SeriesLines(names=joints, colors=_JOINT_COLORS,
            aggregation_policy="Max"), static=True)  # fmt: skip
        log("/plots/joint_range/joints", rr.SeriesLines(names=joints, colors=_JOINT_COLORS),
            static=True)  # fmt: skip
        for where, names in (("torque_ratio", ["limit"]), ("joint_range", ["lower", "upper"])):
            log(f"/plots/{where}/limit", rr.SeriesLines(names=names,
                colors=[_LIMIT_COLOR] * len(names), widths=[1.5] * len(names)),
                static=True)  # fmt: skip
        log("/plots/wheel_speed", rr.SeriesLines(names=["front left", "front right", "back left",
            "back right"], colors=_JOINT_COLORS[:4]), static=True)  # fmt: skip
        log("/plots/feae_h_x100", rr.SeriesLines(names=["H x 100"], colors=[(150, 120, 230)],
            widths=[2.0]), static=True)  # fmt: skip
        for name, width in ((n, w) for n, (w, _, _) in COLUMNS.items()):
            if name in ("tau_applied_nm",):
                continue
            unit = COLUMNS[name][1]
            names = [name] if width == 1 else [f"{name}[{i}]" for i in range(width)]
            if width == 3:
                names = [f"{name} {a}" for a in _AXES]
            # events of a few ticks (status, bounds) stay visible when zoomed out
            policy = "Max" if name in ("status", "active_bounds", "solve_time_us") else None
            log(
                f"{RUNLOG}/{name}",
                rr.SeriesLines(names=[f"{s} ({unit})" for s in names], aggregation_policy=policy),
                static=True,
            )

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
        col = self._col
        t_s = runlog.data["t_s"][start:stop]
        ticks = np.arange(start, stop, dtype=np.int64)
        idx = [rr.TimeColumn(SIM_TIME, duration=t_s), rr.TimeColumn(TICK, sequence=ticks)]
        send = self._out.send_columns
        for name, (width, _, _) in COLUMNS.items():
            send(
                f"{RUNLOG}/{name}",
                indexes=idx,
                columns=[col(_SCALARS, runlog.data[name][start:stop], width)],
            )
        for entity, values in self._display_series(runlog, start, stop).items():
            send(entity, indexes=idx, columns=[col(_SCALARS, values, values.shape[1])])
        ends = [0, m - 1] if m > 1 else [0]
        end_idx = [
            rr.TimeColumn(SIM_TIME, duration=t_s[ends]),
            rr.TimeColumn(TICK, sequence=ticks[ends]),
        ]
        for entity, level in (("torque_ratio", [1.0]), ("joint_range", [0.0, 1.0])):
            lines = np.tile(level, (len(ends), 1))
            send(f"/plots/{entity}/limit", indexes=end_idx,
                 columns=[col(_SCALARS, lines, len(level))])  # fmt: skip
        self._append_scene(runlog, start, stop)

    def _display_series(self, runlog: RunLog, start: int, stop: int) -> dict[str, np.ndarray]:
        """The plots' series of rows ``[start, stop)``, derived from the log's columns (the
        columns stay the data of record)."""
        d = {name: runlog.data[name][start:stop] for name in (
            "t_s", "f_est_world_n", "f_true_world_n", "f_payload_world_n", "f_adm_world_n",
            "x_ee_m", "x_d_m", "tau_applied_nm", "q", "u_cmd", "feae_h")}  # fmt: skip
        out: dict[str, np.ndarray] = {}
        f_est, f_true, f_pay = d["f_est_world_n"], d["f_true_world_n"], d["f_payload_world_n"]
        for i, a in enumerate(_AXES):
            out[f"/plots/force_{a}"] = np.stack([f_est[:, i], f_true[:, i], f_pay[:, i]], axis=1)
        out["/plots/force_error_n"] = np.linalg.norm(f_est - f_true, axis=1)[:, None]
        out["/plots/handle_z_m"] = np.stack([d["x_ee_m"][:, 2], d["x_d_m"][:, 2]], axis=1)
        # the handle's speed (backward difference of its position, across batches too)
        t, x = d["t_s"], d["x_ee_m"]
        t_prev = np.concatenate(([self._x_prev[0]] if self._x_prev else [np.nan], t[:-1]))
        x_prev = np.vstack(([self._x_prev[1]] if self._x_prev else [np.full(3, np.nan)], x[:-1]))
        v = (x - x_prev) / (t - t_prev)[:, None]
        self._x_prev = (float(t[-1]), x[-1].copy())
        b_d = self._b_d if self._b_d is not None else np.full(3, np.nan)
        f_b = d["f_adm_world_n"] / b_d
        out["/plots/velocity"] = np.stack([v[:, 0], f_b[:, 0], v[:, 1], f_b[:, 1]], axis=1)
        q = d["q"]
        out["/plots/trail_xy"] = np.column_stack([q[:, 0], q[:, 1], x[:, 0], x[:, 1]])
        out["/plots/torque_ratio/joints"] = np.abs(d["tau_applied_nm"]) / self._tau_lim
        n_arm = self.robot.n_arm
        out["/plots/joint_range/joints"] = (q[:, -n_arm:] - self._q_lo[-n_arm:]) / self._q_span[
            -n_arm:
        ]
        out["/plots/wheel_speed"] = d["u_cmd"][:, :4]
        out["/plots/feae_h_x100"] = 100.0 * d["feae_h"][:, None]
        return out

    def _vis_rows(self, t_s: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Rows where the 30 Hz display clock ticks (the first row of each 1/30 s bin)."""
        k = np.floor(t_s / self._vis_dt)
        prev = np.empty_like(k)
        prev[0] = self._last_vis_k if self._last_vis_k is not None else k[0] - 1
        prev[1:] = k[:-1]
        rows = np.flatnonzero((k != prev) & np.all(np.isfinite(q), axis=1) & np.isfinite(t_s))
        if np.isfinite(k[-1]):
            self._last_vis_k = float(k[-1])
        return rows

    def _append_scene(self, runlog: RunLog, start: int, stop: int) -> None:
        import mujoco

        from wmm_qp.control.feae import force_ellipsoid

        t_s = runlog.data["t_s"][start:stop]
        q = runlog.data["q"][start:stop]
        rows = self._vis_rows(t_s, q)
        if rows.size == 0:
            return
        m, d = self._model, self._data
        bodies = self._posed_bodies
        pos = np.empty((rows.size, len(bodies), 3))
        quat = np.empty((rows.size, len(bodies), 4))
        ell_half = np.empty((rows.size, 3))
        ell_center = np.empty((rows.size, 3))
        ell_quat = np.empty((rows.size, 4))
        handle = np.empty((rows.size, 3))
        base = np.empty((rows.size, 3))
        joint_pos = np.empty((rows.size, len(self._arm_bodies), 3))
        # the ellipsoid changes slowly and costs ~0.1 ms: every ELLIPSOID_EVERY-th frame
        ell_rows = (self._vis_frame + np.arange(rows.size)) % ELLIPSOID_EVERY == 0
        self._vis_frame += rows.size
        for k, r in enumerate(rows):
            d.qpos[:] = q[r]
            mujoco.mj_kinematics(m, d)
            pos[k] = d.xpos[bodies]
            quat[k] = d.xquat[bodies]
            handle[k] = d.xpos[self._handle_body]
            base[k] = d.xpos[self._base_body] * (1.0, 1.0, 0.0) + (0.0, 0.0, 0.01)
            joint_pos[k] = d.xpos[self._arm_bodies]
            if not ell_rows[k]:
                continue
            # drawn for the external force f_ext = -f_e: centre +G_q, same axes
            ell = force_ellipsoid(self.robot, q[r])
            axes = ell.axes_world.copy()
            if np.linalg.det(axes) < 0.0:
                axes[:, 0] = -axes[:, 0]
            ell_center[k] = handle[k] - ell.center_n * FORCE_M_PER_N
            ell_half[k] = ell.radii_n * FORCE_M_PER_N
            ell_quat[k] = _rotation_to_quat_xyzw(axes)
        quat = _quat_xyzw(quat)
        idx = [
            rr.TimeColumn(SIM_TIME, duration=t_s[rows]),
            rr.TimeColumn(TICK, sequence=np.arange(start, stop, dtype=np.int64)[rows]),
        ]
        send, col = self._out.send_columns, self._col
        for j, b in enumerate(bodies):
            send(
                _body_path(m, b),
                indexes=idx,
                columns=[
                    col("Transform3D:translation", pos[:, j]),
                    col("Transform3D:quaternion", quat[:, j]),
                ],
            )
        data = runlog.data
        f_true = data["f_true_world_n"][start:stop][rows]
        f_pay = data["f_payload_world_n"][start:stop][rows]
        f_est = data["f_est_world_n"][start:stop][rows]
        arrows = {
            "push": (f_true - np.nan_to_num(f_pay), -1.0, np.zeros(3)),  # its tip at the grip
            "payload": (f_pay, 0.0, np.asarray(PAYLOAD_OFFSET_M)),
            "estimated": (f_est, 0.0, np.asarray(ESTIMATE_OFFSET_M)),  # above the grip
        }
        for name, (f, tip, offset) in arrows.items():
            if not np.any(np.isfinite(f)):
                continue
            vec = np.where(np.isfinite(f), f, 0.0) * FORCE_M_PER_N
            origins = handle + tip * vec + offset
            # an arrow under ARROW_MIN_N is cleared: no label piled on the grip
            shown = (np.linalg.norm(vec, axis=1) >= ARROW_MIN_N * FORCE_M_PER_N).astype(int)
            send(
                f"/world/forces/{name}",
                indexes=idx,
                columns=[
                    col("Arrows3D:origins", origins[shown > 0], lengths=shown),
                    col("Arrows3D:vectors", vec[shown > 0], lengths=shown),
                ],
            )
        if ell_rows.any():
            ell_idx = [
                rr.TimeColumn(SIM_TIME, duration=t_s[rows][ell_rows]),
                rr.TimeColumn(TICK, sequence=(start + rows)[ell_rows].astype(np.int64)),
            ]
            send(
                "/world/force_ellipsoid",
                indexes=ell_idx,
                columns=[
                    col("Ellipsoids3D:centers", ell_center[ell_rows]),
                    col("Ellipsoids3D:half_sizes", ell_half[ell_rows]),
                    col("Ellipsoids3D:quaternions", ell_quat[ell_rows]),
                ],
            )
        self._send_clearance(runlog, start + rows, idx, handle)
        self._send_saturation(runlog, start + rows, idx, joint_pos)
        self._send_trails(t_s[rows], start + rows, base, handle)

    def _send_saturation(self, runlog: RunLog, rows, idx, joint_pos: np.ndarray) -> None:
        """A red marker on each joint at its torque limit (every frame: none clears it)."""
        sat = np.nan_to_num(runlog.data["saturated"][rows]) > 0.5
        if not sat.any() and not self._saturated_before:
            return
        self._out.send_columns(
            "/world/saturated",
            indexes=idx,
            columns=[self._col("Points3D:positions", joint_pos[sat], lengths=sat.sum(axis=1))],
        )
        self._saturated_before = bool(sat[-1].any())

    def _send_trails(self, t_s: np.ndarray, rows, base: np.ndarray, handle: np.ndarray) -> None:
        """The base's (on the floor) and the handle's paths so far: a point where either
        moved ``TRAIL_STEP_M``, the strips logged at most every ``TRAIL_EVERY_S`` of
        simulated time (whatever the batches' length)."""
        for k in range(len(t_s)):
            moved = False
            for name, p in (("base", base[k]), ("handle", handle[k])):
                trail = self._trails[name]
                if not trail or np.linalg.norm(p - trail[-1]) >= TRAIL_STEP_M:
                    trail.append(p.copy())
                    moved = True
            self._trail_moved |= moved
            due = self._trail_t is None or t_s[k] - self._trail_t >= TRAIL_EVERY_S
            if not (self._trail_moved and due) or len(self._trails["base"]) < 2:
                continue
            for rec in self._out.streams:
                rec.set_time(SIM_TIME, duration=float(t_s[k]))
                rec.set_time(TICK, sequence=int(rows[k]))
            for name, trail in self._trails.items():
                strip = rr.LineStrips3D.from_fields(strips=[np.asarray(trail)])
                self._out.log(f"/world/trails/{name}", strip)
            for rec in self._out.streams:
                rec.reset_time()
            self._trail_t, self._trail_moved = float(t_s[k]), False

    def _send_clearance(self, runlog: RunLog, rows: np.ndarray, idx, handle: np.ndarray) -> None:
        """The closest robot-obstacle pair as an arrow (robot to obstacle) where it is within
        the shown distance, and the support mode and the estimate check's hold as markers
        on the handle while they are on:
        rows without one clear the entity."""
        send, col = self._out.send_columns, self._col
        pair = runlog.data["closest_pair_m"][rows]
        shown = np.isfinite(pair).all(axis=1)
        if shown.any() or self._shown_before:
            p = pair[shown]
            send(
                "/world/clearance/closest",
                indexes=idx,
                columns=[
                    col("Arrows3D:origins", p[:, :3], lengths=shown.astype(int)),
                    col("Arrows3D:vectors", p[:, 3:] - p[:, :3], lengths=shown.astype(int)),
                ],
            )
            self._shown_before = bool(shown[-1])
        for column, entity in (("support_mode", "/world/support_mode"),
                               ("estimate_held", "/world/estimate_held")):  # fmt: skip
            on = np.nan_to_num(runlog.data[column][rows], nan=0.0) > 0.5
            if on.any() or self._marker_before[column]:
                send(
                    entity,
                    indexes=idx,
                    columns=[col("Points3D:positions", handle[on], lengths=on.astype(int))],
                )
                self._marker_before[column] = bool(on[-1])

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
            table = rr.TextDocument(_summary_markdown(summary, interrupted),
                                    media_type=rr.MediaType.MARKDOWN)  # fmt: skip
            self._out.log("/run/summary_table", table, static=True)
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

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if not self._closed:
            self.close(None, interrupted=exc_type is not None)


def _summary_markdown(summary: dict[str, Any] | None, interrupted: bool) -> str:
    """The run's summary as a markdown table (the viewer's "summary" tab)."""
    if not summary:
        return "run not finished" if interrupted else "no summary"
    lines = ["| metric | value |", "|---|---|"]
    for key, value in summary.items():
        if key == "segments":
            continue
        if isinstance(value, float):
            value = f"{value:.4g}"
        elif isinstance(value, list):
            value = ", ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in value)
        lines.append(f"| {key} | {value} |")
    head = "**interrupted**\n\n" if interrupted else ""
    return head + "\n".join(lines)


def _optimize(path: Path) -> bool:
    """Compact a closed recording's chunks (``rerun rrd optimize``: one chunk per entity
    and timeline instead of one per batch sent; the data are the same) in place, through
    a temporary file beside it that replaces it only when complete. A failure leaves the
    file as it was (it was complete already); returns whether it was compacted."""
    import shutil
    import subprocess
    import sys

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
