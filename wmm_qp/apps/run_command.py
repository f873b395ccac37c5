"""``wmm-qp run`` and what the commands that run a task share: the task with the
command line's overrides, the recording's path, the progress bar, streaming and pacing,
the metrics printed and the lines and exit code after a run."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from wmm_qp.apps.session import (
    EXIT_FAIL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_SAFETY_STOP,
    EXIT_WRITE_FAILED,
    last_lines,
    say,
)
from wmm_qp.apps.terminal import markup, plain, progress_columns, segment_lines, summary_table
from wmm_qp.errors import WmmError

LOGS_DIR = Path("logs")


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
    section "" for a top-level key (``--set control_dt_s=0.002``); a stack element's
    option is ``stack.NAME.KEY`` (key "NAME.KEY")."""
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
    elif section == "stack" and "." not in key.strip(" ."):
        raise WmmError(
            f"--set {item!r}: expected stack.NAME.KEY=VALUE, e.g. stack.torque.margin=0.9"
        )
    elif section not in SECTIONS and section != "stack":
        valid = ", ".join([*SECTIONS, "stack"])
        raise WmmError(f"--set {item!r}: unknown section {section!r}; valid: {valid}")
    try:
        value = tomlfile.loads(f"v = {text.strip()}")["v"]
    except tomlfile.TOMLDecodeError as exc:
        if "nested deeper" in str(exc):
            raise WmmError(f"--set {name.strip()}: the value is {str(exc)[3:]}") from exc
        value = text.strip()  # a bare word: a string
    return section, key.strip(), value


def load_task_with_overrides(args: argparse.Namespace):
    """The task file of ``args.task`` with the command line's --controller, --solver,
    --set and --duration over it, checked as a run checks it."""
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
        if section == "stack":  # stack.NAME.KEY: the option KEY of the element NAME
            name, _, key = key.partition(".")
            overrides.setdefault("stack", {}).setdefault(name, {})[key] = value
        else:
            overrides.setdefault(section, {})[key] = value
    task = load_task(args.task, top_level=overrides.pop("", None))
    if controller:
        overrides["controller"] = {**overrides.get("controller", {}), **controller}
    if getattr(args, "duration", None) is not None:
        if not np.isfinite(args.duration) or args.duration <= 0:
            raise WmmError(f"--duration must be a positive number of seconds, got {args.duration}")
        overrides["duration_s"] = float(args.duration)
    return check_task(task.with_overrides(**overrides) if overrides else task)


def progress_bar(description: str, quiet: bool):
    """A rich progress bar on stderr; ``None`` when quiet or not a terminal."""
    if quiet:
        return None, None
    from rich.progress import Progress

    bar = Progress(*progress_columns(), console=_stderr_console(), transient=True)
    job = bar.add_task(markup(description), total=1, sim=0.0)
    return bar, job


def run_with_progress(task, rrd: Path | None, description: str, quiet: bool, **rrd_options):
    """run_task with a progress bar on stderr (none when quiet); ``rrd_options``:
    run_task's ``overwrite``, ``unique``, ``live`` and ``tick_hooks``."""
    from wmm_qp.apps.safety_lines import SafetyStopLines
    from wmm_qp.runtime.run import run_task

    bar, job = progress_bar(description, quiet)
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


def cmd_run(args: argparse.Namespace) -> int:
    """``wmm-qp run``: the task run and recorded, its metrics printed."""
    task = load_task_with_overrides(args)
    rrd, unique = rrd_target(args, task)
    if getattr(args, "check", False):  # validated once its controller is built
        from wmm_qp.runtime.task_check import check_build

        check_build(task)
        return EXIT_OK
    live, hooks = live_target(args), pacing(args, task)
    last_lines()
    result = run_with_progress(task, rrd, task.name, args.quiet, overwrite=args.overwrite,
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


def run_options(p: argparse.ArgumentParser, json_help: str) -> None:
    """The options run and compare share."""
    p.add_argument("--duration", type=float, help="override the task's duration (s)")
    p.add_argument(
        "--set",
        action="append",
        metavar="[SECTION.]KEY=VALUE",
        help="override one option of the task file, e.g. --set support.enabled=false"
        " --set stack.feae.base_yaw_weight=1e4 --set control_dt_s=0.002 (repeatable; the"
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


def pacing(args: argparse.Namespace, task) -> tuple:
    """The tick hooks of --realtime."""
    speed = getattr(args, "realtime", None)
    if speed is None:
        return ()
    if not np.isfinite(speed) or speed <= 0:
        raise WmmError(f"--realtime needs a speed > 0, got {speed}")
    from wmm_qp.runtime.pacing import RealTimePacer

    return (RealTimePacer(task.control_dt_s, speed),)


def run_args(p: argparse.ArgumentParser) -> None:
    """The arguments of a command that runs one task file (run, live)."""
    p.add_argument("task", help="task file (TOML), e.g. tasks/admittance_feae.toml")
    p.add_argument("--controller", help="override the task's controller: pinv, hqp or wqp")
    p.add_argument("--solver", help="override the QP backend (see `wmm-qp solvers`)")
    p.add_argument(
        "--rrd",
        help="recording path (default:"
        " logs/<task>_<controller>_<solver>_<time>.rrd; pinv: no solver part)",
    )
    run_options(p, "print the metrics as one JSON object")


def add_run_args(p: argparse.ArgumentParser) -> None:
    """Arguments of ``wmm-qp run``."""
    run_args(p)
    p.add_argument(
        "--check",
        action="store_true",
        help="validate the task, the options and the recording path, and run nothing"
        " (exit 0 if it would run, else 2)",
    )
