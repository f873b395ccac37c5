"""The whole benchmark: the workload, every candidate timed, the result as JSON-ready data."""

from __future__ import annotations

import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.paths import PROJECT_DIR
from wmm_qp_tools.bench import report
from wmm_qp_tools.bench.candidates import (
    Candidate,
    DaqpFloor,
    MinkSolveIk,
    PeerProblem,
    PipelineTick,
    ProbedPipelineTick,
    recording_daqp,
)
from wmm_qp_tools.bench.peer import (
    PeerProcess,
    RemoteTick,
    compare_commands,
    ensure_peer_env,
    peer_problem_file,
)
from wmm_qp_tools.bench.stats import stats_us
from wmm_qp_tools.bench.timing import long_ticks, real_time_factor, time_rounds
from wmm_qp_tools.bench.workload import CONTROL_DT_S, DEFAULT_TASK, ee_targets, record_workload


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("numpy", "mink", "mujoco", "pin", "proxsuite", "qpsolvers", "daqp", "rerun-sdk"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            pass
    return out


def _git() -> dict[str, Any]:
    """The commit and the uncommitted files of the package and of the bench the run
    measured (if in a git tree)."""
    import subprocess

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(PROJECT_DIR), *args], capture_output=True, text=True, timeout=5
        ).stdout

    try:
        head = git("rev-parse", "--short", "HEAD").strip()
        dirty = git("status", "--porcelain", "wmm_qp", "wmm_qp_tools").split("\n")
    except (OSError, subprocess.SubprocessError):
        return {}
    return {"commit": head, "uncommitted": [d[3:] for d in dirty if d.strip()]}


def _candidates(workload, robot, names: list[str]) -> list[Candidate]:
    targets = ee_targets(workload, robot)
    full: list[Candidate] = [PipelineTick("pinv", "full_tick", workload, robot, {"kind": "pinv"})]
    for kind in ("hqp", "wqp"):
        for s in names:
            ctl = {"kind": kind, "solver": s}
            full.append(PipelineTick(f"{kind}/{s}", "full_tick", workload, robot, ctl))
    probed = [
        ProbedPipelineTick(f"hqp/{s}", "phases", workload, robot, {"kind": "hqp", "solver": s})
        for s in names
    ]
    single: list[Candidate] = [
        MinkSolveIk(f"mink/{s}", "single_level", robot, targets, s) for s in ("daqp", "proxqp")
    ]
    for kind, label in (("hqp", "peer2"), ("wqp", "wqp")):
        single += [
            PeerProblem(f"{label}/{s}", "single_level", robot, targets, kind, s) for s in names
        ]
    return full + probed + single


def _floor_calls(workload, robot) -> list[list[tuple]]:
    """The daqp calls of one hqp/daqp-hier pass, grouped per tick."""
    cls = recording_daqp()
    tick = PipelineTick(
        "record",
        "floor",
        workload,
        robot,
        {"kind": "hqp", "solver": "daqp-hier"},
        backend_factory=cls,
    )
    per_tick = []
    for k in range(len(tick.index)):
        cls.calls = []
        tick.run(k)
        per_tick.append(cls.calls)
    return per_tick


