"""The campaign: scenarios from (seed, index) only, the same table on 1 worker, 2 workers
and Ray, and a command line that prints it."""

from __future__ import annotations

import json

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
