"""``wmm-qp live TASK.toml``: the task's run in real time in MuJoCo's interactive viewer,
where a person pushes the cane: double-click the handle to select it, then Ctrl + right
mouse drag pulls it (MuJoCo's perturbation). That force acts on the simulated robot at the
handle (:mod:`wmm_qp.apps.live_force`), the observer estimates it from the joint torques,
the stack responds, and the run is recorded (and streamed with --spawn / --connect /
--serve-web) like any other: the push is in ``f_true_world_n``.

:func:`run_live` is the whole session with the viewer replaced by ``perturb_of`` (the
perturbation at each display frame) and ``sync``: the scripted test drives the same path.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from contextlib import nullcontext
from typing import TYPE_CHECKING

import numpy as np

from wmm_qp.errors import WmmError

if TYPE_CHECKING:
    import mujoco

    from wmm_qp.apps.live_force import PerturbationForce

DISPLAY_HZ = 60.0


class LiveSession:
    """The tick hook of a live run: at ``DISPLAY_HZ`` the display copy takes the robot's
    logged state, the perturbation of that frame (``perturb_of(t_s, data)``) becomes the
    push for the next ticks, and ``sync(data, t_s, f_est_world_n)`` draws it (the viewer's
    sync; with the observer's estimate of that tick)."""

    def __init__(self, force: PerturbationForce, perturb_of: Callable, dt_s: float,
                 sync: Callable | None = None, lock: Callable | None = None) -> None:  # fmt: skip
        self.force, self.perturb_of, self.sync = force, perturb_of, sync
        self.lock = lock or nullcontext  # the viewer's: it draws the display copy
        self.every = max(1, int(round(1.0 / (DISPLAY_HZ * dt_s))))
        self.dt_s = dt_s

    def __call__(self, i: int, log) -> None:
        if i % self.every:
            return
        with self.lock():
            data = self.force.pose(log.data["q"][i], log.data["dq"][i])
            self.force.update(self.perturb_of(i * self.dt_s, data))
        if self.sync is not None:
            self.sync(data, i * self.dt_s, log.data["f_est_world_n"][i])


def _vector(f_n: np.ndarray) -> str:
    if not np.all(np.isfinite(f_n)):
        return "-"
    return f"{np.linalg.norm(f_n):5.1f} N  ({f_n[0]:+5.1f}, {f_n[1]:+5.1f}, {f_n[2]:+5.1f})"


def readout(t_s: float, push_n: np.ndarray, estimate_n: np.ndarray) -> tuple[str, str]:
    """The viewer's overlay: labels and values (MuJoCo's two text columns), the push the
    mouse exerts and the observer's estimate of it, |f| and x, y, z in N."""
    return (
        "time\npush (mouse)\nestimate",
        f"{t_s:6.1f} s\n{_vector(np.asarray(push_n))}\n{_vector(np.asarray(estimate_n))}",
    )


def scripted_drag(model: mujoco.MjModel, body: str, pulls: list[tuple[float, float, tuple]],
                  pert: mujoco.MjvPerturb | None = None):  # fmt: skip
    """A ``perturb_of`` that grabs ``body`` at its origin and holds the mouse's reference
    ``offset_m`` away from it during each ``(start_s, end_s, offset_m)`` (a hand that
    keeps pulling as the body moves): the force is MuJoCo's spring, k m offset. ``pert``:
    the perturbation state to drive (the viewer's own, which then draws the drag)."""
    import mujoco

    b = model.body(body).id
    if pert is None:
        pert = mujoco.MjvPerturb()
        mujoco.mjv_defaultPerturb(pert)
    pert.select = b
    pert.localmass = float(model.body_subtreemass[b])

    def perturb_of(t_s: float, data: mujoco.MjData) -> mujoco.MjvPerturb:
        offset = next((o for s, e, o in pulls if s <= t_s < e), None)
        pert.active = 0 if offset is None else int(mujoco.mjtPertBit.mjPERT_TRANSLATE)
        pert.refselpos[:] = data.xpos[b] + (np.asarray(offset) if offset is not None else 0.0)
        return pert

    return perturb_of


def run_live(task, *, perturb_of: Callable, sync: Callable | None = None, rrd=None,
             overwrite: bool = False, unique: bool = False, live=None, speed: float | None = 1.0,
             max_force_n: float = 60.0, progress=None, robot=None, force=None,
             lock=None):  # fmt: skip
    """A live run: the task with the perturbation's force at the handle, paced at
    ``speed`` times wall-clock (None: as fast as it goes), recorded to ``rrd``."""
    from wmm_qp.apps.live_force import PerturbationForce
    from wmm_qp.robot import RobotModel
    from wmm_qp.runtime.pacing import RealTimePacer
    from wmm_qp.runtime.run import run_task

    if task.mode == "kinematic":
        raise WmmError("wmm-qp live needs a MuJoCo plant: the task's mode is kinematic")
    robot = robot or RobotModel(task.robot_file)
    force = force or PerturbationForce(robot.mj_model, max_force_n)
    from wmm_qp.apps.safety_lines import SafetyStopLines
    from wmm_qp.apps.session import say

    hooks = [LiveSession(force, perturb_of, task.control_dt_s, sync, lock), SafetyStopLines(say)]
    if speed is not None:
        hooks.append(RealTimePacer(task.control_dt_s, speed))
    return run_task(task, rrd_path=rrd, overwrite=overwrite, unique=unique, robot=robot,
                    live=live, tick_hooks=tuple(hooks), external_force=force,
                    progress=progress)  # fmt: skip


def add_live_args(p: argparse.ArgumentParser) -> None:
    from wmm_qp.apps.run_command import run_args

    run_args(p)
    p.add_argument("--speed", type=float, default=None,
                   help="pace: times wall-clock (default 1, real time: a person drags the"
                   " handle as it runs); --realtime SPEED says the same")  # fmt: skip
    p.add_argument("--max-force", type=float, default=60.0,
                   help="the mouse force is clipped to this (N)")  # fmt: skip
    p.add_argument("--drag", action="append", metavar="START,END,DX,DY,DZ",
                   help="a scripted drag of the handle through the viewer's perturbation"
                   " (s, s, m): for demos and review without a mouse; repeatable")  # fmt: skip


def _drags(items: list[str] | None) -> list[tuple[float, float, tuple]]:
    out = []
    for item in items or ():
        try:
            start, end, *offset = (float(v) for v in item.split(","))
        except ValueError:
            offset = []
        if len(offset) != 3 or not end > start or not np.all(np.isfinite(offset)):
            raise WmmError(f"--drag {item!r}: expected START,END,DX,DY,DZ with END > START,"
                           " e.g. 2,6,0,0.06,0")  # fmt: skip
        out.append((start, end, tuple(offset)))
    return out


def _open_viewer(model: mujoco.MjModel, data: mujoco.MjData):
    import warnings

    try:  # MuJoCo's viewer exits the process where GLFW cannot start: ask GLFW first
        import glfw

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ready = glfw.init()
    except Exception:  # noqa: BLE001 - no GLFW library at all
        ready = False
    if not ready:
        raise WmmError("MuJoCo's viewer needs a display and none could be opened (is DISPLAY"
                       " set? Xvfb works); the run needs no display: wmm-qp run")  # fmt: skip
    import threading

    try:
        import mujoco.viewer

        before = set(threading.enumerate())
        viewer = mujoco.viewer.launch_passive(model, data, show_left_ui=False,
                                              show_right_ui=False)  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - no display, no GL: one line
        why = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise WmmError(f"MuJoCo's viewer could not start ({why}); it needs a display") from exc
    # the thread that draws (launch_passive keeps it to itself): joined before exiting
    started = [t for t in threading.enumerate() if t not in before]
    return viewer, (started[0] if started else None)


FORCE_M_PER_N = 0.02  # the arrows in MuJoCo's window: 10 N is drawn 20 cm long
ARROW_MIN_M = 0.10  # and at least 10 cm (a 2 N push is visible; the readout says its value)
ARROW_AT_M = np.array([0.0, 0.0, 0.12])  # above the grip: the arm is not in the way
_PUSH_RGBA = np.array([0.35, 0.86, 1.0, 1.0], dtype=np.float32)  # cyan, as in rerun
_EST_RGBA = np.array([1.0, 0.59, 0.12, 1.0], dtype=np.float32)  # orange


def _draw_forces(scene, handle_m: np.ndarray, push_n: np.ndarray, estimate_n: np.ndarray
                 ) -> None:  # fmt: skip
    """The push as a cyan arrow ending above the grip (the viewer's own drag line is thin)
    and the estimate as an orange one starting there, as the recording draws them (at
    ``FORCE_M_PER_N``, at least ``ARROW_MIN_M`` long)."""
    import mujoco

    scene.ngeom = 0
    at = np.asarray(handle_m, float) + ARROW_AT_M
    for f, rgba, ends in ((push_n, _PUSH_RGBA, (-1.0, 0.0)), (estimate_n, _EST_RGBA, (0.0, 1.0))):
        f = np.asarray(f, dtype=float)
        if not (np.all(np.isfinite(f)) and np.linalg.norm(f) > 0.5) or scene.ngeom >= scene.maxgeom:
            continue
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3),
                            np.zeros(9), rgba)  # fmt: skip
        n = float(np.linalg.norm(f))
        v = f / n * max(n * FORCE_M_PER_N, ARROW_MIN_M)
        tail, head = (at + e * v for e in ends)
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.02, tail, head)
        scene.ngeom += 1


