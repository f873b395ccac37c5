"""A campaign at its edges: counts bounded before anything runs, workers no more than the
cores (and said), runs that raised make it fail by name, its rows file locked while it is
written, a damaged row reported and only its scenario run again."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wmm_qp.apps import cli
from wmm_qp.apps.campaign import BASE_TASK, usable_cores

SHORT = ["--duration", "0.3", "--workers", "1", "--quiet"]


def _campaign(capsys, *argv: str) -> tuple[int, str, str]:
    rc = cli.main(["campaign", *argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err.strip()


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--runs", "1000000000"], "--runs must be from 1 to 100,000"),
        (["--runs", "3", "--duration", "1e9"], "duration_s: must be above 0 and at most 86400"),
        (["--runs", "3", "--duration", "1e-9"], "control_dt_s: must not exceed duration_s"),
        (["--runs", "3", "--seed", "-1"], "--seed must be from 0"),
    ],
)
def test_a_count_or_size_out_of_bounds_is_refused_before_any_run(tmp_path, capsys, argv, match):
    rows = tmp_path / "rows.jsonl"
    rc, out, err = _campaign(capsys, *argv, "--workers", "1", "--quiet", "--out", str(rows))
    assert rc == 2 and "\n" not in err and match in err, err
    assert out == "" and not rows.exists()


def test_workers_beyond_the_cores_are_said_and_capped(tmp_path, capsys):
    cores = usable_cores()
    rc, out, err = _campaign(capsys, "--runs", "1", "--duration", "0.2", "--workers",
                             str(cores + 1000), "--quiet", "--json", "--out",
                             str(tmp_path / "rows.jsonl"))  # fmt: skip
    assert rc == 0
    assert f"--workers {cores + 1000} is more than the {cores} cores" in err


def test_a_campaign_whose_runs_raised_fails_naming_them(tmp_path, capsys):
    # a hold task as the base: the scenarios that draw a solver fault cannot be built
    base = tmp_path / "hold.toml"
    base.write_text(BASE_TASK.read_text().replace('mode = "closed_loop"', 'mode = "hold"'))
    rows = tmp_path / "rows.jsonl"
    rc, out, err = _campaign(capsys, "--task", str(base), "--runs", "6", "--json", *SHORT,
                             "--out", str(rows))  # fmt: skip
    result = json.loads(out)
    failed = [r["index"] for r in result["runs"] if "error" in r]
    assert failed and result["table"]["runs_failed"] == len(failed)
    assert rc == 4
    line = next(ln for ln in err.splitlines() if "raised an error" in ln)
    assert f"{len(failed)} of 6 runs raised" in line
    assert all(f"run {k}: TaskFileError" in line for k in failed[:3])


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, dict]:
    """A finished 3-run campaign: its rows file and its JSON result."""
    rows = tmp_path_factory.mktemp("rows") / "rows.jsonl"
    out = subprocess.run([sys.executable, "-m", "wmm_qp", "campaign", "--runs", "3", "--json",
                          *SHORT, "--out", str(rows)], capture_output=True, text=True,
                         timeout=600)  # fmt: skip
    assert out.returncode == 0, out.stderr
    return rows, json.loads(out.stdout)


def test_a_damaged_row_is_reported_and_only_its_scenario_runs_again(tmp_path, capsys, finished):
    rows, whole = finished
    lines = rows.read_text().splitlines(keepends=True)
    damaged = tmp_path / "rows.jsonl"
    gone = json.loads(lines[2])["index"]
    damaged.write_text(lines[0] + lines[1] + '{"index": 1, "fau\n' + lines[3])
    rc, out, err = _campaign(capsys, "--resume", str(damaged), "--workers", "1", "--json",
                             "--quiet")  # fmt: skip
    assert rc == 0, err
    assert "damaged lines" in err and "line 3 (not JSON)" in err
    result = json.loads(out)
    assert result["table"] == whole["table"] | {"partial": False}
    after = damaged.read_text().splitlines()
    assert len(after) == 5  # the header, the two good rows, the damaged line, the re-run
    assert json.loads(after[-1])["index"] == gone


def test_a_rows_file_another_campaign_writes_is_not_resumed(tmp_path, capsys, finished):
    rows = tmp_path / "rows.jsonl"
    rows.write_bytes(finished[0].read_bytes())
    script = (
        "import fcntl, sys, time; f = open(sys.argv[1]); fcntl.flock(f, fcntl.LOCK_EX);"
        " print('held', flush=True); time.sleep(60)"
    )  # another campaign's lock
    holder = subprocess.Popen([sys.executable, "-c", script, str(rows)], stdout=subprocess.PIPE,
                              text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        rc, out, err = _campaign(capsys, "--resume", str(rows), "--workers", "1", "--quiet")
        assert rc == 2 and "being written by another campaign" in err and out == ""
    finally:
        holder.kill()
        holder.wait()
    time.sleep(0.1)
    rc, out, err = _campaign(capsys, "--resume", str(rows), "--workers", "1", "--quiet", "--json")
    assert rc == 0 and json.loads(out)["partial"] is False