def run_bench(
    ticks: int = 2000,
    long_ticks_n: int = 10000,
    rtf_seconds: float = 6.0,
    rtf_repeats: int = 2,
    replay_s: float = 1.0,
    budget_s: float = 20.0,
    seed: int = 0,
    task_path: str | Path = DEFAULT_TASK,
    solvers: list[str] | None = None,
    long_solver: str | None = None,
    progress: Callable[[str], None] | None = None,
    rtf_solver: str | None = None,
    peer_env: str | Path | None = None,
    peer_python: str = "python3.11",
) -> dict[str, Any]:
    """The whole benchmark; returns the JSON-ready result (times in us). ``rtf_solver``:
    the real-time factor also with the task's controller on this backend (the runs
    alternate with the task's own). ``peer_env``: PlaCo (and mink as the yardstick) timed
    in that environment (created with ``peer_python`` if missing), its passes in the same
    random rounds, and its commands compared with ours."""
    from wmm_qp.control.qp import available_solvers
    from wmm_qp.robot import RobotModel
    from wmm_qp.task import load_task

    say = progress or (lambda msg: None)
    # the peer environment first: a bad one fails before minutes of work
    exe = (
        ensure_peer_env(Path(peer_env).expanduser().resolve(), peer_python, say)
        if peer_env
        else None
    )
    task_file = load_task(task_path)  # read once: the file may change during a long run
    robot = RobotModel(task_file.robot_file)
    say(f"recording the workload: {replay_s:g} s of closed loop per scenario at 1 kHz")
    workload = record_workload(task_file, robot, replay_s)
    n_replay = sum(len(s.readings) for s in workload)
    installed = available_solvers()
    names = installed if solvers is None else [s for s in solvers if s in installed]
    candidates = _candidates(workload, robot, names)
    if "daqp-hier" in installed:
        candidates.append(DaqpFloor("daqp-hier", "floor", _floor_calls(workload, robot)))
    timed_s, peer_info = _timed(candidates, workload, robot, exe, ticks, budget_s, seed, say)
    result: dict[str, Any] = {
        "meta": _meta(ticks, n_replay, seed, task_path, names, timed_s, workload),
        **{g: _section(candidates, g) for g in ("full_tick", "single_level", "floor", "peer_env")},
        "phases": {
            n: e.pop("phases", {}) | {"_statuses": e.get("statuses", {})}
            for n, e in _section(candidates, "phases").items()
        },
    }
    if peer_info is not None:
        result["meta"]["peer_env"] = str(peer_env)
        result["peer_commands"] = peer_info
    result["long_ticks"] = _long(result, workload, robot, long_ticks_n, long_solver, say)
    result["rtf"] = _rtf(task_file, robot, rtf_seconds, rtf_repeats, rtf_solver, say)
    result["meta"]["loadavg_end"] = list(os.getloadavg())
    result["ratios"] = report.ratios(result)
    result["targets"] = report.targets(result)
    return result


def _timed(candidates, workload, robot, exe, ticks, budget_s, seed, say) -> tuple:
    """Every candidate timed in random rounds, the peer environment's ticks among them
    (added to ``candidates``; its process closed after): the timed seconds and the peer's
    commands against ours (None without a peer environment)."""
    n_replay = sum(len(s.readings) for s in workload)
    with tempfile.TemporaryDirectory(prefix="wmm_bench_") as tmp:
        peer = None
        if exe is not None:
            peer_targets = ee_targets(workload, robot)
            problem = peer_problem_file(Path(tmp) / "peer_problem.npz", robot, peer_targets)
            peer = PeerProcess(exe, Path(tmp) / "peer_problem.npz")
            candidates += [
                RemoteTick("placo@peer", "peer_env", peer, "placo"),
                RemoteTick("mink@peer/daqp", "peer_env", peer, "mink"),
            ]
        say(f"{len(candidates)} candidates x {ticks} ticks, a pass = {n_replay} replayed ticks")
        t_start = time.perf_counter()
        try:
            time_rounds(candidates, n_replay, ticks, progress=say, budget_s=budget_s, seed=seed)
            timed_s = time.perf_counter() - t_start
            peer_info = None
            if peer is not None:
                peer_info = _peer_commands(peer, problem, candidates, peer_targets)
        finally:
            if peer is not None:
                peer.close()
    return timed_s, peer_info


