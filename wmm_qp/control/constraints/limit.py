"""Base classes of our limits: mink ``Limit`` subclasses that also give their rows in
velocity units (G dq <= h, dq in rad/s or m/s) and, for per-joint bounds, a box.

mink's form is G (dq dt) <= h dt: ``compute_qp_inequalities`` returns that, so these
limits can be handed to ``mink.solve_ik`` as they are.
"""

from __future__ import annotations

import abc

import mink
import numpy as np


class VelocityLimit(mink.Limit):
    """A limit with rows G dq <= h on the velocity dq (10)."""

    @abc.abstractmethod
    def compute_rows(self, configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(G, h) with G dq <= h, in velocity units."""

    @abc.abstractmethod
    def row_names(self) -> list[str]:
        """One name per row of ``compute_rows``."""

    def compute_qp_inequalities(self, configuration, dt: float) -> mink.Constraint:
        G, h = self.compute_rows(configuration, dt)
        return mink.Constraint(G=G, h=h * dt)


class BoxLimit(VelocityLimit):
    """A limit that is a box lb <= dq <= ub (entries may be +-inf)."""

    @abc.abstractmethod
    def compute_bounds(self, configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(lb, ub), each of the size of dq."""

    @abc.abstractmethod
    def variable_names(self) -> list[str]:
        """The name of each entry of dq."""

    def compute_rows(self, configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        lb, ub = self.compute_bounds(configuration, dt)
        n = lb.shape[0]
        eye = np.eye(n)
        up, lo = self.finite_upper, self.finite_lower
        return np.vstack([eye[up], -eye[lo]]), np.concatenate([ub[up], -lb[lo]])

    def row_names(self) -> list[str]:
        names = self.variable_names()
        up = [f"{n}_upper" for n, f in zip(names, self.finite_upper, strict=True) if f]
        lo = [f"{n}_lower" for n, f in zip(names, self.finite_lower, strict=True) if f]
        return up + lo

    # which entries are bounded at all (fixed by the robot, set by the constructor)
    finite_upper: np.ndarray
    finite_lower: np.ndarray
