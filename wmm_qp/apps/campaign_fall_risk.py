"""The campaign's fall-risk family: surroundings that stop the base but not the arm, and
users who fall onto the cane.

Scenario ``k`` of a fall-risk campaign with seed ``s`` is drawn from
``numpy.random.default_rng([s, k, 2])`` alone (the safety family's scenario ``k`` uses
``[s, k]`` and ``[s, k, 1]``: the families share no draw, and adding this one changed
none of the safety family's). Its kind is ``FALL_RISK_KINDS[k % 6]``, so any six
consecutive runs hold one of each:

- ``obstacle``: a low box (0.1-0.5 m high) or a table (its top 0.25-0.5 m above the
  floor, on four legs) 0.1-0.5 m ahead of the robot in the direction of the lead; the
  user leads into it (12-30 N, leaning 0-20 N on the handle) and keeps leading;
- ``gap``: two boxes with a gap of 0.60-0.85 m between them (the robot is 0.64 m
  across its wheels and keeps 5 cm from obstacles: from a little narrower than the robot
  to a little wider than it with its safety distances), entered up to 10 cm off-centre;
- ``corner``: an L-shaped corridor (0.9-1.3 m wide) turning left or right 0.1-0.6 m
  ahead; the user leads (15-35 N) and turns the lead 60-90 degrees towards the corner's
  side early, about when the robot's front reaches the corner's edge, the base still
  short of it;
- ``dead_end``: a passage 0.8-1.2 m wide closed 0.2-0.8 m ahead; the user leads into it
  and keeps leading;
- the walls of the gap, the corner and the dead end are 0.3-1.0 m high: from a sofa's
  or a bed's side, which the handle (0.91 m above the floor) passes over, to a wall;
- ``lean``: on open floor, the user leans 30-80 N down with a horizontal part of 0-30 N
  in any direction, fast (brought in within 0.1-0.4 s) or slow (1-3 s), held 1-3 s,
  then lets go; half of them while leading the cane;
- ``stumble``: walking with a lead of 10-25 N and gait ripple (a sine of 1-2 Hz and
  10-25 N on the lead, forward and down), a stumble (30-80 N down, 5-30 N forward, a
  sudden trapezoid or a bump), then the user walks on and lets go 1.5 s before the end.

Every scenario starts from ``q0`` or ``q_feae`` (arm joints perturbed, sigma 0.05 rad)
at a random base pose, the lead within 45 degrees of the base's heading, with model
error drawn as in the safety family; no faults (what breaks here is the control, not a
sensor). No lean or stumble comes before the start-up (``startup_s``). The default run is
``FALL_RISK_S`` long, a corner's ``CORNER_S``.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

from wmm_qp.apps.campaign_draws import draw_model_error, draw_start
from wmm_qp.sim.forces import ForceSchedule, ForceSegment

FALL_RISK_KINDS = ("obstacle", "gap", "corner", "dead_end", "lean", "stumble")
FALL_RISK_S = 10.0  # s: a lead reaches an obstacle 0.5 m ahead and pushes on for 3 s
# s: a corner's run; the arm follows a turn the base cannot at the lead's pace (~0.1 m/s):
# reaching out of its envelope takes 6-11 s after the turn (benchmarks/fall_risk_cases/
# early_corner.toml gives way 11 s after it)
CORNER_S = 18.0
STREAM = 2  # the third seed word of this family's draws
# m: height of the walls, furniture sides and the gap's boxes, from the floor: from a
# sofa's or a bed's side (the handle, 0.91 m up, passes over it) to a wall
WALL_HEIGHTS_M = (0.3, 1.0)


def floor_z_m(robot) -> float:
    """World height (m) of the floor of the robot's model (its geom ``floor``); the world
    origin is the arm's base frame, 0.424 m above the floor on the shipped robot."""
    if robot not in _FLOORS:
        root = ET.parse(robot.params.mjcf_path).getroot()
        geom = root.find(".//geom[@name='floor']")
        _FLOORS[robot] = float(geom.get("pos").split()[2]) if geom is not None else 0.0
    return _FLOORS[robot]


_FLOORS: dict = {}


