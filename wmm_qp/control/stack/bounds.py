"""The constraints of a stack, assembled at one tick into the bounds every level keeps.

    lb <= dq <= ub,    G dq <= h

Assembly, in the stack's constraint order:

1. the ``NO_WORSE`` constraints: boxes intersected (the tighter bound wins, and names the
   entry), rows stacked; a row broken at the current q (h < 0) is softened to 0 and
   listed in ``violated`` (``h_raw`` keeps the unsoftened right side);
2. if the stack has ``ADMIT_PREVIOUS`` constraints: the reachable previous command
   d_ref (:func:`reachable_previous`), the rows of step 1 widened to admit it where the
   base's part alone breaks them, then each ``ADMIT_PREVIOUS`` box and row widened to
   admit it too.

Zero velocity lies inside every ``NO_WORSE`` bound after step 1, and d_ref inside every
bound after step 2, so the bounds are never empty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from wmm_qp.control.stack.constraint import ADMIT_PREVIOUS, Constraint

_ACTIVE_TOL = 1e-7
_HUGE = 1e300  # stands for an infinite bound in BoundSet.active


@dataclass
class BoundSet:
    """One tick's assembled bounds (velocity units) and what they are made of."""

    lb: np.ndarray
    ub: np.ndarray
    G: np.ndarray
    h: np.ndarray  # softened (and, after a recovery level, tightened)
    h_raw: np.ndarray  # the constraints' own right sides (negative: broken at q)
    violated: np.ndarray  # indices of the rows softened because q breaks them
    lb_names: tuple[str, ...]
    ub_names: tuple[str, ...]
    row_names: tuple[str, ...]
    d_ref: np.ndarray | None = None  # the reachable previous command (with rate bounds)

    def with_h(self, h: np.ndarray) -> BoundSet:
        """The same bounds with other right sides (a recovery level's tightened rows)."""
        return replace(self, h=h)

    def active(self, dq: np.ndarray) -> tuple[str, ...]:
        """Names of the bounds dq touches (within 1e-7, relative above 1). An infinite
        entry of lb / ub is clamped to +-1e300 first: never active, no inf - inf."""
        ub = np.minimum(self.ub, _HUGE)
        lb = np.maximum(self.lb, -_HUGE)
        up = (dq >= ub - _ACTIVE_TOL * np.maximum(1.0, np.abs(ub))).nonzero()[0]
        lo = (dq <= lb + _ACTIVE_TOL * np.maximum(1.0, np.abs(lb))).nonzero()[0]
        out = [self.ub_names[i] + "_upper" for i in up.tolist()]
        out += [self.lb_names[i] + "_lower" for i in lo.tolist()]
        if self.G.shape[0]:
            h = self.h
            slack = self.G @ dq - h
            rows = (slack >= -_ACTIVE_TOL * np.maximum(1.0, np.abs(h))).nonzero()[0]
            out += [self.row_names[i] for i in rows.tolist()]
        return tuple(out)

    def broken(self, dq: np.ndarray, tol: float = 1e-9) -> tuple[str, ...]:
        """Names of the bounds dq breaks by more than ``tol``, rows against their own
        (unsoftened) right sides."""
        out = [self.ub_names[i] for i in np.flatnonzero(dq > self.ub + tol)]
        out = [n + "_upper" for n in out]
        out += [self.lb_names[i] + "_lower" for i in np.flatnonzero(dq < self.lb - tol)]
        if self.G.shape[0]:
            out += [self.row_names[i] for i in np.flatnonzero(self.G @ dq - self.h_raw > tol)]
        return tuple(out)

    def excess(self, dq: np.ndarray) -> float:
        """How far dq breaks these bounds (0 inside): the largest of lb - dq, dq - ub
        and G dq - h (rad/s, m/s on the box and wheel rows, Nm on the torque rows)."""
        # dq is finite here, so an infinite bound gives -inf, never NaN
        worst = max(float((self.lb - dq).max()), float((dq - self.ub).max()), 0.0)
        if self.G.shape[0]:
            worst = max(worst, float((self.G @ dq - self.h).max()))
        return worst

    def braking_command(self) -> np.ndarray:
        """The safe command: t* d_ref with the smallest t in [0, 1] that every bound
        allows (zero when they allow it). The bounds are convex and hold at d_ref, so they
        hold on an interval [t*, 1] of the segment; t* > 0 only where a rate bound
        forbids stopping within one tick: every joint and wheel then slows down along
        its previous command as fast as the tightest of them allows."""
        d = self.d_ref
        if d is None:
            return np.zeros_like(self.lb)
        t = 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            # t d_i >= lb_i with lb_i > 0 (so d_i > 0), t d_i <= ub_i with ub_i < 0
            t = max(t, float(np.max(np.where(self.lb > 0, self.lb / d, 0.0), initial=0.0)))
            t = max(t, float(np.max(np.where(self.ub < 0, self.ub / d, 0.0), initial=0.0)))
            # t g_k <= h_k with h_k < 0 (so g_k <= h_k < 0)
            g = self.G @ d
            t = max(t, float(np.max(np.where(self.h < 0, self.h / g, 0.0), initial=0.0)))
        return min(t, 1.0) * d


