"""SSC: grid, corridor, QP and Frenet -> Cartesian on hand-made scenes (no env, no EUDM)."""

import dataclasses

import numpy as np
import pytest

from epsilon_gym.bench.ssc import bench_ssc
from epsilon_gym.planners.control.fallback import fallback_trajectory
from epsilon_gym.planners.ssc import SscConfig, SscFailure, SscPlanner
from epsilon_gym.planners.ssc.grid import interp_rows
from epsilon_gym.planners.ssc.qp import QpConfig, evaluate
from epsilon_gym.testing import Car, make_decision, make_scene, random_scenes
from epsilon_gym.traffic.collision import boxes_overlap
from epsilon_gym.traffic.frenet import lane_heading, to_cartesian, to_frenet
from epsilon_gym.traffic.road import Lane, RoadGeometry

# ego at s = 100 m in lane 1 of 4
TRAFFIC = [Car(1, 50.0, 20.0), Car(0, -60.0, 24.0), Car(0, 90.0, 25.0), Car(2, 35.0, 23.0),
           Car(2, -50.0, 25.0)]


def _plans():
    scene = make_scene(TRAFFIC, ego_lane=1, ego_s=100.0, ego_speed=24.0, lanes=4)
    return [(scene, make_decision(scene, target_lane=t)) for t in (None, 0, 2)]


@pytest.fixture(scope="module")
def plans():
    out = []
    for scene, dec in _plans():
        res = SscPlanner().plan(scene, dec)
        assert res.ok, (res.failure, res.message)
        out.append((scene, dec, res))
    return out


def test_results_report_status_and_timing(plans):
    for _, _, res in plans:
        assert res.failure is None and res.status == "solved" and res.iterations > 0
        t = res.timing_ms
        assert min(t.grid, t.corridor, t.qp) > 0 and t.total >= t.grid + t.corridor + t.qp
        assert len(res.cubes) >= 3 and res.trajectory.t[-1] >= 3.0


def test_every_cube_is_free_in_the_grid(plans):
    for _, _, res in plans:
        occ = res.grid.occ
        assert occ.any()  # the agents and the road edges are rendered
        for c in res.cubes:
            i0, i1, j0, j1, k0, k1 = c.cells
            assert k1 > k0 and not occ[k0:k1, i0:i1 + 1, j0:j1 + 1].any()
        for a, b in zip(res.cubes[:-1], res.cubes[1:], strict=True):
            assert a.t_hi == pytest.approx(b.t_lo)  # touching in time


def test_cubes_keep_the_whole_footprint_clear(plans):
    """Independent of the grid: the ego box anywhere in a cube (heading along the lane) never
    overlaps an agent box at any time of the cube."""
    for scene, dec, res in plans:
        ref = scene.road.lanes[dec.target_lane]
        ag = dec.agents
        t_ag = np.concatenate([[0.0], np.asarray(dec.ego.t) - scene.time])
        for c in res.cubes:
            t = np.linspace(c.t_lo, c.t_hi, 9)
            ss, dd = np.meshgrid(np.linspace(c.s_lo, c.s_hi, 7), np.linspace(c.d_lo, c.d_hi, 7))
            ex, ey, eh = to_cartesian(ref, ss.ravel(), dd.ravel())
            xs = interp_rows(t_ag, np.vstack([scene.x, ag.x]), t)
            ys = interp_rows(t_ag, np.vstack([scene.y, ag.y]), t)
            hs = interp_rows(t_ag, np.vstack([scene.heading, ag.heading]), t)
            hit = boxes_overlap(ex[None, :, None], ey[None, :, None], eh[None, :, None], 5.0, 2.0,
                                xs[:, None], ys[:, None], hs[:, None], ag.length, ag.width)
            assert not hit.any()


