"""``wmm-qp reproduce``: its arguments and its command."""

from __future__ import annotations

import argparse


def add_reproduce_args(p: argparse.ArgumentParser) -> None:
    """Arguments of ``wmm-qp reproduce`` (argparse)."""
    p.add_argument("--out", default="logs/reproduce", help="folder for recordings and figures")
    p.add_argument("--report", default="REPRODUCTION.md", help="the generated table")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Every experiment with a progress bar on stderr, the table, and a line per row not
    reproduced."""
    from wmm_qp.apps.run_command import progress_bar
    from wmm_qp.apps.session import EXIT_OK
    from wmm_qp_tools.reproduce.experiments import EXPERIMENTS
    from wmm_qp_tools.reproduce.run import reproduce

    bar, job = progress_bar("reproduce", args.quiet)
    done: dict[str, float] = {}

    def progress(key: str, i: int, n: int) -> None:
        done[key] = i / n
        if bar is not None and (i % 100 == 0 or i == n):
            bar.update(job, completed=sum(done.values()) / len(EXPERIMENTS), sim=0.0,
                       description=f"reproduce: {key}")  # fmt: skip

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
