"""Obstacles, clearances and the collision constraint (real MuJoCo geometry queries)."""

import mujoco
import numpy as np
import pytest

from wmm_qp.control.constraints.collision import CollisionAvoidance
from wmm_qp.errors import TaskFileError
from wmm_qp.robot.clearance import ClearanceScene
from wmm_qp.robot.obstacle import Obstacle
from wmm_qp.sim.forces import ForceSchedule
from wmm_qp.task import load_task
from wmm_qp.testing import make

OBSTACLES = (
    Obstacle("wall", "box", (0.75, 0.0, 0.0), (0.05, 2.0, 1.0), rpy_deg=(0.0, 0.0, 20.0)),
    Obstacle("post", "cylinder", (0.2, 0.55, 0.0), (0.1, 1.0)),
    Obstacle("side", "plane", (0.0, -0.55, 0.0), normal=(0.0, 1.0, 0.0)),
)


def _near_start(robot, rng):
    q = robot.q0 + rng.normal(0.0, 0.4, robot.nq)
    q[:2] = rng.normal(0.0, 0.1, 2)
    return q


def test_the_distance_rate_matches_a_finite_difference_of_the_distance(robot):
    scene = ClearanceScene(robot.params, OBSTACLES, margin_m=0.4, self_margin_m=0.15)
    rng = np.random.default_rng(3)
    errors, selfs, eps = [], 0, 1e-5
    for _ in range(150):
        q = _near_start(robot, rng)
        c = scene.contacts(q)
        if not len(c):
            continue
        rows = scene.rate_rows(c)
        dq = rng.normal(0.0, 1.0, robot.nq)
        moved = scene.contacts(q + eps * dq)
        for i in range(len(c)):
            same = (moved.geom1 == c.geom1[i]) & (moved.geom2 == c.geom2[i])
            if not same.any():
                continue
            fd = (moved.dist_m[same][0] - c.dist_m[i]) / eps
            errors.append(abs(fd - rows[i] @ dq) / (1.0 + abs(fd)))
            selfs += bool(c.is_self[i])
    errors = np.array(errors)
    assert errors.size > 1000 and selfs > 20
    # the distance is not differentiable where the closest features switch: rare
    assert np.mean(errors < 1e-3) > 0.99
    assert np.median(errors) < 1e-5


def test_every_pair_within_the_margin_is_reported_with_mujocos_exact_distance(robot):
    margin = 0.3
    scene = ClearanceScene(robot.params, OBSTACLES, margin_m=margin, self_margin_m=0.0)
    m, d = scene.model, scene.data
    robot_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g)
                   for g in robot.params.collision_geoms]  # fmt: skip
    obstacles = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle/{o.name}")
                 for o in OBSTACLES]  # fmt: skip
    rng = np.random.default_rng(4)
    fromto = np.zeros(6)
    seen = 0
    for _ in range(60):
        q = _near_start(robot, rng)
        c = scene.contacts(q)  # also places the geoms at q
        got = {
            (int(a), int(b)): float(x) for a, b, x in zip(c.geom1, c.geom2, c.dist_m, strict=True)
        }
        for g1 in robot_geoms:
            for g2 in obstacles:
                dist = mujoco.mj_geomDistance(m, d, g1, g2, margin, fromto)
                if dist < margin:
                    seen += 1
                    assert got.get((g1, g2)) == pytest.approx(dist, abs=1e-9)
                else:
                    assert (g1, g2) not in got
    assert seen > 200


def test_the_closest_pairs_are_the_minima_of_every_pair_within_range(robot):
    # every robot geom against every obstacle and every self pair, queried exactly, the
    # features left out: closest() prunes by the broad phase's bounds and must agree,
    # overlapping pairs (negative distances) included
    scene = ClearanceScene(robot.params, OBSTACLES, margin_m=1.0, self_margin_m=0.1)
    m, d = scene.model, scene.data
    gid = {m.geom(g).name: g for g in range(m.ngeom)}
    robot_geoms = [gid[g] for g in robot.params.collision_geoms]
    obstacles = [gid[f"obstacle/{o.name}"] for o in OBSTACLES]
    self_pairs = [(gid[a], gid[b]) for a, b in robot.params.self_pairs]
    rng = np.random.default_rng(7)
    fromto = np.zeros(6)
    overlapping = 0
    for _ in range(200):
        q = _near_start(robot, rng)
        q[:2] += rng.normal(0.0, 0.3, 2)  # into the wall and the post too
        obstacle, witness, own = scene.closest(q)  # also places the geoms at q
        best, best_fromto = np.inf, None
        for g1 in robot_geoms:
            for g2 in obstacles:
                dist = mujoco.mj_geomDistance(m, d, g1, g2, 1.0, fromto)
                if dist < 1.0 and dist < best:
                    best, best_fromto = dist, fromto.copy()
        own_best = min(
            (
                x
                for a, b in self_pairs
                if (x := mujoco.mj_geomDistance(m, d, a, b, 0.1, fromto)) < 0.1
            ),
            default=np.nan,
        )
        if best_fromto is None:
            assert np.isnan(obstacle) and witness is None
        else:
            assert obstacle == best and np.array_equal(witness, best_fromto)
            overlapping += best < 0
        assert own == own_best or (np.isnan(own) and np.isnan(own_best))
    assert overlapping > 10