def _peer_commands(peer: PeerProcess, problem: dict, candidates, targets) -> dict:
    """The peer environment's versions and its commands against ours: PlaCo against
    peer2/daqp-hier (the same two-level problem; ours also has the wheel-speed rows), the
    peer process's mink against this process's (the same library: equal). A peer tick
    that failed its timing (no PlaCo there) is left out."""
    by_name = {c.name: c for c in candidates}
    out: dict[str, Any] = {"versions": peer.ask("versions")}
    for remote, ours_name, key in (
        ("placo@peer", "peer2/daqp-hier", "placo_vs_peer2/daqp-hier"),
        ("mink@peer/daqp", "mink/daqp", "mink@peer_vs_mink"),
    ):
        theirs, ours = by_name.get(remote), by_name.get(ours_name)
        if theirs is None or ours is None or theirs.error or ours.error:
            continue
        dq = []
        for k in range(len(problem["q"])):
            if isinstance(ours, MinkSolveIk):
                dq.append(ours.tick(targets[k][0], ours.se3[k]))
            else:
                ours.run(k)
                dq.append(ours.dq.copy())
        out[key] = compare_commands(dq, peer.ask(f"commands {theirs.remote_name}")["dq"])
    return out


def _section(candidates: list[Candidate], group: str) -> dict[str, Any]:
    out = {}
    for c in candidates:
        if c.group != group:
            continue
        entry = stats_us(c.samples_ns)
        entry["cold"] = stats_us(c.cold_ns)
        entry.update(c.extra())
        if c.error:
            entry["error"] = c.error
        if c.truncated:
            entry["truncated"] = True
        out[c.name] = entry
    return out


def _meta(ticks, n_replay, seed, task_path, names, timed_s, workload) -> dict[str, Any]:
    return {
        "command_ticks": ticks,
        "replay_ticks": n_replay,
        "scenarios": [s.name for s in workload],
        "seed": seed,
        "task": str(task_path),
        "control_dt_s": CONTROL_DT_S,
        "solvers": names,
        "timed_rounds_s": timed_s,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "loadavg_start": list(os.getloadavg()),
        "git": _git(),
        "versions": _versions(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def _long(result, workload, robot, n: int, solver: str | None, say) -> dict | None:
    """``n`` consecutive hqp ticks on the fastest hqp backend (or the one asked for)."""
    hqp = {k: e for k, e in result["full_tick"].items() if k.startswith("hqp/") and e["n"]}
    if solver is None and hqp:
        solver = min(hqp, key=lambda k: hqp[k]["median_us"]).split("/", 1)[1]
    if n <= 0 or solver is None:
        return None
    say(f"{n} consecutive hqp/{solver} ticks")
    cand = PipelineTick(f"hqp/{solver}", "long", workload, robot, {"kind": "hqp", "solver": solver})
    for k in range(len(cand.index)):  # warm-up: one pass
        cand.run(k)
    cand.statuses = {}
    return long_ticks(cand, n)


def _rtf(task_file, robot, seconds, repeats, other_solver, say) -> dict[str, Any]:
    """The closed-loop real-time factor, recording on and off alternately."""
    rtf: dict[str, Any] = {"task": str(task_file.path), "seconds": seconds, "runs": []}
    rtf["solver"] = task_file.controller.solver
    variants = [(None, task_file)]
    if other_solver is not None:
        other = task_file.with_overrides(controller={"solver": other_solver})
        variants.append((other_solver, other))
        rtf["other_solver"] = other_solver
    if seconds <= 0:
        return rtf
    try:
        for rep in range(repeats):
            for recording in (True, False):
                for solver, t in variants:
                    on = "on" if recording else "off"
                    say(f"RTF {seconds} s, recording {on}, {solver or 'task solver'} ({rep + 1})")
                    run = real_time_factor(t, seconds, recording, robot)
                    run["solver"], run["other"] = t.controller.solver, solver is not None
                    rtf["runs"].append(run)
    except Exception as exc:  # keep the tick timings of a long run whatever happens here
        rtf["error"] = f"{type(exc).__name__}: {exc}"
    for recording, key, other in (
        (True, "recording_on", False),
        (False, "recording_off", False),
        (True, "other_recording_on", True),
        (False, "other_recording_off", True),
    ):
        runs = [r for r in rtf["runs"] if r["recording"] is recording and r["other"] is other]
        if runs:
            rtf[key] = {
                k: float(np.median([r[k] for r in runs]))
                for k in ("rtf", "rtf_loop", "tick_median_us")
            }
    return rtf
