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
- ``/plots/...``: display-only series (per-axis estimated vs true force, torque limit
  lines) and ``/world/...``: the 3-D scene (robot geometry posed at ``VIS_RATE_HZ``, the
  end-effector frame, true and estimated force arrows at the handle, the force
  manipulability ellipsoid of :func:`wmm_qp.control.feae.force_ellipsoid` (torque-limit scaled,
  centred on the gravity load) drawn for the external force on the handle, so a force
  arrow whose tip leaves it loads a joint beyond its limit in the 2-norm sense, and the
  FEAE direction delta). Arrows and ellipsoid share the scale ``FORCE_M_PER_N`` (m/N).

Files are written through rerun's file sink and flushed after every batch sent (at most
``send_interval_s`` of wall time apart), so a killed process leaves a file that reads back
up to its last flushed batch. The file is created exclusively
(:func:`wmm_qp.records.output.create_exclusive`: an existing file is refused unless
``overwrite``) and the sink writes it through a :class:`~wmm_qp.records.file_relay.FileRelay`,
so a full disk or an I/O error stops the recording (:attr:`Recorder.failure`, the file cut
back to its last complete batch) instead of hanging the process; the run goes on.
"""

from __future__ import annotations

import json
import os
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa

# The local reading server logs a multi-line WARN for every file it cannot load; we turn
# that into one RecordingError line instead. Read by rerun at import, so set before it;
# a user's own RUST_LOG wins.
os.environ.setdefault("RUST_LOG", "warn,re_server=error")

import rerun as rr  # noqa: E402
import rerun.blueprint as rrb  # noqa: E402

from wmm_qp.control.status import STATUS_CODES, legend  # noqa: E402
from wmm_qp.errors import RecordingError  # noqa: E402
from wmm_qp.records.file_relay import FileRelay  # noqa: E402
from wmm_qp.records.memory import check_log_fits  # noqa: E402
from wmm_qp.records.meta_check import check_columns, check_meta  # noqa: E402
from wmm_qp.records.output import create_exclusive  # noqa: E402
from wmm_qp.records.runlog import COLUMNS, RunLog  # noqa: E402
from wmm_qp.records.scratch import private_tmpdir  # noqa: E402
from wmm_qp.signals import StopRequest  # noqa: E402

if TYPE_CHECKING:
    import mujoco

    from wmm_qp.robot import RobotModel

FORMAT = "wmm_qp.run/1"
APPLICATION_ID = "wmm_qp"
SIM_TIME = "sim_time"
TICK = "tick"
RUNLOG = "/runlog"
META_PATH = "/run/meta"
SUMMARY_PATH = "/run/summary"
VIS_RATE_HZ = 30.0
ELLIPSOID_EVERY = 3  # display frames per force-ellipsoid update (10 Hz)
FORCE_M_PER_N = 0.005  # arrows and ellipsoid: 10 N is drawn 5 cm long
FEAE_ARROW_M = 0.15
_SCALARS = "Scalars:scalars"
_SOLID = rr.components.FillMode.Solid
RRD_MAGIC = b"RRF2"  # the FourCC an .rrd file starts with (rerun >= 0.23)
FLUSH_TIMEOUT_S = 30.0  # a batch is on disk in milliseconds; past this the disk is stuck

_AXES = ("x", "y", "z")
_RGB = {"x": (230, 60, 60), "y": (60, 170, 60), "z": (60, 90, 230)}
_EST_COLOR = (240, 140, 20)
_OBSTACLE_COLOR = (165, 145, 120)
_CLEARANCE_COLOR = (230, 40, 40)
_SUPPORT_COLOR = (250, 200, 30)
_HELD_COLOR = (230, 40, 40)
_TRUE_COLOR = (40, 40, 40)
_JOINT_COLORS = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
]


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def _dumps(obj: Any) -> str:
    return json.dumps(obj, indent=2, sort_keys=True, default=_json_default)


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


def blueprint() -> rrb.Blueprint:
    """The viewer layout a recording opens on."""
    force_views = [
        rrb.TimeSeriesView(
            origin=f"/plots/force_{a}",
            name=f"force {a} (N): estimated vs true",
        )
        for a in _AXES
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="/world", name="robot (forces and ellipsoid: 5 mm per N)"),
                rrb.Tabs(
                    rrb.TimeSeriesView(
                        origin=f"{RUNLOG}/status",
                        name=f"status ({legend()})",
                    ),
                    rrb.TimeSeriesView(origin=f"{RUNLOG}/active_bounds", name="active bounds"),
                    rrb.TimeSeriesView(
                        origin="/",
                        contents=[f"{RUNLOG}/residual", f"{RUNLOG}/estimate_held"],
                        name="estimate check: residual (x tau_lim), held",
                    ),
                    rrb.TimeSeriesView(origin=f"{RUNLOG}/solve_time_us", name="solve time (us)"),
                ),
                row_shares=[3, 1],
            ),
            rrb.Vertical(*force_views),
            rrb.Vertical(
                rrb.TimeSeriesView(
                    origin="/",
                    contents=[f"{RUNLOG}/tau_applied_nm", "/plots/tau_limit_nm"],
                    name="joint torques (Nm) and limits",
                ),
                rrb.TimeSeriesView(origin=f"{RUNLOG}/feae_h", name="FEAE H (-)"),
                rrb.TimeSeriesView(origin=f"{RUNLOG}/tau_w_norm", name="||W_tau g|| (Nm)"),
            ),
            column_shares=[3, 2, 2],
        ),
        rrb.TimePanel(timeline=SIM_TIME),
        collapse_panels=False,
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
    A killed process thus loses at most the last ``send_interval_s`` of wall time; 0 sends
    and flushes on every append. :meth:`flush` sends at once.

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
    ) -> None:
        if not send_interval_s >= 0.0:
            raise ValueError(f"send_interval_s must be >= 0, got {send_interval_s!r}")
        if max_batch_rows < 1:
            raise ValueError(f"max_batch_rows must be >= 1, got {max_batch_rows!r}")
        self.send_interval_s = float(send_interval_s)
        self.max_batch_rows = int(max_batch_rows)
        self._pending: tuple[RunLog, int, int] | None = None
        self.rows_appended = 0  # rows [0, rows_appended) of the run's log were handed over
        self._last_send = time.monotonic()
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
        feae = meta.get("feae") if isinstance(meta.get("feae"), dict) else {}
        delta = np.asarray(feae.get("delta", meta.get("feae_delta", (0.0, 0.0, 1.0))), dtype=float)
        self._delta = delta / np.linalg.norm(delta) if np.linalg.norm(delta) > 0 else None
        self._vis_dt = 1.0 / VIS_RATE_HZ
        self._vis_frame = 0
        self._last_vis_k: int | None = None
        self._closed = False
        self._col = _ColumnFactory()
        self._shown_before = False  # the last frame showed one
        self._marker_before = {"support_mode": False, "estimate_held": False}

        # an explicit id: rerun's default is one id per process, which would merge the
        # recordings of a `compare` run into one when opened together
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=str(uuid.uuid4()))
        self.path = create_exclusive(
            self.path, overwrite=overwrite, unique=unique, protected=protected
        )
        self._relay = FileRelay(self.path)
        self.rec.save(self._relay.sink_path, default_blueprint=blueprint())
        name = " / ".join(str(meta[k]) for k in ("task", "controller", "solver") if meta.get(k))
        if name:
            self.rec.send_recording_name(name)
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
    def _log_static(self, meta: dict[str, Any]) -> None:
        log = self.rec.log
        robot_info = {
            "tau_lim_nm": self._tau_lim,
            "w_tau": self._w_tau,
            "dq_max_rad_s": np.asarray(self.robot.params.dq_max_rad_s, dtype=float),
            "q_lower": np.where(np.isfinite(self.robot.q_lower), self.robot.q_lower, None),
            "q_upper": np.where(np.isfinite(self.robot.q_upper), self.robot.q_upper, None),
            "status_codes": STATUS_CODES,
        }
        doc = {"format": FORMAT, "meta": meta, "robot": robot_info, "columns": _column_spec()}
        log(META_PATH, rr.TextDocument(_dumps(doc), media_type="text/plain"), static=True)
        log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_geometry()
        log(
            f"{_body_path(self._model, self._model.body(self.robot.params.ee_frame).id)}/ee_axes",
            rr.TransformAxes3D(0.1),
            static=True,
        )
        self._log_series_styles()
        # colours and labels of the time-varying scene, once
        for name, color in (("true", _TRUE_COLOR), ("estimated", _EST_COLOR)):
            log(
                f"/world/forces/{name}",
                rr.Arrows3D.from_fields(colors=[color], labels=[f"{name} force"], radii=[0.006]),
                static=True,
            )
        log(
            "/world/force_ellipsoid",
            rr.Ellipsoids3D.from_fields(
                colors=[(90, 160, 230, 70)],
                fill_mode=rr.components.FillMode.TransparentFillMajorWireframe,
            ),
            static=True,
        )
        log(
            "/world/feae_direction",
            rr.Arrows3D.from_fields(colors=[(150, 60, 200)], labels=["FEAE delta"], radii=[0.004]),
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
            self.rec.log(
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
            self.rec.log(
                path,
                rr.Transform3D(translation=m.geom_pos[g], quaternion=_quat_xyzw(m.geom_quat[g])),
                arche,
                static=True,
            )
        self._posed_bodies = sorted({int(b) for b in m.geom_bodyid if b != 0} | {self._handle_body})
        self._posed_bodies.append(self._model.body(self.robot.params.ee_frame).id)
        self._posed_bodies = sorted(set(self._posed_bodies))

    def _log_series_styles(self) -> None:
        log = self.rec.log
        for a in _AXES:
            log(
                f"/plots/force_{a}",
                rr.SeriesLines(
                    names=[f"estimated f_{a}", f"true f_{a}"],
                    colors=[_EST_COLOR, _TRUE_COLOR],
                    widths=[1.5, 1.5],
                ),
                static=True,
            )
        joints = [f"joint {j + 1}" for j in range(self.robot.n_arm)]
        log(
            f"{RUNLOG}/tau_applied_nm",
            rr.SeriesLines(names=[f"tau {j}" for j in joints], colors=_JOINT_COLORS),
            static=True,
        )
        log(
            "/plots/tau_limit_nm",
            rr.SeriesLines(
                names=[f"+limit {j}" for j in joints] + [f"-limit {j}" for j in joints],
                colors=_JOINT_COLORS * 2,
                widths=[0.75] * (2 * self.robot.n_arm),
            ),
            static=True,
        )
        for name, width in ((n, w) for n, (w, _, _) in COLUMNS.items()):
            if name in ("tau_applied_nm",):
                continue
            unit = COLUMNS[name][1]
            names = [name] if width == 1 else [f"{name}[{i}]" for i in range(width)]
            if width == 3:
                names = [f"{name} {a}" for a in _AXES]
            log(
                f"{RUNLOG}/{name}",
                rr.SeriesLines(names=[f"{s} ({unit})" for s in names]),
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
        send = self.rec.send_columns
        for name, (width, _, _) in COLUMNS.items():
            send(
                f"{RUNLOG}/{name}",
                indexes=idx,
                columns=[col(_SCALARS, runlog.data[name][start:stop], width)],
            )
        f_est = runlog.data["f_est_world_n"][start:stop]
        f_true = runlog.data["f_true_world_n"][start:stop]
        for i, a in enumerate(_AXES):
            pair = np.stack([f_est[:, i], f_true[:, i]], axis=1)
            send(f"/plots/force_{a}", indexes=idx, columns=[col(_SCALARS, pair, 2)])
        ends = [0, m - 1] if m > 1 else [0]
        lim = np.tile(np.concatenate([self._tau_lim, -self._tau_lim]), (len(ends), 1))
        lim_idx = [
            rr.TimeColumn(SIM_TIME, duration=t_s[ends]),
            rr.TimeColumn(TICK, sequence=ticks[ends]),
        ]
        send("/plots/tau_limit_nm", indexes=lim_idx, columns=[col(_SCALARS, lim, lim.shape[1])])
        self._append_scene(runlog, start, stop)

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
        # the ellipsoid changes slowly and costs ~0.1 ms: every ELLIPSOID_EVERY-th frame
        ell_rows = (self._vis_frame + np.arange(rows.size)) % ELLIPSOID_EVERY == 0
        self._vis_frame += rows.size
        for k, r in enumerate(rows):
            d.qpos[:] = q[r]
            mujoco.mj_kinematics(m, d)
            pos[k] = d.xpos[bodies]
            quat[k] = d.xquat[bodies]
            handle[k] = d.xpos[self._handle_body]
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
        send, col = self.rec.send_columns, self._col
        for j, b in enumerate(bodies):
            send(
                _body_path(m, b),
                indexes=idx,
                columns=[
                    col("Transform3D:translation", pos[:, j]),
                    col("Transform3D:quaternion", quat[:, j]),
                ],
            )
        for name, column in (("true", "f_true_world_n"), ("estimated", "f_est_world_n")):
            f = runlog.data[column][start:stop][rows]
            if not np.any(np.isfinite(f)):
                continue
            vec = np.where(np.isfinite(f), f, 0.0) * FORCE_M_PER_N
            send(
                f"/world/forces/{name}",
                indexes=idx,
                columns=[col("Arrows3D:origins", handle), col("Arrows3D:vectors", vec)],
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
        if self._delta is not None:
            vec = np.tile(self._delta * FEAE_ARROW_M, (rows.size, 1))
            send(
                "/world/feae_direction",
                indexes=idx,
                columns=[col("Arrows3D:origins", handle), col("Arrows3D:vectors", vec)],
            )

    def _send_clearance(self, runlog: RunLog, rows: np.ndarray, idx, handle: np.ndarray) -> None:
        """The closest robot-obstacle pair as an arrow (robot to obstacle) where it is within
        the shown distance, and the support mode and the estimate check's hold as markers
        on the handle while they are on:
        rows without one clear the entity."""
        send, col = self.rec.send_columns, self._col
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
            self.rec.log(
                SUMMARY_PATH, rr.TextDocument(_dumps(doc), media_type="text/plain"), static=True
            )
            self._sync(self.rows_on_disk)
        self._close_sink()
        if self._relay.error is not None:  # e.g. the file's footer did not fit
            self._failed()
        self._closed = True

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if not self._closed:
            self.close(None, interrupted=exc_type is not None)


class _ArrowBatch:
    """A ready arrow array, as rerun's ComponentBatchLike protocol wants it."""

    __slots__ = ("array",)

    def __init__(self, array: pa.Array) -> None:
        self.array = array

    def as_arrow_array(self) -> pa.Array:
        return self.array


