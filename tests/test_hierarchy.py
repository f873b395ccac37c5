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
