"""The plant's MuJoCo model: the robot file's model with its obstacles, in contact.

What touches what in the physics (MuJoCo's contype / conaffinity filter, and explicit
pairs):

- the robot file's ``[collision] geoms`` on the arm (every body an arm joint moves, the
  handle's included) against the floor and every obstacle;
- those on the mobile base (chassis, mast, wheels) against the obstacles only: the base
  has no vertical degree of freedom, its wheels stand on the floor by construction
  (the suspension's business, not a contact's);
- the ``[collision] self_pairs``, each as an explicit contact pair;
- nothing else: the robot's other geoms (the actuator rings) are for the eye.

Each collision geom belongs to one of the robot's ``CONTACT_PARTS`` slots, the run log's
``contact_force_n`` columns: the mobile base (slot 0), the link each arm joint moves
(1..7) and the handle (8, with the bodies it carries).
"""

from __future__ import annotations

import mujoco
import numpy as np

from wmm_qp.errors import WmmError
from wmm_qp.robot import N_ARM, RobotModel
from wmm_qp.robot.clearance import add_obstacles

N_CONTACT_PARTS = N_ARM + 2  # the base, the seven links, the handle
HANDLE_PART = N_ARM + 1
# contype / conaffinity bits: the floor, the obstacles
_FLOOR, _OBSTACLE = 1, 4


def plant_model(robot: RobotModel, obstacles=()) -> tuple[mujoco.MjModel, np.ndarray, list[str]]:
    """(the model, each geom's contact part (-1: none, an obstacle, the floor), the parts'
    names: the base's body, each arm joint's body, the handle's)."""
    params = robot.params
    spec = mujoco.MjSpec.from_file(str(params.mjcf_path))
    world = [g.name for g in spec.worldbody.geoms]  # the robot file's: the floor
    for g in spec.geoms:
        g.contype, g.conaffinity = 0, 0
    add_obstacles(spec, tuple(obstacles), contype=_OBSTACLE, conaffinity=0)
    for a, b in params.self_pairs:
        spec.add_pair(geomname1=a, geomname2=b)
    try:
        first = spec.compile()
        parts, names = _parts(first, robot)
        # set on the spec: the compiler gathers the bits per body for the broad phase
        by_name = {g.name: g for g in spec.geoms}
        for name in world:
            by_name[name].contype = _FLOOR
        for name in params.collision_geoms:
            by_name[name].conaffinity = _OBSTACLE | (_FLOOR if parts[first.geom(name).id] else 0)
        model = spec.compile()
    except ValueError as exc:
        raise WmmError(f"the robot with its obstacles does not compile: {exc}") from exc
    return model, parts, names


def contact_part_names(robot: RobotModel) -> list[str]:
    """The names of the contact parts (the run log's ``contact_force_n`` columns)."""
    return _parts(robot.mj_model, robot)[1]


def _parts(model: mujoco.MjModel, robot: RobotModel) -> tuple[np.ndarray, list[str]]:
    """Each geom's contact part: 0 the base, j (1..7) the body arm joint j moves and what
    it carries short of the handle, 8 the handle's subtree; -1 a world geom."""
    params = robot.params
    joint_body = {
        int(model.jnt_bodyid[model.joint(n).id]): j + 1 for j, n in enumerate(params.arm_joints)
    }
    handle = model.body(params.handle_body).id
    body_part = np.zeros(model.nbody, dtype=int)
    for b in range(1, model.nbody):
        a = b
        while a != 0 and a != handle and a not in joint_body:
            a = int(model.body_parentid[a])
        body_part[b] = HANDLE_PART if a == handle else joint_body.get(a, 0)
    body_part[0] = -1
    parts = body_part[model.geom_bodyid]
    base = int(model.jnt_bodyid[model.joint(params.base_joints[0]).id])
    names = [model.body(base).name]
    names += [model.body(b).name for b, _ in sorted(joint_body.items(), key=lambda kv: kv[1])]
    names.append(params.handle_body)
    return parts, names
