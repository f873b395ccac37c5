"""The constraints of a stack, assembled at one tick into the bounds every level keeps.

    lb <= dq <= ub,    G dq <= h

Assembly, in the stack's constraint order:

1. the ``NO_WORSE`` constraints: boxes intersected (the tighter bound wins, and names the
   entry), rows stacked; a row broken at the current q (h < 0) is softened to 0 and
   listed in ``violated`` (``h_raw`` keeps the unsoftened right side);
2. if the stack has ``ADMIT_PREVIOUS`` constraints: the reachable previous command
   d_ref (``_reachable``), the rows of step 1 widened to admit it where the
   base's part alone breaks them, then each ``ADMIT_PREVIOUS`` box and row widened to
   admit it too.

Zero velocity lies inside every ``NO_WORSE`` bound after step 1, and d_ref inside every
bound after step 2, so the bounds are never empty.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numba
import numpy as np

from wmm_qp.compiled import B1, I8, M, V, kernel
from wmm_qp.control.stack.constraint import ADMIT_PREVIOUS, Constraint, Inequalities
from wmm_qp.control.stack.unloading import unloaded

_ACTIVE_TOL = 1e-7


@dataclass
class BoundSet:
    """One tick's assembled bounds (velocity units) and what they are made of."""

    lb: np.ndarray
    ub: np.ndarray
    G: np.ndarray
    h: np.ndarray  # softened (and, after a recovery level, tightened)
    h_raw: np.ndarray  # the constraints' own right sides (negative: broken at q)
    violated: np.ndarray  # indices of the rows softened because q breaks them
    boxes: Sequence  # ((names per dq entry, lb or None, ub or None), ...) of each box, in order
    row_names: tuple[str, ...]
    d_ref: np.ndarray | None = None  # the reachable previous command (with rate bounds)

    def _box_name(self, i: int, upper: bool) -> str:
        """The constraint whose box sets entry i's bound (the last that is tightest: a
        rate box widened to admit d_ref names the entry too)."""
        found = ""
        bound = self.ub[i] if upper else self.lb[i]
        for names, lb, ub in self.boxes:
            own = ub if upper else lb
            if own is not None and (own[i] == bound or (upper and own[i] < bound)
                                    or (not upper and own[i] > bound)):  # fmt: skip
                found = names[i]
        return found

    def with_h(self, h: np.ndarray) -> BoundSet:
        """The same bounds with other right sides (a recovery level's tightened rows)."""
        return replace(self, h=h)

    def active(self, dq: np.ndarray) -> tuple[str, ...]:
        """Names of the bounds dq touches (within 1e-7, relative above 1; an infinite
        bound never)."""
        up, lo, rows = _active(np.ascontiguousarray(dq, dtype=float), self.lb, self.ub,
                               self.G, self.h)  # fmt: skip
        out = [self._box_name(i, True) + "_upper" for i in up.tolist()]
        out += [self._box_name(i, False) + "_lower" for i in lo.tolist()]
        out += [self.row_names[i] for i in rows.tolist()]
        return tuple(out)

    def broken(self, dq: np.ndarray, tol: float = 1e-9) -> tuple[str, ...]:
        """Names of the bounds dq breaks by more than ``tol``, rows against their own
        (unsoftened) right sides."""
        up, lo = np.flatnonzero(dq > self.ub + tol), np.flatnonzero(dq < self.lb - tol)
        out = [self._box_name(i, True) + "_upper" for i in up.tolist()]
        out += [self._box_name(i, False) + "_lower" for i in lo.tolist()]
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
        """The safe command: the slow-down along the previous command
        (:meth:`slow_down`), and where that loads a row q already breaks, corrected so
        that it does not (the arm takes up what the wheels cannot stop within a tick,
        :mod:`.unloading`): the brake never increases a violation that the bounds let
        it avoid."""
        return unloaded(self.slow_down(), self.lb, self.ub, self.G, self.h, self.violated)

    def slow_down(self) -> np.ndarray:
        """t* d_ref with the smallest t in [0, 1] that every bound allows (zero when they
        allow it). The bounds are convex and hold at d_ref, so they hold on an interval
        [t*, 1] of the segment; t* > 0 only where a rate bound forbids stopping within
        one tick: every joint and wheel then slows down along its previous command as
        fast as the tightest of them allows."""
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


