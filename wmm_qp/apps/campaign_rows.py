"""A campaign's rows file: each finished run's row, written as it completes.

JSON lines: the first line is the header (``{"format": ..., "spec": the CampaignSpec,
"base_task_sha256": ...}``), then one row per finished scenario, flushed and synced to
disk before the next. A campaign interrupted in any way (Ctrl-C, SIGTERM, SIGKILL, a
crash) keeps every row it finished; ``wmm-qp campaign --resume FILE`` reads them back
(:meth:`RowsFile.resume`), runs the scenarios that are missing and appends them. A row cut
by a kill is dropped (the scenario runs again): scenario ``k`` depends only on the seed and
``k``, so the resumed table is the table of one uninterrupted campaign. A damaged line in
the middle (not JSON, not a row) is reported (:attr:`RowsFile.damaged`) and left where it
is; the rows after it are kept, and its scenario, if it is missing, runs again.

The file is locked while a campaign writes it: a second campaign resuming the same file
is refused until the first ends, so no scenario is run and written twice.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path
from typing import Any

from wmm_qp.errors import WmmError
from wmm_qp.records.output import create_exclusive, hold, release

FORMAT = "wmm_qp.campaign/1"
MAX_LINE_BYTES = 1 << 16  # a row is about 1 kB; a longer line is damaged, not read whole
BUSY = ("is being written by another campaign (it holds the file's lock); resume it once"
        " that one has ended")  # fmt: skip


def _task_digest(path: str) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _existing(path: str | Path) -> Path:
    """``path`` as a Path; WmmError (one line) where no such file is there."""
    path = Path(path)
    if not path.is_file():
        raise WmmError(f"{path}: cannot read the rows file: no such file")
    return path


class RowsFile:
    """An open rows file: :meth:`append` one finished row at a time."""

    def __init__(self, path: Path, spec, rows: list[dict[str, Any]], damaged=()) -> None:
        self.path = path
        self.spec = spec
        self.rows = rows  # finished rows, in the order they completed
        self.damaged: tuple[tuple[int, str], ...] = tuple(damaged)  # (line number, why)
        self._fh = path.open("a", encoding="utf-8")

    @classmethod
    def create(cls, path: str | Path, spec, unique: bool = False) -> RowsFile:
        """A new rows file for ``spec`` (created exclusively; ``unique``: a free name)."""
        path = create_exclusive(path, unique=unique, protected=(spec.base_task,))
        header = {
            "format": FORMAT,
            "spec": dataclasses.asdict(spec),
            "base_task_sha256": _task_digest(spec.base_task),
        }
        rows = cls(path, spec, [])
        rows._write(header)
        return rows

    @classmethod
    def resume(cls, path: str | Path, spec_type, row_problem=None) -> RowsFile:
        """The rows file of an interrupted campaign, its spec and finished rows, locked for
        this process; a row cut short at the end is removed, a damaged one reported.
        ``row_problem(row)``: why a parsed row is not one of this campaign's (or None)."""
        path = _existing(path)
        hold(path, BUSY)
        try:
            with path.open("rb") as fh:
                spec = cls._header(path, fh.readline(MAX_LINE_BYTES), spec_type)
                rows, good, damaged = cls._read_rows(path, fh, spec.runs, row_problem)
            with path.open("r+b") as fh:  # drop a row cut by a kill (the last, unfinished line)
                fh.truncate(good)
            return cls(path, spec, rows, damaged)
        except BaseException:
            release(path)
            raise

    @classmethod
    def read_spec(cls, path: str | Path, spec_type):
        """The spec of a rows file (its header checked as ``resume`` checks it), the file
        neither locked nor changed."""
        path = _existing(path)
        with path.open("rb") as fh:
            return cls._header(path, fh.readline(MAX_LINE_BYTES), spec_type)

    @staticmethod
    def _header(path: Path, line: bytes, spec_type):
        try:
            header = json.loads(line) if line.endswith(b"\n") else None
            spec = spec_type(**header["spec"])
        except (ValueError, KeyError, TypeError, RecursionError) as exc:
            raise WmmError(f"{path}: not a campaign rows file (no header line)") from exc
        if header.get("format") != FORMAT:
            raise WmmError(f"{path}: rows format {header.get('format')!r}, expected {FORMAT!r}")
        digest = _task_digest(spec.base_task)
        if header.get("base_task_sha256") not in (None, digest):
            raise WmmError(
                f"{path}: the base task {spec.base_task} changed since the campaign started;"
                " its rows would not belong to one campaign"
            )
        return spec

    @staticmethod
    def _read_rows(path: Path, fh, runs: int, row_problem) -> tuple[list[dict], int, list]:
        """(rows, bytes up to the last complete line, damaged lines) from ``fh``, read a
        line at a time (a line longer than MAX_LINE_BYTES is damaged, and skipped)."""
        rows: dict[int, dict] = {}
        damaged: list[tuple[int, str]] = []
        good = fh.tell()
        number = 1
        while True:
            line = fh.readline(MAX_LINE_BYTES)
            if not line:
                break
            number += 1
            if not line.endswith(b"\n"):
                if len(line) < MAX_LINE_BYTES:
                    break  # the end of the file: a row cut short, dropped
                while line and not line.endswith(b"\n"):  # the rest of an over-long line
                    line = fh.readline(MAX_LINE_BYTES)
                damaged.append((number, f"longer than {MAX_LINE_BYTES} bytes"))
                good = fh.tell()
                continue
            good = fh.tell()
            why = None
            try:
                row = json.loads(line)
            except (ValueError, RecursionError):
                why = "not JSON"
            if why is None:
                k = row.get("index") if isinstance(row, dict) else None
                if not isinstance(k, int) or isinstance(k, bool):
                    why = "not a row (no scenario index)"
                elif not 0 <= k < runs:
                    raise WmmError(f"{path}: row of scenario {k}, outside the campaign's {runs}")
                elif row_problem is not None:
                    why = row_problem(row)
            if why is not None:
                damaged.append((number, why))
                continue
            rows.setdefault(k, row)
        return list(rows.values()), good, damaged

    def done(self) -> set[int]:
        return {int(r["index"]) for r in self.rows}

    def append(self, row: dict[str, Any]) -> None:
        """Write one finished row and sync it to disk."""
        self.rows.append(row)
        self._write(row)

    def _write(self, doc: dict[str, Any]) -> None:
        self._fh.write(json.dumps(doc) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()
        release(self.path)
