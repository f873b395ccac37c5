"""``wmm-qp screenshot RUN.rrd --at T1,T2 [--view NAME] [--out DIR]``: the recording's
default layout (or one view) at the given simulation times, as PNG files rendered by the
rerun viewer itself (headless; it needs a Vulkan or GL driver, software ones work, e.g.
Mesa's llvmpipe), once the viewer holds the whole file (it says so on stderr). Where no
viewer can start, or the file does not load whole within ``--timeout``: one line, exit 2,
no picture."""

from __future__ import annotations

import argparse
from pathlib import Path

from wmm_qp.errors import WmmError

MAX_SHOTS = 100
MAX_TIME_S = 86400.0  # a task's longest duration


def _times(text: str) -> list[float]:
    try:
        times = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise WmmError(f"--at {text!r}: expected comma-separated times in s, e.g. 12,50") from None
    if not times or any(not 0 <= t <= MAX_TIME_S for t in times):
        raise WmmError(f"--at {text!r}: expected times from 0 to {MAX_TIME_S:g} s, e.g. 12,50")
    if len(times) > MAX_SHOTS:
        raise WmmError(f"--at: at most {MAX_SHOTS} times (a second of the viewer's each),"
                       f" got {len(times)}")  # fmt: skip
    return times


def _whole_stream(path: str) -> None:
    """A recording whose tail is no stream (zeros after a power cut) is refused: the viewer
    would read all of it; ``inspect`` reads the stream before it."""
    from wmm_qp.records.rrd_extent import CUT, readable_extent

    try:
        span = readable_extent(path)
    except OSError:
        return  # the reader's own one-line refusal follows
    if not span.whole and span.why != CUT and span.end > 0:  # (0: not an .rrd, said next)
        raise WmmError(f"{path}: {span.why} from byte {span.end:,} on ({span.size - span.end:,}"
                       " bytes): the viewer would read all of it; `wmm-qp inspect` reads the"
                       " stream before it")  # fmt: skip


def add_screenshot_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("recording", help="a .rrd file written by `wmm-qp run`")
    p.add_argument("--at", required=True, help="simulation times (s), comma-separated")
    p.add_argument("--view", help="one view by its title (default: the whole layout)")
    p.add_argument("--out", default=".", help="folder for the PNG files (default: here)")
    p.add_argument("--timeout", type=float,
                   help="seconds the viewer gets to hold the whole file (default 120);"
                   " past it: one line, exit 2, no picture")  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="replace existing PNG files")


def cmd_screenshot(args: argparse.Namespace) -> int:
    from wmm_qp.apps.session import say
    from wmm_qp.records.output import check_folder, check_output, safe_stem
    from wmm_qp.records.recording import screenshot_recording

    times = _times(args.at)
    if args.timeout is not None and not args.timeout > 0:
        raise WmmError(f"--timeout needs a number of seconds > 0, got {args.timeout}")
    _whole_stream(args.recording)
    out = Path(args.out)
    check_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    stem = safe_stem(Path(args.recording).stem)
    view = f"_{safe_stem(args.view)}" if args.view else ""
    shots = [(t, out / f"{stem}{view}_t{t:g}s.png") for t in times]
    for _, png in shots:
        check_output(png, overwrite=args.overwrite)
        png.unlink(missing_ok=True)
    wait = {"timeout_s": args.timeout} if args.timeout is not None else {}
    for png in screenshot_recording(args.recording, shots, view=args.view,
                                    loaded=lambda line: say(f"screenshot: {line}"),
                                    **wait):  # fmt: skip
        print(png)
    return 0
