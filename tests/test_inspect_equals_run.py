"""`inspect --json` on a recording equals `run --json` of the same run, for every
shipped experiment (shortened), through the real CLI and real .rrd files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from wmm_qp.apps.cli import main

TASKS = sorted((Path(__file__).resolve().parent.parent / "tasks").glob("*.toml"))
# shortened, but long enough for every fault window to fire (a window that cannot is refused)
DURATION_S = {"faults_demo": 5.5}


def _assert_same(a, b, path="metrics"):
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _assert_same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.mark.parametrize("task_file", TASKS, ids=[t.stem for t in TASKS])
def test_inspect_json_of_the_recording_equals_run_json(task_file, tmp_path, capsys):
    rrd = tmp_path / "run.rrd"
    duration = DURATION_S.get(task_file.stem, 1.5)
    argv = ["run", str(task_file), "--duration", str(duration), "--rrd", str(rrd), "--json"]
    assert main([*argv, "--quiet"]) == 0
    ran = json.loads(capsys.readouterr().out)
    assert main(["inspect", str(rrd), "--json"]) == 0
    inspected = json.loads(capsys.readouterr().out)
    _assert_same(ran, inspected)
    assert ran["duration_s"] == pytest.approx(duration)


def test_inspect_refuses_a_file_that_is_not_a_recording_with_exit_code_2(tmp_path, capsys):
    bogus = tmp_path / "notes.rrd"
    bogus.write_bytes(b"this is not a recording at all" * 10)
    assert main(["inspect", str(bogus)]) == 2
    err = capsys.readouterr().err
    assert str(bogus) in err and err.count("\n") == 1
