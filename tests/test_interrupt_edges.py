"""Signals and pipes at the edges: Ctrl-C or SIGTERM while a run starts, during `inspect`,
SIGKILL during `inspect`, a closed stdout. Each ends in at most one line, never a
traceback, and leaves neither a recording without ticks nor temporary folders behind.
Real processes, real signals."""

from __future__ import annotations

import glob
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from wmm_qp.records.inspection import inspect_recording

TASKS = Path(__file__).resolve().parent.parent / "tasks"
TASK = TASKS / "admittance_feae.toml"
WAIT_S = 120.0
CLI = [sys.executable, "-m", "wmm_qp"]
ENTRY = [sys.executable, "-c", "import sys; from wmm_qp.apps.entry import main; sys.exit(main())"]


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # as a terminal's Ctrl-C finds it


def _start(argv: list[str], cwd: Path | None = None) -> subprocess.Popen:
    started_s = time.time()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=cwd, preexec_fn=_default_sigint)  # fmt: skip
    proc.started_s = started_s
    return proc


def _wait_for(predicate, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + WAIT_S
    while not predicate():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the moment never came"
        time.sleep(0.005)


def _ended_quietly(proc: subprocess.Popen) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=WAIT_S)
    assert "Traceback" not in err, err
    assert len(err.strip().splitlines()) <= 2, err
    return proc.returncode, out, err


def _catches(pid: int, sig: int) -> bool:
    """Whether process ``pid`` has a handler for ``sig`` (Linux: /proc's SigCgt mask)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = int(next(ln for ln in status.splitlines() if ln.startswith("SigCgt:")).split()[1], 16)
    return bool(mask >> (sig - 1) & 1)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_the_console_scripts_imports_ends_in_one_line(tmp_path, sig):
    rrd = tmp_path / "early.rrd"
    proc = _start(ENTRY + ["run", str(TASK), "--rrd", str(rrd), "--json", "--quiet"])
    # the entry point took SIGTERM (Python itself never does): its imports are under way;
    # a signal before that lands in the interpreter's own start-up, which no program sees
    _wait_for(lambda: _catches(proc.pid, signal.SIGTERM), proc)
    proc.send_signal(sig)
    rc, _, _ = _ended_quietly(proc)
    assert rc == 130
    assert not rrd.exists() or inspect_recording(rrd)[0].n > 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("delay_s", [0.5, 1.0], ids=["0.5 s", "1.0 s"])
def test_a_signal_while_a_run_starts_ends_in_one_line(tmp_path, sig, delay_s):
    rrd = tmp_path / "early.rrd"
    proc = _start(CLI + ["run", str(TASK), "--rrd", str(rrd), "--json", "--quiet"])
    time.sleep(delay_s)  # imports, the robot model, the pipeline: before any tick
    proc.send_signal(sig)
    rc, _, _ = _ended_quietly(proc)
    assert rc == 130
    assert not rrd.exists() or inspect_recording(rrd)[0].n > 0


# `python -m at_generated_code SIG ARGS` is `python -m wmm_qp ARGS` sending itself SIG at
# the first code that exec or eval runs (a dataclass's methods, a named tuple's) once the
# command's imports are done (`_preload` returned): a deterministic moment, real signal
AT_GENERATED_CODE = """
import os, runpy, signal, sys

SIG = signal.Signals[sys.argv.pop(1)]
armed = False

def arm_on_return(frame, event, arg):
    global armed
    armed = armed or event == "return"

def trace(frame, event, arg):
    global armed
    code = frame.f_code
    if code.co_name == "_preload" and code.co_filename.endswith("cli.py"):
        return arm_on_return
    if armed and code.co_filename == "<string>" and code.co_name == "<module>":
        armed = False
        sys.settrace(None)
        os.kill(os.getpid(), SIG)
    return None

