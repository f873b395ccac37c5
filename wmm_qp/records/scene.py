"""What the 3-D view and the map draw: the robot posed at ``VIS_RATE_HZ``, its forces, the
force ellipsoid, the surroundings, the camera that frames them, the trails, the markers.

- ``/world/robot/...``: the robot's geoms (static, in their bodies' frames) and each
  body's pose per display frame; ``/world/obstacles/...``: the task's obstacles.
- ``/world/forces/{push,estimate,payload}``: arrows at ``FORCE_M_PER_N``, at least
  ``ARROW_MIN_DRAWN_M`` long (a 2 N push is drawn 10 cm and labelled with its value),
  drawn from ``ARROW_MIN_N`` on, at a point ``ANCHOR_ABOVE_M`` above the grip (clear of
  the arm). The push ends there (the hand pushes it), the estimate starts there (so its
  tip leaving the force ellipsoid, centred from the same point, means a joint beyond its
  limit), the payload hangs from beside it. Their labels are points of their own,
  ``/world/labels/...``, placed where they cover no arrow (:mod:`wmm_qp.records.labels`).
- ``/world/force_ellipsoid``: :func:`wmm_qp.control.feae.force_ellipsoid` (torque-limit
  scaled, centred on the gravity load) at the arrows' scale, a wireframe.
- ``/world/clearance/closest``: the closest robot-obstacle pair within reach, labelled
  with its distance ("collision" below zero); ``/world/saturated``, ``/world/support_mode``,
                     for c in ("support_mode", "estimate_held", "handle_watchdog")}  # fmt: skip
        marker_anchor = {c: np.full((n, 3), np.nan) for c in (*marker_on, "fault")}
        faults = np.nan_to_num(data["fault_injected"][ticks], nan=0.0).astype(int)
        texts["fault"] = [_fault_text(b) for b in faults]
- ``/world/trails/{base,handle}``: the paths so far (base green, on the floor; handle
  lavender: colours no force uses).
- ``/world/camera``: a pinhole camera posed by :class:`~wmm_qp.records.camera.SceneCamera`
  per display frame; the 3-D view tracks it, so the viewer and rendered screenshots follow
  the base alike.
- ``/map/...`` (tasks with obstacles): the same seen from above, in map coordinates (x, -y)
  (a 2-D view's y axis points down): a 1 m grid, the obstacles' outlines, the base's
  footprint, both trails and the closest pair.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wmm_qp.records.camera import SceneCamera, cross3
from wmm_qp.records.columns import ColumnFactory
from wmm_qp.records.labels import Item, Picture, place_labels
from wmm_qp.records.layout import CAMERA_PATH, MAP_PATH
from wmm_qp.records.mj_geometry import (
    SOLID,
    arm_joint_bodies,
    base_body,
    body_path,
    floor_z,
    footprint,
    geom_archetype,
    quat_xyzw,
    rotation_to_quat_xyzw,
)
from wmm_qp.records.rrd import SIM_TIME, TICK, rr
from wmm_qp.records.runlog import RunLog
from wmm_qp.records.series import (
    BASE_COLOR,
    CLEARANCE_COLOR,
    EST_COLOR,
    HANDLE_COLOR,
    LIMIT_COLOR,
    PAYLOAD_COLOR,
    PUSH_COLOR,
    SUPPORT_COLOR,
)

if TYPE_CHECKING:
    from wmm_qp.robot import RobotModel

VIS_RATE_HZ = 30.0
ELLIPSOID_EVERY = 3  # display frames per force-ellipsoid update (10 Hz)
FORCE_M_PER_N = 0.01  # arrows and ellipsoid: 10 N is drawn 10 cm long
ARROW_MIN_N = 1.5  # smaller forces are not drawn (the estimate's noise is about 1 N)
ARROW_MIN_DRAWN_M = 0.10  # shorter arrows are drawn this long; the label gives the value
PAYLOAD_BESIDE_M = 0.06  # the payload hangs this far beside the estimate (across the view)
# the forces are drawn from a point this far above the grip: drawn at the grip, a push
# along the handle's bar or the forearm ran inside the arm and was hidden by it
ANCHOR_ABOVE_M = np.array([0.0, 0.0, 0.12])
ARROW_RADIUS_M = 0.008
TRAIL_STEP_M = 0.01  # a trail gets a point where it moved this far from its last one
TRAIL_EVERY_S = 0.25  # and is logged at most this often (simulated time)
OBSTACLE_COLOR = (165, 145, 120)
HELD_COLOR = (230, 40, 40)
WATCHDOG_COLOR = (150, 30, 200)
FAULT_COLOR = (255, 110, 60)
GRID_COLOR = (70, 70, 70)
LABELS = "/world/labels"
ARROWS = ("push", "estimate", "payload")


def _fault_text(bits: int) -> str:
    """The label of the faults injected in a tick (``[faults]``' names), "" for none."""
    from wmm_qp.faults.injector import FAULT_BITS

    names = [name for name, bit in FAULT_BITS.items() if bits & bit]
    return f"fault injected: {', '.join(names)}" if names else ""


def arrow_length(f_n: np.ndarray) -> np.ndarray:
    """Drawn vectors of forces (n, 3): ``FORCE_M_PER_N`` m per N, at least
    ``ARROW_MIN_DRAWN_M`` long; zero under ``ARROW_MIN_N``."""
    f = np.where(np.isfinite(f_n), f_n, 0.0)
    norm = np.linalg.norm(f, axis=1, keepdims=True)
    length = np.maximum(norm * FORCE_M_PER_N, ARROW_MIN_DRAWN_M)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(norm >= ARROW_MIN_N, f / norm * length, 0.0)
    return v


def _arrows(data: dict, ticks, grip: np.ndarray, poses) -> tuple[dict, dict, dict]:
    """The push, estimate and payload arrows per display frame: their origins, drawn
    vectors and labels. The push ends at the grip, the estimate starts there, the payload
    hangs beside it, across the view."""
    f_true, f_pay = data["f_true_world_n"][ticks], data["f_payload_world_n"][ticks]
    f_push = f_true - np.nan_to_num(f_pay)
    mag = {"push": f_push, "estimate": data["f_est_world_n"][ticks], "payload": f_pay}
    v = {name: arrow_length(f) for name, f in mag.items()}
    origins = {"push": grip - v["push"], "estimate": grip.copy(), "payload": grip.copy()}
    for k, pose in enumerate(poses):
        if np.linalg.norm(v["payload"][k]) > 0:
            side = cross3(pose.rotation[:, 2], v["payload"][k])
            side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else (
                pose.rotation[:, 0])  # fmt: skip
            origins["payload"][k] = grip[k] + PAYLOAD_BESIDE_M * side
    texts = {
        name: [f"{name} {np.linalg.norm(np.nan_to_num(mag[name][k])):.1f} N"
               if np.linalg.norm(v[name][k]) > 0 else "" for k in range(len(grip))]
        for name in ARROWS
    }  # fmt: skip
    return origins, v, texts


def _clearance_texts(pair: np.ndarray, clearance: np.ndarray) -> list[str]:
    """The closest pair's label per frame: its distance ("collision" below zero), "" where
    no pair is within reach."""
    out = []
    for k in range(len(pair)):
        c = clearance[k]
        word = "collision" if np.isfinite(c) and c < 0 else "clearance"
        text = f"{word} {100 * c:.1f} cm" if np.isfinite(c) else word
        out.append(text if np.isfinite(pair[k]).all() else "")
    return out


class Scene:
    """The 3-D scene and the map of one recording: ``log_static(meta)`` once, then
    ``append(runlog, start, stop)`` per batch (every stream of ``out`` gets the same)."""

    def __init__(self, out, robot: RobotModel, meta: dict[str, Any], aspect: float) -> None:
        import mujoco

        self.out, self.col = out, ColumnFactory()
        self.robot = robot
        self.model = robot.mj_model
        self.data = mujoco.MjData(self.model)  # private: never touches the loop's state
        m = self.model
        self.handle_body = m.body(robot.params.handle_body).id
        self.ee_body = m.body(robot.params.ee_frame).id
        self.base_body = base_body(m)
        self.arm_bodies = arm_joint_bodies(m, robot.n_arm)
        self.floor_z = floor_z(m)
        self.footprint = footprint(m, self.base_body)
        self.has_map = bool(meta.get("obstacles"))
        self.camera = SceneCamera(meta.get("obstacles"), aspect=aspect)
        self.posed = sorted({int(b) for b in m.geom_bodyid if b != 0}
                            | {self.handle_body, self.ee_body})  # fmt: skip
        self.trails: dict[str, list[np.ndarray]] = {"base": [], "handle": []}
        self._trail_t: float | None = None
        self._trail_moved = False
        self._vis_dt = 1.0 / VIS_RATE_HZ
        self._vis_frame = 0
        self._last_vis_k: float | None = None
        self._before: dict[str, bool] = {}  # an entity drawn in the last frame (to clear)

    # ---- static ----------------------------------------------------------------------
    def log_static(self, meta: dict[str, Any]) -> None:
        log = self.out.log
        log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_geometry()
        log(f"{body_path(self.model, self.ee_body)}/ee_axes", rr.TransformAxes3D(0.1),
            static=True)  # fmt: skip
        for name, color in zip(ARROWS, (PUSH_COLOR, EST_COLOR, PAYLOAD_COLOR), strict=True):
            log(
                f"/world/forces/{name}",
                rr.Arrows3D.from_fields(colors=[color], radii=[ARROW_RADIUS_M]),
                static=True,
            )
            log(f"{LABELS}/{name}", rr.Points3D.from_fields(colors=[color], radii=[0.002]),
                static=True)  # fmt: skip
        log("/world/force_ellipsoid", rr.Ellipsoids3D.from_fields(
            colors=[(90, 160, 230, 80)], fill_mode=rr.components.FillMode.MajorWireframe),
            static=True)  # fmt: skip
        for name, color in (("base", BASE_COLOR), ("handle", HANDLE_COLOR)):
            log(f"/world/trails/{name}", rr.LineStrips3D.from_fields(colors=[color],
                radii=[0.006]), static=True)  # fmt: skip
        log("/world/saturated", rr.Points3D.from_fields(colors=[LIMIT_COLOR], radii=[0.05]),
            static=True)  # fmt: skip
        self._log_obstacles(meta.get("obstacles") or [])
        log(
            "/world/clearance/closest",
            rr.Arrows3D.from_fields(colors=[CLEARANCE_COLOR], radii=[0.004]),
            static=True,
        )
        log(f"{LABELS}/clearance", rr.Points3D.from_fields(colors=[CLEARANCE_COLOR],
            radii=[0.002]), static=True)  # fmt: skip
        for entity, color, text in (
            ("support_mode", SUPPORT_COLOR, "support mode"),
            ("estimate_held", HELD_COLOR, "estimate check: held"),
            ("handle_watchdog", WATCHDOG_COLOR, "watchdog: held (handle sank)"),
        ):
            log(f"/world/{entity}", rr.Points3D.from_fields(colors=[color], radii=[0.035]),
                static=True)  # fmt: skip
            log(f"{LABELS}/{entity}", rr.Points3D.from_fields(colors=[color], radii=[0.002],
                labels=[text]), static=True)  # fmt: skip
        # the camera the 3-D view tracks; its frustum is not drawn (a view of another
        # shape than the camera's showed its outline)
        log(CAMERA_PATH, rr.Pinhole(fov_y=self.camera.fov_y_rad, aspect_ratio=self.camera.aspect,
            camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.01,
            color=(0, 0, 0, 0), line_width=0.0), static=True)  # fmt: skip
        if self.has_map:
            self._log_map_static()

    def _log_obstacles(self, obstacles: list[dict[str, Any]]) -> None:
        for ob in obstacles:
            size = ob["size_m"]
            if ob["shape"] == "box":
                shape = rr.Boxes3D(half_sizes=[size], colors=[OBSTACLE_COLOR], fill_mode=SOLID)
            elif ob["shape"] == "cylinder":
                shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]],
                                       colors=[OBSTACLE_COLOR], fill_mode=SOLID)  # fmt: skip
            else:  # a plane: a patch of it, seen from its free side
                shape = rr.Boxes3D(half_sizes=[(1.5, 1.5, 0.002)], centers=[(0, 0, -0.002)],
                                   colors=[OBSTACLE_COLOR], fill_mode=SOLID)  # fmt: skip
            self.out.log(
                f"/world/obstacles/{ob['name']}",
                rr.Transform3D(translation=ob["pos_m"], quaternion=quat_xyzw(ob["quat_wxyz"])),
                shape,
                static=True,
            )

    def _log_geometry(self) -> None:
        m = self.model
        used = set()
        for g in range(m.ngeom):
            arche = geom_archetype(m, g)
            if arche is None:
                continue
            b = int(m.geom_bodyid[g])
            name = m.geom(g).name or f"geom_{g}"
            path = f"{body_path(m, b)}/{name}"
            if path in used:
                path = f"{path}_{g}"
            used.add(path)
            self.out.log(path, rr.Transform3D(translation=m.geom_pos[g],
                         quaternion=quat_xyzw(m.geom_quat[g])), arche, static=True)  # fmt: skip

    def _log_map_static(self) -> None:
        """The map's grid (1 m, over the obstacles' extent and the start), the obstacles'
        outlines and the footprint (posed per frame), in map coordinates (x, -y)."""
        log = self.out.log
        outlines = self.camera.surroundings.outlines_xy()
        pts = np.vstack([o for _, o in outlines] + [np.zeros((1, 2))])
        lo, hi = np.floor(pts.min(axis=0)) - 3.0, np.ceil(pts.max(axis=0)) + 3.0
        lines = [[(x, -lo[1]), (x, -hi[1])] for x in np.arange(lo[0], hi[0] + 1)]
        lines += [[(lo[0], -y), (hi[0], -y)] for y in np.arange(lo[1], hi[1] + 1)]
        log(f"{MAP_PATH}/grid", rr.LineStrips2D(lines, colors=[GRID_COLOR], radii=[0.006],
            draw_order=0.0), static=True)  # fmt: skip
        for name, xy in outlines:
            log(f"{MAP_PATH}/obstacles/{name}", rr.LineStrips2D([xy * (1, -1)],
                colors=[OBSTACLE_COLOR], radii=[0.03], labels=[name], draw_order=2.0),
                static=True)  # fmt: skip
        log(f"{MAP_PATH}/base/footprint", rr.LineStrips2D([self.footprint * (1, -1)],
            colors=[BASE_COLOR], radii=[0.015], draw_order=5.0), static=True)  # fmt: skip
        log(f"{MAP_PATH}/base/front", rr.Arrows2D(origins=[(0.0, 0.0)],
            vectors=[(0.3, 0.0)], colors=[BASE_COLOR], radii=[0.012], draw_order=5.0),
            static=True)  # fmt: skip
        for name, color in (("base", BASE_COLOR), ("handle", HANDLE_COLOR)):
            log(f"{MAP_PATH}/trails/{name}", rr.LineStrips2D.from_fields(colors=[color],
                radii=[0.012], draw_order=3.0), static=True)  # fmt: skip
        log(f"{MAP_PATH}/closest", rr.Arrows2D.from_fields(colors=[CLEARANCE_COLOR],
            radii=[0.012], draw_order=6.0), static=True)  # fmt: skip
        log(f"{MAP_PATH}/handle", rr.Points2D.from_fields(colors=[HANDLE_COLOR], radii=[0.03],
            draw_order=6.0), static=True)  # fmt: skip

    # ---- per batch -----------------------------------------------------------------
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

    def append(self, runlog: RunLog, start: int, stop: int) -> None:
        t_all = runlog.data["t_s"][start:stop]
        q_all = runlog.data["q"][start:stop]
        rows = self._vis_rows(t_all, q_all)
        if rows.size == 0:
            return
        frames = self._kinematics(q_all[rows])
        t_s = t_all[rows]
        ticks = start + rows
        idx = [rr.TimeColumn(SIM_TIME, duration=t_s),
               rr.TimeColumn(TICK, sequence=ticks.astype(np.int64))]  # fmt: skip
        send, col = self.out.send_columns, self.col
        for j, b in enumerate(self.posed):
            send(body_path(self.model, b), indexes=idx, columns=[
                col("Transform3D:translation", frames["pos"][:, j]),
                col("Transform3D:quaternion", frames["quat"][:, j])])  # fmt: skip
        poses = [self.camera.place(t, tgt, pts) for t, tgt, pts in
                 zip(t_s, frames["target"], frames["points"], strict=True)]  # fmt: skip
        send(CAMERA_PATH, indexes=idx, columns=[
            col("Transform3D:translation", np.array([p.eye_m for p in poses])),
            col("Transform3D:quaternion",
                np.array([rotation_to_quat_xyzw(p.rotation) for p in poses]))])  # fmt: skip
        self._send_forces(runlog, ticks, idx, frames, poses)
        self._send_ellipsoid(ticks, t_s, frames, q_all[rows])
        self._send_saturation(runlog, ticks, idx, frames["joints"])
        self._send_trails(t_s, ticks, frames["base"], frames["handle"])
        if self.has_map:
            self._send_map(runlog, ticks, idx, frames)

    def _kinematics(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Per display frame: body poses, the handle, the base, the arm's joints, the
        camera's target and the robot's points it keeps in view."""
        import mujoco

        m, d = self.model, self.data
        n, nb = len(q), len(self.posed)
        out = {"pos": np.empty((n, nb, 3)), "quat": np.empty((n, nb, 4)),
               "handle": np.empty((n, 3)), "base": np.empty((n, 3)), "yaw": np.empty(n),
               "joints": np.empty((n, len(self.arm_bodies), 3)), "target": np.empty((n, 3)),
               "points": np.empty((n, 7, 3))}  # fmt: skip
        corners = np.column_stack([self.footprint[:4], np.zeros(4)])
        for k in range(n):
            d.qpos[:] = q[k]
            mujoco.mj_kinematics(m, d)
            out["pos"][k] = d.xpos[self.posed]
            out["quat"][k] = d.xquat[self.posed]
            handle, base = d.xpos[self.handle_body], d.xpos[self.base_body]
            R = d.xmat[self.base_body].reshape(3, 3)
            out["handle"][k], out["base"][k] = handle, base
            out["yaw"][k] = np.arctan2(R[1, 0], R[0, 0])
            out["joints"][k] = d.xpos[self.arm_bodies]
            feet = base + corners @ R.T
            feet[:, 2] = self.floor_z + 0.1
            elbow = d.xpos[self.arm_bodies[len(self.arm_bodies) // 2]]
            out["points"][k] = np.vstack([base, handle, elbow, feet])
            mid = 0.5 * (handle + base)
            mid[2] = 0.5 * (handle[2] + self.floor_z) + 0.1
            out["target"][k] = mid
        out["quat"] = quat_xyzw(out["quat"])
        return out

    def _send_forces(self, runlog: RunLog, ticks, idx, frames, poses) -> None:
        """The three force arrows and the closest pair, with their labels placed apart."""
        data = runlog.data
        origins, v, texts = _arrows(data, ticks, frames["handle"] + ANCHOR_ABOVE_M, poses)
        pair = data["closest_pair_m"][ticks]
        texts["clearance"] = _clearance_texts(pair, data["clearance_m"][ticks])
        marker_on = {c: np.nan_to_num(data[c][ticks], nan=0.0) > 0.5
                     for c in ("support_mode", "estimate_held", "handle_watchdog")}  # fmt: skip
        faults = np.nan_to_num(data["fault_injected"][ticks], nan=0.0).astype(int)
        texts["fault"] = [_fault_text(b) for b in faults]
        shown = {name: np.linalg.norm(v[name], axis=1) > 0 for name in ARROWS}
        shown["clearance"] = np.isfinite(pair).all(axis=1)
        shown.update(marker_on, fault=faults > 0)
        at = {name: origins[name] for name in ARROWS} | {"clearance": pair[:, :3]}
        at |= dict.fromkeys(marker_on, frames["handle"]) | {"fault": frames["base"]}
        to = {name: origins[name] + v[name] for name in ARROWS} | {"clearance": pair[:, 3:]}
        anchors = self._label_anchors(poses, shown, at, to, texts)
        for name in ARROWS:
            on = shown[name].astype(int)
            fields = [("Arrows3D:origins", origins[name]), ("Arrows3D:vectors", v[name])]
            self._send_shown(f"/world/forces/{name}", idx, on, fields)
            self._send_labels(name, idx, on, anchors[name], texts[name])
        on = shown["clearance"].astype(int)
        fields = [
            ("Arrows3D:origins", pair[:, :3]),
            ("Arrows3D:vectors", pair[:, 3:] - pair[:, :3]),
        ]
        self._send_shown("/world/clearance/closest", idx, on, fields)
        self._send_labels("clearance", idx, on, anchors["clearance"], texts["clearance"])
        for c in marker_on:
            on = shown[c].astype(int)
            self._send_shown(f"/world/{c}", idx, on, [("Points3D:positions", frames["handle"])])
            self._send_shown(f"{LABELS}/{c}", idx, on, [("Points3D:positions", anchors[c])])
        on = shown["fault"].astype(int)
        self._send_shown("/world/fault", idx, on, [("Points3D:positions", frames["base"])])
        self._send_labels("fault", idx, on, anchors["fault"], texts["fault"])

    def _label_anchors(self, poses, shown: dict, at: dict, to: dict, texts: dict) -> dict:
        """Per display frame, where each shown item's label goes (NaN where not shown):
        placed apart as the frame's camera sees them (an arrow or a segment from ``at`` to
        ``to``, a marker at ``at``; a marker's text is its name)."""
        n = len(poses)
        anchors = {key: np.full((n, 3), np.nan) for key in shown}
        for k in range(n):
            keys = [key for key in shown if shown[key][k]]
            items = [Item(at[key][k], to[key][k] if key in to else None,
                          texts[key][k] if key in texts else key) for key in keys]  # fmt: skip
            picture = Picture(poses[k], self.camera.fov_y_rad)
            for key, where in zip(keys, place_labels(picture, items), strict=True):
                anchors[key][k] = where
        return anchors

    def _send_shown(self, entity: str, idx, shown: np.ndarray, fields) -> None:
        """Per display frame one instance where ``shown``, none (cleared) elsewhere; not
        sent at all while it stays hidden."""
        if not shown.any() and not self._before.get(entity, False):
            return
        mask = shown > 0
        self.out.send_columns(entity, indexes=idx, columns=[
            self.col(key, values[mask], lengths=shown) for key, values in fields])  # fmt: skip
        self._before[entity] = bool(mask[-1])

    def _send_labels(self, name: str, idx, shown, anchors, texts) -> None:
        entity = f"{LABELS}/{name}"
        if not shown.any() and not self._before.get(entity, False):
            return
        mask = shown > 0
        self.out.send_columns(
            entity,
            indexes=idx,
            columns=[
                self.col("Points3D:positions", anchors[mask], lengths=shown),
                self.col("Points3D:labels", np.array(texts, dtype=object)[mask], lengths=shown),
            ],
        )
        self._before[entity] = bool(mask[-1])

    def _send_ellipsoid(self, ticks, t_s, frames, q: np.ndarray) -> None:
        """The force ellipsoid, every ELLIPSOID_EVERY-th display frame (it changes slowly
        and costs ~0.1 ms)."""
        from wmm_qp.control.feae import force_ellipsoid

        n = len(ticks)
        rows = np.flatnonzero((self._vis_frame + np.arange(n)) % ELLIPSOID_EVERY == 0)
        self._vis_frame += n
        if rows.size == 0:
            return
        center, half, quat = np.empty((rows.size, 3)), np.empty((rows.size, 3)), np.empty(
            (rows.size, 4))  # fmt: skip
        for i, r in enumerate(rows):
            # drawn for the external force f_ext = -f_e: centre +G_q, same axes
            ell = force_ellipsoid(self.robot, q[r])
            axes = ell.axes_world.copy()
            if np.linalg.det(axes) < 0.0:
                axes[:, 0] = -axes[:, 0]
            center[i] = frames["handle"][r] + ANCHOR_ABOVE_M - ell.center_n * FORCE_M_PER_N
            half[i] = ell.radii_n * FORCE_M_PER_N
            quat[i] = rotation_to_quat_xyzw(axes)
        idx = [rr.TimeColumn(SIM_TIME, duration=t_s[rows]),
               rr.TimeColumn(TICK, sequence=ticks[rows].astype(np.int64))]  # fmt: skip
        self.out.send_columns("/world/force_ellipsoid", indexes=idx, columns=[
            self.col("Ellipsoids3D:centers", center), self.col("Ellipsoids3D:half_sizes", half),
            self.col("Ellipsoids3D:quaternions", quat)])  # fmt: skip

    def _send_saturation(self, runlog: RunLog, ticks, idx, joint_pos: np.ndarray) -> None:
        """A red marker on each joint at its torque limit (every frame: none clears it)."""
        sat = np.nan_to_num(runlog.data["saturated"][ticks]) > 0.5
        if not sat.any() and not self._before.get("/world/saturated", False):
            return
        self.out.send_columns(
            "/world/saturated",
            indexes=idx,
            columns=[self.col("Points3D:positions", joint_pos[sat], lengths=sat.sum(axis=1))],
        )
        self._before["/world/saturated"] = bool(sat[-1].any())

    def _send_trails(self, t_s: np.ndarray, ticks, base: np.ndarray, handle: np.ndarray) -> None:
        """The base's (on the floor) and the handle's paths so far: a point where either
        moved ``TRAIL_STEP_M``, the strips logged at most every ``TRAIL_EVERY_S`` of
        simulated time (whatever the batches' length), in 3-D and on the map."""
        floor = base * (1.0, 1.0, 0.0) + (0.0, 0.0, self.floor_z + 0.01)
        for k in range(len(t_s)):
            moved = False
            for name, p in (("base", floor[k]), ("handle", handle[k])):
                trail = self.trails[name]
                if not trail or np.linalg.norm(p - trail[-1]) >= TRAIL_STEP_M:
                    trail.append(p.copy())
                    moved = True
            self._trail_moved |= moved
            due = self._trail_t is None or t_s[k] - self._trail_t >= TRAIL_EVERY_S
            if not (self._trail_moved and due) or len(self.trails["base"]) < 2:
                continue
            for rec in self.out.streams:
                rec.set_time(SIM_TIME, duration=float(t_s[k]))
                rec.set_time(TICK, sequence=int(ticks[k]))
            for name, trail in self.trails.items():
                strip = np.asarray(trail)
                self.out.log(f"/world/trails/{name}", rr.LineStrips3D.from_fields(strips=[strip]))
                if self.has_map:
                    self.out.log(
                        f"{MAP_PATH}/trails/{name}",
                        rr.LineStrips2D.from_fields(strips=[strip[:, :2] * (1, -1)]),
                    )
            for rec in self.out.streams:
                rec.reset_time()
            self._trail_t, self._trail_moved = float(t_s[k]), False

    def _send_map(self, runlog: RunLog, ticks, idx, frames) -> None:
        """The base's pose, the handle and the closest pair on the map (x, -y)."""
        base, yaw = frames["base"], frames["yaw"]
        half = -0.5 * yaw  # the map mirrors y: a turn by yaw is one by -yaw there
        quat = np.column_stack([np.zeros((len(yaw), 2)), np.sin(half), np.cos(half)])
        send, col = self.out.send_columns, self.col
        send(f"{MAP_PATH}/base", indexes=idx, columns=[
            col("Transform3D:translation", np.column_stack([base[:, 0], -base[:, 1],
                                                            np.zeros(len(yaw))])),
            col("Transform3D:quaternion", quat)])  # fmt: skip
        send(
            f"{MAP_PATH}/handle",
            indexes=idx,
            columns=[col("Points2D:positions", frames["handle"][:, :2] * (1, -1))],
        )
        pair = runlog.data["closest_pair_m"][ticks]
        shown = np.isfinite(pair).all(axis=1).astype(int)
        flip = np.array([1.0, -1.0])
        self._send_shown(
            f"{MAP_PATH}/closest",
            idx,
            shown,
            [
                ("Arrows2D:origins", pair[:, :2] * flip),
                ("Arrows2D:vectors", (pair[:, 3:5] - pair[:, :2]) * flip),
            ],
        )
