"""How soon rerun's web viewer shows a streaming run in a real browser: ``wmm-qp run
--serve-web --realtime``, and headless Chromium (Debian's ``chromium``) opening the printed
URL the moment it is printed, a screenshot every second until it shows the layout (or 120
s pass), N tries per tree, for one tree or two side by side (alternating).

    python benchmarks/serve_web_browser.py [N] [--tree DIR ...]

``--tree DIR``: a checkout whose package is run (``python -m wmm_qp.apps.entry`` from DIR);
default this one. Printed per try: the seconds from the URL's line to the layout on the
page, or "never" (the page stayed on rerun's welcome page or an empty canvas), and the
layout's screenshot kept as ``/tmp/serve_web_<tree>_<i>.png``; per tree the count and the
median.
"""

import contextlib
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from wmm_qp.records.chromium import wait_for_layout  # noqa: E402

WAIT_S = 120.0


@contextlib.contextmanager
def streaming_run(tree: Path, port: int, web_port: int):
    """``wmm-qp run --serve-web --realtime`` of admittance_feae from ``tree``: yields the
    URL the moment it is printed (RuntimeError if none comes within 180 s); the run is
    stopped on exit."""
    with tempfile.TemporaryDirectory() as tmp:
        err_path = Path(tmp) / "err"
        with err_path.open("w") as err:
            run = subprocess.Popen([sys.executable, "-m", "wmm_qp.apps.entry", "run",
                                    "tasks/admittance_feae.toml", "--serve-web", "--realtime",
                                    "--duration", "62", "--port", str(port), "--web-port",
                                    str(web_port), "--rrd", f"{tmp}/run.rrd", "--quiet",
                                    "--json"],
                                   cwd=tree, stdout=subprocess.DEVNULL, stderr=err,
                                   env={**os.environ, "RERUN_ANALYTICS": "false"})  # fmt: skip
        try:
            url = None
            deadline = time.monotonic() + 180
            while url is None and time.monotonic() < deadline and run.poll() is None:
                m = re.search(r"^web viewer: (\S+)", err_path.read_text(), re.M)
                url = m.group(1) if m else None
                time.sleep(0.1)
            if url is None:
                raise RuntimeError(f"{tree}: no URL printed")
            yield url
        finally:
            run.terminate()
            run.wait(60)


def one(tree: Path, i: int) -> float | None:
    with streaming_run(tree, 9960 + i % 20, 9560 + i % 20) as url:
        took, png = wait_for_layout(url, WAIT_S)
        Path(f"/tmp/serve_web_{tree.name}_{i}.png").write_bytes(png)
        return took


def main() -> None:
    args = sys.argv[1:]
    n = int(args.pop(0)) if args and args[0].isdigit() else 3
    trees = [Path(a).resolve() for i, a in enumerate(args) if i and args[i - 1] == "--tree"]
    trees = trees or [ROOT]
    results: dict[Path, list[float | None]] = {t: [] for t in trees}
    for i in range(n):
        for tree in trees:
            took = one(tree, i)
            results[tree].append(took)
            shown = f"{took:.1f} s" if took is not None else f"never (in {WAIT_S:g} s)"
            print(f"{tree.name:12s} try {i + 1}: layout on the page {shown} after the URL's line",
                  flush=True)  # fmt: skip
    for tree, got in results.items():
        ok = [t for t in got if t is not None]
        med = f", median {statistics.median(ok):.1f} s" if ok else ""
        print(f"{tree}: the layout showed in {len(ok)} of {n} tries{med}")


if __name__ == "__main__":
    main()
