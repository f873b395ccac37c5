"""Lexicographic least squares on every backend: answers known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from wmm_qp.control.qp import HardConstraints, LeastSquaresLevel, available_solvers, make_backend

BOX10 = HardConstraints(lb=np.full(2, -10.0), ub=np.full(2, 10.0))


@pytest.mark.parametrize("solver", available_solvers())
def test_tiny_hierarchy_keeps_level1_and_then_meets_level2(solver):
    levels = [
        LeastSquaresLevel(np.array([[1.0, 0.0]]), np.array([1.0])),
        LeastSquaresLevel(np.eye(2), np.array([2.0, 3.0])),
    ]
    x = make_backend(solver).solve_hierarchy(levels, BOX10, 1e-10)[-1]
    np.testing.assert_allclose(x, [1.0, 3.0], atol=1e-5)


@pytest.mark.parametrize("solver", available_solvers())
def test_a_bound_wins_over_both_levels(solver):
    hard = HardConstraints(lb=np.full(2, -10.0), ub=np.array([10.0, 2.5]))
    levels = [
        LeastSquaresLevel(np.array([[1.0, 0.0]]), np.array([1.0])),
        LeastSquaresLevel(np.eye(2), np.array([2.0, 3.0])),
    ]
    x = make_backend(solver).solve_hierarchy(levels, hard, 1e-10)[-1]
    np.testing.assert_allclose(x, [1.0, 2.5], atol=1e-5)


@pytest.mark.parametrize("solver", available_solvers())
def test_level2_moves_only_inside_level1s_solution_set(solver):
    # level 1: x + y = 1 (a line); level 2: closest point of that line to (2, 3) = (0, 1)
    G = np.array([[1.0, 1.0], [-1.0, -1.0]])
    hard = HardConstraints(G=G, h=np.array([5.0, 5.0]), lb=np.full(2, -10.0), ub=np.full(2, 10.0))
    levels = [
        LeastSquaresLevel(np.array([[1.0, 1.0]]), np.array([1.0])),
        LeastSquaresLevel(np.eye(2), np.array([2.0, 3.0])),
    ]
    x = make_backend(solver).solve_hierarchy(levels, hard, 1e-10)[-1]
    np.testing.assert_allclose(x, [0.0, 1.0], atol=1e-5)


@pytest.mark.parametrize("solver", available_solvers())
def test_unreachable_level1_is_met_in_least_squares_then_level2_uses_the_rest(solver):
    # level 1 wants x = 20 but |x| <= 10: x = 10; level 2 then sets y = 3
    levels = [
        LeastSquaresLevel(np.array([[1.0, 0.0]]), np.array([20.0])),
        LeastSquaresLevel(np.eye(2), np.array([0.0, 3.0])),
    ]
    x = make_backend(solver).solve_hierarchy(levels, BOX10, 1e-10)[-1]
    np.testing.assert_allclose(x, [10.0, 3.0], atol=1e-5)


@pytest.mark.parametrize("solver", available_solvers())
def test_a_level_with_unequal_row_norms_is_met_in_plain_least_squares(solver):
    # min (x - 3)^2 + 100 (x + y)^2 with y >= 0: x = 3/101, y = 0 (daqp normalises its
    # rows: without the equal-norm rotation of its levels it would give x = 2)
    hard = HardConstraints(lb=np.array([-10.0, 0.0]), ub=np.full(2, 10.0))
    levels = [
        LeastSquaresLevel(np.array([[1.0, 0.0], [10.0, 10.0]]), np.array([3.0, 0.0])),
        LeastSquaresLevel(np.eye(2), np.array([0.0, 5.0])),
    ]
    x = make_backend(solver).solve_hierarchy(levels, hard, 1e-10)[-1]
    np.testing.assert_allclose(x, [3.0 / 101.0, 0.0], atol=1e-5)


# A strict three-level problem in R^3 with a known lexicographic optimum, each level only
# partly reachable: box |x_i| <= 1, x_1 + x_2 + x_3 <= 1.5.
# 1: x_1 = 2 (unreachable: x_1 = 1);  2: x_2 = 2 and 3 x_2 = 0 in least squares (rows of
# unequal norms: x_2 = 0.2; a row-normalised fit would give 1);  3: x_3 = 1 (the sum row
# leaves x_3 = 1.5 - 1 - 0.2 = 0.3).
THREE = (
    [
        LeastSquaresLevel(np.array([[1.0, 0.0, 0.0]]), np.array([2.0])),
        LeastSquaresLevel(np.array([[0.0, 1.0, 0.0], [0.0, 3.0, 0.0]]), np.array([2.0, 0.0])),
        LeastSquaresLevel(np.array([[0.0, 0.0, 1.0]]), np.array([1.0])),
    ],
    HardConstraints(np.array([[1.0, 1.0, 1.0]]), np.array([1.5]), -np.ones(3), np.ones(3)),
    [1.0, 0.2, 0.3],
)
# A four-level one in R^4 where each level moves in what the ones above leave free:
# 1: x_1 + x_2 = 1;  2: x_1 - x_2 = 3 (x_1 = 2, x_2 = -1 but x_1 <= 1.5: x_1 = 1.5,
# x_2 = -0.5);  3: x_3 = 5 (|x_3| <= 2: 2);  4: x_3 + x_4 = 0 (x_4 = -2).
FOUR = (
    [
        LeastSquaresLevel(np.array([[1.0, 1.0, 0.0, 0.0]]), np.array([1.0])),
        LeastSquaresLevel(np.array([[1.0, -1.0, 0.0, 0.0]]), np.array([3.0])),
        LeastSquaresLevel(np.array([[0.0, 0.0, 1.0, 0.0]]), np.array([5.0])),
        LeastSquaresLevel(np.array([[0.0, 0.0, 1.0, 1.0], [0.0, 0.0, 2.0, 2.0]]), np.zeros(2)),
    ],
    HardConstraints(None, None, np.array([-5.0, -5.0, -2.0, -5.0]), np.array([1.5, 5, 2, 5])),
    [1.5, -0.5, 2.0, -2.0],
)


@pytest.mark.parametrize("solver", available_solvers())
@pytest.mark.parametrize("case", [THREE, FOUR], ids=["three_levels", "four_levels"])
def test_a_strict_stack_of_levels_reaches_its_known_lexicographic_optimum(solver, case):
    levels, hard, optimum = case
    solutions = make_backend(solver).solve_hierarchy(levels, hard, 1e-10)
    np.testing.assert_allclose(solutions[-1], optimum, atol=2e-5)


def test_an_unmet_middle_level_is_not_traded_for_a_well_conditioned_last_one():
    # three levels, the middle one out of reach within the box and rows, the last one a
    # well-conditioned diagonal (as FEAE's): daqp-hier must keep the middle level at its
    # optimum (here that of the sequential formulation, daqp-direct), not trade it
    rng = np.random.default_rng(0)
    hier, sequential = make_backend("daqp-hier"), make_backend("daqp-direct")
    n, worst, unmet = 10, 0.0, 0
    for _ in range(100):
        A1, b1 = rng.normal(size=(4, n)), 0.1 * rng.normal(size=4)
        A2, b2 = rng.normal(size=(4, n)), 3.0 * rng.normal(size=4)
        A3, b3 = np.diag(rng.uniform(0.5, 2.0, n)), rng.normal(size=n)
        levels = [LeastSquaresLevel(A1, b1), LeastSquaresLevel(A2, b2), LeastSquaresLevel(A3, b3)]
        hard = HardConstraints(rng.normal(size=(6, n)), rng.uniform(0.2, 1.0, 6),
                               np.full(n, -0.5), np.full(n, 0.5))  # fmt: skip
        x = hier.solve_hierarchy(levels, hard, 1e-10)[-1]
        x_ref = sequential.solve_hierarchy(levels, hard, 1e-10)[-1]
        f2, f2_ref = np.sum((A2 @ x - b2) ** 2), np.sum((A2 @ x_ref - b2) ** 2)
        unmet += f2_ref > 1e-3
        worst = max(worst, (f2 - f2_ref) / max(f2_ref, 1e-9))
    assert unmet > 90  # out of reach indeed
    assert worst < 1e-5


def _reference_levels(levels, bounds):
    """The tick's first two levels solved as they are posed, by an interior-point
    solver through qpsolvers (clarabel, else piqp; singular Hessians are no trouble to
    them):
    (the first level's least residual, the second level's least objective keeping it)."""
    import qpsolvers

    def solve(P, c, G_more=None, h_more=None):
        G, h = bounds.G, bounds.h
        if G_more is not None:
            G, h = np.vstack([G, G_more]), np.concatenate([h, h_more])
        args = (P, c, G, h, None, None, bounds.lb, bounds.ub)
        tight = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}
        x = qpsolvers.solve_qp(*args, solver="clarabel", **tight)
        x = qpsolvers.solve_qp(*args, solver="clarabel") if x is None else x
        x = qpsolvers.solve_qp(*args, solver="piqp") if x is None else x  # the next one
        assert x is not None
        return x

    A1, b1 = levels[0].A, levels[0].b
    x1 = solve(A1.T @ A1, -(A1.T @ b1))
    r1 = float(np.linalg.norm(A1 @ x1 - b1))
    A2, b2 = levels[1].A, levels[1].b
    # the first level kept to 1e-7 per row (equality rows, dependent at a singularity,
    # are what an interior-point solver chokes on)
    kept = A1 @ x1
    x2 = solve(A2.T @ A2, -(A2.T @ b2), np.vstack([A1, -A1]),
               np.concatenate([kept + 1e-7, 1e-7 - kept]))  # fmt: skip
    return r1, float(np.sum((A2 @ x2 - b2) ** 2))


def test_the_default_backend_solves_every_random_feasible_tick_at_an_independent_optimum(robot):
    """Random ticks from rest (dq = 0 is inside every bound, so each has a feasible
    point): joints within their limits, up to 40 N in any direction, a twist of up to
    0.1 m/s and rad/s per axis. The default backend solves every one (no fallback:
    proxsuite through qpsolvers fell back on 20 of 500, daqp-hier on 44), its first
    level's residual is the reference's, and where the first level is met so is the
    second level's objective (to 1e-4: the reference keeps the first level to 1e-7 per
    row, which leaves the second a little more room; proxsuite's was off by up to 5e-2,
    piqp's by 0.9); a
    tick is primary_stuck exactly where the reference's residual is past stuck_tol."""
    from wmm_qp.control.qp import DEFAULT_SOLVER
    from wmm_qp.testing import command_at, make, random_configuration

    ctrl = make("hqp", robot=robot, solver=DEFAULT_SOLVER, feae={"enabled": True, "k_N": 5.0},
                stack={"feae": {"arm_velocity_weight": 100.0}})  # fmt: skip
    rng = np.random.default_rng(1)
    statuses = set()
    for _ in range(200):
        q = random_configuration(robot, rng)
        direction = rng.normal(size=3)
        f = rng.uniform(0.0, 40.0) * direction / np.linalg.norm(direction)
        out = command_at(ctrl, q, rng.uniform(-0.1, 0.1, size=6), f)
        assert not out.qp_failed and out.status != "fallback"
        statuses.add(out.status)
        levels, _ = ctrl.stack.level_rows(ctrl.configuration)
        r1_ref, f2_ref = _reference_levels(levels, out.bounds)
        assert out.primary_residual == pytest.approx(r1_ref, abs=1e-6)
        assert (out.status == "primary_stuck") == (r1_ref > ctrl.cfg.stuck_tol + 1e-6)
        if out.status == "ok":
            # (on a stuck tick the second level's room is a sliver of a face of the
            # bounds, which moves with the last digits of the first level's optimum)
            f2 = float(np.sum((levels[1].A @ out.dq - levels[1].b) ** 2))
            assert f2 == pytest.approx(f2_ref, rel=1e-4, abs=1e-6)
    assert {"ok", "primary_stuck"} <= statuses  # both kinds of tick were met
