"""Memory a run log needs, checked against what this machine has before it is allocated.

A run keeps its whole log in memory (:class:`~wmm_qp.records.runlog.RunLog`, one row per
control tick, :data:`BYTES_PER_TICK` bytes), because its metrics are computed over the
whole run. What cannot fit is refused up front with the size it needs
(:class:`~wmm_qp.errors.ResourceError`), instead of swapping the machine or dying of a
MemoryError half-way; ``inspect`` checks a recording's rows the same way.

Available memory: the least of the kernel's MemAvailable, the cgroup's memory.max headroom
and the process's address-space limit (``ulimit -v``), where each exists.
"""

from __future__ import annotations

import os
from pathlib import Path

from wmm_qp.errors import ResourceError
from wmm_qp.records.runlog import COLUMNS

BYTES_PER_TICK = 8 * sum(width for width, _, _ in COLUMNS.values())
# the metrics' temporaries over whole columns (masks, differences), measured on long runs
OVERHEAD = 0.5


def _meminfo_available() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _cgroup_headroom() -> int | None:
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit == "max":
            return None
        used = int(Path("/sys/fs/cgroup/memory.current").read_text())
        return max(0, int(limit) - used)
    except (OSError, ValueError):
        return None


def _address_space_headroom() -> int | None:
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, ValueError, OSError):
        return None
    if soft == resource.RLIM_INFINITY:
        return None
    used = 0
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                used = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return max(0, soft - used)


def available_bytes() -> int | None:
    """Memory this process can still take (bytes), or None if the platform cannot tell."""
    known = [b for b in (_meminfo_available(), _cgroup_headroom(), _address_space_headroom())
             if b is not None]  # fmt: skip
    return min(known) if known else None


def size_text(n_bytes: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if abs(n_bytes) < 1000 or unit == "TB":
            return f"{n_bytes:.3g} {unit}" if unit != "B" else f"{int(n_bytes)} B"
        n_bytes /= 1000
    return f"{n_bytes:.3g} TB"


def log_bytes(n_ticks: int) -> int:
    """Bytes the run log of ``n_ticks`` ticks holds."""
    return int(n_ticks) * BYTES_PER_TICK


def check_log_fits(n_ticks: int, what: str) -> None:
    """Refuse (one line) a log of ``n_ticks`` rows that would not fit in memory; ``what``
    says where the rows come from (e.g. "duration_s / control_dt_s")."""
    need = log_bytes(n_ticks) * (1.0 + OVERHEAD)
    free = available_bytes()
    if free is None or need <= free:
        return
    raise ResourceError(
        f"{n_ticks:.4g} ticks ({what}) need {size_text(need)} of memory"
        f" ({BYTES_PER_TICK} B per tick, and the metrics' working space); {size_text(free)}"
        " is available"
    )
