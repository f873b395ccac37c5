"""The controller statuses: one table, from which the run log's codes, the metrics and the
viewer's labels are all made.

A tick's status is the first that applies, in the table's order of precedence
(``PRECEDENCE``); its integer code (the ``status`` column of a run log and a recording) is
its row in ``STATUSES`` and never changes, so old recordings keep reading.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Status:
    code: int
    name: str
    label: str  # short, for plot titles and legends
    meaning: str


STATUSES: tuple[Status, ...] = (
    Status(0, "ok", "ok", "every level solved, the command is inside every bound"),
    Status(
        1,
        "primary_stuck",
        "primary stuck",
        "the bounds won: the first level's residual is above stuck_tol (a solve that meets"
        " every row of it found the bounds forbid it; in a level shared with other"
        " objectives, as wqp's, the best command within the bounds for it alone misses it)",
    ),
    Status(
        2,
        "recovering",
        "recovering",
        "a bound was already broken at q (a torque row); the command moves back toward it",
    ),
    Status(
        3,
        "secondary_failed",
        "lower level failed",
        "a level below the first could not be solved; the optimum of the levels above was sent",
    ),
    Status(
        4,
        "fallback",
        "fallback (braking)",
        "no trusted reading, or the QP failed: the braking command was sent (rest where the"
        " bounds allow it, else a deceleration inside them)",
    ),
    Status(
        5,
        "bounds_violated",
        "bounds violated (pinv)",
        "pinv only: eq. 2's command breaks a bound and is sent unchanged, as in the paper",
    ),
    Status(
        6,
        "watchdog_hold",
        "watchdog hold",
        "the handle sank below the admittance's prediction by more than [watchdog]"
        " sink_tolerance_m: the braking command, the arm held where it is, until the user"
        " lets go",
    ),
    Status(
        7,
        "safety_stop",
        "safety stop (held)",
        "the estimate check tripped (a torque-sensor fault, or a contact off the handle):"
        " the robot is held, braking, until the estimate has been back within the deadband"
        " for check_release_s; not a QP failure",
    ),
)
BY_NAME: dict[str, Status] = {s.name: s for s in STATUSES}
(
    OK,
    PRIMARY_STUCK,
    RECOVERING,
    SECONDARY_FAILED,
    FALLBACK,
    BOUNDS_VIOLATED,
    WATCHDOG_HOLD,
    SAFETY_STOP,
) = (s.name for s in STATUSES)
STATUS_NAMES: tuple[str, ...] = tuple(s.name for s in STATUSES)
STATUS_CODES: dict[str, int] = {s.name: s.code for s in STATUSES}
# which applies when several do (a fallback is a fallback even if the primary was stuck;
# a tick the estimate check holds is a safety stop whatever the controller would do)
PRECEDENCE = (
    SAFETY_STOP,
    FALLBACK,
    WATCHDOG_HOLD,
    PRIMARY_STUCK,
    RECOVERING,
    SECONDARY_FAILED,
    BOUNDS_VIOLATED,
    OK,
)


def status_code(name: str) -> int:
    """The integer code of a status name (-1 for a name not in the table)."""
    return STATUS_CODES.get(name, -1)


def legend() -> str:
    """'0 ok, 1 primary stuck, ...': the codes and labels, for a plot's title."""
    return ", ".join(f"{s.code} {s.label}" for s in STATUSES)