sys.argv[0] = "wmm_qp"
sys.settrace(trace)
runpy.run_module("wmm_qp", run_name="__main__", alter_sys=True)
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_in_generated_code_as_a_run_starts_ends_in_exit_130(tmp_path, sig):
    # `python -m` dies of SIGINT at exit once a KeyboardInterrupt escaped exec'd code,
    # even one caught later: a run's set-up lets no signal interrupt library code
    (tmp_path / "at_generated_code.py").write_text(AT_GENERATED_CODE)
    rrd = tmp_path / "early.rrd"
    proc = _start([sys.executable, "-m", "at_generated_code", sig.name, "run", str(TASK),
                   "--rrd", str(rrd), "--json", "--quiet"], cwd=tmp_path)  # fmt: skip
    rc, out, _ = _ended_quietly(proc)
    assert rc == 130 and json.loads(out)["interrupted"] is True
    assert not rrd.exists() or inspect_recording(rrd)[0].n > 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_as_the_recording_opens_leaves_no_recording_without_ticks(tmp_path, sig):
    rrd = tmp_path / "opening.rrd"
    proc = _start(CLI + ["run", str(TASK), "--rrd", str(rrd), "--json", "--quiet"])
    _wait_for(rrd.exists, proc)  # the recorder opened the file; the first tick is not in it
    proc.send_signal(sig)
    rc, out, _ = _ended_quietly(proc)
    assert rc == 130 and json.loads(out)["interrupted"] is True
    assert not rrd.exists() or inspect_recording(rrd)[0].n > 0


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    rrd = tmp_path_factory.mktemp("rec") / "run.rrd"
    subprocess.run(CLI + ["run", str(TASK), "--rrd", str(rrd), "--quiet", "--duration", "10"],
                   check=True, capture_output=True)  # fmt: skip
    return rrd


def _scratch_of(proc: subprocess.Popen) -> list[str]:
    """Temporary folders of process ``proc``: ours, or the reading server's own (made
    since it started: a folder an earlier process of the same pid left is not its)."""
    tmp, pid = tempfile.gettempdir(), proc.pid
    found = glob.glob(f"{tmp}/wmm-qp-read-{pid}-*") + glob.glob(f"{tmp}/rerun-data-{pid}-*")
    return [f for f in found if os.path.getmtime(f) >= proc.started_s - 1.0]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_inspect_ends_in_one_line_and_leaves_no_temporary_folder(recording, sig):
    proc = _start(CLI + ["inspect", str(recording), "--json"])
    _wait_for(lambda: _scratch_of(proc), proc)  # the reading server is up
    proc.send_signal(sig)
    rc, _, err = _ended_quietly(proc)
    assert rc == 130, err
    assert "DataFusion" not in err
    assert not _scratch_of(proc)


def test_inspect_killed_hard_leaves_folders_that_the_next_inspect_removes(recording):
    proc = _start(CLI + ["inspect", str(recording), "--json"])
    _wait_for(lambda: _scratch_of(proc), proc)
    proc.kill()
    proc.wait()
    after = subprocess.run(CLI + ["inspect", str(recording), "--json"], capture_output=True,
                           text=True, timeout=WAIT_S)  # fmt: skip
    assert after.returncode == 0, after.stderr
    assert not _scratch_of(proc)


def _closed_pipe() -> int:
    read_end, write_end = os.pipe()
    os.close(read_end)  # every write to write_end now fails: a reader that went away
    return write_end


@pytest.mark.parametrize("json_flag", [["--json"], []], ids=["json", "table"])
def test_a_closed_stdout_ends_quietly(recording, json_flag):
    write_end = _closed_pipe()
    try:
        proc = subprocess.run(CLI + ["inspect", str(recording), *json_flag], stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=WAIT_S)  # fmt: skip
    finally:
        os.close(write_end)
    assert proc.returncode == 141, proc.stderr
    assert proc.stderr == ""


def test_a_run_whose_stdout_is_closed_still_closes_its_recording(tmp_path):
    rrd = tmp_path / "r.rrd"
    write_end = _closed_pipe()
    try:
        proc = subprocess.run(CLI + ["run", str(TASK), "--rrd", str(rrd), "--json", "--quiet",
                                     "--duration", "0.5"], stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=WAIT_S)  # fmt: skip
    finally:
        os.close(write_end)
    assert proc.returncode == 141 and "Traceback" not in proc.stderr, proc.stderr
    log, metrics = inspect_recording(rrd)
    assert log.n == 50 and metrics["interrupted"] is False


def test_mujoco_writes_no_log_file_into_the_working_folder(tmp_path):
    # 1e9 N at the handle: past a task file's range (refused there), so built in Python
    script = (
        "from wmm_qp.task import load_task\n"
        "from wmm_qp.runtime.run import run_task\n"
        "from wmm_qp.sim.forces import ForceSchedule, ForceSegment\n"
        f"task = load_task({str(TASK)!r}).with_overrides(duration_s=0.5, forces=ForceSchedule("
        "[ForceSegment(0.1, 0.4, (0.0, 0.0, -1e9), ramp_s=0.05)]))\n"
        "assert run_task(task).metrics['plant_diverged_s'] is not None\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                          text=True, timeout=WAIT_S)  # fmt: skip
    assert proc.returncode == 0, proc.stderr  # it diverged, as it should
    assert sorted(p.name for p in tmp_path.iterdir()) == []
