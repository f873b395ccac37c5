"""The command line is one table, and the repository's tools stand beside the library: every
subcommand is declared once and parsed and dispatched from that declaration; nothing in
the package imports the tools; without them the other commands still work; the apps and
the tools keep their modules and functions short; the reproduction table's claims read
the experiments that run."""

from __future__ import annotations

import argparse
import ast
import sys

from wmm_qp.paths import PROJECT_DIR

PACKAGE = PROJECT_DIR / "wmm_qp"
TOOLS = PROJECT_DIR / "wmm_qp_tools"


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def test_every_subcommand_is_parsed_and_dispatched_from_its_one_declaration():
    from wmm_qp.apps.cli import COMMANDS, build_parser

    names = [c.name for c in COMMANDS]
    assert len(set(names)) == len(names)
    subs = _subparsers(build_parser())
    assert list(subs) == names
    for command in COMMANDS:
        p = subs[command.name]
        assert p.description == command.help
        assert p.get_default("_fn") is command.run
        assert p.get_default("_unavailable") is None, command.name


def test_nothing_in_the_package_imports_the_repositorys_tools():
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not any(n.split(".")[0] == "wmm_qp_tools" for n in names), (path, names)


def test_without_the_tools_their_commands_are_a_one_line_error_and_the_others_run(
    monkeypatch, capsys
):
    from wmm_qp.apps.cli import main

    for name in [m for m in sys.modules if m.split(".")[0] == "wmm_qp_tools"]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "wmm_qp_tools", None)  # an import of it fails
    assert main(["bench", "--ticks", "3", "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "wmm_qp_tools" in err[0] and "pip install" in err[0], err
    assert main(["solvers", "--json"]) == 0
    assert "daqp-hier" in capsys.readouterr().out
    assert main(["solvers", "--no-such-option"]) == 2  # still refused where it is no tool's
    assert "unrecognized arguments: --no-such-option" in capsys.readouterr().err


def _long_parts(root) -> list[str]:
    out = []
    for path in sorted(root.rglob("*.py")):
        text = path.read_text()
        if text.count("\n") > 600:
            out.append(f"{path.name}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > 60:
                    out.append(f"{path.name}:{node.name} {length} lines")
    return out


def test_the_apps_and_the_tools_keep_modules_to_600_lines_and_functions_to_60():
    assert _long_parts(PACKAGE / "apps") == []
    assert _long_parts(TOOLS) == []


def test_no_tool_reads_a_private_name_of_another_module():
    for path in sorted(TOOLS.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("wmm_qp"):
                private = [a.name for a in node.names if a.name.startswith("_")]
                own = node.module.rsplit(".", 1)[-1] == path.stem
                assert not private or own, (path, node.module, private)


def test_every_claim_reads_an_experiment_that_runs_and_every_experiment_is_read():
    from wmm_qp_tools.reproduce.claims import CLAIMS
    from wmm_qp_tools.reproduce.experiments import EXPERIMENTS

    keys = [e.key for e in EXPERIMENTS]
    assert len(set(keys)) == len(keys)
    read = {c.run for c in CLAIMS}
    assert read <= set(keys), read - set(keys)
    assert set(keys) <= read, set(keys) - read
    # one row per (experiment label, quantity, run): no claim stated twice
    rows = [(c.run, c.experiment, c.quantity) for c in CLAIMS]
    assert len(set(rows)) == len(rows)


def test_every_name_the_apps_and_the_tools_import_inside_their_functions_exists():
    # the commands import what they use when they run: a name moved elsewhere shows only
    # then (a command too slow for the tests, reproduce, would show it to its user first)
    import importlib

    missing = []
    for root in (PACKAGE / "apps", TOOLS):
        for path in sorted(root.rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if not (isinstance(node, ast.ImportFrom) and node.level == 0 and node.module):
                    continue
                if not node.module.startswith(("wmm_qp.", "wmm_qp_tools.")):
                    continue
                module = importlib.import_module(node.module)
                for alias in node.names:
                    if not hasattr(module, alias.name):
                        try:  # a submodule of a package
                            importlib.import_module(f"{node.module}.{alias.name}")
                        except ModuleNotFoundError:
                            missing.append(f"{path.name}: {node.module}.{alias.name}")
    assert missing == []
