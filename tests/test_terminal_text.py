"""Names are text, never terminal markup: rich's [tags] and ANSI escapes in a task name or
a recording's path print as they are written (escapes removed), and never crash a table."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from wmm_qp.apps import cli

TASK = Path(__file__).resolve().parent.parent / "tasks" / "admittance_feae.toml"


def _named(tmp_path: Path, name: str) -> Path:
    task = tmp_path / "named.toml"
    quoted = "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}" for c in name)
    task.write_text(TASK.read_text().replace('name = "admittance_feae"', f'name = "{quoted}"'))
    return task


@pytest.mark.parametrize("name", ["[/bold]oops", "[run 1] baseline", "[red]x[/red] y"])
def test_a_name_with_brackets_prints_as_written_after_the_whole_run(tmp_path, capsys, name):
    rc = cli.main(["run", str(_named(tmp_path, name)), "--duration", "0.2", "--quiet",
                   "--rrd", str(tmp_path / "r.rrd")])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    assert name in out  # the title and the task row, literally


def test_escape_sequences_in_a_name_never_reach_the_terminal(tmp_path, capsys):
    name = "\x1b[2J\x1b[31mred\x1b]0;title\x07 name"
    rc = cli.main(["run", str(_named(tmp_path, name)), "--duration", "0.2", "--quiet",
                   "--rrd", str(tmp_path / "r.rrd")])  # fmt: skip
    captured = capsys.readouterr()
    assert rc == 0
    assert "red" in captured.out and "name" in captured.out
    assert "\x1b" not in captured.out and "\x07" not in captured.out
    assert "\x1b" not in captured.err


def test_inspect_prints_a_recording_whose_path_has_brackets(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rrd = tmp_path / "r.rrd"
    assert cli.main(["run", str(TASK), "--duration", "0.2", "--quiet", "--rrd", str(rrd)]) == 0
    (tmp_path / "x[").mkdir()  # "x[/draft].rrd": the file draft].rrd in the folder x[
    shutil.copy(rrd, tmp_path / "x[/draft].rrd")
    capsys.readouterr()
    assert cli.main(["inspect", "x[/draft].rrd"]) == 0
    assert "x[/draft].rrd (20 ticks)" in capsys.readouterr().out