def test_the_witness_points_are_the_distance_apart_along_the_normal(robot):
    scene = ClearanceScene(robot.params, OBSTACLES, margin_m=0.4, self_margin_m=0.15)
    rng = np.random.default_rng(5)
    for _ in range(40):
        c = scene.contacts(_near_start(robot, rng))
        np.testing.assert_allclose(c.p2_m - c.p1_m, c.dist_m[:, None] * c.normal, atol=1e-7)
        np.testing.assert_allclose(np.linalg.norm(c.normal, axis=1), 1.0, atol=1e-9)


def test_the_constraint_keeps_the_rate_a_finite_difference_allows_in_an_independent_solve(robot):
    """Near a wall with the end effector asked straight into it: the hqp command keeps the
    velocity damper's bound, measured by a finite difference of the true distance along
    the command, and equals an independent solve of level 1 whose rows are built from
    finite differences (not from the constraint's Jacobians), on another backend."""
    import qpsolvers

    wall = (Obstacle("wall", "box", (1.05, 0.0, 0.0), (0.05, 2.0, 1.0)),)
    spec = {"levels": [["ee_velocity"]], "constraints": ["collision"]}
    ctrl = make("hqp", robot=robot, solver="daqp-hier", stack=spec, obstacles=wall)
    coll = ctrl.stack.constraints[0]
    q = robot.q0.copy()
    q[0] = 0.2  # the handle's grip 7 cm from the wall: inside the influence distance
    twist = np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])  # straight at the wall
    state = ctrl.configuration_at(q, twist, np.zeros(3))
    decision = ctrl.decide(state)
    contacts = coll.scene.contacts(q)
    assert decision.active and len(contacts)
    d_s, d_i, xi = coll.safety_m, coll.influence_m, coll.gain_m_s
    eps = 1e-6
    moved = coll.scene.contacts(q + eps * decision.dq)
    rows, h = [], []
    for i in range(len(contacts)):
        same = (moved.geom1 == contacts.geom1[i]) & (moved.geom2 == contacts.geom2[i])
        rate = (moved.dist_m[same][0] - contacts.dist_m[i]) / eps
        bound = -xi * (contacts.dist_m[i] - d_s) / (d_i - d_s)
        assert rate >= bound - 1e-5  # the command keeps every close pair's damper
        # the pair's rate row by finite differences along each coordinate
        row = np.zeros(robot.nq)
        for k in range(robot.nq):
            e = np.zeros(robot.nq)
            e[k] = eps
            c2 = coll.scene.contacts(q + e)
            s2 = (c2.geom1 == contacts.geom1[i]) & (c2.geom2 == contacts.geom2[i])
            row[k] = (c2.dist_m[s2][0] - contacts.dist_m[i]) / eps
        rows.append(-row)
        h.append(-bound)
    coll.scene.contacts(q)  # back to q
    J = state.J
    P = J.T @ J + 1e-6 * np.eye(robot.nq)
    dq_ref = qpsolvers.solve_qp(P, -J.T @ twist, np.array(rows), np.array(h), solver="clarabel")
    assert np.linalg.norm(J @ decision.dq - twist) == pytest.approx(
        np.linalg.norm(J @ dq_ref - twist), rel=1e-3, abs=1e-5
    )
    # and going straight on would have broken the damper: the constraint did the work
    free = make("hqp", robot=robot, solver="daqp-hier", stack={"levels": [["ee_velocity"]]})
    dq_free = free.decide(free.configuration_at(q, twist, np.zeros(3))).dq
    assert (np.array(rows) @ dq_free - np.array(h)).max() > 1e-3


def test_obstacles_in_a_task_file_are_validated_with_one_line_errors(tmp_path):
    def task(body: str):
        p = tmp_path / "t.toml"
        p.write_text('name = "t"\nduration_s = 1.0\n' + body)
        return load_task(p)

    t = task('[[obstacles]]\nshape = "box"\npos_m = [1, 0, 0]\nsize_m = [0.1, 0.2, 0.3]\n')
    assert t.obstacles[0].name == "box_0" and t.obstacles[0].size_m == (0.1, 0.2, 0.3)
    cases = {
        '[[obstacles]]\nshape = "cone"\npos_m = [1, 0, 0]\n': "valid: box, cylinder, plane",
        '[[obstacles]]\nshape = "box"\npos_m = [1, 0, 0]\nsize_m = [0.1]\n': "3 positive",
        '[[obstacles]]\nshape = "box"\npos_m = [1, 0]\nsize_m = [1, 1, 1]\n': "pos_m",
        '[[obstacles]]\nshape = "plane"\npos_m = [1, 0, 0]\nnormal = [0, 0, 0]\n': "non-zero",
        '[[obstacles]]\nshape = "box"\npos_m = [1, 0, 0]\ncolour = 1\n': "unknown key",
        "[[obstacles]]\npos_m = [1, 0, 0]\n": "missing",
    }
    for body, words in cases.items():
        with pytest.raises(TaskFileError, match=words) as info:
            task(body)
        assert "\n" not in str(info.value)


