"""The `wmm-qp` command line. Each subcommand is a small function.

Exit codes (README, "Commands"): 0 done; 1 the simulated robot diverged (the run stopped
there); 2 bad input or a refused output path, before anything ran; 3 a file could not be
written completely (full disk, I/O error) although the command ran: what it computed is
printed; 4 runs of a campaign raised an error (named on stderr, kept in the rows file);
5 the run went to its end, but a safety stop held the robot (the metrics'
``safety_stops``); 130 interrupted (Ctrl-C, SIGTERM, SIGHUP): what ran is kept; 141 stdout
was closed (``| head``). Several at once: the first of 130, 3, 4, 1, 5. A signal after a
run's last tick does not cut its last lines (the recording closed, the metrics printed):
the exit code is the run's own, and a second signal ends the command at once (130).
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import sys
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from wmm_qp.apps.terminal import markup, plain, progress_columns, segment_lines, summary_table
from wmm_qp.errors import WmmError, one_line
from wmm_qp.records.metrics import METRIC_KEYS
from wmm_qp.signals import CommandSignals, StopRequest

EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT, EXIT_WRITE_FAILED, EXIT_RUNS_FAILED = 0, 1, 2, 3, 4
EXIT_SAFETY_STOP = 5
EXIT_INTERRUPTED, EXIT_PIPE_CLOSED = 130, 141
LOGS_DIR = Path("logs")


def _cmd_kinematics(args: argparse.Namespace) -> int:
    from wmm_qp.robot import load_robot

    robot = load_robot(args.robot)
    q = robot.q0 if args.q is None else np.asarray(args.q, dtype=float)
    if q.shape != (robot.nq,):
        raise WmmError(f"--q needs {robot.nq} numbers, got {q.size}")
    p, R = robot.fk(q)
    out = {
        "q": q.tolist(),
        "ee_position_world_m": p.tolist(),
        "ee_rotation_world": R.tolist(),
        "gravity_arm_nm": robot.gravity(q[3:]).tolist(),
        "handle_mass_kg": robot.handle_mass_kg(),
        "J_u_rank": int(np.linalg.matrix_rank(robot.wheel_jacobian(q))),
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"robot          {robot.params.path}")
        print(f"q              {np.array2string(q, precision=4)}")
        print(f"ee position    {np.array2string(p, precision=4)} m (world)")
        print(f"gravity (arm)  {np.array2string(robot.gravity(q[3:]), precision=2)} Nm")
        print(f"handle mass    {out['handle_mass_kg']:.3f} kg")
        print(f"rank J_u       {out['J_u_rank']} (6 x 11)")
    return EXIT_OK


def _default_rrd(task) -> Path:
    """``logs/<task>_<controller>_<solver>_<time>.rrd``; created with ``unique`` (the next
    free ``-2``, ``-3`` ... when a run started in the same second took it)."""
    from wmm_qp.records.output import safe_stem

    stamp = time.strftime("%Y%m%d-%H%M%S")
    who = "hold" if task.mode == "hold" else task.controller.kind
    if task.mode != "hold" and task.controller.kind != "pinv":
        who += f"_{task.controller.solver}"
    return LOGS_DIR / f"{safe_stem(task.name, 'task')}_{safe_stem(who)}_{stamp}.rrd"


def rrd_target(args: argparse.Namespace, task) -> tuple[Path | None, bool]:
    """(recording path, unique name) of a run, checked before anything runs."""
    from wmm_qp.records.output import check_folder, check_output
    from wmm_qp.runtime.run import run_inputs

    if args.no_rrd:
        return None, False
    if args.rrd is not None:
        path = check_output(args.rrd, overwrite=args.overwrite, protected=run_inputs(task))
        return path, False
    check_folder(LOGS_DIR)
    return _default_rrd(task), True


def _setting(item: str) -> tuple[str, str, object]:
    """(section, key, value) of a ``--set SECTION.KEY=VALUE`` (the value in TOML syntax);
    section "" for a top-level key (``--set control_dt_s=0.002``)."""
    from wmm_qp import tomlfile
    from wmm_qp.task import SECTIONS, TOP_LEVEL

    name, sep, text = item.partition("=")
    section, dot, key = name.strip().partition(".")
    if sep and not dot and section in TOP_LEVEL:
        section, key = "", section
    elif not sep or not dot or not key:
        raise WmmError(
            f"--set {item!r}: expected SECTION.KEY=VALUE or KEY=VALUE, e.g."
            f" support.enabled=false or duration_s=5; top-level keys: {', '.join(TOP_LEVEL)}"
        )
    elif section not in SECTIONS:
        valid = ", ".join(SECTIONS)
        raise WmmError(f"--set {item!r}: unknown section {section!r}; valid: {valid}")
    try:
        value = tomlfile.loads(f"v = {text.strip()}")["v"]
    except tomlfile.TOMLDecodeError as exc:
        if "nested deeper" in str(exc):
            raise WmmError(f"--set {name.strip()}: the value is {str(exc)[3:]}") from exc
        value = text.strip()  # a bare word: a string
    return section, key.strip(), value


def load_task_with_overrides(args: argparse.Namespace):
    """The task file with the command line's options, checked as a run checks it."""
    from wmm_qp.runtime.task_check import check_task
    from wmm_qp.task import load_task

    controller: dict = {}
    if getattr(args, "controller", None) is not None:
        controller["kind"] = args.controller
    if getattr(args, "solver", None) is not None:
        controller["solver"] = args.solver
    overrides: dict = {}
    for item in getattr(args, "set", None) or ():
        section, key, value = _setting(item)
        overrides.setdefault(section, {})[key] = value
    task = load_task(args.task, top_level=overrides.pop("", None))
    if controller:
        overrides["controller"] = {**overrides.get("controller", {}), **controller}
    if getattr(args, "duration", None) is not None:
        if not np.isfinite(args.duration) or args.duration <= 0:
            raise WmmError(f"--duration must be a positive number of seconds, got {args.duration}")
        overrides["duration_s"] = float(args.duration)
    return check_task(task.with_overrides(**overrides) if overrides else task)