def _aim(viewer, lock, model: mujoco.MjModel, data: mujoco.MjData, handle: int) -> None:
    """A view of the robot from the front left and above that follows the base: pushes in
    x and in y are both seen at 45 degrees (the recording's camera looks from the front
    right)."""
    import mujoco

    with lock():
        cam = viewer.cam
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = int(model.jnt_bodyid[np.flatnonzero(model.jnt_qposadr == 2)[0]])
        cam.azimuth, cam.elevation, cam.distance = 135.0, -25.0, 2.4


def cmd_live(args: argparse.Namespace) -> int:
    from contextlib import nullcontext

    from wmm_qp.apps.live_force import PerturbationForce
    from wmm_qp.apps.live_overlay import TextOverlay
    from wmm_qp.apps.run_command import (
        live_target,
        load_task_with_overrides,
        print_metrics,
        rrd_target,
        run_outcome,
    )
    from wmm_qp.apps.session import keep_to_exit, say
    from wmm_qp.robot import RobotModel

    task = load_task_with_overrides(args)
    rrd, unique = rrd_target(args, task)
    live = live_target(args)
    speed = _speed(args)
    drags = _drags(args.drag)
    robot = RobotModel(task.robot_file)
    force = PerturbationForce(robot.mj_model, args.max_force)
    force.pose(np.asarray(task.q0, dtype=float), np.zeros(robot.mj_model.nv))
    viewer, drawer = _open_viewer(robot.mj_model, force.data)  # it draws the display copy
    keep_to_exit(viewer)  # its scene (100000 geoms) took 0.1-1 s to free after the last line
    lock = viewer.lock if hasattr(viewer, "lock") else nullcontext
    say("drag the handle: double-click it, then Ctrl + right mouse; close the window to stop")

    script = (scripted_drag(robot.mj_model, robot.params.handle_body, drags, viewer.perturb)
              if drags else None)  # fmt: skip

    def perturb_of(t_s: float, data: mujoco.MjData):
        if not viewer.is_running():
            raise KeyboardInterrupt  # the window was closed: end the run like Ctrl-C
        return viewer.perturb if script is None else script(t_s, data)

    handle = robot.mj_model.body(robot.params.handle_body).id
    _aim(viewer, lock, robot.mj_model, force.data, handle)

    overlay = TextOverlay(viewer)

    def sync(data: mujoco.MjData, t_s: float, f_est_n: np.ndarray) -> None:  # the viewer draws
        with lock():
            _draw_forces(viewer.user_scn, data.xpos[handle], force.f_world_n, f_est_n)
        overlay.show(readout(t_s, force.f_world_n, f_est_n))
        viewer.sync()

    try:
        result = run_live(task, perturb_of=perturb_of, sync=sync, rrd=rrd, force=force,
                          overwrite=args.overwrite, unique=unique, live=live, speed=speed,
                          robot=robot, lock=lock)  # fmt: skip
    finally:
        overlay.stop()
        _close(viewer, drawer)
    print_metrics(args, task, result.metrics)
    return run_outcome("live", result)


def _speed(args: argparse.Namespace) -> float:
    """The pace of a live run: ``--speed`` or ``--realtime SPEED`` (one number, both
    names), 1 (real time) by default."""
    given = {name: v for name, v in (("--speed", args.speed), ("--realtime", args.realtime))
             if v is not None}  # fmt: skip
    if len(set(given.values())) > 1:
        raise WmmError("--speed and --realtime both set the live run's pace: give one")
    speed = next(iter(given.values()), 1.0)
    if not np.isfinite(speed) or speed <= 0:
        name = next(iter(given), "--speed")
        raise WmmError(f"{name} needs a number > 0, got {speed}")
    return float(speed)


def _close(viewer, drawer, timeout_s: float = 10.0) -> None:
    """Close the viewer and wait for the thread that draws it to end (its window torn
    down, its GL context released): a window destroyed, or GLFW terminated at exit, while
    that thread still swaps buffers crashes the process (a segfault, or GLXBadDrawable,
    with software GL under Xvfb)."""
    viewer.close()
    if drawer is not None:
        drawer.join(timeout_s)
