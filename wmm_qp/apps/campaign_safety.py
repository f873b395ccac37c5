"""The safety family's scenarios (``--family safety``, the default): a start, a payload, a
push, a fault, model error and obstacles drawn on top of the base task (the draws:
:mod:`wmm_qp.apps.campaign`'s docstring)."""

from __future__ import annotations

from typing import Any

import numpy as np

from wmm_qp.apps.campaign_draws import draw_model_error, draw_start
from wmm_qp.sim.forces import ForceSchedule, ForceSegment

FAULT_KINDS = ("none", "stale", "nan", "tau_spike", "solver_raises", "infeasible")


def safety_scenario(spec, index: int, task, robot) -> tuple[dict[str, Any], dict[str, Any]]:
    """(the task's overrides, description) of safety scenario ``index``: a function of
    (spec.seed, index) only, drawn in this order from ``default_rng([seed, index])``
    (the obstacles from ``default_rng([seed, index, 1])``)."""
    rng = np.random.default_rng([spec.seed, index])
    T = task.duration_s
    start, q0 = _draw_start(rng, robot)
    desc: dict[str, Any] = {"index": index, "start": start}
    segments, push_dir = _draw_forces(rng, spec.startup_s, T, desc)
    desc["fault"], faults = _draw_fault(rng, T)
    realism = draw_model_error(rng)
    desc["mass_error"] = round(realism["mass_error"], 3)
    obstacles = obstacles_around(np.random.default_rng([spec.seed, index, 1]), q0, robot, push_dir)
    desc["obstacles"] = len(obstacles)
    changes = {
        "name": f"campaign_{spec.seed}_{index}",
        "q0": q0,
        "forces": ForceSchedule(segments),
        "faults": faults,
        "realism": realism,
        "obstacles": obstacles,
    }
    return changes, desc


def _draw_start(rng, robot) -> tuple[str, np.ndarray]:
    """The start's name and q0: one in 20 stretched, one in 20 with a joint at a limit."""
    start, q0 = draw_start(rng, robot, 0.1)
    special = rng.random()
    limited = np.flatnonzero(np.isfinite(robot.q_upper))
    if special < 0.05:
        start, q0[3:] = "stretched", 0.0
    elif special < 0.10:
        j = int(rng.choice(limited))
        q0[j] = _at_limit(robot, q0, j, upper=q0[j] > 0)
        start = f"{start}+joint{j - 2}_at_limit"
    return start, q0


def _draw_forces(rng, startup_s: float, T: float, desc: dict) -> tuple[list, float | None]:
    """A payload (half the runs) after the start-up and a push (70%): the force segments
    and the push's direction (rad, world; None without one), their sizes into ``desc``."""
    segments, push_dir = [], None
    if rng.random() < 0.5:
        f = float(rng.uniform(5.0, 30.0))
        ready = min(startup_s, 0.5 * T)  # a short --duration keeps half of it
        t0 = float(rng.uniform(max(0.2, ready), max(0.2, ready) + 0.5 * (T - ready)))
        segments.append(ForceSegment(t0, T + 1.0, (0.0, 0.0, -f), ramp_s=0.3, kind="payload"))
        desc["payload_n"] = round(f, 2)
    if rng.random() < 0.7:
        f = float(rng.uniform(5.0, 15.0))
        a = float(rng.uniform(-np.pi, np.pi))
        t0 = float(rng.uniform(0.0, 0.5 * T))
        length = float(rng.uniform(0.5, 1.5))
        force = (f * np.cos(a), f * np.sin(a), 0.0)
        push_dir = a
        segments.append(ForceSegment(t0, t0 + length, force, ramp_s=0.2, kind="user"))
        desc["push_n"] = round(f, 2)
    return segments, push_dir


