"""Private scratch folders in the temporary directory, and the leftovers of killed runs.

The recording relay's FIFO and rerun's reading server (which writes a
``rerun-data-<pid>-*`` folder in ``$TMPDIR``) get a folder of their own,
``wmm-qp-<kind>-<pid>-*``, removed when done. A process killed with SIGKILL cannot remove
its own: the next one removes the folders of processes that no longer exist (only this
package's, by name).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

PREFIX = "wmm-qp-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # someone else's process, alive
    return True


def sweep_stale(kind: str) -> list[Path]:
    """Remove ``wmm-qp-<kind>-<pid>-*`` folders whose process is gone; returns them."""
    removed = []
    for d in Path(tempfile.gettempdir()).glob(f"{PREFIX}{kind}-*-*"):
        try:
            pid = int(d.name[len(PREFIX) + len(kind) + 1 :].split("-", 1)[0])
        except ValueError:
            continue
        if d.is_dir() and not d.is_symlink() and not _alive(pid):
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
    return removed


def make_scratch(kind: str) -> str:
    """A new private folder ``wmm-qp-<kind>-<pid>-*`` (stale ones of ``kind`` removed first)."""
    sweep_stale(kind)
    return tempfile.mkdtemp(prefix=f"{PREFIX}{kind}-{os.getpid()}-")


@contextmanager
def private_tmpdir(kind: str) -> Iterator[str]:
    """A scratch folder that is also ``$TMPDIR`` for the duration (for native code that
    writes its temporary files there), removed afterwards."""
    folder = make_scratch(kind)
    previous = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = folder
    try:
        yield folder
    finally:
        if previous is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = previous
        shutil.rmtree(folder, ignore_errors=True)