def test_trajectory_inside_cubes_within_bounds_and_c2(plans):
    q = QpConfig()
    tol = 1e-3
    for _, _, res in plans:
        pc = res.trajectory.meta.pieces
        x, t_lo, T, s_off = pc.control_points, pc.t_lo, pc.T, pc.s_offset
        for n, c in enumerate(res.cubes):
            t = np.linspace(t_lo[n], t_lo[n] + T[n], 101)[1:-1]
            ev = evaluate(x, t_lo, T, t, 2)
            s, d = ev[0, 0] + s_off, ev[0, 1]
            assert np.all((s >= c.s_lo - tol) & (s <= c.s_hi + tol))
            assert np.all((d >= c.d_lo - tol) & (d <= c.d_hi + tol))
            assert np.all((ev[1, 0] >= -tol) & (ev[1, 0] <= c.v_max + tol))
            assert np.all(np.abs(ev[1, 1]) <= c.d_dot_max + tol)
            assert np.all((ev[2, 0] >= q.a_min - tol) & (ev[2, 0] <= q.a_max + tol))
            assert np.all(np.abs(ev[2, 1]) <= q.d_acc_max + tol)
            if n > 0:  # heading offset from the lane bounded: |d'| <= ratio * s'
                assert np.all(np.abs(ev[1, 1]) <= q.heading_ratio * ev[1, 0] + tol)
        for n in range(len(T) - 1):  # C2 at the joints: left and right limits agree
            tj = t_lo[n + 1]
            left = evaluate(x[n:n + 1], t_lo[n:n + 1], T[n:n + 1], np.array([tj]), 2)
            right = evaluate(x[n + 1:n + 2], t_lo[n + 1:n + 2], T[n + 1:n + 2], np.array([tj]), 2)
            assert np.allclose(left, right, atol=1e-3)


def test_lane_change_reaches_target_lane(plans):
    for scene, dec, res in plans[1:]:
        fr = res.trajectory.meta.frenet
        assert abs(fr.d[0]) == pytest.approx(4.0, abs=1e-6)
        assert abs(fr.d[-1]) < 0.3
        lane_y = scene.road.lanes[dec.target_lane].points[0, 1]
        assert abs(res.trajectory.y[-1] - lane_y) < 0.3


def test_warm_start_reuses_the_solver():
    scene, dec = _plans()[1]
    planner = SscPlanner()
    first = planner.plan(scene, dec)
    later = scene.__class__(**{**scene.__dict__, "time": scene.time})
    second = planner.plan(later, dec)
    assert first.ok and second.ok
    assert second.iterations <= first.iterations


def test_rho_updates_on_a_fixed_iteration_interval():
    from epsilon_gym.planners.ssc.qp import BezierQp

    scene, dec = _plans()[1]
    plans = [SscPlanner().plan(scene, dec) for _ in range(2)]
    assert plans[0].ok and plans[0].iterations == plans[1].iterations
    np.testing.assert_array_equal(plans[0].trajectory.x, plans[1].trajectory.x)
    assert BezierQp().osqp_settings()["adaptive_rho_interval"] == QpConfig().adaptive_rho_interval
    with pytest.raises(ValueError, match="adaptive_rho_interval must be an integer >= 1"):
        BezierQp(QpConfig(adaptive_rho_interval=0))  # OSQP's timing-based interval


