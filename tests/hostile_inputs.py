"""Generated hostile inputs: mutated copies of the shipped task files and ``--set`` values,
each run through the command line in this process, with its outcome classified.

A case passes when the command either refuses it in one ``error:`` line that names the
file or the ``--set`` item (exit 2), or runs it cleanly (exit 0, or 1 with its one line
saying the simulated robot diverged, or 5 with the safety stop's lines); a traceback, any
other exit code, more lines, or a case that outlasts ``CASE_TIMEOUT_S`` fails. Everything
is drawn from one seed.

``python tests/hostile_inputs.py --cases 2000 --seed 1`` prints a summary (RELIABILITY.md).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import random
import re
import signal
import sys
import traceback
from collections import Counter
from pathlib import Path

TASKS = Path(__file__).resolve().parent.parent / "tasks"
CASE_TIMEOUT_S = 30.0
SIM_S = 0.1  # the simulated time of a case that is run, not only checked
RUN_EVERY = 4  # one valid case in this many is run for SIM_S

_DEEP = "[" * 600 + "1.0" + "]" * 600
VALUES = (
    "nan", "inf", "-inf", "+inf", "1e308", "-1e308", "1e300", "1.7976931348623157e308", "0",
    "-1", "-0.0", "1e-300", "5e-324", "1e6", "-1e6", "1e9", "9" * 400, "-" + "9" * 30,
    "9223372036854775807", "-9223372036854775808", "0x7fffffff", "[]", "[1.0]",
    "[1e308, 1e308, 1e308]", "[nan, 0.0, 0.0]", "[0.0, 0.0, -1e5]", "[1, 2, 3, 4, 5, 6, 7, 8]",
    "[1e3, 1e3, 1e3]", "true", "false", '"x"', '""', '"' + "a" * 3000 + '"', "{}", "{a = 1}",
    "[[1.0, 2.0]]", _DEEP, "{a = " * 200 + "1" + "}" * 200, "1979-05-27", "12:00:00", "3",
    "0.5", "100", "0.001", "0.1", "2", "-0.5", '"q_feae"', '"nope"', '"../../etc/passwd"',
    "1e4", "-1e4", "1e-6", "1e-9", "0.02", "50", "1e3", "86400", "[0.0, 0.0, 0.0]",
    "[1e4, 1e4, 1e4]", "[1e-9, 1e-9, 1e-9]", "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
    "[1e7, 1e7, 1e7, 1e7, 1e7, 1e7, 1e7]", "[1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9]",
)  # fmt: skip
GARBAGE = (
    "=", "[", "]]", "[[forces]]", "[controller", "key", "\x00\x01", "\ufeff", "a = 1 = 2",
    '"unterminated', "[controller]\n[controller]", "x.y.z = 1", "forces = 3",
    "[[obstacles]]\nshape = \"box\"\npos_m = [0.0, 0.0, 0.5]\nsize_m = [0.5, 0.5, 0.5]",
    "[[obstacles]]\nshape = \"box\"\npos_m = [0.0, 0.0, 0.0]\nsize_m = [1e300, 1.0, 1.0]",
    "[[forces]]\nstart_s = 0.0\nend_s = 0.05\nforce_world_n = [0.0, 0.0, -10000.0]",
    "[[forces]]\nstart_s = 0.0\nend_s = 0.05\nbody = \"forearm_link\"\n"
    "force_world_n = [1e6, 0.0, 0.0]",
    "allow_overload = true\n[[forces]]\nstart_s = 0.0\nend_s = 0.05\n"
    "force_world_n = [0.0, 0.0, -10000.0]",
)  # fmt: skip
_ASSIGN = re.compile(r"^(\s*)([A-Za-z_][A-Za-z0-9_]*)(\s*=\s*)(.+)$")


@dataclasses.dataclass
class Case:
    name: str  # what was mutated
    text: str  # the task file
    sets: tuple[str, ...] = ()  # --set items
    run: bool = False  # run SIM_S of simulation instead of checking only


@dataclasses.dataclass
class Outcome:
    case: Case
    rc: int | None
    err: str
    problem: str | None  # None: the case passed


def _sections_and_keys() -> dict[str, tuple[str, ...]]:
    from wmm_qp.task import SECTIONS, TOP_LEVEL

    keys = {name: tuple(f.name for f in dataclasses.fields(cls)) for name, cls in SECTIONS.items()}
    keys[""] = TOP_LEVEL
    return keys


def _mutate_text(rng: random.Random, text: str) -> tuple[str, str]:
    lines = text.split("\n")
    assigns = [i for i, ln in enumerate(lines) if _ASSIGN.match(ln)]
    kind = rng.choice(("value", "value", "value", "delete", "header", "unknown", "garbage",
                       "truncate", "bytes", "swap", "empty"))  # fmt: skip
    if kind == "value" and assigns:
        i = rng.choice(assigns)
        m = _ASSIGN.match(lines[i])
        value = rng.choice(VALUES)
        lines[i] = f"{m[1]}{m[2]}{m[3]}{value}"
        return f"{m[2]} = {value[:30]}", "\n".join(lines)
    if kind == "swap" and len(assigns) > 1:
        i, j = rng.sample(assigns, 2)
        mi, mj = _ASSIGN.match(lines[i]), _ASSIGN.match(lines[j])
        lines[i] = f"{mi[1]}{mi[2]}{mi[3]}{mj[4]}"
        return f"{mi[2]} = <{mj[2]}'s value>", "\n".join(lines)
    if kind == "empty" and assigns:
        i = rng.choice(assigns)
        m = _ASSIGN.match(lines[i])
        lines[i] = f"{m[1]}{m[2]}{m[3]}"
        return f"{m[2]} = <nothing>", "\n".join(lines)
    if kind == "delete" and lines:
        i = rng.randrange(len(lines))
        return f"line {i + 1} deleted", "\n".join(lines[:i] + lines[i + 1 :])
    if kind == "header":
        headers = [i for i, ln in enumerate(lines) if ln.startswith("[")]
        if headers:
            i = rng.choice(headers)
            lines.insert(rng.randrange(len(lines) + 1), lines[i])
            return f"{lines[i]} twice", "\n".join(lines)
    if kind == "unknown":
        i = rng.randrange(len(lines) + 1)
        lines.insert(i, f"surprise_{rng.randrange(100)} = {rng.choice(VALUES[:20])}")
        return "unknown key", "\n".join(lines)
    if kind == "truncate":
        n = rng.randrange(len(text) + 1)
        return f"cut at byte {n}", text[:n]
    if kind == "bytes":
        n = rng.randrange(max(1, len(text)))
        return f"byte {n} replaced", text[:n] + rng.choice(("\x00", "\udcff", "\x7f", "é")) + text[
            n + 1 :
        ]
    garbage = rng.choice(GARBAGE)
    i = rng.randrange(len(lines) + 1)
    return f"inserted {garbage[:30]!r}", "\n".join(lines[:i] + [garbage] + lines[i:])


def _set_item(rng: random.Random, keys: dict[str, tuple[str, ...]]) -> str:
    roll = rng.random()
    if roll < 0.08:
        return rng.choice(("", "=", "controller", "controller.=1", ".x=1", "a.b.c=1",
                           "controller.kind", "controller.kind=", "nosuch.key=1",
                           "controller.nokey=1", "=1", "duration_s"))  # fmt: skip
    section = rng.choice(list(keys))
    key = rng.choice(keys[section])
    name = f"{section}.{key}" if section else key
    return f"{name}={rng.choice(VALUES)}"


def generate(seed: int, n_files: int, n_sets: int) -> list[Case]:
    """``n_files`` mutated task files (some with a --set too) and ``n_sets`` shipped task
    files with hostile --set items, drawn from ``seed``."""
    rng = random.Random(seed)
    shipped = sorted(TASKS.glob("*.toml"))
    texts = {p.name: p.read_text() for p in shipped}
    keys = _sections_and_keys()
    cases = []
    for _ in range(n_files):
        name = rng.choice(list(texts))
        what, text = _mutate_text(rng, texts[name])
        cases.append(Case(f"{name}: {what}", text))
    for _ in range(n_sets):
        name = rng.choice(list(texts))
        sets = tuple(_set_item(rng, keys) for _ in range(rng.choice((1, 1, 2))))
        cases.append(Case(f"{name}: --set {' --set '.join(s[:40] for s in sets)}", texts[name],
                          sets))  # fmt: skip
    return cases


class _Timeout(BaseException):
    pass


def _alarm(signum, frame):  # noqa: ARG001
    raise _Timeout


def run_case(case: Case, folder: Path, index: int) -> Outcome:
    """Write the case's task file next to the shipped ones' inputs (a csv it names is
    copied), run the command, classify what it did."""
    from wmm_qp.apps import cli

    task = folder / f"case_{index}.toml"
    task.write_text(case.text, encoding="utf-8", errors="surrogateescape")
    argv = ["run", str(task), "--no-rrd", "--quiet", "--json"]
    argv += ["--duration", str(SIM_S)] if case.run else ["--check"]
    for item in case.sets:
        argv += ["--set", item]
    out, err = io.StringIO(), io.StringIO()
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, CASE_TIMEOUT_S)
    rc, problem = None, None
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = cli.main(argv)
    except _Timeout:
        problem = f"still running after {CASE_TIMEOUT_S:g} s"
    except BaseException:  # noqa: BLE001 - what the user would see
        problem = "traceback: " + traceback.format_exc().strip().splitlines()[-1]
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
    text = err.getvalue().strip()
    lines = text.splitlines()
    if problem is None:
        problem = _judge(rc, lines, task, case)
    return Outcome(case, rc, text, problem)


def _judge(rc: int | None, lines: list[str], task: Path, case: Case) -> str | None:
    if any("Traceback" in ln for ln in lines):
        return "a traceback on stderr"
    lines = [ln for ln in lines if not ln.startswith("run: an overload experiment")]  # on purpose
    if rc == 0:
        return None if not lines else f"exit 0 with {len(lines)} lines on stderr"
    if rc == 1:
        ok = len(lines) == 1 and "diverged" in lines[0]
        return None if ok else "exit 1 without the one line of a diverged robot"
    if rc == 5:  # a safety stop held the robot (an implausible force): its closing line
        ok = any(ln.startswith("run ended after") and "safety stop" in ln for ln in lines)
        return None if ok else "exit 5 without the safety stop's closing line"
    if rc != 2:
        return f"exit {rc}"
    if len(lines) != 1:
        return f"exit 2 with {len(lines)} lines"
    line = lines[0]
    if not line.startswith("wmm-qp run: error: "):
        return "exit 2 without an error: line"
    if str(task) not in line and "--set" not in line and not case.sets:
        return "exit 2 without naming the file"
    if str(task) not in line and "--set" not in line:
        return "exit 2 naming neither the file nor the --set item"
    return None


def copy_inputs(folder: Path) -> None:
    """The files the shipped tasks name (their csv), beside the cases."""
    for csv in TASKS.glob("*.csv"):
        (folder / csv.name).write_bytes(csv.read_bytes())


def run_all(cases: list[Case], folder: Path) -> list[Outcome]:
    copy_inputs(folder)
    outcomes, valid = [], 0
    for i, case in enumerate(cases):
        outcome = run_case(case, folder, i)
        if outcome.problem is None and outcome.rc == 0 and not case.run:
            valid += 1
            if valid % RUN_EVERY == 0:  # this one also runs, for SIM_S
                outcome = run_case(dataclasses.replace(case, run=True), folder, i)
        outcomes.append(outcome)
    return outcomes


def main() -> int:
    import tempfile
    import time

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--cases", type=int, default=400, help="cases of each kind")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        outcomes = run_all(generate(args.seed, args.cases, args.cases), Path(tmp))
    failed = [o for o in outcomes if o.problem]
    runs = sum(o.case.run for o in outcomes)
    codes = Counter(o.rc for o in outcomes)
    print(f"{len(outcomes)} cases in {time.monotonic() - t0:.0f} s: exit codes"
          f" {dict(sorted(codes.items(), key=str))}, {runs} run for {SIM_S:g} s,"
          f" {len(failed)} failed")  # fmt: skip
    for o in failed:
        print(f"  {o.case.name}: {o.problem} (exit {o.rc}) {o.err[-300:]!r}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
