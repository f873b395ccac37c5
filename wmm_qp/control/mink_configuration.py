"""A tick's configuration as a ``mink.Configuration``: the one place the stack's mink elements
(:mod:`wmm_qp.control.objectives.mink_task`, :mod:`wmm_qp.control.constraints.mink_limit`)
read the robot from.

The robot file's MJCF moves the base by two slide joints along the world's x and y and a
hinge about z, then the arm's seven hinges, in the order of our q. MuJoCo's qpos of it is
our q and its qvel our dq, entry by entry (nq = nv = 10):

    qpos = q = [x_b, y_b, theta_b, q_1 .. q_7]    (m, m, rad, rad ...)
    qvel = dq                                      (m/s, m/s, rad/s, rad/s ...)

and mink's step, integrated by ``mj_integratePos``, is dq_step = v dt with v = dq. A mink
model of another joint layout (a free joint, other joints or another order) has no such
mapping and is refused.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from wmm_qp.errors import WmmError
from wmm_qp.robot.clearance import add_obstacles

if TYPE_CHECKING:
    import mink

_COLLIDES = 1  # contype and conaffinity of the geoms a mink collision limit may pair
_SLIDE_OR_HINGE = (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))


def mink_model(robot, obstacles: tuple = ()) -> mujoco.MjModel:
    """The robot file's model for mink: its ``[collision]`` geoms and the obstacles
    (``obstacle/<name>``) may collide (contype = conaffinity = 1), the model's other geoms
    not. mink's ``CollisionAvoidanceLimit`` only pairs geoms that may collide, and the
    robot file's model has every geom out of contact."""
    spec = mujoco.MjSpec.from_file(str(robot.params.mjcf_path))
    for g in spec.geoms:
        g.contype, g.conaffinity = 0, 0
    add_obstacles(spec, tuple(obstacles), contype=_COLLIDES, conaffinity=_COLLIDES)
    by_name = {g.name: g for g in spec.geoms}
    for name in robot.params.collision_geoms:
        by_name[name].contype, by_name[name].conaffinity = _COLLIDES, _COLLIDES
    return spec.compile()


def check_model(model: mujoco.MjModel, robot) -> None:
    """WmmError unless ``model`` has the robot's joints, slide or hinge, in q's order."""
    names = [model.joint(j).name for j in range(model.njnt)]
    simple = all(int(t) in _SLIDE_OR_HINGE for t in model.jnt_type)
    if names != list(robot.joint_names) or not simple or model.nq != model.nv:
        raise WmmError(
            f"a mink model for this robot needs its joints {', '.join(robot.joint_names)}"
            f" (slide or hinge, in that order); this one has {', '.join(names) or 'none'}"
            " (build it with wmm_qp.control.mink_configuration.mink_model(robot))"
        )


class MinkConfiguration:
    """A ``mink.Configuration`` of ``model`` at a tick's q (qpos = q, module docstring),
    updated (forward kinematics) when q changes."""

    def __init__(self, model: mujoco.MjModel, robot) -> None:
        import mink

        check_model(model, robot)
        self.model = model
        self.configuration = mink.Configuration(model)
        self._q = np.full(model.nq, np.nan)

    @classmethod
    def of(
        cls, mink_object: object, robot, model: mujoco.MjModel | None = None
    ) -> MinkConfiguration:
        """The configuration a mink task or limit is evaluated at: of ``model``, else of
        the object's own ``model`` where it has one, else of :func:`mink_model`."""
        if model is None:
            model = getattr(mink_object, "model", None)
        return cls(model if model is not None else mink_model(robot), robot)

    def at(self, q: np.ndarray) -> mink.Configuration:
        """The configuration at the tick's q (10: m, m, rad, rad ...), updated when it moved."""
        if not np.array_equal(q, self._q):
            self.configuration.update(q)
            self._q = np.array(q, dtype=float)
        return self.configuration

    def at_q(self, q: np.ndarray) -> mink.Configuration:
        """A configuration of its own at q (a target's, not the tick's)."""
        import mink

        return mink.Configuration(self.model, np.asarray(q, dtype=float))
