"""``wmm-qp campaign``: its options, its rows file (new or resumed), the progress bar and
the table."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.apps.campaign import (
    COUNT_ROWS,
    FAMILY_TASKS,
    KIND_COLUMNS,
    MAX_RUNS,
    STARTUP_S,
    CampaignSpec,
    base_and_robot,
    check_spec,
    make_scenario,
    run_campaign,
    scenario_row,
    usable_cores,
)
from wmm_qp.apps.campaign_fall_risk import CORNER_S, FALL_RISK_S
from wmm_qp.errors import UnknownChoiceError, WmmError

# the spec's options: taken from the rows file with --resume, so not given with it
SPEC_OPTIONS = ("runs", "seed", "controller", "duration", "startup", "task", "family")


def add_campaign_args(p) -> None:
    """Options of ``wmm-qp campaign``."""
    p.add_argument("--runs", type=int, help="number of scenarios (default 200)")
    p.add_argument("--seed", type=int, help="campaign seed (default 0)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--ray", metavar="ADDRESS", help='run on Ray: a cluster address, or "local"')
    p.add_argument("--family",
                   help="which scenarios: safety (default: configurations, payloads, pushes,"
                   " faults, obstacles) or fall_risk (obstacles that stop the base but not the"
                   " arm, leans, stumbles while walking)")  # fmt: skip
    p.add_argument("--controller", help="override the base task's controller: pinv, hqp or wqp")
    p.add_argument("--duration", type=float,
                   help="simulated seconds per scenario (default 5; fall_risk"
                   f" {FALL_RISK_S:g}, its corners {CORNER_S:g})")  # fmt: skip
    p.add_argument("--startup", type=float,
                   help=f"no payload before this many seconds (default {STARTUP_S:g}: the"
                   " start-up in which the cane gets ready for its rated load)")  # fmt: skip
    p.add_argument(
        "--task",
        help="base task file (default: the family's, "
        + ", ".join(f"{k} {v.name}" for k, v in FAMILY_TASKS.items())
        + ")",
    )
    p.add_argument("--out", metavar="FILE",
                   help="rows file, one line per finished run (default: a new"
                   " logs/campaign_<controller>_seed<S>_<time>.jsonl)")  # fmt: skip
    p.add_argument("--resume", metavar="FILE",
                   help="continue the campaign of this rows file (its options; the missing"
                   " runs are run and appended)")  # fmt: skip
    p.add_argument("--scenario", type=int, metavar="K",
                   help="run only scenario K of this campaign (a rows file's index), recorded,"
                   " and print its row: a failed run looked at in the viewer")  # fmt: skip
    p.add_argument(
        "--rows",
        metavar="FILE",
        help="with --scenario: the campaign of this rows file (its options)",
    )
    p.add_argument("--rrd", metavar="FILE",
                   help="with --scenario: the recording (default: a new logs/campaign_"
                   "<family>_<controller>_seed<S>_scenario<K>_<time>.rrd)")  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="with --rrd: replace FILE")
    p.add_argument("--json", action="store_true", help="print the table and every run as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def table_text(table: dict[str, Any]):
    """The campaign table as a rich Table (and, for the fall-risk family, a second one
    by kind of scenario)."""
    from rich.table import Table

    from wmm_qp.apps.terminal import markup

    runs = f"{table['runs']} runs"
    if table.get("partial"):
        runs = f"{table['runs']} of {table['runs_planned']} runs (partial: interrupted)"
    family = table.get("family") or "safety"
    title = (f"campaign ({family}): {runs}, controller {table['controller']},"
             f" seed {table['seed']}")  # fmt: skip
    t = Table(title=markup(title), show_header=True, header_style="bold")
    t.add_column("")
    t.add_column("total", justify="right")
    t.add_column("runs with any", justify="right")
    t.add_column("worst run", justify="right")
    t.add_row("runs", str(table["runs"]), "-", "-")
    t.add_row("runs that raised", str(table["runs_failed"]), "-", "-")
    for row in table["counts"].values():
        worst = "-" if row["worst_run"] is None else str(row["worst_run"])
        t.add_row(row["label"], str(row["total"]), str(row["runs"]), worst)
    err = table["worst_force_error_n"]
    t.add_row(
        "worst force-estimation error (N, any axis)",
        "-" if err is None else f"{err:.2f}",
        "-",
        "-" if table["worst_force_error_run"] is None else str(table["worst_force_error_run"]),
    )
    err = table["worst_force_error_trusted_n"]
    t.add_row(
        "  ... in runs with no estimate withheld",
        "-" if err is None else f"{err:.2f}",
        "-",
        "-" if err is None else str(table["worst_force_error_trusted_run"]),
    )
    drop = table.get("worst_handle_drop_m")
    t.add_row(
        "worst handle drop below the admittance's prediction (m)",
        "-" if drop is None else f"{drop:.3f}",
        "-",
        "-" if drop is None else str(table["worst_handle_drop_run"]),
    )
    if not table.get("kinds"):
        return t
    from rich.console import Group

    k = Table(title="by kind of scenario (ticks; support triggers; runs with a drop)",
              show_header=True, header_style="bold")  # fmt: skip
    for col in ("kind", "runs", *(label for label, _ in KIND_COLUMNS), "worst drop (m)"):
        k.add_column(col, justify="left" if col == "kind" else "right")
    for kind, row in table["kinds"].items():
        drop = row["worst_handle_drop_m"]
        k.add_row(kind, str(row["runs"]), *(str(row[key]) for _, key in KIND_COLUMNS),
                  "-" if drop is None else f"{drop:.3f}")  # fmt: skip
    return Group(t, k)


def _campaign_rows(args):
    """The rows file of a new campaign (its spec validated and the file created before any
    run), or of the one ``--resume`` continues."""
    import time

    from wmm_qp.apps.campaign_rows import RowsFile
    from wmm_qp.records.output import check_folder, check_output

    if args.workers < 1:
        raise WmmError(f"--workers must be at least 1, got {args.workers}")
    cores = usable_cores()
    if args.ray is None and args.workers > cores:
        from wmm_qp.apps.session import say

        say(f"campaign: --workers {args.workers} is more than the {cores} cores this machine"
            f" gives it; running {cores} workers")  # fmt: skip
        args.workers = cores
    if args.resume is not None:
        given = [f"--{o}" for o in (*SPEC_OPTIONS, "out") if getattr(args, o) is not None]
        if given:
            raise WmmError("--resume takes the campaign's options from its rows file; drop"
                           f" {', '.join(given)}")  # fmt: skip
        rows = RowsFile.resume(args.resume, CampaignSpec, row_problem)
        try:
            check_spec(rows.spec, args.workers)
        except BaseException:
            rows.close()
            raise
        return rows
    spec = _new_spec(args)
    from wmm_qp.runtime.run import run_inputs

    inputs = run_inputs(base_and_robot(spec.base_task)[0])
    if args.out is not None:
        check_output(args.out, protected=inputs)
        return RowsFile.create(args.out, spec)
    check_folder("logs")
    name = f"campaign_{_who(spec)}_seed{spec.seed}_{time.strftime('%Y%m%d-%H%M%S')}.jsonl"
    return RowsFile.create(Path("logs") / name, spec, unique=True)


def _who(spec: CampaignSpec) -> str:
    from wmm_qp.records.output import safe_stem

    who = safe_stem(spec.controller or Path(spec.base_task).stem)
    return who if spec.family == "safety" else f"{spec.family}_{who}"


def _new_spec(args, workers: int | None = None) -> CampaignSpec:
    """The spec of a new campaign from the command line, validated."""
    spec = CampaignSpec(
        runs=200 if args.runs is None else args.runs,
        seed=0 if args.seed is None else args.seed,
        controller=args.controller,
        duration_s=args.duration,
        startup_s=STARTUP_S if args.startup is None else args.startup,
        base_task=str(Path(args.task).resolve()) if args.task else "",
        family=args.family or "safety",
    )
    if args.controller is not None:
        from wmm_qp.control.config import CONTROLLERS

        if args.controller not in CONTROLLERS:
            raise UnknownChoiceError("controller", args.controller, CONTROLLERS)
    # a bad base task fails before the rows file is made
    check_spec(spec, args.workers if workers is None else workers)
    return spec


def _one_scenario(args) -> int:
    """``wmm-qp campaign --scenario K``: scenario K of the campaign the options describe,
    run alone with a recording; its row printed (the campaign's row for K)."""
    import json
    import time

    from wmm_qp.apps.run_command import run_outcome, run_with_progress
    from wmm_qp.apps.session import last_lines
    from wmm_qp.apps.terminal import summary_table
    from wmm_qp.records.output import check_folder, check_output
    from wmm_qp.runtime.run import run_inputs

    given = [f"--{o}" for o in ("runs", "resume", "out", "ray") if getattr(args, o) is not None]
    if given:
        raise WmmError(f"--scenario runs one scenario; drop {', '.join(given)}")
    if not 0 <= args.scenario < MAX_RUNS:
        raise WmmError(f"--scenario must be in [0, {MAX_RUNS}), got {args.scenario}")
    if args.rows is not None:  # the rows file's options, not the command line's
        from wmm_qp.apps.campaign_rows import RowsFile

        given = [f"--{o}" for o in SPEC_OPTIONS if getattr(args, o) is not None]
        if given:
            raise WmmError(f"--rows takes the campaign's options from its rows file; drop"
                           f" {', '.join(given)}")  # fmt: skip
        spec = RowsFile.read_spec(args.rows, CampaignSpec)
        check_spec(spec, 1)
    else:
        spec = _new_spec(args, workers=1)
    base, robot = base_and_robot(spec.base_task)
    task, desc = make_scenario(spec, args.scenario, base, robot)
    if args.rrd is not None:
        rrd = check_output(args.rrd, overwrite=args.overwrite, protected=run_inputs(task))
    else:
        check_folder("logs")
        stamp = time.strftime("%Y%m%d-%H%M%S")
        name = f"campaign_{_who(spec)}_seed{spec.seed}_scenario{args.scenario}_{stamp}.rrd"
        rrd = Path("logs") / name
    last_lines()
    label = f"scenario {args.scenario}"
    result = run_with_progress(task, rrd, f"{label} ({desc.get('kind', desc.get('fault'))})",
                               args.quiet, overwrite=args.overwrite, unique=args.rrd is None,
                               robot=robot)  # fmt: skip
    row = scenario_row(desc, result.metrics)
    if args.json:
        print(json.dumps(row))
    else:
        from rich.console import Console

        drawn = ", ".join(f"{k} {v}" for k, v in desc.items() if k != "index")
        print(f"{label} of the {spec.family} family, seed {spec.seed}: {drawn}")
        Console().print(summary_table(result.metrics, f"{label} ({row['controller']})"))
    return run_outcome("campaign", result, label)


def _finite_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def row_problem(row: dict) -> str | None:
    """Why a rows file's row is not one the table can count (None: it is)."""
    if not isinstance(row.get("fault"), str):
        return "not a row (no fault kind)"
    if "error" in row:
        return None
    for _, key in COUNT_ROWS:
        value = row.get(key)
        if value is not None and not _finite_number(value):
            return f"{key} is not a count: {str(value)[:40]}"
    err = row.get("force_error_max_n")
    if err is not None and not (isinstance(err, list) and err and all(map(_finite_number, err))):
        return "force_error_max_n is not a list of numbers"
    if not isinstance(row.get("controller"), (str, type(None))):
        return "controller is not a name"
    return None


def failed_runs_line(rows: list[dict]) -> str | None:
    """One line naming the runs that raised and why (None if none did)."""
    failed = [r for r in rows if "error" in r]
    if not failed:
        return None
    shown = "; ".join(f"run {r['index']}: {str(r['error'])[:120]}" for r in failed[:3])
    more = f"; and {len(failed) - 3} more (the rows file has each error)" if len(failed) > 3 else ""
    return f"campaign: {len(failed)} of {len(rows)} runs raised an error: {shown}{more}"


def cmd_campaign(args) -> int:
    """``wmm-qp campaign``: run, show a progress bar, write each finished row to the rows
    file, print the table (or JSON); interrupted: the finished runs' table, exit 130."""
    import json

    from rich.console import Console

    from wmm_qp.apps.session import last_lines, say

    if args.scenario is not None:
        return _one_scenario(args)
    alone = [f"--{o}" for o in ("rows", "rrd") if getattr(args, o) is not None]
    if alone or args.overwrite:
        raise WmmError(f"{', '.join(alone) or '--overwrite'} goes with --scenario K")
    rows = _campaign_rows(args)
    if rows.damaged:
        lines = ", ".join(f"{n} ({why})" for n, why in rows.damaged[:3])
        more = f" and {len(rows.damaged) - 3} more" if len(rows.damaged) > 3 else ""
        say(f"campaign: {rows.path}: damaged lines left as they are, their scenarios run"
            f" again where missing: line {lines}{more}")  # fmt: skip
    bar, progress = _progress_bar(args.quiet, rows.spec.runs, len(rows.rows))
    try:
        result = run_campaign(
            rows.spec, workers=args.workers, ray_address=args.ray, progress=progress, rows=rows
        )
    finally:
        if bar is not None:
            bar.stop()
        rows.close()
    last_lines()  # from here a signal does not cut the table (its rows are on disk already)
    result["table"]["partial"] = result["partial"]
    result["rows_file"] = str(rows.path)
    if args.json:
        print(json.dumps(result))
    else:
        Console().print(table_text(result["table"]))
    return _ending(result, rows)


def _progress_bar(quiet: bool, runs: int, done: int):
    """The campaign's progress bar on stderr, started (None when quiet), and the
    ``progress(n)`` that advances it."""
    if quiet:
        return None, lambda n: None
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    bar = Progress(
        "[bold]campaign",
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
    )
    job = bar.add_task("runs", total=runs, completed=done)
    bar.start()
    return bar, lambda n: bar.advance(job, n)


def _ending(result: dict[str, Any], rows) -> int:
    """The lines after the table (the rows file, the runs that raised, an interruption)
    and the exit code."""
    import shlex

    from wmm_qp.apps.session import EXIT_INTERRUPTED, EXIT_OK, EXIT_RUNS_FAILED, say

    say(f"rows: {rows.path}")
    code = EXIT_OK
    failed = failed_runs_line(result["runs"])
    if failed is not None:
        say(failed)
        code = EXIT_RUNS_FAILED
    if result["partial"]:
        why = f" ({result['stopped']})" if result.get("stopped") else ""
        say(f"campaign interrupted{why}: {len(result['runs'])} of {rows.spec.runs} runs;"
            f" continue with: wmm-qp campaign --resume {shlex.quote(str(rows.path))}")  # fmt: skip
        code = EXIT_INTERRUPTED
    return code