def _progress_bar(description: str, quiet: bool):
    """A rich progress bar on stderr; ``None`` when quiet or not a terminal."""
    if quiet:
        return None, None
    from rich.progress import Progress

    bar = Progress(*progress_columns(), console=_stderr_console(), transient=True)
    job = bar.add_task(markup(description), total=1, sim=0.0)
    return bar, job


def _run_with_progress(task, rrd: Path | None, description: str, quiet: bool, **rrd_options):
    """run_task with a progress bar on stderr (none when quiet); ``rrd_options``:
    run_task's ``overwrite``, ``unique``, ``live`` and ``tick_hooks``."""
    from wmm_qp.apps.safety_lines import SafetyStopLines
    from wmm_qp.runtime.run import run_task

    bar, job = _progress_bar(description, quiet)
    # a safety stop's line above the bar (through its console), or on stderr without one
    lines = SafetyStopLines(
        say if bar is None else lambda s: bar.console.print(markup(s), soft_wrap=True)
    )
    rrd_options["tick_hooks"] = (*rrd_options.get("tick_hooks", ()), lines)

    def progress(i: int, n: int) -> None:
        if bar is not None and (i % 50 == 0 or i == n):
            bar.update(job, completed=i / n, sim=i * task.control_dt_s)

    if bar is not None:
        bar.start()
    try:
        return run_task(task, rrd_path=rrd, progress=progress, **rrd_options)
    finally:
        if bar is not None:
            bar.stop()


def _stderr_console():
    from rich.console import Console

    return Console(stderr=True)


def say(line: str) -> None:
    """One line on stderr, without escape sequences or control characters; nothing where
    stderr is gone (a closed terminal)."""
    try:
        print(plain(line), file=sys.stderr, flush=True)
    except (OSError, ValueError, AttributeError):
        _silence(sys.stderr)


