"""`wmm-qp bench` runs a tiny number of ticks and returns its documented JSON structure.

No timing assertions: only that every section is there, holds finite numbers, and
that the ratios are the ratios of the medians it reports."""

from __future__ import annotations

import json
import math

import pytest

from wmm_qp.apps.bench import DEFAULT_TASK, PHASES, stats_us
from wmm_qp.apps.cli import main
from wmm_qp.task import load_task


def _run(capsys, *extra: str) -> dict:
    argv = ["bench", "--json", "--quiet", "--ticks", "4", "--configs", "2", "--long-ticks",
            "6", "--rtf-seconds", "0.01", "--rtf-repeats", "1", *extra]  # fmt: skip
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def _finite_stats(entry: dict) -> None:
    assert entry["n"] > 0, entry
    for key in ("median_us", "p99_us", "max_us", "mean_us"):
        assert math.isfinite(entry[key]) and entry[key] > 0, (key, entry)
    assert entry["median_us"] <= entry["p99_us"] <= entry["max_us"]


def test_bench_json_has_every_section_with_finite_numbers(capsys):
    r = _run(capsys, "--solvers", "daqp-hier,proxsuite-warm")
    assert set(r) >= {"meta", "full_tick", "phases", "single_level", "long_ticks", "rtf",
                      "ratios", "targets"}  # fmt: skip
    expected_full = {"pinv", "hqp/daqp-hier", "hqp/proxsuite-warm", "wqp/daqp-hier",
                     "wqp/proxsuite-warm"}  # fmt: skip
    assert set(r["full_tick"]) == expected_full
    for entry in r["full_tick"].values():
        assert "error" not in entry
        _finite_stats(entry)
        assert entry["n"] == 4  # 2 rounds of 2 configurations, warm-up untimed
    assert set(r["single_level"]) == {"mink/daqp", "mink/proxqp", "wqp/daqp-hier",
                                      "wqp/proxsuite-warm"}  # fmt: skip
    for entry in r["single_level"].values():
        _finite_stats(entry)
    for phases in r["phases"].values():
        for name in PHASES:
            assert math.isfinite(phases[name]["median_us"]), name
        assert phases["solve"]["median_us"] > 0 and phases["feae_gradient"]["median_us"] > 0
    lt = r["long_ticks"]
    assert lt["ticks"] == 6 and 0 <= lt["over_1ms"] <= 6 and math.isfinite(lt["worst_us"])
    for key in ("recording_on", "recording_off"):
        assert math.isfinite(r["rtf"][key]["rtf"]) and r["rtf"][key]["rtf"] > 0
    # the ratios are those of the reported medians
    pinv = r["full_tick"]["pinv"]["median_us"]
    for name, value in r["ratios"]["over_pinv"].items():
        assert value == pytest.approx(r["full_tick"][name]["median_us"] / pinv)
    mink = r["single_level"][r["ratios"]["mink_reference"]]["median_us"]
    assert mink == min(r["single_level"][n]["median_us"] for n in ("mink/daqp", "mink/proxqp"))
    for name, value in r["ratios"]["wqp_over_mink"].items():
        assert value == pytest.approx(r["single_level"][name]["median_us"] / mink)
    for target in r["targets"].values():
        assert isinstance(target["met"], bool)


def test_bench_table_names_every_target(capsys):
    argv = ["bench", "--quiet", "--ticks", "2", "--configs", "2", "--long-ticks", "0",
            "--rtf-seconds", "0", "--solvers", "daqp-hier"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    for word in ("full tick", "single-level", "phases", "hqp_over_mink_median",
                 "wqp_over_mink_median", "hqp_p99_us"):  # fmt: skip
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
