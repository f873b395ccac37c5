"""QP backends by name: same answers, errors that name the choices, failures wrapped."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wmm_qp.control import ControllerConfig, make_controller
from wmm_qp.control.feae import FeaeConfig
from wmm_qp.control.qp import QpProblem, available_solvers, make_backend
from wmm_qp.control.qp.proxsuite_dense import ProxsuiteDenseBackend
from wmm_qp.control.stack_spec import parse_stack
from wmm_qp.errors import SolverError, UnknownChoiceError

SOLVERS = available_solvers()


def _random_problem(rng: np.random.Generator, n: int = 10) -> QpProblem:
    M = rng.normal(size=(n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    G = rng.normal(size=(6, n))
    A = rng.normal(size=(2, n))
    x_feas = rng.uniform(-0.5, 0.5, n)
    return QpProblem(
        P=P,
        c=rng.normal(size=n) * 5,
        G=G,
        h=G @ x_feas + rng.uniform(0.0, 0.2, 6),
        A=A,
        b=A @ x_feas,
        lb=np.full(n, -1.0),
        ub=np.full(n, 1.0),
    )


def test_the_installed_backends_include_the_named_ones_and_the_direct_paths():
    for name in ("proxsuite", "osqp", "daqp", "quadprog", "clarabel", "piqp"):
        assert name in SOLVERS
    assert "proxsuite-warm" in SOLVERS and "daqp-hier" in SOLVERS


def test_an_unknown_backend_name_lists_the_installed_ones():
    with pytest.raises(UnknownChoiceError) as err:
        make_backend("gurobi-nope")
    for name in SOLVERS:
        assert name in str(err.value)


def test_every_backend_gives_the_same_solution_on_random_problems():
    rng = np.random.default_rng(7)
    for _ in range(5):
        problem = _random_problem(rng)
        ref = make_backend("proxsuite").solve(problem)
        assert problem.violation(ref) < 1e-7
        for name in SOLVERS:
            x = make_backend(name).solve(problem)
            np.testing.assert_allclose(x, ref, atol=1e-5, err_msg=name)


def test_warm_started_backend_keeps_agreeing_as_the_problem_changes():
    rng = np.random.default_rng(8)
    warm = make_backend("proxsuite-warm")
    base = _random_problem(rng)
    for _ in range(5):
        problem = dataclasses.replace(base, c=base.c + rng.normal(size=base.n))
        np.testing.assert_allclose(
            warm.solve(problem, slot="a"), make_backend("quadprog").solve(problem), atol=1e-5
        )


@pytest.mark.parametrize("name", SOLVERS)
def test_an_infeasible_problem_raises_solver_error(name):
    n = 3
    problem = QpProblem(
        P=np.eye(n), c=np.zeros(n), G=np.eye(n), h=-np.ones(n), lb=np.zeros(n), ub=np.ones(n)
    )
    with pytest.raises(SolverError):
        make_backend(name).solve(problem)


def test_every_backend_gives_the_same_hqp_command_with_bounds_active(robot):
    # a fast reference twist: speed and wheel bounds win, so the hierarchy is non-trivial
    q = robot.q0.copy()
    dx_r = np.array([0.9, -0.6, 0.7, 0.5, 0.0, -0.8])
    outs = {}
    # daqp-hier is left out: daqp weighs each row of a level by 1 / ||row|| (its
    # normalised soft rows; qp/daqp_hierarchical.py), so its level-1 residual is worse
    # than the sequential QPs' when the level cannot be met (1.056 vs 1.016 here)
    # The load envelope is off: q0 breaks its rows (held at 0), and with every arm joint
    # at its acceleration box the first level's optimum is a degenerate vertex on which
    # qpsolvers' proxsuite reports no solution (the others agree; RELIABILITY.md)
    no_envelope = parse_stack({"load_envelope": {"enabled": False}}, "<test>")
    for name in (s for s in SOLVERS if s != "daqp-hier"):
        cfg = ControllerConfig(kind="hqp", solver=name)
        ctrl = make_controller(cfg, FeaeConfig(), robot, 0.01, stack=no_envelope)
        out = ctrl.step(q, dx_r, np.zeros(3))
        assert out.status == "primary_stuck", name
        outs[name] = out.dq
    for name, dq in outs.items():
        np.testing.assert_allclose(dq, outs["proxsuite"], atol=1e-5, err_msg=name)


def test_proxsuite_warm_stops_at_its_iteration_caps_and_retries_cold_before_raising():
    rng = np.random.default_rng(9)
    problem = _random_problem(rng)
    capped = ProxsuiteDenseBackend(max_iter=1, max_iter_in=1)
    with pytest.raises(SolverError, match="MAX_ITER"):
        capped.solve(problem, slot="a")
    assert capped.cold_retries == 1
    x = ProxsuiteDenseBackend().solve(problem, slot="a")  # the default caps are enough
    np.testing.assert_allclose(x, make_backend("quadprog").solve(problem), atol=1e-5)
