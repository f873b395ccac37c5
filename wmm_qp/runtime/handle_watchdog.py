"""The handle watchdog: the last line of defence of a cane that must never drop its user.

The admittance says where the handle should be. Along z it is the spring of eq. 4,

    M_d ddz_e + B_d dz_e + K_d z_e = F_z,      z_pred = z_0 + dz_user t + z_e,

a steady lean F_z sinks the handle by F_z / K_d. The watchdog runs that filter (the
admittance's own, :class:`~wmm_qp.control.admittance.AdmittanceFilter`) on the force the
admittance gets, ticking when the robot's admittance ticks, but without the loop's
back-calculation (which lets the admittance follow a handle that the bounds hold back,
and so would follow a sinking one down). The handle's height below that prediction,

    sink = z_pred - z_handle,        z_handle from the measured joint positions,

is what no lean explains: a joint that cannot carry the load, a command the servos do
not follow, an arm stretched out over a stopped base. Above ``sink_tolerance_m`` the
watchdog trips: the loop brakes and holds (the braking command, the reference frozen;
the servos keep the arm where it is, stiff), and stays so while the user leans on it.
Once the force the admittance gets (the deadband's output, which decides on the
low-passed estimate: the raw one's noise grows where the arm is stretched) has stayed
below ``release_n`` on every axis for ``release_s`` (the user let go), it releases, and
the loop takes up the admittance from where the handle is (no jump back to where the
admittance had been: the spring brings the handle back to its height).

Only a sink trips it, never a handle above its prediction: a handle held higher than
the admittance asks (a hold, a torque bound) drops nobody.
"""

from __future__ import annotations

import math

import numpy as np

from wmm_qp.control.admittance import AdmittanceFilter, AdmittanceState
from wmm_qp.control.admittance_config import AdmittanceConfig
from wmm_qp.runtime.watchdog_config import WatchdogConfig


class HandleWatchdog:
    """``advance(f)`` on every tick the admittance advances; ``check(...)`` every tick
    with a trusted reading; ``held``: the loop must hold this tick; ``sink_m``: this
    tick's sink (m, NaN before the first check)."""

    def __init__(
        self,
        cfg: WatchdogConfig,
        admittance: AdmittanceConfig,
        dt_s: float,
        acts: bool = True,
    ) -> None:
        self.cfg = cfg
        self.dt_s = float(dt_s)
        self.prediction = AdmittanceFilter(admittance, dt_s)
        self.acts = bool(acts)  # False: measure the sink, never hold (pinv)
        self._f = np.zeros(3)
        self.reset()

    def reset(self) -> None:
        self.state = AdmittanceState.rest()  # the prediction's; only z moves
        self.held = False
        self.trips = 0
        self.sink_m = math.nan
        self._quiet_s = 0.0

    def advance(self, f_adm_world_n: np.ndarray) -> None:
        """The prediction one tick on with the force the admittance got (its z)."""
        self._f[2] = f_adm_world_n[2]
        self.state = self.prediction.next(self.state, self._f)

    def rebase(self, state: AdmittanceState) -> None:
        """Predict from the admittance state ``state`` (z) on: the loop's, after a hold."""
        self.state = AdmittanceState(
            np.array([0.0, 0.0, state.x_e_m[2]]), np.array([0.0, 0.0, state.dx_e_m_s[2]])
        )

    def check(self, z_handle_m: float, z_nominal_m: float, f_adm_world_n) -> bool:
        """This tick's sink from the handle's height and the reference's own height
        z_0 + dz_user t (m); trips, or releases after ``release_s`` of a force to the
        admittance below ``release_n`` (``f_adm_world_n`` None: no estimate, not quiet).
        Returns whether it released this tick (the loop then takes up the admittance
        from the handle)."""
        self.sink_m = z_nominal_m + float(self.state.x_e_m[2]) - z_handle_m
        if not self.acts:
            return False
        if not self.held:
            if self.sink_m > self.cfg.sink_tolerance_m:
                self.held, self._quiet_s = True, 0.0
                self.trips += 1
            return False
        quiet = f_adm_world_n is not None and bool(
            np.all(np.abs(f_adm_world_n) < self.cfg.release_n)
        )
        self._quiet_s = self._quiet_s + self.dt_s if quiet else 0.0
        if self._quiet_s >= self.cfg.release_s - 1e-9:
            self.held, self._quiet_s = False, 0.0
            return True
        return False


def watchdog_acts(task) -> bool:
    """Whether a closed-loop run of ``task`` has a watchdog that holds (not pinv: see
    ``[watchdog] enabled``); with an admittance and an observer, one measures the sink
    in any case."""
    return (
        task.watchdog.enabled
        and task.admittance.enabled
        and task.mode == "closed_loop"
        and task.controller.kind != "pinv"
    )
