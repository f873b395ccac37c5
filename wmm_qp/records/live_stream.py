"""Where a run's recording is streamed while it runs, besides its file.

``LiveStream("spawn")`` starts a rerun viewer; ``LiveStream("connect", url)`` streams to a
running viewer or gRPC server (``rerun+http://HOST:PORT/proxy``); ``LiveStream("serve")``
hosts a gRPC server on 127.0.0.1 and a web viewer connected to it (``port``: the gRPC
port, ``web_port``: the web viewer's). The stream carries exactly what the file gets
(:class:`wmm_qp.records.recording.Recorder` sends every batch to both), and a viewer that
is slow or goes away never holds the run or the file back. ``announce`` gets the line to
print once the stream is open (the web viewer's URL, printed once its servers listen: a
URL printed before the run started them led nowhere for a while). A light module.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from urllib.parse import urlsplit

from wmm_qp.errors import WmmError

MODES = ("spawn", "connect", "serve")
URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")
# rerun's gRPC client blocks, in native code and deaf to Ctrl-C, until its server answers:
# the run first waits this long for something to listen at the address
CONNECT_WAIT_S = 3.0  # a running viewer or server answers at once
SPAWN_WAIT_S = 20.0  # a viewer just spawned (software rendering starts slowly)


@dataclass(frozen=True)
class LiveStream:
    mode: str
    url: str | None = None
    port: int = 9876
    web_port: int = 9090
    announce: Callable[[str], None] | None = field(default=None, compare=False)

    @property
    def grpc_url(self) -> str:
        """The gRPC server's URL (--spawn, --serve-web: on 127.0.0.1)."""
        return f"rerun+http://127.0.0.1:{self.port}/proxy"

    @property
    def web_url(self) -> str:
        """The page of --serve-web's viewer, connected to its gRPC server."""
        return f"http://127.0.0.1:{self.web_port}/?url=rerun%2Bhttp://127.0.0.1:{self.port}/proxy"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise WmmError(f"live stream mode {self.mode!r}; valid: {', '.join(MODES)}")
        if self.mode == "connect":
            if not self.url or not self.url.startswith(URL_SCHEMES) or "/proxy" not in self.url:
                raise WmmError(
                    f"--connect {self.url!r}: expected a rerun gRPC URL such as"
                    " rerun+http://127.0.0.1:9876/proxy (schemes: " + ", ".join(URL_SCHEMES) + ")"
                )
        if self.mode == "spawn" and not _has_display():
            raise WmmError(
                "--spawn opens a viewer window and there is no display (DISPLAY is not set;"
                " Xvfb works); stream to a browser with --serve-web, or to a viewer elsewhere"
                " with --connect"
            )
        for name in ("port", "web_port"):
            value = getattr(self, name)
            if not 0 < int(value) < 65536:
                raise WmmError(f"{name} must be a TCP port (1-65535), got {value}")


def _has_display() -> bool:
    """Whether a window can open: always off Linux; on Linux, an X or Wayland display."""
    if not sys.platform.startswith("linux"):
        return True
    return any(os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def wait_listening(url: str, timeout_s: float) -> None:
    """Return once something accepts TCP connections at ``url``'s host and port; WmmError
    after ``timeout_s`` (nothing listens: a wrong port, a viewer that did not start)."""
    parts = urlsplit(url)
    host = parts.hostname or "127.0.0.1"
    port = parts.port or (443 if parts.scheme.endswith("https") else 9876)
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with socket.create_connection((host, port), timeout=1.0):
                return
        except OSError as exc:
            if time.monotonic() >= deadline:
                raise WmmError(f"nothing listens at {host}:{port} ({exc.strerror or exc})") from exc
        time.sleep(0.1)
