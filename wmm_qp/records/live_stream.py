"""Where a run's recording is streamed while it runs, besides its file.

``LiveStream("spawn")`` starts a rerun viewer; ``LiveStream("connect", url)`` streams to a
running viewer or gRPC server (``rerun+http://HOST:PORT/proxy``); ``LiveStream("serve")``
hosts a gRPC server on 127.0.0.1 and a web viewer connected to it (``port``: the gRPC
port, ``web_port``: the web viewer's). The stream carries exactly what the file gets
(:class:`wmm_qp.records.recording.Recorder` sends every batch to both), and a viewer that
is slow or goes away never holds the run or the file back. A light module.
"""

from __future__ import annotations

from dataclasses import dataclass

from wmm_qp.errors import WmmError

MODES = ("spawn", "connect", "serve")
URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")


@dataclass(frozen=True)
class LiveStream:
    mode: str
    url: str | None = None
    port: int = 9876
    web_port: int = 9090

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise WmmError(f"live stream mode {self.mode!r}; valid: {', '.join(MODES)}")
        if self.mode == "connect":
            if not self.url or not self.url.startswith(URL_SCHEMES) or "/proxy" not in self.url:
                raise WmmError(
                    f"--connect {self.url!r}: expected a rerun gRPC URL such as"
                    " rerun+http://127.0.0.1:9876/proxy (schemes: " + ", ".join(URL_SCHEMES) + ")"
                )
        for name in ("port", "web_port"):
            value = getattr(self, name)
            if not 0 < int(value) < 65536:
                raise WmmError(f"{name} must be a TCP port (1-65535), got {value}")
