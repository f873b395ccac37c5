"""The force-estimation experiment (paper sec. 4.3, Fig. 7, Table 2).

The arm holds its position (zero velocity command; the joint servo holds) while the user
pushes the handle in z, then y, then x. The observer sees only the sensor readings and
its own (perturbed) model; its estimate is compared with the true force at the handle,
which stands in for the paper's wrist F/T sensor.

Error = estimated - true force, per world axis, over the whole run. The headline uses
the raw estimate (``force_error_*_n``), as the paper compares the observer's output with
the F/T sensor; the deadbanded estimate's errors are reported beside it
(``force_error_*_deadbanded_n``): the 3 N deadband adds up to 3 N of error by design.

    python -m wmm_qp.experiments.force_estimation                 # NDOB, default knobs
    python -m wmm_qp.experiments.force_estimation --observer momentum --perfect
    python -m wmm_qp.experiments.force_estimation --table         # error vs mass error
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.estimation import ObserverConfig, make_observer
from wmm_qp.robot import N_ARM, N_WHEELS, RobotModel
from wmm_qp.sim import FrictionParams, make_plant
from wmm_qp.sim.realism import perturbed_friction, perturbed_robot
from wmm_qp.task import Task, as_task

TASK_PATH = Path(__file__).resolve().parents[2] / "tasks" / "force_estimation.toml"
# Paper Table 2 (x, y, z), N
PAPER_MAX_N = (3.34, 3.02, 4.56)
PAPER_RMS_N = (1.14, 0.91, 1.02)
MASS_ERRORS = (0.0, 0.05, 0.10, 0.20)


def run_force_estimation(
    task: Task | str | Path | None = None,
    observer: str | ObserverConfig | None = None,
    *,
    perfect: bool = False,
    duration_s: float | None = None,
    robot: RobotModel | None = None,
    return_series: bool = False,
    **realism_overrides: Any,
) -> dict[str, Any]:
    """Run the experiment and return its force-error figures (N, per axis x, y, z).

    ``observer``: a kind ("ndob", "momentum") or a full ObserverConfig (default: the
    task's). ``perfect``: every realism knob off (exact model, clean sensors) before
    ``realism_overrides`` (RealismConfig fields, e.g. ``mass_error=0.1``) are applied.
    """
    task = as_task(task, TASK_PATH)
    realism = task.realism.perfect() if perfect else task.realism
    if realism_overrides:
        table = {**dataclasses.asdict(realism), **realism_overrides}
        realism = task.with_overrides(realism=table).realism
    if isinstance(observer, ObserverConfig):
        obs_cfg = observer
    elif observer is None:
        obs_cfg = task.observer
    else:
        obs_cfg = task.with_overrides(observer={"kind": observer}).observer
    dt = task.control_dt_s
    n_ticks = int(round((duration_s or task.duration_s) / dt))

    robot = robot or RobotModel(task.robot_file)
    plant = make_plant(task, robot=robot, realism_cfg=realism)
    robot_est = perturbed_robot(robot, realism)
    friction_est = perturbed_friction(FrictionParams.from_config(task.plant), realism)
    obs = make_observer(obs_cfg, robot_est, dt, friction_est)

    u = np.zeros(N_WHEELS + N_ARM)
    t = np.zeros(n_ticks)
    f_est = np.zeros((n_ticks, 3))
    f_db = np.zeros((n_ticks, 3))
    f_true = np.zeros((n_ticks, 3))
    wall = time.perf_counter()
    for k in range(n_ticks):
        r = plant.read()
        est = obs.update(r)
        t[k] = r.t_s
        f_est[k], f_db[k] = est.f_world_n, est.f_deadbanded_n
        f_true[k] = plant.truth().f_ext_world_n
        plant.command(u)
        plant.step()
    wall = time.perf_counter() - wall

    err, err_db = f_est - f_true, f_db - f_true
    out: dict[str, Any] = {
        "task": task.name,
        "observer": obs_cfg.kind,
        "perfect": perfect,
        "realism": dataclasses.asdict(realism),
        "duration_s": float(t[-1] + dt) if n_ticks else 0.0,
        "force_error_max_n": np.max(np.abs(err), axis=0).tolist(),
        "force_error_rms_n": np.sqrt(np.mean(err**2, axis=0)).tolist(),
        "force_error_max_deadbanded_n": np.max(np.abs(err_db), axis=0).tolist(),
        "force_error_rms_deadbanded_n": np.sqrt(np.mean(err_db**2, axis=0)).tolist(),
        "force_true_max_n": np.max(np.abs(f_true), axis=0).tolist(),
        "torque_saturation_ticks": plant.saturation_ticks.tolist(),
        "wall_time_s": wall,
    }
    out["beats_table2"] = bool(
        np.all(np.array(out["force_error_max_n"]) < PAPER_MAX_N)
        and np.all(np.array(out["force_error_rms_n"]) < PAPER_RMS_N)
    )
    if return_series:
        out["series"] = {
            "t_s": t,
            "f_est_world_n": f_est,
            "f_deadbanded_n": f_db,
            "f_true_world_n": f_true,
        }
    return out


def mass_error_table(
    task: Task | str | Path | None = None,
    mass_errors: tuple[float, ...] = MASS_ERRORS,
    observers: tuple[str, ...] = ("ndob", "momentum"),
) -> list[dict[str, Any]]:
    """One row per (observer, mass error), the other knobs at the task's values."""
    task = as_task(task, TASK_PATH)
    robot = RobotModel(task.robot_file)
    rows = []
    for kind in observers:
        for me in mass_errors:
            res = run_force_estimation(task, kind, robot=robot, mass_error=me)
            rows.append(
                {
                    "observer": kind,
                    "mass_error": me,
                    **{
                        k: res[k]
                        for k in ("force_error_max_n", "force_error_rms_n", "beats_table2")
                    },
                }
            )
    return rows


def _fmt(v: list[float]) -> str:
    return " / ".join(f"{x:.2f}" for x in v)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m wmm_qp.experiments.force_estimation")
    ap.add_argument("task", nargs="?", default=str(TASK_PATH))
    ap.add_argument("--observer", choices=("ndob", "momentum"))
    ap.add_argument("--perfect", action="store_true", help="every realism knob off")
    ap.add_argument("--mass-error", type=float, help="override [realism] mass_error")
    ap.add_argument("--seed", type=int, help="override [realism] seed")
    ap.add_argument("--table", action="store_true", help="error vs mass error 0/5/10/20%%")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.table:
        rows = mass_error_table(a.task)
        if a.json:
            print(json.dumps(rows))
        else:
            print("observer  mass_err  max x/y/z (N)        rms x/y/z (N)        beats T2")
            for r in rows:
                print(
                    f"{r['observer']:9s} {r['mass_error']:7.0%}  {_fmt(r['force_error_max_n']):20s}"
                    f" {_fmt(r['force_error_rms_n']):20s} {r['beats_table2']}"
                )
        return 0
    overrides = {}
    if a.mass_error is not None:
        overrides["mass_error"] = a.mass_error
    if a.seed is not None:
        overrides["seed"] = a.seed
    res = run_force_estimation(a.task, a.observer, perfect=a.perfect, **overrides)
    if a.json:
        print(json.dumps(res))
    else:
        print(f"{res['task']}  observer={res['observer']}  perfect={res['perfect']}")
        print(f"  max error x/y/z  {_fmt(res['force_error_max_n'])} N  (paper {_fmt(PAPER_MAX_N)})")
        print(f"  rms error x/y/z  {_fmt(res['force_error_rms_n'])} N  (paper {_fmt(PAPER_RMS_N)})")
        print(
            f"  deadbanded max   {_fmt(res['force_error_max_deadbanded_n'])} N,"
            f" rms {_fmt(res['force_error_rms_deadbanded_n'])} N"
        )
        print(
            f"  true peak |F|    {_fmt(res['force_true_max_n'])} N;"
            f" saturated ticks {res['torque_saturation_ticks']}; beats Table 2:"
            f" {res['beats_table2']}; wall {res['wall_time_s']:.1f} s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
