"""Contacts off the handle against the estimate check: which it catches, how soon, how hard
the robot pressed first.

The campaign's base task (``tasks/campaign.toml``: from q_feae, no tare), a user leading
the cane forward with ``PUSH_N`` from 0.5 s, and one obstacle the arm meets on the way:

- ``shelf``: a slab at elbow height ahead (its underside at 0.58 m): the top of the
  forearm and the elbow reach it, the handle and the chassis pass under;
- ``edge``: a table edge at the handle's height: the handle, the arm's front-most part,
  meets it, which the observer must read as a force at the handle, not as a fault;
- ``post``: a post ahead, beside the handle's path, in the chassis' (the base's front
  is ahead of the handle at q_feae): the base stops against it.

Each with the ``collision`` constraint off (the arm is led into the obstacle) and, for
comparison, on (the constraint keeps it clear). Printed per run: the parts in contact
(ticks, largest force), the first contact's time, the estimate check's first trip (its
test and figures) and its delay after the first contact, the fit's largest residual,
and the handle's travel after the first contact.

    python benchmarks/contact_detection.py [--markdown]
"""

from __future__ import annotations

import argparse

import numpy as np

PUSH_N, DURATION_S = 12.0, 8.0

SCENES = {
    "shelf": {"shape": "box", "pos_m": (1.0, 0.0, 0.6), "size_m": (0.4, 0.6, 0.02)},
    "edge": {"shape": "box", "pos_m": (1.25, 0.0, 0.49), "size_m": (0.4, 0.6, 0.04)},
    "post": {"shape": "cylinder", "pos_m": (1.1, 0.18, 0.0), "size_m": (0.05, 0.6)},
}


def one(scene: str, collision: bool, controller: str = "hqp") -> dict:
    """Run one scene; its row."""
    from wmm_qp.apps.campaign import BASE_TASK
    from wmm_qp.robot.obstacle import Obstacle
    from wmm_qp.runtime import run_task
    from wmm_qp.sim.forces import ForceSchedule, ForceSegment
    from wmm_qp.task import load_task

    shape = SCENES[scene]
    push = ForceSegment(0.5, DURATION_S, (PUSH_N, 0.0, 0.0), ramp_s=0.5)
    forces = ForceSchedule([push])
    obstacle = Obstacle(scene, shape["shape"], shape["pos_m"], shape["size_m"])
    task = load_task(BASE_TASK).with_overrides(
        duration_s=DURATION_S,
        forces=forces,
        obstacles=(obstacle,),
        controller={"kind": controller},
        stack={"collision": {"enabled": collision}, "feae": {"base_yaw_weight": 1e4}},
    )
    res = run_task(task)
    log, m = res.log, res.metrics
    t = log["t_s"]
    touching = np.nan_to_num(log["contact_force_n"]) > 0.0
    first = int(np.argmax(touching.any(axis=1))) if touching.any() else None
    stops = m["safety_stops"] or []
    trip = stops[0] if stops else None
    x = log["x_ee_m"][:, :2]
    return {
        "scene": scene,
        "controller": controller,
        "collision": collision,
        "parts": m["contact_bodies"] or {},
        "contact_s": None if first is None else float(t[first]),
        "trip": trip,
        "delay_s": None if trip is None or first is None else trip["t_s"] - float(t[first]),
        "residual_max": m["residual_max"],
        "travel_after_mm": None
        if first is None
        else 1e3 * float(np.max(np.linalg.norm(x[first:] - x[first], axis=1))),
    }


def _trip_text(trip: dict | None) -> str:
    if trip is None:
        return "none"
    figs = ", ".join(
        f"{f['test']} {('joint ' + str(f['joint'])) if 'joint' in f else f['axis']}"
        f" {f['value']:.3g}/{f['limit']:.3g} {f['unit']}"
        for f in trip["figures"]
    )
    return f"{trip['t_s']:.2f} s ({figs})"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true", help="print the rows as a table")
    ap.add_argument("--scenes", default=",".join(SCENES))
    a = ap.parse_args(argv)
    rows = []
    for scene in a.scenes.split(","):
        for collision in (False, True):
            r = one(scene, collision)
            rows.append(r)
            parts = ", ".join(
                f"{k} {v['ticks']} ticks {v['force_max_n']:.0f} N" for k, v in r["parts"].items()
            )
            print(
                f"{scene:6s} collision={collision!s:5}: contact {parts or 'none'};"
                f" first at {r['contact_s']}; trip {_trip_text(r['trip'])};"
                f" delay {r['delay_s']}; residual max {r['residual_max']:.3g};"
                f" travel after contact {r['travel_after_mm']} mm",
                flush=True,
            )
    if a.markdown:
        print(
            "\n| obstacle | collision constraint | parts in contact (ticks, largest force) |"
            " first contact (s) | estimate check trips (s: test, figure / limit) |"
            " delay (s) | residual max (x tau_lim) | handle travel after contact (mm) |"
        )
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            parts = "; ".join(
                f"{k} {v['ticks']}, {v['force_max_n']:.0f} N" for k, v in r["parts"].items()
            )
            delay = "-" if r["delay_s"] is None else f"{r['delay_s']:.2f}"
            first = "-" if r["contact_s"] is None else f"{r['contact_s']:.2f}"
            travel = "-" if r["travel_after_mm"] is None else f"{r['travel_after_mm']:.0f}"
            print(
                f"| {r['scene']} | {'on' if r['collision'] else 'off'} | {parts or 'none'} |"
                f" {first} | {_trip_text(r['trip'])} | {delay} | {r['residual_max']:.3g} |"
                f" {travel} |"
            )


if __name__ == "__main__":
    main()
