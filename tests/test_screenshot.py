"""``wmm-qp screenshot``: the rerun viewer's own render of a recording's layout at a given
time, to PNG; bad input and a viewer that cannot start are one line, exit 2."""

from __future__ import annotations

import pytest

from wmm_qp.apps.cli import main
from wmm_qp.paths import TASKS_DIR
from wmm_qp.runtime.run import run_task
from wmm_qp.task import load_task


def test_a_screenshot_of_a_file_that_is_not_a_recording_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "x.rrd"
    bad.write_text("not a recording")
    assert main(["screenshot", str(bad), "--at", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a rerun .rrd file" in err[0]


@pytest.mark.parametrize("at", ["", "a,b", "-1"])
def test_screenshot_times_must_be_non_negative_numbers(tmp_path, capsys, at):
    assert main(["screenshot", str(tmp_path / "x.rrd"), "--at", at]) == 2
    assert "--at" in capsys.readouterr().err


def test_the_viewer_renders_the_layout_at_a_time_to_png_in_a_folder_it_makes(tmp_path, capsys):
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(duration_s=0.5)
    rrd = run_task(task, rrd_path=tmp_path / "run.rrd").rrd_path
    out = tmp_path / "shots" / "new"
    code = main(
        [
            "screenshot",
            str(rrd),
            "--at",
            "0.3",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    if code and ("no rerun viewer could start" in err or "the viewer failed" in err):
        pytest.skip(f"no viewer here: {err.strip()}")
    assert code == 0, err
    assert "the viewer holds the whole recording, 0-0.49 s (50 ticks" in err
    png = out / "run_t0.3s.png"
    from PIL import Image

    with Image.open(png) as im:
        assert im.size[0] >= 800 and im.size[1] >= 600
        # a real render: many colours (a black window or an empty canvas has a handful)
        assert len(im.convert("RGB").resize((200, 120)).getcolors(maxcolors=100_000)) > 200


def test_a_view_in_a_tab_that_is_not_shown_is_brought_forward_and_rendered(tmp_path, capsys):
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(duration_s=0.3)
    rrd = run_task(task, rrd_path=tmp_path / "run.rrd").rrd_path
    view = "active bounds"  # the last tab of the run's tabs: hidden in the default layout
    code = main(["screenshot", str(rrd), "--at", "0.2", "--view", view, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    if code and "no rerun viewer could start" in err:
        pytest.skip(f"no viewer here: {err.strip()}")
    assert code == 0, err
    from PIL import Image

    with Image.open(tmp_path / "run_active_bounds_t0.2s.png") as im:
        assert im.size[0] > 100 and im.size[1] > 50


def test_a_viewer_that_does_not_hold_the_whole_file_in_time_saves_nothing_in_one_line(
    tmp_path, capsys
):
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(duration_s=0.3)
    rrd = run_task(task, rrd_path=tmp_path / "run.rrd").rrd_path
    code = main(["screenshot", str(rrd), "--at", "0.2", "--out", str(tmp_path),
                 "--timeout", "0.001"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    if code and "no rerun viewer could start" in err[-1]:
        pytest.skip(f"no viewer here: {err[-1]}")
    assert code == 2 and len(err) == 1
    assert "no screenshot saved" in err[0] and "of 0-0.29 s (30 ticks" in err[0]
    assert not list(tmp_path.glob("*.png"))


def test_a_time_past_the_recordings_end_is_refused_in_one_line(tmp_path, capsys):
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(duration_s=0.3)
    rrd = run_task(task, rrd_path=tmp_path / "run.rrd").rrd_path
    assert main(["screenshot", str(rrd), "--at", "0.2,5", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--at 5 s is past the recording's end (0.29 s)" in err[0]
    assert not list(tmp_path.glob("*.png"))


def test_a_closed_recording_opens_on_its_layout_framed_by_the_data(tmp_path):
    import os
    import sys
    import time
    from pathlib import Path

    import rerun.experimental as rrx

    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(duration_s=1.0)
    rrd = run_task(task, rrd_path=tmp_path / "run.rrd").rrd_path
    exe = Path(sys.executable).parent / "rerun"
    try:
        viewer = rrx.ViewerClient.spawn(headless=True, port=9893, hide_welcome_screen=True,
                                        detach_process=False, executable_path=str(exe))  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - no driver here
        pytest.skip(f"no viewer here: {exc}")
    try:
        viewer.open(str(rrd))
        deadline = time.monotonic() + 60
        while viewer.get_state().loading and time.monotonic() < deadline:
            time.sleep(0.5)
        views = {v.name: v.view_id for v in viewer.get_state().views}
        doc = viewer.get_blueprint(of="recording").blueprint
    finally:
        viewer.quit()
    force_x = doc.get(f"/view/{views['force x (N)']}/ScalarAxis", {}).get("ScalarAxis", {})
    # the first layout leaves this axis to the viewer; the final one frames it (>= 5 N)
    lo, hi = force_x["range"]
    assert hi - lo >= 5.0
    assert os.path.getsize(rrd) > 0
