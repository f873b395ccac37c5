"""The state a control tick is computed from: the robot's kinematic and static state at the
measured q with the estimated force, and the tick's inputs (the reference twist, the
previous command).

A :class:`TickState` is made once per tick by the controller and read by every objective
and constraint of the stack; none of them writes into it. Each derived quantity (the
Jacobian, the static torque and its derivative, FEAE's value and gradient) is computed
the first time something reads it and kept for the tick, so a quantity nobody reads
costs nothing.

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
from wmm_qp.robot.model import N_BASE

FeaeSource = Callable[[np.ndarray, np.ndarray], tuple[object, np.ndarray]]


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
    """A controller's pinocchio work area: its model's data and the end-effector frame.

    TickStates of one controller share it; a state copies out of it what it keeps."""

    def __init__(self, robot) -> None:
        self.robot = robot
        self.model = robot.pin_model
        self.data = robot.pin_model.createData()
        self.frame_id = robot.ee_frame_id
        self.joint_id = robot.pin_model.frames[self.frame_id].parentJoint
        self.nq = robot.nq
        self._fext = [pin.Force.Zero() for _ in range(robot.pin_model.njoints)]
        self._zero_force = pin.Force.Zero()  # pinocchio copies each force it is given
        self._p_x_f = np.empty(3)
        # the data's placements of the end-effector frame and its joint, by reference (an
        # index into pinocchio's vectors costs more than the copy)
        self._oMf = self.data.oMf[self.frame_id]
        self._oMi = self.data.oMi[self.joint_id]

    def jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, pin.SE3]:
        """(J (6x10), end-effector position (m), placement of its joint) at q."""
        m, d, fid = self.model, self.data, self.frame_id
        J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)
        return J, self._oMf.translation.copy(), self._oMi.copy()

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


class TickState:
    """One tick's state (read-only for the stack).

    Inputs: ``q`` (10, measured), ``f_ext_world_n`` (3, the estimate the controller
    uses), ``f_rate_world_n_s`` (3, its filtered rate; zero unless estimated),
    ``dx_r_world`` (6, the reference twist of eq. 3, m/s and rad/s), ``dq_prev`` (10, the
    previous command), ``wheel_speed_prev_rad_s`` (4, its wheel speeds), ``dt_s``,
    ``tau_m_nm`` (7, the measured arm torques, or None).

    Derived, on first read: ``J``, ``p_ee_world_m``, ``tau_s_nm`` (7, the quasi-static
    arm torque g(q) - J_m^T f_ext), ``tau_s_rate_nm_s`` (7, -J_m^T df_ext/dt at fixed q),
    ``dtau_s_dq`` (7x10, f_ext fixed in the world), ``feae`` (FeaeValue or None) and
    ``dq_n`` (10, FEAE's eq. 30 velocity, zero without FEAE), ``wheel_matrix`` (4x3,
    u_b = B dq_b at this heading)."""

    def __init__(
        self,
        kinematics: Kinematics,
        q: np.ndarray,
        f_ext_world_n: np.ndarray,
        *,
        dt_s: float,
        dx_r_world: np.ndarray | None = None,
        f_rate_world_n_s: np.ndarray | None = None,
        dq_prev: np.ndarray | None = None,
        wheel_speed_prev_rad_s: np.ndarray | None = None,
        feae_source: FeaeSource | None = None,
        tau_m_nm: np.ndarray | None = None,
    ) -> None:
        self.kinematics = kinematics
        self.robot = kinematics.robot
        self.q = q
        self.f_ext_world_n = f_ext_world_n
        self.dt_s = dt_s
        nq = kinematics.nq
        self.dx_r_world = np.zeros(6) if dx_r_world is None else dx_r_world
        self.f_rate_world_n_s = f_rate_world_n_s
        self.dq_prev = np.zeros(nq) if dq_prev is None else dq_prev
        self._wheel_prev = wheel_speed_prev_rad_s
        self._feae_source = feae_source
        self.tau_m_nm = tau_m_nm

    def with_previous(
        self, dq_prev: np.ndarray, wheel_speed_prev_rad_s: np.ndarray | None
    ) -> TickState:
        """The same state (its computed quantities kept) with another previous command."""
        other = copy.copy(self)
        other.dq_prev = dq_prev
        other._wheel_prev = wheel_speed_prev_rad_s
        other.__dict__.pop("wheel_speed_prev_rad_s", None)
        return other

    # ---- kinematics ----------------------------------------------------------------
    @cached_property
    def _placement(self) -> tuple[np.ndarray, np.ndarray, pin.SE3]:
        return self.kinematics.jacobian(self.q)

    @cached_property
    def J(self) -> np.ndarray:
        return self._placement[0]

    @cached_property
    def p_ee_world_m(self) -> np.ndarray:
        return self._placement[1]

    @cached_property
    def wheel_matrix(self) -> np.ndarray:
        return self.robot.wheel_matrix(float(self.q[2]))

    @cached_property
    def wheel_speed_prev_rad_s(self) -> np.ndarray:
        """The previous command's wheel speeds (given, or B dq_prev,b at this heading)."""
        if self._wheel_prev is not None:
            return self._wheel_prev
        return self.wheel_matrix @ self.dq_prev[:N_BASE]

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
        J, p, oMj = self._placement
        return self.kinematics.static_torque_derivative(self.q, f, J, p, oMj)

    # ---- FEAE ----------------------------------------------------------------------
    @cached_property
    def _feae(self) -> tuple[object, np.ndarray]:
        if self._feae_source is None:
            return None, np.zeros(self.kinematics.nq)
        return self._feae_source(self.q, self.J)

    @property
    def feae(self):
        """FEAE at q (a :class:`~wmm_qp.control.feae.FeaeValue`), None without FEAE."""
        return self._feae[0]

    @property
    def dq_n(self) -> np.ndarray:
        """dq_N = k_N [0; grad H] (10, rad/s; eq. 30, bounded near a pole of H:
        ``Feae.step_velocity``), zero where FEAE does not climb."""
        return self._feae[1]
