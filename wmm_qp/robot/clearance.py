"""Clearances between the robot and its surroundings, and between its own links.

One MuJoCo model holds the robot (from its MJCF) and the obstacles (a task file's
``[[obstacles]]``). The pairs asked about:

- each robot geom of the robot file's ``[collision] geoms`` against each obstacle, within
  ``margin_m``;
- the robot file's ``[collision] self_pairs``, within ``self_margin_m``.

A broad phase bounds each pair's distance from below in one vectorised pass (the robot
geom's bounding sphere against the obstacle's box, or against the plane, or two bounding
spheres); the pairs it cannot rule out go to MuJoCo's exact distance query
(``mj_geomDistance``: the closest points, and the penetration depth where they overlap).
MuJoCo's contact pipeline is not used for this: its box-box collider reports a margin
only in some configurations (two boxes 6 cm apart went unreported until 1 cm).

Each close pair gives its signed distance d (negative: penetrating) and witness points
p_1, p_2 on the two surfaces, with n the unit normal from geom 1 to geom 2, so that
p_2 - p_1 = d n. The distance's rate along a motion dq is (to first order; the witness
points slide on the surfaces, which changes d only at second order)

    dd/dt = n^T (J_2(p_2) - J_1(p_1)) dq,

J_i(p) the world-frame Jacobian of the point p fixed to geom i's body (zero for an
obstacle). Nothing here changes the simulated physics: this model is the controller's
and the truth metrics' geometry; the plant has its own, in contact
(:mod:`wmm_qp.sim.plant_model`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from wmm_qp.compiled import BV, I8, IV, M3, M, V, kernel
from wmm_qp.errors import WmmError
from wmm_qp.robot.obstacle import Obstacle

_CCD_TOLERANCE, _CCD_ITERATIONS = 1e-10, 200


_MJ_SHAPE = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "plane": mujoco.mjtGeom.mjGEOM_PLANE,
}


def add_obstacles(spec: mujoco.MjSpec, obstacles: tuple[Obstacle, ...], **geom) -> None:
    """Each obstacle as a geom of the world body, named ``obstacle/<name>``."""
    for ob in obstacles:
        spec.worldbody.add_geom(
            name=f"obstacle/{ob.name}",
            type=_MJ_SHAPE[ob.shape],
            size=ob.mj_size(),
            pos=list(ob.pos_m),
            quat=list(ob.quat_wxyz),
            rgba=[0.62, 0.55, 0.45, 1.0],
            **geom,
        )


_CORNER_RADIUS_M = 1e-3


def _add_features(spec: mujoco.MjSpec, geoms) -> dict[str, tuple[str, ...]]:
    """Spheres on the extreme points of the robot's capsules (their two end spheres) and
    boxes (their eight corners), named ``<geom>#<k>``, on the geom's body.

    A geom's closest points are not unique where a capsule or a box face lies parallel to
    an obstacle's face, and then a rotation brings one end (one corner) closer at a rate
    that the closest points' row does not see: the distance to a face is linear along a
    segment or over a box, so its rate is the smallest of the extreme points' rates, and
    a row for each of them bounds it."""
    m = spec.compile()
    out: dict[str, tuple[str, ...]] = {}
    for name in geoms:
        g = m.geom(name)
        kind, size = int(g.type[0]), g.size
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            local = [(0.0, 0.0, -size[1]), (0.0, 0.0, size[1])]
            radius = float(size[0])
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            local = [(sx * size[0], sy * size[1], sz * size[2])
                     for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]  # fmt: skip
            radius = _CORNER_RADIUS_M
        else:
            continue
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, g.quat)
        body = spec.body(m.body(int(g.bodyid[0])).name)
        names = []
        for k, p in enumerate(local):
            pos = g.pos + R.reshape(3, 3) @ np.asarray(p)
            fname = f"{name}#{k}"
            body.add_geom(name=fname, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0],
                          pos=pos.tolist(), contype=0, conaffinity=0, group=5)  # fmt: skip
            names.append(fname)
        out[name] = tuple(names)
    return out


@dataclass
class Contacts:
    """The close pairs of one configuration (k of them): distances (m), witness points
    (k x 3, world), the unit normal from point 1 to point 2, and the geoms' ids and
    bodies; ``is_self``: a self-collision pair; ``is_feature``: the pair of one of a
    geom's features (:func:`_add_features`), not of the geom itself."""

    dist_m: np.ndarray
    p1_m: np.ndarray
    p2_m: np.ndarray
    normal: np.ndarray
    geom1: np.ndarray
    geom2: np.ndarray
    is_self: np.ndarray
    is_feature: np.ndarray

    def __len__(self) -> int:
        return self.dist_m.shape[0]


