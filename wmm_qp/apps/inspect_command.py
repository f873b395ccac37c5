"""``wmm-qp inspect``: metrics and figures from a recording alone."""

from __future__ import annotations

import argparse
import json

from wmm_qp.apps.session import EXIT_OK, say
from wmm_qp.apps.terminal import summary_table


def cmd_inspect(args: argparse.Namespace) -> int:
    """``wmm-qp inspect``: a recording's metrics, and its figures with --plot."""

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


def add_inspect_args(p: argparse.ArgumentParser) -> None:
    """Arguments of ``wmm-qp inspect``."""
    p.add_argument("recording", help="a .rrd file written by `wmm-qp run`")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument("--plot", metavar="DIR", help="write the paper's figures as PNG files to DIR")
    p.add_argument(
        "--against",
        metavar="OTHER.rrd",
        help="a second run that Fig. 11 shows beside this one (e.g. FEAE off / on)",
    )
