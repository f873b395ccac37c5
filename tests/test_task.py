"""Task files are validated on load (every error one line naming the file and key), and
what needs the robot's model or the solvers where the run is built."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wmm_qp.errors import TaskFileError
from wmm_qp.task import load_task

TASKS = Path(__file__).resolve().parent.parent / "tasks"

GOOD = """
name = "probe"
q0 = "q0"
duration_s = 4.0
control_dt_s = 0.01
[controller]
kind = "hqp"
[admittance]
B_d = [200.0, 200.0, 550.0]
[[forces]]
start_s = 1.0
end_s = 3.0
ramp_s = 0.5
kind = "payload"
force_world_n = [0.0, 0.0, -10.0]
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "task.toml"
    p.write_text(text)
    return p


def test_a_good_task_file_loads_with_its_values_and_defaults(tmp_path):
    task = load_task(_write(tmp_path, GOOD))
    assert task.name == "probe" and task.controller.kind == "hqp"
    assert task.n_ticks == 400
    np.testing.assert_allclose(task.forces.force_at(2.0), [0.0, 0.0, -10.0])
    np.testing.assert_allclose(task.forces.force_at(1.25), [0.0, 0.0, -5.0])
    assert task.admittance.K_d == (0.0, 0.0, 1500.0)  # default from the paper


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ('kind = "hqp"', 'kind = "hqp"\nbogus = 1', "controller.bogus"),
        ("duration_s = 4.0", "duration_s = 4.0\nspeed = 1", "speed"),
        ('kind = "hqp"', 'kind = "magic"', "controller.kind"),
        ("duration_s = 4.0", 'duration_s = "long"', "duration_s"),
        ("B_d = [200.0, 200.0, 550.0]", "B_d = [200.0, -1.0, 550.0]", "admittance.B_d"),
        ("B_d = [200.0, 200.0, 550.0]", "B_d = [200.0, nan, 550.0]", "admittance.B_d"),
        ("B_d = [200.0, 200.0, 550.0]", "M_d = [inf, 100.0, 100.0]", "admittance.M_d"),
        ("B_d = [200.0, 200.0, 550.0]", "B_d = [200.0, 550.0]", "admittance.B_d"),
        ("end_s = 3.0", "end_s = 0.5", "forces[0].end_s"),
        ('kind = "payload"', 'kind = "gravity"', "forces[0].kind"),
        ('q0 = "q0"', 'q0 = "nowhere"', "q0"),
        ('q0 = "q0"', "q0 = [0.0, 1.0]", "q0"),
        ('q0 = "q0"', 'q0 = "q0"\nrobot = "missing_robot.toml"', "robot"),
    ],
)
def test_bad_task_files_get_a_one_line_error_naming_file_and_key(tmp_path, old, new, key):
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(TaskFileError) as info:
        load_task(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: {key}:"), msg


def test_a_missing_task_file_and_broken_toml_are_refused(tmp_path):
    with pytest.raises(TaskFileError, match="not found"):
        load_task(tmp_path / "absent.toml")
    with pytest.raises(TaskFileError, match="not valid TOML"):
        load_task(_write(tmp_path, "name = [unclosed"))


def test_overrides_are_validated_like_the_file(tmp_path):
    task = load_task(_write(tmp_path, GOOD))
    assert task.with_overrides(controller={"kind": "pinv"}).controller.kind == "pinv"
    with pytest.raises(TaskFileError, match="controller.kind"):
        task.with_overrides(controller={"kind": "nope"})


def test_every_shipped_task_file_loads():
    files = sorted(TASKS.glob("*.toml"))
    for f in files:
        load_task(f)


def test_tasks_readme_documents_every_option_as_the_code_defines_it():
    from wmm_qp.task import options_markdown

    readme = (TASKS / "README.md").read_text()
    assert options_markdown() in readme, "regenerate: python -m wmm_qp.task"


def test_every_reproduction_row_has_a_check_that_can_fail_and_pinv_reports_no_backend(robot):
    # the rows from short runs of every experiment: what matters here is each row's rule
    from wmm_qp.runtime.run import run_task
    from wmm_qp_tools.reproduce.experiments import EXPERIMENTS, task_for
    from wmm_qp_tools.reproduce.table import build_rows

    results = {
        e.key: run_task(task_for(e).with_overrides(duration_s=0.05), robot=robot)
        for e in EXPERIMENTS
    }
    rows = build_rows(results)
    assert len(rows) > 40
    for r in rows:
        probes = (-1e9, -1.0, 0.0, 1.0, 1e9)
        assert not all(r.check(o, r.paper) for o in probes), (r.experiment, r.quantity)
    for e in EXPERIMENTS:
        m = results[e.key].metrics
        assert (m["solver"] is None) == (m["controller"] in ("pinv", None)), e.key  # None: hold


def test_what_needs_the_robots_model_is_checked_where_the_run_is_built(tmp_path):
    from wmm_qp.runtime import run_task
    from wmm_qp.runtime.task_check import check_task

    q0 = "q0 = [0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 1.57, 0.0, -0.52, 0.0]"
    path = _write(tmp_path, GOOD.replace('q0 = "q0"', q0).replace('kind = "hqp"',
                  'kind = "hqp"\nsolver = "gurobi"'))  # fmt: skip
    task = load_task(path)  # read: no model, no solver
    assert task.controller.solver == "gurobi" and task.q0[4] == 3.0
    with pytest.raises(TaskFileError, match=r"q0: entry 4 \(joint_2\) is 3, outside"):
        check_task(task)
    rrd = tmp_path / "run.rrd"
    with pytest.raises(TaskFileError, match="q0: entry 4"):
        run_task(task, rrd_path=rrd)
    assert not rrd.exists()  # refused before anything is written
    fixed = task.with_overrides(q0=np.zeros(10))
    with pytest.raises(TaskFileError, match="controller.solver: unknown QP solver 'gurobi'"):
        check_task(fixed)
    assert check_task(fixed.with_overrides(controller={"solver": "daqp-hier"})).q0[4] == 0.0
