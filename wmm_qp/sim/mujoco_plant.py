"""The simulated robot: MuJoCo arm under a joint-velocity servo, a mecanum base driven
through force-limited actuators, in contact with the floor and its obstacles."""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from wmm_qp.compiled import B1, BV, F8, M, V, kernel
from wmm_qp.errors import PlantDivergedError
from wmm_qp.robot import N_ARM, N_BASE, N_WHEELS, RobotModel
from wmm_qp.robot.friction import FrictionParams
from wmm_qp.robot.interface import SensorReading
from wmm_qp.sim.config import PlantConfig, RealismConfig
from wmm_qp.sim.forces import ForceSchedule
from wmm_qp.sim.plant import Plant, PlantTruth
from wmm_qp.sim.plant_model import N_CONTACT_PARTS, plant_model
from wmm_qp.sim.realism import STREAM_JITTER, STREAM_SENSORS, realism_rng

_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
# The base drive's velocity loop: time constant tau (s) of its proportional part (at least
# two physics steps), its integral critically damping it, K_v = m / tau, K_i = m / (4 tau^2)
_BASE_TAU_S, _BASE_TAU_STEPS = 0.002, 2.0


class MujocoPlant(Plant):
    """The WMM in MuJoCo, standing in for the real robot.

    Arm: per physics step (``physics_dt_s``) the Gen3-like servo integrates the commanded
    joint rates into a reference q_ref and applies

        tau = sat( g(q) + K_p e + K_i int(e) + K_d (dq_cmd - dq) ),  e = q_ref - q,

    |tau_i| <= tau_lim_i

    (g the plant's own true gravity; sat clips at robot.params.tau_lim_nm and flags the
    joint). Friction per eq. 8 with the true parameters acts in the joints: the viscous
    part as MuJoCo joint damping (implicit), the dry part as MuJoCo friction loss whose
    magnitude f_c + (f_s - f_c) exp(-|dq/v_s|^2) is updated every physics step, so that a
    joint at rest sticks until the load exceeds f_s (MuJoCo solves the sign).

    Base: the wheels' speeds u_w follow the command at most at the robot file's
    ``[base] wheel_accel_max_rad_s2`` (the QP controllers bound the command's change by the
    same number), and the drive makes the base follow the velocity they ask,
    v_ref = P(theta_b) u_w (eq. 31, pure rolling, the heading at mid-step), through a
    proportional-integral velocity loop on the base joints,

        F = sat( m dv_ref/dt + K_v (v_ref - v) + K_i int(v_ref - v) ),
        |F_xy| <= ``base_force_max_n``,  |F_yaw| <= ``base_torque_max_nm``,

    K_v = m / tau and K_i = m / (4 tau^2) per axis (m the base's mass, or its yaw inertia
    at the start; tau 2 ms, at least two physics steps): in free space the base is where
    the kinematic integration of v_ref puts it, to micrometres (the feed-forward carries
    the wheels' ramp, the integral the arm's reaction), while a wall stops it with at
    most the drive's force (the integral frozen while saturated: no wind-up behind the
    wall). The arm rides on it, so it feels the base's accelerations.

    Contact (:mod:`wmm_qp.sim.plant_model`): the robot file's collision geoms touch the
    floor (the arm's) and the task's obstacles (all of them), and its self-collision pairs
    each other, with MuJoCo's soft contacts; ``truth().contact_force_n`` has, per part of
    the robot (the base, each link, the handle), the largest contact force of the tick.
    External forces: ``forces.force_at(t)`` at the handle body's origin
    (world frame), applied through ``xfrc_applied`` with the moment about the body's COM;
    a segment on another body (``body``) likewise at that body's origin (not in the
    truth's ``f_ext_world_n``, the handle's force).

    Sensors: q, dq and the actuator torque tau_m, each with Gaussian noise of the
    ``[realism]`` sigmas (arm joints; the base state is odometry, exact).
    """

    def __init__(
        self,
        robot: RobotModel,
        q0: np.ndarray,
        plant_cfg: PlantConfig | None = None,
        realism_cfg: RealismConfig | None = None,
        forces: ForceSchedule | None = None,
        control_dt_s: float = 0.01,
        obstacles=(),
    ) -> None:
        self.robot = robot
        self.cfg = plant_cfg or PlantConfig()
        self.cfg.validate()
        self.realism = realism_cfg or RealismConfig()
        self.forces = forces or ForceSchedule()
        if not (np.isfinite(control_dt_s) and control_dt_s > 0):
            raise ValueError(f"control_dt_s must be positive, got {control_dt_s!r}")
        self.period_s = float(control_dt_s)
        self._set_clock()
        # our own, with the obstacles and the contact filter (we edit friction and damping)
        self.model, self._contact_part, self.contact_parts = plant_model(robot, obstacles)
        self.model.opt.timestep = self.physics_dt_s
        if not _can_touch(self.model):  # collision detection could only ever find nothing
            self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.data = mujoco.MjData(self.model)
        self.friction = FrictionParams.from_config(self.cfg) if self.cfg.friction else None
        self._init_servo()
        self._init_state()
        self._init_views()
        self.ticks = 0
        self.t_s = 0.0
        self.reset(q0)

    def _set_clock(self) -> None:
        """k physics steps of h = T / k per control period T, h at most [plant]
        physics_dt_s: the plant's clock is the controller's (a task file's h divides T
        already)."""
        h = float(self.cfg.physics_dt_s)
        self.substeps = k = max(1, math.ceil(self.period_s / h * (1.0 - 1e-9)))
        self.physics_dt_s = h if abs(k * h - self.period_s) <= 1e-12 else self.period_s / k
        # the jitter's offset of a tick's instant, in whole steps, at most this far either
        # way: every tick then lasts at least one step (the ticks keep their order)
        self._jitter_max_steps = (k - 1) // 2

    def _init_servo(self) -> None:
        """The arm servo's gains and limits, and the rows of ``_gains`` its kernels take."""
        self._fv = (
            np.asarray(self.cfg.friction_fv_nm_s_rad) if self.cfg.friction else np.zeros(N_ARM)
        )
        self.kp = np.asarray(self.cfg.servo_kp_nm_rad, dtype=float)
        self.kd = np.asarray(self.cfg.servo_kd_nm_s_rad, dtype=float)
        self.ki = np.asarray(self.cfg.servo_ki_nm_rad_s, dtype=float)
        self.tau_lim_nm = np.asarray(self.robot.params.tau_lim_nm, dtype=float)
        self._damping_free = self._fv + self.kd  # the joint damping of an unsaturated joint
        self._damping_is_free = False  # dof_damping holds _damping_free (first step: no)
        self._gains = np.array(
            [self.kp, self.ki, self.kd, self.tau_lim_nm, self._fv, self._damping_free]
        )

    def _init_state(self) -> None:
        """The servo's, the drive's and the tick's own state (reset sets it)."""
        self._e_int = np.zeros(N_ARM)
        self._u = np.zeros(N_WHEELS + N_ARM)
        self._u_wheels = np.zeros(N_WHEELS)  # the wheels' actual speeds (rad/s)
        self._wheel_accel = float(self.robot.params.wheel_accel_max_rad_s2)
        self._q_ref = np.zeros(N_ARM)
        self._tau = np.zeros(N_ARM)
        self._sat_tick = np.zeros(N_ARM, dtype=bool)
        self._sat = np.zeros(N_ARM, dtype=bool)  # this physics step's saturated joints
        self._e = np.zeros(N_ARM)  # this physics step's position error (rad)
        self._g = np.zeros(N_ARM)  # the servo's gravity feed-forward (Nm; zero without)
        self._f_ext = np.zeros(3)
        self.saturation_ticks = np.zeros(N_ARM, dtype=int)
        self._contact_tick = np.zeros(N_CONTACT_PARTS)  # the tick's largest contact forces
        self._contact_step = np.zeros((N_CONTACT_PARTS, 3))
        self._f6 = np.zeros(6)
        self._e_int_b = np.zeros(N_BASE)  # the base drive's integral (m, m, rad)
        self._v_ref_prev = np.zeros(N_BASE)  # the drive's last velocity reference
        self._f_base_max = np.array([self.cfg.base_force_max_n, self.cfg.base_torque_max_nm])
        self._base = copy.copy(self.robot.base)  # its own last-heading cache
        self._wheel_step = self._wheel_accel * self.physics_dt_s
        self._half_dt = 0.5 * self.physics_dt_s

    def _init_views(self) -> None:
        """Kept views of MjData / MjModel arrays (they never move; the plant owns both):
        the physics step is many small operations around one mj_step."""
        d, m = self.data, self.model
        handle = self.robot.params.handle_body
        self._handle_id = m.body(handle).id
        self._qpos, self._qvel = d.qpos, d.qvel
        self._qpos_b, self._qpos_m = d.qpos[:N_BASE], d.qpos[N_BASE:]
        self._qvel_b, self._qvel_m = d.qvel[:N_BASE], d.qvel[N_BASE:]
        self._qfrc_m = d.qfrc_applied[N_BASE:]
        self._qfrc_b = d.qfrc_applied[:N_BASE]
        self._damping_m = m.dof_damping[N_BASE:]
        self._damping_b = m.dof_damping[:N_BASE]
        self._frictionloss_m = m.dof_frictionloss[N_BASE:]
        self._xpos_h, self._xipos_h = d.xpos[self._handle_id], d.xipos[self._handle_id]
        self._xfrc_h = d.xfrc_applied[self._handle_id]
        # forces on other bodies (a push on the forearm): (name, origin, COM, xfrc) views
        self._others = tuple(
            (name, d.xpos[i], d.xipos[i], d.xfrc_applied[i])
            for name in self.forces.bodies
            if name != handle
            for i in (self._body_id(name),)
        )
        self._handle_named = handle in self.forces.bodies  # segments naming the handle
        self._u_b, self._u_m = self._u[:N_WHEELS], self._u[N_WHEELS:]

    # ---- the robot's interface, and the simulator's ------------------------------------
    def reset(self, q0: np.ndarray) -> None:
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (N_BASE + N_ARM,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"q0 must be 10 finite numbers, got shape {q0.shape}")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q0
        mujoco.mj_forward(self.model, self.data)
        self._q_ref[:] = q0[N_BASE:]
        self._e_int[:] = 0.0
        self._e_int_b[:] = 0.0
        self._v_ref_prev[:] = 0.0
        self._base_gains = self._drive_gains()
        self._contact_tick[:] = 0.0
        self._u[:] = 0.0
        self._u_wheels[:] = 0.0
        self._servo_torque()
        self._sat_tick[:] = False
        self.saturation_ticks[:] = 0
        self.ticks = 0
        self.t_s = 0.0
        self._steps = 0  # physics steps since reset: t_s = steps h, never a sum of floats
        self._offset_steps = 0  # this tick's instant minus ticks T, in steps (jitter)
        self._rng = realism_rng(self.realism, STREAM_SENSORS)
        self._jitter_rng = realism_rng(self.realism, STREAM_JITTER)
        self._apply_force(0.0)

    def read(self) -> SensorReading:
        r, d = self.realism, self.data
        q, dq = d.qpos.copy(), d.qvel.copy()
        tau = self._tau.copy()
        if r.q_noise_rad > 0:
            q[N_BASE:] += self._rng.normal(0.0, r.q_noise_rad, N_ARM)
        if r.dq_noise_rad_s > 0:
            dq[N_BASE:] += self._rng.normal(0.0, r.dq_noise_rad_s, N_ARM)
        if r.tau_noise_nm > 0:
            tau += self._rng.normal(0.0, r.tau_noise_nm, N_ARM)
        return SensorReading(t_s=self.t_s, q=q, dq=dq, tau_m_nm=tau)

    def command(self, u: np.ndarray) -> None:
        u = np.asarray(u, dtype=float)
        if u.shape != (N_WHEELS + N_ARM,):
            raise ValueError(f"command must have {N_WHEELS + N_ARM} entries, got {u.shape}")
        if not np.isfinite(u).all():
            raise ValueError("command must be finite")
        self._u[:] = u

    def step(self) -> None:
        """One control period: the physics up to the next tick's instant,

            t_(i+1) = (i + 1) T + e_(i+1),  e ~ N(0, jitter_s) rounded to whole steps h and
            kept within +-floor((k - 1) / 2) h,

        so the tick lasts k + m_(i+1) - m_i >= 1 steps (m = e / h): the jitter moves each
        tick's instant about its nominal time, with zero mean, and never lets the plant's
        clock drift from the controller's (T the control period, k = T / h)."""
        offset = 0
        if self.realism.jitter_s > 0 and self._jitter_max_steps > 0:
            e = self._jitter_rng.normal(0.0, self.realism.jitter_s) / self.physics_dt_s
            lim = self._jitter_max_steps
            offset = int(min(max(round(e), -lim), lim))
        n = self.substeps + offset - self._offset_steps
        self._offset_steps = offset
        self._sat_tick[:] = False
        self._contact_tick[:] = 0.0
        for _ in range(n):
            self._physics_step()
        if self.data.warning[_BADQACC].number:  # MuJoCo reset its state: stop here
            raise PlantDivergedError(self.t_s, "MuJoCo: NaN, inf or huge joint acceleration")
        self._apply_force(self.t_s)  # the truth's force is the one at the tick's instant
        self.saturation_ticks += self._sat_tick
        self.ticks += 1

    def truth(self) -> PlantTruth:
        d = self.data
        return PlantTruth(
            t_s=self.t_s,
            q=d.qpos.copy(),
            dq=d.qvel.copy(),
            f_ext_world_n=self._f_ext.copy(),
            f_payload_world_n=self.forces.force_at(self.t_s, "payload"),
            tau_applied_nm=self._tau.copy(),
            saturated=self._sat_tick.copy(),
            contact_force_n=self._contact_tick.copy(),
        )

    def set_torque_limit_nm(self, tau_lim_nm: np.ndarray) -> None:
        """The servos saturate at ``tau_lim_nm`` (7, Nm, positive) from the next physics
        step on (a weakened motor; the robot file's limit is what the controller takes)."""
        lim = np.asarray(tau_lim_nm, dtype=float)
        if lim.shape != (N_ARM,) or not (np.isfinite(lim).all() and (lim > 0).all()):
            raise ValueError(f"tau_lim_nm must be {N_ARM} positive numbers, got {lim!r}")
        self.tau_lim_nm[:] = lim
        self._gains[_LIM] = lim

    # ---- internals -------------------------------------------------------------------
    def _servo_torque(self) -> None:
        """The servo's torque at the present state into ``_tau``, saturated at tau_lim;
        the saturated joints into ``_sat``, the position error e into ``_e``."""
        self._feed_forward()
        _servo(self._gains, self._q_ref, self._qpos_m, self._qvel_m, self._u_m, self._e_int,
               self._g, self._tau, self._sat, self._e)  # fmt: skip

    def _drive_gains(self) -> np.ndarray:
        """The base drive's [K_v, K_i, limit, m] for x and y (one row, the planar force)
        and for the yaw, from the base's mass and its yaw inertia at the present state."""
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        tau = max(_BASE_TAU_S, _BASE_TAU_STEPS * self.physics_dt_s)
        m_xy, i_yaw = float(full[0, 0]), float(full[2, 2])
        return np.array(
            [[m / tau, m / (4.0 * tau * tau), lim, m] for m, lim in
             ((m_xy, self._f_base_max[0]), (i_yaw, self._f_base_max[1]))]
        )  # fmt: skip

    def _contacts(self) -> None:
        """The last physics step's contact forces, summed per part of the robot (world
        frame; a contact pushes its two geoms apart), into the tick's largest."""
        d, acc = self.data, self._contact_step
        acc[:] = 0.0
        part, f6 = self._contact_part, self._f6
        for c in range(d.ncon):
            mujoco.mj_contactForce(self.model, d, c, f6)
            con = d.contact[c]
            f_world = con.frame.reshape(3, 3).T @ f6[:3]  # on geom 2, from geom 1
            p1, p2 = part[con.geom1], part[con.geom2]
            if p1 >= 0:
                acc[p1] -= f_world
            if p2 >= 0:
                acc[p2] += f_world
        np.maximum(self._contact_tick, np.linalg.norm(acc, axis=1), out=self._contact_tick)

    def _feed_forward(self) -> None:
        """The servo's gravity feed-forward g(q) at the present state into ``_g`` (it
        stays zero without ``servo_gravity_ff``)."""
        if self.cfg.servo_gravity_ff:
            self._g[:] = self.robot.gravity(self._qpos_m)

    def _body_id(self, name: str) -> int:
        i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if i < 0:
            raise ValueError(f"a force acts on body {name!r}, which the robot has not")
        return i

    def _apply_force(self, t_s: float) -> None:
        f = self._f_ext
        f[:] = self.forces.force_at(t_s) if len(self.forces) else 0.0
        if self._handle_named:
            f += self.forces.force_on(t_s, self.robot.params.handle_body)
        _set_wrench(self._xfrc_h, f, self._xpos_h, self._xipos_h)
        for name, xpos, xipos, xfrc in self._others:
            _set_wrench(xfrc, self.forces.force_on(t_s, name), xpos, xipos)

    def _physics_step(self) -> None:
        dt = self.physics_dt_s
        qvel_m = self._qvel_m
        # base: the drive toward P(theta at mid-step) u_w, the wheels rate-limited toward
        # the command; its -K_v v part goes to MuJoCo's implicit joint damping
        step, u_w = self._wheel_step, self._u_wheels
        u_w += np.minimum(np.maximum(self._u_b - u_w, -step), step)
        theta = float(self._qpos[2])
        v_ref = self._base.base_velocity(u_w, theta)
        v_ref = self._base.base_velocity(u_w, theta + self._half_dt * float(v_ref[2]))
        _base_drive(self._base_gains, v_ref, self._v_ref_prev, self._qvel_b, self._e_int_b, dt,
                    self._damping_b, self._qfrc_b)  # fmt: skip
        # arm: servo reference, torque, saturation; the servo's -K_d dq part goes to
        # MuJoCo's implicit joint damping (see _arm_step)
        self._q_ref += dt * self._u_m
        self._feed_forward()
        self._damping_is_free = _arm_step(
            self._gains, self._q_ref, self._qpos_m, qvel_m, self._u_m, self._e_int, self._g,
            dt, self._damping_is_free, self._tau, self._sat, self._e, self._sat_tick,
            self._damping_m, self._qfrc_m,
        )  # fmt: skip
        if self.friction is not None:
            self._frictionloss_m[:] = self.friction.magnitude_nm(qvel_m)
        self._apply_force(self.t_s)
        mujoco.mj_step(self.model, self.data)
        if self.data.ncon:
            self._contacts()
        self._steps += 1
        self.t_s = self._steps * dt


