"""Force segments a person applies: trapezoids, bumps, sines, chirps and recorded pushes
(CSV), on the handle or another body of the arm; their task-file validation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wmm_qp.errors import TaskFileError
from wmm_qp.runtime.task_check import check_task
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.sim.recorded_force import RecordedForce
from wmm_qp.task import load_task

TASKS = Path(__file__).resolve().parent.parent / "tasks"

BASE = 'name = "probe"\nduration_s = 4.0\ncontrol_dt_s = 0.01\n'  # from q0


def _task(tmp_path: Path, forces: str, csv: str | None = None) -> Path:
    if csv is not None:
        (tmp_path / "push.csv").write_text(csv)
    p = tmp_path / "task.toml"
    p.write_text(BASE + forces)
    return p


def _error(tmp_path: Path, forces: str, csv: str | None = None) -> str:
    with pytest.raises(TaskFileError) as exc:  # reading the file, or its checks (a body)
        check_task(load_task(_task(tmp_path, forces, csv)))
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_ramps_that_fill_a_segment_up_to_rounding_are_accepted(tmp_path):
    # 2.3 - 2.1 is 0.19999999999999973 in floating point: two 0.1 s ramps fill it exactly
    path = _task(tmp_path, "[[forces]]\nstart_s = 2.1\nend_s = 2.3\nramp_s = 0.1\n"
                 "force_world_n = [10.0, 0.0, 0.0]\n")  # fmt: skip
    seg = load_task(path).forces.segments[0]
    assert seg.force_at(2.2) == pytest.approx([10.0, 0.0, 0.0])
    assert seg.force_at(2.15) == pytest.approx([5.0, 0.0, 0.0])


def test_ramps_longer_than_the_segment_are_still_refused(tmp_path):
    msg = _error(tmp_path, "[[forces]]\nstart_s = 2.1\nend_s = 2.3\nramp_s = 0.1001\n"
                 "force_world_n = [10.0, 0.0, 0.0]\n")  # fmt: skip
    assert "forces[0].ramp_s" in msg and "two ramps must fit" in msg


def test_a_sine_segment_has_its_amplitude_frequency_phase_and_offset(tmp_path):
    path = _task(
        tmp_path,
        """
