"""Text from users (task names, paths, labels) made safe to print on a terminal.

The command line prints with rich, which reads ``[...]`` as markup: a task named
``"[/bold]oops"`` would crash the table after the whole run, and ``"[run 1] x"`` would print
as ``" x"``. Names can also carry escape sequences that a terminal obeys. :func:`plain`
removes ANSI escape sequences and control characters; :func:`markup` also escapes rich's
markup, for text that goes into rich (tables, titles, the progress bar).
"""

from __future__ import annotations

import re

# CSI / OSC / other ESC sequences, then any C0/C1 control character left (tab kept)
_ANSI = re.compile(
    r"\x1b\[[0-?]*[ -/]*[@-~]"  # CSI: colours, cursor moves
    r"|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)?"  # OSC: titles, hyperlinks
    r"|\x1b[@-Z\\-_]"  # other two-byte escapes
    r"|\x9b[0-?]*[ -/]*[@-~]"  # 8-bit CSI
)
_CONTROL = re.compile(r"[\x00-\x08\x0a-\x1f\x7f-\x9f]")


def plain(text: object) -> str:
    """``text`` without ANSI escape sequences and control characters (each becomes one
    visible ``?``, so a name's length and its neighbours stay readable)."""
    return _CONTROL.sub("?", _ANSI.sub("", str(text)))


def markup(text: object) -> str:
    """``text`` for rich: :func:`plain`, then every ``[`` that could open a tag escaped."""
    from rich.markup import escape

    return escape(plain(text))


def summary_table(metrics: dict, title: str):
    """A run's metrics as a rich table: each value with its unit (``-`` where a metric
    does not apply), the per-segment lines apart (:func:`segment_lines`)."""
    from rich.table import Table

    from wmm_qp.records.metric_text import rows

    table = Table(title=markup(title), show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, text in rows(metrics):
        table.add_row(key, markup(text))
    return table


def segment_lines(segments: list[dict]) -> list[str]:
    """One line per force segment, numbered (#0, #1, ...) so that "with #1" names one:
    its steady velocity and height change (in the window where it acts alone, else with
    the segments named acting too), or a sine's gain and phase."""
    from wmm_qp.records.metric_text import number

    lines = []
    for i, seg in enumerate(segments):
        line = (f"  #{i} {seg['kind']:8s} {seg['start_s']:6.1f}-{seg['end_s']:6.1f} s"
                f"  F={number(seg['force_world_n'])} N  ")  # fmt: skip
        r = seg.get("response")
        if r is not None:
            lines.append(line + f"{r['frequency_hz']:g} Hz: |v/F| = {number(r['gain_m_s_per_n'])}"
                         f" m/s/N, phase {number(r['phase_deg'])} deg")  # fmt: skip
            continue
        line += (f"steady v={number(seg['steady_velocity_m_s'])} m/s"
                 f"  dz={number(seg['steady_dz_m'])} m")  # fmt: skip
        if seg.get("steady_with"):
            line += "  (with " + ", ".join(f"#{j}" for j in seg["steady_with"]) + " acting)"
        elif seg.get("steady_velocity_m_s") is None:
            line += "  (never steady alone or with constant forces)"
        lines.append(line)
    return lines


def progress_columns() -> tuple:
    """The progress bar's columns: the task, the bar, the share and the simulated time
    done, the wall time elapsed and the time left (both labelled)."""
    from rich.progress import BarColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.percentage:>5.1f}%  sim {task.fields[sim]:.1f} s"),
        TextColumn("elapsed"),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
    )