class _Frame:
    """The plane frame of a layout: origin at the base, u along the lead, v to its left."""

    def __init__(self, origin_xy: np.ndarray, a_rad: float) -> None:
        self.o = np.asarray(origin_xy, dtype=float)
        self.a = float(a_rad)
        self.u = np.array([math.cos(a_rad), math.sin(a_rad)])
        self.v = np.array([-math.sin(a_rad), math.cos(a_rad)])

    def box(self, name: str, along_m: float, left_m: float, z_m: float, half_m, yaw_rad=0.0):
        """A box centred ``along_m`` ahead and ``left_m`` to the left, its half extents
        ``half_m`` (along, across, up) in the layout's frame turned by ``yaw_rad``."""
        from wmm_qp.robot.obstacle import Obstacle

        xy = self.o + along_m * self.u + left_m * self.v
        yaw = math.degrees(self.a + yaw_rad)
        return Obstacle(name, "box", (float(xy[0]), float(xy[1]), float(z_m)),
                        tuple(float(h) for h in half_m), rpy_deg=(0.0, 0.0, yaw))  # fmt: skip

    def cylinder(self, name: str, along_m: float, left_m: float, z_m: float, r_m, half_h_m):
        from wmm_qp.robot.obstacle import Obstacle

        xy = self.o + along_m * self.u + left_m * self.v
        return Obstacle(name, "cylinder", (float(xy[0]), float(xy[1]), float(z_m)),
                        (float(r_m), float(half_h_m)))  # fmt: skip

    def world(self, along_n: float, left_n: float, down_n: float) -> tuple[float, float, float]:
        """A force (N) given along the lead, to its left and down, in the world frame."""
        f = along_n * self.u + left_n * self.v
        return (float(f[0]), float(f[1]), float(-down_n))


def _clearance(robot, q0: np.ndarray, obstacles: tuple) -> float:
    """Smallest distance (m) between the robot at q0 and the obstacles (3 m if none near)."""
    from wmm_qp.robot.clearance import ClearanceScene

    scene = ClearanceScene(robot.params, obstacles, margin_m=3.0, self_margin_m=0.0)
    c = scene.contacts(q0)
    return float(c.dist_m.min()) if len(c) else 3.0


def _at_clearance(robot, q0: np.ndarray, build, want_m: float, start_m: float = 1.5) -> float:
    """The distance r (m) at which the obstacles ``build(r)`` stand ``want_m`` clear of
    the robot at q0 (the clearance shrinks about one for one as r does)."""
    r = start_m
    for _ in range(4):
        r -= _clearance(robot, q0, build(r)) - want_m
    return r


def _widened(robot, q0: np.ndarray, build, want_m: float, start_m: float) -> float:
    """The smallest lateral offset w >= start_m (5 cm steps) at which ``build(w)``
    stands ``want_m`` clear of the robot at q0."""
    w = start_m
    while _clearance(robot, q0, build(w)) < want_m and w < start_m + 1.0:
        w += 0.05
    return w


def _lead(frame: _Frame, rng, t0: float, t1: float, down_max_n: float = 20.0) -> ForceSegment:
    f = float(rng.uniform(12.0, 30.0))
    down = float(rng.uniform(0.0, down_max_n))
    ramp = float(rng.uniform(1.0, 1.5))
    return ForceSegment(t0, t1, frame.world(f, 0.0, down), ramp_s=ramp, kind="user")


def _obstacle(frame, rng, robot, q0, floor_z, T, desc) -> tuple[tuple, list]:
    want = float(rng.uniform(0.1, 0.5))
    yaw = float(rng.uniform(-0.3, 0.3))
    depth, width = float(rng.uniform(0.1, 0.3)), float(rng.uniform(0.3, 0.8))
    if rng.random() < 0.5:
        h = float(rng.uniform(0.1, 0.5))
        desc.update(layout="box", height_m=round(h, 3))

        def build(r: float) -> tuple:
            return (frame.box("low_box", r + depth, 0.0, floor_z + 0.5 * h,
                              (depth, width, 0.5 * h), yaw),)  # fmt: skip
    else:
        h = float(rng.uniform(0.25, 0.5))
        desc.update(layout="table", height_m=round(h, 3))

        def build(r: float) -> tuple:
            c, s = math.cos(yaw), math.sin(yaw)
            top = frame.box("table_top", r + depth, 0.0, floor_z + h - 0.02,
                            (depth, width, 0.02), yaw)  # fmt: skip
            legs = []
            for i, (du, dv) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
                lu, lv = du * (depth - 0.03), dv * (width - 0.03)
                legs.append(frame.cylinder(f"table_leg_{i}", r + depth + c * lu - s * lv,
                                           s * lu + c * lv, floor_z + 0.5 * (h - 0.04),
                                           0.02, 0.5 * (h - 0.04)))  # fmt: skip
            return (top, *legs)

    r = _at_clearance(robot, q0, build, want)
    desc["clearance_m"] = round(want, 3)
    return build(r), [_lead(frame, rng, float(rng.uniform(0.5, 1.5)), T + 1.0)]


