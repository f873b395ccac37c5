"""How ``wmm-qp live`` ends under a display (Xvfb with software GL): N scripted runs in a
row, each one's exit code and the wall time from its last line (on stdout or stderr) to
its exit, for one tree or two side by side (alternating), and whether each recording is
whole once the process is gone.

    DISPLAY=:27 python benchmarks/live_exits.py [N] [--tree DIR ...] [--no-read]

``--tree DIR``: a checkout whose package is run (``python -m wmm_qp.apps.entry`` from DIR,
with DIR's ``.venv`` where it has one); default this one. Each line the run writes is
timestamped as it arrives (a thread per pipe) and the exit is taken from a blocking
``waitpid`` (a thread of its own): the seconds after the last line are the process's end
alone, within a few ms. Printed: per run the code, those seconds and the last line; per
tree the exit codes counted (139 or -11 is a segfault), the median and the largest of
those seconds, and (unless ``--no-read``) how many recordings read back whole with the
tree's own reader (``read_recording_contents``: closed, and every tick of the run in it).
A run still alive ``HANG_S`` after its last line is killed and counted as hung (exit code
"hung").
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HANG_S = 120.0  # a run alive this long after its last line hangs (the old code did, forever)
DURATION_S, DT_S = 3.0, 0.01  # tasks/live.toml's control_dt_s: 300 ticks a run
ARGS = ["live", "tasks/live.toml", "--duration", str(DURATION_S), "--drag", "1,2.5,0.08,0,0",
        "--quiet", "--json", "--overwrite"]  # fmt: skip
# run with a tree's own package: its reader, whatever this one's is
READ = """
import json, sys
from wmm_qp.records.reader import read_recording_contents
for path in sys.argv[1:]:
    try:
        c = read_recording_contents(path)
        t = c.runlog.data["t_s"][: c.runlog.n]
        row = {"n": int(c.runlog.n), "complete": bool(c.complete),
               "t_end_s": float(t[-1]) if len(t) else None}
    except Exception as exc:  # noqa: BLE001 - any failure to read is the answer
        row = {"error": " ".join(str(exc).split())[:200]}
    print(json.dumps({path: row}), flush=True)
"""


def python_of(tree: Path) -> str:
    venv = tree / ".venv" / "bin" / "python"
    return str(venv) if venv.is_file() else sys.executable


class Lines(threading.Thread):
    """Reads one pipe line by line, noting when each arrived; the last one kept."""

    def __init__(self, pipe) -> None:
        super().__init__(daemon=True)
        self.pipe, self.at, self.last = pipe, None, ""

    def run(self) -> None:
        for raw in iter(self.pipe.readline, b""):
            self.at, self.last = time.monotonic(), raw.decode(errors="replace").rstrip()


def one(tree: Path, rrd: Path) -> tuple[int | str, float, str]:
    """One run: its exit code, the seconds from its last line to its exit, that line."""
    cmd = [python_of(tree), "-m", "wmm_qp.apps.entry", *ARGS, "--rrd", str(rrd)]
    proc = subprocess.Popen(cmd, cwd=tree, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "RERUN_ANALYTICS": "false"})  # fmt: skip
    readers = [Lines(proc.stdout), Lines(proc.stderr)]
    exited: list[float] = []
    waiter = threading.Thread(target=lambda: (proc.wait(), exited.append(time.monotonic())),
                              daemon=True)  # fmt: skip
    for t in (*readers, waiter):
        t.start()
    started = time.monotonic()
    while waiter.is_alive():
        waiter.join(0.5)
        seen = [r.at for r in readers if r.at is not None]
        since = max(seen) if seen else started
        if waiter.is_alive() and time.monotonic() - since > HANG_S * (1 if seen else 5):
            proc.kill()
            waiter.join()
            return "hung", time.monotonic() - since, ""
    for r in readers:  # the pipes' ends: every line the process wrote is read
        r.join(5.0)
    end = exited[0]
    last = max((r for r in readers if r.at is not None and r.at <= end),
               key=lambda r: r.at, default=None)  # fmt: skip
    return proc.returncode, end - (last.at if last else end), last.last if last else ""


def read_back(tree: Path, files: list[Path]) -> dict[str, dict]:
    """Each file as the tree's own reader finds it (one process for them all)."""
    done = subprocess.run([python_of(tree), "-c", READ, *map(str, files)], cwd=tree,
                          capture_output=True, text=True,
                          env={**os.environ, "RERUN_ANALYTICS": "false"})  # fmt: skip
    rows = {}
    for line in done.stdout.splitlines():
        if line.startswith("{"):
            rows.update(json.loads(line))
    return rows


def whole(row: dict | None) -> bool:
    """Closed, and every tick of the run in it, the last at the run's end."""
    n = int(round(DURATION_S / DT_S))
    return bool(row and row.get("complete") and row.get("n") == n
                and abs(row.get("t_end_s", -1.0) - (n - 1) * DT_S) < 1e-9)  # fmt: skip


def main() -> None:
    args = sys.argv[1:]
    read = "--no-read" not in args
    args = [a for a in args if a != "--no-read"]
    n = int(args.pop(0)) if args and args[0].isdigit() else 20
    trees = [Path(a).resolve() for i, a in enumerate(args) if i and args[i - 1] == "--tree"]
    trees = trees or [ROOT]
    if not os.environ.get("DISPLAY"):
        sys.exit("needs a display: DISPLAY=:N (Xvfb works)")
    results: dict[Path, list[tuple[int | str, float]]] = {t: [] for t in trees}
    files: dict[Path, list[Path]] = {t: [] for t in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            for k, tree in enumerate(trees):
                rrd = Path(tmp) / f"live_{k}_{i}.rrd"  # one file per tree and run
                code, after, last = one(tree, rrd)
                results[tree].append((code, after))
                files[tree].append(rrd)
                print(f"{tree.name:12s} run {i + 1:2d}: exit {code!s:>4}, {after:6.3f} s after"
                      f" its last line ({last[:40]!r})", flush=True)  # fmt: skip
        rows = {t: read_back(t, files[t]) for t in trees} if read else {}
    for tree, runs in results.items():
        codes = Counter(c for c, _ in runs)
        after = [a for _, a in runs]
        line = (f"{tree}: {n} runs, exit codes {dict(codes)}, from the last line to the exit"
                f" median {statistics.median(after):.3f} s, max {max(after):.3f} s")  # fmt: skip
        if read:
            ok = sum(whole(rows[tree].get(str(f))) for f in files[tree])
            bad = [rows[tree].get(str(f)) for f in files[tree] if not whole(rows[tree].get(str(f)))]
            line += f"; recordings whole after the exit: {ok}/{n}"
            line += f" (first other: {bad[0]})" if bad else ""
        print(line, flush=True)


if __name__ == "__main__":
    main()