def _largest_scale(g: np.ndarray, room: np.ndarray) -> float:
    """The largest a in [0, 1] with a g <= room, given room >= 0 (up to rounding)."""
    room = np.maximum(room, 0.0)
    over = g > room
    if not over.any():
        return 1.0
    return max(0.0, min(1.0, float(np.min(room[over] / g[over]))))


def reachable_previous(
    dq_prev: np.ndarray, lb: np.ndarray, ub: np.ndarray, G: np.ndarray, h: np.ndarray, n_base: int
) -> np.ndarray:
    """A point near the previous command that the other bounds allow: d = clip(dq_prev),
    its base part scaled by the largest a_b in [0, 1] that the base's own rows (wheel
    speeds) allow, then its arm part by the largest a_a in [0, 1] that the remaining rows
    allow with the base at a_b d_b. A row that the base's part alone breaks (a torque
    row's small yaw term under a horizontal force) is then widened by that much: the
    wheels cannot change faster than their acceleration bound anyway, so the arm's torque
    row gives way, not the wheel rows."""
    nb = n_base
    d = np.minimum(np.maximum(dq_prev, lb), ub)  # np.clip's numbers
    G_b, G_a = G[:, :nb], G[:, nb:]
    base_only = ~G_a.any(axis=1)
    g_b = G_b @ d[:nb]
    a_b = _largest_scale(g_b[base_only], h[base_only])
    if a_b != 1.0:  # (x * 1.0 is x: the common case skips the product and g_b)
        d[:nb] *= a_b
        g_b = G_b @ d[:nb]
    a_a = _largest_scale(G_a @ d[nb:], h - g_b)
    if a_a != 1.0:
        d[nb:] *= a_a
    return d


class BoundAssembler:
    """Assembles a stack's constraints into a :class:`BoundSet` each tick."""

    def __init__(self, constraints: list[Constraint], nq: int, n_base: int) -> None:
        self.constraints = list(constraints)
        self.nq, self.n_base = nq, n_base
        self._soft = [c for c in self.constraints if c.softening != ADMIT_PREVIOUS]
        self._rate = [c for c in self.constraints if c.softening == ADMIT_PREVIOUS]
        self._names = {id(c): c.names() for c in self.constraints}
        self._inf = np.full(nq, math.inf)
        self.needs_load_rate = any(c.needs_load_rate for c in self.constraints)

    def assemble(self, state) -> BoundSet:
        lb, ub = -self._inf, self._inf
        lb_owner = [""] * self.nq
        ub_owner = [""] * self.nq
        G_parts, h_parts, names = [], [], []
        for c in self._soft:
            ineq = c.compute(state)
            lb, ub = self._box(c, ineq, lb, ub, lb_owner, ub_owner)
            if ineq.G is not None and ineq.G.shape[0]:
                G_parts.append(ineq.G)
                h_parts.append(ineq.h)
                names += self._names[id(c)].rows
        G, h_raw = self._stack(G_parts, h_parts)
        h = np.maximum(h_raw, 0.0)
        violated = np.flatnonzero(h_raw < 0.0)
        d_ref = None
        if self._rate:
            d_ref = reachable_previous(state.dq_prev, lb, ub, G, h, self.n_base)
            np.maximum(h, G @ d_ref, out=h)  # only where the base's part alone breaks a row
            G_parts, hr_parts, hs_parts = [G], [h_raw], [h]
            for c in self._rate:
                ineq = c.compute(state)
                if ineq.lb is not None:  # a box, widened to admit d_ref
                    lb = np.minimum(np.maximum(lb, ineq.lb), d_ref)
                if ineq.ub is not None:
                    ub = np.maximum(np.minimum(ub, ineq.ub), d_ref)
                if ineq.G is not None and ineq.G.shape[0]:
                    G_parts.append(ineq.G)
                    hr_parts.append(ineq.h)
                    hs_parts.append(np.maximum(ineq.h, ineq.G @ d_ref))
                    names += self._names[id(c)].rows
            if len(G_parts) > 1:
                G, h_raw, h = np.vstack(G_parts), np.concatenate(hr_parts), np.concatenate(hs_parts)
        return BoundSet(
            lb, ub, G, h, h_raw, violated, tuple(lb_owner), tuple(ub_owner), tuple(names), d_ref
        )

    def _box(self, c, ineq, lb, ub, lb_owner, ub_owner):
        names = self._names[id(c)].box
        if ineq.lb is not None:
            for i in np.flatnonzero(ineq.lb > lb).tolist():
                lb_owner[i] = names[i]
            lb = np.maximum(lb, ineq.lb)
        if ineq.ub is not None:
            for i in np.flatnonzero(ineq.ub < ub).tolist():
                ub_owner[i] = names[i]
            ub = np.minimum(ub, ineq.ub)
        return lb, ub

    def _stack(self, G_parts, h_parts) -> tuple[np.ndarray, np.ndarray]:
        if not G_parts:
            return np.zeros((0, self.nq)), np.zeros(0)
        if len(G_parts) == 1:
            return G_parts[0].copy(), np.array(h_parts[0], dtype=float)
        return np.vstack(G_parts), np.concatenate(h_parts)
