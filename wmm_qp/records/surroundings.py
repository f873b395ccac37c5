"""A task's obstacles as the recording's views need them: what blocks a line of sight,
which parts lie near the robot, and their outlines on the floor (the 2-D map).

Built from a run's meta (``[[obstacles]]``: ``shape``, ``pos_m``, ``size_m``,
``quat_wxyz``). A box is tested as itself, a cylinder as its bounding box (a line of sight
that grazes it counts as blocked), a plane as the half-space behind it (its normal points
to the free side). Pure numpy: no rerun, no MuJoCo.
"""

from __future__ import annotations

from typing import Any

import numpy as np

CIRCLE_POINTS = 32  # a cylinder's outline on the map


def _rotation(q_wxyz) -> np.ndarray:
    """The rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q_wxyz, dtype=float) / np.linalg.norm(q_wxyz)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


class Surroundings:
    """The obstacles of a run: ``Surroundings(meta["obstacles"])``."""

    def __init__(self, obstacles: list[dict[str, Any]] | None) -> None:
        # (name, kind, centre, rotation, half extents; a plane's normal is its z axis)
        self.solids: list[tuple[str, str, np.ndarray, np.ndarray, np.ndarray]] = []
        for ob in obstacles or ():
            pos = np.asarray(ob["pos_m"], dtype=float)
            R = _rotation(ob.get("quat_wxyz", (1.0, 0.0, 0.0, 0.0)))
            size = [float(s) for s in ob.get("size_m", ())]
            if ob["shape"] == "plane":
                half = np.zeros(3)
            elif ob["shape"] == "cylinder":
                half = np.array([size[0], size[0], size[1]])
            else:
                half = np.asarray(size[:3])
            self.solids.append((str(ob["name"]), str(ob["shape"]), pos, R, half))

    def __bool__(self) -> bool:
        return bool(self.solids)

    def blocked(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Per segment a[i] -> b[i] ((n, 3) each): whether an obstacle cuts it (an end
        inside one counts)."""
        a, b = np.atleast_2d(a).astype(float), np.atleast_2d(b).astype(float)
        hit = np.zeros(len(a), dtype=bool)
        for _, kind, pos, R, half in self.solids:
            if kind == "plane":
                n = R[:, 2]
                hit |= ((a - pos) @ n < 0.0) | ((b - pos) @ n < 0.0)
                continue
            # slab test in the box's frame: the segment's parameter range inside each slab
            la, lb = (a - pos) @ R, (b - pos) @ R
            d = lb - la
            parallel = np.abs(d) < 1e-12
            with np.errstate(divide="ignore", invalid="ignore"):
                t1, t2 = (-half - la) / d, (half - la) / d
            lo = np.where(parallel, -np.inf, np.minimum(t1, t2))
            hi = np.where(parallel, np.inf, np.maximum(t1, t2))
            outside = (parallel & (np.abs(la) > half)).any(axis=1)
            t_in = np.maximum(lo.max(axis=1), 0.0)
            t_out = np.minimum(hi.min(axis=1), 1.0)
            hit |= (t_in <= t_out) & ~outside
        return hit

    def near_points(self, p: np.ndarray, radius_m: float) -> np.ndarray:
        """Points of the obstacles that a view of the robot at ``p`` should hold: per
        obstacle whose closest point lies within ``radius_m`` of ``p`` (horizontally),
        that point at ``p``'s height and at the obstacle's top there (at most 2 m); (k, 3)."""
        p = np.asarray(p, dtype=float)
        out = []
        for _, kind, pos, R, half in self.solids:
            if kind == "plane":
                n = R[:, 2]
                if abs(n[2]) > 0.7:  # a floor or a ceiling: always there, nothing to frame
                    continue
                c, top = p - ((p - pos) @ n) * n, 1.0
            else:
                c = pos + R @ np.clip((p - pos) @ R, -half, half)
                top = float(pos[2] + np.abs(R[2]) @ half)
            if np.hypot(*(c - p)[:2]) <= radius_m:
                out += [c, np.array([c[0], c[1], float(np.clip(top, 0.0, 2.0))])]
        return np.array(out).reshape(-1, 3)

    def outlines_xy(self, plane_half_m: float = 3.0) -> list[tuple[str, np.ndarray]]:
        """Each obstacle's outline on the floor (x, y; closed polygons), named: a box its
        footprint, a cylinder its circle (seen from above), a wall plane a line of
        ``2 plane_half_m`` across its foot; a floor plane none."""
        out = []
        for name, kind, pos, R, half in self.solids:
            if kind == "plane":
                n = R[:, 2]
                if abs(n[2]) > 0.7:
                    continue
                along = np.cross(n, (0.0, 0.0, 1.0))
                along /= np.linalg.norm(along)
                out.append((name, np.array([pos - plane_half_m * along,
                                            pos + plane_half_m * along])[:, :2]))  # fmt: skip
                continue
            if kind == "cylinder":
                a = np.linspace(0.0, 2.0 * np.pi, CIRCLE_POINTS + 1)
                local = np.stack([half[0] * np.cos(a), half[0] * np.sin(a), np.zeros_like(a)], 1)
            else:
                corners = [(-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1)]
                local = np.array([(sx * half[0], sy * half[1], 0.0) for sx, sy in corners])
            out.append((name, (pos + local @ R.T)[:, :2]))
        return out
