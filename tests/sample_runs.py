"""A RunLog filled from a short kinematic trajectory of the real robot (test helper).

Joint 2 and the base move along smooth curves; the true force comes from a real
ForceSchedule (a push in y, then a payload in z); the torques are the real gravity torques
plus noise; the remaining columns are random. It exercises every column of the run log.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.records.runlog import COLUMNS, RunLog
from wmm_qp.robot import RobotModel
from wmm_qp.sim.forces import ForceSchedule, ForceSegment

SEGMENTS = (
    ForceSegment(0.1, 0.5, (0.0, 10.9, 0.0), ramp_s=0.1, kind="user"),
    ForceSegment(0.5, 0.95, (0.0, 0.0, -10.0), ramp_s=0.1, kind="payload"),
)


def kinematic_runlog(
    robot: RobotModel, n_ticks: int = 1000, dt_s: float = 1e-3, seed: int = 0, observer: bool = True
) -> RunLog:
    rng = np.random.default_rng(seed)
    schedule = ForceSchedule(SEGMENTS)
    lim = np.asarray(robot.params.tau_lim_nm, dtype=float)
    w_tau = np.asarray(robot.params.w_tau, dtype=float)
    meta = {
        "task": "kinematic_sample",
        "controller": "pinv",
        "solver": None,
        "control_dt_s": dt_s,
        "duration_s": n_ticks * dt_s,
        "tau_lim_nm": lim.tolist(),
        "q_lower": [None if not np.isfinite(v) else float(v) for v in robot.q_lower],
        "q_upper": [None if not np.isfinite(v) else float(v) for v in robot.q_upper],
        "K_d": [0.0, 0.0, 1500.0],
        "forces": [
            {
                "start_s": s.start_s,
                "end_s": s.end_s,
                "ramp_s": s.ramp_s,
                "kind": s.kind,
                "force_world_n": list(s.force_world_n),
            }
            for s in SEGMENTS
        ],
        "observer": observer,
        "feae": {"enabled": False, "delta": [0.0, 0.0, 1.0]},
        "interrupted": False,
    }
    log = RunLog(capacity=n_ticks, meta=meta)
    d = log.data
    for i in range(n_ticks):
        t = i * dt_s
        q = robot.q0.copy()
        q[0] = 0.05 * t
        q[4] += 0.4 * np.sin(2.0 * np.pi * t)
        dq = np.zeros(10)
        dq[0] = 0.05
        dq[4] = 0.8 * np.pi * np.cos(2.0 * np.pi * t)
        d["t_s"][i] = t
        d["q"][i] = q
        d["dq"][i] = dq
        d["q_meas"][i] = q + rng.normal(0.0, 1e-4, 10)
        g = robot.gravity(q[3:])
        tau = np.clip(g + rng.normal(0.0, 0.5, 7), -lim, lim)
        d["tau_applied_nm"][i] = tau
        d["tau_m_nm"][i] = tau + rng.normal(0.0, 0.05, 7)
        d["saturated"][i] = (np.abs(tau) >= lim).astype(float)
        f = schedule.force_at(t)
        d["f_true_world_n"][i] = f
        d["f_payload_world_n"][i] = schedule.force_at(t, kind="payload")
        if observer:
            est = f + rng.normal(0.0, 0.8, 3)
            d["f_est_world_n"][i] = est
            d["f_adm_world_n"][i] = np.where(np.abs(est) > 3.0, est - 3.0 * np.sign(est), 0.0)
        x, _ = robot.fk(q)
        d["x_ee_m"][i] = x
        d["x_d_m"][i] = x + rng.normal(0.0, 1e-4, 3)
        d["dx_r"][i] = rng.normal(size=6)
        d["u_cmd"][i] = rng.normal(size=11)
        d["feae_h"][i] = 0.0098 + 0.001 * t
        d["tau_w_norm"][i] = float(np.linalg.norm(w_tau * g))
        d["status"][i] = float(rng.choice([0, 0, 0, 1, 2]))
        d["active_bounds"][i] = float(rng.integers(0, 5))
        d["solve_time_us"][i] = rng.uniform(20.0, 80.0)
        d["tick_time_us"][i] = rng.uniform(100.0, 300.0)
        d["nan_command"][i] = 0.0
        log.commit()
    assert set(d) == set(COLUMNS)
    return log