def _draw_fault(rng, T: float) -> tuple[str, dict[str, Any]]:
    """The fault's kind and its ``[faults]`` options. Every option is drawn whatever the
    kind (the draws after it stay those of every kind)."""
    kind = str(rng.choice(FAULT_KINDS))
    t0 = float(rng.uniform(0.2, max(0.25, T - 0.5)))
    t0 = max(0.0, min(t0, T - 0.05))  # inside a short run (changes nothing from T = 0.3 s)
    window = [t0, t0 + float(rng.uniform(0.05, 0.4))]
    faults: dict[str, Any] = {
        "none": {},
        "stale": {"stale_s": window},
        "nan": {"nan_s": window},
        "tau_spike": {
            "tau_spike_at_s": t0,
            "tau_spike_joint": int(rng.integers(1, 8)),
            "tau_spike_nm": float(rng.uniform(-60.0, 60.0)),
        },
        "solver_raises": {"solver_raises_s": window},
        "infeasible": {"infeasible_s": window},
    }[kind]
    return kind, faults


def _self_clear(robot, q: np.ndarray) -> bool:
    """Whether no self-collision pair of the robot file overlaps at q."""
    from wmm_qp.robot.clearance import ClearanceScene

    if robot not in _SELF_SCENES:
        _SELF_SCENES[robot] = ClearanceScene(robot.params, (), margin_m=0.0, self_margin_m=0.01)
    c = _SELF_SCENES[robot].contacts(q)
    return not (len(c) and (c.dist_m[~c.is_feature] < 0.0).any())


def _at_limit(robot, q0: np.ndarray, j: int, upper: bool) -> float:
    """Joint j 0.01 rad inside a limit: the drawn one, else the other, where the arm does
    not pass through the robot there (the robot file's self-collision pairs: a start
    inside the base is no start); failing both, the drawn one moved inward until clear."""
    q = q0.copy()
    sides = [robot.q_upper[j] - 0.01, robot.q_lower[j] + 0.01]
    for value in sides if upper else sides[::-1]:
        q[j] = value
        if _self_clear(robot, q):
            return float(value)
    q[j] = sides[0] if upper else sides[1]
    step = -0.05 if upper else 0.05
    while not _self_clear(robot, q) and abs(q[j]) > 0.05:
        q[j] += step
    return float(q[j])


_SELF_SCENES: dict = {}


def obstacles_around(rng, q0: np.ndarray, robot, toward: float | None = None) -> tuple:
    """1-3 obstacles around the robot at q0, each 8-40 cm clear of it (the robot file's
    collision geoms): boxes, cylinders or walls, in random directions, the first in the
    direction ``toward`` (rad, world) if given."""
    from wmm_qp.robot.clearance import ClearanceScene
    from wmm_qp.robot.obstacle import Obstacle

    placed: list = []
    for k in range(int(rng.integers(1, 4))):
        a = toward if (k == 0 and toward is not None) else float(rng.uniform(-np.pi, np.pi))
        shape = str(rng.choice(["box", "cylinder", "plane"]))
        want = float(rng.uniform(0.08, 0.40))
        u = np.array([np.cos(a), np.sin(a), 0.0])

        def at(r: float, a=a, u=u, shape=shape, k=k) -> Obstacle:
            centre = (q0[0] + r * u[0], q0[1] + r * u[1], 0.0)
            name = f"{shape}_{k}"
            if shape == "plane":  # a wall facing the robot
                return Obstacle(name, "plane", centre, normal=(-u[0], -u[1], 0.0))
            size = (0.15, 0.6, 1.0) if shape == "box" else (0.12, 1.0)
            return Obstacle(name, shape, centre, size, rpy_deg=(0.0, 0.0, np.degrees(a)))

        r = 2.0
        for _ in range(3):  # the clearance shrinks about one for one as the obstacle nears
            scene = ClearanceScene(robot.params, (at(r),), margin_m=3.0, self_margin_m=0.0)
            c = scene.contacts(q0)
            r -= float(c.dist_m.min()) - want if len(c) else 0.0
        ob = at(r)
        scene = ClearanceScene(robot.params, (*placed, ob), margin_m=3.0, self_margin_m=0.0)
        c = scene.contacts(q0)
        if len(c) and c.dist_m.min() >= 0.05:
            placed.append(ob)
    return tuple(placed)
