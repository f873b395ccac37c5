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


SEQUENTIAL = [s for s in available_solvers() if s != "daqp-hier"]


@pytest.mark.parametrize("solver", SEQUENTIAL)
def test_a_level_with_unequal_row_norms_is_met_in_plain_least_squares(solver):
    # min (x - 3)^2 + 100 (x + y)^2 with y >= 0: x = 3/101, y = 0
    hard = HardConstraints(lb=np.array([-10.0, 0.0]), ub=np.full(2, 10.0))
    levels = [
        LeastSquaresLevel(np.array([[1.0, 0.0], [10.0, 10.0]]), np.array([3.0, 0.0])),
        LeastSquaresLevel(np.eye(2), np.array([0.0, 5.0])),
    ]
    x = make_backend(solver).solve_hierarchy(levels, hard, 1e-10)[-1]
    np.testing.assert_allclose(x, [3.0 / 101.0, 0.0], atol=1e-5)


def test_daqp_hier_weighs_each_row_of_a_level_by_its_inverse_norm():
    # daqp's behaviour (normalised soft rows): min (x - 3)^2 + (100 / 200) (x + y)^2,
    # y >= 0, gives x = 2 instead of the plain least squares' 3/101
    hard = HardConstraints(lb=np.array([-10.0, 0.0]), ub=np.full(2, 10.0))
    levels = [LeastSquaresLevel(np.array([[1.0, 0.0], [10.0, 10.0]]), np.array([3.0, 0.0]))]
    x = make_backend("daqp-hier").solve_hierarchy(levels, hard, 1e-10)[-1]
    np.testing.assert_allclose(x, [2.0, 0.0], atol=1e-5)