def _cmd_run(args: argparse.Namespace) -> int:
    task = load_task_with_overrides(args)
    rrd, unique = rrd_target(args, task)
    if getattr(args, "check", False):  # validated: nothing more to do
        return EXIT_OK
    live, hooks = live_target(args), _pacing(args, task)
    last_lines()
    result = _run_with_progress(task, rrd, task.name, args.quiet, overwrite=args.overwrite,
                                unique=unique, live=live, tick_hooks=hooks)  # fmt: skip
    print_metrics(args, task, result.metrics)
    return run_outcome("run", result)


def print_metrics(args: argparse.Namespace, task, metrics: dict) -> None:
    """A run's metrics: one JSON object (--json) or the summary table and the segments."""
    if args.json:
        print(json.dumps(metrics))
        return
    from rich.console import Console

    Console().print(summary_table(metrics, f"{task.name} ({metrics['controller']})"))
    for line in segment_lines(metrics.get("segments", [])):
        print(plain(line))  # whole lines: never wrapped mid-value off a terminal


def run_outcome(command: str, result, label: str = "") -> int:
    """The stderr lines after a run (its recording, how it ended) and its exit code."""
    import shlex

    what = f"run {label}" if label else "run"
    if result.rrd_path is not None:
        say(f"recording{' ' + label if label else ''}: {result.rrd_path}"
             f"  (open with: rerun {shlex.quote(str(result.rrd_path))})")  # fmt: skip
    if result.recording_error is not None:
        say(f"wmm-qp {command}: error: {result.rrd_path}: {result.recording_error}; the"
             f" metrics of the whole {what} are printed")  # fmt: skip
    overload = result.metrics.get("overload_ratio")
    if overload is not None:
        say(f"{what}: an overload experiment (allow_overload = true): its forces reach"
            f" {overload:.3g} times the arm's rated support load")  # fmt: skip
    codes = []
    if result.interrupted:
        if result.log.n == 0:
            say(f"{what} interrupted before its first tick: nothing recorded")
        else:
            say(f"{what} interrupted: the recording and metrics hold what ran")
        codes.append(EXIT_INTERRUPTED)
    if result.recording_error is not None:
        codes.append(EXIT_WRITE_FAILED)
    diverged = result.metrics.get("plant_diverged_s")
    if diverged is not None:
        cause = result.log.meta.get("plant_diverged_cause") or "the commands drove it unstable"
        say(f"{what} stopped: the simulated robot diverged at t = {diverged:.3f} s ({cause});"
             " the recording and metrics hold what ran")  # fmt: skip
        codes.append(EXIT_FAIL)
    stops = result.metrics.get("safety_stops")
    if stops:
        first = stops[0]
        say(f"{what} ended after {len(stops)} safety stop{'s' * (len(stops) > 1)} (the first"
            f" at t = {first['t_s']:.3f} s: {first.get('cause') or 'the estimate check'});"
            " the metrics' safety_stops has each")  # fmt: skip
        codes.append(EXIT_SAFETY_STOP)
    return codes[0] if codes else EXIT_OK


def _run_options(p: argparse.ArgumentParser, json_help: str) -> None:
    """The options run and compare share."""
    p.add_argument("--duration", type=float, help="override the task's duration (s)")
    p.add_argument(
        "--set",
        action="append",
        metavar="[SECTION.]KEY=VALUE",
        help="override one option of the task file, e.g. --set support.enabled=false"
        " --set controller.base_yaw_weight=1e4 --set control_dt_s=0.002 (repeatable; the"
        " value in TOML syntax, checked as the file's)",
    )
    p.add_argument("--no-rrd", action="store_true", help="do not record")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing recording (or a link, not its target)")  # fmt: skip
    p.add_argument("--json", action="store_true", help=json_help)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _live_options(p)


