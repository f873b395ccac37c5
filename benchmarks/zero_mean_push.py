"""Drift under a zero-mean push: a +-10 N sine in x at 0.5 Hz for 20 s on
``tasks/admittance_feae.toml`` (after its tare), per controller; the drift is the handle's
mean position over the last two periods minus its mean over the first two (whole periods,
so the sine's own offset cancels). A biased estimate drifts the cane at bias / B_d. Also
the handle's response to the push against the admittance's 1 / (M_d s + B_d): its gain
(% off) and its phase beyond the model's (deg), with the task's deadband and without.

    python benchmarks/zero_mean_push.py [pinv,hqp]
"""

from __future__ import annotations

import sys

import numpy as np

from wmm_qp.paths import TASKS_DIR
from wmm_qp.runtime.run import run_task
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.task import load_task

START_S, END_S, PERIOD_S = 4.0, 24.0, 2.0
SINE = ForceSegment(START_S, END_S, (10.0, 0.0, 0.0), ramp_s=0.0, shape="sine",
                    frequency_hz=1.0 / PERIOD_S)  # fmt: skip


def drift_mm(controller: str, deadband_n: float | None = None) -> tuple[np.ndarray, dict]:
    """The drift (mm, x and y) and the push's ``response`` metrics."""
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(
        duration_s=END_S + 1.0, forces=ForceSchedule([SINE]), controller={"kind": controller}
    )
    if deadband_n is not None:
        task = task.with_overrides(observer={"deadband_n": deadband_n})
    result = run_task(task)
    log = result.log
    t, x = log["t_s"], log["x_ee_m"][:, :2]

    def mean_over(a_s: float) -> np.ndarray:
        k = (t >= a_s) & (t < a_s + 2 * PERIOD_S)
        return x[k].mean(axis=0)

    drift = 1000.0 * (mean_over(END_S - 2 * PERIOD_S) - mean_over(START_S))
    return drift, result.metrics["segments"][0]["response"] | {"task": task}


def main() -> None:
    controllers = sys.argv[1].split(",") if len(sys.argv) > 1 else ["pinv", "hqp"]
    from wmm_qp.records.frequency_response import admittance_response

    for c in controllers:
        for deadband_n in (None, 0.0):
            d, r = drift_mm(c, deadband_n)
            adm = r["task"].admittance
            gain, phase = admittance_response(adm.M_d[0], adm.B_d[0], SINE.frequency_hz)
            which = "deadband off" if deadband_n == 0.0 else "task's deadband"
            g_pct = 100 * (r["gain_m_s_per_n"] / gain - 1)
            print(f"{c:5s} {which:15s} drift over {END_S - START_S - 2 * PERIOD_S:g} s: x"
                  f" {d[0]:+.1f} mm, y {d[1]:+.1f} mm; gain {g_pct:+.1f}%, phase"
                  f" {r['phase_deg'] - phase:+.1f} deg beyond the model")  # fmt: skip


if __name__ == "__main__":
    main()
