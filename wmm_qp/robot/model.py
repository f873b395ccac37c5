"""The wheeled mobile manipulator: one MJCF file loaded by MuJoCo and pinocchio, its
parameters, and the kinematic and arm-dynamic quantities of paper sec. 2 and 3.

Conventions (used everywhere in wmm_qp):

- q = [x_b, y_b, theta_b, q_1 .. q_7] (m, m, rad, rad...), the paper's ordering.
- Jacobians are 6-row [linear; angular], both in the world frame at the
  end-effector origin (pinocchio's LOCAL_WORLD_ALIGNED): dx = J(q) dq.
- u = [w_fl, w_fr, w_bl, w_br, dq_1 .. dq_7]: wheel-space velocity, dx = J_u(q) u.
- Arm dynamics (M, C dq, g) are of the arm alone on a base at rest (Assumption 1):
  functions of q_m and dq_m, in Nm and kg m^2.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from wmm_qp.compiled import M, kernel
from wmm_qp.errors import RobotFileError
from wmm_qp.paths import DEFAULT_ROBOT, ROBOTS_DIR  # noqa: F401
from wmm_qp.robot.mecanum import MecanumBase
from wmm_qp.robot.params import N_ARM, N_BASE, N_WHEELS, RobotParams  # noqa: F401

# MuJoCo writes its warnings (e.g. an unstable simulation) into MUJOCO_LOG.TXT in the
# working directory; the plant reports them itself (PlantDivergedError), so no file.
_log_config = mujoco.MjLogConfig.get()
_log_config.logto_file = False
_log_config.set()


class RobotModel:
    """The robot: MuJoCo model, pinocchio model (from the same MJCF) and the kinematics.

    Pinocchio does the kinematics and arm dynamics (it is fast and has derivatives);
    MuJoCo is the simulated plant and the cross-check.
    """

    def __init__(self, robot_file: str | Path = DEFAULT_ROBOT) -> None:
        self.params = RobotParams.load(robot_file)
        mjcf = self.params.mjcf_path
        try:
            self.mj_model = mujoco.MjModel.from_xml_path(str(mjcf))
        except ValueError as exc:
            raise RobotFileError(mjcf, f"MuJoCo cannot load it: {exc}") from exc
        try:
            self.pin_model = pin.buildModelFromMJCF(str(mjcf))
        except Exception as exc:  # pinocchio raises plain RuntimeError / ValueError
            raise RobotFileError(mjcf, f"pinocchio cannot load it: {exc}") from exc
        self.pin_data = self.pin_model.createData()
        self._check_consistency()
        self.base = MecanumBase(self.params.wheel_radius_m, self.params.l1_m, self.params.l2_m)
        self.ee_frame_id = self.pin_model.getFrameId(self.params.ee_frame)
        self.nq = N_BASE + N_ARM
        self.n_base, self.n_arm, self.n_wheels = N_BASE, N_ARM, N_WHEELS
        self.q0 = self.params.q0.copy()
        self.q_lower, self.q_upper = self._joint_limits()
        self.joint_names = tuple(self.params.base_joints) + tuple(self.params.arm_joints)
        self._arm_q = np.zeros(self.nq)
        self._arm_dq = np.zeros(self.nq)
        self._kin = _KinematicsCache(self)

    # ---- loading -------------------------------------------------------------------
    def _check_consistency(self) -> None:
        mjcf, m = self.params.mjcf_path, self.mj_model
        names = list(self.params.base_joints) + list(self.params.arm_joints)
        if m.nq != len(names) or m.nv != len(names):
            raise RobotFileError(mjcf, f"expected {len(names)} joints, MuJoCo has nq={m.nq}")
        for i, name in enumerate(names):
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0 or m.jnt_qposadr[jid] != i:
                raise RobotFileError(mjcf, f"joint {name!r} missing or not at position {i}")
        if self.pin_model.nq != m.nq or self.pin_model.nv != m.nv:
            raise RobotFileError(mjcf, "pinocchio and MuJoCo disagree on the joint count")
        for body in (self.params.ee_frame, self.params.handle_body):
            if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body) < 0:
                raise RobotFileError(mjcf, f"body {body!r} not found")
            if not self.pin_model.existFrame(body):
                raise RobotFileError(mjcf, f"pinocchio has no frame {body!r}")
        named = {m.geom(g).name for g in range(m.ngeom)} - {""}
        listed = list(self.params.collision_geoms) + [g for p in self.params.self_pairs for g in p]
        for geom in listed:
            if geom not in named:
                raise RobotFileError(
                    self.params.path, f"[collision] names geom {geom!r}, which the model has not"
                )

    def _joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.full(self.nq, -np.inf)
        hi = np.full(self.nq, np.inf)
        m = self.mj_model
        for j in range(m.njnt):
            if m.jnt_limited[j]:
                adr = m.jnt_qposadr[j]
                lo[adr], hi[adr] = m.jnt_range[j]
        return lo, hi

    # ---- kinematics (full q, 10) ---------------------------------------------------
    # The last configuration's results are kept (_KinematicsCache): in one control tick
    # the reference, the observer and the log ask for the same q. A hit returns copies
    # of exactly the numbers the computation gave, so results are bit-identical.
    def _cache(self) -> _KinematicsCache:
        c = self._kin
        # a shallow copy (plant.realism.perturbed_robot) or a swapped model gets its own
        if c.owner is not self or c.model is not self.pin_model or c.data is not self.pin_data:
            c = self._kin = _KinematicsCache(self)
        return c

    def _keep_pose(self, c: _KinematicsCache, key: bytes) -> None:
        """Keep the end-effector placement pinocchio's data now holds, as fk's result: one
        copy out of pinocchio (the 4x4 homogeneous matrix; translation and rotation
        copied apart cost three), its exact numbers."""
        H = c.oMf[self.ee_frame_id].homogeneous
        c.pos, c.rot, c.fk_key = H[:3, 3], H[:3, :3], key

    def _fk_update(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.pin_model, self.pin_data, q)
        pin.updateFramePlacement(self.pin_model, self.pin_data, self.ee_frame_id)

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position (m, world) and rotation matrix (world <- ee)."""
        q = np.asarray(q, dtype=float)
        c = self._cache()
        key = q.tobytes()
        if key != c.fk_key:
            self._fk_update(q)
            self._keep_pose(c, key)
        return c.pos.copy(), c.rot.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """The generalized Jacobian J(q) (6x10), world-aligned at the end effector."""
        return self.jacobian_kept(q).copy()

    def jacobian_kept(self, q: np.ndarray) -> np.ndarray:
        """:meth:`jacobian` without the copy: the kept array itself, for a caller that
        reads it at once and neither writes nor keeps it (the observer's force map)."""
        q = np.asarray(q, dtype=float)
        c = self._cache()
        key = q.tobytes()
        if key != c.jac_key:
            # a fresh array from pinocchio (not a view of its data): kept as it is
            c.J = pin.computeFrameJacobian(
                self.pin_model, self.pin_data, q, self.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
            )
            c.jac_key = key
            if key != c.fk_key:
                # the same forward pass placed the frame: fk(q) is known too (the very
                # numbers forwardKinematics + updateFramePlacement give; test_robot.py)
                self._keep_pose(c, key)
        return c.J

    def base_constraint(self, q: np.ndarray) -> np.ndarray:
        """P(q_b) = J_I(theta_b) J_B (3x4), eq. 31."""
        return self.base.P(float(np.asarray(q)[2]))

    def wheel_jacobian(self, q: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
        """J_u(q) = [J_b P(q_b), J_m] (6x11), eq. 1."""
        if J is None:
            J = self.jacobian(q)
        return np.hstack([J[:, :N_BASE] @ self.base_constraint(q), J[:, N_BASE:]])

    def arm_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J_m (6x7): the arm columns of J, world-aligned at the end effector."""
        return self.jacobian(q)[:, N_BASE:]

    def wheel_to_joint_velocity(self, u: np.ndarray, q: np.ndarray) -> np.ndarray:
        """dq (10) from the wheel-space velocity u (11)."""
        u = np.asarray(u, dtype=float)
        return np.concatenate([self.base_constraint(q) @ u[:N_WHEELS], u[N_WHEELS:]])

    def joint_to_wheel_velocity(self, dq: np.ndarray, q: np.ndarray) -> np.ndarray:
        """u (11) realising dq (10) exactly (the mecanum base is holonomic)."""
        dq = np.asarray(dq, dtype=float)
        u = np.empty(N_WHEELS + N_ARM)
        u[:N_WHEELS] = self.base.wheel_speeds(dq[:N_BASE], float(np.asarray(q)[2]))
        u[N_WHEELS:] = dq[N_BASE:]
        return u

    def wheel_matrix(self, theta_b: float) -> np.ndarray:
        """B (4x3) = J_B^+ J_I(theta_b)^T: the wheel speeds u_b = B dq_b (eq. 31)."""
        return self.base.wheel_matrix(theta_b)

    # ---- arm dynamics (q_m, dq_m: 7) -------------------------------------------------
    def _arm_state(self, q_m: np.ndarray, dq_m: np.ndarray | None = None) -> tuple:
        self._arm_q[N_BASE:] = q_m
        if dq_m is not None:
            self._arm_dq[N_BASE:] = dq_m
        return self._arm_q, self._arm_dq

    def mass_matrix(self, q_m: np.ndarray) -> np.ndarray:
        """M(q_m) (7x7, kg m^2) of the arm."""
        q, _ = self._arm_state(q_m)
        return arm_mass(pin.crba(self.pin_model, self.pin_data, q))

    def gravity(self, q_m: np.ndarray) -> np.ndarray:
        """g(q_m) (7, Nm): generalized gravity force, tau = M ddq + C dq + g."""
        q, _ = self._arm_state(q_m)
        return pin.computeGeneralizedGravity(self.pin_model, self.pin_data, q)[N_BASE:].copy()

    def coriolis_times_dq(self, q_m: np.ndarray, dq_m: np.ndarray) -> np.ndarray:
        """C(q_m, dq_m) dq_m (7, Nm)."""
        q, dq = self._arm_state(q_m, dq_m)
        nle = pin.nonLinearEffects(self.pin_model, self.pin_data, q, dq)
        g = pin.computeGeneralizedGravity(self.pin_model, self.pin_data, q)
        return (nle - g)[N_BASE:].copy()

    def coriolis_matrix(self, q_m: np.ndarray, dq_m: np.ndarray) -> np.ndarray:
        """C(q_m, dq_m) (7x7) with dM/dt - 2C skew-symmetric."""
        q, dq = self._arm_state(q_m, dq_m)
        C = pin.computeCoriolisMatrix(self.pin_model, self.pin_data, q, dq)
        return C[N_BASE:, N_BASE:].copy()

    def handle_mass_kg(self) -> float:
        """Mass of the handle body (F/T sensor + grip), read from the MJCF."""
        return float(self.mj_model.body(self.params.handle_body).mass[0])


class _KinematicsCache:
    """The last fk and Jacobian results of one RobotModel, keyed by q's bytes, and the
    handle on its pinocchio data's frame placements (fetched once: a fetch costs as much
    as the copy out of it)."""

    __slots__ = ("owner", "model", "data", "oMf", "fk_key", "pos", "rot", "jac_key", "J")

    def __init__(self, owner: RobotModel) -> None:
        self.owner, self.model, self.data = owner, owner.pin_model, owner.pin_data
        self.oMf = owner.pin_data.oMf
        self.fk_key = self.jac_key = None
        self.pos = self.rot = self.J = None


def arm_mass(M_full: np.ndarray) -> np.ndarray:
    """The arm's block (7x7) of crba's M (nv x nv; crba fills its upper triangle),
    symmetric, as a new array (pinocchio's M is not written)."""
    out = np.empty((N_ARM, N_ARM))
    arm_block(M_full, out)
    return out


@kernel((M, M))
def arm_block(M_full, out):  # pragma: no cover - compiled
    """out (7x7) = the arm's block of crba's upper-triangular M_full, mirrored:
    out[i, j] = M_full[N_BASE + min(i, j), N_BASE + max(i, j)]. The + 0.0 makes a -0.0
    entry +0.0, as np.triu(M) + np.triu(M, 1).T does."""
    for i in range(N_ARM):
        for j in range(i, N_ARM):
            v = M_full[N_BASE + i, N_BASE + j] + 0.0
            out[i, j] = v
            out[j, i] = v


def load_robot(robot_file: str | Path = DEFAULT_ROBOT) -> RobotModel:
    """Load a robot description, raising RobotFileError with a one-line message."""
    return RobotModel(robot_file)
