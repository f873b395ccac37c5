"""The support mode: it catches a stumble, ignores a slow lean, and lets go smoothly."""

import numpy as np
import pytest

from wmm_qp.control.admittance import AdmittanceConfig, AdmittanceFilter, AdmittanceState
from wmm_qp.control.support import SupportConfig, SupportMode
from wmm_qp.runtime import run_task
from wmm_qp.task import load_task

DT = 0.01


def _drive(mode: SupportMode, forces: list[np.ndarray]) -> list[bool]:
    state, out = AdmittanceState.rest(), []
    for f in forces:
        out.append(mode.observe(f, state))
        state = mode.next(state, f)
    return out


def _ramp(f0, f1, seconds):
    n = int(round(seconds / DT))
    return [np.asarray(f0) + (np.asarray(f1) - np.asarray(f0)) * (k + 1) / n for k in range(n)]


def test_a_sudden_heavy_load_with_a_push_triggers_and_a_slow_lean_does_not():
    cfg, adm = SupportConfig(), AdmittanceConfig()
    lead = [np.array([14.0, 0.0, 0.0])] * 100
    stumble = _ramp([14.0, 0.0, 0.0], [39.0, 0.0, -50.0], 0.2) + [np.array([39.0, 0, -50])] * 50
    on = _drive(SupportMode(cfg, adm, DT), lead + stumble)
    assert not any(on[:100]) and on[-1]
    lean = _ramp([14.0, 0.0, 0.0], [39.0, 0.0, -50.0], 3.0) + [np.array([39.0, 0, -50])] * 50
    assert not any(_drive(SupportMode(cfg, adm, DT), lead + lean))  # the same load, slowly
    straight_down = _ramp([0.0, 0.0, 0.0], [0.0, 0.0, -60.0], 0.2) + [np.array([0, 0, -60.0])] * 50
    assert not any(_drive(SupportMode(cfg, adm, DT), lead + straight_down))  # no push with it


def test_the_mode_holds_the_handle_near_where_it_triggered_and_releases_after_the_hold():
    cfg, adm = SupportConfig(), AdmittanceConfig()
    mode = SupportMode(cfg, adm, DT)
    fall = np.array([39.0, 0.0, -50.0])
    forces = [np.array([14.0, 0.0, 0.0])] * 100 + _ramp([14, 0, 0], fall, 0.2) + [fall] * 200
    forces += [np.array([14.0, 0.0, 0.0])] * 200
    state, on, states = AdmittanceState.rest(), [], []
    for f in forces:
        on.append(mode.observe(f, state))
        state = mode.next(state, f)
        states.append(state)
    k = on.index(True)
    x_then = states[k].x_e_m[0]
    held = [s.x_e_m[0] for s, o in zip(states, on, strict=True) if o]
    # stiff: the push moves the handle by about F / K_s beyond where it was caught
    assert max(held) - x_then < 0.05
    assert not on[-1] and mode.triggers == 1
    release = len(on) - 1 - on[::-1].index(True)
    assert (release - (100 + 20 + 200)) * DT == pytest.approx(cfg.release_hold_s, abs=3 * DT)
    # no jump: the velocity is continuous across the release
    v = np.array([s.dx_e_m_s[0] for s in states])
    assert abs(v[release + 1] - v[release]) < 0.01
    # off again, the compliant admittance: a steady 14 N lead goes to 14 / B_d
    compliant = AdmittanceFilter(adm, DT)
    mine, theirs = mode.next(states[-1], forces[-1]), compliant.next(states[-1], forces[-1])
    np.testing.assert_array_equal(mine.x_e_m, theirs.x_e_m)
    np.testing.assert_array_equal(mine.dx_e_m_s, theirs.dx_e_m_s)


def test_the_stumble_task_holds_the_handle_and_carries_the_weight():
    task = load_task("tasks/stumble.toml").with_overrides(duration_s=12.0)
    on = run_task(task)
    off = run_task(task.with_overrides(support={"enabled": False}))
    seg = task.forces.segments[1]

    def travel(result):
        t, x = result.log["t_s"], result.log["x_ee_m"]
        i0, i1 = np.searchsorted(t, seg.start_s), np.searchsorted(t, seg.end_s)
        return float(np.linalg.norm(x[i1, :2] - x[i0, :2]))

    assert on.metrics["support_mode_triggers"] == 1
    assert off.metrics["support_mode_triggers"] is None
    assert travel(on) < 0.2 * travel(off)
    assert on.metrics["torque_saturation_ticks"] == 0
    sink = -on.metrics["segments"][1]["steady_dz_m"]
    assert sink == pytest.approx(50.0 / task.admittance.K_d[2], rel=0.10)


def test_a_walk_without_a_stumble_never_triggers_it():
    task = load_task("tasks/guided_walk.toml").with_overrides(duration_s=30.0)
    assert run_task(task).metrics["support_mode_triggers"] == 0


def test_the_release_load_must_be_below_the_trigger_load():
    with pytest.raises(ValueError, match="release_down_n"):
        SupportMode(SupportConfig(release_down_n=50.0), AdmittanceConfig(), DT)


def test_a_saturated_joint_blocks_the_trigger():
    tau_lim = np.full(7, 40.0)
    mode = SupportMode(SupportConfig(), AdmittanceConfig(), DT, tau_lim)
    state = AdmittanceState.rest()
    lead = [np.array([14.0, 0.0, 0.0])] * 100
    saturated = np.array([0, 40.0, 0, 0, 0, 0, 0])
    for f in lead + _ramp([14, 0, 0], [39, 0, -50], 0.2) + [np.array([39.0, 0, -50])] * 20:
        assert not mode.observe(f, state, saturated)
        state = mode.next(state, f)
    assert mode.observe(np.array([39.0, 0, -50]), state, np.zeros(7))
