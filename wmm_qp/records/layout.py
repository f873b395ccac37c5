"""The viewer layout a recording opens on, built in code (:class:`Layout`).

Left: the robot in 3-D (the camera of :mod:`wmm_qp.records.camera`, logged as the pinhole
``CAMERA_PATH`` that the view tracks: it follows the base and never looks through an
obstacle), beside it a top-down map for a task with surroundings, and under them the
run's summary, status, the controller's step time, active bounds and estimate check.
Middle: the force per axis and the estimate's error. Right: the motion (the clearance
with its safety distance first where there are obstacles, the handle's height and speed,
the paths, the support mode), the joints (torque ratios, ranges, wheels, torques) and
FEAE. Every plot spans the whole run.

A run's file gets this layout twice: when it opens (axes scaled by the viewer while the
data arrive, for a live viewer) and at its close with each plot's axis and legend corner
from its data (:mod:`wmm_qp.records.plot_frames`: a minimum span, no legend over a line),
the map's bounds from the paths, and each tab group's telling view in front (the
clearance where there are obstacles, the support mode where it held the handle).
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field

import numpy as np

from wmm_qp.records.plot_frames import Frame, frame
from wmm_qp.records.rrd import RUNLOG, SIM_TIME, SUMMARY_TABLE_PATH, rrb
from wmm_qp.records.series import AXES, SOLVE_WINDOW_S, Envelope, Style
from wmm_qp.status import STATUSES
from wmm_qp.status import legend as status_legend

CAMERA_PATH = "/world/camera"
MAP_PATH = "/map"
# the views' sizes (px) in the default layout on a 1920 x 1080 window (rerun 0.41)
SCENE_PX = {False: (960.0, 578.0), True: (576.0, 578.0)}  # the 3-D view: without / with map
FORCE_PX = (430.0, 230.0)  # a force plot's data area
TAB_PX = (430.0, 330.0)  # a plot in the right column's tab groups
FEAE_PX = (430.0, 210.0)
RUN_PX = (940.0, 350.0)  # a plot in the run's tabs (bottom left)
MAP_MARGIN_M = 0.4
MAP_REACH_M = 1.5  # the obstacles' parts this near the paths are on the map


@dataclass(frozen=True)
class Plot:
    """A time-series view: its title, the entities it shows, the legend's names (empty:
    no legend), and how its axis is framed."""

    name: str
    entities: tuple[str, ...]
    legend: tuple[str, ...] = ()
    px: tuple[float, float] = TAB_PX
    min_span: float = 0.0
    fixed: tuple[float, float] | None = None
    top_quantile: float | None = None


@dataclass
class Layout:
    """The layout of one run: ``Layout(meta, styles, force_scale_text)``; ``blueprint()``
    gives it as rerun's blueprint, framed once :meth:`frame_plots` has the data."""

    meta: dict
    styles: dict[str, Style]
    scene_name: str
    runlog_names: dict[str, tuple[str, ...]] = field(default_factory=dict)
    frames: dict[str, Frame] = field(default_factory=dict)
    map_bounds: tuple[tuple[float, float], tuple[float, float]] | None = None
    front: dict[str, str] = field(default_factory=dict)  # tab group -> the view in front

    @property
    def obstacles(self) -> bool:
        return bool(self.meta.get("obstacles"))

    @property
    def scene_aspect(self) -> float:
        """The 3-D view's width over its height (the camera frames for it)."""
        w, h = SCENE_PX[self.obstacles]
        return w / h

    def _names(self, entity: str) -> tuple[str, ...]:
        if entity in self.styles:
            return self.styles[entity].names
        return self.runlog_names.get(entity, ())

    def plots(self) -> dict[str, Plot]:
        """Every plot of the layout, by key."""
        dt_ms = 1e3 * float(self.meta.get("control_dt_s") or 0.01)
        p: dict[str, Plot] = {}
        for a in AXES:
            e = f"/plots/force_{a}"
            p[e] = Plot(f"force {a} (N)", (e,), self._names(e), FORCE_PX, min_span=5.0)
        p["err"] = Plot("|estimate - true| (N)", ("/plots/force_error_n",), (), FORCE_PX,
                        min_span=2.0)  # fmt: skip
        if self.obstacles:
            e = "/plots/clearance"
            p["clearance"] = Plot("clearance (m; no line: none within 1 m / 0.1 m)", (e,),
                                  self._names(e), min_span=0.2)  # fmt: skip
        e = "/plots/handle_z_m"
        p["height"] = Plot("handle height vs reference (m)", (e,), self._names(e), min_span=0.02)
        e = "/plots/velocity"
        p["speed"] = Plot("handle speed vs F/B_d (m/s)", (e,), self._names(e), min_span=0.04)
        e = "/plots/trail_xy"
        p["paths"] = Plot("base and handle x, y (m)", (e,), self._names(e), min_span=0.5)
        if self.meta.get("support_mode"):
            e = "/plots/support_mode"
            p["support"] = Plot("support mode (holds the handle after a stumble)", (e,),
                                self._names(e), fixed=(0.0, 1.0))  # fmt: skip
        tr, jr = "/plots/torque_ratio", "/plots/joint_range"
        p["torque"] = Plot("|tau| / tau_lim (1 = saturated)", (f"{tr}/joints", f"{tr}/limit"),
                           self._names(f"{tr}/joints") + ("limit",),
                           fixed=(0.0, 1.05))  # fmt: skip
        p["range"] = Plot("joint position in its range (0..1)", (f"{jr}/joints", f"{jr}/limit"),
                          self._names(f"{jr}/joints") + ("lower", "upper"),
                          fixed=(0.0, 1.0))  # fmt: skip
        e = "/plots/wheel_speed"
        p["wheels"] = Plot("wheel speed command (rad/s)", (e,), self._names(e), min_span=0.5)
        e = f"{RUNLOG}/tau_applied_nm"
        p["tau"] = Plot("joint torques (Nm)", (e,), self._names(e), min_span=2.0)
        p["h"] = Plot("FEAE H (x 1e-2)", ("/plots/feae_h_x100",), (), FEAE_PX,
                      min_span=0.2)  # fmt: skip
        p["w"] = Plot("||W_tau g|| (Nm)", (f"{RUNLOG}/tau_w_norm",), (), FEAE_PX,
                      min_span=1.0)  # fmt: skip
        # every code drawn whole, the newest (the watchdog's, the safety stop's) too
        top = float(max(s.code for s in STATUSES)) + 0.5
        p["status"] = Plot(f"status ({status_legend()})", (f"{RUNLOG}/status",), (), RUN_PX,
                           fixed=(0.0, top))  # fmt: skip
        e = "/plots/solve_time_ms"
        title = f"controller step time, rolling {SOLVE_WINDOW_S:g} s median and max (ms)"
        p["solve"] = Plot(title, (e,),
                          self._names(e), RUN_PX, min_span=1.2 * dt_ms,
                          top_quantile=0.99)  # fmt: skip
        e = f"{RUNLOG}/active_bounds"
        p["bounds"] = Plot("active bounds", (e,), self._names(e), RUN_PX, min_span=4.0)
        res, held = f"{RUNLOG}/residual", f"{RUNLOG}/estimate_held"
        dog, sink = f"{RUNLOG}/handle_watchdog", f"{RUNLOG}/handle_sink_m"
        names = self._names(res) + self._names(held) + self._names(dog) + self._names(sink)
        p["check"] = Plot("estimate check: residual (x tau_lim), held; watchdog: held, sink (m)",
                          (res, held, dog, sink), names, RUN_PX, fixed=(0.0, 1.0))  # fmt: skip
        return p

    def frame_plots(self, envelopes: dict[str, Envelope], t_end_s: float) -> None:
        """Each plot's axis and legend corner from its entities' envelopes."""
        for key, plot in self.plots().items():
            envs = [envelopes[e] for e in plot.entities if e in envelopes]
            if not envs:
                continue
            t = envs[0].bins()[0]
            lo = np.hstack([e.lo for e in envs])
            hi = np.hstack([e.hi for e in envs])
            got = frame(t, lo, hi, t_end_s, names=list(plot.legend), plot_px=plot.px,
                        min_span=plot.min_span, fixed=plot.fixed,
                        top_quantile=plot.top_quantile)  # fmt: skip
            if got is not None:
                self.frames[key] = got

    def frame_map(self, paths_xy: list[np.ndarray], outlines: list[np.ndarray]) -> None:
        """The map's bounds: the paths, and the obstacles' parts within ``MAP_REACH_M``
        of them, with a margin (in map coordinates: y flipped)."""
        pts = np.vstack([p for p in paths_xy if len(p)] or [np.zeros((1, 2))])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        near = [o for o in outlines if len(o)]
        if near:
            ob = np.clip(np.vstack(near), lo - MAP_REACH_M, hi + MAP_REACH_M)
            lo, hi = np.minimum(lo, ob.min(axis=0)), np.maximum(hi, ob.max(axis=0))
        lo, hi = lo - MAP_MARGIN_M, hi + MAP_MARGIN_M
        self.map_bounds = ((float(lo[0]), float(hi[0])), (float(-hi[1]), float(-lo[1])))

    # ---- the blueprint ------------------------------------------------------------
    def _view(self, key: str, plot: Plot, origin: str | None = None) -> rrb.TimeSeriesView:
        fr = self.frames.get(key)
        y_range = fr.y_range if fr is not None else plot.fixed
        corner = getattr(rrb.components.Corner2D, fr.corner if fr else "LeftTop")
        b = rrb.TimeRangeBoundary
        inf = b.infinite()
        # the view's own range (linking to the global one would replace it with a window
        # of the run); a legend right of the run's end extends it
        end = b.absolute(seconds=fr.t_axis_end_s) if fr and fr.t_axis_end_s else inf
        start = b.absolute(seconds=0.0) if fr and fr.t_axis_end_s else inf
        axis_x = rrb.TimeAxis(view_range=rrb.TimeRange(start=start, end=end))
        contents = list(plot.entities) if origin is None else "$origin/**"
        return rrb.TimeSeriesView(
            origin=origin or "/",
            contents=contents,
            name=plot.name,
            time_ranges=rrb.VisibleTimeRange(SIM_TIME, start=inf, end=inf),
            axis_x=axis_x,
            axis_y=rrb.ScalarAxis(range=y_range) if y_range is not None else None,
            plot_legend=rrb.PlotLegend(corner, visible=bool(plot.legend)),
        )

    def _tabs(self, group: str, keys: list[str], plots: dict[str, Plot]) -> rrb.Tabs:
        keys = [k for k in keys if k in plots]
        views = [self._view(k, plots[k]) for k in keys]
        front = self.front.get(group)
        active = keys.index(front) if front in keys else 0
        return rrb.Tabs(*views, active_tab=active, name=group)

    def blueprint(self) -> rrb.Blueprint:
        plots = self.plots()
        scene = rrb.Spatial3DView(
            origin="/world",
            name=self.scene_name,
            eye_controls=rrb.EyeControls3D(tracking_entity=CAMERA_PATH),
        )
        top: rrb.Container | rrb.Spatial3DView = scene
        if self.obstacles:
            bounds = self.map_bounds
            vb = rrb.VisualBounds2D(x_range=bounds[0], y_range=bounds[1]) if bounds else None
            the_map = rrb.Spatial2DView(origin=MAP_PATH, name="map (top view; grid 1 m)",
                                        visual_bounds=vb)  # fmt: skip
            top = rrb.Horizontal(scene, the_map, column_shares=[3, 2])
        summary = rrb.TextDocumentView(origin=SUMMARY_TABLE_PATH, name="summary")
        keys = ["summary", "status", "solve", "bounds", "check"]
        run_views = [self._view(k, plots[k]) for k in keys[1:]]
        front = self.front.get("run")
        run = rrb.Tabs(summary, *run_views, active_tab=keys.index(front) if front in keys else 0,
                       name="run")  # fmt: skip
        forces = [self._view(k, plots[k]) for k in ("/plots/force_x", "/plots/force_y",
                                                    "/plots/force_z", "err")]  # fmt: skip
        motion = self._tabs("motion", ["clearance", "height", "speed", "paths", "support"], plots)
        joints = self._tabs("joints", ["torque", "range", "wheels", "tau"], plots)
        feae = self._tabs("FEAE", ["h", "w"], plots)
        root = rrb.Horizontal(
            rrb.Vertical(top, run, row_shares=[3, 2]),
            rrb.Vertical(*forces, row_shares=[3, 3, 3, 2]),
            rrb.Vertical(motion, joints, feae, row_shares=[3, 3, 2]),
            column_shares=[6, 3, 3],  # the summary's three pairs of columns fit in 960 px
        )
        _stable_ids(root, "wmm_qp")
        return rrb.Blueprint(
            root,
            rrb.BlueprintPanel(state="collapsed"),
            rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(timeline=SIM_TIME, state="collapsed"),
        )


def _stable_ids(node, path: str) -> None:
    """The same id for the same view in every blueprint of a run (rerun draws new ones):
    the final layout replaces the first in place, and a view found by its id (a
    screenshot of one view) stays found."""
    node.id = uuid.uuid5(uuid.NAMESPACE_URL, path)
    for i, child in enumerate(getattr(node, "contents", None) or ()):
        if hasattr(child, "id"):
            _stable_ids(child, f"{path}/{i}:{getattr(child, 'name', '')}")
