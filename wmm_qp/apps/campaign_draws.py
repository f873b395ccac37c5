"""Draws both campaign families make, in one order (a family's later draws, and so its
scenarios, depend on it): a start and the model error."""

from __future__ import annotations

from typing import Any

import numpy as np


def draw_start(rng: np.random.Generator, robot, sigma_rad: float) -> tuple[str, np.ndarray]:
    """(name, q0): ``q0`` or ``q_feae`` of the robot file, the arm's joints perturbed
    (normal, ``sigma_rad``; kept 0.1 rad inside their limits), the base anywhere in a 2 m
    square about the origin with any heading."""
    start = str(rng.choice(["q0", "q_feae"]))
    q0 = robot.params.configuration(start)
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower + 0.1, -np.inf)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper - 0.1, np.inf)
    q0[3:] = np.clip(q0[3:] + rng.normal(0.0, sigma_rad, 7), lo[3:], hi[3:])
    q0[:2] = rng.uniform(-1.0, 1.0, 2)
    q0[2] = rng.uniform(-np.pi, np.pi)
    return start, q0


def draw_model_error(rng: np.random.Generator) -> dict[str, Any]:
    """A ``[realism]`` table: its own seed, link-mass error 0-10%, COM error 0-1 cm,
    friction-parameter error 0-30%."""
    return {
        "seed": int(rng.integers(0, 2**31 - 1)),
        "mass_error": float(rng.uniform(0.0, 0.1)),
        "com_error_m": float(rng.uniform(0.0, 0.01)),
        "friction_error": float(rng.uniform(0.0, 0.3)),
    }
