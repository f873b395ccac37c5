"""``wmm-qp bench``: its arguments and its command."""

from __future__ import annotations

from typing import Any

import numpy as np

from wmm_qp_tools.bench.workload import DEFAULT_TASK


def add_bench_args(p) -> None:
    """Arguments of ``wmm-qp bench`` (argparse)."""
    a = p.add_argument
    a("--ticks", type=int, default=2000, help="warm timed ticks per candidate")
    a("--json", action="store_true", help="print the result as one JSON object")
    a(
        "--long-ticks",
        type=int,
        default=10000,
        help="consecutive hqp ticks to count those over 1 ms (the target asks 100000)",
    )
    a("--long-solver", help="backend of the long run (default: fastest hqp)")
    a(
        "--rtf-seconds",
        type=float,
        default=6.0,
        help="simulated seconds per real-time-factor run (0: skip)",
    )
    a("--rtf-repeats", type=int, default=2, help="runs per recording setting")
    a("--rtf-solver", help="also the real-time factor with the task's controller on this backend")
    a(
        "--replay-s",
        type=float,
        default=1.0,
        help="seconds of recorded closed loop per scenario (the replayed workload)",
    )
    a(
        "--budget-s",
        type=float,
        default=20.0,
        help="timed seconds after which a slow candidate stops",
    )
    a("--seed", type=int, default=0, help="seed of the round orders")
    a("--task", default=str(DEFAULT_TASK), help="task file of the workload and the RTF runs")
    a("--solvers", help="comma-separated backends (default: every installed one)")
    a(
        "--peer-env",
        help="PlaCo's environment (created if missing: python -m venv, pip install placo and"
        " mink): PlaCo and mink timed there, alternating with this process",
    )
    a("--peer-python", default="python3.11", help="the interpreter that creates --peer-env")
    a("--quiet", action="store_true", help="no progress on stderr")


def _check_solvers(names: list[str]) -> None:
    from wmm_qp.control.qp import available_solvers
    from wmm_qp.errors import UnknownChoiceError

    for s in names:
        if s not in available_solvers():
            raise UnknownChoiceError("QP solver", s, available_solvers())


def cmd_bench(args) -> int:
    """``wmm-qp bench``: run, print the table (or JSON)."""
    import json
    import sys

    from wmm_qp.errors import WmmError
    from wmm_qp_tools.bench.report import format_table
    from wmm_qp_tools.bench.run import run_bench

    if args.ticks < 1 or args.long_ticks < 0 or args.rtf_repeats < 1:
        raise WmmError("--ticks and --rtf-repeats must be >= 1, --long-ticks >= 0")
    for name, most in (("ticks", 10**6), ("long_ticks", 10**7), ("rtf_repeats", 100)):
        if getattr(args, name) > most:  # bounded before any work: hours at most
            raise WmmError(f"--{name.replace('_', '-')} must be at most {most:,},"
                           f" got {getattr(args, name):,}")  # fmt: skip
    for name, most in (("rtf_seconds", 3600.0), ("replay_s", 600.0), ("budget_s", 3600.0)):
        v = getattr(args, name)
        if not (np.isfinite(v) and 0 <= v <= most) or (name != "rtf_seconds" and v <= 0):
            raise WmmError(f"--{name.replace('_', '-')} must be a positive number of at most"
                           f" {most:g} s, got {v}")  # fmt: skip
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()] if args.solvers else None
    _check_solvers((solvers or []) + ([args.rtf_solver] if args.rtf_solver else []))

    def progress(msg: str) -> None:
        if not args.quiet:
            print(f"bench: {msg}", file=sys.stderr, flush=True)

    result = run_bench(
        ticks=args.ticks,
        long_ticks_n=args.long_ticks,
        rtf_seconds=args.rtf_seconds,
        rtf_repeats=args.rtf_repeats,
        replay_s=args.replay_s,
        seed=args.seed,
        budget_s=args.budget_s,
        task_path=args.task,
        solvers=solvers,
        long_solver=args.long_solver,
        progress=progress,
        rtf_solver=args.rtf_solver,
        peer_env=args.peer_env,
        peer_python=args.peer_python,
    )
    if args.json:
        print(json.dumps(result, default=_json_default))
    else:
        print(format_table(result))
    return 0


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")
