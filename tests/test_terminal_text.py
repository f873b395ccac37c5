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


def test_the_summary_says_each_metrics_unit_and_the_segments_print_whole_and_numbered(
    tmp_path, capsys
):
    head = TASK.read_text().split("[[forces]]")[0].replace("duration_s = 62.0", "duration_s = 2.0")
    # the second push acts only inside the first's hold: steady only with the first acting
    pushes = [(0.1, 2.0, 0.1, "[8.0, 0.0, 0.0]"), (0.8, 1.8, 0.1, "[0.0, 3.0, 0.0]")]
    task = tmp_path / "two.toml"
    task.write_text(head + "".join(
        f'[[forces]]\nstart_s = {a}\nend_s = {b}\nramp_s = {r}\nkind = "user"\n'
        f"force_world_n = {f}\n" for a, b, r, f in pushes))  # fmt: skip
    task.write_text(task.read_text().replace("tare_s = 3.0", "tare_s = 0.05"))
    assert cli.main(["run", str(task), "--quiet", "--no-rrd"]) == 0
    out = capsys.readouterr().out
    rows = {line.split("│")[1].strip(): line.split("│")[2].strip()
            for line in out.splitlines() if line.count("│") == 3}  # fmt: skip
    assert rows["feae_h_start"].endswith("(-)")
    assert rows["residual_max"].endswith("x tau_lim")
    assert rows["tau_w_norm_end"].endswith("Nm")
    assert rows["max_bound_excess"].endswith("rad/s, Nm")
    assert rows["stiffness_z_n_per_m"] == "-"
    assert rows["min_self_clearance_m"] in ("> 0.1 m (none nearer)",) or rows[
        "min_self_clearance_m"
    ].endswith(" m")
    segs = [line for line in out.splitlines() if line.startswith("  #")]
    assert [s.split()[0] for s in segs[:2]] == ["#0", "#1"]
    assert all("F=" in s and "dz=" in s for s in segs)  # one line each, never wrapped
    assert "(with #0 acting)" in segs[1]
    assert "segment" not in " ".join(segs)


def test_the_progress_bar_labels_the_elapsed_and_the_remaining_time():
    import io

    from rich.console import Console
    from rich.progress import Progress

    from wmm_qp.apps.terminal import progress_columns

    buf = io.StringIO()
    bar = Progress(*progress_columns())
    job = bar.add_task("run", total=1, sim=12.5)
    bar.update(job, completed=0.5)
    Console(file=buf, width=140).print(bar.get_renderable())
    shown = buf.getvalue()
    assert "sim 12.5 s" in shown and "elapsed" in shown and "left" in shown
