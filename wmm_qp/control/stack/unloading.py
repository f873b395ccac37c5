"""The braking command's correction: it must never load a row that q already breaks.

``BoundSet.braking_command`` slows the previous command down along itself, t* d_ref,
as fast as the rate bounds allow. Where the base's part of d_ref alone breaks a torque
row that q already breaks (a horizontal force and a base still turning: the force
rotates in the arm's frame), the assembly widened that row to admit d_ref, and t* d_ref
loads the over-limit joint further (measured: up to 0.068 Nm per tick on joint 2 in 58
of 246 random states with a row broken, ``benchmarks/brake_unloading.py``). The
correction is the smallest change that undoes it within every other bound:

    min ||delta||^2   s.t.   lb <= dq + delta <= ub,   G (dq + delta) <= h,
                             G_v (dq + delta) <= min(h_v, 0)  for the broken rows v,

(the arm takes up what the wheels cannot stop within a tick). dq itself satisfies all
but the last rows, so where the arm cannot compensate, the least increase is taken
instead: min ||s||^2 + 1e-6 ||delta||^2 with G_v (dq + delta) - s <= 0, s >= 0.
Solved by daqp directly (the brake is the fallback when the configured backend failed,
so it does not use that backend); if daqp itself fails, dq is kept.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.qp.problem import HardConstraints

_BIG = 1e30
_TOL = 1e-9  # a broken row loaded by at most this (Nm) is not loaded
_PRIMAL_TOL = 1e-10


def unloaded(dq: np.ndarray, lb, ub, G, h, violated) -> np.ndarray:
    """dq, corrected (module docstring) where it loads a row in ``violated``."""
    if not violated.size:
        return dq
    g_v = G[violated] @ dq
    if float(g_v.max()) <= _TOL:
        return dq
    import daqp  # the brake rarely needs it: not loaded with the module

    n, m, k = dq.shape[0], G.shape[0], violated.shape[0]
    room = np.maximum(h - G @ dq, 0.0)
    room[violated] = np.minimum(room[violated], -g_v)  # G_v (dq + delta) <= 0
    # the box for delta: dq is inside, up to rounding
    lo, hi = np.minimum(lb - dq, 0.0), np.maximum(ub - dq, 0.0)
    bu = np.concatenate([np.minimum(hi, _BIG), room])
    bl = np.concatenate([np.maximum(lo, -_BIG), np.full(m, -_BIG)])
    x, flag = _solve(daqp, np.eye(n), np.zeros(n), np.ascontiguousarray(G), bu, bl)
    if flag not in (1, 2):
        # the least increase: y = [delta; s], the broken rows relaxed by s >= 0
        Gs = np.zeros((m, n + k))
        Gs[:, :n] = G
        Gs[violated, n + np.arange(k)] = -1.0
        H = np.diag(np.concatenate([np.full(n, 1e-6), np.ones(k)]))
        bu = np.concatenate([np.minimum(hi, _BIG), np.full(k, _BIG), room])
        bl = np.concatenate([np.maximum(lo, -_BIG), np.zeros(k), np.full(m, -_BIG)])
        x, flag = _solve(daqp, H, np.zeros(n + k), Gs, bu, bl)
        if flag not in (1, 2):
            return dq
        x = x[:n]
    out = dq + x
    # kept only if it is inside the bounds and loads the broken rows less
    inside = HardConstraints(G, h, lb, ub).violation(out) <= 1e-9
    return out if inside and float((G[violated] @ out).max()) < float(g_v.max()) else dq


def _solve(daqp, H, f, A, bu, bl) -> tuple[np.ndarray, int]:
    sense = np.zeros(bu.shape[0], dtype=np.int32)
    try:
        x, _, flag, _ = daqp.solve(H, f, A, bu, bl, sense, primal_tol=_PRIMAL_TOL)
    except Exception:  # noqa: BLE001 - a failed correction keeps the brake as it was
        return np.zeros(H.shape[0]), -100
    x = np.array(x)
    return x, int(flag) if np.isfinite(x).all() else -100
