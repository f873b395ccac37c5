"""The package's layout keeps its promises: reading a task file, the recording reader and
the command line's help load no solver and no robot model; reading a recording and its
metrics import nothing of the control stack; the estimator does not import the
simulator; no module uses another module's private names; the tick's functions stay
short."""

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


def _numeric_modules() -> set[str]:
    """The package's modules that import a numeric kernel, a solver or a robot model
    (directly: every other module reaches them only through one of these)."""
    out = set()
    for path, tree in _modules():
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            if any(n == "wmm_qp.compiled" or n.split(".")[0] in HEAVY for n in names):
                rel = path.relative_to(PROJECT_DIR).with_suffix("")
                out.add(".".join(rel.parts).removesuffix(".__init__"))
    return out


def _wmm_modules_after(code: str) -> set[str]:
    probe = f"import sys\n{code}\nprint(' '.join(m for m in sys.modules if m.startswith('wmm_qp')))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(out.stdout.split())


def test_reading_every_shipped_task_file_loads_no_solver_no_robot_model_and_no_kernel():
    tasks = sorted(str(p) for p in (PROJECT_DIR / "tasks").glob("*.toml"))
    assert tasks
    code = f"from wmm_qp.task import load_task\nfor p in {tasks!r}:\n    load_task(p)"
    assert not _imported_after(code) & set(HEAVY)
    loaded = _wmm_modules_after(code)
    numeric = _numeric_modules()
    assert {"wmm_qp.control.feae", "wmm_qp.compiled", "wmm_qp.robot.model"} <= numeric
    assert not loaded & numeric, sorted(loaded & numeric)


def test_reading_a_recording_and_its_metrics_imports_nothing_of_the_control_stack(tmp_path):
    from wmm_qp.runtime import run_task
    from wmm_qp.task import load_task

    rrd = tmp_path / "run.rrd"
    task = load_task(PROJECT_DIR / "tasks" / "admittance_feae.toml").with_overrides(duration_s=0.05)
    run_task(task, rrd_path=rrd)
    code = (
        "from wmm_qp.records.inspection import inspect_recording\n"
        f"log, metrics = inspect_recording({str(rrd)!r})\n"
        "assert log.n == 5 and metrics['handle_drop_m'] is not None"
    )
    loaded = _wmm_modules_after(code)
    assert "wmm_qp.records.metrics" in loaded
    assert not {m for m in loaded if m.startswith("wmm_qp.control")}, sorted(loaded)
    assert not _imported_after(code) & set(HEAVY)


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


def test_the_registry_sits_above_the_elements_it_names():
    below = ("control/stack/", "control/objectives/", "control/constraints/")
    for path, tree in _modules():
        if not str(path.relative_to(PACKAGE)).startswith(below):
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert node.module not in (
                    "wmm_qp.control.registry",
                    "wmm_qp.control.stack_spec",
                ), path
    code = (
        "from wmm_qp.control.registry import available, lookup\n"
        "assert 'joint_centring' in available('objective')"
    )
    loaded = _wmm_modules_after(code)
    assert not {
        m
        for m in loaded
        if m.startswith(("wmm_qp.control.objectives", "wmm_qp.control.constraints"))
    }
    looked_up = _wmm_modules_after(code + "\nlookup('objective', 'joint_centring')")
    assert "wmm_qp.control.objectives.joint_centring" in looked_up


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
    from wmm_qp.records.layout import Layout
    from wmm_qp.status import STATUSES

    y0, y1 = Layout({"control_dt_s": 0.01}, {}, "robot").plots()["status"].fixed
    assert y0 <= min(s.code for s in STATUSES) and max(s.code for s in STATUSES) < y1