@kernel((V, V, V, M, V))
def _active(dq, lb, ub, G, h):  # pragma: no cover - compiled
    """Indices of the upper and lower box entries and of the rows dq touches."""
    n, m = dq.shape[0], G.shape[0]
    up, lo, rows = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(m, np.int64)
    ku = kl = kr = 0
    for i in range(n):
        if math.isfinite(ub[i]) and dq[i] >= ub[i] - _ACTIVE_TOL * max(1.0, abs(ub[i])):
            up[ku] = i
            ku += 1
        if math.isfinite(lb[i]) and dq[i] <= lb[i] + _ACTIVE_TOL * max(1.0, abs(lb[i])):
            lo[kl] = i
            kl += 1
    for j in range(m):
        g = 0.0
        for i in range(n):
            g += G[j, i] * dq[i]
        if g - h[j] >= -_ACTIVE_TOL * max(1.0, abs(h[j])):
            rows[kr] = j
            kr += 1
    return up[:ku], lo[:kl], rows[:kr]


@numba.njit(cache=True)
def _has_arm_column(G, j, nb) -> bool:  # pragma: no cover - compiled
    """Whether row j of G has a nonzero entry past the base's nb columns (without the
    temporary array of np.any)."""
    for i in range(nb, G.shape[1]):
        if G[j, i] != 0.0:
            return True
    return False


@kernel((V, V, V, M, V, I8, V))
def _reachable(dq_prev, lb, ub, G, h, nb, d) -> None:  # pragma: no cover - compiled
    """Into d, a point near the previous command that the other bounds allow: d = clip(dq_prev),
    its base part scaled by the largest a_b in [0, 1] that the base's own rows (wheel
    speeds) allow, then its arm part by the largest a_a in [0, 1] that the remaining rows
    allow with the base at a_b d_b. A row that the base's part alone breaks (a torque
    row's small yaw term under a horizontal force) is then widened by that much
    (:class:`BoundAssembler`): the wheels cannot change faster than their acceleration
    bound anyway, so the arm's torque row gives way, not the wheel rows."""
    n, m = lb.shape[0], G.shape[0]
    for i in range(n):
        d[i] = min(max(dq_prev[i], lb[i]), ub[i])
    a_b = 1.0  # the base's own rows (no arm column)
    for j in range(m):
        if _has_arm_column(G, j, nb):
            continue
        g = 0.0
        for i in range(nb):
            g += G[j, i] * d[i]
        room = max(h[j], 0.0)
        if g > room:
            a_b = min(a_b, room / g)
    a_b = max(0.0, a_b)
    if a_b != 1.0:
        for i in range(nb):
            d[i] *= a_b
    a_a = 1.0
    for j in range(m):
        g_b, g_a = 0.0, 0.0
        for i in range(nb):
            g_b += G[j, i] * d[i]
        for i in range(nb, n):
            g_a += G[j, i] * d[i]
        room = max(h[j] - g_b, 0.0)
        if g_a > room:
            a_a = min(a_a, room / g_a)
    a_a = max(0.0, a_a)
    if a_a != 1.0:
        for i in range(nb, n):
            d[i] *= a_a


@kernel((M, M, I8, M, V, I8, V, I8, B1, V, V))
def _assemble(lbs, ubs, n_soft_boxes, G, h_raw, n_soft_rows, dq_prev, nb, with_rate, hard_lo,
              hard_hi):  # fmt: skip
    """(lb, ub, h, violated, d_ref) of the module docstring's steps (compiled): boxes
    ``lbs``/``ubs`` and rows ``G``/``h_raw`` stacked, the ``NO_WORSE`` ones first;
    ``hard_lo``/``hard_hi`` the actuators' boxes (about dq_prev), which d_ref never leaves."""
    n, m = lbs.shape[1], G.shape[0]
    lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
    for k in range(n_soft_boxes):
        for i in range(n):
            lb[i] = max(lb[i], lbs[k, i])
            ub[i] = min(ub[i], ubs[k, i])
    h = h_raw.copy()
    violated = np.empty(n_soft_rows, np.int64)
    n_violated = 0
    for j in range(n_soft_rows):
        if h_raw[j] < 0.0:
            h[j] = 0.0
            violated[n_violated] = j
            n_violated += 1
    d = np.zeros(n)
    if not with_rate:
        return lb, ub, h, violated[:n_violated], d
    _reachable(dq_prev, lb, ub, G[:n_soft_rows], h[:n_soft_rows], nb, d)
    for i in range(n):  # within what the actuators can do; the NO_WORSE boxes admit it
        d[i] = min(max(d[i], hard_lo[i]), hard_hi[i])
        lb[i] = min(lb[i], d[i])
        ub[i] = max(ub[i], d[i])
    for j in range(m):  # NO_WORSE rows: only where the base's part alone breaks one;
        h[j] = max(h[j], G[j] @ d)  # ADMIT_PREVIOUS rows: widened to admit d_ref
    for k in range(n_soft_boxes, lbs.shape[0]):  # rate boxes, widened to admit d_ref
        for i in range(n):
            lb[i] = min(max(lb[i], lbs[k, i]), d[i])
            ub[i] = max(min(ub[i], ubs[k, i]), d[i])
    return lb, ub, h, violated[:n_violated], d