def _can_touch(model: mujoco.MjModel) -> bool:
    """Whether any two geoms on different bodies may collide by their contype and
    conaffinity bits (MuJoCo's filter); none may: every step's collision search is empty."""
    contype, conaffinity = model.geom_contype, model.geom_conaffinity
    pairs = (contype[:, None] & conaffinity[None, :]) | (contype[None, :] & conaffinity[:, None])
    different = model.geom_bodyid[:, None] != model.geom_bodyid[None, :]
    return bool(np.any((pairs != 0) & different))


# the rows of MujocoPlant._gains (7 each): K_p, K_i, K_d, tau_lim, f_v, f_v + K_d
_KP, _KI, _KD, _LIM, _FV, _FREE = range(6)


@kernel((M, V, V, V, V, V, V, V, BV, V))
def _servo(gains, q_ref, qpos_m, qvel_m, u_m, e_int, g, tau, sat, e):  # pragma: no cover
    """tau = sat(K_p e + K_i int(e) + K_d (dq_cmd - dq) + g), e = q_ref - q (the class
    docstring), np.clip's numbers; sat: |tau| > tau_lim before the clip."""
    kp, ki, kd, lim = gains[_KP], gains[_KI], gains[_KD], gains[_LIM]
    for i in range(tau.shape[0]):
        e[i] = q_ref[i] - qpos_m[i]
        t = kp[i] * e[i] + ki[i] * e_int[i] + kd[i] * (u_m[i] - qvel_m[i]) + g[i]
        sat[i] = abs(t) > lim[i]
        tau[i] = min(max(t, -lim[i]), lim[i])


