"""The text overlay of MuJoCo's viewer in ``wmm-qp live``, updated from a thread of its own.

``Handle.set_texts`` waits until the viewer has drawn a frame with the text (0.4 s per
call with software GL under Xvfb): called from the run's tick it held the loop back 25
times over. :class:`TextOverlay` keeps the latest text and hands it to the viewer every
``period_s`` from its own thread; the tick only stores it.
"""

from __future__ import annotations

import threading


class TextOverlay:
    """``show((left, right))`` stores the overlay's two text columns (MuJoCo's text1 and
    text2, rows split by newlines); ``stop()`` ends the thread (before the viewer closes)."""

    def __init__(self, viewer, period_s: float = 0.25) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.viewer, self.period_s = viewer, float(period_s)
        self._text: tuple[str, str] | None = None
        self._shown: tuple[str, str] | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="wmm-qp overlay", daemon=True)
        self._thread.start()

    def show(self, text: tuple[str, str]) -> None:
        with self._lock:
            self._text = text

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            with self._lock:
                text = self._text
            if text is None or text == self._shown:
                continue
            try:
                self.viewer.set_texts((None, None, *text))
            except Exception:  # noqa: BLE001 - the viewer went away: nothing to show on
                return
            self._shown = text

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        self._thread.join(timeout_s)
