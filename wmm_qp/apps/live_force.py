"""The force of a MuJoCo mouse perturbation, as an external force on the handle.

MuJoCo's viewer turns a drag (Ctrl + right mouse on a body) into a spring between the
grabbed point and the mouse's reference point, ``mjv_applyPerturbForce``:

    f = k_vis * m_local * (p_ref - p_grab)  (+ MuJoCo's damping of the body's velocity)

with ``k_vis = model.vis.map.stiffness`` (100 / s^2 for the robot file) and ``m_local`` the
grabbed body's subtree mass. :class:`PerturbationForce` evaluates exactly that on a display
copy of the robot's state and takes its translational part as the user's push on the
handle (the user holds the cane by the handle, whichever link was grabbed: the observer
estimates a force at the handle), clipped to ``max_force_n``. The live viewer and the
scripted test both go through :meth:`PerturbationForce.update`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from wmm_qp.errors import WmmError


class PerturbationForce:
    """A force source (``force_world_n(t_s)``): ``pose(qpos, qvel)`` sets the display copy
    to the robot's state, ``update(perturb)`` evaluates the perturbation there."""

    def __init__(self, model: mujoco.MjModel, max_force_n: float = 60.0) -> None:
        if not np.isfinite(max_force_n) or max_force_n <= 0:
            raise WmmError(f"max_force_n must be > 0, got {max_force_n!r}")
        self.model = model
        self.data = mujoco.MjData(model)  # the display copy: never the plant's state
        self.max_force_n = float(max_force_n)
        self.f_world_n = np.zeros(3)

    def pose(self, qpos: np.ndarray, qvel: np.ndarray) -> mujoco.MjData:
        """The display copy at the robot's state (what the viewer draws)."""
        d = self.data
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(self.model, d)
        return d

    def update(self, perturb: mujoco.MjvPerturb) -> np.ndarray:
        """The push under ``perturb`` at the last pose (zero when nothing is grabbed or
        the drag is a rotation)."""
        d = self.data
        f = np.zeros(3)
        translate = int(perturb.active) & int(mujoco.mjtPertBit.mjPERT_TRANSLATE)
        if perturb.select > 0 and translate:
            d.xfrc_applied[:] = 0.0
            mujoco.mjv_applyPerturbForce(self.model, d, perturb)
            f = d.xfrc_applied[perturb.select, :3].copy()
            norm = float(np.linalg.norm(f))
            if norm > self.max_force_n:
                f *= self.max_force_n / norm
        self.f_world_n = f
        return f

    def force_world_n(self, t_s: float) -> np.ndarray:  # noqa: ARG002 - the source signature
        return self.f_world_n
