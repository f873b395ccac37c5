"""Output paths: a recording never writes over a file, a link's target, the run's own task
or robot file, nor outside logs/ by its task's name; an unwritable target is refused with
one line and exit 2 before anything runs; default names cannot collide."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from wmm_qp.apps import cli
from wmm_qp.records.inspection import inspect_recording

TASKS = Path(__file__).resolve().parent.parent / "tasks"
TASK = TASKS / "admittance_feae.toml"
SHORT = ["--duration", "0.2", "--quiet"]


def _run(capsys, *argv):
    rc = cli.main(["run", *argv])
    out = capsys.readouterr()
    return rc, out.out, out.err.strip()


def _one_line_refusal(rc, out, err):
    assert rc == 2, err
    assert "\n" not in err and err.startswith("wmm-qp run: error:"), err
    assert out == ""  # refused before any simulation: no metrics


def test_an_existing_recording_is_refused_and_kept_unless_overwrite(tmp_path, capsys):
    rrd = tmp_path / "run.rrd"
    assert _run(capsys, str(TASK), "--rrd", str(rrd), "--json", *SHORT)[0] == 0
    first = rrd.read_bytes()
    rc, out, err = _run(capsys, str(TASK), "--rrd", str(rrd), "--json", *SHORT)
    _one_line_refusal(rc, out, err)
    assert "exists" in err and "--overwrite" in err
    assert rrd.read_bytes() == first
    rc, out, _ = _run(capsys, str(TASK), "--rrd", str(rrd), "--json", "--overwrite", *SHORT)
    assert rc == 0 and json.loads(out)["duration_s"] == pytest.approx(0.2)
    assert inspect_recording(rrd)[0].n == 20


def test_two_runs_started_together_on_one_path_one_writes_it_the_other_is_refused(tmp_path):
    rrd = tmp_path / "same.rrd"
    cmd = [sys.executable, "-m", "wmm_qp.apps.cli", "run", str(TASK), "--rrd", str(rrd),
           "--json", "--quiet", "--duration", "1.0"]  # fmt: skip
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]  # fmt: skip
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    codes = sorted(rc for rc, _, _ in results)
    assert codes == [0, 2], results
    refused = next(err for rc, _, err in results if rc == 2)
    assert "exists" in refused and refused.count("\n") == 1
    log, metrics = inspect_recording(rrd)  # the winner's recording, whole
    assert log.n == 100 and metrics["interrupted"] is False


def test_default_names_carry_the_solver_and_never_collide(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for solver in ("osqp", "daqp"):
        assert _run(capsys, str(TASK), "--solver", solver, "--json", *SHORT)[0] == 0
    names = sorted(p.name for p in (tmp_path / "logs").iterdir())
    assert len(names) == 2
    assert any("_hqp_osqp_" in n for n in names) and any("_hqp_daqp_" in n for n in names)
    # the same name twice in one second: the second takes the next number
    from wmm_qp.errors import OutputPathError
    from wmm_qp.records.output import create_exclusive

    base = tmp_path / "logs" / "x_hqp_osqp_20260101-000000.rrd"
    assert create_exclusive(base, unique=True) == base
    assert create_exclusive(base, unique=True).name == "x_hqp_osqp_20260101-000000-2.rrd"
    with pytest.raises(OutputPathError, match="exists"):
        create_exclusive(base)


def test_the_task_file_and_the_robot_files_are_never_written(tmp_path, capsys):
    task = tmp_path / "task.toml"
    task.write_text(TASK.read_text())
    before = task.read_bytes()
    for extra in ([], ["--overwrite"]):
        rc, out, err = _run(capsys, str(task), "--rrd", str(task), *extra, *SHORT)
        _one_line_refusal(rc, out, err)
        assert "input of this run" in err
    link = tmp_path / "link.rrd"
    link.symlink_to(task)
    rc, out, err = _run(capsys, str(task), "--rrd", str(link), "--overwrite", *SHORT)
    _one_line_refusal(rc, out, err)
    assert task.read_bytes() == before
    robot_link = tmp_path / "robot.rrd"
    robot_link.symlink_to(TASKS.parent / "robots" / "wmm_gen3.xml")
    rc, out, err = _run(capsys, str(task), "--rrd", str(robot_link), "--overwrite", *SHORT)
    _one_line_refusal(rc, out, err)


def test_a_symbolic_link_is_refused_and_overwrite_replaces_the_link_not_its_target(
    tmp_path, capsys
):
    target = tmp_path / "notes.txt"
    target.write_text("keep me")
    link = tmp_path / "run.rrd"
    link.symlink_to(target)
    rc, out, err = _run(capsys, str(TASK), "--rrd", str(link), *SHORT)
    _one_line_refusal(rc, out, err)
    assert "symbolic link" in err
    assert _run(capsys, str(TASK), "--rrd", str(link), "--overwrite", *SHORT)[0] == 0
    assert target.read_text() == "keep me"
    assert not link.is_symlink() and inspect_recording(link)[0].n == 20


UNWRITABLE = {
    "a directory": lambda d: d,
    "/proc": lambda d: Path("/proc/wmm_qp_test.rrd"),
    "/dev/full": lambda d: Path("/dev/full"),
    "below a file": lambda d: (d / "file.txt", (d / "file.txt").write_text("x"))[0] / "r.rrd",
}


@pytest.mark.parametrize("case", UNWRITABLE, ids=list(UNWRITABLE))
def test_an_unwritable_recording_path_is_one_line_and_exit_2_before_running(tmp_path, capsys, case):
    target = UNWRITABLE[case](tmp_path)
    rc, out, err = _run(capsys, str(TASK), "--rrd", str(target), "--json", *SHORT)
    _one_line_refusal(rc, out, err)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    rc, out, err = _run(capsys, str(TASK), "--rrd", str(ro / "r.rrd"), *SHORT)
    _one_line_refusal(rc, out, err)


def test_inspect_plot_onto_a_file_is_one_line_and_exit_2(tmp_path, capsys):
    rrd = tmp_path / "run.rrd"
    assert _run(capsys, str(TASK), "--rrd", str(rrd), "--json", *SHORT)[0] == 0
    not_a_dir = tmp_path / "figures.png"
    not_a_dir.write_text("x")
    assert cli.main(["inspect", str(rrd), "--plot", str(not_a_dir)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "not a directory" in err


@pytest.mark.parametrize("name", ["../../../tmp/x", "/tmp/abs/name", "a/../../b"])
def test_a_task_name_is_a_file_stem_inside_logs(tmp_path, capsys, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    task = tmp_path / "named.toml"
    task.write_text(TASK.read_text().replace('name = "admittance_feae"', f'name = "{name}"'))
    assert _run(capsys, str(task), *SHORT)[0] == 0
    written = [p for p in tmp_path.rglob("*.rrd")]
    assert len(written) == 1 and written[0].parent == tmp_path / "logs"
    from wmm_qp.records.output import safe_stem

    assert "/" not in safe_stem(name) and not safe_stem(name).startswith(".")
