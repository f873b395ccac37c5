"""The 3-D view's camera: it frames the robot and the surroundings near it, and no obstacle
stands between it and the robot, in the shipped rooms and in others of the same families
(a pillar, a dead end, a wall plane, a robot boxed in). Lines of sight are checked here
by sampling points along them against each obstacle, not with the camera's own test."""

from __future__ import annotations

import numpy as np
import pytest

from wmm_qp.records.camera import FOV_Y_RAD, SURROUNDINGS_M, SceneCamera
from wmm_qp.records.surroundings import Surroundings, _rotation


def _box(name, pos, half, yaw_deg=0.0):
    c, s = np.cos(np.radians(yaw_deg) / 2), np.sin(np.radians(yaw_deg) / 2)
    return {"name": name, "shape": "box", "pos_m": list(pos), "size_m": list(half),
            "quat_wxyz": [c, 0.0, 0.0, s]}  # fmt: skip


ROOMS = {
    "doorway": [_box("jamb_left", (1.8, 1.30, 0.0), (0.06, 1.0, 1.0)),
                _box("jamb_right", (1.8, -1.54, 0.0), (0.06, 1.0, 1.0))],
    "corridor": [_box("left_wall", (2.5, 0.85, 0.0), (5.0, 0.1, 1.0))],
    "pillar": [{"name": "pillar", "shape": "cylinder", "pos_m": [1.2, -0.9, 0.0],
                "size_m": [0.25, 1.2], "quat_wxyz": [1.0, 0.0, 0.0, 0.0]}],
    "dead_end": [_box("left", (1.5, 0.9, 0.0), (2.0, 0.08, 1.0)),
                 _box("right", (1.5, -0.9, 0.0), (2.0, 0.08, 1.0)),
                 _box("end", (3.4, 0.0, 0.0), (0.08, 1.0, 1.0))],
    "slanted": [_box("slab", (1.3, -1.2, 0.0), (1.2, 0.1, 1.1), yaw_deg=35.0)],
    "wall_plane": [{"name": "wall", "shape": "plane", "pos_m": [0.0, -1.1, 0.0],
                    "size_m": [], "quat_wxyz": [0.7071068, -0.7071068, 0.0, 0.0]}],
}  # fmt: skip


def _robot_points(base_xy, floor_z=-0.424):
    """A robot at ``base_xy``: its base, handle, elbow and footprint corners (as the
    scene gives them), and the camera's target."""
    x, y = base_xy
    base = np.array([x, y, 0.0])
    handle = base + (0.55, 0.0, 0.5)
    elbow = base + (0.25, 0.0, 0.55)
    feet = [base + (dx, dy, floor_z + 0.1 - base[2]) for dx in (-0.21, 0.45)
            for dy in (-0.36, 0.36)]  # fmt: skip
    pts = np.vstack([base, handle, elbow, *feet])
    target = 0.5 * (handle + base)
    target[2] = 0.5 * (handle[2] + floor_z) + 0.1
    return target, pts


def _inside(obstacles, p):
    """Whether point p lies inside any obstacle (boxes, cylinders, plane half-spaces)."""
    for ob in obstacles:
        R = _rotation(ob["quat_wxyz"])
        local = (p - np.asarray(ob["pos_m"])) @ R
        if ob["shape"] == "plane":
            if local[2] < 0:
                return True
        elif ob["shape"] == "cylinder":
            r, h = ob["size_m"]
            if np.hypot(local[0], local[1]) <= r and abs(local[2]) <= h:
                return True
        elif np.all(np.abs(local) <= np.asarray(ob["size_m"])):
            return True
    return False


def _sight_clear(obstacles, eye, p, n=400):
    return not any(_inside(obstacles, eye + s * (p - eye)) for s in np.linspace(0, 1, n))


def _in_view(pose, p, aspect, margin=1.0):
    c = pose.rotation.T @ (p - pose.eye_m)
    if c[2] <= 0:
        return False
    t = np.tan(0.5 * FOV_Y_RAD) * margin
    return abs(c[1] / c[2]) <= t and abs(c[0] / c[2]) <= aspect * t


