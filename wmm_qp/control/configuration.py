"""The configuration a control tick is computed from: the robot at the measured q, moving
at the previous command, with the estimated force on its end effector.

A :class:`Configuration` is made once per tick by the controller and read by every
objective and constraint of the stack; none of them writes into it. What an element
needs of the tick's other inputs (the admittance's reference twist) it is given by the
controller (``set_twist``), not through the configuration. Each derived quantity (any
frame's Jacobian, the static torque and its derivative) is computed the first time
something reads it and kept for the tick, so a quantity nobody reads costs nothing.

Conventions: q = [x_b, y_b, theta_b, q_1..q_7]; J (6 x 10) is [linear; angular] in the
world frame at the end-effector origin (pinocchio's LOCAL_WORLD_ALIGNED), dx = J dq;
f_ext (N, world) is the force acting ON the robot at the end effector.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from wmm_qp.compiled import M, V, kernel
from wmm_qp.errors import UnknownChoiceError
from wmm_qp.robot.model import N_BASE


class cached_property:  # noqa: N801 - reads like functools' (which takes a lock per read)
    """Computed on first read, then a plain attribute of the instance."""

    def __init__(self, fn) -> None:
        self.fn, self.name = fn, fn.__name__
        self.__doc__ = fn.__doc__

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.fn(obj)
        return value


class Kinematics:
    """A controller's pinocchio work area: its model's data and its frames.

    Configurations of one controller share it; a configuration copies out of it what it
    keeps."""

    def __init__(self, robot) -> None:
        self.robot = robot
        self.model = robot.pin_model
        self.data = robot.pin_model.createData()
        self.frame_id = robot.ee_frame_id
        self.ee_frame = robot.pin_model.frames[self.frame_id].name
        self.joint_id = robot.pin_model.frames[self.frame_id].parentJoint
        self.nq = robot.nq
        self._fext = [pin.Force.Zero() for _ in range(robot.pin_model.njoints)]
        self._zero_force = pin.Force.Zero()  # pinocchio copies each force it is given
        self._p_x_f = np.empty(3)
        # per frame id: the data's placements of the frame and its joint, by reference (an
        # index into pinocchio's vectors costs more than the copy)
        self._placements: dict[int, tuple] = {}

    def frame_id_of(self, frame: str | None) -> int:
        """The model's id of ``frame`` (None: the end effector); UnknownChoiceError
        listing the frames otherwise."""
        if frame is None or frame == self.ee_frame:
            return self.frame_id
        if not self.model.existFrame(frame):
            names = sorted(f.name for f in self.model.frames)
            raise UnknownChoiceError("frame", frame, names)
        return self.model.getFrameId(frame)

    def jacobian(self, q: np.ndarray, fid: int) -> tuple[np.ndarray, np.ndarray, pin.SE3]:
        """(J (6x10), the frame's position (m, world), placement of its joint) at q; the
        frame's rotation at q is then :meth:`frame_rotation`, until another call."""
        views = self._placements.get(fid)
        if views is None:
            joint = self.model.frames[fid].parentJoint
            views = self._placements[fid] = (self.data.oMf[fid], self.data.oMi[joint])
        J = pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        return J, views[0].translation.copy(), views[1].copy()

    def frame_rotation(self, fid: int) -> np.ndarray:
        """The frame's rotation (3x3, world <- frame) at the q of the last ``jacobian``."""
        return self.data.oMf[fid].rotation.copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (10): the generalized gravity force."""
        return pin.computeGeneralizedGravity(self.model, self.data, q)

    def static_torque_derivative(
        self, q: np.ndarray, f: np.ndarray, J: np.ndarray, p_ee: np.ndarray, oMj: pin.SE3
    ) -> np.ndarray:
        """d tau_s/dq (7x10) at q for the world-fixed end-effector force f (N).

        pinocchio's static-torque derivative holds f fixed in the joint's local frame; a
        world-fixed f adds -J_lin^T [f]x J_ang (the force does not turn with the link)."""
        jid = self.joint_id
        _cross(p_ee, f, self._p_x_f)
        self._fext[jid] = oMj.actInv(pin.Force(f, self._p_x_f))
        dtau = pin.computeStaticTorqueDerivatives(self.model, self.data, q, self._fext)
        self._fext[jid] = self._zero_force
        out = np.empty((dtau.shape[0] - N_BASE, dtau.shape[1]))
        _world_force_term(dtau, J, f, out)
        return out


@kernel((V, V, V))
def _cross(p, f, out):  # pragma: no cover - compiled
    """out = p x f, written out (np.cross's axis handling costs more than it)."""
    out[0] = p[1] * f[2] - p[2] * f[1]
    out[1] = p[2] * f[0] - p[0] * f[2]
    out[2] = p[0] * f[1] - p[1] * f[0]


@kernel((M, M, V, M))
def _world_force_term(dtau, J, f, out):  # pragma: no cover - compiled
    """out = (dtau - J_lin^T [f]x J_ang)[N_BASE:] (compiled: five numpy calls in one),
    summed in numpy's order: (J_lin^T [f]x) first, then times J_ang."""
    n = J.shape[1]
    f0, f1, f2 = f[0], f[1], f[2]
    sk = np.array([[0.0, -f2, f1], [f2, 0.0, -f0], [-f1, f0, 0.0]])
    for i in range(N_BASE, n):
        t0 = J[0, i] * sk[0, 0] + J[1, i] * sk[1, 0] + J[2, i] * sk[2, 0]
        t1 = J[0, i] * sk[0, 1] + J[1, i] * sk[1, 1] + J[2, i] * sk[2, 1]
        t2 = J[0, i] * sk[0, 2] + J[1, i] * sk[1, 2] + J[2, i] * sk[2, 2]
        for k in range(n):
            out[i - N_BASE, k] = dtau[i, k] - (t0 * J[3, k] + t1 * J[4, k] + t2 * J[5, k])


class Configuration:
    """The robot at one tick, as every objective and constraint reads it (read-only).

    Given: ``q`` (10, measured), ``dq`` (10, the previous command: the velocity the robot
    is moving at), ``wheel_speed_rad_s`` (4, that command's wheel speeds; None: B dq_b at
    this heading), ``f_ext_world_n`` (3, the estimated force on the robot at the end
    effector, which every static-torque query holds), ``f_rate_world_n_s`` (3, its
    filtered rate; None where not estimated), ``tau_m_nm`` (7, the measured arm torques,
    or None).

    Queries, each computed on first use and kept for the tick: any frame's Jacobian,
    position and rotation (:meth:`frame_jacobian`, :meth:`frame_position_world_m`,
    :meth:`frame_rotation`; None: the end effector), the static torque tau_s (7, g(q) -
    J_m^T f_ext), its rate (-J_m^T df_ext/dt at fixed q), its derivative d tau_s/dq (7x10,
    f_ext fixed in the world), the wheel matrix (4x3, u_b = B dq_b), and what an element
    derives itself (:meth:`cached`)."""

    def __init__(
        self,
        kinematics: Kinematics,
        q: np.ndarray,
        dq: np.ndarray | None = None,
        *,
        f_ext_world_n: np.ndarray | None = None,
        f_rate_world_n_s: np.ndarray | None = None,
        wheel_speed_rad_s: np.ndarray | None = None,
        tau_m_nm: np.ndarray | None = None,
    ) -> None:
        self.kinematics = kinematics
        self.robot = kinematics.robot
        self.q = q
        self.dq = np.zeros(kinematics.nq) if dq is None else dq
        self.f_ext_world_n = np.zeros(3) if f_ext_world_n is None else f_ext_world_n
        self.f_rate_world_n_s = f_rate_world_n_s
        self._wheel = wheel_speed_rad_s
        self.tau_m_nm = tau_m_nm
        self._frames: dict[int, tuple] = {}  # id: (J, position, joint placement, rotation)
        self._cache: dict = {}

    def with_velocity(self, dq: np.ndarray, wheel_speed_rad_s: np.ndarray | None) -> Configuration:
        """The same configuration (its computed quantities kept) at another velocity."""
        other = copy.copy(self)
        other.dq = dq
        other._wheel = wheel_speed_rad_s
        other.__dict__.pop("wheel_speed_rad_s", None)
        return other

    def cached(self, key: object, compute: Callable[[], object]) -> object:
        """``compute()``, once per configuration and ``key`` (an element's own derived
        quantity shared by the elements that read it, e.g. FEAE's value)."""
        try:
            return self._cache[key]
        except KeyError:
            value = self._cache[key] = compute()
            return value

    # ---- frames --------------------------------------------------------------------
    def _frame(self, frame: str | None) -> tuple:
        kin = self.kinematics
        fid = kin.frame_id_of(frame)
        found = self._frames.get(fid)
        if found is None:
            # the rotation is read now: the work area is shared with other configurations
            J, p, oMj = kin.jacobian(self.q, fid)
            found = self._frames[fid] = (J, p, oMj, kin.frame_rotation(fid))
        return found

    def frame_jacobian(self, frame: str | None = None) -> np.ndarray:
        """J (6x10): [linear; angular] twist of ``frame`` in the world frame at its origin
        (pinocchio's LOCAL_WORLD_ALIGNED), dx = J dq."""
        return self._frame(frame)[0]

    def frame_position_world_m(self, frame: str | None = None) -> np.ndarray:
        """The origin of ``frame`` (3, m, world)."""
        return self._frame(frame)[1]

    def frame_rotation(self, frame: str | None = None) -> np.ndarray:
        """The rotation of ``frame`` (3x3, world <- frame)."""
        return self._frame(frame)[3]

    @cached_property
    def J(self) -> np.ndarray:
        """The end effector's Jacobian (``frame_jacobian()``)."""
        return self._frame(None)[0]

    @cached_property
    def wheel_matrix(self) -> np.ndarray:
        return self.robot.wheel_matrix(float(self.q[2]))

    @cached_property
    def wheel_speed_rad_s(self) -> np.ndarray:
        """The previous command's wheel speeds (given, or B dq_b at this heading)."""
        if self._wheel is not None:
            return self._wheel
        return self.wheel_matrix @ self.dq[:N_BASE]

    # ---- statics -------------------------------------------------------------------
    @cached_property
    def tau_s_nm(self) -> np.ndarray:
        jl = self.J[:3]
        g = self.kinematics.gravity(self.q)
        return (g - jl.T @ self.f_ext_world_n)[N_BASE:]

    @property
    def tau_servo_nm(self) -> np.ndarray:
        """The torque the arm's servos apply now (7, Nm): the measured one where the robot
        gives it (it holds the servo's lag: the torque of an acceleration still under
        way), else the quasi-static model's tau_s."""
        return self.tau_s_nm if self.tau_m_nm is None else self.tau_m_nm

    @cached_property
    def tau_held_nm(self) -> np.ndarray:
        """The torque the arm holds (7, Nm), the larger in magnitude of the quasi-static
        model's tau_s and the measured one, joint by joint: where the estimate lags a
        growing load (a stumble), the joint already carries more than tau_s says."""
        if self.tau_m_nm is None:
            return self.tau_s_nm
        return np.where(np.abs(self.tau_m_nm) > np.abs(self.tau_s_nm), self.tau_m_nm,
                        self.tau_s_nm)  # fmt: skip

    @cached_property
    def tau_s_rate_nm_s(self) -> np.ndarray:
        if self.f_rate_world_n_s is None:
            return np.zeros(self.robot.n_arm)
        return -(self.J[:3].T @ self.f_rate_world_n_s)[N_BASE:]

    @cached_property
    def dtau_s_dq(self) -> np.ndarray:
        return self._dtau_at(self.f_ext_world_n)

    def static_torque_at(
        self, f_world_n: np.ndarray, derivative: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(tau_s (7, Nm), d tau_s/dq (7x10) or None) at this q for another end-effector
        force f (N, world, on the robot; e.g. a rated load). tau_s is linear in f:
        tau_s(f) = tau_s(f_ext) - J_m^T (f - f_ext)."""
        f = np.asarray(f_world_n, dtype=float)
        tau = self.tau_s_nm - (self.J[:3].T @ (f - self.f_ext_world_n))[N_BASE:]
        return tau, (self._dtau_at(f) if derivative else None)

    def _dtau_at(self, f: np.ndarray) -> np.ndarray:
        J, p, oMj, _ = self._frame(None)
        return self.kinematics.static_torque_derivative(self.q, f, J, p, oMj)
