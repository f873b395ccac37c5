"""Where the 3-D view's camera stands at each display frame: it follows the robot, holds it
and the surroundings near it in the picture, and never looks through an obstacle.

The camera looks at the robot's middle from a three-quarter view (``AZIMUTH_DEG``,
``ELEVATION_DEG``: in front of the robot and to its right at the start of the shipped
tasks, which lead it along +x). Its distance frames the robot's points and the obstacles'
closest points within ``SURROUNDINGS_M`` of the base: for a point q (relative to the
target, in the camera's axes right r, up u, forward f) to lie inside the field of view,

    d >= |q.r| / tan(fov_x / 2) - q.f   and   d >= |q.u| / tan(fov_y / 2) - q.f,

with a margin; d is then smoothed over ``DISTANCE_TAU_S`` (no zoom jumps as a wall comes
within reach). With obstacles, candidate directions (azimuths every ``AZIMUTH_STEP_DEG``
at three elevations) are kept whose lines of sight from the eye to every robot point are
clear (:meth:`~wmm_qp.records.surroundings.Surroundings.blocked`); the nearest clear one
to the home view wins, the current one is kept while it is clear and not much farther
from home, and where none is clear the camera looks straight down (a top view). Pure
numpy: the recorder logs the pose as a pinhole camera that the 3-D view tracks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.records.surroundings import Surroundings

FOV_Y_RAD = 0.85  # the view's vertical field of view (49 deg)
ASPECT = 1.25  # width / height assumed for the horizontal field (the 3-D view's shape)
AZIMUTH_DEG = -45.0  # the home view: from the front right (pushes in x and y alike seen)
ELEVATION_DEG = 19.0
AZIMUTH_STEP_DEG = 30.0
ELEVATIONS_DEG = (ELEVATION_DEG, 38.0, 58.0)
DISTANCE_M = (1.8, 7.0)  # nearest and farthest (the framing decides in between)
FRAME_MARGIN = 0.8  # the framed points stay inside this share of the half-field
SURROUNDINGS_M = 1.5  # obstacles this near the base are framed with the robot
DISTANCE_TAU_S = 0.7  # time constant of the distance's smoothing
KEEP_COST = 0.35  # the current view is kept unless home is clear and this much nearer
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class CameraPose:
    """A camera pose: ``rotation``'s columns are the camera's right, down and forward
    axes in the world (rerun's RDF camera), ``eye_m`` its position."""

    eye_m: np.ndarray
    target_m: np.ndarray
    rotation: np.ndarray
    top_view: bool


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (or rows of them): np.cross costs 60 us a call at this size."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)  # fmt: skip


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The RDF rotation of a camera at ``eye`` looking at ``target``, level (its right
    axis horizontal); straight down it has +x to the right and +y up in the picture."""
    f = np.asarray(target, float) - np.asarray(eye, float)
    f /= np.linalg.norm(f)
    r = cross3(f, _UP)
    if np.linalg.norm(r) < 1e-6:  # looking straight down (or up)
        r = np.array([1.0, 0.0, 0.0])
    r /= np.linalg.norm(r)
    return np.column_stack([r, cross3(f, r), f])


def _directions(azimuths_deg: np.ndarray, elevations_deg: np.ndarray) -> np.ndarray:
    """Unit vectors from the target to the eye."""
    az, el = np.radians(azimuths_deg), np.radians(elevations_deg)
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


class SceneCamera:
    """``place(t_s, target_m, robot_points_m)`` gives the pose of each display frame, in
    time order (the distance is smoothed and the direction kept from frame to frame)."""

    def __init__(self, obstacles: list[dict] | None = None, fov_y_rad: float = FOV_Y_RAD,
                 aspect: float = ASPECT) -> None:  # fmt: skip
        if not (0.1 < fov_y_rad < 3.0 and aspect > 0.1):
            raise ValueError(f"fov_y_rad in (0.1, 3) and aspect > 0.1, got {fov_y_rad}, {aspect}")
        self.surroundings = Surroundings(obstacles)
        self.fov_y_rad, self.aspect = float(fov_y_rad), float(aspect)
        self._tan = FRAME_MARGIN * np.array([aspect * np.tan(0.5 * fov_y_rad),
                                             np.tan(0.5 * fov_y_rad)])  # fmt: skip
        az = AZIMUTH_DEG + AZIMUTH_STEP_DEG * np.arange(int(round(360 / AZIMUTH_STEP_DEG)))
        grid = np.array([(a, e) for e in ELEVATIONS_DEG for a in az])
        self._candidates = grid  # (k, 2): azimuth, elevation (deg)
        self._dirs = _directions(grid[:, 0], grid[:, 1])
        # a candidate's distance from home: azimuth (a quarter turn ~ 1) and elevation
        d_az = np.abs((grid[:, 0] - AZIMUTH_DEG + 180.0) % 360.0 - 180.0) / 90.0
        self._home_cost = d_az + (grid[:, 1] - ELEVATION_DEG) / 40.0
        self._current: int | None = None  # index of the candidate in use; -1: top view
        self._distance: float | None = None  # smoothed
        self._t_last: float | None = None
        self._last_choice: int | None = None

    def _frame_distance(self, dirs: np.ndarray, target: np.ndarray, points: np.ndarray
                        ) -> np.ndarray:  # fmt: skip
        """Per direction (target to eye, (k, 3)): the distance that frames ``points``."""
        f = -dirs  # forward: from the eye to the target
        r = cross3(f, _UP)
        flat = np.linalg.norm(r, axis=1) < 1e-6
        r[flat] = (1.0, 0.0, 0.0)
        r /= np.linalg.norm(r, axis=1, keepdims=True)
        u = -cross3(f, r)  # up in the picture
        q = points - target  # (n, 3)
        x, y, z = np.abs(r @ q.T), np.abs(u @ q.T), f @ q.T  # (k, n)
        need = np.maximum(x / self._tan[0], y / self._tan[1]) - z
        return np.clip(need.max(axis=1), *DISTANCE_M)

    def place(self, t_s: float, target_m: np.ndarray, robot_points_m: np.ndarray) -> CameraPose:
        """The pose at time ``t_s`` looking at ``target_m`` and framing ``robot_points_m``
        ((n, 3): the base's corners, the handle, ...) with the obstacles near them."""
        target = np.asarray(target_m, dtype=float)
        robot = np.atleast_2d(np.asarray(robot_points_m, dtype=float))
        near = self.surroundings.near_points(robot[0], SURROUNDINGS_M)
        framed = np.vstack([robot, target[None], near])
        if not self.surroundings:
            choice = 0
            dist = self._frame_distance(self._dirs[:1], target, framed)[0]
        else:
            choice, dist = self._choose(target, robot, framed)
        smooth = self._smooth(t_s, dist, choice)
        pose = self._pose(target, choice, smooth)
        if (
            smooth != dist
            and self.surroundings.blocked(
                np.repeat(pose.eye_m[None], len(robot), axis=0), robot
            ).any()
        ):  # the smoothed eye would look through an obstacle: cut to the framing one
            self._distance = dist
            pose = self._pose(target, choice, dist)
        return pose

    def _pose(self, target: np.ndarray, choice: int, dist: float) -> CameraPose:
        if choice < 0:
            eye = target + (0.0, 0.0, dist)
            return CameraPose(eye, target, look_at(eye, target), top_view=True)
        eye = target + dist * self._dirs[choice]
        return CameraPose(eye, target, look_at(eye, target), top_view=False)

    def _choose(self, target: np.ndarray, robot: np.ndarray, framed: np.ndarray
                ) -> tuple[int, float]:  # fmt: skip
        """(candidate index, distance) of the nearest clear view to home; -1: the top view."""
        dists = self._frame_distance(self._dirs, target, framed)
        eyes = target + dists[:, None] * self._dirs  # (k, 3)
        k, n = len(eyes), len(robot)
        blocked = self.surroundings.blocked(np.repeat(eyes, n, axis=0), np.tile(robot, (k, 1)))
        clear = ~blocked.reshape(k, n).any(axis=1)
        if not clear.any():
            top = self._frame_distance(np.array([[0.0, 0.0, 1.0]]), target, framed)[0]
            self._current = -1
            return -1, float(top)
        best = int(np.flatnonzero(clear)[np.argmin(self._home_cost[clear])])
        cur = self._current
        if cur is not None and cur >= 0 and clear[cur]:
            if self._home_cost[cur] - self._home_cost[best] < KEEP_COST:
                best = cur
        self._current = best
        return best, float(dists[best])

    def _smooth(self, t_s: float, dist: float, choice: int) -> float:
        """The distance low-passed (time constant DISTANCE_TAU_S); a change of view cuts."""
        if self._distance is None or self._t_last is None or choice != self._last_choice:
            self._distance = dist
        else:
            a = 1.0 - np.exp(-max(t_s - self._t_last, 0.0) / DISTANCE_TAU_S)
            self._distance += a * (dist - self._distance)
        self._t_last, self._last_choice = t_s, choice
        return float(self._distance)
