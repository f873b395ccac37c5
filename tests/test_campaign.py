"""The campaign: scenarios from (seed, index) only, the same table on 1 worker, 2 workers
and Ray, and a command line that prints it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wmm_qp.apps import cli
from wmm_qp.apps.campaign import CampaignSpec, make_scenario, run_campaign, summarize
from wmm_qp.errors import WmmError

SPEC = CampaignSpec(runs=4, seed=3, duration_s=1.0)


@pytest.fixture(scope="module")
def one_worker():
    return run_campaign(SPEC, workers=1)


def test_a_scenario_depends_only_on_the_seed_and_its_index(robot):
    from wmm_qp.task import load_task

    base = load_task(SPEC.base_task)
    a, desc_a = make_scenario(SPEC, 2, base, robot)
    make_scenario(SPEC, 0, base, robot)  # other draws in between change nothing
    b, desc_b = make_scenario(SPEC, 2, base, robot)
    assert desc_a == desc_b and a.faults == b.faults and a.realism == b.realism
    np.testing.assert_array_equal(a.q0, b.q0)
    c, _ = make_scenario(CampaignSpec(runs=4, seed=4, duration_s=1.0), 2, base, robot)
    assert not np.array_equal(a.q0, c.q0)


def test_the_table_is_the_same_with_one_and_two_workers(one_worker):
    two = run_campaign(SPEC, workers=2)
    assert two["runs"] == one_worker["runs"]
    assert two["table"] == one_worker["table"]
    assert one_worker["table"]["runs"] == 4 and one_worker["table"]["runs_failed"] == 0


def test_the_table_is_the_same_on_a_local_ray_instance(one_worker):
    if os.environ.get("CI"):  # CI installs the ray extra: the distributed path is checked
        import ray  # noqa: F401
    else:
        pytest.importorskip("ray")
    on_ray = run_campaign(SPEC, ray_address="local")
    assert on_ray["runs"] == one_worker["runs"]
    assert on_ray["table"] == one_worker["table"]


def test_the_table_counts_every_run_and_names_the_worst():
    rows = [
        {"index": 0, "fault": "none", "controller": "hqp", "torque_saturation_ticks": 0,
         "force_error_max_n": [1.0, 2.0, 3.0], "estimates_withheld": 0},
        {"index": 1, "fault": "nan", "controller": "hqp", "torque_saturation_ticks": 7,
         "force_error_max_n": [9.0, 2.0, 3.0], "estimates_withheld": 3},
        {"index": 2, "fault": "nan", "error": "RuntimeError: boom"},
    ]  # fmt: skip
    table = summarize(rows)
    sat = table["counts"]["torque_saturation_ticks"]
    assert (sat["total"], sat["runs"], sat["worst_run"]) == (7, 1, 1)
    assert table["runs"] == 3 and table["runs_failed"] == 1
    assert table["worst_force_error_n"] == 9.0 and table["worst_force_error_run"] == 1
    assert table["worst_force_error_trusted_n"] == 3.0
    assert table["faults"] == {"nan": 2, "none": 1}


def test_the_command_prints_the_table_as_json(capsys):
    rc = cli.main(["campaign", "--runs", "2", "--seed", "3", "--duration", "0.5",
                   "--workers", "1", "--json", "--quiet"])  # fmt: skip
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["table"]["runs"] == 2 and len(out["runs"]) == 2
    assert out["table"]["counts"]["nan_commands"]["total"] == 0


def test_one_scenario_rerun_alone_gives_the_campaigns_row_and_a_recording(
    capsys, tmp_path, one_worker
):
    from wmm_qp.records.reader import read_recording_contents

    rrd = tmp_path / "scenario.rrd"
    rc = cli.main(["campaign", "--seed", "3", "--duration", "1.0", "--scenario", "2",
                   "--rrd", str(rrd), "--json", "--quiet"])  # fmt: skip
    assert rc == 0
    row = json.loads(capsys.readouterr().out)
    assert row == next(r for r in one_worker["runs"] if r["index"] == 2)
    contents = read_recording_contents(rrd)
    assert contents.complete and contents.runlog.n == 100  # 1 s at 100 Hz
    # the same scenario of a campaign's rows file: its options, not the command line's
    rows = tmp_path / "rows.jsonl"
    assert cli.main(["campaign", "--runs", "1", "--seed", "3", "--duration", "1.0",
                     "--workers", "1", "--out", str(rows), "--json", "--quiet"]) == 0  # fmt: skip
    capsys.readouterr()
    assert cli.main(["campaign", "--rows", str(rows), "--scenario", "2", "--rrd",
                     str(rrd), "--overwrite", "--json", "--quiet"]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out) == row


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--scenario", "-1"], "--scenario"),
        (["--scenario", "1", "--runs", "3"], "--runs"),
        (["--scenario", "1", "--rows", "r.jsonl", "--seed", "2"], "--seed, --duration"),
        (["--rrd", "x.rrd"], "--scenario"),
    ],
)
def test_a_bad_scenario_option_exits_2_with_one_line(capsys, argv, match):
    rc = cli.main(["campaign", "--quiet", "--duration", "0.2", *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and match in err and "\n" not in err


def test_a_scenario_of_a_missing_rows_file_exits_2_with_one_line(capsys, tmp_path):
    rc = cli.main(["campaign", "--scenario", "1", "--rows", str(tmp_path / "none.jsonl")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "no such file" in err and "\n" not in err


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--runs", "0"], "--runs"),
        (["--controller", "magic"], "hqp"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_bad_campaign_options_exit_2_with_one_line(capsys, argv, match):
    rc = cli.main(["campaign", "--quiet", "--duration", "0.2", *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and match in err and "\n" not in err


def test_a_bad_spec_is_refused():
    with pytest.raises(WmmError, match="--duration"):
        CampaignSpec(duration_s=float("nan"))


def test_no_payload_arrives_before_the_start_up_and_startup_zero_allows_it_early(robot):
    from wmm_qp.task import load_task

    base = load_task(SPEC.base_task)
    spec = CampaignSpec(runs=60, seed=1, duration_s=5.0, startup_s=2.5)
    early = CampaignSpec(runs=60, seed=1, duration_s=5.0, startup_s=0.0)
    starts, starts_early = [], []
    for k in range(60):
        for s, out in ((spec, starts), (early, starts_early)):
            task, _ = make_scenario(s, k, base, robot)
            out += [g.start_s for g in task.forces.segments if g.kind == "payload"]
    assert len(starts) > 10
    assert min(starts) >= 2.5
    assert min(starts_early) < 1.0
    with pytest.raises(WmmError, match="--startup"):
        CampaignSpec(startup_s=-1.0)


# ---- interruption, orphans, resume (real processes and signals) ----------------------------
def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # as a terminal's Ctrl-C finds it


def _campaign_until_rows(rows: Path, n_rows: int) -> tuple[subprocess.Popen, list[int]]:
    """SPEC's campaign on 2 workers, once ``n_rows`` rows are in its rows file."""
    cmd = [sys.executable, "-m", "wmm_qp.apps.cli", "campaign", "--runs", str(SPEC.runs),
           "--seed", str(SPEC.seed), "--duration", str(SPEC.duration_s), "--workers", "2",
           "--quiet", "--out", str(rows)]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,  # its own group, as a terminal's job
                            preexec_fn=_default_sigint)  # fmt: skip
    deadline = time.monotonic() + 300
    while not (rows.exists() and len(rows.read_text().splitlines()) > n_rows):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    return proc, _children(proc.pid)


