"""TOML reading on Python 3.10 (tomli) and 3.11+ (tomllib), with nesting bounded.

The standard parser recurses once per level of nested arrays or inline tables, so a
value nested some hundreds deep ends in a ``RecursionError`` (a page of traceback)
instead of a parse error. :func:`loads` measures the nesting first and refuses a value
deeper than :data:`MAX_DEPTH` with a :class:`TOMLDecodeError` naming its key; no file of
the package nests deeper than 3 (a ``[stack]``'s ``levels``).
"""

from __future__ import annotations

import sys
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib as toml
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as toml

TOMLDecodeError = toml.TOMLDecodeError
MAX_DEPTH = 16  # arrays / inline tables inside one another


def loads(text: str) -> dict[str, Any]:
    """Parse TOML ``text``; a value nested deeper than MAX_DEPTH is a TOMLDecodeError."""
    deep = too_deep(text, MAX_DEPTH)
    if deep is not None:
        key, line = deep
        raise TOMLDecodeError(
            f"{key}: nested deeper than {MAX_DEPTH} levels of arrays or tables (line {line})"
        )
    try:
        return toml.loads(text)
    except RecursionError:  # MAX_DEPTH is far below Python's limit; kept as a last guard
        raise TOMLDecodeError(f"nested deeper than {MAX_DEPTH} levels") from None


def too_deep(text: str, limit: int) -> tuple[str, int] | None:
    """(dotted key, line number) of the first value nested deeper than ``limit`` brackets
    ``[`` / ``{`` in TOML ``text``, or None. Strings and comments are skipped; a table
    header (a ``[`` that opens a line outside any value) names the section."""
    depth, line, i, n = 0, 1, 0, len(text)
    section, key, at_line_start = "", "", True
    while i < n:
        c = text[i]
        if c == "\n":
            line, at_line_start = line + 1, True
            i += 1
            continue
        if c in " \t\r":
            i += 1
            continue
        if c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if c in "\"'":
            quote = c * 3 if text.startswith(c * 3, i) else c
            j = i + len(quote)
            while j < n and not text.startswith(quote, j):
                if text[j] == "\n":
                    line += 1
                j += 2 if (c == '"' and text[j] == "\\") else 1
            i = j + len(quote)
            at_line_start = False
            continue
        if at_line_start and depth == 0 and c == "[":  # a table header: [name] or [[name]]
            j = text.find("\n", i)
            header = text[i : n if j < 0 else j].split("#")[0].strip().strip("[]").strip()
            section, key = header, ""
            i = n if j < 0 else j
            continue
        if depth == 0 and at_line_start:  # a key = value line: remember the key
            j = text.find("=", i)
            k = text.find("\n", i)
            if j >= 0 and (k < 0 or j < k):
                name = text[i:j].strip()
                key = f"{section}.{name}" if section else name
                i = j + 1
                at_line_start = False
                continue
        at_line_start = False
        if c in "[{":
            depth += 1
            if depth > limit:
                return key or section or "<file>", line
        elif c in "]}":
            depth = max(0, depth - 1)
        i += 1
    return None
