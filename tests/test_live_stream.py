"""A run streamed live goes to a viewer's gRPC server besides its file, and what the
server received reads back equal to the file: every run-log column bit for bit, and the
summary. The server is rerun's own (``rerun --save``: a headless gRPC server on 127.0.0.1
that writes what it receives), started by the test; no display is needed."""

from __future__ import annotations

import json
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


CLI = [sys.executable, "-m", "wmm_qp"]
TASK = str(TASKS_DIR / "admittance_feae.toml")


def test_a_connect_where_nothing_listens_ends_in_one_line_and_leaves_no_file(tmp_path):
    # rerun's client would wait for the server forever, in native code deaf to Ctrl-C
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    rrd = tmp_path / "run.rrd"
    done = subprocess.run(CLI + ["run", TASK, "--duration", "1", "--rrd", str(rrd), "--quiet",
                                 "--connect", url],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "nothing listens at 127.0.0.1" in lines[0], done.stderr
    assert not rrd.exists()


def test_spawn_without_a_display_is_refused_before_the_run(tmp_path):
    if not sys.platform.startswith("linux"):
        pytest.skip("a display is assumed off Linux")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY",
                                                            "WAYLAND_SOCKET")}  # fmt: skip
    rrd = tmp_path / "run.rrd"
    done = subprocess.run(CLI + ["run", TASK, "--duration", "1", "--rrd", str(rrd), "--quiet",
                                 "--spawn"],
                          capture_output=True, text=True, timeout=120, env=env)  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "no display" in done.stderr
    assert not rrd.exists()


def test_a_spawned_viewer_holds_none_of_the_runs_output_open(tmp_path):
    if not os.environ.get("DISPLAY") or not RERUN.is_file():
        pytest.skip("needs a display (Xvfb works) and the rerun viewer")
    port = _free_port()
    rrd = tmp_path / "run.rrd"
    proc = subprocess.Popen(CLI + ["run", TASK, "--duration", "1", "--rrd", str(rrd), "--quiet",
                                   "--json", "--spawn", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        # communicate reads to EOF: a viewer that inherited the pipes would hold it open
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        assert json.loads(out)["duration_s"] == pytest.approx(1.0)
        _wait_listening(port, 5.0)  # the viewer outlives the run, detached
    finally:
        if proc.poll() is None:
            proc.kill()
        subprocess.run(["pkill", "-f", f"rerun.*--port={port}"], check=False)


def test_a_browser_that_opens_the_printed_url_at_once_shows_the_run_not_the_welcome_page(tmp_path):
    """--serve-web in a real browser: headless Chromium (Debian's) opens the printed URL the
    moment it is printed, while the run streams, and its screenshot shows the layout (some
    thousands of colours), not rerun's welcome page (a few hundred) or an empty canvas."""
    import shutil

    from wmm_qp.records.chromium import LAYOUT_COLOURS, HeadlessPage, colours, wait_for_layout

    if shutil.which("chromium") is None:
        pytest.skip("no chromium (Debian: apt-get install chromium)")
    if not os.environ.get("WMM_QP_BROWSER_TEST"):
        # 1 to 3 minutes of software-rendered WebGL: on 2 shared cores it failed 1 of 2
        pytest.skip("a browser test: set WMM_QP_BROWSER_TEST=1 (docs/recordings.md)")
    port, web = _free_port(), _free_port()
    err_path = tmp_path / "run.err"
    with err_path.open("w") as err:
        run = subprocess.Popen([sys.executable, "-m", "wmm_qp.apps.entry", "run",
                                str(TASKS_DIR / "admittance_feae.toml"), "--serve-web",
                                "--realtime", "0.5", "--duration", "40", "--port", str(port),
                                "--web-port", str(web), "--rrd", str(tmp_path / "run.rrd"),
                                "--quiet", "--json"], stdout=subprocess.DEVNULL, stderr=err,
                               env={**os.environ, "RERUN_ANALYTICS": "false"})  # fmt: skip
    try:
        url = None
        deadline = time.monotonic() + 180
        while url is None and time.monotonic() < deadline and run.poll() is None:
            lines = [x for x in err_path.read_text().splitlines() if x.startswith("web viewer: ")]
            url = lines[0].split()[2] if lines else None
            time.sleep(0.1)
        assert url is not None, err_path.read_text()[-500:]
        assert f"127.0.0.1:{web}" in url and f"127.0.0.1:{port}/proxy" in url
        took, png = wait_for_layout(url, 150.0)
        page = HeadlessPage(url.split("?")[0])  # the same viewer, no server: its welcome page
        try:
            time.sleep(15.0)
            welcome = page.screenshot()
        finally:
            page.close()
        (tmp_path / "layout.png").write_bytes(png)
        assert took is not None, f"the page never showed the layout ({colours(png)} colours)"
        assert colours(png) >= LAYOUT_COLOURS > colours(welcome)
        assert run.poll() is None  # it showed while the run still streamed
    finally:
        run.send_signal(signal.SIGINT)
        run.wait(120)
