"""Where the 3-D view's labels go so that none covers an arrow or another label.

rerun draws a point's label as a box centred under the point (its top ``LABEL_DROP_PX``
below it) and an arrow's over the arrow's middle, which hides a short arrow. The scene's
labels are therefore points of their own, placed here in the picture of the tracked
camera (:class:`~wmm_qp.records.camera.CameraPose`): a pinhole projection

    u = f x / z,  v = f y / z,  f = (VIEW_PX / 2) / tan(fov_y / 2)

(x, y, z in the camera's right, down, forward axes). Each label tries, in order, the
places beyond its arrow's tail, beyond its tip, and beside its middle (a marker's: below,
above, right, left of it), and takes the first whose box, at the text's size, touches no
arrow (thickened by ``ARROW_PX``) and no label placed before it; where none is free, the
one that touches least. The chosen box is turned back into a point in the world at the
item's depth. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.records.camera import CameraPose

VIEW_PX = 578.0  # the 3-D view's height in the default layout on a 1920 x 1080 window
CHAR_PX = 6.6  # rerun 0.41's label font: width of a character
LINE_PX = 18.0  # and the height of its box
PAD_PX = 12.0  # the box's padding, both sides together
LABEL_DROP_PX = 3.0  # the box's top below its point
GAP_PX = 6.0  # between an arrow's end and its label's box
ARROW_PX = 4.0  # half the drawn width of an arrow (its radius, 8 mm, at 2.5 m)


@dataclass(frozen=True)
class Item:
    """Something drawn with a label: an arrow from ``a_m`` to ``b_m`` (world), or a
    marker at ``a_m`` (``b_m`` None)."""

    a_m: np.ndarray
    b_m: np.ndarray | None
    text: str


def box_size_px(text: str) -> np.ndarray:
    """(width, height) of a label's box in pixels."""
    return np.array([CHAR_PX * len(text) + PAD_PX, LINE_PX])


class Picture:
    """The tracked camera's picture: world points to pixels (the view's centre at 0)."""

    def __init__(self, pose: CameraPose, fov_y_rad: float, view_px: float = VIEW_PX) -> None:
        self.pose = pose
        self.f_px = 0.5 * view_px / np.tan(0.5 * fov_y_rad)

    def depth(self, p: np.ndarray) -> float:
        return float(self.pose.rotation[:, 2] @ (np.asarray(p) - self.pose.eye_m))

    def project(self, p: np.ndarray) -> np.ndarray | None:
        c = self.pose.rotation.T @ (np.asarray(p, dtype=float) - self.pose.eye_m)
        if c[2] <= 1e-3:
            return None
        return self.f_px * c[:2] / c[2]

    def unproject(self, uv: np.ndarray, depth: float) -> np.ndarray:
        c = np.array([uv[0] * depth / self.f_px, uv[1] * depth / self.f_px, depth])
        return self.pose.eye_m + self.pose.rotation @ c


def _samples(segments: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Points along each segment (px), (segments, 24, 2): boxes and arrows are a few tens
    of pixels, so a box's distance to a segment is that to its nearest sample."""
    t = np.linspace(0.0, 1.0, 24)[None, :, None]
    if not segments:
        return np.zeros((0, 24, 2))
    a = np.array([s[0] for s in segments])[:, None, :]
    b = np.array([s[1] for s in segments])[:, None, :]
    return a + t * (b - a)


def _touch(samples: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """How far (px, summed over the segments) a box comes within ARROW_PX of them."""
    if not len(samples):
        return 0.0
    d = np.maximum(np.maximum(lo - samples, samples - hi), 0.0)
    nearest = np.sqrt((d**2).sum(axis=2)).min(axis=1)
    return float(np.maximum(ARROW_PX - nearest, 0.0).sum())


def _overlap(lo: np.ndarray, hi: np.ndarray, lo2: np.ndarray, hi2: np.ndarray) -> float:
    w = np.minimum(hi, hi2) - np.maximum(lo, lo2)
    return float(max(w[0], 0.0) * max(w[1], 0.0))


def _candidates(a: np.ndarray, b: np.ndarray | None, size: np.ndarray) -> list[np.ndarray]:
    """Box centres to try (px), nearest first: beyond the tail, beyond the tip, beside the
    middle, then those shifted across the arrow and farther out (a marker: around it)."""
    half = 0.5 * size
    if b is None or np.linalg.norm(b - a) < 1e-6:
        ring = [np.array([np.cos(t), np.sin(t)]) for t in np.radians([90, 270, 0, 180, 45, 135,
                                                                      315, 225])]  # fmt: skip
        return [a + r * (abs(r[0]) * half[0] + abs(r[1]) * half[1] + GAP_PX) * k
                for k in (1.0, 2.0) for r in ring]  # fmt: skip
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]])

    def reach(v: np.ndarray) -> float:  # the box's half-extent along v
        return float(abs(v[0]) * half[0] + abs(v[1]) * half[1]) + GAP_PX

    mid = 0.5 * (a + b)
    first = [a - d * reach(d), b + d * reach(d), mid + n * reach(n), mid - n * reach(n)]
    shifted = [c + s * n * (2.0 * half[1] + GAP_PX) for c in first[:2] for s in (1.0, -1.0)]
    farther = [a - 2.0 * d * reach(d), b + 2.0 * d * reach(d), mid + 2.0 * n * reach(n),
               mid - 2.0 * n * reach(n)]  # fmt: skip
    return first + shifted + farther


def place_labels(picture: Picture, items: list[Item]) -> list[np.ndarray]:
    """For each item, the world point to log its label at (in the items' order, the
    earlier ones placed first)."""
    projected = []
    for it in items:
        a = picture.project(it.a_m)
        b = picture.project(it.b_m) if it.b_m is not None else None
        projected.append((a, b))
    samples = _samples([(a, b) for a, b in projected if a is not None and b is not None])
    placed: list[tuple[np.ndarray, np.ndarray]] = []
    out = []
    for it, (a, b) in zip(items, projected, strict=True):
        if a is None:  # behind the camera: leave it on the item
            out.append(np.asarray(it.a_m, dtype=float))
            continue
        size = box_size_px(it.text)
        best, best_cost = None, np.inf
        for c in _candidates(a, b, size):
            lo, hi = c - 0.5 * size, c + 0.5 * size
            cost = _touch(samples, lo, hi) + sum(_overlap(lo, hi, lo2, hi2) for lo2, hi2 in placed)
            if cost < best_cost:
                best, best_cost = c, cost
            if cost == 0.0:
                break
        lo, hi = best - 0.5 * size, best + 0.5 * size
        placed.append((lo, hi))
        anchor = np.array([best[0], lo[1] - LABEL_DROP_PX])  # rerun hangs the box below it
        out.append(picture.unproject(anchor, picture.depth(it.a_m)))
    return out