@kernel((M, V, V, V, V, V, V, F8, B1, V, BV, V, BV, V, V))
def _arm_step(gains, q_ref, qpos_m, qvel_m, u_m, e_int, g, dt, damping_is_free, tau, sat, e,
              sat_tick, damping_m, qfrc_m):  # fmt: skip  # pragma: no cover - compiled
    """The servo's torque, its integral and MuJoCo's inputs for one physics step; returns
    whether ``damping_m`` now holds f_v + K_d.

    The servo's -K_d dq part goes to MuJoCo's implicit joint damping: explicit, it is
    unstable at 1 ms (max eig of M^-1 K_d dt is ~4 at q0). A saturated joint's torque is
    constant, so it has no damping part; and its integral is frozen (conditional
    integration, anti-windup): qfrc = tau + K_d' dq, damping = f_v + K_d', K_d' = 0 on a
    saturated joint, else K_d."""
    _servo(gains, q_ref, qpos_m, qvel_m, u_m, e_int, g, tau, sat, e)
    kd, fv, free = gains[_KD], gains[_FV], gains[_FREE]
    any_sat = False
    for i in range(tau.shape[0]):
        sat_tick[i] |= sat[i]
        any_sat |= sat[i]
    for i in range(tau.shape[0]):
        kd_i = 0.0 if sat[i] else kd[i]
        if any_sat:
            e_int[i] += 0.0 if sat[i] else dt * e[i]
            damping_m[i] = fv[i] + kd_i
        else:
            e_int[i] += dt * e[i]
            if not damping_is_free:
                damping_m[i] = free[i]
        qfrc_m[i] = tau[i] + kd_i * qvel_m[i]
    return not any_sat


