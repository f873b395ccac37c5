"""What a recording draws, read back from a real run's file: the camera the 3-D view
tracks follows the base and sees it past the obstacles, the force labels carry the
forces' values, the map holds the base's pose, and the summary tab holds every metric."""

from __future__ import annotations

import numpy as np
import pytest

from wmm_qp.records.metric_text import summary_markdown
from wmm_qp.records.metrics import METRIC_KEYS
from wmm_qp.records.rrd import rr
from wmm_qp.robot.obstacle import Obstacle
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.task import load_task

WALL = Obstacle("near_wall", "box", (0.6, 0.75, 0.0), (1.2, 0.05, 1.0))
PILLAR = Obstacle("pillar", "cylinder", (1.6, -0.9, 0.0), (0.2, 1.1))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from wmm_qp.runtime import run_task

    push = ForceSegment(kind="user", start_s=0.2, end_s=1.6, ramp_s=0.2,
                        force_world_n=(6.0, 2.5, 0.0))  # fmt: skip
    task = load_task("tasks/corridor_walk.toml").with_overrides(
        duration_s=1.6, forces=ForceSchedule((push,)), obstacles=(WALL, PILLAR)
    )
    rrd = tmp_path_factory.mktemp("scene") / "scene.rrd"
    result = run_task(task, rrd_path=rrd)
    with rr.server.Server(host="127.0.0.1", datasets={"runs": [str(rrd)]}) as server:
        ds = server.client().get_dataset("runs")
        table = (ds.filter_contents(["/world/camera", "/world/robot/mobile_base",
                                     "/world/labels/**", "/map/base"])
                 .reader(index="tick").to_arrow_table().sort_by("tick"))  # fmt: skip
    return task, result, table


def _cells(table, column):
    return table.column(column).to_pylist()


def _quat_to_matrix(q):  # rerun's (x, y, z, w)
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def _in_obstacle(p):
    wall = np.all(np.abs(p - np.array(WALL.pos_m)) <= np.array(WALL.size_m))
    r, h = PILLAR.size_m
    d = p - np.array(PILLAR.pos_m)
    return bool(wall or (np.hypot(d[0], d[1]) <= r and abs(d[2]) <= h))


def test_the_tracked_camera_follows_the_base_and_sees_it_past_the_obstacles(recorded):
    _, _, table = recorded
    eyes = _cells(table, "/world/camera:Transform3D:translation")
    quats = _cells(table, "/world/camera:Transform3D:quaternion")
    bases = _cells(table, "/world/robot/mobile_base:Transform3D:translation")
    frames = [(e[0], q[0], b[0]) for e, q, b in zip(eyes, quats, bases, strict=True)
              if e and q and b]  # fmt: skip
    assert len(frames) >= 40  # 30 Hz over 1.6 s
    for eye, quat, base in frames:
        eye, base = np.asarray(eye), np.asarray(base)
        R = _quat_to_matrix(quat)  # columns: right, down, forward
        c = R.T @ (base - eye)
        assert c[2] > 0 and abs(c[0] / c[2]) < 0.6 and abs(c[1] / c[2]) < 0.45  # in view
        assert 1.5 < np.linalg.norm(base - eye) < 8.0  # near enough to see it
        assert not any(_in_obstacle(eye + s * (base - eye)) for s in np.linspace(0, 1, 300))
    moved = np.linalg.norm(np.asarray(frames[-1][2]) - np.asarray(frames[0][2]))
    shift = np.linalg.norm(np.asarray(frames[-1][0]) - np.asarray(frames[0][0]))
    assert moved > 0.01 and shift > 0.5 * moved  # the eye moves with the base


def test_the_force_labels_carry_the_forces_values(recorded):
    _, result, table = recorded
    f = result.log["f_true_world_n"]
    ticks = table.column("tick").to_pylist()
    labels = _cells(table, "/world/labels/push:Points3D:labels")
    shown = [(t, lab[0]) for t, lab in zip(ticks, labels, strict=True) if lab]
    assert len(shown) >= 20
    for t, text in shown:
        assert text == f"push {np.linalg.norm(f[t]):.1f} N"
    # small pushes are labelled too (from 1.5 N): the ramp's first frames
    assert min(float(text.split()[1]) for _, text in shown) < 3.0


def test_the_map_holds_the_bases_pose_with_y_mirrored(recorded):
    _, result, table = recorded
    ticks = table.column("tick").to_pylist()
    cells = _cells(table, "/map/base:Transform3D:translation")
    q = result.log["q"]
    pairs = [(t, c[0]) for t, c in zip(ticks, cells, strict=True) if c]
    assert len(pairs) >= 40
    for t, (x, y, _) in pairs:
        assert x == pytest.approx(q[t, 0], abs=1e-5) and y == pytest.approx(-q[t, 1], abs=1e-5)


def test_the_summary_tab_holds_every_metric_with_a_dash_for_the_missing():
    metrics = dict.fromkeys(METRIC_KEYS)
    metrics |= {"task": "x", "force_error_max_n": [1.0, 2.0, 3.5], "collision_ticks": 0,
                "min_clearance_m": None, "self_collision_ticks": 0, "feae_h_end": 0.02}  # fmt: skip
    text = summary_markdown(metrics, interrupted=False)
    for key in METRIC_KEYS:
        assert f"| {key} |" in text, key
    assert "None" not in text
    assert "| stiffness_z_n_per_m | - |" in text
    assert "> 1 m (none nearer)" in text  # a clearance none came within range of
    assert "| force_error_max_n | [1, 2, 3.5] N |" in text
    assert "| feae_h_end | 0.02 (-) |" in text
    assert len(text.splitlines()) <= len(METRIC_KEYS) // 3 + 3  # three pairs of columns
