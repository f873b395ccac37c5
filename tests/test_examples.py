"""examples/base_heading: a custom objective found through its entry point (as once its
package is installed), named from a task file, run with `wmm-qp run`, and its user-side
tests passing on wmm_qp's testing API and pytest plugin."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wmm_qp.paths import PROJECT_DIR

EXAMPLE = PROJECT_DIR / "examples" / "base_heading"


@pytest.fixture
def installed_example(tmp_path, monkeypatch):
    """The example's distribution metadata (what `pip install` writes) on sys.path: its
    entry point is then found by importlib.metadata, the way an installed one is."""
    info = tmp_path / "wmm_qp_base_heading_example-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: wmm-qp-base-heading-example\n"
                                   "Version: 0.1.0\n")  # fmt: skip
    (info / "entry_points.txt").write_text(
        "[wmm_qp.objectives]\nbase_heading = wmm_base_heading:BaseHeading\n"
    )
    monkeypatch.syspath_prepend(str(EXAMPLE))
    monkeypatch.syspath_prepend(str(tmp_path))
    return os.pathsep.join([str(tmp_path), str(EXAMPLE)])


def test_the_custom_objective_is_at_most_forty_lines():
    assert len((EXAMPLE / "wmm_base_heading.py").read_text().splitlines()) <= 40


def test_the_task_names_the_custom_objective_and_the_base_faces_the_lead(installed_example):
    from wmm_qp.runtime import run_task
    from wmm_qp.task import load_task

    task = load_task(EXAMPLE / "heading_walk.toml").with_overrides(duration_s=8.0)
    assert task.stack.levels[1][0].type == "base_heading"
    res = run_task(task)
    theta = res.log["q"][:, 2]
    assert abs(theta[-1] - np.pi / 2) < 0.1  # led to +y from 2 s: the base faces +y
    m = res.metrics
    assert m["torque_saturation_ticks"] == 0 and m["fallback_ticks"] == 0
    assert m["primary_task_stuck_ticks"] == 0


def test_wmm_qp_run_runs_the_example_task(installed_example, capsys):
    from wmm_qp.apps.cli import main

    argv = ["run", str(EXAMPLE / "heading_walk.toml"), "--duration", "1.0", "--no-rrd",
            "--json", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["task"] == "heading_walk" and metrics["nan_commands"] == 0


def test_without_the_entry_point_the_task_is_refused_with_the_available_types(tmp_path):
    from wmm_qp.errors import TaskFileError
    from wmm_qp.task import load_task

    if _installed():
        pytest.skip("the example package is installed in this environment")
    with pytest.raises(TaskFileError, match=r"stack\.heading\.type: unknown objective type"):
        load_task(EXAMPLE / "heading_walk.toml")


def _installed() -> bool:
    from importlib import metadata

    return any(ep.name == "base_heading" for ep in metadata.entry_points(group="wmm_qp.objectives"))


def test_the_user_side_tests_pass_on_the_installed_package(installed_example):
    env = dict(os.environ, PYTHONPATH=installed_example)
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-o",
            "addopts=",
            "-p",
            "no:cacheprovider",
            str(EXAMPLE),
        ],  # fmt: skip
        capture_output=True,
        text=True,
        env=env,
        cwd=str(Path(installed_example.split(os.pathsep)[0])),
        timeout=600,
    )
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert "3 passed" in run.stdout


MINK_EXAMPLE = PROJECT_DIR / "examples" / "mink_stack"


def test_the_mink_example_script_meets_level_1_and_moves_toward_level_2s_target():
    """examples/mink_stack/mink_stack.py: mink's FrameTask over mink's PostureTask, with
    mink's limits: the handle reaches its target, the arm goes part of the way to q_feae
    (level 1 holds the handle's pose), and the script stays short."""
    import runpy

    script = MINK_EXAMPLE / "mink_stack.py"
    assert len(script.read_text().splitlines()) <= 80
    main = runpy.run_path(str(script))["main"]
    hand_m, posture_rad = main(duration_s=2.0)
    assert hand_m < 1e-3  # from 112 mm
    assert posture_rad < 0.5  # from 1.2 rad


def test_wmm_qp_run_runs_the_mink_example_task(capsys):
    from wmm_qp.apps.cli import main

    argv = ["run", str(MINK_EXAMPLE / "mink_cane.toml"), "--duration", "1.0", "--no-rrd",
            "--json", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["task"] == "mink_cane" and metrics["nan_commands"] == 0


PARKING = PROJECT_DIR / "examples" / "handle_parking"


@pytest.fixture
def handle_pose(monkeypatch):
    """examples/handle_parking's objective, registered from Python as a user would."""
    from wmm_qp.control.registry import register_objective, unregister

    monkeypatch.syspath_prepend(str(PARKING))
    from wmm_handle_parking import HandlePose

    register_objective("handle_pose", HandlePose)
    yield HandlePose
    unregister("handle_pose")


def test_a_new_objective_on_any_frame_is_one_file_of_at_most_forty_lines():
    assert len((PARKING / "wmm_handle_parking.py").read_text().splitlines()) <= 40


def test_the_parking_objective_brings_the_handle_frame_to_its_task_file_target(handle_pose):
    from wmm_qp.task import load_task
    from wmm_qp.testing import make

    ctrl = make("hqp", solver="daqp-hier", stack=load_task(PARKING / "park.toml").stack)
    park = ctrl.stack.levels[0][0]
    assert isinstance(park, handle_pose) and park.options.position_world_m == (0.7, 0.1, 0.75)
    q, dt = ctrl.robot.params.configuration("q_feae"), ctrl.dt_s
    for _ in range(400):  # the kinematic robot: q follows the command exactly
        out = ctrl.step(q, np.zeros(6), np.zeros(3))
        assert out.status in ("ok", "primary_stuck") and not out.qp_failed
        q = q + out.dq * dt
    c = ctrl.configuration_at(q, np.zeros(6), np.zeros(3))
    assert np.linalg.norm(c.frame_position_world_m("handle") - [0.7, 0.1, 0.75]) < 1e-3
    assert np.linalg.norm(c.frame_rotation("handle") - np.eye(3)) < 1e-2