class _ColumnFactory:
    """Component columns straight from numpy arrays.

    rerun's archetype ``.columns()`` builders cost about 1 ms per call (validation and
    conversion in Python), which at 45 entities per batch would dominate a run. The
    descriptors and arrow types are taken once from those same builders, so what is sent
    is what they would send (a test checks this), at a fraction of the cost. The
    descriptors are the same for every recording: taken once per process.
    """

    _SPEC: dict[str, tuple[Any, pa.DataType]] | None = None

    def __init__(self) -> None:
        if _ColumnFactory._SPEC is None:
            _ColumnFactory._SPEC = self._spec()
        self.spec = _ColumnFactory._SPEC

    @staticmethod
    def _spec() -> dict[str, tuple[Any, pa.DataType]]:
        z3, q4 = np.zeros((1, 3)), np.array([[0.0, 0.0, 0.0, 1.0]])
        templates = [
            rr.Scalars.columns(scalars=np.zeros(1)),
            rr.Transform3D.columns(translation=z3, quaternion=q4),
            rr.Arrows3D.columns(origins=z3, vectors=z3),
            rr.Ellipsoids3D.columns(centers=z3, half_sizes=z3 + 1.0, quaternions=q4),
            rr.Points3D.columns(positions=z3),
        ]
        spec: dict[str, tuple[Any, pa.DataType]] = {}
        for cols in templates:
            for c in cols:
                d = c.component_descriptor()
                spec[str(d)] = (d, c.component_batch.as_arrow_array().type)
        return spec

    def __call__(
        self, key: str, values: np.ndarray, per_row: int = 1, lengths: np.ndarray | None = None
    ) -> rr.ComponentColumn:
        """Column ``key`` (e.g. "Scalars:scalars") with ``per_row`` instances per row, or
        ``lengths[i]`` instances in row i (0: the row clears the entity)."""
        descriptor, arrow_type = self.spec[key]
        if pa.types.is_fixed_size_list(arrow_type):
            flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
            arr = pa.FixedSizeListArray.from_arrays(
                pa.array(flat, type=arrow_type.value_type), type=arrow_type
            )
        else:
            flat = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
            arr = pa.array(flat, type=arrow_type)
        if lengths is not None:
            offsets = np.concatenate(([0], np.cumsum(lengths))).astype(np.int32)
        else:
            n_rows = len(arr) // per_row
            offsets = np.arange(0, n_rows * per_row + 1, per_row, dtype=np.int32)
        return rr.ComponentColumn(descriptor, _ArrowBatch(arr), offsets=offsets)


def _column_spec() -> dict[str, int]:
    return {name: width for name, (width, _, _) in COLUMNS.items()}


# ---- reading back ----------------------------------------------------------------------
@dataclass
class RecordingContents:
    """What :func:`read_recording_contents` found in a file."""

    runlog: RunLog
    summary: dict[str, Any] | None  # Recorder.close's summary; None if never closed
    interrupted: bool  # closed with interrupted=True, or never closed
    complete: bool  # close() was reached (a /run/summary document exists)
    robot: dict[str, Any]


def _check_header(path: Path) -> None:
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
    _check_header(path)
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
    check_columns(doc.get("columns", _column_spec()), path)
    check_meta(doc.get("meta"), path, "/run/meta")
    check_log_fits(ticks.num_rows, "rows in the recording")
    if TICK in ticks.column_names and ticks.num_rows:
        ticks = ticks.sort_by(TICK)
        tick = ticks.column(TICK).to_numpy()
    else:
        tick = np.zeros(0, dtype=np.int64)
    spec = doc.get("columns", _column_spec())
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