def _gap(frame, rng, robot, q0, floor_z, T, desc) -> tuple[tuple, list]:
    width = float(rng.uniform(0.60, 0.85))
    off = float(rng.uniform(-0.1, 0.1))
    want = float(rng.uniform(0.1, 0.5))
    depth = float(rng.uniform(0.05, 0.2))
    h = 0.5 * float(rng.uniform(*WALL_HEIGHTS_M))
    z, half = floor_z + h, 0.6

    def build(r: float) -> tuple:
        return tuple(
            frame.box(
                f"gap_{side}",
                r + depth,
                off + sign * (0.5 * width + half),
                z,
                (depth, half, h),
            )  # fmt: skip
            for side, sign in (("left", 1.0), ("right", -1.0))
        )

    r = _at_clearance(robot, q0, build, want)
    desc.update(gap_m=round(width, 3), offset_m=round(off, 3), clearance_m=round(want, 3),
                height_m=round(2 * h, 3))  # fmt: skip
    return build(r), [_lead(frame, rng, float(rng.uniform(0.5, 1.5)), T + 1.0)]


def _walls_beside(frame, floor_z, left_m: float, right_m: float, end_m: float, h) -> tuple:
    """Two walls (10 cm thick, ``2 h`` high) along the lead from 1.5 m behind the base to
    ``end_m`` ahead, their inner faces ``left_m`` to the left and ``right_m`` to the right."""
    half_len = 0.5 * (end_m + 1.5)
    z = floor_z + h
    return (
        frame.box("wall_left", end_m - half_len, left_m + 0.05, z, (half_len, 0.05, h)),
        frame.box("wall_right", end_m - half_len, -right_m - 0.05, z, (half_len, 0.05, h)),
    )


def _corner(frame, rng, robot, q0, floor_z, T, desc) -> tuple[tuple, list]:
    side = float(rng.choice([-1.0, 1.0]))  # +1: the corridor turns left
    corridor = float(rng.uniform(0.9, 1.3))
    ahead = float(rng.uniform(0.1, 0.6))  # the corner's edge ahead of the robot's front
    h = 0.5 * float(rng.uniform(*WALL_HEIGHTS_M))
    z = floor_z + h

    def build_at(inner: float, r: float, outer: float) -> tuple:
        # the inner wall on the turn's side ends at the corner's edge (r ahead); the outer
        # wall runs on past it, and a wall closes the corridor ahead
        half = 0.5 * (r + 1.5)
        return (
            frame.box("inner_wall", r - half, side * (inner + 0.05), z, (half, 0.05, h)),
            frame.box(
                "outer_wall",
                0.5 * (r + corridor) - 0.75,
                -side * (outer + 0.05),
                z,
                (0.5 * (r + corridor + 1.5), 0.05, h),
            ),  # fmt: skip
            frame.box("end_wall", r + corridor + 0.05, side * 1.0, z, (0.05, 1.0 + outer, h)),
        )

    # each side wall 10 cm clear of the robot at least (the corridor widened if need be)
    inner = _widened(robot, q0, lambda w: build_at(w, 5.0, 1.0)[:1], 0.1, 0.35)
    outer = _widened(robot, q0, lambda w: build_at(inner, 5.0, w)[1:2], 0.1,
                     max(0.35, corridor - inner))  # fmt: skip
    corridor = inner + outer
    r = _at_clearance(robot, q0, lambda r: build_at(inner, r, outer)[2:], ahead + corridor)
    obstacles = build_at(inner, max(r, 0.0), outer)
    t_lead = float(rng.uniform(0.5, 1.5))
    f = float(rng.uniform(15.0, 35.0))
    down = float(rng.uniform(0.0, 20.0))
    turn = math.radians(float(rng.uniform(60.0, 90.0)))
    # early: about when the robot's front (at F / B_d) reaches the corner's edge, the
    # base still short of it; in the first 40% of the run (the arm has the rest to
    # follow the turn)
    t_turn = t_lead + 1.0 + float(rng.uniform(0.8, 1.4)) * ahead / (f / 200.0)
    t_turn = min(t_turn, 0.4 * T)
    segments = [
        ForceSegment(t_lead, t_turn + 0.5, frame.world(f, 0.0, down), ramp_s=0.5, kind="user"),
        ForceSegment(
            t_turn,
            T + 1.0,
            frame.world(f * math.cos(turn), side * f * math.sin(turn), down),
            ramp_s=0.5,
            kind="user",
        ),  # fmt: skip
    ]
    desc.update(turn="left" if side > 0 else "right", corridor_m=round(corridor, 3),
                corner_ahead_m=round(ahead, 3), turn_s=round(t_turn, 2),
                height_m=round(2 * h, 3))  # fmt: skip
    return obstacles, segments


