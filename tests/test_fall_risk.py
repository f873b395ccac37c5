"""The campaign's fall-risk family and the handle-drop metric: scenarios drawn from (seed,
index) alone, covering every kind, with the layouts the family promises; the safety
family's draws as they were before the family existed; and ``handle_drop_m`` measuring
a sink of the handle against the admittance's step response worked out by hand."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math

import numpy as np
import pytest

from wmm_qp.apps import cli
from wmm_qp.apps.campaign import CampaignSpec, make_scenario
from wmm_qp.apps.campaign_fall_risk import FALL_RISK_KINDS, _clearance
from wmm_qp.records.metrics import handle_drop_m
from wmm_qp.records.runlog import RunLog

FALL = CampaignSpec(runs=12, seed=5, family="fall_risk")


@pytest.fixture(scope="module")
def base():
    from wmm_qp.task import load_task

    return load_task(FALL.base_task)


def _fingerprint(task, desc) -> str:
    """What a scenario is: its description, start, forces, obstacles, and the realism and
    fault values the campaign draws (a fault field left at its default is not drawn)."""
    faults = {f.name: getattr(task.faults, f.name) for f in dataclasses.fields(task.faults)
              if getattr(task.faults, f.name) != f.default}  # fmt: skip
    realism = {k: getattr(task.realism, k)
               for k in ("seed", "mass_error", "com_error_m", "friction_error")}  # fmt: skip
    doc = {
        "desc": desc,
        "q0": task.q0.tolist(),
        "duration_s": task.duration_s,
        "forces": [s.as_table() for s in task.forces.segments],
        "obstacles": [
            [o.name, o.shape, list(o.pos_m), list(o.size_m), list(o.rpy_deg)]
            for o in task.obstacles
        ],  # fmt: skip
        "realism": realism,
        "faults": {k: list(v) if isinstance(v, tuple) else v for k, v in faults.items()},
    }
    return json.dumps(doc, sort_keys=True, default=str)


# sha256 of the fingerprints of scenarios 0-5 of CampaignSpec(runs=6, seed=7), made by
# the campaign before the fall-risk family existed (its module at that commit, run with
# this file's _fingerprint)
SAFETY_SEED7_SHA256 = "bce5b41360d9683652904cb90423bc306de8a7b1a1e20279c93ca8c9fea43b54"


def test_the_safety_familys_scenarios_are_those_drawn_before_the_fall_risk_family(robot):
    from wmm_qp.task import load_task

    spec = CampaignSpec(runs=6, seed=7)
    assert spec.family == "safety"
    base = load_task(spec.base_task)
    h = hashlib.sha256()
    for k in range(6):
        h.update(_fingerprint(*make_scenario(spec, k, base, robot)).encode())
    assert h.hexdigest() == SAFETY_SEED7_SHA256


def _lead_direction(task) -> np.ndarray:
    f = task.forces.segments[0].force_world_n
    return np.array(f[:2]) / np.linalg.norm(f[:2])


def test_fall_risk_scenarios_are_reproducible_and_each_kind_has_its_layout(base, robot):
    seen = {}
    for k in range(len(FALL_RISK_KINDS)):
        task, desc = make_scenario(FALL, k, base, robot)
        make_scenario(FALL, k + 6, base, robot)  # other draws in between change nothing
        again, desc_again = make_scenario(FALL, k, base, robot)
        assert _fingerprint(task, desc) == _fingerprint(again, desc_again)
        assert desc["family"] == "fall_risk"
        assert task.duration_s == (18.0 if desc["kind"] == "corner" else 10.0)
        seen[desc["kind"]] = (task, desc)
    assert set(seen) == set(FALL_RISK_KINDS)
    for kind in ("obstacle", "gap", "corner", "dead_end"):
        task, desc = seen[kind]
        assert task.obstacles, kind
        # the robot starts clear of its surroundings, and the user leads it into them
        assert _clearance(robot, task.q0, task.obstacles) >= 0.05, kind
        u = _lead_direction(task)
        ahead = [np.dot(np.array(o.pos_m[:2]) - task.q0[:2], u) for o in task.obstacles]
        assert max(ahead) > 0.5, kind
    task, desc = seen["obstacle"]
    tops = [o.pos_m[2] + o.size_m[-1] for o in task.obstacles if o.shape == "box"]
    floor = -0.424
    assert 0.1 <= max(tops) - floor <= 0.5 + 1e-9  # a low box or a table, from the floor
    task, desc = seen["gap"]
    left, right = task.obstacles
    v = np.array([-_lead_direction(task)[1], _lead_direction(task)[0]])
    between = abs(np.dot(np.subtract(left.pos_m[:2], right.pos_m[:2]), v))
    assert between - left.size_m[1] - right.size_m[1] == pytest.approx(desc["gap_m"], abs=1e-3)
    assert 0.60 <= desc["gap_m"] <= 0.85
    task, _ = seen["lean"]
    downs = [-s.force_world_n[2] for s in task.forces.segments]
    assert 30.0 <= max(downs) <= 80.0
    task, _ = seen["stumble"]
    (walk,) = [s for s in task.forces.segments if s.shape == "sine"]
    assert 1.0 <= walk.frequency_hz <= 2.0
    assert 10.0 <= float(np.linalg.norm(walk.force_world_n)) <= 25.0
    other = CampaignSpec(runs=12, seed=6, family="fall_risk")
    assert not np.array_equal(make_scenario(other, 4, base, robot)[0].q0, seen["lean"][0].q0)


def _crafted_log(n: int, dt: float, f_z: np.ndarray, z: np.ndarray) -> RunLog:
    log = RunLog(capacity=n, meta={
        "controller": "hqp", "control_dt_s": dt, "M_d": [100.0, 100.0, 100.0],
        "B_d": [200.0, 200.0, 550.0], "K_d": [0.0, 0.0, 1500.0],
    })  # fmt: skip
    for i in range(n):
        log.data["t_s"][i] = i * dt
        log.data["f_true_world_n"][i] = (0.0, 0.0, f_z[i])
        log.data["x_ee_m"][i] = (0.6, 0.0, z[i])
        log.data["status"][i] = 0
        log.data["nan_command"][i] = 0
        log.commit()
    return log


def _step_response(t: np.ndarray, f_n: float, m: float, b: float, k: float) -> np.ndarray:
    """x(t) of m x'' + b x' + k x = f (a step at t = 0, from rest; underdamped):
    f / k (1 - e^(-zeta w t) (cos(w_d t) + zeta w / w_d sin(w_d t)))."""
    w = math.sqrt(k / m)
    zeta = b / (2.0 * math.sqrt(k * m))
    w_d = w * math.sqrt(1.0 - zeta**2)
    decay = np.exp(-zeta * w * t)
    return f_n / k * (1.0 - decay * (np.cos(w_d * t) + zeta * w / w_d * np.sin(w_d * t)))


def test_handle_drop_is_the_sink_below_the_admittances_step_response():
    dt, n, t_on = 0.01, 600, 1.0
    t = np.arange(n) * dt
    f_z = np.where(t >= t_on, -45.0, 0.0)
    # where the vertical admittance puts the handle under that step, from its ODE's
    # closed form (the log's position trails the force by one tick)
    z0 = 0.49
    follows = z0 + np.where(t > t_on, _step_response(t - t_on - dt, -45.0, 100.0, 550.0, 1500.0),
                            0.0)  # fmt: skip
    assert handle_drop_m(_crafted_log(n, dt, f_z, follows)) < 1e-3
    # the same handle giving way by 4 cm (a smooth dip) from 3 s to 4 s
    dip = 0.04 * np.sin(np.pi * np.clip(t - 3.0, 0.0, 1.0)) ** 2
    drop = handle_drop_m(_crafted_log(n, dt, f_z, follows - dip))
    assert drop == pytest.approx(0.04, abs=1e-3)
    # a handle that stays up where it should sink 3 cm (-45 N / 1500 N/m) is no drop
    assert handle_drop_m(_crafted_log(n, dt, f_z, np.full(n, z0))) == 0.0


def test_a_handle_held_by_the_watchdog_is_not_a_drop_when_the_hand_lightens():
    from wmm_qp.status import STATUS_CODES

    dt, n = 0.01, 600
    t = np.arange(n) * dt
    f_z = np.where(t >= 1.0, -45.0, 0.0) + np.where(t >= 3.5, 30.0, 0.0)
    z0 = 0.49
    follows = z0 + np.where(t > 1.0, _step_response(t - 1.0 - dt, -45.0, 100.0, 550.0, 1500.0),
                            0.0)  # fmt: skip
    held_from = int(3.0 / dt)
    z = follows.copy()
    z[held_from:] = follows[held_from]  # held where it was: it does not rise with the hand
    log = _crafted_log(n, dt, f_z, z)
    assert handle_drop_m(log) > 0.015  # read as followed: 30 N / 1500 N/m = 2 cm below
    log.data["status"][held_from:n] = STATUS_CODES["watchdog_hold"]
    assert handle_drop_m(log) < 1e-3


def test_each_family_runs_on_its_own_base_task_unless_one_is_given():
    from wmm_qp.apps.campaign import FAMILY_TASKS
    from wmm_qp.task import load_task

    assert CampaignSpec().base_task == str(FAMILY_TASKS["safety"])
    assert FALL.base_task == str(FAMILY_TASKS["fall_risk"])
    given = CampaignSpec(family="fall_risk", base_task=str(FAMILY_TASKS["safety"]))
    assert given.base_task == str(FAMILY_TASKS["safety"])
    # the fall-risk cane is rated for the family's heaviest lean
    fall = load_task(FALL.base_task)
    assert _rated_load_n(fall) >= 80.0
    assert _rated_load_n(load_task(FAMILY_TASKS["safety"])) == 30.0


def _rated_load_n(task) -> float:
    """The rated load the task's default stack gives its headroom task."""
    return next(b.params["rated_load_n"] for b in task.stack.blocks if b.name == "torque_headroom")


