"""``wmm-qp live`` without a display: the same session (the perturbation of each display
frame mapped to a force by MuJoCo's own mjv_applyPerturbForce, acting on the simulated
robot at the handle) driven by a scripted mouse drag instead of the viewer's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wmm_qp.apps.live import run_live, scripted_drag
from wmm_qp.paths import TASKS_DIR
from wmm_qp.records.reader import read_recording_contents
from wmm_qp.records.recording import read_recording
from wmm_qp.robot import RobotModel
from wmm_qp.task import load_task

PULL = (1.5, 3.7, (0.0, 0.06, 0.0))  # a 6 cm drag in +y (the task pushes from 4 s)


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(duration_s=3.95)
    robot = RobotModel(task.robot_file)
    drag = scripted_drag(robot.mj_model, robot.params.handle_body, [PULL])
    rrd = tmp_path_factory.mktemp("live") / "live.rrd"
    result = run_live(task, perturb_of=drag, rrd=rrd, speed=None, robot=robot)
    return task, robot, result


def test_the_scripted_drag_pushes_the_handle_with_mujocos_spring_force(live_run):
    _, robot, result = live_run
    log = result.log
    t, f = log["t_s"], log["f_true_world_n"]
    during = (t > PULL[0] + 0.5) & (t < PULL[1])
    b = robot.mj_model.body(robot.params.handle_body).id
    k_m = robot.mj_model.vis.map.stiffness * robot.mj_model.body_subtreemass[b]
    # the spring k m offset (the damping of the handle's slow motion is a few percent)
    assert np.median(f[during, 1]) == pytest.approx(k_m * PULL[2][1], rel=0.1)
    assert np.all(np.abs(f[t < PULL[0], :]) == 0.0)  # no pull, no force
    assert np.all(np.abs(f[t > PULL[1] + 0.02, :]) == 0.0)


def test_the_observer_estimates_the_drag_and_the_handle_moves_at_force_over_damping(live_run):
    task, _, result = live_run
    log = result.log
    t, f_true, f_est = log["t_s"], log["f_true_world_n"], log["f_est_world_n"]
    late = (t > PULL[0] + 1.0) & (t < PULL[1])
    assert np.median(np.abs(f_est[late, 1] - f_true[late, 1])) < 0.1 * np.median(f_true[late, 1])
    x = log["x_ee_m"]
    v_y = np.gradient(x[:, 1], t)
    expected = log["f_adm_world_n"][late, 1] / task.admittance.B_d[1]
    assert np.median(v_y[late]) == pytest.approx(np.median(expected), rel=0.15)
    assert np.median(v_y[late]) > 0.02  # it really moved: several cm/s


def test_the_live_run_is_recorded_like_any_other(live_run):
    _, _, result = live_run
    back = read_recording(result.rrd_path)
    assert back.n == result.log.n
    assert np.array_equal(back["f_true_world_n"], result.log["f_true_world_n"])


def test_live_without_a_display_is_one_line_exit_2():
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run([sys.executable, "-m", "wmm_qp.apps.entry", "live",
                           str(TASKS_DIR / "live.toml"), "--no-rrd", "--duration", "1"],
                          capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs a display" in lines[0]


def test_the_windows_readout_gives_the_push_and_the_estimate_with_their_components():
    from wmm_qp.apps.live import readout

    labels, values = readout(12.34, np.array([3.0, -4.0, 0.0]), np.array([np.nan] * 3))
    assert labels.splitlines() == ["time", "push (mouse)", "estimate"]
    time_row, push_row, est_row = values.splitlines()
    assert time_row.strip() == "12.3 s"
    assert push_row.startswith("  5.0 N") and "+3.0" in push_row and "-4.0" in push_row
    assert est_row == "-"  # no estimate yet (the tare): a dash, not nan


@pytest.mark.parametrize("args", [["--speed", "2", "--realtime", "3"], ["--speed", "0"],
                                  ["--realtime", "-1"]])  # fmt: skip
def test_a_live_pace_given_twice_differently_or_not_positive_is_one_line_exit_2(args):
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "wmm_qp.apps.entry", "live",
                           str(TASKS_DIR / "live.toml"), "--no-rrd", *args],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1
    assert "--speed" in lines[0] or "--realtime" in lines[0]


def test_live_under_a_display_ends_with_exit_0_and_a_whole_recording(tmp_path):
    """MuJoCo's window under Xvfb (software GL): the run ends cleanly, its drawing thread
    joined before the process exits (main's code crashed here in 4 of 24 runs)."""
    import os
    import shutil
    import subprocess
    import sys
    import time

    if shutil.which("Xvfb") is None:
        pytest.skip("no Xvfb")
    n = next(n for n in range(90, 140) if not os.path.exists(f"/tmp/.X11-unix/X{n}"))
    xvfb = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        time.sleep(1.5)
        rrd = tmp_path / "live.rrd"
        done = subprocess.run([sys.executable, "-m", "wmm_qp.apps.entry", "live",
                               str(TASKS_DIR / "live.toml"), "--duration", "2.5", "--drag",
                               "1.2,2.4,0,0.06,0", "--rrd", str(rrd), "--quiet", "--json"],
                              capture_output=True, text=True, timeout=600,
                              env={**os.environ, "DISPLAY": f":{n}"})  # fmt: skip
    finally:
        xvfb.terminate()
        xvfb.wait(10)
    assert done.returncode == 0, done.stderr[-800:]
    assert done.stderr.strip().splitlines()[-1].startswith("recording: ")
    back = read_recording(rrd)
    assert back.n == 250 and np.max(back["f_true_world_n"][:, 1]) > 5.0  # the drag pushed
    # the process left with os._exit (its viewer never freed): the file was closed before
    contents = read_recording_contents(rrd)
    assert contents.complete and not contents.interrupted
    assert contents.runlog["t_s"][-1] == pytest.approx(2.49)  # the last tick, at the end
    printed = json.loads(done.stdout)  # the metrics printed are those the file closed on
    assert contents.summary["duration_s"] == printed["duration_s"] == pytest.approx(2.5)


class _Freed:
    """Says on stderr when it is freed."""

    def __del__(self) -> None:
        import sys

        print("freed", file=sys.stderr, flush=True)


def test_what_a_command_keeps_to_the_exit_is_freed_by_an_in_process_main(monkeypatch):
    import weakref

    from wmm_qp.apps import cli, live, session

    refs = []

    def fake_live(args) -> int:  # keeps a thing, as cmd_live keeps its viewer
        thing = _Freed()
        refs.append(weakref.ref(thing))
        session.keep_to_exit(thing)
        return 0

    monkeypatch.setattr(live, "cmd_live", fake_live)
    assert cli.main(["live", str(TASKS_DIR / "live.toml"), "--no-rrd"]) == 0
    assert refs and refs[0]() is None and session.kept == []


def test_what_a_command_keeps_to_the_exit_is_never_freed_by_the_console_script():
    """The process ends with the command's code without freeing what it kept (cmd_live's
    viewer: its scene took 0.1 s to free, more under load, after the last line)."""
    import subprocess
    import sys

    script = f"""
import sys
from wmm_qp.apps import cli, live, session
sys.path.insert(0, {str(Path(__file__).parent)!r})
from test_live import _Freed

def fake_live(args):
    kept, local = _Freed(), _Freed()
    session.keep_to_exit(kept)
    print("returning", file=sys.stderr, flush=True)
    return 3

live.cmd_live = fake_live
cli.main(["live", {str(TASKS_DIR / "live.toml")!r}, "--no-rrd"], process=True)
print("not reached", file=sys.stderr)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert done.returncode == 3, done.stderr[-800:]
    # the local is freed as the command returns, the kept one never; nothing runs after
    assert done.stderr.splitlines() == ["returning", "freed"], done.stderr[-800:]