def _live_options(p: argparse.ArgumentParser) -> None:
    """Streaming the recording while it is written (alongside the file) and pacing."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--spawn", action="store_true", help="start a rerun viewer and stream to it")
    g.add_argument(
        "--connect",
        metavar="URL",
        help="stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy",
    )
    g.add_argument(
        "--serve-web",
        action="store_true",
        help="serve a web viewer on 127.0.0.1 (gRPC --port, web --web-port)",
    )
    p.add_argument("--port", type=int, default=9876, help="gRPC port of --spawn / --serve-web")
    p.add_argument("--web-port", type=int, default=9090, help="HTTP port of --serve-web")
    p.add_argument("--realtime", nargs="?", type=float, const=1.0, metavar="SPEED",
                   help="pace the run at wall-clock speed (times SPEED)")  # fmt: skip


def live_target(args: argparse.Namespace):
    """The LiveStream of --spawn / --connect / --serve-web, or None."""
    from wmm_qp.records.live_stream import LiveStream

    mode = ("spawn" if getattr(args, "spawn", False) else "connect" if getattr(args, "connect",
            None) else "serve" if getattr(args, "serve_web", False) else None)  # fmt: skip
    if mode is None:
        return None
    if args.no_rrd:
        raise WmmError("--spawn / --connect / --serve-web stream the recording: drop --no-rrd")
    # the web viewer's URL is printed once its servers listen (the recorder opens them)
    return LiveStream(mode, args.connect, port=args.port, web_port=args.web_port, announce=say)


def _pacing(args: argparse.Namespace, task) -> tuple:
    """The tick hooks of --realtime."""
    speed = getattr(args, "realtime", None)
    if speed is None:
        return ()
    if not np.isfinite(speed) or speed <= 0:
        raise WmmError(f"--realtime needs a speed > 0, got {speed}")
    from wmm_qp.runtime.pacing import RealTimePacer

    return (RealTimePacer(task.control_dt_s, speed),)


def run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("task", help="task file (TOML), e.g. tasks/admittance_feae.toml")
    p.add_argument("--controller", help="override the task's controller: pinv, hqp or wqp")
    p.add_argument("--solver", help="override the QP backend (see `wmm-qp solvers`)")
    p.add_argument(
        "--rrd",
        help="recording path (default:"
        " logs/<task>_<controller>_<solver>_<time>.rrd; pinv: no solver part)",
    )
    _run_options(p, "print the metrics as one JSON object")


def _run_command_args(p: argparse.ArgumentParser) -> None:
    run_args(p)
    p.add_argument(
        "--check",
        action="store_true",
        help="validate the task, the options and the recording path, and run nothing"
        " (exit 0 if it would run, else 2)",
    )


def _cmd_solvers(args: argparse.Namespace) -> int:
    from wmm_qp.control.qp import available_solvers

    names = available_solvers()
    if args.json:
        print(json.dumps(names))
    else:
        for name in names:
            print(name)
    return EXIT_OK


def _solvers_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print a JSON list")


def _cmd_inspect(args: argparse.Namespace) -> int:
    from wmm_qp.records.inspection import inspect_recording

    if args.plot is not None:
        from wmm_qp.records.output import check_folder

        check_folder(args.plot)
    log, metrics = inspect_recording(args.recording)
    _say_tail(args.recording, log.n)
    if args.json:
        print(json.dumps(metrics))
    else:
        from rich.console import Console

        Console().print(summary_table(metrics, f"{args.recording} ({log.n} ticks)"))
    if args.plot is not None:
        from wmm_qp.records.plots import render_figures

        against = None
        if args.against is not None:
            from wmm_qp.records.inspection import inspect_recording as _read

            against = _read(args.against)[0]
        figures = render_figures(log, args.plot, against=against)
        for path in figures.written:
            say(f"figure: {path}")
        for name, why in figures.skipped.items():
            say(f"skipped {name}: {why}")
    return EXIT_OK


def _say_tail(path: str, n_ticks: int) -> None:
    """One line where a recording's tail was no stream (zeros after a power cut)."""
    from wmm_qp.records.inspection import extent
    from wmm_qp.records.rrd_extent import CUT

    span = extent(path)
    if not span.whole and span.why != CUT:
        say(f"{path}: {span.why} from byte {span.end:,} on ({span.size - span.end:,} bytes, what"
            f" a power cut leaves): read the {n_ticks} ticks before it")  # fmt: skip


def _inspect_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("recording", help="a .rrd file written by `wmm-qp run`")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument("--plot", metavar="DIR", help="write the paper's figures as PNG files to DIR")
    p.add_argument(
        "--against",
        metavar="OTHER.rrd",
        help="a second run that Fig. 11 shows beside this one (e.g. FEAE off / on)",
    )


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