def test_an_unknown_family_exits_2_with_one_line(capsys):
    rc = cli.main(["campaign", "--quiet", "--family", "nope"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "fall_risk" in err and "\n" not in err


def test_a_short_duration_cuts_the_fall_risk_scenarios_short_without_breaking_them(base, robot):
    for T in (0.3, 2.0):
        spec = CampaignSpec(runs=6, seed=5, family="fall_risk", duration_s=T)
        for k in range(6):
            task, _ = make_scenario(spec, k, base, robot)
            assert task.duration_s == T
            assert all(s.start_s < T for s in task.forces.segments)


def test_the_fall_risk_table_totals_each_kind_and_counts_a_drop_beyond_1_cm():
    from wmm_qp.apps.campaign import summarize

    rows = [
        {"index": 0, "fault": "none", "kind": "gap", "controller": "hqp",
         "torque_saturation_ticks": 5, "handle_drop_m": 0.3, "handle_drops": 1},
        {"index": 1, "fault": "none", "kind": "gap", "controller": "hqp",
         "torque_saturation_ticks": 0, "handle_drop_m": 0.004, "handle_drops": 0},
        {"index": 2, "fault": "none", "kind": "lean", "controller": "hqp",
         "torque_saturation_ticks": 2, "handle_drop_m": 0.02, "handle_drops": 1},
    ]  # fmt: skip
    table = summarize(rows)
    gap = table["kinds"]["gap"]
    assert (gap["runs"], gap["torque_saturation_ticks"], gap["runs_saturated"]) == (2, 5, 1)
    assert gap["worst_handle_drop_m"] == 0.3 and gap["handle_drops"] == 1
    assert table["counts"]["handle_drops"]["total"] == 2
    assert (table["worst_handle_drop_m"], table["worst_handle_drop_run"]) == (0.3, 0)
