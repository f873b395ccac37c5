"""Every screenshot in docs/screenshots, made again from the current code in one command:

    python docs/screenshots.py [--only TASK,...] [--jobs N] [--logs DIR] [--no-record]

It records every shipped task (``tasks/*.toml``; ``corridor_walk`` also with the paper's
``pinv``, which drives into the wall; ``live.toml`` through ``wmm-qp live`` with scripted
drags), renders each recording's layout at three telling times with ``wmm-qp screenshot``
(rerun's own viewer, headless) into ``docs/screenshots/tasks/``, grabs MuJoCo's window
during the live run, draws ``examples/live_scripted_drag.py``'s figure, and takes headless
Chromium's picture of ``--serve-web`` while a run streams. The PNGs are scaled to 1600 x
900 and reduced to 256 colours (about 150 KB each). Screenshots that nothing makes any
more are removed.

It needs a display for MuJoCo's window and the viewers (an Xvfb server is started on a
free display when ``DISPLAY`` is not set), a Vulkan or GL driver (Mesa's llvmpipe works)
and Debian's ``chromium`` for the last picture (skipped, and said so, without it).
``--no-record`` renders the recordings already in ``--logs`` (default ``logs/docs``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "screenshots"
TASKS_OUT = OUT / "tasks"
SIZE = (1600, 900)
ENV = {**os.environ, "RERUN_ANALYTICS": "false"}
# per recording: the task file, extra run options, and three telling times (s; for the
# oscillating pushes, PEAKS, each moved to the largest force within 0.6 s of it)
SHOTS: dict[str, tuple[str, tuple[str, ...], tuple[float, ...]]] = {
    "admittance_feae": ("admittance_feae", (), (9.0, 21.0, 53.0)),
    "admittance_no_feae": ("admittance_no_feae", (), (9.0, 21.0, 53.0)),
    "campaign": ("campaign", (), (0.5, 2.5, 4.9)),
    "chirp_push": ("chirp_push", (), (6.0, 20.0, 30.0)),
    "corridor_walk": ("corridor_walk", (), (6.0, 16.0, 28.0)),
    "corridor_walk_pinv": ("corridor_walk", ("--controller", "pinv"), (6.0, 16.0, 28.0)),
    "doorway": ("doorway", (), (10.0, 21.0, 33.0)),
    "faults_demo": ("faults_demo", (), (1.15, 3.01, 5.15)),
    "feae_reconfiguration": ("feae_reconfiguration", (), (1.0, 15.0, 45.0)),
    "force_estimation": ("force_estimation", (), (4.0, 14.0, 24.0)),
    "frequency_response": ("frequency_response", (), (10.0, 32.0, 43.0)),
    "guided_walk": ("guided_walk", (), (12.0, 34.0, 50.0)),
    "live": ("live", (), (6.0, 14.0, 19.0)),
    "payload_30n_from_q0": ("payload_30n_from_q0", (), (1.0, 6.0, 15.0)),
    "recorded_push": ("recorded_push", (), (4.0, 8.0, 12.0)),
    "stumble": ("stumble", (), (6.0, 9.0, 14.0)),
    "three_level_stack": ("three_level_stack", (), (2.0, 6.0, 10.0)),
}
PEAKS = ("chirp_push", "frequency_response", "recorded_push")
EXTRAS = ("scripted_drag", "serve_web")  # the pictures besides the tasks' (--only takes them)
LIVE_DRAGS = ("--drag", "2,8,0.06,0,0", "--drag", "10,16,0,0.06,0")  # 6 cm in x, then y
LIVE_S = "20"


def wmm(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "wmm_qp.apps.entry", *args], cwd=ROOT,
                          env=ENV, **kw)  # fmt: skip


def shrink(png: Path, out: Path) -> None:
    """``png`` at SIZE in 256 colours (the text stays sharp enough to read)."""
    from PIL import Image

    with Image.open(png) as im:
        small = im.convert("RGB").resize(SIZE, Image.Resampling.LANCZOS)
    small.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(
        out, optimize=True
    )


def ensure_display() -> subprocess.Popen | None:
    """An Xvfb server on a free display when none is set (DISPLAY is then set here)."""
    if os.environ.get("DISPLAY"):
        return None
    for n in range(40, 90):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1920x1080x24",
                                     "-nolisten", "tcp"], stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL)  # fmt: skip
            time.sleep(1.5)
            ENV["DISPLAY"] = os.environ["DISPLAY"] = f":{n}"
            return proc
    sys.exit("no free X display number for Xvfb")


def record(name: str, logs: Path) -> Path:
    task, extra, _ = SHOTS[name]
    rrd = logs / f"{name}.rrd"
    if name == "live":
        return record_live(rrd)
    done = wmm("run", f"tasks/{task}.toml", *extra, "--rrd", str(rrd), "--overwrite", "--quiet",
               "--json", stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)  # fmt: skip
    if done.returncode not in (0, 1):  # 1: a run stopped by a diverging simulation is kept
        raise RuntimeError(f"{name}: {done.stderr.strip()[-300:]}")
    return rrd


def record_live(rrd: Path) -> Path:
    """``wmm-qp live`` with scripted drags; MuJoCo's window grabbed every second, the frame
    with the most of the push arrow's cyan kept."""
    from PIL import Image, ImageGrab

    proc = subprocess.Popen([sys.executable, "-m", "wmm_qp.apps.entry", "live",
                             "tasks/live.toml", "--duration", LIVE_S, *LIVE_DRAGS, "--rrd",
                             str(rrd), "--overwrite", "--quiet", "--json"], cwd=ROOT, env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    best, best_score = None, -1
    while proc.poll() is None:
        time.sleep(1.0)
        try:
            frame = ImageGrab.grab(xdisplay=os.environ["DISPLAY"]).convert("RGB")
        except OSError:
            continue
        import numpy as np

        hsv = np.asarray(frame.resize((480, 270)).convert("HSV")).reshape(-1, 3).astype(int)
        vivid = (hsv[:, 1] > 100) & (hsv[:, 2] > 80)
        cyan = vivid & (hsv[:, 0] > 120) & (hsv[:, 0] < 145)  # the push arrow (PIL: 0-255)
        score = int(cyan.sum()) * 100000 + len(np.unique(hsv, axis=0))
        if score > best_score:
            best, best_score = frame, score
    if proc.returncode != 0:
        raise RuntimeError(f"live: exit {proc.returncode}")
    if best is not None:
        with tempfile.TemporaryDirectory() as tmp:
            raw = Path(tmp) / "live.png"
            best.save(raw)
            box = best.getbbox()
            if box:
                Image.open(raw).crop(box).save(raw)
            shrink(raw, OUT / "live_push_xvfb.png")
    return rrd


def telling_times(rrd: Path, nominal: tuple[float, ...], within_s: float = 0.6) -> list[float]:
    """Each nominal time moved to the largest true force within ``within_s`` of it (a sine
    or a chirp is caught at a peak, not at a zero crossing), to 0.01 s."""
    import numpy as np

    from wmm_qp.records.reader import read_recording

    log = read_recording(rrd)
    t, f = log["t_s"], np.linalg.norm(np.nan_to_num(log["f_true_world_n"]), axis=1)
    out = []
    for t0 in nominal:
        near = np.flatnonzero(np.abs(t - t0) <= within_s)
        if near.size and f[near].max() > 1.5 and f[near].max() > 1.1 * f[near].min():
            t0 = float(t[near[np.argmax(f[near])]])
        out.append(round(t0, 2))
    return out


def render(name: str, rrd: Path) -> list[Path]:
    times = telling_times(rrd, SHOTS[name][2]) if name in PEAKS else list(SHOTS[name][2])
    made = []
    with tempfile.TemporaryDirectory() as tmp:
        done = wmm("screenshot", str(rrd), "--at", ",".join(f"{t:g}" for t in times), "--out",
                   tmp, "--overwrite", capture_output=True, text=True)  # fmt: skip
        if done.returncode != 0:
            raise RuntimeError(f"{name}: {done.stderr.strip()[-300:]}")
        for t in times:
            png = Path(tmp) / f"{rrd.stem}_t{t:g}s.png"
            out = TASKS_OUT / f"{name}_t{t:g}s.png"
            shrink(png, out)
            made.append(out)
    return made


def scripted_drag_figure() -> Path:
    out = OUT / "live_scripted_drag.png"
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "examples/live_scripted_drag.py", str(out),
                        str(Path(tmp) / "drag.rrd")], cwd=ROOT, env=ENV, check=True,
                       stdout=subprocess.DEVNULL)  # fmt: skip
    return out