def _cmd_compare(args: argparse.Namespace) -> int:
    base = load_task_with_overrides(args)
    plan = _compare_plan(args, base)
    live, hooks = live_target(args), _pacing(args, base)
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
            result = _run_with_progress(task, rrd_of(label), f"{base.name} {label}", args.quiet,
                                        overwrite=args.overwrite, live=live,
                                        tick_hooks=hooks)  # fmt: skip
        except KeyboardInterrupt:  # a second signal between two runs
            code = EXIT_INTERRUPTED
            break
        runs.append((label, result))
        code = _first_code(code, run_outcome("compare", result, label))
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


def _first_code(a: int, b: int) -> int:
    """The exit code that wins (130, then 3, then 4, then 1, then 5, then 0)."""
    order = (
        EXIT_INTERRUPTED,
        EXIT_WRITE_FAILED,
        EXIT_RUNS_FAILED,
        EXIT_FAIL,
        EXIT_SAFETY_STOP,
        EXIT_OK,
    )
    return min(a, b, key=lambda c: order.index(c) if c in order else len(order))


def _compare_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("task", help="task file (TOML)")
    p.add_argument("--controllers", default="pinv,hqp", help="comma-separated, e.g. pinv,hqp,wqp")
    p.add_argument("--solvers", help="comma-separated QP backends for the QP controllers")
    p.add_argument("--out", help="folder for the recordings (default: a new"
                   " logs/compare_<task>_<time>)")  # fmt: skip
    _run_options(p, "print {run label: metrics} as JSON")


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from wmm_qp.apps.reproduce import EXPERIMENTS, reproduce

    bar, job = _progress_bar("reproduce", args.quiet)
    done: dict[str, float] = {}

    def progress(key: str, i: int, n: int) -> None:
        done[key] = i / n
        if bar is not None and (i % 100 == 0 or i == n):
            bar.update(
                job,
                completed=sum(done.values()) / len(EXPERIMENTS),
                sim=0.0,
                description=f"reproduce: {key}",
            )

    if bar is not None:
        bar.start()
    try:
        rows, report = reproduce(args.out, args.report, progress=progress)
    finally:
        if bar is not None:
            bar.stop()
    missed = [r for r in rows if r.ok is False]
    print(f"{report}: {len(rows)} rows, {len(rows) - len(missed)} reproduced, {len(missed)} not")
    for r in missed:
        print(f"  not reproduced: {r.experiment}: {r.quantity} ({r.why})")
    return EXIT_OK


def _reproduce_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="logs/reproduce", help="folder for recordings and figures")
    p.add_argument("--report", default="REPRODUCTION.md", help="the generated table")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable]] = {}


def _register(name: str, help_text: str, add_args: Callable, fn: Callable) -> None:
    COMMANDS[name] = (help_text, add_args, fn)


def _kinematics_args(p: argparse.ArgumentParser) -> None:
    from wmm_qp.paths import DEFAULT_ROBOT

    p.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot TOML file")
    p.add_argument("--q", type=float, nargs="+", help="configuration (10 numbers); default q0")
    p.add_argument("--json", action="store_true", help="print one JSON object")


_register("run", "run a task file (an experiment) and record it", _run_command_args, _cmd_run)
_register("inspect", "metrics and figures from a recording alone", _inspect_args, _cmd_inspect)
_register(
    "compare",
    "run a task with several controllers / solvers, side by side",
    _compare_args,
    _cmd_compare,
)
_register(
    "reproduce",
    "run every paper experiment and write REPRODUCTION.md",
    _reproduce_args,
    _cmd_reproduce,
)
_register("solvers", "list the installed QP backends and direct paths", _solvers_args, _cmd_solvers)


def _lazy(module: str, add_args: str, command: str) -> tuple[Callable, Callable]:
    """Argument and command functions that import their module only when used."""
    import importlib

    def args_fn(p: argparse.ArgumentParser) -> None:
        getattr(importlib.import_module(module), add_args)(p)

    def cmd_fn(args: argparse.Namespace) -> int:
        return getattr(importlib.import_module(module), command)(args)

    return args_fn, cmd_fn


