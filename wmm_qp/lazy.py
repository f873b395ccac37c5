"""Package namespaces whose names are imported on first use (PEP 562): importing a
package of wmm_qp loads none of its heavy modules (solvers, MuJoCo, pinocchio) until a
name that needs them is read."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy(package: str, names: dict[str, str]) -> tuple[Callable[[str], Any], list[str]]:
    """(``__getattr__``, ``__all__``) for a package exporting ``names`` (name -> module)."""

    def getattr_(name: str) -> Any:
        if name in names:
            return getattr(importlib.import_module(names[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return getattr_, sorted(names)