def _dead_end(frame, rng, robot, q0, floor_z, T, desc) -> tuple[tuple, list]:
    width = float(rng.uniform(0.8, 1.2))
    off = float(rng.uniform(-0.1, 0.1))
    want = float(rng.uniform(0.2, 0.8))
    h = 0.5 * float(rng.uniform(*WALL_HEIGHTS_M))
    z = floor_z + h

    def end(r: float) -> tuple:
        return (frame.box("end_wall", r + 0.05, off, z, (0.05, 0.5 * width + 0.1, h)),)

    r = _at_clearance(robot, q0, end, want)
    # each side wall at least 5 cm clear of the robot (the passage widened if need be)
    left = _widened(robot, q0, lambda w: _walls_beside(frame, floor_z, w, 5.0, r, h)[:1], 0.05,
                    0.5 * width + off)  # fmt: skip
    right = _widened(robot, q0, lambda w: _walls_beside(frame, floor_z, 5.0, w, r, h)[1:], 0.05,
                     0.5 * width - off)  # fmt: skip
    centre, half_w = 0.5 * (left - right), 0.5 * (left + right)
    obstacles = (*_walls_beside(frame, floor_z, left, right, r, h),
                 frame.box("end_wall", r + 0.05, centre, z, (0.05, half_w + 0.1, h)))  # fmt: skip
    desc.update(width_m=round(2 * half_w, 3), clearance_m=round(want, 3),
                height_m=round(2 * h, 3))  # fmt: skip
    return obstacles, [_lead(frame, rng, float(rng.uniform(0.5, 1.5)), T + 1.0)]


def _lean(frame, rng, robot, q0, floor_z, T, desc, ready: float) -> tuple[tuple, list]:
    down = float(rng.uniform(30.0, 80.0))
    side = float(rng.uniform(0.0, 30.0))
    a = float(rng.uniform(-math.pi, math.pi))
    fast = bool(rng.random() < 0.5)
    rise = float(rng.uniform(0.1, 0.4)) if fast else float(rng.uniform(1.0, 3.0))
    hold = float(rng.uniform(1.0, 3.0))
    t0 = float(rng.uniform(ready, ready + 1.5))
    t1 = min(t0 + 2.0 * rise + hold, T - 0.5)
    rise = min(rise, 0.5 * (t1 - t0))
    segments = [ForceSegment(t0, t1, frame.world(side * math.cos(a), side * math.sin(a), down),
                             ramp_s=rise, kind="user")]  # fmt: skip
    if rng.random() < 0.5:
        segments.insert(0, _lead(frame, rng, float(rng.uniform(0.5, 1.5)), T - 0.5, 10.0))
    desc.update(lean_down_n=round(down, 2), lean_horizontal_n=round(side, 2),
                lean_rise_s=round(rise, 3), speed="fast" if fast else "slow",
                walking=len(segments) > 1)  # fmt: skip
    return (), segments


