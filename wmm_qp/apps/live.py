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
    push for the next ticks, and ``sync(data)`` draws it (the viewer's sync)."""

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
            self.sync(data)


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
    from wmm_qp.apps.cli import say
    from wmm_qp.apps.safety_lines import SafetyStopLines

    hooks = [LiveSession(force, perturb_of, task.control_dt_s, sync, lock), SafetyStopLines(say)]
    if speed is not None:
        hooks.append(RealTimePacer(task.control_dt_s, speed))
    return run_task(task, rrd_path=rrd, overwrite=overwrite, unique=unique, robot=robot,
                    live=live, tick_hooks=tuple(hooks), external_force=force,
                    progress=progress)  # fmt: skip


def add_live_args(p: argparse.ArgumentParser) -> None:
    from wmm_qp.apps.cli import run_args

    run_args(p)
    p.add_argument("--speed", type=float, default=1.0, help="times wall-clock (default 1)")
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
    try:
        import mujoco.viewer

        return mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
    except Exception as exc:  # noqa: BLE001 - no display, no GL: one line
        why = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise WmmError(f"MuJoCo's viewer could not start ({why}); it needs a display") from exc


PUSH_M_PER_N = 0.01  # the push arrow in the viewer: 10 N is drawn 10 cm long, as in rerun
PUSH_ABOVE_M = np.array([0.0, 0.0, 0.12])


def _draw_push(scene, handle_m: np.ndarray, f_world_n: np.ndarray) -> None:
    """The push as a cyan arrow ending above the handle (the viewer's own drag line is thin)."""
    import mujoco

    scene.ngeom = 0
    if not np.linalg.norm(f_world_n) > 0.1 or scene.maxgeom < 1:
        return
    g = scene.geoms[0]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9),
                        np.array([0.35, 0.86, 1.0, 1.0], dtype=np.float32))  # fmt: skip
    head = np.asarray(handle_m, float) + PUSH_ABOVE_M  # above the grip: the arm is not in the way
    tail = head - PUSH_M_PER_N * np.asarray(f_world_n)
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.018, tail, head)
    scene.ngeom = 1


def _aim(viewer, lock, model: mujoco.MjModel, data: mujoco.MjData, handle: int) -> None:
    """A three-quarter view of the robot that follows the base (a push along x or y is
    seen from the side), as the rerun layout's camera."""
    import mujoco

    with lock():
        cam = viewer.cam
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = int(model.jnt_bodyid[np.flatnonzero(model.jnt_qposadr == 2)[0]])
        cam.azimuth, cam.elevation, cam.distance = 115.0, -18.0, 2.4


def cmd_live(args: argparse.Namespace) -> int:
    from contextlib import nullcontext

    from wmm_qp.apps import cli
    from wmm_qp.apps.live_force import PerturbationForce
    from wmm_qp.robot import RobotModel

    task = cli.load_task_with_overrides(args)
    rrd, unique = cli.rrd_target(args, task)
    live = cli.live_target(args)
    if not np.isfinite(args.speed) or args.speed <= 0:
        raise WmmError(f"--speed needs a number > 0, got {args.speed}")
    drags = _drags(args.drag)
    robot = RobotModel(task.robot_file)
    force = PerturbationForce(robot.mj_model, args.max_force)
    force.pose(np.asarray(task.q0, dtype=float), np.zeros(robot.mj_model.nv))
    viewer = _open_viewer(robot.mj_model, force.data)  # it draws the display copy
    lock = viewer.lock if hasattr(viewer, "lock") else nullcontext
    cli.say("drag the handle: double-click it, then Ctrl + right mouse; close the window to stop")

    script = (scripted_drag(robot.mj_model, robot.params.handle_body, drags, viewer.perturb)
              if drags else None)  # fmt: skip

    def perturb_of(t_s: float, data: mujoco.MjData):
        if not viewer.is_running():
            raise KeyboardInterrupt  # the window was closed: end the run like Ctrl-C
        return viewer.perturb if script is None else script(t_s, data)

    handle = robot.mj_model.body(robot.params.handle_body).id
    _aim(viewer, lock, robot.mj_model, force.data, handle)

    def sync(data: mujoco.MjData) -> None:  # the viewer draws the same data
        with lock():
            _draw_push(viewer.user_scn, data.xpos[handle], force.f_world_n)
        viewer.sync()

    try:
        result = run_live(task, perturb_of=perturb_of, sync=sync, rrd=rrd, force=force,
                          overwrite=args.overwrite, unique=unique, live=live, speed=args.speed,
                          robot=robot, lock=lock)  # fmt: skip
    finally:
        _close(viewer)
    cli.print_metrics(args, task, result.metrics)
    return cli.run_outcome("live", result)


def _close(viewer, timeout_s: float = 5.0) -> None:
    """Close the viewer and wait for its thread to stop drawing: a window torn down while
    it swaps buffers crashes the process (seen with software GL under Xvfb)."""
    import time

    viewer.close()
    deadline = time.monotonic() + timeout_s
    while viewer.is_running() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.2)
