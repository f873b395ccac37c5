"""Every experiment run, its recording and figures written, and the table."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from wmm_qp.runtime.run import RunResult, run_task
from wmm_qp_tools.reproduce.experiments import EXPERIMENTS, task_for
from wmm_qp_tools.reproduce.table import Row, build_rows, render_markdown


def reproduce(
    out_dir: str | Path = "logs/reproduce",
    report: str | Path = "REPRODUCTION.md",
    progress: Callable[[str, int, int], None] | None = None,
) -> tuple[list[Row], Path]:
    """Run every experiment, write recordings and figures under ``out_dir`` and the table."""
    from wmm_qp.records.plots import render_figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results: dict[str, RunResult] = {}
    for exp in EXPERIMENTS:
        task = task_for(exp)

        def tick(i: int, n: int, key: str = exp.key) -> None:
            if progress is not None:
                progress(key, i, n)

        res = run_task(task, rrd_path=out / f"{exp.key}.rrd", progress=tick)
        render_figures(res.log, out / exp.key)
        results[exp.key] = res
    rows = build_rows(results)
    text = render_markdown(rows, results, out, time.perf_counter() - t0)
    report = Path(report)
    report.write_text(text)
    return rows, report