_NO_CONTACTS = Contacts(
    np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
    np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros(0, dtype=bool),
    np.zeros(0, dtype=bool),
)  # fmt: skip


class ClearanceScene:
    """The robot and its obstacles in one MuJoCo model, asked for the close pairs at q.

    Args:
        params: the robot's parameters (its MJCF and ``[collision]`` table).
        obstacles: the surroundings.
        margin_m: robot-obstacle pairs closer than this are reported.
        self_margin_m: self-collision pairs closer than this are reported (0: none).
    """

    def __init__(self, params, obstacles=(), margin_m: float = 0.3, self_margin_m: float = 0.1):
        if not (margin_m >= 0 and self_margin_m >= 0):
            raise ValueError("margins must be non-negative")
        self.obstacles = tuple(obstacles)
        spec = mujoco.MjSpec.from_file(str(params.mjcf_path))
        for g in spec.geoms:  # nothing here is simulated: no contacts
            g.contype, g.conaffinity = 0, 0
        add_obstacles(spec, self.obstacles, contype=0, conaffinity=0)
        features = _add_features(spec, params.collision_geoms)
        try:
            self.model = spec.compile()
        except ValueError as exc:
            raise WmmError(f"the robot with its obstacles does not compile: {exc}") from exc
        m = self.model
        # the convex solver (cylinders) to well below a millimetre per second of rate error
        m.opt.ccd_tolerance, m.opt.ccd_iterations = _CCD_TOLERANCE, _CCD_ITERATIONS
        self.data = mujoco.MjData(m)
        self.nv = m.nv
        names = [m.geom(g).name for g in range(m.ngeom)]
        self.geom_names = tuple(n.removeprefix("obstacle/") for n in names)
        self.is_obstacle = np.array([n.startswith("obstacle/") for n in names])
        self.geom_body = np.array(m.geom_bodyid)
        gid = {n: i for i, n in enumerate(names)}
        # each geom's pairs, then its features' (a capsule's end spheres, a box's corners)
        robot = [gid[g] for g in params.collision_geoms]
        parts = [gid[f] for g in params.collision_geoms for f in features.get(g, ())]
        pairs = [(r, gid[f"obstacle/{o.name}"]) for o in self.obstacles for r in robot]
        feature = [False] * len(pairs)
        pairs += [(r, gid[f"obstacle/{o.name}"]) for o in self.obstacles for r in parts]
        feature += [True] * (len(pairs) - len(feature))
        n_obstacle = len(pairs)
        if self_margin_m > 0:
            for a, b in params.self_pairs:
                own = [(gid[a], gid[b])] + [(gid[f], gid[b]) for f in features.get(a, ())]
                pairs += own
                feature += [False] + [True] * (len(own) - 1)
        self._g1 = np.array([p[0] for p in pairs], dtype=int)
        self._g2 = np.array([p[1] for p in pairs], dtype=int)
        n_self = len(pairs) - n_obstacle
        self._margin = np.array([margin_m] * n_obstacle + [self_margin_m] * n_self)
        self._is_self = np.arange(len(pairs)) >= n_obstacle
        self._is_feature = np.array(feature, dtype=bool)
        self._n_obstacle = n_obstacle
        self._obstacle_frames(m)
        # views into the MjData's arrays (each attribute read makes a new one) and the
        # broad phase's constant arguments
        self._qpos, self._xpos = self.data.qpos, self.data.geom_xpos
        self._near_args = (self._g1, self._g2, self._rbound, self._o_pos, self._o_rot,
                           self._o_half, self._o_plane, self._n_obstacle, self._margin)  # fmt: skip
        # the pairs closest() minimises over: robot-obstacle, then self, features left out
        pair = np.arange(len(pairs))
        self._closest_groups = (
            pair[~self._is_self & ~self._is_feature],
            pair[self._is_self & ~self._is_feature],
        )
        self._jac = np.zeros((3, m.nv))
        self._fromto = np.zeros(6)
        self._com_done = False

    def _obstacle_frames(self, m: mujoco.MjModel) -> None:
        """Per robot-obstacle pair: the obstacle's centre, rotation and half extents (a
        cylinder by its box; a plane a half-space: its local z is the distance)."""
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        g2 = self._g2[: self._n_obstacle]
        self._o_pos = d.geom_xpos[g2].copy()
        self._o_rot = d.geom_xmat[g2].reshape(-1, 3, 3).copy()
        size = m.geom_size[g2]
        kind = m.geom_type[g2]
        half = size.copy()
        cyl = kind == mujoco.mjtGeom.mjGEOM_CYLINDER
        half[cyl] = np.column_stack((size[cyl, 0], size[cyl, 0], size[cyl, 1]))
        self._o_half = half
        self._o_plane = kind == mujoco.mjtGeom.mjGEOM_PLANE
        self._rbound = np.array(m.geom_rbound)

    def _near(self) -> np.ndarray:
        """The pairs whose distance may be below their margin (the broad phase)."""
        return _near_pairs(self._xpos, *self._near_args)

    def _place(self, q: np.ndarray) -> None:
        """The geoms at configuration q (10)."""
        self._qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        self._com_done = False  # the Jacobians need mj_comPos at this q (done on demand)

    def contacts(self, q: np.ndarray) -> Contacts:
        """The close pairs at configuration q (10): each pair's closest points."""
        m, d = self.model, self.data
        self._place(q)
        if not self._g1.size:
            return _NO_CONTACTS
        near = self._near()
        dist, p1, p2, keep = [], [], [], []
        ft = self._fromto
        for k in near.tolist():
            margin = float(self._margin[k])
            dk = mujoco.mj_geomDistance(m, d, int(self._g1[k]), int(self._g2[k]), margin, ft)
            if dk < margin:
                dist.append(dk)
                p1.append(ft[:3].copy())
                p2.append(ft[3:].copy())
                keep.append(k)
        if not keep:
            return _NO_CONTACTS
        dist_m, p1_m, p2_m = np.array(dist), np.array(p1), np.array(p2)
        gap = p2_m - p1_m
        sep = np.where(np.abs(dist_m) > 1e-9, dist_m, 1.0)[:, None]
        normal = gap / sep
        # touching (d ~ 0): the witness points coincide; the centres' direction instead
        touch = np.abs(dist_m) <= 1e-9
        if touch.any():
            g1, g2 = self._g1[keep], self._g2[keep]
            axis = d.geom_xpos[g2] - d.geom_xpos[g1]
            normal[touch] = axis[touch]
        normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-12)[:, None]
        k = np.array(keep)
        return Contacts(dist_m, p1_m, p2_m, normal, self._g1[k], self._g2[k], self._is_self[k],
                        self._is_feature[k])  # fmt: skip

    def closest(self, q: np.ndarray) -> tuple[float, np.ndarray | None, float]:
        """At configuration q (10): the smallest robot-obstacle distance (m, NaN where no
        pair is within its margin) with its pair's witness points [p_1, p_2] (6, world;
        None with NaN), and the smallest self-pair distance (NaN likewise); a geom's
        features left out. The minima of :meth:`contacts`'s pairs, with the exact query
        made only for the pairs whose lower bound is below the smallest distance found
        so far (taken in the order of their bounds), not for every pair in range; a
        positive bound holds for the distance, a bound of 0 or less says nothing about
        how deep two geoms overlap, so such pairs are all queried."""
        m, d = self.model, self.data
        self._place(q)
        ft = self._fromto
        out: list = []
        for pairs in self._closest_groups:
            low = _lower_bounds(pairs, self._xpos, *self._near_args[:-1])
            best, witness = math.inf, None
            for i in np.argsort(low, kind="stable").tolist():
                if low[i] >= best and low[i] > 0.0:
                    break  # every pair left is apart by at least this much (a pair whose
                    # bound is not positive may overlap, by more than the bound says)
                k = int(pairs[i])
                margin = float(self._margin[k])
                if low[i] >= margin:
                    break
                dk = mujoco.mj_geomDistance(m, d, int(self._g1[k]), int(self._g2[k]), margin, ft)
                if dk < margin and dk < best:
                    best, witness = dk, ft.copy()
            out.append((best, witness) if witness is not None else (math.nan, None))
        (obstacle, witness), (own, _) = out
        return obstacle, witness, own

    def rate_rows(self, contacts: Contacts) -> np.ndarray:
        """k x nv: row i is n_i^T (J_2(p_2) - J_1(p_1)), so that dd_i/dt = row_i dq (at
        the configuration of the last :meth:`contacts` call)."""
        m, d = self.model, self.data
        if not self._com_done:
            mujoco.mj_comPos(m, d)  # mj_jac reads the dofs' motion axes
            self._com_done = True
        rows = np.zeros((len(contacts), self.nv))
        jac = self._jac
        for i in range(len(contacts)):
            for sign, geom, point in ((-1.0, contacts.geom1[i], contacts.p1_m[i]),
                                      (1.0, contacts.geom2[i], contacts.p2_m[i])):  # fmt: skip
                body = int(self.geom_body[geom])
                if body == 0:  # the world: an obstacle does not move
                    continue
                mujoco.mj_jac(m, d, jac, None, point, body)
                rows[i] += sign * (contacts.normal[i] @ jac)
        return rows

    def pair_name(self, contacts: Contacts, i: int) -> str:
        return f"{self.geom_names[contacts.geom1[i]]}|{self.geom_names[contacts.geom2[i]]}"