def test_infeasible_scene_gives_typed_failure_and_fallback():
    # a stopped car 9 m ahead of the ego at 20 m/s: the seed drives into it
    scene = make_scene([Car(1, 9.0, 0.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    dec = make_decision(scene, accel=0.0)
    res = SscPlanner().plan(scene, dec)
    assert not res.ok and res.failure is SscFailure.INFEASIBLE_CORRIDOR and res.trajectory is None
    traj, kind = fallback_trajectory(scene, None, scene.time)
    assert kind == "max_brake" and traj.accel[0] == pytest.approx(-5.0)
    # an agent on top of the ego: the start itself is blocked
    scene = make_scene([Car(1, 1.0, 20.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    res = SscPlanner().plan(scene, make_decision(scene))
    assert res.failure is SscFailure.INFEASIBLE_CORRIDOR


def test_bad_input_and_qp_failure_are_typed():
    scene, dec = _plans()[0]
    bad = dataclasses.replace(dec, target_lane=7)
    assert SscPlanner().plan(scene, bad).failure is SscFailure.BAD_INPUT
    x = dec.ego.x.copy()
    x[3] = np.nan
    es = dataclasses.replace(dec.ego, x=x)
    bad = SscPlanner().plan(scene, dataclasses.replace(dec, ego=es))
    assert bad.failure is SscFailure.BAD_INPUT
    short = dec.ego.head(1)
    bad = SscPlanner().plan(scene, dataclasses.replace(dec, ego=short))
    assert bad.failure is SscFailure.BAD_INPUT
    # brake_step off: the start acceleration (0) then differs from the seed's braking, so the
    # nominal curve is not already feasible and one iteration cannot meet the tolerances
    starved = SscConfig(qp=QpConfig(max_iter=1, polish=False, accept_position=1e-9),
                        emergency_qp=None, brake_step=np.inf)
    res = SscPlanner(starved).plan(scene, make_decision(scene, target_lane=0))
    assert res.failure is SscFailure.QP_FAILED and res.status and res.cubes


def _sine_road() -> RoadGeometry:
    """highway-env's merge ramp SineLane (amplitude 3.25 m, 80 m), sampled every 0.5 m."""
    from highway_env.road.lane import SineLane, StraightLane

    amp, length = 3.25, 80.0
    base = StraightLane([0.0, 14.5], [length, 14.5])
    sine = SineLane(base.position(0, -amp), base.position(length, -amp), amp,
                    2 * np.pi / (2 * length), np.pi / 2)
    pts = np.array([sine.position(s, 0.0) for s in np.arange(0.0, length + 1e-9, 0.5)])
    pts = np.vstack([[pts[0, 0] - 100.0, pts[0, 1]], pts, [pts[-1, 0] + 200.0, pts[-1, 1]]])
    return RoadGeometry((Lane(points=pts),)), pts


def test_frenet_round_trip_on_the_merge_ramp():
    road, pts = _sine_road()
    lane = road.lanes[0]
    assert np.ptp(pts[:, 1]) == pytest.approx(6.5, abs=0.01)
    rng = np.random.default_rng(0)
    s = rng.uniform(105.0, 175.0, 200)
    d = rng.uniform(-1.8, 1.8, 200)
    x, y, _ = to_cartesian(lane, s, d)
    s2, d2 = to_frenet(lane, x, y)
    assert np.allclose(s2, s, atol=0.02) and np.allclose(d2, d, atol=0.02)


def test_frenet_to_cartesian_kinematics_on_the_merge_ramp():
    road, _ = _sine_road()
    lane = road.lanes[0]
    scene = make_scene(road=road, ego_lane=0, ego_s=95.0, ego_speed=15.0, ego_d=0.5,
                       speed_limit=30.0)
    res = SscPlanner().plan(scene, make_decision(scene, accel=1.0))
    assert res.ok, res.message
    tr = res.trajectory
    fr = tr.meta.frenet
    assert fr.s[-1] > 160.0  # the whole ramp is crossed
    t = tr.t
    vx, vy = np.gradient(tr.x, t), np.gradient(tr.y, t)
    inner = slice(2, -2)
    assert np.allclose(tr.speed[inner], np.hypot(vx, vy)[inner], rtol=0.02)
    assert np.allclose(tr.heading[inner], np.arctan2(vy, vx)[inner], atol=0.02)
    assert np.allclose(tr.accel[inner], np.gradient(tr.speed, t)[inner], atol=0.1)
    # the y-down frame: world heading follows the lane's, the offset keeps its sign
    assert np.all(np.abs(tr.heading - lane_heading(lane, fr.s)) < 0.2)
    yaw_rate = np.gradient(np.unwrap(tr.heading), t)
    assert np.allclose(-yaw_rate[inner] / tr.speed[inner], tr.curvature[inner], atol=0.01)


def test_bench_reports_the_keys():
    out = bench_ssc(random_scenes(4, seed=3), repeats=1)["ssc"]
    for key in ("median_ms", "p95_ms", "corridor_median_ms", "qp_median_ms",
                "osqp_iterations_median", "failure_rate"):
        assert np.isfinite(out[key])


def test_random_scenes_never_raise_and_keep_the_invariants():
    pairs = random_scenes(24, seed=5) + random_scenes(8, seed=6, position_std=0.3)
    planner = SscPlanner()  # one planner: exercises the solver re-use across different scenes
    failures = 0
    for scene, dec in pairs:
        res = planner.plan(scene, dec)
        if not res.ok:
            assert isinstance(res.failure, SscFailure) and res.trajectory is None
            failures += 1
            continue
        occ = res.grid.occ
        for c in res.cubes:
            i0, i1, j0, j1, k0, k1 = c.cells
            assert not occ[k0:k1, i0:i1 + 1, j0:j1 + 1].any()
        tr = res.trajectory
        assert np.all(np.isfinite(tr.x + tr.y + tr.heading + tr.speed + tr.accel + tr.curvature))
        assert tr.x[0] == pytest.approx(scene.ego.x, abs=1e-3)
        assert tr.y[0] == pytest.approx(scene.ego.y, abs=1e-3)
    assert failures <= 3


def test_seed_through_a_margin_becomes_a_lateral_nudge():
    """A slower car ahead in the next lane, leaning 1.7 m toward the ego's lane: passing it on
    the lane-centre seed violates SSC's margins, so the seeds are moved sideways and the
    trajectory passes it with a small nudge."""
    scene = make_scene([Car(2, 15.0, 15.0, d=1.7)], ego_lane=1, ego_s=100.0, ego_speed=20.0,
                       lanes=4)
    res = SscPlanner().plan(scene, make_decision(scene, v_des=20.0))
    assert res.ok and "moved sideways" in res.message
    d = res.trajectory.meta.frenet.d
    assert 0.15 < d.max() < 1.0  # nudged left, away from the car on the right


def test_blocked_lane_change_falls_back_to_lane_keeping():
    scene = make_scene([Car(0, 1.0, 20.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    res = SscPlanner().plan(scene, make_decision(scene, target_lane=0))  # a car alongside
    assert res.ok and res.message.startswith("lane keeping instead")
    assert np.all(np.abs(res.trajectory.y - 4.0) < 0.3) and res.trajectory.meta.ref_lane == 1
    strict = SscPlanner(SscConfig(lane_keeping_retry=False, emergency_stop=None)).plan(
        scene, make_decision(scene, target_lane=0))
    assert not strict.ok
    assert strict.failure in (SscFailure.INFEASIBLE_CORRIDOR, SscFailure.QP_FAILED)


def test_blocked_later_lane_change_falls_back_to_lane_keeping():
    """A decision that keeps the lane now but whose rollout changes lanes later (a change
    scheduled for the next layer) into a car alongside: SSC plans lane keeping, not an
    emergency stop (which, repeated, held the ego beside a truck until it missed its exit)."""
    scene = make_scene([Car(0, 1.0, 20.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    later = dataclasses.replace(make_decision(scene, target_lane=0), target_lane=1)
    assert later.target_lane == scene.ego.lane and np.any(later.ego.lane == 0)
    res = SscPlanner().plan(scene, later)
    assert res.ok and res.message.startswith("lane keeping instead")
    assert np.all(np.abs(res.trajectory.y - 4.0) < 0.3) and res.trajectory.meta.ref_lane == 1


def test_start_acceleration_steps_to_the_decisions_hard_braking():
    """The continuous actuator has no lag: when the behaviour planner brakes 5 m/s^2 and the
    ego does not brake yet, the plan starts braking at once (not after a jerk-limited ramp);
    a decision braking only a little harder than the ego keeps the measured start."""
    scene = make_scene([Car(1, 100.0, 20.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0,
                       lanes=4)
    hard = make_decision(scene, accel=-5.0)
    res = SscPlanner().plan(scene, hard)
    assert res.ok and res.trajectory.accel[0] == pytest.approx(-5.0, abs=0.05)
    assert np.all(res.trajectory.accel[:5] < -3.5)  # first 0.2 s
    ramp = SscPlanner(SscConfig(brake_step=np.inf)).plan(scene, hard)
    assert ramp.ok and ramp.trajectory.accel[0] == pytest.approx(0.0, abs=0.05)
    gentle = SscPlanner().plan(scene, make_decision(scene, accel=-1.5))
    assert gentle.ok and gentle.trajectory.accel[0] == pytest.approx(0.0, abs=0.05)


def _stopped_car_ahead():
    """A car stopped 30 m ahead, 1.2 m right of the lane centre, and a decision that keeps the
    ego's 20 m/s."""
    scene = make_scene([Car(1, 30.0, 0.0, d=-1.2)], ego_lane=1, ego_s=100.0, ego_speed=20.0,
                       lanes=4)
    return scene, make_decision(scene, accel=0.0)


def test_emergency_stop_brakes_and_swerves_around_a_vehicle_stopped_ahead():
    """Braking straight at 5 m/s^2 from 20 m/s needs 40 m, so the decision's corridor fails;
    the emergency stop brakes fully and its seeds move left around the car (retries not cut
    short by the wall-clock retry budget)."""
    scene, dec = _stopped_car_ahead()
    assert not SscPlanner(SscConfig(emergency_stop=None)).plan(scene, dec).ok
    res = SscPlanner(SscConfig(retry_budget_s=None)).plan(scene, dec)
    assert res.ok and res.message.startswith("emergency stop")
    tr = res.trajectory
    assert tr.accel[0] == pytest.approx(-5.0, abs=0.05) and tr.speed[-1] < 0.1
    assert not boxes_overlap(tr.x, tr.y, tr.heading, scene.ego.length, scene.ego.width, scene.x[0],
                             scene.y[0], scene.heading[0], scene.length[0], scene.width[0]).any()
    assert np.max(np.abs(tr.y - scene.ego.y)) > 0.5  # it did swerve


def test_retries_stop_at_their_time_budget():
    """The decision fails and a later retry plans; with no retry budget left the first failure
    comes back and says what was skipped."""
    scene, dec = _stopped_car_ahead()
    assert SscPlanner(SscConfig(retry_budget_s=None)).plan(scene, dec).ok
    res = SscPlanner(SscConfig(retry_budget_s=0.0)).plan(scene, dec)
    assert not res.ok and res.failure is SscFailure.INFEASIBLE_CORRIDOR
    assert res.message.endswith("time budget: 10 of 10 retries not tried")
