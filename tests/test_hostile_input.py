"""Hostile and careless input, the last gaps: values nested too deep, numbers past their
physical range, options checked only by a constructor, scenes that cannot be (an obstacle
through the robot, a load the arm cannot carry), inputs named as outputs, names too long,
a closed stdout. Each is refused in one line naming the key, exit 2, nothing written; an
overload experiment asked for on purpose runs and says so."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wmm_qp.apps import cli

TASKS = Path(__file__).resolve().parent.parent / "tasks"
BASE = 'name = "t"\nduration_s = 0.2\ncontrol_dt_s = 0.01\n'
CLI = [sys.executable, "-m", "wmm_qp"]


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = cli.main(["run", *argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err.strip()


def _refused(capsys, *argv: str) -> str:
    rc, out, err = _run(capsys, *argv)
    assert rc == 2 and "\n" not in err and out == "", err
    assert err.startswith("wmm-qp run: error: ")
    return err


def _task(tmp_path: Path, text: str) -> Path:
    task = tmp_path / "task.toml"
    task.write_text(BASE + text)
    return task


DEEP = "[" * 600 + "1.0" + "]" * 600


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (f"[admittance]\nB_d = {DEEP}\n", "admittance.B_d"),
        (f"q0 = {DEEP}\n", "q0"),
        (f"[[forces]]\nstart_s = 0.0\nend_s = 0.1\nforce_world_n = {DEEP}\n",
         "forces.force_world_n"),
        ("[feae]\ndelta = " + "{a = " * 300 + "1" + "}" * 300 + "\n", "feae.delta"),
    ],
    ids=["a table's option", "a top-level key", "a force segment", "inline tables"],
)  # fmt: skip
def test_a_value_nested_hundreds_deep_is_one_line_naming_its_key(tmp_path, capsys, text, key):
    task = _task(tmp_path, text)
    err = _refused(capsys, str(task), "--check")
    assert f"{task}: " in err and key in err and "nested deeper" in err


def test_a_set_value_nested_hundreds_deep_is_one_line(capsys):
    err = _refused(capsys, str(TASKS / "stumble.toml"), "--check", "--set",
                   f"admittance.B_d={DEEP}")  # fmt: skip
    assert "admittance.B_d" in err


@pytest.mark.parametrize(
    ("item", "key"),
    [
        ("realism.jitter_s=1e6", "realism.jitter_s"),  # spun at 99 % CPU, deaf to signals
        ("realism.jitter_s=100", "realism.jitter_s"),
        ("realism.jitter_s=1e308", "realism.jitter_s"),  # OverflowError
        ("support.release_down_n=1e308", "support.release_down_n"),
        ("support.trigger_down_n=1", "support.release_down_n"),  # the constructor's check
        ("admittance.max_speed_m_s=1e300", "admittance.max_speed_m_s"),
        ("observer.force_max_n=1e12", "observer.force_max_n"),
        ("realism.seed=" + "9" * 400, "realism.seed"),  # an integer past a float
        ("duration_s=1e9", "duration_s"),
        ("q0=[1e9, 0, 0, 0, 0, 0, 0, 0, 0, 0]", "q0"),
    ],
)
def test_a_number_past_its_range_or_rule_is_refused_where_the_options_are(capsys, item, key):
    err = _refused(capsys, str(TASKS / "admittance_feae.toml"), "--check", "--set", item)
    assert f": {key}: " in err, err


def test_a_start_outside_a_joint_limit_is_refused(tmp_path, capsys):
    task = _task(tmp_path, "q0 = [0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 1.57, 0.0, -0.52, 0.0]\n")
    err = _refused(capsys, str(task), "--check")
    assert f"{task}: q0: entry 4 (joint_2)" in err and "outside its limits" in err


def test_an_obstacle_through_the_robot_at_its_start_is_refused_with_its_name_and_depth(
    tmp_path, capsys
):
    task = _task(tmp_path, '[[obstacles]]\nname = "crate"\nshape = "box"\n'
                 "pos_m = [0.5, 0.0, 0.3]\nsize_m = [0.2, 0.2, 0.3]\n")  # fmt: skip
    err = _refused(capsys, str(task), "--no-rrd")
    assert f"{task}: obstacles[0]: 'crate' overlaps the robot at its start" in err
    depth = float(err.split(" is ")[1].split(" m inside")[0])
    assert 0.05 < depth < 0.3  # the wrist is well inside the crate
    # moved 2 m away, the same crate is a scene
    clear = _task(tmp_path, '[[obstacles]]\nname = "crate"\nshape = "box"\n'
                  "pos_m = [2.5, 0.0, 0.3]\nsize_m = [0.2, 0.2, 0.3]\n")  # fmt: skip
    assert _run(capsys, str(clear), "--check")[0] == 0


def test_an_obstacle_a_kilometre_wide_is_refused_by_its_range(tmp_path, capsys):
    task = _task(tmp_path, '[[obstacles]]\nshape = "box"\npos_m = [5.0, 0.0, 0.0]\n'
                 "size_m = [1e300, 1.0, 1.0]\n")  # fmt: skip
    err = _refused(capsys, str(task), "--check")
    assert "obstacles[0].size_m" in err and "physical range" in err


PAYLOAD = ('[[forces]]\nstart_s = 0.05\nend_s = 0.2\nramp_s = 0.05\nkind = "payload"\n'
           "force_world_n = [0.0, 0.0, -10000.0]\n")  # fmt: skip


def test_a_load_far_beyond_the_rated_one_is_refused_and_an_overload_experiment_says_so(
    tmp_path, capsys
):
    task = _task(tmp_path, PAYLOAD)
    err = _refused(capsys, str(task), "--no-rrd")
    assert f"{task}: forces[0]: 1e+04 N" in err and "200 times" in err
    assert "rated_support_load_n" in err and "allow_overload = true" in err
    rc, out, err = _run(capsys, str(task), "--no-rrd", "--quiet", "--json", "--set",
                        "allow_overload=true")  # fmt: skip
    metrics = json.loads(out)
    assert metrics["overload_ratio"] == pytest.approx(200.0)
    assert "an overload experiment" in err and "200 times" in err
    # the estimate check holds the robot under 10 kN: a safety stop, said aloud (exit 5)
    assert rc == 5 and metrics["safety_stops"] and "safety stop" in err
    # a task within the factor is no experiment: no ratio, no line
    rc, out, err = _run(capsys, str(TASKS / "stumble.toml"), "--no-rrd", "--quiet", "--json",
                        "--duration", "0.1")  # fmt: skip
    assert rc == 0 and json.loads(out)["overload_ratio"] is None and err == ""


def test_two_segments_acting_together_count_as_one_load(tmp_path, capsys):
    half = PAYLOAD.replace("-10000.0", "-150.0")
    task = _task(tmp_path, half + half.replace("0.05\nend", "0.1\nend"))
    assert "300 N" in _refused(capsys, str(task), "--check")
    apart = _task(tmp_path, half + half.replace("start_s = 0.05\nend_s = 0.2",
                                                "start_s = 0.3\nend_s = 0.4"))  # fmt: skip
    assert _run(capsys, str(apart), "--check", "--duration", "0.5")[0] == 0


def test_a_task_files_csv_force_profile_is_never_written(tmp_path, capsys):
    task = tmp_path / "recorded_push.toml"
    task.write_text((TASKS / "recorded_push.toml").read_text())
    csv = tmp_path / "recorded_push.csv"
    csv.write_bytes((TASKS / "recorded_push.csv").read_bytes())
    before = csv.read_bytes()
    err = _refused(capsys, str(task), "--rrd", str(csv), "--overwrite", "--duration", "0.1")
    assert "is an input of this run" in err
    assert csv.read_bytes() == before


def test_a_name_too_long_for_the_file_system_is_bad_input_not_a_disk_error(tmp_path, capsys):
    err = _refused(capsys, str(TASKS / "stumble.toml"), "--rrd", str(tmp_path / ("x" * 300)),
                   "--duration", "0.1")  # fmt: skip
    assert "longer than the file system's" in err
    assert list(tmp_path.iterdir()) == []


def test_a_closed_stdout_is_refused_before_the_run(tmp_path):
    rrd = tmp_path / "r.rrd"
    proc = subprocess.run(CLI + ["run", str(TASKS / "stumble.toml"), "--rrd", str(rrd), "--json",
                                 "--quiet", "--duration", "0.1"], stderr=subprocess.PIPE,
                          text=True, timeout=300, stdout=subprocess.DEVNULL,
                          preexec_fn=lambda: os.close(1))  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "stdout is closed" in proc.stderr and len(proc.stderr.splitlines()) == 1
    assert not rrd.exists()


def _writer(rrd: Path) -> subprocess.Popen:
    """A run writing ``rrd`` for a while (its recording's lock held)."""
    proc = subprocess.Popen(CLI + ["run", str(TASKS / "stumble.toml"), "--rrd", str(rrd),
                                   "--quiet", "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + 300
    while not (rrd.exists() and rrd.stat().st_size > 300_000):  # past its scene: ticks
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    return proc


def test_overwrite_of_a_recording_another_live_run_writes_is_refused(tmp_path, capsys):
    rrd = tmp_path / "shared.rrd"
    first = _writer(rrd)
    try:
        err = _refused(capsys, str(TASKS / "stumble.toml"), "--rrd", str(rrd), "--overwrite",
                       "--duration", "0.1")  # fmt: skip
        assert "being written by another live run" in err
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=120)
    assert first.returncode == 130
    from wmm_qp.records.inspection import inspect_recording

    assert inspect_recording(rrd)[0].n > 0  # the first run's recording is whole
    # its writer gone, the file may be replaced
    rc, _, _ = _run(capsys, str(TASKS / "stumble.toml"), "--rrd", str(rrd), "--overwrite",
                    "--duration", "0.1", "--quiet", "--json")  # fmt: skip
    assert rc == 0 and inspect_recording(rrd)[0].n == 10


def test_a_second_signal_interrupts_at_once(request):
    from wmm_qp.signals import StopRequest

    # a suite started under nohup inherits SIGHUP ignored, which the request keeps ignored
    previous = signal.signal(signal.SIGHUP, signal.SIG_DFL)
    request.addfinalizer(lambda: signal.signal(signal.SIGHUP, previous))

    with StopRequest(second_interrupts=True).installed() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)
        assert stop.signum == signal.SIGINT  # the first is only noted
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)
    with StopRequest().installed() as outer:
        os.kill(os.getpid(), signal.SIGHUP)
        time.sleep(0.01)
        with StopRequest().installed() as inner:  # a signal before it is not lost
            assert inner.signum == signal.SIGHUP == outer.signum
