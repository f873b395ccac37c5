"""What the controller and the observer believe: the robot model and friction, perturbed.

The plant runs the true model; the controller and the observer get ``perturbed_robot``
and ``perturbed_friction``, drawn from the ``[realism]`` seed. They never see the true
parameters or the true force, only :class:`~wmm_qp.robot.interface.SensorReading`.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pinocchio as pin

from wmm_qp.robot import RobotModel
from wmm_qp.robot.friction import FrictionParams
from wmm_qp.sim.config import RealismConfig

# Independent random streams, one per use, all from the one [realism] seed.
STREAM_MASS, STREAM_FRICTION, STREAM_SENSORS, STREAM_JITTER = 1, 2, 3, 4


def realism_rng(cfg: RealismConfig, stream: int) -> np.random.Generator:
    return np.random.default_rng([int(cfg.seed), int(stream)])


def arm_bodies(model: mujoco.MjModel, root: str = "base_link") -> list[int]:
    """Ids of ``root`` and every body below it that has mass (the arm's links + handle)."""
    root_id = model.body(root).id
    out = []
    for b in range(model.nbody):
        a = b
        while a not in (0, root_id):
            a = model.body_parentid[a]
        if a == root_id and model.body_mass[b] > 0:
            out.append(b)
    return out


def _body_inertia(model: mujoco.MjModel, b: int, mass: float, com: np.ndarray, scale: float):
    """pinocchio Inertia of MuJoCo body b in its body frame (rotational part scaled)."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, model.body_iquat[b])
    R = R.reshape(3, 3)
    I_com = R @ np.diag(model.body_inertia[b] * scale) @ R.T
    return pin.Inertia(mass, com, I_com)


def perturbed_robot(robot: RobotModel, cfg: RealismConfig) -> RobotModel:
    """A copy of ``robot`` whose link masses and COMs are off, as the controller believes.

    Each arm body b (base_link .. bracelet_link and the handle) gets
    m_b' = (1 + s_b mass_error) m_b with s_b = +-1 drawn per body, its rotational inertia
    scaled by the same factor, and its COM moved by com_error_m in a random direction.
    Both the MuJoCo model and the pinocchio model of the copy are changed (pinocchio lumps
    fixed bodies into their joint, so each body's change is added to its joint's inertia
    through the body's placement); ``robot`` itself is left untouched.
    """
    rng = realism_rng(cfg, STREAM_MASS)
    est = copy.copy(robot)
    mj = copy.deepcopy(robot.mj_model)
    pm = pin.Model(robot.pin_model)
    bodies = arm_bodies(mj)
    signs = rng.choice((-1.0, 1.0), size=len(bodies))
    dirs = rng.normal(size=(len(bodies), 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for b, s, d in zip(bodies, signs, dirs, strict=True):
        name = mj.body(b).name
        factor = 1.0 + s * cfg.mass_error
        mass, com = float(mj.body_mass[b]), mj.body_ipos[b].copy()
        old = _body_inertia(mj, b, mass, com, 1.0)
        new = _body_inertia(mj, b, mass * factor, com + cfg.com_error_m * d, factor)
        frame = pm.frames[pm.getFrameId(name, pin.FrameType.BODY)]
        j = frame.parentJoint
        delta = (
            frame.placement.act(new).toDynamicParameters()
            - frame.placement.act(old).toDynamicParameters()
        )
        pm.inertias[j] = pin.Inertia.FromDynamicParameters(
            pm.inertias[j].toDynamicParameters() + delta
        )
        mj.body_mass[b] = mass * factor
        mj.body_ipos[b] = com + cfg.com_error_m * d
        mj.body_inertia[b] = mj.body_inertia[b] * factor
    mujoco.mj_setConst(mj, mujoco.MjData(mj))
    est.mj_model = mj
    est.pin_model = pm
    est.pin_data = pm.createData()
    est._arm_q = np.zeros(robot.nq)  # per-instance work buffers, not shared with robot
    est._arm_dq = np.zeros(robot.nq)
    return est


def perturbed_friction(true: FrictionParams, cfg: RealismConfig) -> FrictionParams:
    """The observer's friction parameters: each of f_c, f_s, f_v, v_s of each joint times
    (1 + s friction_error), s = +-1 drawn independently."""
    rng = realism_rng(cfg, STREAM_FRICTION)
    signs = rng.choice((-1.0, 1.0), size=(4, true.fc_nm.size))
    return true.scaled(1.0 + signs * cfg.friction_error)
