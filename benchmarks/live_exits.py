"""How ``wmm-qp live`` ends under a display (Xvfb with software GL): N scripted runs in a
row, each one's exit code and the wall time from its last line ("recording: ...") to its
exit, for one tree or two side by side (alternating).

    DISPLAY=:27 python benchmarks/live_exits.py [N] [--tree DIR ...]

``--tree DIR``: a checkout whose package is run (``python -m wmm_qp.apps.entry`` from DIR,
with DIR's ``.venv`` where it has one); default this one. Printed: per run the code and
the seconds after the last line; per tree the exit codes counted (139 is a segfault) and
the median of those seconds. A run still alive ``HANG_S`` after its last line is killed
and counted as hung (exit code "hung").
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HANG_S = 120.0  # a run alive this long after its last line hangs (the old code did, forever)
ARGS = ["live", "tasks/live.toml", "--duration", "3", "--drag", "1,2.5,0.08,0,0",
        "--quiet", "--json", "--overwrite"]  # fmt: skip


def one(tree: Path, rrd: Path) -> tuple[int | str, float]:
    venv = tree / ".venv" / "bin" / "python"
    python = str(venv) if venv.is_file() else sys.executable
    cmd = [python, "-m", "wmm_qp.apps.entry", *ARGS, "--rrd", str(rrd)]
    with tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(cmd, cwd=tree, stdout=subprocess.DEVNULL, stderr=err,
                                env={**os.environ, "RERUN_ANALYTICS": "false"})  # fmt: skip
        last_line_at = None
        started = time.monotonic()
        while proc.poll() is None:
            if last_line_at is None:
                err.seek(0)
                if "recording:" in err.read():
                    last_line_at = time.monotonic()
            if time.monotonic() - (last_line_at or started) > HANG_S * (1 if last_line_at else 5):
                proc.kill()
                proc.wait()
                return "hung", time.monotonic() - (last_line_at or started)
            time.sleep(0.05)
        end = time.monotonic()
    return proc.returncode, end - (last_line_at or end)


def main() -> None:
    args = sys.argv[1:]
    n = int(args.pop(0)) if args and args[0].isdigit() else 20
    trees = [Path(a).resolve() for i, a in enumerate(args) if i and args[i - 1] == "--tree"]
    trees = trees or [ROOT]
    if not os.environ.get("DISPLAY"):
        sys.exit("needs a display: DISPLAY=:N (Xvfb works)")
    results: dict[Path, list[tuple[int | str, float]]] = {t: [] for t in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            for tree in trees:
                code, after = one(tree, Path(tmp) / f"live_{i}.rrd")
                results[tree].append((code, after))
                print(f"{tree.name:12s} run {i + 1:2d}: exit {code!s:>4}, {after:6.2f} s after"
                      " its last line", flush=True)  # fmt: skip
    for tree, rows in results.items():
        codes = Counter(c for c, _ in rows)
        med = statistics.median(a for _, a in rows)
        print(f"{tree}: {n} runs, exit codes {dict(codes)}, median {med:.2f} s from the last"
              " line to the exit")  # fmt: skip


if __name__ == "__main__":
    main()
