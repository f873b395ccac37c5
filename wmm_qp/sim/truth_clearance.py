"""The true clearances of the simulated robot (from its true configuration, not from the
controller's model or measurements): the truth the collision metrics are computed from."""

from __future__ import annotations

import numpy as np

from wmm_qp.robot.clearance import ClearanceScene

RANGE_M = 1.0  # obstacles farther than this from every robot geom are "far" (NaN)
SELF_RANGE_M = 0.1  # self pairs farther apart than this are "far"
SHOWN_WITHIN_M = 0.3  # the closest pair's witness points are logged within this distance


class TruthClearance:
    """Per tick: the smallest robot-obstacle distance (m, NaN beyond ``RANGE_M`` or without
    obstacles), the smallest self-collision distance (NaN beyond ``SELF_RANGE_M``), and
    the closest robot-obstacle pair's witness points [p_robot, p_obstacle] (NaN beyond
    ``SHOWN_WITHIN_M``)."""

    def __init__(self, params, obstacles=()) -> None:
        self.has_obstacles = bool(obstacles)
        self.scene = ClearanceScene(params, obstacles, RANGE_M, SELF_RANGE_M)
        self._nan6 = np.full(6, np.nan)

    def measure(self, q: np.ndarray) -> tuple[float, float, np.ndarray]:
        clearance, witness, self_clearance = self.scene.closest(q)
        if witness is None or clearance > SHOWN_WITHIN_M:
            return clearance, self_clearance, self._nan6
        # witness is [p_1, p_2] of the pair (robot geom, obstacle): robot first
        return clearance, self_clearance, witness
