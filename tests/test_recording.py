"""Rerun recordings: written by the Recorder, read back with rerun's query API (real files)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from sample_runs import kinematic_runlog

from wmm_qp.errors import RecordingError
from wmm_qp.records.columns import ColumnFactory
from wmm_qp.records.recording import (
    RRD_MAGIC,
    Recorder,
    read_recording,
    read_recording_contents,
)
from wmm_qp.records.runlog import COLUMNS

BATCH = 250  # ticks per append: 0.25 s at 1 kHz, as the loop sends them


def _write(path: Path, robot, log, summary=None, close=True, optimize=True) -> Path:
    # send_interval_s=0: every append goes to disk, as batches of a slow (wall-clock) run
    rec = Recorder(path, robot, log.meta, send_interval_s=0.0, optimize=optimize)
    for start in range(0, log.n, BATCH):
        rec.append(log, start, min(log.n, start + BATCH))
    if close:
        rec.close(summary)
    return path


@pytest.fixture(scope="module")
def sample(robot):
    log = kinematic_runlog(robot, n_ticks=1000)
    # holes the loop can leave (an estimate not yet available, a skipped status)
    log.data["f_est_world_n"][100:110] = np.nan
    log.data["status"][5] = np.nan
    return log


@pytest.fixture(scope="module")
def written(robot, sample, tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    summary = {
        "feae_h_end": 0.0201,
        "torque_saturation_ticks": 0,
        "force_error_max_n": [1.0, 2.0, 3.0],
    }
    _write(path, robot, sample, summary)
    return path, summary, read_recording_contents(path)


def _assert_prefix_equal(original, back, n: int) -> None:
    for name in COLUMNS:
        a, b = original[name][:n], back[name]
        assert b.shape == a.shape, name
        assert b.dtype == np.float64, name
        assert np.array_equal(a, b, equal_nan=True), name


def test_every_column_and_the_meta_read_back_bit_identical(written, sample):
    _, _, contents = written
    assert contents.runlog.n == sample.n
    assert np.isnan(contents.runlog["f_est_world_n"][100:110]).all()
    _assert_prefix_equal(sample, contents.runlog, sample.n)
    assert json.dumps(contents.runlog.meta, sort_keys=True) == json.dumps(
        sample.meta, sort_keys=True
    )


def test_closed_recording_is_complete_and_carries_the_summary(written):
    _, summary, contents = written
    assert contents.complete
    assert not contents.interrupted
    assert contents.summary == summary
    assert contents.robot["tau_lim_nm"] == [40.0, 40.0, 40.0, 40.0, 16.0, 16.0, 16.0]


def test_truncated_recording_reads_back_its_complete_ticks_only(robot, sample, tmp_path):
    # the file as its run writes it (batch after batch); closed, its chunks are compacted
    # per entity and a copy cut short may hold no complete tick
    path = _write(tmp_path / "uncompacted.rrd", robot, sample, {}, optimize=False)
    data = path.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: len(data) // 2])
    contents = read_recording_contents(cut)
    assert not contents.complete
    assert contents.interrupted
    assert 0 < contents.runlog.n < sample.n
    _assert_prefix_equal(sample, contents.runlog, contents.runlog.n)


def test_killed_process_leaves_a_readable_recording_up_to_its_last_batch(tmp_path):
    path = tmp_path / "killed.rrd"
    script = textwrap.dedent(
        f"""
        import os, signal, sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from sample_runs import kinematic_runlog
        from wmm_qp.records.recording import Recorder
        from wmm_qp.robot import RobotModel
        robot = RobotModel()
        log = kinematic_runlog(robot, n_ticks=600)
        rec = Recorder({str(path)!r}, robot, log.meta, send_interval_s=0.0)
        rec.append(log, 0, 250)
        rec.append(log, 250, 500)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=120)
    assert proc.returncode == -9, proc.stderr.decode()[-2000:]
    contents = read_recording_contents(path)
    assert not contents.complete
    assert contents.runlog.n == 500


def test_empty_file_is_refused_with_a_one_line_error(tmp_path):
    path = tmp_path / "empty.rrd"
    path.write_bytes(b"")
    with pytest.raises(RecordingError, match="empty") as err:
        read_recording(path)
    assert "\n" not in str(err.value)


def test_random_binary_is_refused_with_a_one_line_error(tmp_path):
    path = tmp_path / "random.rrd"
    path.write_bytes(np.random.default_rng(3).bytes(4096))
    with pytest.raises(RecordingError, match="not a rerun") as err:
        read_recording(path)
    assert "\n" not in str(err.value)


def test_garbage_behind_an_rrd_header_is_refused_with_a_one_line_error(tmp_path):
    path = tmp_path / "fake.rrd"
    path.write_bytes(RRD_MAGIC + np.random.default_rng(4).bytes(4096))
    with pytest.raises(RecordingError, match="corrupt") as err:
        read_recording(path)
    assert "\n" not in str(err.value)


def test_rerun_recording_of_another_kind_is_refused(tmp_path):
    path = tmp_path / "other.rrd"
    rec = rr.RecordingStream("someone_else", send_properties=False)
    rec.save(str(path))
    rec.send_columns(
        "/signal",
        indexes=[rr.TimeColumn("sim_time", duration=np.arange(10) * 0.1)],
        columns=rr.Scalars.columns(scalars=np.arange(10.0)),
    )
    rec.flush()
    rec.disconnect()
    with pytest.raises(RecordingError, match="not a wmm_qp run") as err:
        read_recording(path)
    assert "\n" not in str(err.value)


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(RecordingError, match="no such file"):
        read_recording(tmp_path / "nope.rrd")


