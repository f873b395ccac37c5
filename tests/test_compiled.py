"""Compiled kernels are typed ahead: compiled (or loaded from numba's cache) when their
modules are imported, none in a run's ticks, and a call with undeclared types is refused
instead of compiled."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from wmm_qp.compiled import V, first_compile_calls, kernel

TASKS = Path(__file__).resolve().parent.parent / "tasks"

# A fresh interpreter: imports the control, estimation, robot, runtime and simulation
# packages, counts every kernel's compilations and cache loads, runs closed loops that
# reach the rare paths (FEAE resting, the sequential fallback, recovery, obstacles,
# faults, three levels, every controller), and prints what was compiled or loaded during
# the runs.
_SCRIPT = r"""
import importlib, json, pkgutil, sys
from numba.core.registry import CPUDispatcher
import wmm_qp
for pkg in ("control", "estimation", "robot", "runtime", "sim"):
    base = importlib.import_module("wmm_qp." + pkg)
    for m in pkgutil.walk_packages(base.__path__, base.__name__ + "."):
        importlib.import_module(m.name)

def kernels():
    for name, mod in list(sys.modules.items()):
        if name.startswith("wmm_qp"):
            for attr, obj in list(vars(mod).items()):
                if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                    yield f"{name}.{attr}", obj

def work():
    return {k: sum(d.stats.cache_hits.values()) + sum(d.stats.cache_misses.values())
            for k, d in kernels()}

declared = {k: len(d.signatures) for k, d in kernels()}
before = work()
from wmm_qp.task import load_task
from wmm_qp.runtime import run_task
for path, controller, duration_s in json.loads(sys.argv[1]):
    run_task(load_task(path).with_overrides(duration_s=duration_s, controller=controller))
after = work()
print(json.dumps({"declared": declared,
                  "in_runs": {k: n - before.get(k, 0) for k, n in after.items()
                              if n != before.get(k, 0)}}))
"""

RUNS = [  # (task file, controller, seconds)
    ("admittance_feae.toml", {"kind": "hqp", "solver": "daqp-hier"}, 2.5),
    ("admittance_feae.toml", {"kind": "pinv"}, 2.5),
    ("admittance_feae.toml", {"kind": "wqp"}, 2.5),
    ("payload_30n_from_q0.toml", {"kind": "hqp", "solver": "daqp-direct"}, 2.5),
    ("three_level_stack.toml", {"kind": "hqp", "solver": "proxsuite"}, 2.5),
    ("doorway.toml", {"kind": "hqp"}, 2.5),
    ("faults_demo.toml", {"kind": "hqp"}, 6.0),
    ("force_estimation.toml", {"kind": "hqp"}, 2.5),
]


@pytest.fixture(scope="module")
def counts() -> dict:
    runs = [(str(TASKS / name), controller, t) for name, controller, t in RUNS]
    out = subprocess.run([sys.executable, "-c", _SCRIPT, json.dumps(runs)],
                         capture_output=True, text=True)  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_no_kernel_is_compiled_or_loaded_during_a_run(counts):
    assert counts["in_runs"] == {}


def test_the_tick_kernels_are_compiled_at_import(counts):
    declared = counts["declared"]
    for name in (
        "wmm_qp.control.solve._clipped",
        "wmm_qp.control.feae._feae_terms",
        "wmm_qp.control.qp.levels._on_free_directions",
        "wmm_qp.estimation.ndob._ndob_step",
        "wmm_qp.sim.mujoco_plant._arm_step",
    ):
        assert declared[name] >= 1, name


@kernel((V, V))
def _dot(a, b):  # pragma: no cover - compiled
    return a @ b


def test_a_kernel_refuses_undeclared_argument_types():
    x = np.arange(3.0)
    assert _dot(x, x) == 5.0
    with pytest.raises(TypeError, match="No matching definition"):
        _dot(x.astype(np.float32), x)
    with pytest.raises(TypeError, match="No matching definition"):
        _dot(x[::2], x[::2])  # not contiguous: declared vectors are


def test_a_kernel_without_a_signature_is_refused():
    with pytest.raises(ValueError, match="at least one signature"):
        kernel()


def test_the_first_compilation_calls_back_once_and_a_compiled_kernel_never():
    calls = []
    with first_compile_calls(lambda: calls.append("compiling")):
        assert numba.njit(lambda x: x + 1)(1) == 2
        assert numba.njit(lambda x: x + 2)(1) == 3
    assert calls == ["compiling"]
    with first_compile_calls(lambda: calls.append("again")):
        x = np.arange(3.0)
        assert _dot(x, x) == 5.0  # typed ahead: compiled at import, nothing compiles now
    assert calls == ["compiling"]