@kernel((M, V, V, V, V, F8, V, V))
def _base_drive(
    gains, v_ref, v_ref_prev, qvel_b, e_int_b, dt, damping_b, qfrc_b
):  # pragma: no cover
    """The base drive's force for one physics step (the class docstring): per row of
    ``gains`` ([K_v, K_i, limit, m] of the planar force, then of the yaw torque),
    qfrc = m a_ref + K_v v_ref + K_i int(e) with K_v as MuJoCo's implicit joint damping
    (a_ref the reference's acceleration since the last step: the base accelerates as the
    wheels' ramp does, without the loop's overshoot), or, where the explicit force
    m a_ref + K_v (v_ref - v) + K_i int(e) passes the limit, that force scaled to it,
    undamped, its integral frozen (a saturated drive's force is constant).
    ``v_ref_prev`` becomes ``v_ref``."""
    kv, ki, lim, m = gains[0, 0], gains[0, 1], gains[0, 2], gains[0, 3]
    ax, ay = (v_ref[0] - v_ref_prev[0]) / dt, (v_ref[1] - v_ref_prev[1]) / dt
    # the errors at the step's start: against the reference of that instant
    fx = m * ax + kv * (v_ref_prev[0] - qvel_b[0]) + ki * e_int_b[0]
    fy = m * ay + kv * (v_ref_prev[1] - qvel_b[1]) + ki * e_int_b[1]
    n = math.sqrt(fx * fx + fy * fy)
    if n > lim:
        qfrc_b[0], qfrc_b[1] = fx * lim / n, fy * lim / n
        damping_b[0] = damping_b[1] = 0.0
    else:
        for i, a in ((0, ax), (1, ay)):
            e_int_b[i] += dt * (v_ref_prev[i] - qvel_b[i])
            qfrc_b[i] = m * a + kv * v_ref[i] + ki * e_int_b[i]
            damping_b[i] = kv
    kv, ki, lim, m = gains[1, 0], gains[1, 1], gains[1, 2], gains[1, 3]
    a = (v_ref[2] - v_ref_prev[2]) / dt
    t = m * a + kv * (v_ref_prev[2] - qvel_b[2]) + ki * e_int_b[2]
    if abs(t) > lim:
        qfrc_b[2] = min(max(t, -lim), lim)
        damping_b[2] = 0.0
    else:
        e_int_b[2] += dt * (v_ref_prev[2] - qvel_b[2])
        qfrc_b[2] = m * a + kv * v_ref[2] + ki * e_int_b[2]
        damping_b[2] = kv
    for i in range(3):
        v_ref_prev[i] = v_ref[i]


@kernel((V, V, V, V))
def _set_wrench(xfrc, f, xpos, xipos) -> None:  # pragma: no cover - compiled
    """xfrc_applied of a force f at a body's origin: the same force at its COM plus its
    moment (xpos - xipos) x f about the COM."""
    l0, l1, l2 = xpos[0] - xipos[0], xpos[1] - xipos[1], xpos[2] - xipos[2]
    f0, f1, f2 = f[0], f[1], f[2]
    xfrc[0], xfrc[1], xfrc[2] = f0, f1, f2
    xfrc[3], xfrc[4], xfrc[5] = l1 * f2 - l2 * f1, l2 * f0 - l0 * f2, l0 * f1 - l1 * f0
