"""PNG screenshots of a recording, rendered by rerun's own viewer, headless.

:func:`screenshot_recording` starts a viewer (``ViewerClient.spawn(headless=True)``: it
needs a Vulkan or GL driver, software ones work, e.g. Mesa's llvmpipe), opens the file,
waits until the viewer holds all of it, then sets the time cursor and saves the viewer's
own screenshot for each time (grabbing an X window gives black with Vulkan). A viewer
that does not hold the whole file within ``timeout_s`` fails in one line, naming how much
it had: a picture of a half-loaded recording is never saved.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from wmm_qp.errors import RecordingError
from wmm_qp.records.rrd import SIM_TIME, TICK, check_header, one_line, rr

LOAD_TIMEOUT_S = 120.0  # a 60 s run loads in about 10 s under software rendering
POLL_S = 0.5
PAINT_S = 0.5  # after a time change: the tracked camera and the plots' cursors move
SHOW_TIMEOUT_S = 20.0  # a tab brought to the front is shown by then


@dataclass(frozen=True)
class Extent:
    """How much of a recording there is: the entities and the last tick and time."""

    entities: int
    ticks: int
    t_end_s: float

    def describe(self) -> str:
        return f"0-{self.t_end_s:.2f} s ({self.ticks} ticks, {self.entities} entities)"


def recording_extent(path: Path) -> Extent:
    """The extent of a recording, from the file (rerun's local server, 127.0.0.1)."""
    from wmm_qp.records.scratch import private_tmpdir

    try:
        with private_tmpdir("extent"):
            with rr.server.Server(host="127.0.0.1", datasets={"runs": [str(path)]}) as server:
                dataset = server.client().get_dataset("runs")
                entities = {c.entity_path for c in dataset.schema().component_columns()}
                table = dataset.filter_contents(["/runlog/t_s"]).reader(index=TICK).to_arrow_table()
    except Exception as exc:  # noqa: BLE001 - rerun raises its own types
        raise RecordingError(path, f"unreadable recording: {one_line(exc)}") from exc
    t = table.column(SIM_TIME).to_pylist() if SIM_TIME in table.column_names else []
    t_end = max((v.total_seconds() if hasattr(v, "total_seconds") else float(v) for v in t),
                default=0.0)  # fmt: skip
    return Extent(entities=len(entities), ticks=table.num_rows, t_end_s=float(t_end))


def _viewer_extent(viewer) -> Extent | None:
    """What the viewer holds of its active recording, or None while it is still loading."""
    state = viewer.get_state()
    if state.loading or not state.recordings:
        return None
    rec = next((r for r in state.recordings if r.store_id == state.active_recording),
               state.recordings[0])  # fmt: skip
    ranges = {tl.name: tl for tl in rec.timelines}
    if SIM_TIME not in ranges or ranges[SIM_TIME].end is None or TICK not in ranges:
        return None
    schema = viewer.get_recording_schema(rec.store_id, paths_only=True)
    return Extent(entities=len(schema.entities), ticks=int(ranges[TICK].end or 0) + 1,
                  t_end_s=ranges[SIM_TIME].end * 1e-9)  # fmt: skip


def _wait_loaded(viewer, want: Extent, timeout_s: float, path: Path) -> float:
    """Wait until the viewer holds every entity up to the last tick (twice in a row);
    returns the seconds it took."""
    start = time.monotonic()
    seen, last = None, None
    while True:
        seen = _viewer_extent(viewer)
        whole = (seen is not None and seen.ticks >= want.ticks and seen.entities >= want.entities
                 and seen.t_end_s >= want.t_end_s - 1e-6)  # fmt: skip
        if whole and last == seen:
            return time.monotonic() - start
        last = seen if whole else None
        if time.monotonic() - start > timeout_s:
            had = seen.describe() if seen is not None else "nothing yet"
            raise RecordingError(
                path,
                f"the viewer held {had} of {want.describe()} after"
                f" {timeout_s:g} s; no screenshot saved (--timeout)",
            )
        time.sleep(POLL_S)


def _show_tab(viewer, view_id: str) -> None:
    """Make the tab that holds the view the one shown: the viewer draws (and screenshots)
    only the shown tab of a container."""
    doc = viewer.get_blueprint(of="recording").blueprint
    target = f"view/{view_id}"
    changed = False
    for entry in doc.values():
        tabs = entry.get("ContainerBlueprint") if isinstance(entry, dict) else None
        if not tabs:
            continue
        contents = [str(c).lstrip("/") for c in tabs.get("contents", ())]
        if target in contents and str(tabs.get("active_tab", "")).lstrip("/") != target:
            tabs["active_tab"] = tabs["contents"][contents.index(target)]
            changed = True
    if changed:
        viewer.set_blueprint(doc, of="recording")


def _save(viewer, out: Path, view_id: str | None) -> None:
    """The viewer's screenshot of the layout, or of one view once it is drawn (a tab just
    brought to the front is drawn from the viewer's next frames on)."""
    deadline = time.monotonic() + SHOW_TIMEOUT_S
    while True:
        try:
            viewer.save_screenshot(str(out.resolve()), view_id=view_id)
            return
        except Exception as exc:  # noqa: BLE001 - rerun's own types
            if view_id is None or "not found" not in str(exc) or time.monotonic() > deadline:
                raise
        time.sleep(POLL_S)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _spawn(path: Path):
    import rerun.experimental as rrx

    exe = Path(sys.executable).parent / "rerun"
    saved = os.dup(2)  # the viewer's own log lines would flood the terminal
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        return rrx.ViewerClient.spawn(
            headless=True, port=_free_port(), hide_welcome_screen=True, detach_process=False,
            executable_path=str(exe) if exe.is_file() else None,
        )  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - rerun raises its own types
        raise RecordingError(path, f"no rerun viewer could start: {one_line(exc)}") from exc
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def screenshot_recording(
    path: str | Path,
    shots: list[tuple[float, Path]],
    *,
    view: str | None = None,
    timeout_s: float = LOAD_TIMEOUT_S,
    loaded: Callable[[str], None] | None = None,
) -> list[Path]:
    """PNG screenshots of a recording's layout (or of the view named ``view``) at the
    given simulation times (``shots``: (time in s, PNG path)), once the viewer holds the
    whole file; ``loaded`` gets a line saying so. Raises :class:`RecordingError` (one
    line) where no viewer can start, the file does not load whole within ``timeout_s``,
    a time is past the recording's end, or the view does not exist (the layout's views
    are listed)."""
    path = Path(path)
    check_header(path)
    want = recording_extent(path)
    late = [t for t, _ in shots if t > want.t_end_s + 1e-9]
    if late:
        raise RecordingError(path, f"--at {late[0]:g} s is past the recording's end"
                                   f" ({want.t_end_s:.2f} s)")  # fmt: skip
    viewer = _spawn(path)
    written = []
    try:
        viewer.open(str(path.resolve()))
        took = _wait_loaded(viewer, want, timeout_s, path)
        if loaded is not None:
            loaded(f"the viewer holds the whole recording, {want.describe()}, in {took:.1f} s")
        view_id = None
        if view is not None:
            views = {v.name: v.view_id for v in viewer.get_state().views}
            if view not in views:
                names = ", ".join(repr(n) for n in sorted(views))
                raise RecordingError(path, f"no view named {view!r}; views: {names}")
            view_id = views[view]
            _show_tab(viewer, view_id)
        for t_s, out in shots:
            viewer.set_time(SIM_TIME, duration=float(t_s), play_state="paused")
            time.sleep(PAINT_S)
            _save(viewer, Path(out), view_id)
            written.append(Path(out))
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise RecordingError(path, f"the viewer failed: {one_line(exc)}") from exc
    finally:
        try:
            viewer.quit()
        except Exception:  # noqa: BLE001 - it is going away anyway
            pass
    return written
