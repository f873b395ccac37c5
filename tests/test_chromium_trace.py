"""The Chromium trace summary behind ``benchmarks/serve_web_trace.py`` puts each second
where the trace says it went: a made-up trace, no browser needed."""

from __future__ import annotations

from wmm_qp.records.chromium import trace_summary

T0 = 1_000_000_000.0  # the trace clock (us) at the URL's line


def _x(name: str, pid: int, tid: int, at_s: float, dur_s: float, **args) -> dict:
    return {"ph": "X", "name": name, "pid": pid, "tid": tid, "ts": T0 + at_s * 1e6,
            "dur": dur_s * 1e6, "args": args}  # fmt: skip


def _meta(kind: str, pid: int, tid: int, name: str) -> dict:
    return {"ph": "M", "name": kind, "pid": pid, "tid": tid, "args": {"name": name}}


def _request(name: str, at_s: float, rid: str, url: str = "") -> dict:
    data = {"requestId": rid, "url": url} if url else {"requestId": rid}
    return {"ph": "I", "name": name, "pid": 2, "tid": 2, "ts": T0 + at_s * 1e6,
            "args": {"data": data}}  # fmt: skip


def _trace() -> list[dict]:
    return [
        _meta("process_name", 2, 0, "Renderer"), _meta("thread_name", 2, 2, "CrRendererMain"),
        _meta("process_name", 3, 0, "GPU Process"), _meta("thread_name", 3, 3, "CrGpuMain"),
        _meta("process_name", 4, 0, "Renderer"), _meta("thread_name", 4, 4, "Compositor"),
        _x("ThreadControllerImpl::RunTask", 2, 2, 5.0, 2.0),
        _x("FireAnimationFrame", 2, 2, 5.0, 0.05),
        _x("GLES2::ReadPixels", 2, 2, 5.1, 0.6),
        _x("ThreadControllerImpl::RunTask", 2, 2, 7.0, 1.0),
        _x("FireAnimationFrame", 2, 2, 7.0, 0.02),
        _x("GLES2::ReadPixels", 2, 2, 7.1, 0.7),
        _x("GLES2::ReadPixels", 4, 4, 7.1, 9.0),  # not the page's main thread
        _x("ThreadControllerImpl::RunTask", 3, 3, 5.1, 1.2),
        _x("WebGL", 3, 3, 5.1, 1.1),
        _request("ResourceSendRequest", 1.0, "a", "http://127.0.0.1:9090/re_viewer_bg.wasm"),
        _request("ResourceFinish", 1.8, "a"),
        _request("ResourceSendRequest", 4.5, "b", "http://127.0.0.1:9876/ReadMessages"),
    ]  # fmt: skip


def test_the_summary_attributes_waits_frames_and_requests_to_their_threads():
    s = trace_summary(_trace(), T0)
    assert s["busy_s"] == {"Renderer / CrRendererMain": 3.0, "GPU Process / CrGpuMain": 1.2}
    assert abs(s["renderer_readpixels_s"] - 1.3) < 1e-9  # the compositor's 9 s left out
    assert abs(s["gpu_webgl_s"] - 1.1) < 1e-9
    assert [round(t, 6) for t, _ in s["frames"]] == [5.0, 7.0]
    assert [round(ms, 6) for _, ms in s["frames"]] == [50.0, 20.0]
    wasm, stream = s["requests"]
    assert wasm[0].endswith("re_viewer_bg.wasm") and (wasm[1], wasm[2]) == (1.0, 1.8)
    assert stream[0].endswith("ReadMessages") and stream[2] is None  # still streaming


def test_an_empty_trace_sums_to_nothing():
    s = trace_summary([], T0)
    assert s == {"busy_s": {}, "renderer_readpixels_s": 0.0, "gpu_webgl_s": 0.0,
                 "frames": [], "requests": []}  # fmt: skip