@numba.njit(cache=True)
def _lower_bound(k, xpos, g1, g2, rbound, o_pos, o_rot, o_half, o_plane, n_obstacle):
    """A lower bound on pair k's distance: a robot geom's bounding sphere against the
    obstacle's box (a cylinder by its box) or plane (its local z), two bounding spheres
    for a self pair (compiled)."""
    c = xpos[g1[k]]
    if k < n_obstacle:
        lx, ly, lz = 0.0, 0.0, 0.0
        for i in range(3):
            dc = c[i] - o_pos[k, i]
            lx += dc * o_rot[k, i, 0]
            ly += dc * o_rot[k, i, 1]
            lz += dc * o_rot[k, i, 2]
        if o_plane[k]:
            low = lz
        else:
            ex = max(abs(lx) - o_half[k, 0], 0.0)
            ey = max(abs(ly) - o_half[k, 1], 0.0)
            ez = max(abs(lz) - o_half[k, 2], 0.0)
            low = math.sqrt(ex * ex + ey * ey + ez * ez)
        return low - rbound[g1[k]]
    other = xpos[g2[k]]
    dx, dy, dz = c[0] - other[0], c[1] - other[1], c[2] - other[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) - rbound[g1[k]] - rbound[g2[k]]


@kernel((M, IV, IV, V, M, M3, M, BV, I8, V))
def _near_pairs(xpos, g1, g2, rbound, o_pos, o_rot, o_half, o_plane, n_obstacle, margin):
    """Indices of the pairs whose distance is not ruled out below their margin by
    :func:`_lower_bound` (compiled)."""
    out = np.empty(g1.size, np.int64)
    n = 0
    for k in range(g1.size):
        low = _lower_bound(k, xpos, g1, g2, rbound, o_pos, o_rot, o_half, o_plane, n_obstacle)
        if low < margin[k]:
            out[n] = k
            n += 1
    return out[:n]


@kernel((IV, M, IV, IV, V, M, M3, M, BV, I8))
def _lower_bounds(pairs, xpos, g1, g2, rbound, o_pos, o_rot, o_half, o_plane, n_obstacle):
    """:func:`_lower_bound` of each of ``pairs`` (compiled)."""
    out = np.empty(pairs.size)
    for i in range(pairs.size):
        out[i] = _lower_bound(pairs[i], xpos, g1, g2, rbound, o_pos, o_rot, o_half, o_plane,
                              n_obstacle)  # fmt: skip
    return out
