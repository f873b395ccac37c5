"""The rules of the reproduction table as code: ``check(ours, paper) -> bool``.

Each is small and named so that a row states its rule once and a test can show that the
rule can fail."""

from __future__ import annotations

from collections.abc import Callable

Check = Callable[[float, "float | None"], bool]


def within(rel: float) -> Check:
    """|ours - paper| <= rel |paper|."""
    return lambda ours, paper: abs(ours - paper) <= rel * abs(paper)


def within_abs(tol: float) -> Check:
    """|ours - paper| <= tol (in the row's unit)."""
    return lambda ours, paper: abs(ours - paper) <= tol


def near(target: float, tol: float) -> Check:
    """|ours - target| <= tol: a value the model predicts, whatever the paper measured."""
    return lambda ours, paper: abs(ours - target) <= tol


def at_least(bound: float) -> Check:
    """ours >= bound."""
    return lambda ours, paper: ours >= bound


def below(bound: float) -> Check:
    """ours < bound."""
    return lambda ours, paper: ours < bound


def at_most_paper(ours: float, paper: float | None) -> bool:
    """ours <= paper (an error no larger than the paper's)."""
    return ours <= paper


def zero(ours: float, paper: float | None) -> bool:
    """ours == 0 (a count of ticks)."""
    return ours == 0


def positive(ours: float, paper: float | None) -> bool:
    """ours > 0 (a count of ticks)."""
    return ours > 0
