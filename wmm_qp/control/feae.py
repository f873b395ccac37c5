"""Force exertion ability enhancement, FEAE (paper eq. 22-30), and the force ellipsoid.

Notation (paper sec. 3.3, Table 1):

- J_m (3x7): world-frame translational Jacobian of the arm at the end effector.
- tau_g (7, Nm): generalized gravity force of the arm (tau = M ddq + C dq + g).
- Static analysis, eq. 23: tau_m = J_m^T f_e + tau_g, where f_e (N) is the force the
  end effector EXERTS on its surroundings. The force the surroundings (the user, a
  payload) apply ON the robot is f_ext = -f_e, so tau_m = tau_g - J_m^T f_ext: the
  controllers' torque bound uses that second form (see wmm_qp.control.constraints.torque).
- G_q = pinv(J_m^T) tau_g (N), so that tau_g = J_m^T G_q on the range of J_m^T.
- W_tau = diag(w_tau), a = K_c delta, dx_g = K_c^-1 G_q (eq. 26, m).
- H1 = [a^T J_m W_tau^2 J_m^T a]^-1 (eq. 27), H2 = dx_g^T dx_g / alpha (eq. 28),
  H = w1 H1 - w2 H2 (eq. 29), dq_N = k_N [0_3; grad_qm H] (eq. 30, rad/s), scaled down
  near a pole of H (``Feae.step_velocity``).

The gradient is analytic: the second derivatives of the end-effector position enter as
c^T (dJ_m/dq_k) v, which is the q-derivative of the end-effector velocity c^T J_m v for
a fixed joint velocity v. For the Gen3 (a serial chain of revolute joints) that is a
closed form in the columns of J itself (``Feae._dj_contract_many``); for any other arm,
pinocchio's forward-kinematics derivatives, three calls. dtau_g/dq comes from
pinocchio's gravity derivatives.

By default tau_g is the bare arm's (the handle's weight left out): that reproduces the
paper's value at q0 (ours 0.00981, the paper's 0.978e-2; with the 1.7 kg handle counted
it is 0.00991). ``FeaeConfig.include_handle_weight`` counts it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import mujoco
import numba
import numpy as np
import pinocchio as pin

from wmm_qp.compiled import MA, M, V, kernel
from wmm_qp.control.feae_config import FeaeConfig

N_BASE = 3
N_ARM = 7
_OUT_SIZE = 3 + 3 + 2 * N_ARM  # an evaluation's numbers (``Feae.evaluate``)


@numba.njit(cache=True)
def _solve3(a_mat, rhs, x):  # pragma: no cover - compiled
    """x = a_mat^-1 rhs for the 3x3 SPD a_mat = J_m J_m^T + 1e-12 I (Cholesky; Gaussian
    elimination with partial pivoting where it is not numerically SPD)."""
    l00 = a_mat[0, 0]
    if l00 > 0.0:
        l00 = math.sqrt(l00)
        l10, l20 = a_mat[1, 0] / l00, a_mat[2, 0] / l00
        d1 = a_mat[1, 1] - l10 * l10
        if d1 > 0.0:
            l11 = math.sqrt(d1)
            l21 = (a_mat[2, 1] - l20 * l10) / l11
            d2 = a_mat[2, 2] - l20 * l20 - l21 * l21
            if d2 > 0.0:
                l22 = math.sqrt(d2)
                y0 = rhs[0] / l00
                y1 = (rhs[1] - l10 * y0) / l11
                y2 = (rhs[2] - l20 * y0 - l21 * y1) / l22
                x[2] = y2 / l22
                x[1] = (y1 - l21 * x[2]) / l11
                x[0] = (y0 - l10 * x[1] - l20 * x[2]) / l00
                return
    x[:] = np.linalg.solve(a_mat, rhs)


@kernel((M, V, V, V, M))
def _feae_terms(J, tau_g, consts, out, rows):  # pragma: no cover - compiled
    """H, H1, H2 and G_q into ``out`` (layout of ``Feae.evaluate``), tau_g's arm part
    into out[13:20], and the gradient's three (c, v) pairs into ``rows`` (c_p in
    rows[p, :3], v_p in rows[3 + p]), from J (6x10) and tau_g (10).

    u = J_m^T K_c delta, H1 = 1 / (u^T W^2 u) (eq. 27), G_q = (J_m J_m^T)^-1 J_m tau_g,
    H2 = |K_c^-1 G_q|^2 / alpha (eq. 28), H = w1 H1 - w2 H2 (eq. 29);
    b = (J_m J_m^T)^-1 K_c^-2 G_q; pairs (K_c delta, W^2 u), (b, tau_g - J_m^T G_q),
    (G_q, J_m^T b)."""
    nb = J.shape[1] - N_ARM
    a_mat = np.empty((3, 3))
    jt = np.empty(3)
    for r in range(3):
        for c in range(3):
            acc = 0.0
            for k in range(N_ARM):
                acc += J[r, nb + k] * J[c, nb + k]
            a_mat[r, c] = acc
        a_mat[r, r] += 1e-12  # keeps the solve defined at a singularity
        acc = 0.0
        for k in range(N_ARM):
            acc += J[r, nb + k] * tau_g[nb + k]
        jt[r] = acc
    s = 0.0
    for k in range(N_ARM):
        u = J[0, nb + k] * consts[0] + J[1, nb + k] * consts[1] + J[2, nb + k] * consts[2]
        rows[3, k] = consts[9 + k] * u  # W^2 u
        s += u * rows[3, k]
        out[13 + k] = tau_g[nb + k]
    h1 = 1.0 / max(s, 1e-12)  # s = 0 only where J_m^T K_c delta = 0 (a singularity)
    g_q = out[3:6]
    _solve3(a_mat, jt, g_q)
    h2 = 0.0
    for r in range(3):
        dx_g = g_q[r] * consts[3 + r]
        h2 += dx_g * dx_g
        jt[r] = consts[6 + r] * g_q[r]
    h2 /= consts[16]
    out[0], out[1], out[2] = consts[17] * h1 - consts[18] * h2, h1, h2
    b = rows[1, :3]
    _solve3(a_mat, jt, b)
    for r in range(3):
        rows[0, r], rows[2, r] = consts[r], g_q[r]
    for k in range(N_ARM):
        jg, jb = 0.0, 0.0
        for r in range(3):
            jg += J[r, nb + k] * g_q[r]
            jb += J[r, nb + k] * b[r]
        rows[4, k] = tau_g[nb + k] - jg
        rows[5, k] = jb


@kernel((M, MA, MA, M))
def _dj_closed(J, c_rows, v_rows, dj):  # pragma: no cover - compiled
    """dj[p, k] = c_p^T (dJ_m/dq_k) v_p for the pairs (c_rows[p], v_rows[p]), closed
    form for a serial chain of revolute joints (``Feae._dj_contract_many``).

    With Q_p[i, k] = J_i . (c_p x z_k): dj[p, k] = sum_i v_p[i] Q_p[max(i, k), min(i, k)]."""
    nb = J.shape[1] - N_ARM
    q_mat = np.empty((N_ARM, N_ARM))
    for p in range(dj.shape[0]):
        c0, c1, c2 = c_rows[p, 0], c_rows[p, 1], c_rows[p, 2]
        for k in range(N_ARM):
            z0, z1, z2 = J[3, nb + k], J[4, nb + k], J[5, nb + k]
            x0, x1, x2 = c1 * z2 - c2 * z1, c2 * z0 - c0 * z2, c0 * z1 - c1 * z0
            for i in range(k, N_ARM):  # the lower triangle i >= k is all R reads
                q_mat[i, k] = J[0, nb + i] * x0 + J[1, nb + i] * x1 + J[2, nb + i] * x2
        for k in range(N_ARM):
            acc = 0.0
            for i in range(N_ARM):
                acc += v_rows[p, i] * (q_mat[i, k] if i >= k else q_mat[k, i])
            dj[p, k] = acc


@kernel((M, M, V, V, M))
def _feae_gradient(dg, dj, consts, out, rows):  # pragma: no cover - compiled
    """dH/dq_m into out[6:13] from the contractions dj (3x7) and dtau_g/dq (10x10):
    dH1/dq_k = -2 H1^2 a^T dJ_k W^2 J^T a, dH2/dq_k = 2/alpha [b^T dJ_k (g - J^T G) +
    (J^T b)^T dg_k - G^T dJ_k J^T b]."""
    nb = dg.shape[0] - N_ARM
    h1 = out[1]
    for k in range(N_ARM):
        jdg = 0.0
        for i in range(N_ARM):
            jdg += rows[5, i] * dg[nb + i, nb + k]
        grad_h1 = -2.0 * h1 * h1 * dj[0, k]
        grad_h2 = (2.0 / consts[16]) * (dj[1, k] + jdg - dj[2, k])
        out[6 + k] = consts[17] * grad_h1 - consts[18] * grad_h2


@kernel((M, V, M, V, V, M))
def _feae_closed_form(J, tau_g, dg, consts, out, rows):  # pragma: no cover - compiled
    """``_feae_terms``, the closed-form contractions and ``_feae_gradient`` in one call."""
    _feae_terms(J, tau_g, consts, out, rows)
    dj = np.empty((3, N_ARM))
    _dj_closed(J, rows[:3, :3], rows[3:], dj)
    _feae_gradient(dg, dj, consts, out, rows)


@dataclass
class FeaeValue:
    """FEAE at one configuration: H and its parts, the gradient, and G_q."""

    h: float
    h1: float
    h2: float
    grad_qm: np.ndarray  # dH/dq_m (7, 1/rad)
    g_q_n: np.ndarray  # G_q = pinv(J_m^T) tau_g (3, N, world)
    tau_g_nm: np.ndarray  # tau_g (7, Nm)


def _skew(x: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def _revolute_serial_arm(model: pin.Model, frame_id: int) -> bool:
    """Whether the last N_ARM joints form a serial chain of 1-dof revolute joints ending
    at the frame's joint, with velocity indices N_BASE.. in chain order (the condition of
    ``Feae._dj_contract_many``'s closed form)."""
    frame_joint = model.frames[frame_id].parentJoint
    arm = list(range(model.njoints - N_ARM, model.njoints))
    if arm[-1] != frame_joint or arm[0] < 1:
        return False
    for k, jid in enumerate(arm):
        joint = model.joints[jid]
        name = joint.shortname()
        revolute = name in ("JointModelRX", "JointModelRY", "JointModelRZ") or name.startswith(
            ("JointModelRevoluteUnaligned", "JointModelRUB")
        )
        if not revolute or joint.nv != 1 or joint.idx_v != N_BASE + k:
            return False
        if k > 0 and model.parents[jid] != arm[k - 1]:
            return False
    return True


