"""A run streamed live goes to a viewer's gRPC server besides its file, and what the
server received reads back equal to the file: every run-log column bit for bit, and the
summary. The server is rerun's own (``rerun --save``: a headless gRPC server on 127.0.0.1
that writes what it receives), started by the test; no display is needed."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wmm_qp.errors import WmmError
from wmm_qp.paths import TASKS_DIR
from wmm_qp.records.live_stream import LiveStream
from wmm_qp.records.recording import read_recording_contents
from wmm_qp.runtime.run import run_task
from wmm_qp.task import load_task

RERUN = Path(sys.executable).parent / "rerun"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_listening(port: int, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise TimeoutError(f"no gRPC server on 127.0.0.1:{port}")


@pytest.fixture
def grpc_server(tmp_path):
    """rerun's gRPC server on 127.0.0.1, saving what it receives; yields (url, saved file)."""
    if not RERUN.is_file():
        pytest.skip("the rerun executable is not installed beside this Python")
    port, saved = _free_port(), tmp_path / "streamed.rrd"
    env = {**os.environ, "RERUN_ANALYTICS": "false"}
    proc = subprocess.Popen([str(RERUN), "--save", str(saved), "--bind", "127.0.0.1", "--port",
                             str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        _wait_listening(port)
        yield f"rerun+http://127.0.0.1:{port}/proxy", saved, proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()


def test_a_run_streamed_to_a_grpc_server_reads_back_equal_to_its_file(tmp_path, grpc_server):
    url, saved, proc = grpc_server
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(duration_s=1.5)
    result = run_task(task, rrd_path=tmp_path / "run.rrd", live=LiveStream("connect", url))
    proc.send_signal(signal.SIGINT)  # the server writes out what it got, and stops
    proc.wait(timeout=60)
    from_file = read_recording_contents(result.rrd_path)
    streamed = read_recording_contents(saved)
    assert from_file.runlog.n == result.log.n == streamed.runlog.n > 0
    for name, values in from_file.runlog.data.items():
        assert np.array_equal(values, streamed.runlog.data[name], equal_nan=True), name
    assert streamed.complete and streamed.summary == from_file.summary


@pytest.mark.parametrize("url", ["http://127.0.0.1:9876", "rerun+http://127.0.0.1:9876/", ""])
def test_a_connect_url_that_is_not_a_rerun_grpc_url_is_refused_naming_the_schemes(url):
    with pytest.raises(WmmError, match="rerun\\+http://"):
        LiveStream("connect", url)
