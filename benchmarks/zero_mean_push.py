"""Drift under a zero-mean push: a +-10 N sine in x at 0.5 Hz for 20 s on
``tasks/admittance_feae.toml`` (after its tare), per controller; the drift is the handle's
mean position over the last two periods minus its mean over the first two (whole periods,
so the sine's own offset cancels). A biased estimate drifts the cane at bias / B_d.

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


def drift_mm(controller: str) -> np.ndarray:
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(
        duration_s=END_S + 1.0, forces=ForceSchedule([SINE]), controller={"kind": controller}
    )
    log = run_task(task).log
    t, x = log["t_s"], log["x_ee_m"][:, :2]

    def mean_over(a_s: float) -> np.ndarray:
        k = (t >= a_s) & (t < a_s + 2 * PERIOD_S)
        return x[k].mean(axis=0)

    return 1000.0 * (mean_over(END_S - 2 * PERIOD_S) - mean_over(START_S))


def main() -> None:
    controllers = sys.argv[1].split(",") if len(sys.argv) > 1 else ["pinv", "hqp"]
    for c in controllers:
        d = drift_mm(c)
        print(f"{c:5s} drift over {END_S - START_S - 2 * PERIOD_S:g} s: x {d[0]:+.1f} mm, "
              f"y {d[1]:+.1f} mm")  # fmt: skip


if __name__ == "__main__":
    main()
