"""Clearances between the robot and its surroundings, and between its own links.

One MuJoCo model holds the robot (from its MJCF) and the obstacles (a task file's
``[[obstacles]]``); MuJoCo's collision pipeline (``mj_collision``: broad phase, then the
primitive pairs' exact distance) reports every pair closer than a margin in one call:

- robot geom against obstacle (the robot file's ``[collision] geoms``), within
  ``margin_m``;
- the robot file's ``[collision] self_pairs``, within ``self_margin_m``.

Each close pair gives its signed distance d (negative: penetrating) and witness points
p_1, p_2 on the two surfaces, with n the unit normal from geom 1 to geom 2, so that
p_2 - p_1 = d n. The distance's rate along a motion dq is (to first order; the witness
points slide on the surfaces, which changes d only at second order)

    dd/dt = n^T (J_2(p_2) - J_1(p_1)) dq,

J_i(p) the world-frame Jacobian of the point p fixed to geom i's body (zero for an
obstacle). Nothing here changes the simulated physics: the obstacles are not in the
plant's contact model, so a collision is measured, not simulated.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from wmm_qp.errors import WmmError
from wmm_qp.robot.obstacle import Obstacle

_ROBOT_BIT, _OBSTACLE_BIT = 2, 2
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


@dataclass
class Contacts:
    """The close pairs of one configuration (k of them): distances (m), witness points
    (k x 3, world), the unit normal from point 1 to point 2, and the geoms' ids and
    bodies; ``is_self``: a self-collision pair."""

    dist_m: np.ndarray
    p1_m: np.ndarray
    p2_m: np.ndarray
    normal: np.ndarray
    geom1: np.ndarray
    geom2: np.ndarray
    is_self: np.ndarray

    def __len__(self) -> int:
        return self.dist_m.shape[0]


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
        robot_geoms = set(params.collision_geoms)
        for g in spec.geoms:
            on = g.name in robot_geoms and bool(self.obstacles)
            g.contype, g.conaffinity, g.margin = (_ROBOT_BIT if on else 0), 0, 0.0
        add_obstacles(spec, self.obstacles, contype=0, conaffinity=_OBSTACLE_BIT,
                      margin=float(margin_m))  # fmt: skip
        if self_margin_m > 0:
            for a, b in params.self_pairs:
                spec.add_pair(geomname1=a, geomname2=b, margin=float(self_margin_m))
        try:
            self.model = spec.compile()
        except ValueError as exc:
            raise WmmError(f"the robot with its obstacles does not compile: {exc}") from exc
        m = self.model
        # a robot body's parent may be the world, where the obstacles are
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
        # the convex solver (cylinders) to well below a millimetre per second of rate error
        m.opt.ccd_tolerance, m.opt.ccd_iterations = _CCD_TOLERANCE, _CCD_ITERATIONS
        self.data = mujoco.MjData(m)
        self.nv = m.nv
        names = [m.geom(g).name for g in range(m.ngeom)]
        self.geom_names = tuple(n.removeprefix("obstacle/") for n in names)
        self.is_obstacle = np.array([n.startswith("obstacle/") for n in names])
        self.geom_body = np.array(m.geom_bodyid)
        self._jac = np.zeros((3, m.nv))
        self._q = None

    def contacts(self, q: np.ndarray) -> Contacts:
        """The close pairs at configuration q (10): each pair's closest points."""
        m, d = self.model, self.data
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        self._q = None  # the Jacobians need mj_comPos at this q (done on demand)
        c = d.contact
        n = d.ncon
        if n == 0:
            empty = np.zeros((0, 3))
            none = np.zeros(0, dtype=int)
            return Contacts(np.zeros(0), empty, empty, empty, none, none, np.zeros(0, bool))
        dist, g1, g2 = c.dist[:n], c.geom1[:n], c.geom2[:n]
        # the closest point of each pair (a box face gives one contact per corner)
        order = np.lexsort((dist, g2, g1))
        first = np.ones(n, dtype=bool)
        first[1:] = (g1[order][1:] != g1[order][:-1]) | (g2[order][1:] != g2[order][:-1])
        keep = order[first]
        dist, g1, g2 = dist[keep], g1[keep], g2[keep]
        pos, normal = c.pos[keep], c.frame[keep, :3]
        half = 0.5 * dist[:, None] * normal
        is_self = ~(self.is_obstacle[g1] | self.is_obstacle[g2])
        return Contacts(dist, pos - half, pos + half, normal, g1, g2, is_self)

    def rate_rows(self, contacts: Contacts) -> np.ndarray:
        """k x nv: row i is n_i^T (J_2(p_2) - J_1(p_1)), so that dd_i/dt = row_i dq (at
        the configuration of the last :meth:`contacts` call)."""
        m, d = self.model, self.data
        if self._q is None:
            mujoco.mj_comPos(m, d)  # mj_jac reads the dofs' motion axes
            self._q = True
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