def test_append_refuses_rows_outside_the_filled_log(robot, sample, tmp_path):
    rec = Recorder(tmp_path / "r.rrd", robot, sample.meta)
    with pytest.raises(ValueError, match="outside"):
        rec.append(sample, 0, sample.n + 1)
    rec.close(None)
    with pytest.raises(RecordingError, match="closed"):
        rec.append(sample, 0, 1)


def test_fast_columns_carry_what_rerun_builders_would():
    rng = np.random.default_rng(5)
    pos, quat = rng.normal(size=(7, 3)), rng.normal(size=(7, 4))
    vals = rng.normal(size=(7, 3))
    col = ColumnFactory()
    ours = {
        "Transform3D:translation": col("Transform3D:translation", pos),
        "Transform3D:quaternion": col("Transform3D:quaternion", quat),
        "Scalars:scalars": col("Scalars:scalars", vals, 3),
    }
    theirs = {
        str(c.component_descriptor()): c
        for c in [
            *rr.Transform3D.columns(translation=pos, quaternion=quat),
            *rr.Scalars.columns(scalars=vals.ravel()).partition([3] * 7),
        ]
    }
    for key, c in ours.items():
        assert str(c.component_descriptor()) == key
        assert c.as_arrow_array().equals(theirs[key].as_arrow_array()), key


def test_recording_file_opens_in_rerun_tools(written, tmp_path):
    # the rerun CLI ships with the SDK: `rerun rrd verify` must accept the file
    exe = shutil.which("rerun", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("rerun CLI not installed next to the interpreter")
    path, _, _ = written
    proc = subprocess.run([exe, "rrd", "verify", str(path)], capture_output=True, timeout=60)
    assert proc.returncode == 0, proc.stderr.decode()[-2000:]


def test_scene_poses_follow_the_logged_configuration_at_the_display_rate(written, sample, robot):
    path, _, _ = written
    with rr.server.Server(host="127.0.0.1", datasets={"runs": [str(path)]}) as server:
        ds = server.client().get_dataset("runs")
        table = (
            ds.filter_contents(["/world/robot/handle", "/world/force_ellipsoid"])
            .reader(index="tick")
            .to_arrow_table()
            .sort_by("tick")
        )
    ticks = table.column("tick").to_numpy()
    # 30 Hz display over 1 s of 1 kHz ticks: one pose per 1/30 s bin
    assert len(ticks) == 30
    assert np.all(np.diff(ticks) >= 33)
    trans = table.column("/world/robot/handle:Transform3D:translation").to_pylist()
    for tick, cell in zip(ticks, trans, strict=True):
        x_ee, _ = robot.fk(sample["q"][tick])
        assert np.allclose(cell[0], x_ee, atol=1e-6)  # float32 in the scene
    cells = table.column("/world/force_ellipsoid:Ellipsoids3D:half_sizes").to_pylist()
    half = np.array([c[0] for c in cells if c is not None])
    assert len(half) == 10  # the ellipsoid at a third of the display rate
    assert np.all(half > 0.0)


def test_meta_completed_by_the_loop_before_close_is_what_reads_back(robot, tmp_path):
    log = kinematic_runlog(robot, n_ticks=300, seed=11)
    rec = Recorder(tmp_path / "m.rrd", robot, log.meta)
    rec.append(log, 0, log.n)
    log.meta["interrupted"] = True  # the loop learns this only at the end
    rec.close({"ok": False}, interrupted=True)
    contents = read_recording_contents(tmp_path / "m.rrd")
    assert contents.complete and contents.interrupted
    assert contents.runlog.meta["interrupted"] is True
    assert contents.runlog.n == 300


def test_the_first_append_reaches_the_disk_at_once_later_ones_together(robot, tmp_path):
    log = kinematic_runlog(robot, n_ticks=600, seed=12)
    path = tmp_path / "deferred.rrd"
    rec = Recorder(path, robot, log.meta, send_interval_s=3600.0)
    rec.append(log, 0, 200)
    assert rec.rows_on_disk == 200  # the first rows go out at once: the run's start
    rec.append(log, 200, 400)
    assert rec.rows_on_disk == 200
    size_pending = path.stat().st_size
    rec.flush()
    assert path.stat().st_size > size_pending  # the next 200 rows were held, now written
    assert rec.rows_on_disk == 400
    rec.append(log, 400, 600)
    rec.close(None)
    back = read_recording(path)
    assert back.n == 600
    assert np.array_equal(back["q"], log["q"])


def test_recorder_refuses_a_negative_send_interval(robot, tmp_path):
    with pytest.raises(ValueError, match="send_interval_s"):
        Recorder(tmp_path / "x.rrd", robot, {}, send_interval_s=-1.0)


def test_a_closed_recording_is_compacted_into_few_chunks_and_reads_back_the_same(
    robot, sample, tmp_path, written
):
    import subprocess
    import sys

    loose = _write(tmp_path / "loose.rrd", robot, sample, {}, optimize=False)
    rerun = Path(sys.executable).parent / "rerun"

    def stat(p: Path, key: str) -> int:
        out = subprocess.run([str(rerun), "rrd", "stats", str(p)], capture_output=True,
                             text=True).stdout  # fmt: skip
        line = next(x for x in out.splitlines() if x.startswith(key + " "))
        return int("".join(c for c in line.split("=")[1] if c.isdigit()))

    compact, _, contents = written
    # about one chunk per entity (a few have two timelines' worth), not one per batch
    assert stat(compact, "num_chunks") <= 1.5 * stat(compact, "num_entity_paths")
    assert stat(loose, "num_chunks") > 1.5 * stat(loose, "num_entity_paths")
    back = read_recording_contents(loose)
    for name in COLUMNS:
        assert np.array_equal(contents.runlog[name], back.runlog[name], equal_nan=True), name
