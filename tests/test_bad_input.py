"""Bad input at the command line: a one-line error naming the file and the key, exit code
2, and nothing written."""

from __future__ import annotations

import pytest

from wmm_qp.apps import cli
from wmm_qp.records.recording import read_recording

GOOD = """name = "probe"
q0 = "q0"
duration_s = 0.5
control_dt_s = 0.01
[controller]
kind = "hqp"
solver = "proxsuite"
[admittance]
M_d = [100.0, 100.0, 100.0]
B_d = [200.0, 200.0, 550.0]
[[forces]]
start_s = 0.1
end_s = 0.4
ramp_s = 0.1
kind = "user"
force_world_n = [0.0, 5.0, 0.0]
"""

CASES = {
    "unknown top-level key": ("duration_s = 0.5", "duration_s = 0.5\nspeed = 2", "speed"),
    "unknown table key": ('kind = "hqp"', 'kind = "hqp"\ngain = 3', "controller.gain"),
    "wrong type": ("duration_s = 0.5", 'duration_s = "short"', "duration_s"),
    "negative mass": ("M_d = [100.0, 100.0, 100.0]", "M_d = [1.0, -5.0, 1.0]", "admittance.M_d"),
    "negative damping": ("B_d = [200.0, 200.0, 550.0]", "B_d = [-1.0, 2.0, 5.0]", "admittance.B_d"),
    "nan": ("B_d = [200.0, 200.0, 550.0]", "B_d = [nan, 200.0, 550.0]", "admittance.B_d"),
    "inf": ("duration_s = 0.5", "duration_s = inf", "duration_s"),
    "force ends before it starts": ("end_s = 0.4", "end_s = 0.05", "forces[0].end_s"),
    "missing robot file": ('q0 = "q0"', 'q0 = "q0"\nrobot = "no_such_robot.toml"', "robot"),
    "unknown controller": ('kind = "hqp"', 'kind = "mpc"', "controller.kind"),
    "unknown backend": ('solver = "proxsuite"', 'solver = "gurobi"', "controller.solver"),
    "bad fault window": ("[admittance]", "[faults]\nnan_s = [0.1]\n[admittance]", "faults.nan_s"),
}  # fmt: skip


def _run(tmp_path, capsys, text, *extra):
    task = tmp_path / "task.toml"
    task.write_text(text)
    out = tmp_path / "out" / "run.rrd"
    rc = cli.main(["run", str(task), "--rrd", str(out), "--json", "--quiet", *extra])
    captured = capsys.readouterr()
    return rc, captured, task, out


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_bad_task_file_exits_2_with_one_line_naming_file_and_key(tmp_path, capsys, case):
    old, new, key = CASES[case]
    assert old in GOOD
    rc, captured, task, out = _run(tmp_path, capsys, GOOD.replace(old, new, 1))
    err = captured.err.strip()
    assert rc == 2
    assert "\n" not in err and err.startswith("wmm-qp run: error:")
    assert f"{task}: {key}" in err
    assert captured.out == ""  # no half-printed summary
    assert not out.parent.exists()  # nothing written


def test_unknown_backend_on_the_command_line_lists_the_installed_ones(tmp_path, capsys):
    rc, captured, task, out = _run(tmp_path, capsys, GOOD, "--solver", "gurobi")
    err = captured.err.strip()
    assert rc == 2 and "\n" not in err
    assert "controller.solver" in err and "proxsuite" in err and "daqp" in err
    assert not out.parent.exists()


def test_missing_task_file_exits_2(tmp_path, capsys):
    rc = cli.main(["run", str(tmp_path / "absent.toml"), "--no-rrd", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "absent.toml" in err and "not found" in err and "\n" not in err


def test_the_good_file_runs(tmp_path, capsys):
    rc, captured, _, out = _run(tmp_path, capsys, GOOD)
    assert rc == 0 and out.is_file()


def test_set_overrides_one_option_and_refuses_a_bad_one_in_one_line(tmp_path, capsys):
    import json

    rc, cap, _, out = _run(tmp_path, capsys, GOOD, "--set", "support.enabled=false",
                           "--set", "stack.feae.base_yaw_weight=1e4")  # fmt: skip
    assert rc == 0
    out.unlink()
    assert json.loads(cap.out)["support_mode_triggers"] is None  # the mode was off
    for bad, words in (("bogus.x=1", "unknown section 'bogus'"), ("support=1", "SECTION.KEY"),
                       ("colour=1", "top-level keys: name"), ("control_dt_s=0.5", "control_dt_s"),
                       ("q0='q_nowhere'", "q_feae"),
                       ("support.colour=1", "support.colour"),
                       ("stack.feae.base_yaw_weight=-1", "base_yaw_weight")):  # fmt: skip
        rc, cap, _, out = _run(tmp_path, capsys, GOOD, "--set", bad)
        assert rc == 2 and words in cap.err and cap.err.count("\n") == 1
        assert not out.exists()


def test_set_replaces_a_top_level_key_checked_as_the_files(tmp_path, capsys):
    import json

    rc, cap, _, out = _run(tmp_path, capsys, GOOD, "--set", "control_dt_s=0.005",
                           "--set", "duration_s=0.2")  # fmt: skip
    assert rc == 0
    m = json.loads(cap.out)
    assert m["duration_s"] == pytest.approx(0.2)
    log = read_recording(out)
    assert log.n == 40 and log["t_s"][1] == pytest.approx(0.005)  # 0.2 s at 200 Hz
