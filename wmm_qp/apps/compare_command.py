"""``wmm-qp compare``: a task with several controllers / solvers, side by side."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from wmm_qp.apps.run_command import (
    LOGS_DIR,
    live_target,
    load_task_with_overrides,
    pacing,
    run_options,
    run_outcome,
    run_with_progress,
)
from wmm_qp.apps.session import EXIT_INTERRUPTED, EXIT_OK, first_code, last_lines, say
from wmm_qp.apps.terminal import markup
from wmm_qp.errors import WmmError
from wmm_qp.records.metrics import METRIC_KEYS

# every metric but the run's identity, in METRIC_KEYS' order
COMPARE_KEYS = tuple(
    k for k in METRIC_KEYS if k not in ("task", "controller", "solver", "duration_s")
)


def _compare_plan(args: argparse.Namespace, base) -> list[tuple[str, object]]:
    """(label, task) of every run of a compare, all validated before the first runs."""
    from wmm_qp.control.config import CONTROLLERS
    from wmm_qp.errors import UnknownChoiceError
    from wmm_qp.records.memory import check_log_fits
    from wmm_qp.runtime.task_check import check_task

    controllers = [c.strip() for c in args.controllers.split(",")]
    solvers = [s.strip() for s in args.solvers.split(",")] if args.solvers is not None else [None]
    if not any(controllers) or not all(controllers):
        raise WmmError(f"--controllers needs comma-separated names from {', '.join(CONTROLLERS)},"
                       f" got {args.controllers!r}")  # fmt: skip
    if solvers != [None] and not all(solvers):
        raise WmmError(f"--solvers needs comma-separated backend names, got {args.solvers!r}")
    for c in controllers:
        if c not in CONTROLLERS:
            raise UnknownChoiceError("controller", c, CONTROLLERS)
    plan = []
    for controller in dict.fromkeys(controllers):
        for solver in dict.fromkeys(solvers) if controller != "pinv" else [None]:
            overrides = {"kind": controller} | ({"solver": solver} if solver else {})
            task = check_task(base.with_overrides(controller=overrides))  # the solver
            label = controller + (f"/{task.controller.solver}" if controller != "pinv" else "")
            plan.append((label, task))
    check_log_fits(base.n_ticks, f"duration_s {base.duration_s:g} / control_dt_s"
                   f" {base.control_dt_s:g}")  # fmt: skip
    return plan


def _compare_folder(args: argparse.Namespace, base, labels: list[str]) -> Path | None:
    """The compare's folder, checked (``--out``) or made anew (the default)."""
    from wmm_qp.records.output import check_folder, check_output, make_folder, safe_stem
    from wmm_qp.runtime.run import run_inputs

    if args.no_rrd:
        return None
    if args.out is None:
        check_folder(LOGS_DIR)
        stamp = time.strftime("%Y%m%d-%H%M%S")
        return make_folder(LOGS_DIR / f"compare_{safe_stem(base.name, 'task')}_{stamp}")
    for label in labels:
        check_output(Path(args.out) / f"{label.replace('/', '_')}.rrd",
                     overwrite=args.overwrite, protected=run_inputs(base))  # fmt: skip
    return Path(args.out)


def cmd_compare(args: argparse.Namespace) -> int:
    """``wmm-qp compare``: every (controller, solver) of the plan run in turn, then the
    metrics side by side."""
    base = load_task_with_overrides(args)
    plan = _compare_plan(args, base)
    live, hooks = live_target(args), pacing(args, base)
    out_dir = _compare_folder(args, base, [label for label, _ in plan])

    def rrd_of(label: str) -> Path | None:
        return None if out_dir is None else out_dir / f"{label.replace('/', '_')}.rrd"

    runs, code = [], EXIT_OK
    late = last_lines()  # a signal between two runs stops before the next
    for label, task in plan:
        if late.signum is not None:
            code = EXIT_INTERRUPTED
            break
        try:
            result = run_with_progress(task, rrd_of(label), f"{base.name} {label}", args.quiet,
                                        overwrite=args.overwrite, live=live,
                                        tick_hooks=hooks)  # fmt: skip
        except KeyboardInterrupt:  # a second signal between two runs
            code = EXIT_INTERRUPTED
            break
        runs.append((label, result))
        code = first_code(code, run_outcome("compare", result, label))
        if result.interrupted:
            break
    return _compare_table(args, base, plan, runs, code)


def _compare_table(args: argparse.Namespace, base, plan: list, runs: list, code: int) -> int:
    if len(runs) < len(plan):
        say(f"compare interrupted: {len(runs)} of {len(plan)} runs")
    if args.json:
        print(json.dumps({label: r.metrics | {"rrd": str(r.rrd_path) if r.rrd_path else None}
                          for label, r in runs}))  # fmt: skip
        return code
    from rich.console import Console
    from rich.table import Table

    from wmm_qp.records.metric_text import value_text

    partial = f" (partial: {len(runs)} of {len(plan)} runs)" if len(runs) < len(plan) else ""
    table = Table(title=markup(f"{base.name}: side by side{partial}"), header_style="bold")
    table.add_column("metric")
    for label, _ in runs:
        table.add_column(markup(label), justify="right")
    for key in COMPARE_KEYS:
        table.add_row(key, *[markup(value_text(key, r.metrics)) for _, r in runs])
    Console().print(table)
    return code


def add_compare_args(p: argparse.ArgumentParser) -> None:
    """Arguments of ``wmm-qp compare``."""
    p.add_argument("task", help="task file (TOML)")
    p.add_argument("--controllers", default="pinv,hqp", help="comma-separated, e.g. pinv,hqp,wqp")
    p.add_argument("--solvers", help="comma-separated QP backends for the QP controllers")
    p.add_argument("--out", help="folder for the recordings (default: a new"
                   " logs/compare_<task>_<time>)")  # fmt: skip
    run_options(p, "print {run label: metrics} as JSON")