class _StackedBoxes:
    """A BoundSet's boxes as (names per dq entry, lb, ub) triples, kept as the rows of
    two stacked arrays (a free side +-inf)."""

    __slots__ = ("lbs", "names", "ubs")

    def __init__(self, names: tuple, lbs: np.ndarray, ubs: np.ndarray) -> None:
        self.names, self.lbs, self.ubs = names, lbs, ubs

    def __iter__(self):
        return zip(self.names, self.lbs, self.ubs, strict=True)

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, k: int) -> tuple:
        return self.names[k], self.lbs[k], self.ubs[k]


class BoundAssembler:
    """Assembles a stack's constraints into a :class:`BoundSet` each tick (the arithmetic
    of the module docstring's steps in one compiled call).

    A constraint of a fixed shape computes its box and rows into its own slices of
    stacked buffers (``compute``'s ``out``, made once; each tick copies the buffers out
    once, so a BoundSet never changes afterwards); a ``varying_rows`` one's bounds are
    spliced in at its place in the order (a free side of its box as +-inf). Its arrays
    are copied: a constraint may reuse its buffers."""

    def __init__(self, constraints: list[Constraint], nq: int, n_base: int) -> None:
        self.constraints = list(constraints)
        self.nq, self.n_base = nq, n_base
        soft = [c for c in self.constraints if c.softening != ADMIT_PREVIOUS]
        rate = [c for c in self.constraints if c.softening == ADMIT_PREVIOUS]
        parts = soft + rate  # the NO_WORSE ones first
        self._n_soft, self._with_rate = len(soft), bool(rate)
        self.needs_load_rate = any(c.needs_load_rate for c in self.constraints)
        shapes = {id(c): (bool(n.box), len(n.rows)) for c in parts for n in (c.names(),)}
        self._stack_buffers([shapes[id(c)] for c in parts if not c.varying_rows])
        self._inf, self._neg_inf = np.full(nq, math.inf), np.full(nq, -math.inf)
        # per constraint in order: (constraint, its names, its buffer views or None)
        self._parts: list[tuple] = []
        self._writes: list[tuple] = []  # (compute, out) of the fixed-shape ones
        self._others: list[int] = []  # the indices in _parts of the others
        self._hard: list[tuple] = []  # (lb, ub) views of the actuators' boxes
        kb = kr = 0
        n_soft_boxes = n_soft_rows = 0
        box_names, row_names = [], []
        for k, c in enumerate(parts):
            names = c.names()
            if k == self._n_soft:
                n_soft_boxes, n_soft_rows = kb, kr
            if c.varying_rows:
                self._parts.append((c, names, None))
                self._others.append(k)
                continue
            lb = ub = G = h = None
            has_box, n_rows = shapes[id(c)]
            if has_box:
                lb, ub = self._lbs[kb], self._ubs[kb]
                box_names.append(names.box)
                kb += 1
            if n_rows:
                G, h = self._G[kr : kr + n_rows], self._h[kr : kr + n_rows]
                row_names += names.rows
                kr += n_rows
            self._writes.append((c.compute, Inequalities(lb, ub, G, h)))
            if c.actuator_limit and has_box:
                self._hard.append((lb, ub))
            self._parts.append((c, names, (lb, ub, G, h)))
        if not self._with_rate:
            n_soft_boxes, n_soft_rows = kb, kr
        # the layout when the other constraints give nothing (the fixed-shape ones alone)
        self._fixed_layout = (n_soft_boxes, n_soft_rows, tuple(box_names), tuple(row_names))

    def _actuator_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The intersection of this tick's actuator boxes (``Constraint.actuator_limit``):
        where the command can be within a tick whatever the other bounds ask."""
        if not self._hard:
            return self._neg_inf, self._inf
        lo, hi = self._hard[0]
        if len(self._hard) == 1:
            return lo, hi
        return (np.max([b[0] for b in self._hard], axis=0),
                np.min([b[1] for b in self._hard], axis=0))  # fmt: skip

    def _stack_buffers(self, shapes: list[tuple[bool, int]]) -> None:
        """The stacked boxes and rows the fixed-shape constraints ((has a box, rows) each)
        write into."""
        n_boxes, n_rows, nq = sum(b for b, _ in shapes), sum(n for _, n in shapes), self.nq
        self._lbs, self._ubs = np.full((n_boxes, nq), -math.inf), np.full((n_boxes, nq), math.inf)
        self._G, self._h = np.zeros((n_rows, nq)), np.zeros(n_rows)

    def assemble(self, configuration, dt: float) -> BoundSet:
        """The bounds at ``configuration`` over the control period ``dt`` (s)."""
        for compute, out in self._writes:
            got = compute(configuration, dt, out)
            if got is not out:  # new arrays (a constraint that does not write into out)
                _copy_into(got, out)
        given = [(k, self._parts[k][0].compute(configuration, dt)) for k in self._others]
        given = [(k, i) for k, i in given if _gives(i)]
        if given:
            lbs, ubs, G, h_raw, layout = self._spliced(dict(given))
        else:
            lbs, ubs = self._lbs.copy(), self._ubs.copy()
            G, h_raw, layout = self._G.copy(), self._h.copy(), self._fixed_layout
        n_soft_boxes, n_soft_rows, box_names, row_names = layout
        dq_prev = np.ascontiguousarray(configuration.dq, dtype=float)
        hard_lo, hard_hi = self._actuator_box()
        lb, ub, h, violated, d_ref = _assemble(lbs, ubs, n_soft_boxes, G, h_raw, n_soft_rows,
                                               dq_prev, self.n_base, self._with_rate, hard_lo,
                                               hard_hi)  # fmt: skip
        d = d_ref if self._with_rate else None
        boxes = _StackedBoxes(box_names, lbs, ubs)
        return BoundSet(lb, ub, G, h, h_raw, violated, boxes, row_names, d)

    def _spliced(self, given: dict) -> tuple:
        """(lbs, ubs, G, h_raw, layout) with the other constraints' bounds of this tick
        (``given``: index in the order -> Inequalities) at their places."""
        lbs, ubs, Gs, hs, box_names, row_names = [], [], [], [], [], []
        n_soft_boxes = n_soft_rows = 0
        for k, (_, names, views) in enumerate(self._parts):
            if k == self._n_soft:
                n_soft_boxes, n_soft_rows = len(lbs), sum(h.shape[0] for h in hs)
            if views is not None:
                lb, ub, G, h = views
                own = names.rows
            elif k in given:
                ineq = given[k]
                lb, ub, G, h = ineq.lb, ineq.ub, ineq.G, ineq.h
                if lb is not None or ub is not None:
                    lb = self._neg_inf if lb is None else lb
                    ub = self._inf if ub is None else ub
                if G is not None and not G.shape[0]:
                    G = None
                own = names.rows if ineq.row_names is None else ineq.row_names
            else:
                continue
            if lb is not None:
                lbs.append(lb)
                ubs.append(ub)
                box_names.append(names.box)
            if G is not None:
                Gs.append(G)
                hs.append(h)
                row_names += own
        if not self._with_rate:
            n_soft_boxes, n_soft_rows = len(lbs), sum(h.shape[0] for h in hs)
        none = np.zeros((0, self.nq))
        box = (np.array(lbs), np.array(ubs)) if lbs else (none, none)
        rows = (np.concatenate(Gs), np.concatenate(hs)) if Gs else (none, np.zeros(0))
        layout = (n_soft_boxes, n_soft_rows, tuple(box_names), tuple(row_names))
        return (*box, *rows, layout)


def _copy_into(got: Inequalities, out: Inequalities) -> None:
    for name in ("lb", "ub", "G", "h"):
        buffer = getattr(out, name)
        if buffer is not None:
            buffer[...] = getattr(got, name)


def _gives(ineq) -> bool:
    """Whether a constraint's bounds of a tick have a box or a row."""
    return (ineq.lb is not None or ineq.ub is not None
            or (ineq.G is not None and ineq.G.shape[0] > 0))  # fmt: skip