def _bare_arm_model(robot) -> pin.Model:
    """A copy of the robot's pinocchio model whose last link carries no handle.

    The MJCF handle body is rigidly fixed to the bracelet, so pinocchio merged its
    inertia into joint_7's; here joint_7 gets the bracelet link's own inertia back,
    read from MuJoCo (same file)."""
    model = pin.Model(robot.pin_model)
    mj = robot.mj_model
    last_joint = robot.params.arm_joints[-1]
    body = mj.body(int(mj.joint(last_joint).bodyid[0]))
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, body.iquat)
    rot = rot.reshape(3, 3)
    inertia = rot @ np.diag(body.inertia) @ rot.T
    # the joint frame is the bracelet body frame (the MJCF joint sits at the body origin)
    jid = model.getJointId(last_joint)
    model.inertias[jid] = pin.Inertia(float(body.mass[0]), np.array(body.ipos), inertia)
    return model


class Feae:
    """H (eq. 29) and its analytic gradient on a robot model.

    Works on its own pinocchio data (and, by default, a bare-arm copy of the model),
    so it never disturbs ``robot.pin_data``.
    """

    def __init__(self, robot, cfg: FeaeConfig | None = None) -> None:
        cfg = cfg or FeaeConfig()
        cfg.validate()
        k_c = np.asarray(cfg.K_c, dtype=float)
        delta = np.asarray(cfg.delta, dtype=float)
        self.cfg = cfg
        self.robot = robot
        self.model = robot.pin_model if cfg.include_handle_weight else _bare_arm_model(robot)
        self.data = self.model.createData()
        self.frame_id = robot.ee_frame_id
        self.nv = self.model.nv
        self.a = k_c * delta  # K_c delta
        self.k_c_inv2 = 1.0 / k_c**2
        self.w2_tau = np.asarray(robot.params.w_tau, dtype=float) ** 2
        self.w_tau = np.sqrt(self.w2_tau)
        self.k_c_inv = 1.0 / k_c
        self._v = np.zeros(self.nv)
        self._zero = np.zeros(self.nv)
        # the compiled calls' constants: K_c delta, K_c^-1, K_c^-2, W_tau^2, alpha, w1, w2
        self._consts = np.concatenate(
            [self.a, self.k_c_inv, self.k_c_inv2, self.w2_tau, [cfg.alpha, cfg.w1, cfg.w2]]
        )
        self._rows = np.zeros((6, N_ARM))  # the gradient's three (c, v) pairs
        self._closed_form = _revolute_serial_arm(self.model, self.frame_id)

    # c^T (dJ_m/dq_k) v for all arm joints k, with c (3) and v (7) held fixed: pinocchio's
    # forward-kinematics derivatives (any joint types; the reference the closed form is
    # tested against, tests/test_feae.py)
    def _dj_contract_pinocchio(self, q: np.ndarray, c: np.ndarray, v: np.ndarray) -> np.ndarray:
        self._v[N_BASE:] = v
        pin.computeForwardKinematicsDerivatives(self.model, self.data, q, self._v, self._zero)
        dv_dq_local, _ = pin.getFrameVelocityDerivatives(
            self.model, self.data, self.frame_id, pin.LOCAL
        )
        # world linear velocity = R v_local; d(R v_local)/dq adds -[R v_local]x J_ang
        rot = self.data.oMf[self.frame_id].rotation
        v_world = self._j6[:3, N_BASE:] @ v
        dv = rot @ dv_dq_local[:3, N_BASE:] - _skew(v_world) @ self._j6[3:, N_BASE:]
        return c @ dv

    def _dj_contract_many(self, c: np.ndarray, v: np.ndarray) -> np.ndarray:
        """c_p^T (dJ_m/dq_k) v_p (p pairs x 7) for the rows c (p x 3) and v (p x 7), at
        the Jacobian of the last evaluation.

        Closed form for a serial chain of revolute joints, from the Jacobian alone: with
        J_i = z_i x (p_e - p_i) (linear column) and z_i (axis, both world), turning joint
        k rotates everything after it, so dJ_i/dq_k = z_k x J_i for k <= i and
        z_i x J_k for k > i. Summed against v:

            c^T (dJ/dq_k) v = c . (z_k x S_k + T_k x J_k),
            S_k = sum_{i >= k} v_i J_i,   T_k = sum_{i < k} v_i z_i,

        that is sum_i v_i R[i, k] with R[i, k] = Q[max(i, k), min(i, k)] and
        Q[i, k] = J_i . (c x z_k) (compiled: ``_dj_closed``). Exact (the same second
        derivatives pinocchio's kinematic derivatives give)."""
        dj = np.empty((c.shape[0], N_ARM))
        _dj_closed(self._j6, np.asarray(c, float), np.asarray(v, float), dj)
        return dj

    def evaluate(
        self, q: np.ndarray, gradient: bool = True, jacobian: np.ndarray | None = None
    ) -> FeaeValue:
        """H, H1, H2 (eq. 27-29), G_q and (if asked) dH/dq_m at the configuration q (10).

        ``jacobian``: the world-aligned end-effector Jacobian (6x10) at q, if the caller
        has it (the controller's configuration does), so it is not computed twice. The
        bare-arm model differs from the robot's in one inertia only, so its kinematics and
        its Jacobian are the same numbers (tests/test_feae.py). Not used on the pinocchio
        derivative path, which reads this model's own frame placement.

        Everything after pinocchio's calls is one compiled call (``_feae_closed_form``, or
        ``_feae_terms`` and ``_feae_gradient`` around the pinocchio derivative path): the
        formulas are a few dozen operations on 3- and 7-element arrays, which cost more in
        numpy's per-call overhead than in arithmetic."""
        q = np.asarray(q, dtype=float)
        m, d = self.model, self.data
        if jacobian is not None and self._closed_form:
            self._j6 = jacobian
        else:
            self._j6 = pin.computeFrameJacobian(m, d, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        tau_g = pin.computeGeneralizedGravity(m, d, q)
        out = np.empty(_OUT_SIZE)  # [h, h1, h2, G_q (3), grad (7), tau_g (7)]: fresh per value
        if not gradient:
            _feae_terms(self._j6, tau_g, self._consts, out, self._rows)
            out[6:13] = 0.0
        else:
            dg = pin.computeGeneralizedGravityDerivatives(m, d, q)
            if self._closed_form:
                _feae_closed_form(self._j6, tau_g, dg, self._consts, out, self._rows)
            else:
                _feae_terms(self._j6, tau_g, self._consts, out, self._rows)
                c_rows, v_rows = self._rows[:3, :3], self._rows[3:]
                dj = np.array(
                    [
                        self._dj_contract_pinocchio(q, c, v)
                        for c, v in zip(c_rows, v_rows, strict=True)
                    ]
                )
                _feae_gradient(dg, dj, self._consts, out, self._rows)
        return FeaeValue(
            h=float(out[0]),
            h1=float(out[1]),
            h2=float(out[2]),
            grad_qm=out[6:13],
            g_q_n=out[3:6],
            tau_g_nm=out[13:20],
        )

    def value(self, q: np.ndarray) -> float:
        """H (eq. 29) at q, no gradient."""
        return self.evaluate(q, gradient=False).h

    def null_space_velocity(self, q: np.ndarray) -> np.ndarray:
        """dq_N at q (``step_velocity``); zero when disabled."""
        if not (self.cfg.enabled and self.cfg.k_N > 0):
            return np.zeros(self.nv)
        return self.step_velocity(self.evaluate(q))

    def step_velocity(self, value: FeaeValue) -> np.ndarray:
        """dq_N = c k_N [0_3; grad_qm H] (eq. 30, 10 entries, rad/s) at an evaluation with
        its gradient, c = min(1, r_max (w1 H1 + w2 H2) / (k_N |grad H|^2)): the rise of H
        it asks, grad H . dq_N, is at most r_max (``rise_max_per_s``) times the size of
        H's terms per second. Zero where the gradient is not finite (a singularity).

        H1 has a pole where J_m cannot move the handle along delta (the arm stretched
        straight up: H = 2e6 there, 0.01..0.02 in use) and H2 one where J_m J_m^T is
        singular: near a pole at distance e, H ~ e^-2, |grad H| ~ 2 H / e, and eq. 30's
        step overshoots it every tick with a speed that grows without bound as e
        shrinks (|dq_N| 4e11 rad/s at the stretched pose: the QP then sends the joints
        from bound to bound). Bounded, |dq_N| = r_max e / 2: the pole is approached (or
        left) geometrically, without overshoot while r_max dt < 2. Away from the poles
        c = 1: the shipped tasks ask at most 0.21 1/s (hqp) and 4.9 1/s (pinv)."""
        dq_n = np.zeros(self.nv)
        g = value.grad_qm
        dq_n[N_BASE:] = self.cfg.k_N * g
        if not np.isfinite(dq_n).all():
            dq_n[:] = 0.0
            return dq_n
        rise = float(dq_n[N_BASE:] @ g)
        room = self.cfg.rise_max_per_s * (self.cfg.w1 * value.h1 + self.cfg.w2 * value.h2)
        if self.cfg.rise_max_per_s > 0 and rise > room:
            dq_n *= room / rise
        return dq_n

    def gravity_torque_norm(self, q: np.ndarray) -> float:
        """||W_tau tau_g|| (Nm), tau_g of this FEAE model (the paper's Fig. 6b at zero load)."""
        tau_g = pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, float))
        x = self.w_tau * tau_g[N_BASE:]
        return math.sqrt(x @ x)  # np.linalg.norm's sqrt(x . x)