[[forces]]
start_s = 1.0
end_s = 3.0
ramp_s = 0.0
shape = "sine"
frequency_hz = 2.0
phase_deg = 90.0
offset_world_n = [0.0, 0.0, -5.0]
force_world_n = [10.0, 0.0, 0.0]
""",
    )
    forces = load_task(path).forces
    for t in np.linspace(1.01, 2.99, 37):
        want = [10.0 * math.cos(2 * math.pi * 2.0 * (t - 1.0)), 0.0, -5.0]
        np.testing.assert_allclose(forces.force_at(t), want, atol=1e-12)
    assert not forces.force_at(0.99).any() and not forces.force_at(3.01).any()


def test_a_sine_fades_in_and_out_over_its_ramps():
    seg = ForceSegment(0.0, 10.0, (4.0, 0.0, 0.0), ramp_s=2.0, shape="sine",
                       frequency_hz=0.25, offset_world_n=(0.0, 2.0, 0.0))  # fmt: skip
    # at 1 s: half the envelope, sin(pi / 2) = 1
    np.testing.assert_allclose(seg.force_at(1.0), [2.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(seg.force_at(5.0), [4.0 * math.sin(2.5 * math.pi), 2.0, 0.0])


@pytest.mark.parametrize("sweep", ["linear", "log"])
def test_a_chirp_sweeps_from_its_start_to_its_end_frequency(sweep):
    seg = ForceSegment(1.0, 21.0, (1.0, 0.0, 0.0), ramp_s=0.0, shape="chirp",
                       frequency_hz=0.1, frequency_end_hz=2.0, sweep=sweep)  # fmt: skip
    t = np.arange(1.0, 21.0, 1e-4)
    f = np.array([seg.force_at(x)[0] for x in t])
    # the frequency of the zero crossings of each stretch matches the instantaneous one
    up = np.flatnonzero((f[:-1] < 0) & (f[1:] >= 0))
    for a, b in zip(up[:-1], up[1:], strict=True):
        measured = 1.0 / (t[b] - t[a])
        assert measured == pytest.approx(seg.frequency_at(0.5 * (t[a] + t[b])), rel=0.02)
    assert seg.frequency_at(1.0) == pytest.approx(0.1)
    assert seg.frequency_at(21.0) == pytest.approx(2.0)
    if sweep == "log":  # halfway in time is the geometric mean
        assert seg.frequency_at(11.0) == pytest.approx(math.sqrt(0.2))


CSV = "# a push\nt_s,fx_n,fy_n,fz_n\n0.0,0,0,0\n0.5,10,2,-1\n1.5,10,2,-1\n2.0,0,0,0\n"


def test_a_recorded_push_is_read_from_a_csv_file_next_to_the_task(tmp_path):
    path = _task(tmp_path, '[[forces]]\nstart_s = 1.0\nshape = "csv"\nfile = "push.csv"\n', CSV)
    task = load_task(path)
    seg = task.forces.segments[0]
    assert seg.end_s == 3.0  # the file's last sample
    np.testing.assert_allclose(task.forces.force_at(1.25), [5.0, 1.0, -0.5])
    np.testing.assert_allclose(task.forces.force_at(2.0), [10.0, 2.0, -1.0])
    assert not task.forces.force_at(3.5).any()
    assert seg.as_table()["file"].endswith("push.csv")


@pytest.mark.parametrize(
    ("csv", "says"),
    [
        (None, "push.csv: file not found"),
        ("t_s,fx_n,fy_n\n0,1,2\n1,1,2\n", "expected the header t_s,fx_n,fy_n,fz_n"),
        ("t_s,fx_n,fy_n,fz_n\n0,1,2,3\n1,1,2\n", "line 3: expected 4 columns"),
        ("t_s,fx_n,fy_n,fz_n\n0,1,2,3\n1,1,nan,3\n", "line 3: fy_n is nan"),
        ("t_s,fx_n,fy_n,fz_n\n0,1,2,3\n1,1,2,3\n0.5,1,2,3\n", "line 4: time 0.5 s is not after"),
        ("t_s,fx_n,fy_n,fz_n\n0,1,2,3\n1,x,2,3\n", "line 3: not a number"),
        ("t_s,fx_n,fy_n,fz_n\n0,1,2,3\n", "needs at least 2 samples"),
        ("", "empty"),
    ],
)
def test_a_bad_csv_file_is_refused_in_one_line_naming_the_line(tmp_path, csv, says):
    msg = _error(tmp_path, '[[forces]]\nstart_s = 1.0\nshape = "csv"\nfile = "push.csv"\n', csv)
    assert "forces[0].file" in msg and says in msg, msg


@pytest.mark.parametrize(
    ("forces", "key", "says"),
    [
        ('shape = "sine"\nforce_world_n = [1.0, 0, 0]', "frequency_hz", "must be positive"),
        ("frequency_hz = 1.0\nforce_world_n = [1.0, 0, 0]", "frequency_hz", "not used by"),
        (
            'shape = "chirp"\nfrequency_hz = 1.0\nforce_world_n = [1.0, 0, 0]',
            "frequency_end_hz",
            "must be positive",
        ),  # fmt: skip
        (
            'shape = "chirp"\nfrequency_hz = 1.0\nfrequency_end_hz = 2.0\nsweep = "cubic"\n'
            "force_world_n = [1.0, 0, 0]",
            "sweep",
            "must be one of linear, log",
        ),  # fmt: skip
        ('shape = "csv"\nforce_world_n = [1.0, 0, 0]', "file", "missing"),
        (
            'shape = "csv"\nfile = "push.csv"\nforce_world_n = [1.0, 0, 0]',
            "force_world_n",
            "not used by shape 'csv'",
        ),  # fmt: skip
        ('file = "push.csv"\nforce_world_n = [1.0, 0, 0]', "file", "not used by shape"),
        ('body = "elbow"\nforce_world_n = [1.0, 0, 0]', "body", "valid choices: "),
    ],
)
def test_shape_options_are_checked_against_the_shape(tmp_path, forces, key, says):
    end = "" if 'shape = "csv"' in forces else "end_s = 3.0\n"
    msg = _error(tmp_path, f"[[forces]]\nstart_s = 1.0\n{end}{forces}\n", CSV)
    assert f"forces[0].{key}" in msg and says in msg, msg


def test_an_unknown_body_is_refused_with_the_arms_bodies_listed(tmp_path):
    msg = _error(tmp_path, '[[forces]]\nstart_s = 1.0\nend_s = 2.0\nbody = "wheel_fl"\n'
                 "force_world_n = [1.0, 0, 0]\n")  # fmt: skip
    listed = msg.split("valid choices: ")[1].split(", ")
    assert "forearm_link" in listed and "handle" in listed
    assert "wheel_fl" not in listed and "mobile_base" not in listed  # the base is kinematic


def test_a_push_on_the_forearm_moves_the_arm_and_is_not_a_handle_force(tmp_path, robot):
    from wmm_qp.sim import MujocoPlant

    path = _task(tmp_path, '[[forces]]\nstart_s = 0.0\nend_s = 1.0\nramp_s = 0.0\n'
                 'body = "forearm_link"\nforce_world_n = [0.0, 40.0, 0.0]\n')  # fmt: skip
    forces = load_task(path).forces
    q0 = robot.params.configurations["q0"]
    pushed, still = (MujocoPlant(robot, q0, forces=f, control_dt_s=0.01)
                     for f in (forces, ForceSchedule()))  # fmt: skip
    for plant in (pushed, still):
        for _ in range(20):
            plant.command(np.zeros(11))
            plant.step()
    fid = robot.mj_model.body("forearm_link").id
    np.testing.assert_allclose(pushed.data.xfrc_applied[fid, :3], [0.0, 40.0, 0.0])
    assert not pushed.truth().f_ext_world_n.any()  # the handle's force: none
    # the servo's torques differ: the push loads the joints below the forearm
    assert np.abs(pushed.truth().tau_applied_nm - still.truth().tau_applied_nm).max() > 1.0


def test_the_shipped_recorded_push_loads(tmp_path):
    task = load_task(TASKS / "recorded_push.toml")
    seg = task.forces.segments[0]
    assert seg.shape == "csv" and isinstance(seg.recording, RecordedForce)
    assert np.linalg.norm(seg.force_world_n) > 5.0
