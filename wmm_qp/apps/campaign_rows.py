"""A campaign's rows file: each finished run's row, written as it completes.

JSON lines: the first line is the header (``{"format": ..., "spec": the CampaignSpec,
"base_task_sha256": ...}``), then one row per finished scenario, flushed and synced to
disk before the next. A campaign interrupted in any way (Ctrl-C, SIGTERM, SIGKILL, a
crash) keeps every row it finished; ``wmm-qp campaign --resume FILE`` reads them back
(:meth:`RowsFile.resume`), runs the scenarios that are missing and appends them. A row cut
by a kill is dropped (the scenario runs again): scenario ``k`` depends only on the seed and
``k``, so the resumed table is the table of one uninterrupted campaign.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path
from typing import Any

from wmm_qp.errors import WmmError
from wmm_qp.records.output import create_exclusive

FORMAT = "wmm_qp.campaign/1"


def _task_digest(path: str) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


class RowsFile:
    """An open rows file: :meth:`append` one finished row at a time."""

    def __init__(self, path: Path, spec, rows: list[dict[str, Any]]) -> None:
        self.path = path
        self.spec = spec
        self.rows = rows  # finished rows, in the order they completed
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
    def resume(cls, path: str | Path, spec_type) -> RowsFile:
        """The rows file of an interrupted campaign, its spec and finished rows; a row
        cut short at the end is removed."""
        path = Path(path)
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise WmmError(f"{path}: cannot read the rows file: {exc.strerror}") from exc
        lines = raw.split(b"\n")
        try:
            header = json.loads(lines[0])
            spec = spec_type(**header["spec"])
        except (ValueError, KeyError, TypeError) as exc:
            raise WmmError(f"{path}: not a campaign rows file (no header line)") from exc
        if header.get("format") != FORMAT:
            raise WmmError(f"{path}: rows format {header.get('format')!r}, expected {FORMAT!r}")
        digest = _task_digest(spec.base_task)
        if header.get("base_task_sha256") not in (None, digest):
            raise WmmError(
                f"{path}: the base task {spec.base_task} changed since the campaign started;"
                " its rows would not belong to one campaign"
            )
        rows, good = cls._read_rows(path, lines, spec.runs)
        with path.open("r+b") as fh:  # drop a row cut by a kill (and anything after it)
            fh.truncate(good)
        return cls(path, spec, rows)

    @staticmethod
    def _read_rows(path: Path, lines: list[bytes], runs: int) -> tuple[list[dict], int]:
        rows: dict[int, dict] = {}
        good = len(lines[0]) + 1
        for line in lines[1:-1]:  # the part after the last newline is a row cut short
            try:
                row = json.loads(line)
                k = int(row["index"])
            except (ValueError, KeyError, TypeError):
                break  # a damaged line: keep what came before it
            if not 0 <= k < runs:
                raise WmmError(f"{path}: row of scenario {k}, outside the campaign's {runs}")
            rows.setdefault(k, row)
            good += len(line) + 1
        return list(rows.values()), good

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
