"""Where the seconds go between ``wmm-qp run --serve-web``'s URL line and the layout on
the page in headless Chromium: the same run and browser as ``serve_web_browser.py``, with
Chromium's own trace recorded from the page's start to the layout (or 60 s).

    python benchmarks/serve_web_trace.py [N] [--tree DIR]

Printed per try, in seconds after the URL's line (Chromium's trace clock is the same
monotonic clock): the viewer's files requested and received, the gRPC stream's request,
the first screenshot of rerun's welcome page and of the layout; the animation frames from
the stream's request to the layout (count, median spacing, median JavaScript/WebAssembly
ms per frame); the seconds the renderer's main thread waited for WebGL frames to be drawn
and read back (``GLES2::ReadPixels``: software compositing with SwiftShader) and the GPU
process spent executing WebGL; the busiest threads. The trace is kept as
``/tmp/serve_web_trace_<i>.json``.
"""

import json
import statistics
import sys
import time
from pathlib import Path
from urllib.parse import urlsplit

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from serve_web_browser import streaming_run  # noqa: E402

from wmm_qp.records.chromium import (  # noqa: E402
    LAYOUT_COLOURS,
    HeadlessPage,
    colours,
    trace_summary,
)

WAIT_S = 60.0


def one(tree: Path, i: int) -> None:
    with streaming_run(tree, 9940 + i % 20, 9540 + i % 20) as url:
        t0 = time.monotonic()
        page = HeadlessPage(url, timeout_s=WAIT_S)
        shots: list[tuple[float, int]] = []
        try:
            page.start_trace()
            while time.monotonic() - t0 < WAIT_S:
                time.sleep(1.0)
                n = colours(page.screenshot())
                shots.append((time.monotonic() - t0, n))
                if n >= LAYOUT_COLOURS:
                    break
            events = page.stop_trace()
        finally:
            page.close()
    Path(f"/tmp/serve_web_trace_{i}.json").write_text(json.dumps(events))
    report(trace_summary(events, t0 * 1e6), shots)


def report(s: dict, shots: list[tuple[float, int]]) -> None:
    for url, start, end in s["requests"]:
        if "127.0.0.1" in url:
            done = f"received {end:5.2f} s" if end is not None else "open (a stream)"
            print(f"  request {start:5.2f} s, {done}: {urlsplit(url).path[-70:]}")
    welcome = next((t for t, n in shots if 300 <= n < LAYOUT_COLOURS), None)
    layout = next((t for t, n in shots if n >= LAYOUT_COLOURS), None)

    def at(t: float | None) -> str:
        return "never" if t is None else f"{t:.1f} s"

    print(f"  screenshots: welcome page (or an empty layout) first at {at(welcome)},"
          f" layout at {at(layout)} ({len(shots)} taken)")  # fmt: skip
    grpc = [start for url, start, _ in s["requests"] if "MessageProxyService" in url]
    if grpc and layout is not None:
        frames = [(t, ms) for t, ms in s["frames"] if grpc[0] <= t <= layout]
        gaps = [b[0] - a[0] for a, b in zip(frames, frames[1:], strict=False)]
        if len(gaps) > 1:
            script_ms = statistics.median(ms for _, ms in frames)
            print(f"  {len(frames)} frames from the stream's request to the layout:"
                  f" median {statistics.median(gaps):.2f} s apart,"
                  f" {script_ms:.0f} ms of script each")  # fmt: skip
    print(f"  renderer main thread waiting for WebGL frames (ReadPixels):"
          f" {s['renderer_readpixels_s']:.1f} s; GPU process executing WebGL:"
          f" {s['gpu_webgl_s']:.1f} s")  # fmt: skip
    for who, busy in list(s["busy_s"].items())[:5]:
        print(f"  busy {busy:5.1f} s  {who}")


def main() -> None:
    args = sys.argv[1:]
    n = int(args.pop(0)) if args and args[0].isdigit() else 1
    tree = Path(args[args.index("--tree") + 1]).resolve() if "--tree" in args else ROOT
    for i in range(n):
        print(f"{tree.name} try {i + 1}:", flush=True)
        one(tree, i)


if __name__ == "__main__":
    main()
