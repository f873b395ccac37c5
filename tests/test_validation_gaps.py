"""Inputs that used to be taken in silence, or to end in a traceback, are refused with one
line and exit 2 before anything runs: clocks that do not agree, fault windows that never
fire, an empty solver, a compare with a bad or empty list."""

from __future__ import annotations

from pathlib import Path

import pytest

from wmm_qp.apps import cli

TASK = Path(__file__).resolve().parent.parent / "tasks" / "admittance_feae.toml"
BASE = 'name = "t"\nduration_s = 1.0\ncontrol_dt_s = 0.01\n'

CASES = {
    "physics step that does not divide the period": (
        BASE + "[plant]\nphysics_dt_s = 0.007\n", "plant.physics_dt_s"),
    "a 10 s control period": (BASE.replace("0.01", "10").replace("1.0", "100.0"), "control_dt_s"),
    "a period of 1e-300 s": (BASE.replace("0.01", "1e-300"), "control_dt_s"),
    "a window after the end": (BASE + "[faults]\nnan_s = [2.0, 3.0]\n", "faults.nan_s"),
    "a window between two ticks": (BASE + "[faults]\nstale_s = [0.101, 0.105]\n",
                                   "faults.stale_s"),
    "a spike after the end": (BASE + "[faults]\ntau_spike_at_s = 5.0\ntau_spike_nm = 10.0\n",
                              "faults.tau_spike_at_s"),
    "a solver fault in a hold task": (
        BASE + 'mode = "hold"\n[faults]\nsolver_raises_s = [0.2, 0.4]\n', "faults.solver_raises_s"),
}  # fmt: skip


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_a_task_whose_clocks_disagree_is_refused_with_its_key(tmp_path, capsys, case):
    text, key = CASES[case]
    task = tmp_path / "task.toml"
    task.write_text(text)
    rc = cli.main(["run", str(task), "--no-rrd", "--quiet", "--json"])
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert rc == 2 and "\n" not in err, err
    assert f"{task}: {key}" in err
    assert captured.out == ""


def test_a_huge_duration_is_one_line_not_a_memory_error(tmp_path, capsys):
    task = tmp_path / "task.toml"
    task.write_text(BASE.replace("1.0", "86400.0").replace("0.01", "0.001"))  # 8.6e7 ticks
    rc = cli.main(["run", str(task), "--no-rrd", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and "memory" in err


def test_a_duration_past_a_day_is_refused_by_its_range(tmp_path, capsys):
    task = tmp_path / "task.toml"
    task.write_text(BASE.replace("1.0", "1e9"))
    rc = cli.main(["run", str(task), "--no-rrd", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and f"{task}: duration_s: must be <= 86400" in err


@pytest.mark.parametrize("option", ["--solver", "--controller"])
def test_an_empty_solver_or_controller_is_refused_not_ignored(capsys, option):
    rc = cli.main(["run", str(TASK), option, "", "--no-rrd", "--quiet", "--duration", "0.1"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and "''" in err


@pytest.mark.parametrize(
    ("controllers", "solvers", "match"),
    [("pinv,hqp,magic", None, "magic"), (",", None, "--controllers"),
     ("hqp", "osqp,,daqp", "--solvers"), ("hqp", "osqp,gurobi", "gurobi")],
)  # fmt: skip
def test_compare_refuses_a_bad_list_before_running_anything(
    tmp_path, capsys, controllers, solvers, match
):
    argv = ["compare", str(TASK), "--controllers", controllers, "--out", str(tmp_path / "c"),
            "--duration", "0.2", "--quiet"]  # fmt: skip
    rc = cli.main(argv + (["--solvers", solvers] if solvers else []))
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert rc == 2 and "\n" not in err and match in err, err
    assert captured.out == "" and not (tmp_path / "c").exists()  # nothing ran, nothing written


@pytest.mark.parametrize("body", ["", "forearm_link"], ids=["handle", "forearm"])
def test_a_force_the_arm_cannot_hold_is_named_as_the_cause_of_a_divergence(tmp_path, body):
    # 1e9 N is past a task file's range (and refused there); built in Python it runs
    from wmm_qp.apps.run_command import run_outcome
    from wmm_qp.runtime.run import run_task
    from wmm_qp.sim.forces import ForceSchedule, ForceSegment
    from wmm_qp.task import load_task

    task = tmp_path / "task.toml"
    task.write_text(BASE)
    push = ForceSegment(0.1, 0.9, (1e9, 0.0, 0.0), ramp_s=0.05, body=body)
    result = run_task(load_task(task).with_overrides(forces=ForceSchedule([push])))
    assert run_outcome("run", result) == 1
    cause = result.log.meta["plant_diverged_cause"]
    assert "external force" in cause and "torque limit" in cause
    assert (body or "the handle") in cause
