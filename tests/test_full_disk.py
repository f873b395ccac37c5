"""A full disk: `wmm-qp run` never hangs, prints the whole run's metrics, says in one line
why the recording stopped (exit 3), and the recording keeps a prefix that reads back.

The disk is a real 700 KB tmpfs where this process may mount one (root, as CI runs), else
a file-size limit (RLIMIT_FSIZE: the same failed write, "File too large")."""

from __future__ import annotations

import json
import re
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from wmm_qp.records.inspection import inspect_recording

TASK = Path(__file__).resolve().parent.parent / "tasks" / "admittance_feae.toml"
DISK_BYTES = 700 * 1024
WAIT_S = 300  # a hang fails the test; the run itself takes seconds


@pytest.fixture
def small_disk(tmp_path):
    """(folder, preexec_fn) where writes beyond DISK_BYTES fail."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={DISK_BYTES}", "tmpfs",
                              str(mnt)], capture_output=True).returncode == 0  # fmt: skip
    if mounted:
        yield mnt, None
        subprocess.run(["umount", "-l", str(mnt)], check=False)
        return

    def limit_file_size() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a failed write, not a killed process
        resource.setrlimit(resource.RLIMIT_FSIZE, (DISK_BYTES, DISK_BYTES))

    yield mnt, limit_file_size


def test_a_full_disk_stops_the_recording_not_the_run_and_never_hangs(small_disk):
    folder, preexec = small_disk
    rrd = folder / "run.rrd"
    cmd = [sys.executable, "-m", "wmm_qp.apps.cli", "run", str(TASK), "--rrd", str(rrd),
           "--json", "--quiet", "--duration", "20"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=preexec)  # fmt: skip
    try:
        out, err = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 3, err
    assert json.loads(out)["duration_s"] == pytest.approx(20.0)  # the whole run's metrics
    lines = err.strip().splitlines()
    failure = [ln for ln in lines if "error:" in ln]
    assert len(failure) == 1 and "Traceback" not in err, err
    assert re.search(r"No space left on device|File too large", failure[0])
    kept = int(re.search(r"keeps the first (\d+) ticks", failure[0]).group(1))
    assert 0 < kept < 2000
    assert rrd.stat().st_size <= DISK_BYTES
    log, metrics = inspect_recording(rrd)  # the prefix reads back, tick for tick
    assert log.n == kept and metrics["interrupted"] is True  # never closed: read as cut
