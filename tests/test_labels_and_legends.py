"""Labels and legends never cover what they name: the 3-D view's labels sit off every
arrow and off each other in the tracked camera's picture, and a plot's legend corner
(or the room made for it) holds no data."""

from __future__ import annotations

import numpy as np
import pytest

from wmm_qp.records.camera import SceneCamera
from wmm_qp.records.labels import (
    LABEL_DROP_PX,
    Item,
    Picture,
    box_size_px,
    place_labels,
)
from wmm_qp.records.plot_frames import frame, legend_size
from wmm_qp.records.scene import ARROW_MIN_DRAWN_M, ARROW_MIN_N, FORCE_M_PER_N, arrow_length


def _box_of(picture, anchor, text):
    """The label's box in the picture as rerun draws it: centred under its point."""
    uv = picture.project(anchor)
    w, h = box_size_px(text)
    top = uv[1] + LABEL_DROP_PX
    return np.array([uv[0] - w / 2, top]), np.array([uv[0] + w / 2, top + h])


def _hits(lo, hi, a, b, width_px=2.0):
    t = np.linspace(0, 1, 200)[:, None]
    p = a + t * (b - a)
    return bool(np.any(np.all((p >= lo - width_px) & (p <= hi + width_px), axis=1)))


@pytest.mark.parametrize("seed", range(6))
def test_no_label_covers_an_arrow_or_another_label(seed):
    rng = np.random.default_rng(seed)
    camera = SceneCamera(None, aspect=1.5)
    grip = np.array([0.6, 0.0, 0.5])
    for _ in range(15):
        pose = camera.place(
            0.0, grip + rng.normal(0, 0.05, 3), grip[None] + rng.normal(0, 0.2, (4, 3))
        )
        push, est, pay = (rng.normal(0, 12, 3) for _ in range(3))
        pay[:2] = 0.0  # a payload hangs
        v = arrow_length(np.array([push, est, pay]))
        beside = grip + (0.06, 0, 0)
        items = [Item(grip - v[0], grip, f"push {np.linalg.norm(push):.1f} N"),
                 Item(grip, grip + v[1], f"estimate {np.linalg.norm(est):.1f} N"),
                 Item(beside, beside + v[2], "payload 31.0 N")]  # fmt: skip
        picture = Picture(pose, camera.fov_y_rad)
        anchors = place_labels(picture, items)
        boxes = [_box_of(picture, a, it.text) for a, it in zip(anchors, items, strict=True)]
        segs = [(picture.project(it.a_m), picture.project(it.b_m)) for it in items]
        for lo, hi in boxes:
            assert not any(_hits(lo, hi, a, b) for a, b in segs)
        for i in range(len(boxes)):
            for j in range(i):
                lo = np.maximum(boxes[i][0], boxes[j][0])
                hi = np.minimum(boxes[i][1], boxes[j][1])
                assert np.any(hi <= lo), "two labels overlap"


def test_everyday_forces_are_drawn_long_enough_to_see_and_small_noise_is_not():
    f = np.array([[2.0, 0.0, 0.0], [0.0, 12.0, 0.0], [0.0, 0.0, -31.0], [0.8, 0.5, 0.0]])
    lengths = np.linalg.norm(arrow_length(f), axis=1)
    assert lengths[0] == pytest.approx(ARROW_MIN_DRAWN_M)  # 2 N: the minimum, not 2 cm
    assert lengths[1] == pytest.approx(12.0 * FORCE_M_PER_N)  # at scale above it
    assert lengths[2] == pytest.approx(31.0 * FORCE_M_PER_N)
    assert lengths[3] == 0.0 and np.linalg.norm(f[3]) < ARROW_MIN_N


def _covered(fr, t, lo, hi, t_end, names, px):
    """Whether any data bin lies under the legend's box of frame ``fr``."""
    w, h = legend_size(names, px)
    y0, y1 = fr.y_range
    axis_end = fr.t_axis_end_s or t_end
    u = t / axis_end
    x_band = u <= w if fr.corner.startswith("Left") else u >= 1.0 - w
    band = (y1 - h * (y1 - y0), y1) if fr.corner.endswith("Top") else (y0, y0 + h * (y1 - y0))
    lo_, hi_ = lo.min(axis=1), hi.max(axis=1)
    ok = np.isfinite(lo_)
    return bool(np.any(x_band[ok] & (hi_[ok] >= band[0]) & (lo_[ok] <= band[1])))


CASES = {
    # a push plateau: 0, ramp to 16 N, hold, back to 0 (no corner is free)
    "plateau": lambda t: np.where((t > 2) & (t < 36), 16.0, 0.0) + 0.3 * np.sin(7 * t),
    # noise about 0 (the top corners are free)
    "noise": lambda t: 0.8 * np.sin(13 * t) * np.cos(3 * t),
    # a ramp through the plot (corners on the diagonal free)
    "ramp": lambda t: t,
}


FORCE_NAMES = ("estimate f_x", "true f_x (push + payload)", "payload f_x")
JOINT_NAMES = tuple(f"joint {j}" for j in range(1, 8)) + ("limit",)


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("names", [FORCE_NAMES, JOINT_NAMES])
def test_a_legend_never_covers_the_data(case, names):
    t = np.linspace(0.0, 40.0, 400)
    y = CASES[case](t)
    lo = np.column_stack([y - 0.2, y - 0.5])
    hi = np.column_stack([y + 0.2, y + 0.5])
    px = (540.0, 230.0)
    fr = frame(t, lo, hi, 40.0, names=list(names), plot_px=px, min_span=5.0)
    assert fr.y_range[0] <= lo.min() and fr.y_range[1] >= hi.max()  # all of it drawn
    assert not _covered(fr, t, lo, hi, 40.0, list(names), px)


def test_an_axis_keeps_its_minimum_span_around_a_still_signal():
    t = np.linspace(0.0, 30.0, 300)
    z = 0.492 + 7e-5 * np.sin(40 * t)  # a handle holding its height: 0.07 mm of noise
    fr = frame(t, z[:, None], z[:, None], 30.0, names=[], plot_px=(470.0, 330.0), min_span=0.02)
    lo, hi = fr.y_range
    assert hi - lo >= 0.02 and lo < z.min() and hi > z.max()
