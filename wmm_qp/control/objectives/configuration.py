"""The robot state the QP tasks and limits read: a mink Configuration plus one tick's
pinocchio quantities, computed once per ``update`` and shared by every task and limit.

mink's part (MuJoCo data, ``q``) stays in sync with q, so mink's own tasks and limits
can be mixed with ours; the end-effector Jacobian, the static torque and its
derivative, and FEAE come from pinocchio (the same numbers the ``pinv`` baseline uses).
"""

from __future__ import annotations

import dataclasses

import mink
import numpy as np
import pinocchio as pin

from wmm_qp.control.feae import Feae, FeaeValue

N_BASE = 3


class WmmConfiguration(mink.Configuration):
    """mink Configuration on the robot's MuJoCo model, with per-tick caches:

    - ``J`` (6x10): world-aligned end-effector Jacobian [lin; ang], dx = J dq.
    - ``tau_s_nm`` (7): quasi-static arm torque tau_s = g(q) - J_m^T f_ext, with f_ext
      (N, world) the force acting ON the robot at the end effector.
    - ``dtau_s_dq`` (7x10): d tau_s / dq, f_ext held fixed in the world frame.
    - ``tau_s_rate_nm_s`` (7): d tau_s / dt at fixed q from the load's rate,
      -J_m^T df_ext/dt (Nm/s; zero unless ``update`` is given ``f_rate_world_n_s``).
    - ``M_arm`` (7x7, kg m^2): the arm's inertia block (only with ``mass=True``).
    - ``dq_prev`` (10): the previous command, set by the controller (the acceleration-
      torque limit reads it).
    - ``wheel_speed_prev_rad_s`` (4): the previous command's wheel speeds, set by the
      controller (the wheel-acceleration limit reads it).
    - ``feae`` (FeaeValue or None) and ``dq_n`` (10, rad/s): eq. 29-30.
    """

    def __init__(self, robot, feae: Feae | None = None) -> None:
        self.robot = robot
        self.feae_model = feae
        self.pin_model = robot.pin_model
        self.pin_data = robot.pin_model.createData()
        self.frame_id = robot.ee_frame_id
        self.joint_id = robot.pin_model.frames[self.frame_id].parentJoint
        self.f_ext_world_n = np.zeros(3)
        self._fext = [pin.Force.Zero() for _ in range(robot.pin_model.njoints)]
        self.J = np.zeros((6, robot.nq))
        self.tau_s_nm = np.zeros(robot.n_arm)
        self._dtau = np.zeros((robot.n_arm, robot.nq))
        self._dtau_stale = False  # dtau_s_dq is computed when first read (a tick's q)
        self._q_torque = robot.q0.copy()
        self._skew_f = np.zeros((3, 3))
        self.f_rate_world_n_s = np.zeros(3)
        self.tau_s_rate_nm_s = np.zeros(robot.n_arm)
        self.M_arm = np.zeros((robot.n_arm, robot.n_arm))
        self.dq_prev = np.zeros(robot.nq)
        self.wheel_speed_prev_rad_s = np.zeros(robot.n_wheels)
        self.feae: FeaeValue | None = None
        self.dq_n = np.zeros(robot.nq)
        # the last FEAE gradient and its age in ticks (FeaeConfig.gradient_every > 1)
        self._feae_held: FeaeValue | None = None
        self._feae_age = 0
        self.q_now = robot.q0.copy()
        super().__init__(robot.mj_model, robot.q0.copy())
        self._feae_held = None  # mink's constructor ran update(q0): the first tick computes

    def update(
        self,
        q: np.ndarray | None = None,
        f_ext_world_n: np.ndarray | None = None,
        torque: bool = True,
        feae: bool = True,
        f_rate_world_n_s: np.ndarray | None = None,
        mass: bool = False,
        feae_gradient: bool = True,
    ) -> None:
        """Run mink's forward kinematics and recompute this tick's quantities at q.
        ``feae_gradient=False`` evaluates H only and sets dq_N = 0 (FEAE idle). With
        ``FeaeConfig.gradient_every`` = N > 1 the gradient is computed on every N-th
        update and held (with dq_N) in between; H is evaluated every update."""
        super().update(q)
        if not hasattr(self, "robot"):  # mink's constructor calls update first
            return
        q = np.array(self.data.qpos, dtype=float)
        self.q_now = q
        if f_ext_world_n is not None:
            self.f_ext_world_n = np.asarray(f_ext_world_n, dtype=float)
        if f_rate_world_n_s is not None:
            self.f_rate_world_n_s = np.asarray(f_rate_world_n_s, dtype=float)
        m, d = self.pin_model, self.pin_data
        self.J = pin.computeFrameJacobian(m, d, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        if torque:
            self._static_torque(q)
        if mass:
            M = pin.crba(m, d, q)[N_BASE:, N_BASE:]
            self.M_arm = np.triu(M) + np.triu(M, 1).T
        if feae and self.feae_model is not None:
            cfg = self.feae_model.cfg
            # the gradient only where something reads it: dq_N (enabled, k_N > 0) or the
            # controller's convergence test (enabled, converged_rate_per_s > 0)
            want = cfg.enabled and (cfg.k_N > 0 or cfg.converged_rate_per_s > 0)
            held = self._feae_held if feae_gradient and want else None
            if held is not None and self._feae_age + 1 < cfg.gradient_every:
                # H at this q; the gradient and dq_N (kept as they are) of the tick that
                # last computed them
                value = self.feae_model.evaluate(q, gradient=False, jacobian=self.J)
                self.feae = dataclasses.replace(value, grad_qm=held.grad_qm)
                self._feae_age += 1
            else:
                self.feae = self.feae_model.evaluate(
                    q, gradient=feae_gradient and want, jacobian=self.J
                )
                self._feae_held = self.feae if feae_gradient and want else None
                self._feae_age = 0
                self.dq_n = np.zeros(self.robot.nq)
                if feae_gradient and cfg.enabled and cfg.k_N > 0:
                    self.dq_n[N_BASE:] = cfg.k_N * self.feae.grad_qm
                    if not np.isfinite(self.dq_n).all():  # at a singularity: no FEAE now
                        self.dq_n[:] = 0.0

    def forget_feae_gradient(self) -> None:
        """The next update computes FEAE's gradient (FeaeConfig.gradient_every > 1)."""
        self._feae_held = None

    def _static_torque(self, q: np.ndarray) -> None:
        m, d, f = self.pin_model, self.pin_data, self.f_ext_world_n
        jl = self.J[:3]
        g = pin.computeGeneralizedGravity(m, d, q)
        self.tau_s_nm = (g - jl.T @ f)[N_BASE:]
        self.tau_s_rate_nm_s = -(jl.T @ self.f_rate_world_n_s)[N_BASE:]
        self._q_torque = q
        self._dtau_stale = True

    @property
    def dtau_s_dq(self) -> np.ndarray:
        """d tau_s / dq (7x10) at this tick's q, computed on first read (a tick whose
        bounds and tasks never read it, e.g. no torque bound and no headroom row, skips
        pinocchio's static-torque derivatives)."""
        if self._dtau_stale:
            self._dtau = self._static_torque_derivative(self._q_torque, self.f_ext_world_n)
            self._dtau_stale = False
        return self._dtau

    def static_torque_at(
        self, f_world_n: np.ndarray, derivative: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(tau_s (7, Nm), d tau_s/dq (7x10) or None) at this tick's q for another
        end-effector force f (N, world, acting on the robot; e.g. a rated load) instead
        of f_ext. tau_s is linear in f: tau_s(f) = tau_s(f_ext) - J_m^T (f - f_ext)."""
        f = np.asarray(f_world_n, dtype=float)
        tau = self.tau_s_nm - (self.J[:3].T @ (f - self.f_ext_world_n))[N_BASE:]
        dtau = self._static_torque_derivative(self._q_torque, f) if derivative else None
        return tau, dtau

    def _static_torque_derivative(self, q: np.ndarray, f: np.ndarray) -> np.ndarray:
        """d tau_s/dq (7x10) at q for the world-fixed end-effector force f (N)."""
        m, d = self.pin_model, self.pin_data
        # pinocchio's static-torque derivative holds f fixed in the joint's local frame;
        # a world-fixed f adds -J_lin^T [f]x J_ang (the force does not turn with the link).
        # p x f and [f]x written out (np.cross's axis handling costs more than the product)
        p = d.oMf[self.frame_id].translation
        p0, p1, p2 = p
        f0, f1, f2 = f
        jid = self.joint_id
        p_x_f = np.array([p1 * f2 - p2 * f1, p2 * f0 - p0 * f2, p0 * f1 - p1 * f0])
        self._fext[jid] = d.oMi[jid].actInv(pin.Force(f, p_x_f))
        dtau = pin.computeStaticTorqueDerivatives(m, d, q, self._fext)
        sk = self._skew_f
        sk[0, 1], sk[0, 2], sk[1, 2] = -f2, f1, -f0
        sk[1, 0], sk[2, 0], sk[2, 1] = f2, -f1, f0
        self._fext[jid] = pin.Force.Zero()
        return (dtau - self.J[:3].T @ sk @ self.J[3:])[N_BASE:]
