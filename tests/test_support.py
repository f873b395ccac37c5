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


def test_a_sudden_heavy_load_with_a_push_triggers_at_once():
    cfg, adm = SupportConfig(), AdmittanceConfig()
    lead = [np.array([14.0, 0.0, 0.0])] * 100
    stumble = _ramp([14.0, 0.0, 0.0], [39.0, 0.0, -50.0], 0.2) + [np.array([39.0, 0, -50])] * 50
    on = _drive(SupportMode(cfg, adm, DT), lead + stumble)
    # the first tick the load reaches trigger_down_n (16 of the 20-tick ramp), long
    # before the sustained test could see a mean of rated_lean_n
    assert on.index(True) == 100 + 15
    straight_down = _ramp([0.0, 0.0, 0.0], [0.0, 0.0, -60.0], 0.2) + [np.array([0, 0, -60.0])] * 50
    late = _drive(SupportMode(cfg, adm, DT), lead + straight_down).index(True)
    # no push: the sustained test, half of sustained_s after the load crossed 40 N (tick 13)
    assert late - (100 + 13) == pytest.approx(0.5 * cfg.sustained_s / DT, abs=1)


@pytest.mark.parametrize(
    "seconds, f_peak",
    [(1.0, [25.0, 0.0, -50.0]), (2.0, [25.0, 0.0, -50.0]), (4.0, [25.0, 0.0, -50.0]),
     (3.0, [10.0, -20.0, -45.0]), (2.5, [0.0, 0.0, -42.0]), (0.3, [-10.0, 15.0, -80.0])],
)  # fmt: skip
def test_a_lean_that_grows_beyond_the_rated_lean_triggers_however_slowly(seconds, f_peak):
    cfg, adm = SupportConfig(), AdmittanceConfig()
    lead = [np.array([10.0, 0.0, 0.0])] * 100
    lean = _ramp(lead[0], f_peak, seconds) + [np.array(f_peak)] * 100
    on = _drive(SupportMode(cfg, adm, DT), lead + lean)
    down = [-f[2] for f in lead + lean]
    crossed = next(k for k, d in enumerate(down) if d >= cfg.rated_lean_n)
    # the mean over sustained_s reaches the rated lean half that time after the crossing
    assert 0 <= on.index(True) - crossed <= 0.5 * cfg.sustained_s / DT + 1


def test_heavy_leans_within_the_rated_lean_and_short_spikes_beyond_it_do_not_trigger():
    cfg, adm = SupportConfig(), AdmittanceConfig()
    rng = np.random.default_rng(3)
    t = np.arange(1000) * DT
    # brisk walking: a 40 N lead (0.2 m/s at B_d 200 N s/m) with 25 N of 2 Hz gait ripple
    # and lateral sway, leaning 35 N: beyond none of the trigger loads but in size
    walk = np.stack([40.0 + 25.0 * np.sin(2 * np.pi * 2.0 * t),
                     10.0 * np.sin(2 * np.pi * 1.0 * t),
                     -35.0 - 3.0 * np.sin(2 * np.pi * 2.0 * t)], axis=1)  # fmt: skip
    walk += rng.normal(0.0, 0.5, walk.shape)  # the estimate's noise
    assert not any(_drive(SupportMode(cfg, adm, DT), list(walk)))
    # a 70 N jolt for 0.1 s (a step down a kerb), without a push
    jolt = [np.zeros(3)] * 50 + [np.array([0.0, 0.0, -70.0])] * 10 + [np.zeros(3)] * 100
    assert not any(_drive(SupportMode(cfg, adm, DT), jolt))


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
    assert on.metrics["watchdog_holds"] == off.metrics["watchdog_holds"] == 0
    assert travel(on) < 0.2 * travel(off)
    assert on.metrics["torque_saturation_ticks"] == 0
    sink = -on.metrics["segments"][1]["steady_dz_m"]
    assert sink == pytest.approx(50.0 / task.admittance.K_d[2], rel=0.10)


def test_a_walk_without_a_stumble_never_triggers_it():
    task = load_task("tasks/guided_walk.toml").with_overrides(duration_s=30.0)
    metrics = run_task(task).metrics
    assert metrics["support_mode_triggers"] == 0
    assert metrics["watchdog_holds"] == 0


def test_the_release_load_must_be_below_the_trigger_load():
    with pytest.raises(ValueError, match="release_down_n"):
        SupportMode(SupportConfig(release_down_n=50.0), AdmittanceConfig(), DT)
    with pytest.raises(ValueError, match="rated_lean_n"):
        SupportMode(SupportConfig(rated_lean_n=15.0), AdmittanceConfig(), DT)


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


def _lean_task(segments, duration_s):
    from wmm_qp.sim.forces import ForceSchedule

    task = load_task("tasks/stumble.toml")
    return task.with_overrides(forces=ForceSchedule(segments), duration_s=duration_s)


def _crossing_and_trigger(result, rated_n):
    t, down = result.log["t_s"], -result.log["f_true_world_n"][:, 2]
    on = result.log["support_mode"] > 0.5
    return t[np.argmax(down >= rated_n)], (t[np.argmax(on)] if on.any() else np.inf)


def test_a_slow_lean_with_a_lateral_part_triggers_within_0_3_s_of_crossing_the_rated_lean():
    from wmm_qp.sim.forces import ForceSegment

    # growing over 2 s to 15 N forward, 20 N sideways, 50 N down (the rise the sudden test
    # needs, 30 N within 0.5 s, never comes)
    task = _lean_task([ForceSegment(1.5, 6.0, (15.0, 20.0, -50.0), ramp_s=2.0)], 3.6)
    result = run_task(task)
    crossed, triggered = _crossing_and_trigger(result, task.support.rated_lean_n)
    assert 0.0 <= triggered - crossed <= 0.3
    assert result.metrics["support_mode_triggers"] == 1
    assert result.metrics["watchdog_holds"] == 0


def test_brisk_walking_with_gait_ripple_never_triggers_and_a_fall_while_walking_does():
    from wmm_qp.sim.forces import ForceSegment

    # 0.2 m/s (40 N at B_d = 200 N s/m) with 25 N of 2 Hz ripple on the lead, 10 N down;
    # then the user falls onto the cane over 1 s
    walk = ForceSegment(1.2, 6.0, (25.0, 0.0, 0.0), ramp_s=1.0, shape="sine",
                        frequency_hz=2.0, offset_world_n=(40.0, 0.0, -10.0))  # fmt: skip
    fall = ForceSegment(4.5, 7.0, (10.0, 0.0, -40.0), ramp_s=1.0)
    task = _lean_task([walk, fall], 5.8)
    result = run_task(task)
    crossed, triggered = _crossing_and_trigger(result, task.support.rated_lean_n)
    assert 0.0 <= triggered - crossed <= 0.3
    assert result.metrics["support_mode_triggers"] == 1  # none while walking
    assert result.metrics["watchdog_holds"] == 0
