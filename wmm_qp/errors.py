"""Package exceptions. Every message is one line and names the file or the choice at fault."""

from __future__ import annotations


class WmmError(Exception):
    """Base class of every error wmm_qp raises on purpose."""


class RobotFileError(WmmError):
    """A robot model or parameter file is missing, unreadable or inconsistent."""

    def __init__(self, path: object, reason: str) -> None:
        self.path = str(path)
        self.reason = one_line(reason)
        super().__init__(f"{self.path}: {self.reason}")


class TaskFileError(WmmError):
    """A task file is missing, malformed or fails validation.

    The message names the file and the offending key (dotted path)."""

    def __init__(self, path: object, key: str | None, reason: str) -> None:
        self.path = str(path)
        self.key = key
        self.reason = one_line(reason)
        where = f"{self.path}: {key}" if key else self.path
        super().__init__(f"{where}: {self.reason}")


class UnknownChoiceError(WmmError, ValueError):
    """A name (controller, solver, observer, ...) that is not one of the valid choices."""

    def __init__(self, kind: str, name: str, choices: list[str] | tuple[str, ...]) -> None:
        self.kind = kind
        self.name = name
        self.choices = sorted(choices)
        super().__init__(f"unknown {kind} {name!r}; valid choices: {', '.join(self.choices)}")


class SolverError(WmmError):
    """A QP backend failed or raised; the original exception is chained."""


class LevelFailedError(SolverError):
    """A level below the first of a hierarchy failed; ``solutions`` are those of the
    levels above it (the last keeps every one of them at its optimum)."""

    def __init__(self, message: str, solutions: list) -> None:
        super().__init__(message)
        self.solutions = solutions


MAX_REASON = 400  # characters: a value quoted in a message (a huge array, a long string) is cut


def one_line(text: str) -> str:
    """``text`` as one line of at most MAX_REASON characters (the first three lines)."""
    lines = [ln.strip() for ln in str(text).splitlines() if ln.strip()]
    line = " ".join(lines[:3]) if lines else "error"
    return line if len(line) <= MAX_REASON else line[: MAX_REASON - 3] + "..."


class PlantDivergedError(WmmError):
    """The simulated robot went numerically unstable (MuJoCo reported a bad acceleration
    and reset its state): its state after that is not a robot's. The loop stops the run
    there, as a real arm's drives would fault out, and says so in the metrics
    (``plant_diverged_s``)."""

    def __init__(self, t_s: float, detail: str) -> None:
        super().__init__(f"the simulated robot diverged at t = {t_s:.3f} s ({detail})")
        self.t_s = float(t_s)


class OutputPathError(WmmError):
    """An output path the command refuses to write (it exists, is a link, a directory, a
    device, an input of the run, or its folder cannot be written)."""

    def __init__(self, path: object, reason: str) -> None:
        self.path = str(path)
        self.reason = one_line(reason)
        super().__init__(f"{self.path}: {self.reason}")


class ResourceError(WmmError):
    """A run that cannot fit this machine (memory), refused before it starts."""


class RecordingError(WmmError):
    """A file is not a readable wmm_qp recording (empty, not an .rrd, truncated, other kind)."""

    def __init__(self, path: object, reason: str) -> None:
        self.path = str(path)
        self.reason = one_line(reason)
        super().__init__(f"{self.path}: {self.reason}")