class FeaeSchedule:
    """FEAE as a controller uses it tick after tick: when the gradient is computed, and
    when FEAE rests.

    - ``gradient_every`` = N > 1: grad H (and dq_N) is computed on every N-th tick and
      held in between; H itself is evaluated every tick.
    - ``converged_rate_per_s`` > 0: FEAE idles (dq_N = 0, no gradient) once the command
      raises H by less than that fraction of H per second, low-passed over
      ``converged_hold_s`` (its constrained optimum: the arm then stays still instead of
      creeping), and wakes when H falls ``resume_drop`` below where it idled.

    ``evaluate(q, J)`` gives this tick's (FeaeValue, dq_N); ``observe(dq, dt_s)`` takes
    the command that was sent, once per evaluation (a second call for the same one changes
    nothing: the objectives that share a schedule may each pass it on). Only this object
    keeps FEAE's memory between ticks."""

    def __init__(self, feae: Feae) -> None:
        self.feae, self.cfg = feae, feae.cfg
        self.nv = feae.nv
        cfg = self.cfg
        # the gradient only where something reads it: dq_N (k_N > 0) or the convergence test
        self._want = cfg.enabled and (cfg.k_N > 0 or cfg.converged_rate_per_s > 0)
        self.reset()

    def reset(self) -> None:
        """Forget the held gradient and the convergence state."""
        self.idle, self._slow_s, self._h_idle, self._rate_f = False, 0.0, math.nan, 0.0
        self._held: tuple[FeaeValue, np.ndarray] | None = None
        self._age = 0
        self.value: FeaeValue | None = None
        self._observed: FeaeValue | None = None

    def evaluate(self, q: np.ndarray, J: np.ndarray) -> tuple[FeaeValue, np.ndarray]:
        gradient = self._want and not self.idle
        held = self._held if gradient else None
        if held is not None and self._age + 1 < self.cfg.gradient_every:
            value = self.feae.evaluate(q, gradient=False, jacobian=J)
            value = dataclasses.replace(value, grad_qm=held[0].grad_qm)
            self._age += 1
            dq_n = held[1]
        else:
            value = self.feae.evaluate(q, gradient=gradient, jacobian=J)
            if gradient and self.cfg.k_N > 0:
                dq_n = self.feae.step_velocity(value)
            else:
                dq_n = np.zeros(self.nv)
            self._held = (value, dq_n) if gradient else None
            self._age = 0
        self.value = value
        return value, dq_n

    def observe(self, dq: np.ndarray, dt_s: float) -> None:
        """The command sent this tick (10) over the control period ``dt_s`` (s): advances
        the convergence test, once per evaluation."""
        cfg, value = self.cfg, self.value
        if cfg.converged_rate_per_s <= 0 or not cfg.enabled or value is None:
            return
        if value is self._observed:
            return
        self._observed = value
        h = value.h
        if self.idle:
            if h < self._h_idle * (1.0 - cfg.resume_drop):
                self.idle, self._slow_s = False, 0.0
            return
        rate = float(value.grad_qm @ dq[N_BASE:]) / max(abs(h), 1e-12)
        # the per-tick rate is noisy (sensor noise moves dq): low-pass it over the hold time
        a = dt_s / (cfg.converged_hold_s + dt_s)
        self._rate_f = rate if self._slow_s == 0.0 else self._rate_f + a * (rate - self._rate_f)
        self._slow_s += dt_s
        if self._slow_s >= cfg.converged_hold_s and self._rate_f < cfg.converged_rate_per_s:
            self.idle, self._h_idle = True, h


