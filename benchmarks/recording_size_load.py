"""Recording size per simulated second and load time, an old commit's recording against the
working tree's, side by side.

    python benchmarks/recording_size_load.py OLD_REV [TASK] [SECONDS] [REPEATS]
    python benchmarks/recording_size_load.py --files OLD.rrd NEW.rrd [REPEATS]

The first form records TASK (default admittance_feae.toml, its whole duration unless
SECONDS) once with the old commit's tree (``git archive`` into a temporary folder, run with
``PYTHONPATH`` on it) and once with the working tree. Printed per recording: bytes, the
simulated seconds it holds, bytes per simulated second, the chunk count of ``rerun rrd
stats``; then, alternating old and new ``REPEATS`` times (default 3): the wall time of
``rerun rrd verify`` (rerun loads every chunk into a store, as its viewer does when it
opens a file) and, where a display is set (``$DISPLAY``, e.g. Xvfb with software Vulkan),
of ``rerun FILE --screenshot-to`` (the viewer started, the file loaded, a frame drawn);
medians and new/old.
"""

import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RERUN = Path(sys.executable).parent / "rerun"
ENV = {**os.environ, "RERUN_ANALYTICS": "false"}


def record(root: Path, task: str, seconds: str | None, out: Path) -> Path:
    cmd = [sys.executable, "-m", "wmm_qp.apps.entry", "run", str(ROOT / "tasks" / task),
           "--rrd", str(out), "--overwrite", "--quiet", "--json"]  # fmt: skip
    if seconds:
        cmd += ["--duration", seconds]
    subprocess.run(cmd, env={**ENV, "PYTHONPATH": str(root)}, cwd=root, check=True,
                   stdout=subprocess.DEVNULL)  # fmt: skip
    return out


def sim_seconds(path: Path) -> float:
    out = subprocess.run(
        [sys.executable, "-m", "wmm_qp.apps.entry", "inspect", str(path), "--json"],
        capture_output=True,
        text=True,
        check=True,
        env=ENV,
    )
    return float(json.loads(out.stdout)["duration_s"])


def chunks(path: Path) -> int:
    out = subprocess.run([str(RERUN), "rrd", "stats", str(path)], capture_output=True,
                         text=True, env=ENV).stdout  # fmt: skip
    m = re.search(r"num_chunks = ([\d\s\u202f\u00a0]+)\n", out)
    return int(re.sub(r"\D", "", m.group(1))) if m else -1


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   timeout=600)  # fmt: skip
    return time.perf_counter() - t0


def main() -> None:
    args = sys.argv[1:]
    work = Path(tempfile.mkdtemp(prefix="wmm_rec_size_"))
    if args and args[0] == "--files":
        old, new = Path(args[1]), Path(args[2])
        repeats = int(args[3]) if len(args) > 3 else 3
    else:
        rev = args[0] if args else "main"
        task = args[1] if len(args) > 1 else "admittance_feae.toml"
        seconds = args[2] if len(args) > 2 else None
        repeats = int(args[3]) if len(args) > 3 else 3
        tree = work / "old"
        tree.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True,
                                 check=True).stdout  # fmt: skip
        subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
        # the whole recorded run (set-up, the loop with its recorder, the close), one each
        t0 = time.perf_counter()
        old = record(tree, task, seconds, work / "old.rrd")
        t1 = time.perf_counter()
        new = record(ROOT, task, seconds, work / "new.rrd")
        t2 = time.perf_counter()
        print(f"recorded run (wall): old {t1 - t0:.1f} s, new {t2 - t1:.1f} s,"
              f" new/old {(t2 - t1) / (t1 - t0):.2f}", flush=True)  # fmt: skip
    rows = {}
    for label, path in (("old", old), ("new", new)):
        size, sim = path.stat().st_size, sim_seconds(path)
        rows[label] = {"bytes": size, "sim_s": sim, "bytes_per_sim_s": size / sim,
                       "chunks": chunks(path), "verify_s": [], "viewer_s": []}  # fmt: skip
    display = bool(os.environ.get("DISPLAY"))
    for _ in range(repeats):
        for label, path in (("old", old), ("new", new)):
            rows[label]["verify_s"].append(timed([str(RERUN), "rrd", "verify", str(path)]))
            if display:
                shot = work / f"{label}.png"
                rows[label]["viewer_s"].append(
                    timed(
                        [
                            str(RERUN),
                            str(path),
                            "--window-size",
                            "1600x1000",
                            "--screenshot-to",
                            str(shot),
                        ]
                    )
                )
    for label, r in rows.items():
        viewer = f"{statistics.median(r['viewer_s']):.2f}" if r["viewer_s"] else "-"
        print(
            f"{label}: {r['bytes'] / 1e6:.2f} MB, {r['sim_s']:.1f} sim s,"
            f" {r['bytes_per_sim_s'] / 1e3:.0f} kB per sim s, {r['chunks']} chunks,"
            f" rrd verify {statistics.median(r['verify_s']):.2f} s, viewer {viewer} s"
        )
    o, n = rows["old"], rows["new"]
    ratio = {
        "bytes_per_sim_s": n["bytes_per_sim_s"] / o["bytes_per_sim_s"],
        "chunks": n["chunks"] / o["chunks"],
        "verify": statistics.median(n["verify_s"]) / statistics.median(o["verify_s"]),
    }
    if display:
        ratio["viewer"] = statistics.median(n["viewer_s"]) / statistics.median(o["viewer_s"])
    print("new/old: " + ", ".join(f"{k} {v:.2f}" for k, v in ratio.items()))


if __name__ == "__main__":
    main()
