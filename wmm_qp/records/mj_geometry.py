"""The robot's MuJoCo model as rerun draws it: each geom as a rerun primitive, the path of
each body's entity, the base's body and outline from above, the arm joints' bodies, the
floor's height, and MuJoCo's quaternions in rerun's order."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wmm_qp.records.rrd import rr

if TYPE_CHECKING:
    import mujoco

SOLID = rr.components.FillMode.Solid


def quat_xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions are (w, x, y, z); rerun's are (x, y, z, w)."""
    return np.asarray(q_wxyz)[..., [1, 2, 3, 0]]


def rotation_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return quat_xyzw(q)


def geom_archetype(model: mujoco.MjModel, g: int) -> Any | None:
    """A rerun primitive for MuJoCo geom ``g`` in the geom's own frame (None if unsupported)."""
    import mujoco

    size = model.geom_size[g]
    rgba = (np.clip(model.geom_rgba[g], 0.0, 1.0) * 255).astype(np.uint8)
    kind = model.geom_type[g]
    G = mujoco.mjtGeom
    if kind == G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode=SOLID)
    if kind == G.mjGEOM_PLANE:
        # a plane of half-extent size[0] x size[1] (0 means infinite in MuJoCo: draw 5 m)
        hx, hy = (s if s > 0 else 5.0 for s in size[:2])
        return rr.Boxes3D(half_sizes=[(hx, hy, 0.0005)], centers=[(0, 0, -0.0005)],
                          colors=[rgba], fill_mode=SOLID)  # fmt: skip
    if kind == G.mjGEOM_CAPSULE:
        # MuJoCo: centred, half-length size[1] along z; rerun: from the origin along +z
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                             translations=[(0, 0, -size[1])], colors=[rgba])  # fmt: skip
    if kind == G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[rgba],
                              fill_mode=SOLID)  # fmt: skip
    if kind == G.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[(size[0],) * 3], colors=[rgba], fill_mode=SOLID)
    if kind == G.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[rgba], fill_mode=SOLID)
    return None


def body_path(model: mujoco.MjModel, b: int) -> str:
    return "/world" if b == 0 else f"/world/robot/{model.body(b).name or f'body_{b}'}"


def base_body(model: mujoco.MjModel) -> int:
    """The body the base's heading joint (qpos index 2) moves: the whole base."""
    j = int(np.flatnonzero(model.jnt_qposadr == 2)[0])
    return int(model.jnt_bodyid[j])


def arm_joint_bodies(model: mujoco.MjModel, n_arm: int) -> list[int]:
    """The body each arm joint moves (joint i: the i-th of the last ``n_arm`` qpos)."""
    first = model.nq - n_arm
    return [int(model.jnt_bodyid[np.flatnonzero(model.jnt_qposadr == first + i)[0]])
            for i in range(n_arm)]  # fmt: skip


def footprint(model: mujoco.MjModel, base: int) -> np.ndarray:
    """The base's outline from above in its own frame: the box around its geoms and its
    wheels' (x, y; a closed rectangle)."""
    import mujoco

    bodies = {base} | {b for b in range(model.nbody) if model.body_parentid[b] == base
                       and not model.body_jntnum[b]}  # fmt: skip
    corners = []
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    R_b, p_b = data.xmat[base].reshape(3, 3), data.xpos[base]
    for g in range(model.ngeom):
        if model.geom_bodyid[g] not in bodies:
            continue
        s = model.geom_size[g]
        half = (np.array([s[0], s[0], s[1]]) if model.geom_type[g] in (
            mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE) else s[:3])  # fmt: skip
        R_g, p_g = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
        for sx in (-1, 1):
            for sy in (-1, 1):
                for sz in (-1, 1):
                    w = p_g + R_g @ (half * (sx, sy, sz))
                    corners.append(R_b.T @ (w - p_b))
    c = np.array(corners)[:, :2]
    lo, hi = c.min(axis=0), c.max(axis=0)
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]],
                     [lo[0], lo[1]]])  # fmt: skip


def floor_z(model: mujoco.MjModel) -> float:
    """The height of the world's floor plane (0 without one)."""
    import mujoco

    planes = [
        g
        for g in range(model.ngeom)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE and model.geom_bodyid[g] == 0
    ]
    return float(min(model.geom_pos[g][2] for g in planes)) if planes else 0.0  # fmt: skip