@dataclass(frozen=True)
class ForceEllipsoid:
    """The end effector's force manipulability ellipsoid in the world frame.

    The set {f_e : ||diag(1/tau_lim) (J_m^T f_e + tau_g)|| <= 1} (eq. 23-24 with the
    torque limits as the scaling): centre -G_q (the force at which the arm's motors
    carry no load; zero when gravity is left out), principal axes the columns of
    ``axes_world`` (unit vectors), ``radii_n`` the semi-axis lengths in N along them,
    in ascending order.
    """

    center_n: np.ndarray
    radii_n: np.ndarray
    axes_world: np.ndarray


def force_ellipsoid(
    robot,
    q: np.ndarray,
    tau_lim_nm: np.ndarray | None = None,
    include_gravity: bool = True,
) -> ForceEllipsoid:
    """Force manipulability ellipsoid (Yoshikawa) of the end effector at q (10).

    With W = diag(1 / tau_lim) (Nm^-1), f_e^T J_m W^2 J_m^T f_e <= 1 gives radii
    1/sqrt(lambda_i) (N) along the eigenvectors of J_m W^2 J_m^T. ``tau_lim_nm``
    defaults to the robot's (virtual) torque limits. The gravity centre uses the
    robot model's full gravity (handle included: that is what the motors carry).
    """
    q = np.asarray(q, dtype=float)
    lim = np.asarray(robot.params.tau_lim_nm if tau_lim_nm is None else tau_lim_nm, float)
    jm = robot.jacobian(q)[:3, N_BASE:]
    mat = jm @ np.diag(1.0 / lim**2) @ jm.T
    lam, vec = np.linalg.eigh(mat)
    radii = 1.0 / np.sqrt(np.maximum(lam, 1e-300))
    order = np.argsort(radii)
    center = np.zeros(3)
    if include_gravity:
        tau_g = robot.gravity(q[N_BASE:])
        center = -np.linalg.lstsq(jm.T, tau_g, rcond=None)[0]
    return ForceEllipsoid(center_n=center, radii_n=radii[order], axes_world=vec[:, order])