_register("bench", "per-tick latency benchmark against pinv and mink (BENCHMARKS.md)",
          *_lazy("wmm_qp.apps.bench", "add_bench_args", "cmd_bench"))  # fmt: skip
_register("campaign", "randomized safety scenarios in parallel, and a table of what broke",
          *_lazy("wmm_qp.apps.campaign", "add_campaign_args", "cmd_campaign"))  # fmt: skip
_register("screenshot", "PNG screenshots of a recording's layout at given times (rerun viewer)",
          *_lazy("wmm_qp.apps.screenshot", "add_screenshot_args", "cmd_screenshot"))  # fmt: skip
_register("live", "push the simulated robot yourself in MuJoCo's viewer; recorded like a run",
          *_lazy("wmm_qp.apps.live", "add_live_args", "cmd_live"))  # fmt: skip
_register(
    "kinematics",
    "forward kinematics, gravity and Jacobian rank at a configuration",
    _kinematics_args,
    _cmd_kinematics,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wmm-qp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (help_text, add_args, fn) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        add_args(p)
        p.set_defaults(_fn=fn)
    return parser


def main(argv: list[str] | None = None, *, process: bool = False) -> int:
    """Run one command; its exit code. ``process``: this is the whole process (the
    console script): once the command's last line is out the process ends with its code,
    without the interpreter's clean-up (a signal during that clean-up found default
    handlers: exit -15, a traceback)."""
    global _SIGNALS

    try:
        with StopRequest().installed() as stop:  # imports the lazily registered modules
            parser = build_parser()
        if stop.signum is not None:
            raise KeyboardInterrupt
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad usage already
        return int(exc.code or 0)
    except KeyboardInterrupt:
        say("wmm-qp: interrupted")
        return EXIT_INTERRUPTED
    outer, code = _SIGNALS, EXIT_INTERRUPTED
    # one handler for the whole command, no gap between two: Ctrl-C, SIGTERM and SIGHUP
    # interrupt (KeyboardInterrupt), a run's last lines defer them (last_lines)
    with CommandSignals().installed() as _SIGNALS:
        try:
            code = _command(args)
        except SystemExit as exc:
            if not process:
                raise
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:  # a bug: its traceback and Python's own exit code
            if not process:
                raise
            import traceback

            traceback.print_exc()
            code = 1
        finally:
            if process:
                _SIGNALS.leaving(code)
                _flush_all()
                os._exit(code)
            _SIGNALS = outer
    return code


_SIGNALS: CommandSignals | None = None


def last_lines() -> CommandSignals | StopRequest:
    """Called before a run: from then on the command's first signal is only noted (the run
    stops at its next tick and its recording closes, the metrics and last lines are
    printed in full; the exit code is the run's own), a second one interrupts at once."""
    return _SIGNALS.defer() if _SIGNALS is not None else StopRequest()


def _flush_all() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):
            pass


