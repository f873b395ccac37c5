"""Crash-safe recordings: a real `wmm-qp run` killed by a real signal leaves a valid .rrd
that `inspect` reads and reports interrupted; so does a run that dies of an exception."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wmm_qp.errors import RecordingError
from wmm_qp.records.inspection import inspect_recording, load_recording
from wmm_qp.runtime.run import run_task
from wmm_qp.task import load_task

TASKS = Path(__file__).resolve().parent.parent / "tasks"
SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM, "SIGKILL": signal.SIGKILL}
WAIT_S = 120.0  # generous: the machine may be loaded; the test waits, it does not time
DURATION_S = 600  # far longer than the test: every run is stopped by its signal


def _default_sigint() -> None:
    # a child of a non-interactive shell may inherit SIGINT ignored; Ctrl-C must work
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(rrd: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "wmm_qp.apps.cli", "run", str(TASKS / "admittance_feae.toml"),
           "--rrd", str(rrd), "--json", "--quiet", "--duration", str(DURATION_S)]  # fmt: skip
    return subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint
    )


def _ticks_so_far(proc: subprocess.Popen, rrd: Path) -> int:
    """Complete ticks the growing recording holds now (0 before the first flush)."""
    assert proc.poll() is None, proc.stderr.read()
    if not (rrd.is_file() and rrd.stat().st_size > 0):
        return 0
    try:
        return load_recording(rrd).runlog.n
    except RecordingError:
        return 0  # not a tick flushed yet


@pytest.fixture(scope="module")
def killed_runs(tmp_path_factory):
    """Three real runs started together, each stopped by its signal once it has ticks."""
    d = tmp_path_factory.mktemp("crash")
    procs = {name: (_start(d / f"{name}.rrd"), d / f"{name}.rrd") for name in SIGNALS}
    out, seen = {}, {}
    try:
        deadline = time.monotonic() + WAIT_S
        while len(seen) < len(procs):  # each run gets its signal once it has ticks
            assert time.monotonic() < deadline, "a run wrote no tick in time"
            for name, (proc, rrd) in procs.items():
                if name not in seen and (n := _ticks_so_far(proc, rrd)) > 0:
                    proc.send_signal(SIGNALS[name])
                    seen[name] = n
            time.sleep(0.1)
        for name, (proc, rrd) in procs.items():
            stdout, stderr = proc.communicate(timeout=WAIT_S)
            out[name] = (proc.returncode, stdout, stderr, rrd, seen[name])
    finally:
        for proc, _ in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return out


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_run_stopped_by_a_signal_closes_a_valid_recording_marked_interrupted(killed_runs, name):
    rc, stdout, stderr, rrd, seen = killed_runs[name]
    assert rc == 130, stderr
    live = json.loads(stdout)
    assert live["interrupted"] is True
    contents = load_recording(rrd)
    assert contents.complete  # close() ran: the summary is in the file
    log, metrics = inspect_recording(rrd)
    assert metrics["interrupted"] is True
    assert seen <= log.n < 100 * DURATION_S  # what ran before the signal, not the whole run
    assert metrics["duration_s"] == pytest.approx(live["duration_s"])
    inspected = subprocess.run(
        [sys.executable, "-m", "wmm_qp.apps.cli", "inspect", str(rrd), "--json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert json.loads(inspected.stdout)["interrupted"] is True


def test_a_hard_killed_run_leaves_a_recording_read_as_interrupted(killed_runs):
    rc, _, _, rrd, seen = killed_runs["SIGKILL"]
    assert rc == -signal.SIGKILL
    contents = load_recording(rrd)
    assert not contents.complete  # close() never ran
    log, metrics = inspect_recording(rrd)
    assert metrics["interrupted"] is True
    assert log.n >= seen > 0


def test_a_run_dying_of_an_exception_closes_its_recording_as_interrupted(tmp_path, robot):
    task = load_task(TASKS / "admittance_feae.toml").with_overrides(duration_s=2.0)
    rrd = tmp_path / "dies.rrd"

    def progress(i: int, n: int) -> None:  # noqa: ARG001
        if i == 120:
            raise RuntimeError("the loop's host failed")

    with pytest.raises(RuntimeError, match="host failed"):
        run_task(task, rrd_path=rrd, progress=progress, robot=robot)
    contents = load_recording(rrd)
    assert contents.complete and contents.interrupted
    log, metrics = inspect_recording(rrd)
    assert log.n == 120 and metrics["interrupted"] is True
    assert "RuntimeError" in log.meta["error"]
