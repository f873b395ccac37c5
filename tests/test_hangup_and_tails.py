"""A closed terminal (SIGHUP), a signal in a run's last lines, and a recording whose tail a
power cut filled with zeros. Real processes, a real pseudo-terminal, real files."""

from __future__ import annotations

import fcntl
import json
import os
import resource
import select
import signal
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest

from wmm_qp.records.inspection import inspect_recording

TASK = Path(__file__).resolve().parent.parent / "tasks" / "stumble.toml"
CLI = [sys.executable, "-m", "wmm_qp"]
WAIT_S = 300.0


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # as a terminal's Ctrl-C finds it


def _controlling_terminal() -> None:
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)
    _default_sigint()
    signal.signal(signal.SIGHUP, signal.SIG_DFL)  # as a login shell's child finds it (not nohup)


def _until(predicate, proc, master: int | None = None) -> None:
    deadline = time.monotonic() + WAIT_S
    while not predicate():
        assert proc.poll() is None, "ended early"
        assert time.monotonic() < deadline, "the moment never came"
        if master is not None and select.select([master], [], [], 0.05)[0]:
            os.read(master, 1 << 16)  # the terminal's reader: keep its buffer flowing
        else:
            time.sleep(0.05)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a Linux pseudo-terminal")
@pytest.mark.parametrize("json_flag", [["--json"], []], ids=["json", "table"])
def test_a_closed_terminal_ends_a_run_like_sigterm(tmp_path, json_flag):
    rrd = tmp_path / "hup.rrd"
    master, slave = os.openpty()
    proc = subprocess.Popen(CLI + ["run", str(TASK), "--rrd", str(rrd), *json_flag],
                            stdin=slave, stdout=slave, stderr=slave, start_new_session=True,
                            preexec_fn=_controlling_terminal)  # fmt: skip
    os.close(slave)
    _until(lambda: rrd.exists() and rrd.stat().st_size > 300_000, proc, master)  # ticks in it
    os.close(master)  # the terminal hangs up: SIGHUP, and its output goes nowhere
    assert proc.wait(timeout=WAIT_S) == 130
    log, metrics = inspect_recording(rrd)
    assert log.n > 0 and metrics["interrupted"] is True


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])  # fmt: skip
def test_a_signal_after_the_runs_last_line_keeps_its_results_and_exit_code(tmp_path, sig):
    rrd = tmp_path / "late.rrd"
    argv = ["run", str(TASK), "--rrd", str(rrd), "--duration", "0.3", "--json", "--quiet"]
    proc = subprocess.Popen(CLI + argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_default_sigint)  # fmt: skip
    first = proc.stderr.readline()  # the recording's line: the run's last
    assert first.startswith("recording:")
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 0 and "Traceback" not in err and err == "", err
    assert json.loads(out)["interrupted"] is False
    log, metrics = inspect_recording(rrd)
    assert log.n == 30 and metrics["interrupted"] is False


def _limited() -> None:
    limit = int(3.9 * 2**30)  # below the tail's 4 GB: the reader must not take it in memory
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    """A closed recording, and one of a run killed (SIGKILL) while it wrote."""
    folder = tmp_path_factory.mktemp("tail")
    closed, killed = folder / "closed.rrd", folder / "killed.rrd"
    out = subprocess.run(CLI + ["run", str(TASK), "--rrd", str(closed), "--duration", "0.3",
                                "--quiet", "--json"], capture_output=True, text=True,
                         timeout=WAIT_S)  # fmt: skip
    assert out.returncode == 0, out.stderr
    proc = subprocess.Popen(CLI + ["run", str(TASK), "--rrd", str(killed), "--quiet", "--json"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    _until(lambda: killed.exists() and killed.stat().st_size > 400_000, proc)
    proc.kill()
    proc.wait()
    return {"closed": closed, "killed": killed}


@pytest.mark.parametrize("which", ["closed", "killed"])
def test_inspect_stops_at_a_zero_filled_tail_with_what_it_read(tmp_path, recordings, which):
    rrd = tmp_path / "tail.rrd"
    data = recordings[which].read_bytes()
    rrd.write_bytes(data)
    os.truncate(rrd, len(data) + 4 * 2**30)  # 4 GB of zeros (sparse: no disk taken)
    t0 = time.monotonic()
    proc = subprocess.run(CLI + ["inspect", str(rrd), "--json"], capture_output=True, text=True,
                          timeout=WAIT_S, preexec_fn=_limited)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert time.monotonic() - t0 < 120
    line = proc.stderr.strip()
    assert "\n" not in line and "zero-filled" in line and f"byte {len(data):,}" in line
    assert json.loads(proc.stdout) == inspect_recording(recordings[which])[1]  # all it held
