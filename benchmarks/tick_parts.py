# ruff: noqa  (a measurement script: kept compact)
"""Where one hqp/daqp-hier tick goes: each part called alone at one of the bench's configurations (min of 5 x 3000 calls, warm caches). Usage: python benchmarks/tick_parts.py (see BENCHMARKS.md, session 2)."""

import dataclasses, timeit
import numpy as np
from wmm_qp.apps import bench
from wmm_qp.robot import RobotModel
from wmm_qp.task import load_task
from wmm_qp.control.qp import HardConstraints

task = load_task(bench.DEFAULT_TASK).with_overrides(
    control_dt_s=0.001, plant={"physics_dt_s": 0.001}
)
robot = RobotModel(task.robot_file)
samples = bench.make_samples(robot, task, 32, 0)
cfg = dataclasses.replace(task.controller, kind="hqp", solver="daqp-hier")
c = bench.ClosedLoopTick("x", "f", task, robot, samples, cfg, task.feae)
for k in range(64):
    c.run(k % 32)
ctrl = c.controller
conf = ctrl.configuration
s = samples[5]
c.run(5)
dx_r = c.reference.twist(s.q, s.x_d_m, s.dx_d_m_s)
f = c.f_adm[5]


def T(name, fn, n=3000):
    t = min(timeit.repeat(fn, number=n, repeat=5)) / n * 1e6
    print(f"{name:40s} {t:7.2f} us")


T("step", lambda: ctrl.step(s.q, dx_r, f))
T("configuration.update", lambda: conf.update(s.q, f, f_rate_world_n_s=ctrl.load_rate.rate_n_s))
T("dtau (derivative)", lambda: conf._static_torque_derivative(conf._q_torque, conf.f_ext_world_n))
b = ctrl.bounds()
T("bounds", lambda: ctrl.bounds())
T("  position", lambda: ctrl.position_limit.compute_bounds(conf, 0.001))
T("  wheel rows", lambda: ctrl.wheel_limit.compute_rows(conf, 0.001))
T("  torque rows", lambda: ctrl.torque_limit.compute_rows(conf, 0.001))
T("  reachable prev", lambda: ctrl._reachable_previous(b.lb, b.ub, b.G[:22], b.h[:22]))
T("  accel box", lambda: ctrl.accel_limit.compute_box(conf))
T("  wheel accel rows", lambda: ctrl.wheel_accel_limit.compute_rows(conf, 0.001))
T("_solve", lambda: ctrl._solve(dx_r, ctrl.bounds()) if False else ctrl._solve(dx_r, b))
hard = HardConstraints(b.G, b.h.copy(), b.lb, b.ub)
T("_levels", lambda: ctrl._levels(dx_r, hard))
T("  headroom rows", lambda: ctrl.headroom_task.rows(conf))
dq = ctrl._levels(dx_r, hard)[0]
T("active", lambda: ctrl._active(dq, b))
T("output", lambda: ctrl._output(dq, s.q, "ok", (), 0.0, False, dx_r))
T("observer.update", lambda: c.observer.update(c._reading(1.0, s.q, s.dq, s.tau_m_nm)))
T("feae.evaluate", lambda: conf.feae_model.evaluate(s.q, jacobian=conf.J))
T("reference.twist", lambda: c.reference.twist(s.q, s.x_d_m, s.dx_d_m_s))
T("admittance.step", lambda: c.admittance.step(f))
T("plant.command", lambda: c.plant.command(np.zeros(11)))
ob = c.observer
qm, dqm = s.q[3:], s.dq[3:]
T("obs _dynamics", lambda: ob._dynamics(qm, dqm))
T("obs _friction", lambda: ob._friction(dqm))
T("obs _update", lambda: ob._update(qm, dqm, s.tau_m_nm, 0.001, False))
td = ob._tau_d.copy()
T("obs force_from_torque", lambda: ob.force_from_torque(s.q, td))
T("robot.jacobian (miss)", lambda: (robot._kin.__setattr__("jac_key", None), robot.jacobian(s.q)))
from wmm_qp.estimation.base import deadband

ff = np.array([1.0, 0.1, -3.0])
T("deadband", lambda: deadband(ff, 0.5))
fe = conf.feae_model
T("feae H only", lambda: fe.evaluate(s.q, gradient=False, jacobian=conf.J))
import pinocchio as pin

T("pin gravity derivs", lambda: pin.computeGeneralizedGravityDerivatives(fe.model, fe.data, s.q))
T("pin gravity", lambda: pin.computeGeneralizedGravity(fe.model, fe.data, s.q))
T("pin crba", lambda: pin.crba(robot.pin_model, robot.pin_data, s.q))
T(
    "pin jac",
    lambda: pin.computeFrameJacobian(
        robot.pin_model, robot.pin_data, s.q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
    ),
)
T(
    "pin static torque derivs",
    lambda: pin.computeStaticTorqueDerivatives(conf.pin_model, conf.pin_data, s.q, conf._fext),
)
T("mink update", lambda: super(type(conf), conf).update(s.q))
T("dj_contract", lambda: fe._dj_contract_many(fe._c_rows, fe._v_rows))
be = ctrl.backend
st = list(be._stacked.values())[-1]
T("daqp _call (stacked)", lambda: be._call(st.H, st.f, st.A, st.bu, st.bl, st.sense, st.breaks))
import daqp

T(
    "daqp.solve raw",
    lambda: daqp.solve(
        st.H, st.f, st.A, st.bu, st.bl, st.sense, rho_soft=1e-9, break_points=st.breaks
    ),
)
from wmm_qp.control.qp import LeastSquaresLevel

lv = [LeastSquaresLevel(conf.J, dx_r, "ee"), LeastSquaresLevel(np.eye(10), np.zeros(10), "f")]
T("fill", lambda: st.fill(lv, hard) if st.A.shape[0] == 22 + 16 else None)
T("ee compute_error", lambda: -ctrl.ee_task.compute_error(conf) / 0.001)