def test_the_constraint_refuses_safety_distances_that_are_not_below_the_influence(robot):
    with pytest.raises(ValueError, match="safety_m: must be below influence_m"):
        CollisionAvoidance.Options(safety_m=0.3, influence_m=0.3)


def test_a_recording_shows_the_obstacles_and_the_closest_pair_within_reach(tmp_path):
    import rerun as rr

    from wmm_qp.runtime import run_task

    task = load_task("tasks/corridor_walk.toml").with_overrides(
        duration_s=0.5,
        forces=ForceSchedule(),
        obstacles=(Obstacle("near_wall", "box", (0.2, 0.62, 0.0), (1.0, 0.05, 1.0)),),
    )
    rrd = tmp_path / "near.rrd"
    result = run_task(task, rrd_path=rrd)
    pair = result.log["closest_pair_m"]
    assert np.isfinite(pair).all()  # the wall is within 0.3 m from the start
    with rr.server.Server(host="127.0.0.1", datasets={"runs": [str(rrd)]}) as server:
        dataset = server.client().get_dataset("runs")
        static = dataset.filter_contents(["/world/obstacles/**"]).reader(index=None)
        names = static.to_arrow_table().column_names
        assert any(n.startswith("/world/obstacles/near_wall:Boxes3D") for n in names)
        arrows = dataset.filter_contents(["/world/clearance/**"]).reader(index="tick")
        table = arrows.to_arrow_table()
    origins = table.column("/world/clearance/closest:Arrows3D:origins").to_pylist()
    ticks = table.column("tick").to_pylist()
    shown = [(t, o) for t, o in zip(ticks, origins, strict=True) if o]
    assert len(shown) >= 10  # 30 Hz for 0.5 s
    for t, o in shown:
        np.testing.assert_allclose(o[0], pair[t, :3], atol=1e-6)  # float32 in the file


def test_led_towards_a_wall_the_cane_slides_along_it_and_stops_when_the_push_ends():
    from wmm_qp.runtime import run_task

    task = load_task("tasks/corridor_walk.toml")
    hqp, pinv = run_task(task), run_task(task.with_overrides(controller={"kind": "pinv"}))
    assert hqp.metrics["collision_ticks"] == 0 and pinv.metrics["collision_ticks"] > 100
    # the wall is in the physics: it stops pinv's base (0.38 m deep before) at MuJoCo's
    # soft contact, a millimetre at most, pushing with the drive's force; hqp never touches
    assert hqp.metrics["contact_ticks"] == 0
    touched = pinv.metrics["contact_bodies"]["mobile_base"]
    assert touched["ticks"] > 100 and touched["force_max_n"] > 0.9 * task.plant.base_force_max_n
    assert pinv.metrics["min_clearance_m"] > -0.001
    safety = CollisionAvoidance.Options().safety_m
    assert hqp.metrics["min_clearance_m"] >= safety - 1e-4
    push = task.forces.segments[0]
    t, x = hqp.log["t_s"], hqp.log["x_ee_m"]
    # along the wall, once the base is on it: 90% of F_t / B_d at least
    i0, i1 = np.searchsorted(t, push.end_s - push.ramp_s - 6.0), np.searchsorted(t, push.end_s - 2)
    v_along = (x[i1, 0] - x[i0, 0]) / (t[i1] - t[i0])
    assert v_along >= 0.9 * push.force_world_n[0] / task.admittance.B_d[0]
    assert abs(hqp.log["clearance_m"][i0:i1] - safety).max() < 0.01  # on the wall all along
    # no wind-up: after the push, the handle comes to rest within 2 cm
    end = np.searchsorted(t, push.end_s)
    assert np.linalg.norm(x[-1, :2] - x[end, :2]) < 0.02
    assert np.linalg.norm(x[-1, :2] - x[-100, :2]) < 1e-3


def test_led_off_centre_through_a_doorway_the_cane_gets_through_without_touching():
    from wmm_qp.runtime import run_task

    task = load_task("tasks/doorway.toml")
    hqp, pinv = run_task(task), run_task(task.with_overrides(controller={"kind": "pinv"}))
    assert hqp.metrics["collision_ticks"] == 0 and pinv.metrics["collision_ticks"] > 100
    jamb = task.obstacles[0]
    base_x = hqp.log["q"][:, 0]
    assert base_x[-1] > jamb.pos_m[0] + 0.5  # the whole base is through
