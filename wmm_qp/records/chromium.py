"""A page in headless Chromium, driven over the DevTools protocol on a pipe: how the
``--serve-web`` viewer is checked in a real browser (Debian's ``chromium``).

Chromium's ``--screenshot`` takes its picture at the page's load event, before rerun's web
viewer has loaded its WebAssembly (a dark, empty canvas), so the page is driven instead:
``--remote-debugging-pipe`` reads JSON commands, each ended by a NUL byte, on file
descriptor 3 and writes the answers on 4 (no port, no extra package). :class:`HeadlessPage`
opens a page and takes screenshots; :func:`colours` tells rerun's layout (thousands of
colours) from its welcome page (a few hundred) and an empty canvas (a handful).
:func:`trace_summary` reads a Chromium trace (``Tracing.start`` through
:meth:`HeadlessPage.call`) into where the page's seconds went
(``benchmarks/serve_web_trace.py``).
"""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
import subprocess
import tempfile
import time
from collections import Counter, deque
from pathlib import Path
from typing import Any

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update",
         "--disable-sync")  # fmt: skip
LAYOUT_COLOURS = 1500  # rerun's layout at 320 x 180 has about 3000; its welcome page 500
# the trace's categories that name the page's tasks, its frames, WebGL and the network
TRACE_CATEGORIES = ("toplevel", "devtools.timeline", "disabled-by-default-devtools.timeline",
                    "gpu", "cc", "blink", "v8.execute", "loading")  # fmt: skip


def colours(png: bytes) -> int:
    """Distinct colours of a screenshot scaled to 320 x 180."""
    from PIL import Image

    with Image.open(io.BytesIO(png)) as im:
        return len(im.convert("RGB").resize((320, 180)).getcolors(320 * 180) or ())