def _gone(pids: list[int], wait_s: float = 30.0) -> bool:
    deadline = time.monotonic() + wait_s
    while any(Path(f"/proc/{p}").exists() for p in pids):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_prints_the_finished_runs_marked_partial_and_resume_completes_the_table(
    tmp_path, capsys, one_worker
):
    rows = tmp_path / "rows.jsonl"
    proc, workers = _campaign_until_rows(rows, 1)
    assert len(workers) >= 2  # the pool's workers (and the resource tracker)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole group
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "partial" in out and "--resume" in err
    assert _gone(workers)
    assert len(rows.read_text().splitlines()) - 1 >= 1
    rc = cli.main(["campaign", "--resume", str(rows), "--workers", "1", "--json", "--quiet"])
    resumed = json.loads(capsys.readouterr().out)
    assert rc == 0 and resumed["partial"] is False
    table = {k: v for k, v in resumed["table"].items() if k != "partial"}
    assert table == one_worker["table"]  # as if it had never stopped
    assert len(rows.read_text().splitlines()) - 1 == SPEC.runs


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_the_workers_end_with_their_parent_and_the_finished_rows_stay(tmp_path, sig):
    rows = tmp_path / "rows.jsonl"
    proc, workers = _campaign_until_rows(rows, 1)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == (130 if sig == signal.SIGTERM else -signal.SIGKILL), err
    assert _gone(workers)  # no orphan: neither a worker nor the resource tracker
    kept = [json.loads(line) for line in rows.read_text().splitlines()[1:]]
    assert kept and all("index" in r for r in kept)
    if sig == signal.SIGTERM:
        assert "partial" in out
