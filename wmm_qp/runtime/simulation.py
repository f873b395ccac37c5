"""The run of a simulated robot: the controller's loop, and between its ticks what only a
simulator does, the physics stepped and the ground truth logged.

Per tick (:meth:`Simulation.tick`): the pipeline's tick (read, control, command), the
plant's truth at the reading's instant into the same row (the state, the forces, the
torques and contacts of the period just ended), then the plant's step. What the log derives
from the true state (the end effector, FEAE's H where the controller did not evaluate it,
||W_tau g||, the clearances) is computed per block of rows by :meth:`Simulation.complete`,
when the rows go to the recording and at the end, not in the tick: the loop's path from one
reading to the next has only the pipeline and the physics on it.
"""

from __future__ import annotations

import math

from wmm_qp.control.feae import Feae
from wmm_qp.records.runlog import RunLog
from wmm_qp.runtime.pipeline import Pipeline
from wmm_qp.sim.truth_clearance import TruthClearance


class Simulation:
    """``pipe`` on its simulated robot (``pipe.plant``, a :class:`wmm_qp.sim.Plant`).

    ``tick(i, log)`` runs tick i and steps the plant; ``complete(log)`` fills the derived
    truth of the rows logged since the last call (rows ``[completed, log.n)``)."""

    def __init__(self, pipe: Pipeline) -> None:
        self.pipe = pipe
        self.plant = pipe.plant
        self.robot_true = pipe.robot_true
        self.clearance = TruthClearance(pipe.robot_true.params, pipe.task.obstacles)
        # FEAE's H and ||W_tau g|| on the controller's own model (Fig. 6b), at the true q
        self.feae = Feae(pipe.robot, pipe.task.feae)
        self.forces = pipe.observer is not None  # a plant with forces and torques
        self.completed = 0

    def tick(self, i: int, log: RunLog) -> None:
        """Tick ``i`` logged with the truth it saw, then the physics one period on."""
        self.pipe.tick(i, log, self._truth)
        self.plant.step()

    def _truth(self, i: int, d: dict) -> None:
        tr = self.plant.truth()
        # the tick's instant on the plant's clock: the controller's i dt, moved by the
        # sampling jitter alone (zero mean, never drifting), at which the forces act
        if math.isfinite(tr.t_s):
            d["t_s"][i] = tr.t_s
        d["q"][i] = tr.q
        d["dq"][i] = tr.dq
        if tr.contact_force_n is not None:
            d["contact_force_n"][i] = tr.contact_force_n
        if self.forces:
            d["tau_applied_nm"][i] = tr.tau_applied_nm
            d["saturated"][i] = tr.saturated
            d["f_true_world_n"][i] = tr.f_ext_world_n
            d["f_payload_world_n"][i] = tr.f_payload_world_n

    def complete(self, log: RunLog) -> None:
        """The columns derived from the true state, for the rows logged since the last
        call: x_ee_m, feae_h (where the controller did not evaluate it), tau_w_norm and
        the clearances."""
        d, fk, feae, measure = log.data, self.robot_true.fk, self.feae, self.clearance.measure
        x_ee, feae_h, tau_w, q_true = d["x_ee_m"], d["feae_h"], d["tau_w_norm"], d["q"]
        clearance, self_clearance, pair = (
            d["clearance_m"], d["self_clearance_m"], d["closest_pair_m"])  # fmt: skip
        for i in range(self.completed, log.n):
            q = q_true[i]
            x_ee[i] = fk(q)[0]
            if not math.isfinite(feae_h[i]):
                feae_h[i] = feae.value(q)
            tau_w[i] = feae.gravity_torque_norm(q)
            clearance[i], self_clearance[i], pair[i] = measure(q)
        self.completed = log.n
