"""The timing loop: random rounds of passes, consecutive ticks, the real-time factor."""

from __future__ import annotations

import gc
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.runtime.heap import frozen_heap
from wmm_qp_tools.bench.candidates import Candidate
from wmm_qp_tools.bench.peer import RemoteTick
from wmm_qp_tools.bench.stats import stats_us
from wmm_qp_tools.bench.workload import CONTROL_DT_S


def time_rounds(
    candidates: list[Candidate],
    n_ticks_per_pass: int,
    n_ticks: int,
    progress: Callable[[str], None] | None = None,
    budget_s: float = 20.0,
    seed: int = 0,
) -> list[list[str]]:
    """Rounds of one pass per candidate over the replay, in a random order each round,
    until each has ``n_ticks`` warm ticks; one untimed warm-up round first. The first
    tick of every pass goes to ``cold_ns``. A candidate that raises is dropped (its error
    kept); one whose timed ticks add up to more than ``budget_s`` stops early
    (``truncated``). Returns the order of each round."""
    clock = time.perf_counter_ns
    rng = np.random.default_rng(seed)
    per_pass = max(1, n_ticks_per_pass - 1)
    n_rounds = max(1, -(-n_ticks // per_pass))
    n_pass = min(n_ticks_per_pass, n_ticks + 1)
    orders = []
    for r in range(n_rounds + 1):
        timed = r > 0
        if progress is not None and (r % 5 == 0 or r == n_rounds):
            progress(f"round {r}/{n_rounds}")
        order = [candidates[i] for i in rng.permutation(len(candidates))]
        orders.append([c.name for c in order])
        for c in order:
            if c.error is not None or c.truncated:
                continue
            c.block_start()
            gc.collect()
            gc.disable()
            try:
                if isinstance(c, RemoteTick):
                    ns = c.remote_pass(n_pass)
                    if timed:
                        c.cold_ns.append(ns[0])
                        c.samples_ns.extend(ns[1:])
                for k in range(0 if isinstance(c, RemoteTick) else n_pass):
                    t0 = clock()
                    c.run(k)
                    dt = clock() - t0
                    if timed:
                        (c.cold_ns if k == 0 else c.samples_ns).append(dt)
            except Exception as exc:  # a benchmark reports a broken candidate, no crash
                c.error = f"{type(exc).__name__}: {exc}"
            finally:
                gc.enable()
            if timed and sum(c.samples_ns) > budget_s * 1e9:
                c.truncated = True
        if r == 0:  # forget the warm-up's side effects on the counters
            for c in candidates:
                c.reset_counts()
    return orders


def long_ticks(candidate: Candidate, n_ticks: int) -> dict[str, Any]:
    """``n_ticks`` consecutive ticks, the garbage collector on over a frozen heap (as in
    the loop, :mod:`wmm_qp.runtime.heap`); the count over 1 ms, the worst, and how many
    of the slow ones a collection fell into, and how many took over 1 ms of the thread's
    own CPU time (the others waited for a core: on a shared machine, another process's
    time)."""
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    gc_ns: list[tuple[int, int]] = []
    starts: dict[int, int] = {}

    def on_gc(phase: str, info: dict) -> None:
        if phase == "start":
            starts[info["generation"]] = clock()
        else:
            gc_ns.append((starts.pop(info["generation"], clock()), clock()))

    times = np.zeros(n_ticks, dtype=np.int64)
    ends = np.zeros(n_ticks, dtype=np.int64)
    cpu = np.zeros(n_ticks, dtype=np.int64)
    gc.collect()
    gc.callbacks.append(on_gc)
    try:
        with frozen_heap():  # as the run loop does
            for i in range(n_ticks):
                c0 = cpu_clock()
                t0 = clock()
                candidate.run(i)
                t1 = clock()
                times[i], ends[i], cpu[i] = t1 - t0, t1, cpu_clock() - c0
    finally:
        gc.callbacks.remove(on_gc)
    slow = np.flatnonzero(times > 1_000_000)
    with_gc = sum(
        any(a < ends[i] and b > ends[i] - times[i] for a, b in gc_ns) for i in slow.tolist()
    )
    out = stats_us(times)
    out.update(
        {
            "candidate": candidate.name,
            "ticks": int(n_ticks),
            "over_1ms": int(slow.size),
            "over_1ms_during_gc": int(with_gc),
            "over_1ms_cpu": int(np.count_nonzero(cpu > 1_000_000)),
            "over_500us": int(np.count_nonzero(times > 500_000)),
            "worst_us": float(times.max() / 1e3) if n_ticks else float("nan"),
            "gc_collections": len(gc_ns),
            "statuses": dict(candidate.statuses),
        }
    )
    return out


def real_time_factor(task, seconds: float, recording: bool, robot) -> dict:
    """Run ``task`` at 1 kHz control and 1 kHz physics for ``seconds`` of simulated
    time; RTF = simulated / wall time, of the tick loop alone (first to last tick) and
    of the whole ``run_task`` call (set-up, recording close and metrics included)."""
    from wmm_qp.runtime import run_task

    t = task.with_overrides(
        control_dt_s=CONTROL_DT_S, duration_s=float(seconds), plant={"physics_dt_s": CONTROL_DT_S}
    )
    marks: dict[int, float] = {}

    def progress(i: int, n: int) -> None:
        if i == 1 or i == n:
            marks[i] = time.perf_counter()

    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "bench.rrd" if recording else None
        gc.collect()
        t0 = time.perf_counter()
        res = run_task(t, rrd_path=rrd, progress=progress, robot=robot)
        wall = time.perf_counter() - t0
        rrd_bytes = rrd.stat().st_size if rrd is not None and rrd.exists() else 0
    n = res.log.n
    loop_wall = marks.get(n, t0) - marks.get(1, t0)
    tick_us = np.asarray(res.log.data["tick_time_us"][:n], dtype=float)
    nan = float("nan")
    return {
        "recording": recording,
        "sim_s": n * CONTROL_DT_S,
        "ticks": int(n),
        "wall_s": wall,
        "rtf": (n * CONTROL_DT_S) / wall if wall > 0 else nan,
        "rtf_loop": (n - 1) * CONTROL_DT_S / loop_wall if loop_wall > 0 else nan,
        "tick_median_us": float(np.median(tick_us)) if n else nan,
        "rrd_bytes": int(rrd_bytes),
    }