def _command(args: argparse.Namespace) -> int:
    """The command's exit code, every ending of it turned into one (README)."""
    try:
        if sys.stdout is None:  # its descriptor was closed: every result would be lost
            raise WmmError("stdout is closed: the results would be lost (give the command a"
                           " stdout, e.g. > out.json)")  # fmt: skip
        _preload(args)
        code = int(args._fn(args))
        sys.stdout.flush()  # a closed or full stdout shows here, not at exit
        return code
    except WmmError as exc:
        say(f"wmm-qp {args.command}: error: {one_line(str(exc))}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM or SIGHUP outside a run's own handling
        say(f"wmm-qp {args.command}: interrupted")
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # stdout closed (| head): nothing more to say, nowhere to say it
        _silence(sys.stdout)
        return EXIT_PIPE_CLOSED
    except SystemExit as exc:  # rich exits 1 on a closed stdout (after the same dup2)
        if isinstance(exc.__context__, BrokenPipeError):
            return EXIT_PIPE_CLOSED
        raise
    except OSError as exc:  # a file failed mid-way (full disk, I/O error)
        if exc.errno == errno.EIO and not _terminal_alive():  # the terminal hung up (SIGHUP)
            _silence(sys.stdout, sys.stderr)
            return EXIT_INTERRUPTED
        where = f": {exc.filename}" if exc.filename else ""
        say(f"wmm-qp {args.command}: error: {exc.strerror or exc}{where}")
        return EXIT_WRITE_FAILED


def _terminal_alive() -> bool:
    """Whether stdout and stderr can still be written (a hung-up terminal gives EIO)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
                os.write(stream.fileno(), b"")
        except (OSError, ValueError):
            return False
    return True


def _silence(*streams) -> None:
    """Point the streams' descriptors at /dev/null: nothing more can be said there, and the
    interpreter's own flush at exit must not fail either."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    for stream in streams:
        try:
            os.dup2(devnull, stream.fileno())
        except (OSError, ValueError, AttributeError):
            pass
    os.close(devnull)


_SIMULATION = (
    "wmm_qp.task",
    "wmm_qp.runtime.task_check",
    "wmm_qp.control.qp.registry",  # a task's solver is checked against it (qpsolvers)
    "wmm_qp.runtime.run",
    "wmm_qp.records.recording",
    # the default pipeline's parts, whose kernels compile on import (the first run)
    "wmm_qp.runtime.build",
    "wmm_qp.control.hqp",
    "wmm_qp.control.pinv",
    "wmm_qp.control.qp.daqp_hierarchical",
    "wmm_qp.estimation.ndob",
    "wmm_qp.estimation.axis_deadband",
    "wmm_qp.sim.mujoco_plant",
)
PRELOAD = {
    "run": _SIMULATION,
    "compare": _SIMULATION,
    "reproduce": ("wmm_qp.apps.reproduce", *_SIMULATION),
    "campaign": ("wmm_qp.apps.campaign", *_SIMULATION),
    "bench": ("wmm_qp.apps.bench", *_SIMULATION),
    "inspect": ("wmm_qp.records.inspection",),
    "kinematics": ("wmm_qp.robot.model",),  # not the packages: they load on first use
    "solvers": ("wmm_qp.control.qp.registry",),
    "live": ("wmm_qp.apps.live", *_SIMULATION),
    "screenshot": ("wmm_qp.records.recording",),
}
TABLES = ("run", "compare", "inspect", "campaign")  # end with a rich table unless --json


def _preload(args: argparse.Namespace) -> None:
    """Import what the command imports with Ctrl-C / SIGTERM held back: one landing inside
    an extension module's import makes it fail (ImportError) instead of interrupting, and
    one escaping code that a library runs through exec or eval (a dataclass's methods)
    makes ``python -m`` die of SIGINT at exit, even once handled. A signal received
    meanwhile interrupts right after."""
    import importlib

    modules = PRELOAD.get(args.command, ())
    if args.command == "inspect" and getattr(args, "plot", None) is not None:
        modules = (*modules, "wmm_qp.records.plots")
    if modules and not getattr(args, "quiet", True):  # the progress bar, shown before a run
        modules = (*modules, "rich.progress")
    if args.command in TABLES and not args.json:
        modules = (*modules, "rich.console", "rich.table")
    with StopRequest().installed() as stop, _compile_notice(args, modules):
        for module in modules:
            importlib.import_module(module)
    if stop.signum is not None:
        raise KeyboardInterrupt


@contextmanager
def _compile_notice(args: argparse.Namespace, modules: tuple[str, ...]):
    """One line on a terminal while the numeric kernels compile (the first run after an
    install: a minute or so of silence otherwise); nothing when they load from the cache,
    off a terminal or with --quiet."""
    quiet = getattr(args, "quiet", False) or not sys.stderr.isatty()
    if quiet or not set(modules) & set(_SIMULATION):
        yield
        return
    from wmm_qp.compiled import first_compile_calls

    def notice() -> None:
        say(f"wmm-qp {args.command}: compiling the numeric kernels (once: they are cached)")

    with first_compile_calls(notice):
        yield


if __name__ == "__main__":
    sys.exit(main(process=True))