class HeadlessPage:
    """``HeadlessPage(url, width, height)`` starts Chromium with a fresh profile on
    ``url`` (its first page: a navigation, or a tab opened later, drew no frames or lost
    its session); ``screenshot()`` (PNG bytes), ``close()``. Raises RuntimeError where no
    ``chromium`` is installed or it does not answer."""

    def __init__(self, url: str, width: int = 1600, height: int = 900,
                 timeout_s: float = 120.0) -> None:  # fmt: skip
        exe = shutil.which("chromium")
        if exe is None:
            raise RuntimeError("no chromium (Debian: apt-get install chromium)")
        self.timeout_s = timeout_s
        self._profile = tempfile.mkdtemp(prefix="wmm-qp-chromium-")
        to_chrome_r, self._to_chrome = os.pipe()
        self._from_chrome, from_chrome_w = os.pipe()

        def fds() -> None:  # in the child: its fd 3 reads our commands, fd 4 writes answers
            os.dup2(to_chrome_r, 3)
            os.dup2(from_chrome_w, 4)

        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self._profile}", f"--window-size={width},{height}",
             "--remote-debugging-pipe", url],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=fds,
            pass_fds=(3, 4, to_chrome_r, from_chrome_w),  # 3, 4: made by fds(), kept
        )  # fmt: skip
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buf = b""
        self._id = 0
        self._session: str | None = None
        # the protocol's events (enabled domains, Tracing.tracingComplete), newest kept
        self.events: deque[dict] = deque(maxlen=10_000)
        try:
            targets = self._call("Target.getTargets")["targetInfos"]
            target = next(t["targetId"] for t in targets if t["type"] == "page")
            self._session = self._call("Target.attachToTarget", targetId=target,
                                       flatten=True)["sessionId"]  # fmt: skip
        except BaseException:
            self.close()
            raise

    def call(self, method: str, *, browser: bool = False, **params: Any) -> dict:
        """One DevTools command: to the page's session, or with ``browser`` to the
        browser itself (``Tracing``, ``IO``: browser-wide domains)."""
        return self._call(method, browser=browser, **params)

    def _call(self, method: str, *, browser: bool = False, **params: Any) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if self._session is not None and not browser and not method.startswith("Target."):
            msg["sessionId"] = self._session
        os.write(self._to_chrome, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout_s
        while True:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                answer = json.loads(raw)
                if answer.get("id") == self._id:
                    if "error" in answer:
                        raise RuntimeError(f"chromium: {method}: {answer['error']}")
                    return answer.get("result", {})
                if "method" in answer:
                    self.events.append(answer)
            if time.monotonic() > deadline or self.proc.poll() is not None:
                raise RuntimeError(f"chromium did not answer {method} in {self.timeout_s:g} s")
            chunk = os.read(self._from_chrome, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed its pipe")
            self._buf += chunk

    def start_trace(self, categories: tuple[str, ...] = TRACE_CATEGORIES) -> None:
        """Start Chromium's tracing (every process); :meth:`stop_trace` returns it."""
        self.call("Tracing.start", browser=True, transferMode="ReturnAsStream",
                  traceConfig={"includedCategories": list(categories)})  # fmt: skip

    def stop_trace(self) -> list[dict]:
        """The trace's events since :meth:`start_trace` (read back through the IO domain)."""
        self.call("Tracing.end", browser=True)
        deadline = time.monotonic() + self.timeout_s
        handle = None
        while handle is None:
            done = [e for e in self.events if e["method"] == "Tracing.tracingComplete"]
            if done:
                handle = done[-1]["params"]["stream"]
            elif time.monotonic() > deadline:
                raise RuntimeError("chromium did not complete its trace")
            else:
                self.call("Target.getTargets")  # reads what Chromium sent meanwhile
        parts = []
        while True:
            got = self.call("IO.read", browser=True, handle=handle, size=1 << 22)
            data = got.get("data", "")
            parts.append(base64.b64decode(data).decode() if got.get("base64Encoded") else data)
            if got.get("eof"):
                break
        self.call("IO.close", browser=True, handle=handle)
        text = "".join(parts)
        loaded = json.loads(text) if text.strip() else []
        return loaded["traceEvents"] if isinstance(loaded, dict) else loaded

    def screenshot(self) -> bytes:
        return base64.b64decode(self._call("Page.captureScreenshot", format="png")["data"])

    def close(self) -> None:
        try:
            self.proc.terminate()
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        finally:
            for fd in (self._to_chrome, self._from_chrome):
                try:
                    os.close(fd)
                except OSError:
                    pass
            shutil.rmtree(self._profile, ignore_errors=True)


def wait_for_layout(url: str, timeout_s: float, every_s: float = 1.0
                    ) -> tuple[float | None, bytes]:  # fmt: skip
    """Open ``url`` and take a screenshot every ``every_s`` until it shows a layout
    (:data:`LAYOUT_COLOURS`); (seconds from Chromium's start it took, or None past
    ``timeout_s``; the last screenshot)."""
    start = time.monotonic()
    page = HeadlessPage(url, timeout_s=timeout_s)
    png = b""
    try:
        while time.monotonic() - start < timeout_s:
            time.sleep(every_s)
            try:
                png = page.screenshot()  # a page busy loading answers late, not never
            except RuntimeError:
                break
            if colours(png) >= LAYOUT_COLOURS:
                return time.monotonic() - start, png
    finally:
        page.close()
    return None, png


def trace_summary(events: list[dict], t0_us: float) -> dict[str, Any]:
    """Where a page's seconds went, from a Chromium trace (``t0_us``: the trace's clock
    at time zero, e.g. the first event): ``busy_s`` (thread: seconds of tasks, by
    "process / thread"), ``renderer_readpixels_s`` (the page's main thread waiting for a
    WebGL frame to be drawn and read back: software compositing, SwiftShader),
    ``gpu_webgl_s`` (the GPU process executing WebGL), ``frames`` (animation frames, each
    with its start in s and its JavaScript/WebAssembly ms) and ``requests`` (the page's
    requests: url, start and finish in s)."""
    names: dict[tuple, str] = {}
    for e in events:
        if e.get("ph") == "M" and e.get("name") in ("thread_name", "process_name"):
            key = (e["pid"], e["tid"] if e["name"] == "thread_name" else None)
            names[key] = e["args"]["name"]

    def who(e: dict) -> str:
        pid, tid = e["pid"], e["tid"]
        return f"{names.get((pid, None), pid)} / {names.get((pid, tid), tid)}"

    busy: Counter[str] = Counter()
    readpixels = webgl = 0.0
    frames: list[tuple[float, float]] = []
    sent: dict[str, tuple[str, float]] = {}
    requests: list[tuple[str, float, float | None]] = []
    for e in events:
        if e.get("ph") != "X" and e.get("name") not in ("ResourceSendRequest", "ResourceFinish"):
            continue
        name, dur_s = e.get("name"), e.get("dur", 0) / 1e6
        at_s = (e.get("ts", t0_us) - t0_us) / 1e6
        if name == "ThreadControllerImpl::RunTask":
            busy[who(e)] += dur_s
        elif name == "GLES2::ReadPixels" and who(e).endswith("/ CrRendererMain"):
            readpixels += dur_s
        elif name == "WebGL" and who(e).endswith("/ CrGpuMain"):
            webgl += dur_s
        elif name == "FireAnimationFrame":
            frames.append((at_s, dur_s * 1e3))
        elif name == "ResourceSendRequest":
            data = e.get("args", {}).get("data", {})
            sent[data.get("requestId", "")] = (data.get("url", ""), at_s)
        elif name == "ResourceFinish":
            rid = e.get("args", {}).get("data", {}).get("requestId", "")
            if rid in sent:
                url, start = sent.pop(rid)
                requests.append((url, start, at_s))
    requests += [(url, start, None) for url, start in sent.values()]  # still open (a stream)
    return {"busy_s": dict(busy.most_common()), "renderer_readpixels_s": readpixels,
            "gpu_webgl_s": webgl, "frames": sorted(frames),
            "requests": sorted(requests, key=lambda r: r[1])}  # fmt: skip


def save(png: bytes, path: Path) -> Path:
    path.write_bytes(png)
    return path
