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
