"""An obstacle of the surroundings: a box, a cylinder or a plane, fixed in the world."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

SHAPES = ("box", "cylinder", "plane")
_SIZES = {"box": 3, "cylinder": 2, "plane": 0}  # box: half extents; cylinder: radius, half height
_PLANE_DRAW_HALF_M = 3.0  # how much of an (infinite) plane the viewers draw


def _quat_from_rpy(rpy_rad: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = 0.5 * np.asarray(rpy_rad, dtype=float)
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def _quat_z_to(normal: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of the shortest rotation taking the z axis to ``normal``."""
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    c = float(n[2])
    if c < -1.0 + 1e-12:
        return np.array([0.0, 1.0, 0.0, 0.0])
    axis = np.array([-n[1], n[0], 0.0])  # z x n
    w = math.sqrt(0.5 * (1.0 + c))
    return np.concatenate(([w], axis / (2.0 * w)))


@dataclass(frozen=True)
class Obstacle:
    """A fixed obstacle in the world frame.

    ``shape``: ``box`` (``size_m``: half extents x, y, z), ``cylinder`` (radius, half
    height; its axis along its z) or ``plane`` (infinite; the side its normal points to
    is free). Pose: ``pos_m`` (m) and ``rpy_deg`` (roll, pitch, yaw about the world axes,
    R = Rz Ry Rx), or for a plane ``normal`` instead of ``rpy_deg``."""

    name: str
    shape: str
    pos_m: tuple[float, float, float]
    size_m: tuple[float, ...] = ()
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] | None = None
    quat_wxyz: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise ValueError("an obstacle needs a name")
        if self.shape not in SHAPES:
            raise ValueError(f"shape {self.shape!r} unknown; valid: {', '.join(SHAPES)}")
        pos = np.asarray(self.pos_m, dtype=float)
        if pos.shape != (3,) or not np.isfinite(pos).all():
            raise ValueError(f"pos_m must be 3 finite numbers, got {self.pos_m!r}")
        size = np.asarray(self.size_m, dtype=float)
        want = _SIZES[self.shape]
        if size.shape != (want,) or not (np.isfinite(size).all() and (size > 0).all()):
            raise ValueError(f"a {self.shape}'s size_m must be {want} positive numbers")
        rpy = np.asarray(self.rpy_deg, dtype=float)
        if rpy.shape != (3,) or not np.isfinite(rpy).all():
            raise ValueError(f"rpy_deg must be 3 finite numbers, got {self.rpy_deg!r}")
        if self.normal is not None:
            n = np.asarray(self.normal, dtype=float)
            if self.shape != "plane":
                raise ValueError("normal is for planes; a box or cylinder takes rpy_deg")
            if n.shape != (3,) or not np.isfinite(n).all() or np.linalg.norm(n) < 1e-9:
                raise ValueError(f"normal must be a non-zero 3-vector, got {self.normal!r}")
            quat = _quat_z_to(n)
        else:
            quat = _quat_from_rpy(np.deg2rad(rpy))
        object.__setattr__(self, "quat_wxyz", quat)

    def mj_size(self) -> list[float]:
        """The size MuJoCo takes for this shape."""
        if self.shape == "plane":
            return [_PLANE_DRAW_HALF_M, _PLANE_DRAW_HALF_M, 0.05]
        if self.shape == "cylinder":
            return [*self.size_m, 0.0]
        return list(self.size_m)