@pytest.mark.parametrize("room", sorted(ROOMS))
def test_no_obstacle_stands_between_the_camera_and_the_robot_anywhere_in_the_room(room):
    obstacles = ROOMS[room]
    camera = SceneCamera(obstacles, aspect=1.0)
    rng = np.random.default_rng(7)
    placed = 0
    for t in np.arange(0.0, 12.0, 0.25):
        xy = rng.uniform((-0.5, -0.5), (3.0, 0.5))
        target, pts = _robot_points(xy)
        if any(_inside(obstacles, p) for p in pts):
            continue  # a robot in a wall: not a pose the room allows
        pose = camera.place(t, target, pts)
        placed += 1
        assert not _inside(obstacles, pose.eye_m), (room, xy)
        for p in pts:
            assert _sight_clear(obstacles, pose.eye_m, p), (room, xy, p, pose.top_view)
            assert _in_view(pose, p, 1.0), (room, xy, p)
    assert placed > 20


def test_without_obstacles_the_camera_keeps_its_three_quarter_view_and_follows_the_base():
    camera = SceneCamera(None, aspect=1.5)
    eyes = []
    for k, x in enumerate(np.linspace(0.0, 4.0, 9)):
        target, pts = _robot_points((x, 0.3 * x))
        pose = camera.place(0.5 * k, target, pts)
        assert not pose.top_view
        eyes.append(pose.eye_m - target)
        assert all(_in_view(pose, p, 1.5) for p in pts)
    offsets = np.array(eyes)
    assert np.allclose(offsets, offsets[0], atol=1e-9)  # the same offset: it follows the base
    assert offsets[0][0] > 0 and offsets[0][1] < 0 and offsets[0][2] > 0  # front right, above


def test_a_robot_boxed_in_by_walls_taller_than_the_view_is_seen_from_above():
    ring = [_box("n", (0.2, 1.0, 0.8), (2.0, 0.05, 1.8)),
            _box("s", (0.2, -1.0, 0.8), (2.0, 0.05, 1.8)),
            _box("e", (1.4, 0.0, 0.8), (0.05, 1.0, 1.8)),
            _box("w", (-1.0, 0.0, 0.8), (0.05, 1.0, 1.8))]  # fmt: skip
    camera = SceneCamera(ring, aspect=1.0)
    target, pts = _robot_points((0.0, 0.0))
    pose = camera.place(0.0, target, pts)
    assert pose.top_view
    assert all(_sight_clear(ring, pose.eye_m, p) for p in pts)
    assert all(_in_view(pose, p, 1.0) for p in pts)


def test_the_surroundings_near_the_robot_are_in_the_picture():
    obstacles = ROOMS["corridor"]
    camera = SceneCamera(obstacles, aspect=1.0)
    target, pts = _robot_points((1.0, 0.2))
    near = Surroundings(obstacles).near_points(pts[0], SURROUNDINGS_M)
    assert len(near) >= 2  # the wall is 0.55 m from the base: its foot and its top
    pose = camera.place(0.0, target, pts)
    for p in near:
        assert _in_view(pose, p, 1.0), p


def test_segments_through_a_rotated_box_are_blocked_and_beside_it_clear():
    s = Surroundings([_box("b", (1.0, 0.0, 0.0), (0.5, 0.1, 1.0), yaw_deg=90.0)])
    a = np.array([[0.0, 0.0, 0.5], [0.0, 0.8, 0.5], [0.0, 0.0, 1.5]])
    b = np.array([[2.0, 0.0, 0.5], [2.0, 0.8, 0.5], [2.0, 0.0, 1.5]])
    # yawed 90 degrees the box spans y in [-0.5, 0.5], x in [0.9, 1.1], z in [-1, 1]
    assert s.blocked(a, b).tolist() == [True, False, False]
