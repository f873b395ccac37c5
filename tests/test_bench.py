"""`wmm-qp bench` runs a tiny number of ticks and returns its documented JSON structure.

No timing assertions: only that every section is there, holds finite numbers, that the
ratios are the ratios of the medians it reports, and that the replayed workload makes
every candidate solve the same problems."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from wmm_qp.apps.cli import main
from wmm_qp.task import load_task
from wmm_qp_tools.bench.candidates import PHASES, PipelineTick
from wmm_qp_tools.bench.stats import stats_us
from wmm_qp_tools.bench.workload import DEFAULT_TASK, record_workload

QUICK = ["--json", "--quiet", "--ticks", "4", "--replay-s", "0.004", "--long-ticks", "6",
         "--rtf-seconds", "0.01", "--rtf-repeats", "1"]  # fmt: skip


def _run(capsys, *extra: str) -> dict:
    assert main(["bench", *QUICK, *extra]) == 0
    return json.loads(capsys.readouterr().out)


def _finite_stats(entry: dict) -> None:
    assert entry["n"] > 0, entry
    for key in ("median_us", "p99_us", "max_us", "mean_us"):
        assert math.isfinite(entry[key]) and entry[key] > 0, (key, entry)
    assert entry["median_us"] <= entry["p99_us"] <= entry["max_us"]


def test_bench_json_has_every_section_with_finite_numbers(capsys):
    r = _run(capsys, "--solvers", "daqp-hier,proxsuite-warm")
    assert set(r) >= {"meta", "full_tick", "phases", "single_level", "floor", "long_ticks",
                      "rtf", "ratios", "targets"}  # fmt: skip
    expected_full = {"pinv", "hqp/daqp-hier", "hqp/proxsuite-warm", "wqp/daqp-hier",
                     "wqp/proxsuite-warm"}  # fmt: skip
    assert set(r["full_tick"]) == expected_full
    for entry in r["full_tick"].values():
        assert "error" not in entry
        _finite_stats(entry)
        _finite_stats(entry["cold"])
        assert entry["n"] >= 4  # warm ticks; the first of each pass is cold, apart
    assert set(r["single_level"]) == {"mink/daqp", "mink/proxqp", "peer2/daqp-hier",
                                      "peer2/proxsuite-warm", "wqp/daqp-hier",
                                      "wqp/proxsuite-warm"}  # fmt: skip
    for entry in r["single_level"].values():
        _finite_stats(entry)
    _finite_stats(r["floor"]["daqp-hier"])
    for phases in r["phases"].values():
        for name in PHASES:
            assert math.isfinite(phases[name]["median_us"]), name
        assert phases["solve"]["median_us"] > 0 and phases["feae"]["median_us"] > 0
        # the exclusive phases add up to the total, tick by tick
        parts = sum(phases[p]["mean_us"] for p in PHASES[:-1])
        assert parts == pytest.approx(phases["total"]["mean_us"], rel=1e-9)
    lt = r["long_ticks"]
    assert lt["ticks"] == 6 and 0 <= lt["over_1ms"] <= 6 and math.isfinite(lt["worst_us"])
    assert 0 <= lt["over_1ms_cpu"] <= 6
    for key in ("recording_on", "recording_off"):
        assert math.isfinite(r["rtf"][key]["rtf"]) and r["rtf"][key]["rtf"] > 0
    pinv = r["full_tick"]["pinv"]["median_us"]
    for name, value in r["ratios"]["over_pinv"].items():
        assert value == pytest.approx(r["full_tick"][name]["median_us"] / pinv)
    mink = r["single_level"][r["ratios"]["mink_reference"]]["median_us"]
    assert mink == min(r["single_level"][n]["median_us"] for n in ("mink/daqp", "mink/proxqp"))
    for key in ("peer2_over_mink", "wqp_over_mink"):
        for name, value in r["ratios"][key].items():
            assert value == pytest.approx(r["single_level"][name]["median_us"] / mink)
    for target in r["targets"].values():
        assert isinstance(target["met"], bool)


def test_the_replayed_workload_gives_every_candidate_the_same_references(robot):
    task = load_task(DEFAULT_TASK)
    workload = record_workload(task, robot, seconds=0.02)
    hqp = PipelineTick("hqp", "t", workload, robot, {"kind": "hqp", "solver": "daqp-hier"})
    pinv = PipelineTick("pinv", "t", workload, robot, {"kind": "pinv"})
    held_back, compared = False, 0
    for k in range(len(hqp.index)):
        s, i = hqp.index[k]
        _, est_a, a, _ = hqp.pipes[s].control_tick(i)
        _, est_b, b, _ = pinv.pipes[s].control_tick(i)
        hqp.pipes[s].plant.step()
        pinv.pipes[s].plant.step()
        # the same readings, so the same estimates, whatever each commands
        np.testing.assert_array_equal(est_a.f_est, est_b.f_est)
        np.testing.assert_array_equal(est_a.f_adm, est_b.f_adm)
        # and the same references until a bound holds hqp's end effector back (the
        # back-calculation then advances its admittance by what the command achieves)
        held_back |= a.status == "primary_stuck"
        if not held_back:
            np.testing.assert_array_equal(a.x_d, b.x_d)
            compared += 1
    assert compared > 0
    # the replay is of a real closed-loop run: its readings follow the run's own commands
    assert len(workload) == 2 and all(len(s.readings) == 20 for s in workload)
    q0 = robot.params.configuration("q0")
    assert np.allclose(workload[1].readings[0].q, q0, atol=1e-3)  # sensor noise only


def test_bench_table_names_every_target(capsys):
    argv = ["bench", "--quiet", "--ticks", "2", "--replay-s", "0.004", "--long-ticks", "0",
            "--rtf-seconds", "0", "--solvers", "daqp-hier"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    for word in ("full tick", "peers' problems", "floor", "phases", "hqp_over_mink_median",
                 "peer2_over_mink_median", "warm_p99_over_median"):  # fmt: skip
        assert word in out


def test_bench_rejects_an_unknown_solver_listing_the_installed_ones(capsys):
    assert main(["bench", "--quiet", "--solvers", "nope"]) == 2
    assert "daqp-hier" in capsys.readouterr().err


def test_stats_of_no_samples_are_nan_not_an_error():
    s = stats_us([])
    assert s["n"] == 0 and math.isnan(s["median_us"])


def test_bench_rtf_on_another_solver_reports_both_and_names_them(capsys):
    r = _run(capsys, "--solvers", "daqp-hier", "--long-ticks", "0", "--rtf-solver", "daqp-hier")
    rtf = r["rtf"]
    own = load_task(DEFAULT_TASK).controller.solver
    assert rtf["other_solver"] == "daqp-hier" and rtf["solver"] == own
    for key in ("recording_on", "recording_off", "other_recording_on", "other_recording_off"):
        assert math.isfinite(rtf[key]["rtf"]) and rtf[key]["rtf"] > 0
    assert {run["solver"] for run in rtf["runs"]} == {own, "daqp-hier"}
    assert main(["bench", "--quiet", "--rtf-solver", "nope"]) == 2
    assert "daqp-hier" in capsys.readouterr().err


def test_the_peer_process_answers_mink_commands_equal_to_this_process(robot, tmp_path):
    # this environment as the "peer environment" (it has mink, not PlaCo): the script's
    # protocol, its timing passes, and mink's commands equal to the in-process tick's
    import sys
    from pathlib import Path

    from wmm_qp.errors import WmmError
    from wmm_qp_tools.bench.candidates import MinkSolveIk
    from wmm_qp_tools.bench.peer import PeerProcess, peer_problem_file
    from wmm_qp_tools.bench.workload import ee_targets

    targets = ee_targets(record_workload(load_task(DEFAULT_TASK), robot, seconds=0.005), robot)
    peer_problem_file(tmp_path / "problem.npz", robot, targets)
    peer = PeerProcess(Path(sys.executable), tmp_path / "problem.npz")
    try:
        ns = peer.ask("pass mink 3")["ns"]
        assert len(ns) == 3 and all(isinstance(t, int) and t > 0 for t in ns)
        theirs = peer.ask("commands mink")["dq"]
        with pytest.raises(WmmError, match="valid ticks: mink"):
            peer.ask("pass placo 1")  # no PlaCo here: refused, the process goes on
        assert peer.ask("versions")["mink"]
    finally:
        peer.close()
    assert peer.proc.returncode == 0
    ours = MinkSolveIk("mink/daqp", "t", robot, targets, "daqp")
    assert len(theirs) == len(targets)
    for k, dq in enumerate(theirs):
        expected = ours.tick(targets[k][0], ours.se3[k])
        np.testing.assert_allclose(dq, expected, rtol=1e-9, atol=1e-12)


def test_compare_commands_counts_equal_ticks_and_ticks_without_a_solution():
    from wmm_qp_tools.bench.peer import compare_commands

    ours = [np.array([1.0, 2.0]), np.array([1.0, 0.0]), None]
    theirs = [[1.0, 2.0 + 1e-9], [1.5, 0.0], [0.0, 0.0]]
    c = compare_commands(ours, theirs)
    assert (c["compared"], c["no_solution"], c["within_1e-6"]) == (2, 1, 1)
    assert c["max_rel"] == pytest.approx(0.5)


def test_a_peer_environment_that_cannot_be_made_is_a_one_line_error(tmp_path, capsys):
    code = main(["bench", *QUICK, "--solvers", "daqp-hier", "--peer-env",
                 str(tmp_path / "env"), "--peer-python", str(tmp_path / "no_python")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--peer-env" in err[0], err
    assert not (tmp_path / "env").exists()


def test_bench_with_a_peer_environment_times_its_mink_and_compares_the_commands(capsys):
    # this environment as the peer's (mink, no PlaCo): the peer section, its mink's
    # commands equal to ours, PlaCo reported as an error, the targets still computed
    import sys

    r = _run(capsys, "--solvers", "daqp-hier", "--peer-env", sys.prefix)
    peer = r["peer_env"]
    _finite_stats(peer["mink@peer/daqp"])
    assert "valid ticks: mink" in peer["placo@peer"]["error"]
    same = r["peer_commands"]["mink@peer_vs_mink"]
    assert same["compared"] == same["within_1e-6"] > 0
    assert r["ratios"]["peer_env_over_its_mink"]["mink@peer/daqp"] == pytest.approx(1.0)
    assert set(r["targets"]) >= {"hqp_over_mink_median", "peer2_over_mink_median"}
