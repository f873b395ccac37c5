"""Offline inspection: metrics from a recording alone equal the live run's."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from sample_runs import kinematic_runlog

from wmm_qp.errors import RecordingError, WmmError
from wmm_qp.records.inspection import inspect_recording, load_recording
from wmm_qp.records.metrics import compute_metrics
from wmm_qp.records.recording import Recorder


def _close_enough(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close_enough(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_close_enough(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)
    return a == b


@pytest.fixture(scope="module")
def recorded(robot, tmp_path_factory):
    log = kinematic_runlog(robot, n_ticks=1000, seed=7)
    live = compute_metrics(log)
    path = tmp_path_factory.mktemp("insp") / "run.rrd"
    rec = Recorder(path, robot, log.meta)
    for start in range(0, log.n, 300):
        rec.append(log, start, min(log.n, start + 300))
    rec.close(live)
    return path, log, live


def test_inspect_metrics_equal_the_live_runs(recorded):
    path, _, live = recorded
    runlog, metrics = inspect_recording(path)
    assert runlog.n == 1000
    assert metrics["force_error_max_n"] is not None  # the sample exercises the force metrics
    assert metrics["stiffness_z_n_per_m"] is not None
    assert _close_enough(metrics, live), json.dumps({"inspect": metrics, "live": live})[:2000]


def test_unclosed_recording_is_reported_interrupted(robot, tmp_path):
    log = kinematic_runlog(robot, n_ticks=400, seed=8)
    path = tmp_path / "unclosed.rrd"
    rec = Recorder(path, robot, log.meta)
    rec.append(log, 0, 400)
    rec.flush()  # the file as a killed process would leave it: no close()
    _, metrics = inspect_recording(path)
    assert metrics["interrupted"] is True
    assert compute_metrics(log)["interrupted"] is False
    rec.close(None)


def test_recording_without_a_single_tick_is_refused(robot, tmp_path):
    log = kinematic_runlog(robot, n_ticks=1)
    path = tmp_path / "no_ticks.rrd"
    Recorder(path, robot, log.meta).close(None)
    with pytest.raises(RecordingError, match="no complete control tick"):
        load_recording(path)


@pytest.mark.parametrize(
    ("content", "match"),
    [(b"", "empty"), (np.random.default_rng(9).bytes(2048), "not a rerun")],
    ids=["empty", "random"],
)
def test_bad_files_are_refused_with_one_line_package_errors(tmp_path, content, match):
    path = tmp_path / "bad.rrd"
    path.write_bytes(content)
    with pytest.raises(WmmError, match=match) as err:
        inspect_recording(path)
    assert isinstance(err.value, RecordingError)
    assert str(err.value).startswith(str(path))
    assert "\n" not in str(err.value)