def _stumble(frame, rng, robot, q0, floor_z, T, desc, ready: float) -> tuple[tuple, list]:
    lead = float(rng.uniform(10.0, 25.0))
    ripple = float(rng.uniform(10.0, 25.0))
    freq = float(rng.uniform(1.0, 2.0))
    tilt = float(rng.uniform(0.3, 1.2))  # rad below the horizontal: the ripple's direction
    r_along, r_down = ripple * math.cos(tilt), ripple * math.sin(tilt)
    lean = max(r_down, float(rng.uniform(5.0, 15.0)))  # the hand never pulls the handle up
    t_lead, t_off = float(rng.uniform(0.5, 1.0)), T - 1.5
    walk = ForceSegment(t_lead, t_off, frame.world(r_along, 0.0, r_down), ramp_s=1.0,
                        kind="user", shape="sine", frequency_hz=freq,
                        phase_deg=float(rng.uniform(0.0, 360.0)),
                        offset_world_n=frame.world(lead, 0.0, lean))  # fmt: skip
    down = float(rng.uniform(30.0, 80.0))
    fwd = float(rng.uniform(5.0, 30.0))
    lateral = float(rng.uniform(-10.0, 10.0))
    t0 = float(rng.uniform(max(ready, t_lead + 1.0), max(ready, t_lead + 1.0) + 1.5))
    if rng.random() < 0.5:
        shape, ramp = "trapezoid", float(rng.uniform(0.1, 0.3))
        length = 2.0 * ramp + float(rng.uniform(0.3, 2.0))
    else:
        shape, ramp, length = "bump", 0.0, float(rng.uniform(0.6, 2.0))
    t1 = min(t0 + length, t_off - 0.5)
    if shape == "trapezoid":
        ramp = min(ramp, 0.5 * (t1 - t0))
    fall = ForceSegment(t0, t1, frame.world(fwd, lateral, down), ramp_s=ramp, kind="user",
                        shape=shape)  # fmt: skip
    desc.update(lead_n=round(lead, 2), ripple_n=round(ripple, 2), ripple_hz=round(freq, 3),
                stumble_down_n=round(down, 2), stumble_shape=shape,
                stumble_s=round(t0, 2))  # fmt: skip
    return (), [walk, fall]


def _fitted(segments: list[ForceSegment], T: float) -> list[ForceSegment]:
    """The segments that start inside a run of T s, each ramp shortened to fit its
    segment (a short ``--duration`` cuts the scenario short; it never breaks it)."""
    out = []
    for seg in segments:
        if seg.start_s < T and seg.end_s > seg.start_s + 0.02:
            ramp = min(seg.ramp_s, 0.5 * (seg.end_s - seg.start_s))
            out.append(dataclasses.replace(seg, ramp_s=ramp))
    return out


_LAYOUTS = {"obstacle": _obstacle, "gap": _gap, "corner": _corner, "dead_end": _dead_end}


def fall_risk_duration_s(index: int) -> float:
    """The default length (s) of fall-risk scenario ``index``: CORNER_S for a corner,
    else FALL_RISK_S."""
    return CORNER_S if FALL_RISK_KINDS[index % len(FALL_RISK_KINDS)] == "corner" else FALL_RISK_S


def fall_risk_scenario(spec, index: int, task, robot) -> tuple[dict[str, Any], dict[str, Any]]:
    """(task overrides, description) of fall-risk scenario ``index``: a function of
    (spec.seed, index) only."""
    rng = np.random.default_rng([spec.seed, index, STREAM])
    kind = FALL_RISK_KINDS[index % len(FALL_RISK_KINDS)]
    T = task.duration_s
    start, q0 = draw_start(rng, robot, 0.05)
    frame = _Frame(q0[:2], float(q0[2] + rng.uniform(-math.pi / 4, math.pi / 4)))
    desc: dict[str, Any] = {"index": index, "family": "fall_risk", "kind": kind,
                            "start": start, "fault": "none"}  # fmt: skip
    ready = min(spec.startup_s, 0.5 * T)
    floor_z = floor_z_m(robot)
    if kind in _LAYOUTS:
        obstacles, segments = _LAYOUTS[kind](frame, rng, robot, q0, floor_z, T, desc)
    else:
        make = _lean if kind == "lean" else _stumble
        obstacles, segments = make(frame, rng, robot, q0, floor_z, T, desc, ready)
    realism = draw_model_error(rng)
    desc["mass_error"] = round(realism["mass_error"], 3)
    desc["obstacles"] = len(obstacles)
    overrides = {
        "name": f"fall_risk_{spec.seed}_{index}",
        "q0": q0,
        "forces": ForceSchedule(_fitted(segments, T)),
        "faults": {},
        "realism": realism,
        "obstacles": obstacles,
    }
    return overrides, desc