def serve_web_picture() -> Path | None:
    """Headless Chromium on --serve-web's printed URL, opened at once while a run streams:
    its first screenshot that shows the layout (wmm_qp.records.chromium)."""
    from wmm_qp.records.chromium import wait_for_layout

    if shutil.which("chromium") is None:
        print("skipped serve_web_chromium.png: no chromium (Debian: apt-get install chromium)")
        return None
    out = OUT / "serve_web_chromium.png"
    with tempfile.TemporaryDirectory() as tmp:
        err_path = Path(tmp) / "run.err"
        with err_path.open("w") as err:
            run = subprocess.Popen([sys.executable, "-m", "wmm_qp.apps.entry", "run",
                                    "tasks/admittance_feae.toml", "--serve-web", "--realtime",
                                    "--duration", "62", "--port", "9871", "--web-port", "9071",
                                    "--rrd", str(Path(tmp) / "web.rrd"), "--quiet", "--json"],
                                   cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL,
                                   stderr=err)  # fmt: skip
        try:
            url = None
            for _ in range(1500):
                lines = [x for x in err_path.read_text().splitlines()
                         if x.startswith("web viewer: ")]  # fmt: skip
                if lines:
                    url = lines[0].split()[2]
                    break
                time.sleep(0.2)
            if url is None:
                raise RuntimeError("--serve-web printed no URL")
            took, png = wait_for_layout(url, 240.0)
            raw = Path(tmp) / "page.png"
            raw.write_bytes(png)
            shrink(raw, out)
            print(
                f"serve_web_chromium.png: the layout showed {took:.0f} s after the URL"
                if took is not None
                else "serve_web_chromium.png: the layout never showed"
            )
        finally:
            run.terminate()
            run.wait(60)
    return out


CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync")  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", help="comma-separated recordings (names of SHOTS) or extras"
                   " (scripted_drag, serve_web); default all")  # fmt: skip
    p.add_argument("--jobs", type=int, default=2, help="runs recorded at once (default 2)")
    p.add_argument("--logs", default="logs/docs", help="folder for the recordings")
    p.add_argument("--no-record", action="store_true", help="render the recordings in --logs")
    args = p.parse_args()
    names = args.only.split(",") if args.only else [*SHOTS, *EXTRAS]
    unknown = sorted(set(names) - set(SHOTS) - set(EXTRAS))
    if unknown:
        sys.exit(f"unknown: {', '.join(unknown)}; valid: {', '.join([*SHOTS, *EXTRAS])}")
    extras = [n for n in names if n in EXTRAS]
    names = [n for n in names if n in SHOTS]
    logs = ROOT / args.logs
    logs.mkdir(parents=True, exist_ok=True)
    TASKS_OUT.mkdir(parents=True, exist_ok=True)
    xvfb = ensure_display()
    made: list[Path] = []
    try:
        # the live run first and alone: its window is grabbed from the display
        if "live" in names and not args.no_record:
            record("live", logs)
        if "live" in names:
            made.append(OUT / "live_push_xvfb.png")  # made by the live run (kept by --no-record)
        others = [n for n in names if n != "live"]
        if args.no_record:
            rrds = {n: logs / f"{n}.rrd" for n in names}
        else:
            with ThreadPoolExecutor(max(1, args.jobs)) as pool:
                rrds = dict(zip(others, pool.map(lambda n: record(n, logs), others), strict=True))
            if "live" in names:
                rrds["live"] = logs / "live.rrd"
        for name in names:
            made += render(name, rrds[name])
            print(f"{name}: {', '.join(str(m.relative_to(ROOT)) for m in made[-3:])}", flush=True)
        if "scripted_drag" in extras:
            made.append(scripted_drag_figure())
        if "serve_web" in extras:
            picture = serve_web_picture()
            if picture is not None:
                made.append(picture)
        if not args.only:
            for stale in set(OUT.rglob("*.png")) - set(made):
                stale.unlink()
                print(f"removed {stale.relative_to(ROOT)} (nothing makes it any more)")
    finally:
        if xvfb is not None:
            xvfb.terminate()
    sizes = [m.stat().st_size for m in made if m.exists()]
    if sizes:
        print(f"{len(sizes)} PNGs, {sum(sizes) / 1e6:.1f} MB, largest {max(sizes) / 1e3:.0f} KB")


if __name__ == "__main__":
    main()
