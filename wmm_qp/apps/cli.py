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
import importlib
import os
import sys
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass

from wmm_qp.apps import compare_command, info_commands, inspect_command, run_command, session
from wmm_qp.apps.session import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_PIPE_CLOSED,
    EXIT_WRITE_FAILED,
    say,
    silence,
)
from wmm_qp.errors import WmmError, one_line
from wmm_qp.signals import CommandSignals, StopRequest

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


@dataclass(frozen=True)
class Command:
    """A subcommand, declared once: the parser, the help and the dispatch are built from
    the table of them (:data:`COMMANDS`).

    ``preload``: the modules imported before it runs, with signals held back
    (:func:`_preload`); ``table``: it ends with a rich table unless ``--json``."""

    name: str
    help: str
    add_args: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    preload: tuple[str, ...] = ()
    table: bool = False


def _lazy(module: str, add_args: str, command: str) -> tuple[Callable, Callable]:
    """Argument and command functions that import their module only when used. A module
    of the repository's tools (``wmm_qp_tools``) that this install lacks (one made before
    they moved there) leaves its command a one-line error, the other commands whole."""

    def load():
        try:
            return importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if not (exc.name or "").startswith(_TOOLS):
                raise
            return None

    def args_fn(p: argparse.ArgumentParser) -> None:
        found = load()
        if found is not None:
            getattr(found, add_args)(p)
            return
        p.set_defaults(_unavailable=f"{_TOOLS} (the repository's tools) is not installed:"
                       ' install the repository again (pip install -e ".[test]")')  # fmt: skip

    def cmd_fn(args: argparse.Namespace) -> int:
        return getattr(load(), command)(args)

    return args_fn, cmd_fn


_TOOLS = "wmm_qp_tools"
_BENCH = f"{_TOOLS}.bench"
_REPRODUCE = f"{_TOOLS}.reproduce"
COMMANDS: tuple[Command, ...] = (
    Command("run", "run a task file (an experiment) and record it",
            run_command.add_run_args, run_command.cmd_run, _SIMULATION, table=True),
    Command("inspect", "metrics and figures from a recording alone",
            inspect_command.add_inspect_args, inspect_command.cmd_inspect,
            ("wmm_qp.records.inspection",), table=True),
    Command("compare", "run a task with several controllers / solvers, side by side",
            compare_command.add_compare_args, compare_command.cmd_compare, _SIMULATION,
            table=True),
    Command("reproduce", "run every paper experiment and write REPRODUCTION.md",
            *_lazy(f"{_REPRODUCE}.command", "add_reproduce_args", "cmd_reproduce"),
            (f"{_REPRODUCE}.run", *_SIMULATION)),
    Command("solvers", "list the installed QP backends and direct paths",
            info_commands.add_solvers_args, info_commands.cmd_solvers,
            ("wmm_qp.control.qp.registry",)),
    Command("bench", "per-tick latency benchmark against pinv and mink (BENCHMARKS.md)",
            *_lazy(f"{_BENCH}.command", "add_bench_args", "cmd_bench"),
            (f"{_BENCH}.run", *_SIMULATION)),
    Command("campaign", "randomized safety scenarios in parallel, and a table of what broke",
            *_lazy("wmm_qp.apps.campaign_command", "add_campaign_args", "cmd_campaign"),
            ("wmm_qp.apps.campaign_command", *_SIMULATION), table=True),
    Command("screenshot", "PNG screenshots of a recording's layout at given times (rerun viewer)",
            *_lazy("wmm_qp.apps.screenshot", "add_screenshot_args", "cmd_screenshot"),
            ("wmm_qp.records.recording",)),
    Command("live", "push the simulated robot yourself in MuJoCo's viewer; recorded like a run",
            *_lazy("wmm_qp.apps.live", "add_live_args", "cmd_live"),
            ("wmm_qp.apps.live", *_SIMULATION)),
    Command("kinematics", "forward kinematics, gravity and Jacobian rank at a configuration",
            info_commands.add_kinematics_args, info_commands.cmd_kinematics,
            ("wmm_qp.robot.model",)),  # not the packages: they load on first use
)  # fmt: skip
BY_NAME = {c.name: c for c in COMMANDS}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wmm-qp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        p = sub.add_parser(command.name, help=command.help, description=command.help)
        command.add_args(p)
        p.set_defaults(_fn=command.run)
    return parser


def main(argv: list[str] | None = None, *, process: bool = False) -> int:
    """Run one command; its exit code. ``process``: this is the whole process (the
    console script): once the command's last line is out the process ends with its code,
    without the interpreter's clean-up (a signal during that clean-up found default
    handlers: exit -15, a traceback)."""
    try:
        with StopRequest().installed() as stop:  # imports the lazily registered modules
            parser = build_parser()
        if stop.signum is not None:
            raise KeyboardInterrupt
        args, unknown = parser.parse_known_args(argv)
        if unknown and getattr(args, "_unavailable", None) is None:
            parser.error(f"unrecognized arguments: {' '.join(unknown)}")  # as parse_args
    except SystemExit as exc:  # argparse exits 2 on bad usage already
        return int(exc.code or 0)
    except KeyboardInterrupt:
        say("wmm-qp: interrupted")
        return EXIT_INTERRUPTED
    outer, code = session.command_signals, EXIT_INTERRUPTED
    # one handler for the whole command, no gap between two: Ctrl-C, SIGTERM and SIGHUP
    # interrupt (KeyboardInterrupt), a run's last lines defer them (last_lines)
    with CommandSignals().installed() as signals:
        session.command_signals = signals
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
                signals.leaving(code)
                _flush_all()
                os._exit(code)  # what the command kept (session.keep_to_exit) never freed
            session.command_signals = outer
            session.kept.clear()
    return code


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
        unavailable = getattr(args, "_unavailable", None)
        if unavailable is not None:
            raise WmmError(unavailable)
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
        silence(sys.stdout)
        return EXIT_PIPE_CLOSED
    except SystemExit as exc:  # rich exits 1 on a closed stdout (after the same dup2)
        if isinstance(exc.__context__, BrokenPipeError):
            return EXIT_PIPE_CLOSED
        raise
    except OSError as exc:  # a file failed mid-way (full disk, I/O error)
        if exc.errno == errno.EIO and not _terminal_alive():  # the terminal hung up (SIGHUP)
            silence(sys.stdout, sys.stderr)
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


def _preload(args: argparse.Namespace) -> None:
    """Import what the command imports with Ctrl-C / SIGTERM held back: one landing inside
    an extension module's import makes it fail (ImportError) instead of interrupting, and
    one escaping code that a library runs through exec or eval (a dataclass's methods)
    makes ``python -m`` die of SIGINT at exit, even once handled. A signal received
    meanwhile interrupts right after."""
    command = BY_NAME[args.command]
    modules = command.preload
    if args.command == "inspect" and getattr(args, "plot", None) is not None:
        modules = (*modules, "wmm_qp.records.plots")
    if modules and not getattr(args, "quiet", True):  # the progress bar, shown before a run
        modules = (*modules, "rich.progress")
    if command.table and not args.json:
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
