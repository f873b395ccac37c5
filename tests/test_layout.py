"""The package's layout keeps its promises: the recording reader and the command line's
help load no solver and no robot model; the estimator does not import the simulator; no
module uses another module's private names; the tick's functions stay short."""

from __future__ import annotations

import ast
import subprocess
import sys

from wmm_qp.paths import PROJECT_DIR

PACKAGE = PROJECT_DIR / "wmm_qp"
HEAVY = ("daqp", "proxsuite", "qpsolvers", "osqp", "clarabel", "piqp", "quadprog", "mink",
         "numba", "mujoco", "pinocchio", "scipy", "matplotlib")  # fmt: skip


def _imported_after(code: str) -> set[str]:
    probe = f"import sys\n{code}\nprint(' '.join(sorted({{m.split('.')[0] for m in sys.modules}})))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(out.stdout.split())


def test_the_recording_reader_and_the_cli_help_load_no_solver_and_no_robot_model():
    for code in (
        "import wmm_qp.records.recording, wmm_qp.records.inspection, wmm_qp.records.runlog",
        "from wmm_qp.apps import cli\ncli.build_parser().format_help()",
        "import wmm_qp",
    ):
        assert not _imported_after(code) & set(HEAVY), code
    out = subprocess.run([sys.executable, "-m", "wmm_qp.apps.cli", "--help"],
                         capture_output=True, text=True)  # fmt: skip
    assert out.returncode == 0 and "campaign" in out.stdout


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        yield path, ast.parse(path.read_text())


APPLICATIONS = ("wmm_qp.sim", "wmm_qp.runtime", "wmm_qp.records", "wmm_qp.apps",
                "wmm_qp.task", "wmm_qp.faults", "wmm_qp.testing")  # fmt: skip


def test_the_library_imports_no_application_and_the_estimator_not_the_simulator():
    library = ("control", "estimation", "robot")
    for path, tree in _modules():
        if not set(library) & set(path.relative_to(PACKAGE).parts[:1]):
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert not node.module.startswith(APPLICATIONS), (path, node.module)


def test_no_module_reads_a_private_name_of_another_module():
    for path, tree in _modules():
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.ImportFrom)
                and node.module
                and node.module.startswith("wmm_qp")
            ):
                private = [a.name for a in node.names if a.name.startswith("_")]
                own = node.module.rsplit(".", 1)[-1] == path.stem
                assert not private or own, (path, node.module, private)


def test_the_ticks_functions_are_short():
    tick_path = [
        "runtime/pipeline.py",
        "control/controller.py",
        "control/hqp.py",
        "control/pinv.py",
        "control/stack/bounds.py",
        "control/stack/stack.py",
        "control/configuration.py",
        "control/solve.py",
    ]
    for rel in tick_path:
        tree = ast.parse((PACKAGE / rel).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef):
                length = node.end_lineno - node.lineno + 1
                assert length <= 45, f"{rel}:{node.name} has {length} lines"


def test_the_status_plot_draws_every_status_code_whole():
    from wmm_qp.control.status import STATUSES
    from wmm_qp.records.layout import Layout

    y0, y1 = Layout({"control_dt_s": 0.01}, {}, "robot").plots()["status"].fixed
    assert y0 <= min(s.code for s in STATUSES) and max(s.code for s in STATUSES) < y1
