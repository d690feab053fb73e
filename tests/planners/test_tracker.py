"""Trajectory tracker on the project's kinematic bicycle, and the fallback trajectories."""

import dataclasses

import numpy as np
import pytest

from epsilon_gym.planners.control import TrackerConfig, TrajectoryTracker, fallback_trajectory
from epsilon_gym.planners.ssc import SscPlanner
from epsilon_gym.testing import Car, make_decision, make_scene
from epsilon_gym.traffic.bicycle import bicycle_step
from epsilon_gym.traffic.scene import EgoState, Trajectory, TrajectoryMeta


def _straight(v: float = 25.0, a: float = 0.0, horizon: float = 10.0) -> Trajectory:
    t = np.arange(0.0, horizon + 1e-9, 0.05)
    speed = np.maximum(v + a * t, 0.0)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * 0.05)])
    z = np.zeros_like(t)
    return Trajectory(t=t, x=x, y=z + 4.0, heading=z, speed=speed, accel=np.gradient(speed, t),
                      curvature=z, meta=TrajectoryMeta(t0=0.0))


def _distance_to_path(x: float, y: float, px: np.ndarray, py: np.ndarray) -> float:
    dx, dy = np.diff(px), np.diff(py)
    u = np.clip(((x - px[:-1]) * dx + (y - py[:-1]) * dy) / np.maximum(dx * dx + dy * dy, 1e-12),
                0, 1)
    return float(np.min(np.hypot(px[:-1] + u * dx - x, py[:-1] + u * dy - y)))


def _drive(traj: Trajectory, x0: float, y0: float, h0: float, v0: float, duration: float,
           hold: float = 0.5, sim_dt: float = 0.1):
    """Closed loop: the tracker acts every ``hold`` s, the bicycle integrates at ``sim_dt``.
    Returns the path-distance errors [m] and speed errors [m/s] at every tick."""
    trk = TrajectoryTracker(TrackerConfig(dt=hold))
    x, y, h, v, t = x0, y0, h0, v0, 0.0
    lat, spd = [], []
    px = np.append(traj.x, traj.x[-1] + 100.0 * np.cos(traj.heading[-1]))
    py = np.append(traj.y, traj.y[-1] + 100.0 * np.sin(traj.heading[-1]))
    while t < duration - 1e-9:
        act = trk.control(EgoState(x, y, h, v, 0.0, 5.0, 2.0, 1, 1), traj, t)
        assert act.dtype == np.float32 and act.shape == (2,) and np.all(np.abs(act) <= 1.0)
        for _ in range(int(round(hold / sim_dt))):
            x, y, h, v = bicycle_step(x, y, h, v, 5.0 * act[0], np.pi / 4 * act[1], 5.0, sim_dt)
            t += sim_dt
            lat.append(_distance_to_path(x, y, px, py))
            spd.append(abs(v - np.interp(t, traj.t, traj.speed)))
    return np.array(lat), np.array(spd), (x, y, h, v)


@pytest.mark.parametrize("hold", [0.5, 0.1])
def test_tracks_a_straight_trajectory(hold):
    lat, spd, _ = _drive(_straight(25.0), 0.0, 4.0, 0.0, 25.0, 8.0, hold)
    assert lat.max() < 0.01 and spd.max() < 0.05
    # starting 0.8 m off the path and 2 m/s slow, it converges
    lat, spd, _ = _drive(_straight(25.0), 0.0, 4.8, 0.0, 23.0, 8.0, hold)
    assert lat[-20:].max() < 0.05 and spd[-20:].max() < 0.2 and lat.max() < 1.0


def test_tracks_a_braking_trajectory():
    lat, spd, end = _drive(_straight(20.0, a=-2.0, horizon=12.0), 0.0, 4.0, 0.0, 20.0, 11.0)
    assert spd.max() < 0.6 and end[3] < 0.5 and lat.max() < 0.05


@pytest.mark.parametrize("target", [0, 2])
def test_tracks_an_ssc_lane_change(target):
    scene = make_scene(ego_lane=1, ego_s=100.0, ego_speed=25.0, lanes=4)
    res = SscPlanner().plan(scene, make_decision(scene, target_lane=target))
    assert res.ok
    traj = res.trajectory
    e = scene.ego
    lat, spd, end = _drive(traj, e.x, e.y, e.heading, e.speed, float(np.floor(traj.t[-1] * 2) / 2))
    assert lat.max() < 0.25 and spd.max() < 0.2
    assert abs(traj.y[-1] - 4.0 * target) < 0.3 and abs(end[1] - 4.0 * target) < 0.35


def test_steering_sign_follows_the_world_frame():
    """A path bending toward +y (the driver's right in highway-env) needs positive steering."""
    t = np.arange(0.0, 6.0, 0.05)
    x = 20.0 * t
    y = 0.01 * x**2 / 2  # curving toward +y
    h = np.arctan2(np.gradient(y, t), np.gradient(x, t))
    traj = Trajectory(t=t, x=x, y=y, heading=h, speed=np.full_like(t, 20.0),
                      accel=np.zeros_like(t), curvature=np.full_like(t, -0.01),
                      meta=TrajectoryMeta(t0=0.0))
    act = TrajectoryTracker().control(EgoState(0.0, 0.0, 0.0, 20.0, 0.0, 5.0, 2.0, 0, 0), traj, 0.0)
    assert act[1] > 0.0


def test_fallback_order():
    scene = make_scene([Car(0, 0.0, 20.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    prev = make_scene(ego_lane=1, ego_s=100.0, ego_speed=20.0, time=scene.time, lanes=4)
    prev_traj = SscPlanner().plan(prev, make_decision(prev)).trajectory
    traj, kind = fallback_trajectory(scene, prev_traj, scene.time + 0.5)
    assert kind == "previous" and traj is prev_traj
    traj, kind = fallback_trajectory(scene, prev_traj, scene.time + 4.5)  # nearly expired
    assert kind == "comfort_stop" and traj.accel[0] == pytest.approx(-3.0)
    assert traj.speed[-1] == 0.0 and np.allclose(traj.y, 4.0)
    blocked = make_scene([Car(1, 30.0, 0.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    traj, kind = fallback_trajectory(blocked, None, blocked.time)
    assert kind == "max_brake" and traj.accel[0] == pytest.approx(-5.0)
    # the previous trajectory is dropped when someone now stands on it
    traj, kind = fallback_trajectory(blocked, prev_traj, blocked.time + 0.5)
    assert kind == "max_brake"


def test_stale_previous_plan_is_dropped_when_the_decision_brakes():
    scene = make_scene([Car(1, 60.0, 20.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    prev_traj = SscPlanner().plan(scene, make_decision(scene, accel=1.0)).trajectory
    assert fallback_trajectory(scene, prev_traj, scene.time + 0.5)[1] == "previous"
    braking = make_decision(scene, accel=-3.0)
    traj, kind = fallback_trajectory(scene, prev_traj, scene.time + 0.5, decision=braking)
    assert kind == "comfort_stop"
    # a leader that the decision's rollout has braking hard makes even the comfort stop unsafe
    lead = make_scene([Car(1, 18.0, 20.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    dec = make_decision(lead, accel=-5.0)
    t = np.asarray(dec.ego.t) - lead.time
    v = np.maximum(20.0 - 8.0 * t, 0.0)
    x = lead.x[0] + np.cumsum(np.r_[v[0] * t[0], 0.5 * (v[1:] + v[:-1]) * np.diff(t)])[:, None]
    dec.agents = dataclasses.replace(dec.agents, x=x)
    assert fallback_trajectory(lead, None, lead.time)[1] == "comfort_stop"
    assert fallback_trajectory(lead, None, lead.time, decision=dec)[1] == "max_brake"


def test_fallback_never_brakes_softer_than_the_decision():
    """A decision that brakes at 5 m/s^2 (a cut-in) must not become a 3 m/s^2 comfort stop,
    even with nothing ahead to hit in the constant-velocity check; a gently braking decision
    still gets the comfort stop."""
    scene = make_scene([Car(1, 100.0, 20.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    hard = make_decision(scene, accel=-5.0)
    traj, kind = fallback_trajectory(scene, None, scene.time, decision=hard)
    assert kind == "max_brake" and traj.accel[0] == pytest.approx(-5.0)
    gentle = make_decision(scene, accel=-2.5)
    assert fallback_trajectory(scene, None, scene.time, decision=gentle)[1] == "comfort_stop"


def test_hold_period_matters_for_tracking_a_hard_brake():
    """Tracking a 5 m/s^2 stop that starts 1 s into the plan: holding each action for 0.1 s
    follows the planned speed more closely than holding it for 0.5 s (the env's default)."""
    t = np.arange(0.0, 8.0 + 1e-9, 0.05)
    speed = np.clip(20.0 - 5.0 * (t - 1.05), 0.0, 20.0)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * 0.05)])
    z = np.zeros_like(t)
    traj = Trajectory(t=t, x=x, y=z + 4.0, heading=z, speed=speed, accel=np.gradient(speed, t),
                      curvature=z, meta=TrajectoryMeta(t0=0.0))
    err = {hold: _drive(traj, 0.0, 4.0, 0.0, 20.0, 4.0, hold=hold)[1].max() for hold in (0.1, 0.5)}
    assert err[0.1] < 0.5 * err[0.5]


def test_decision_rollout_when_braking_cannot_avoid_the_collision():
    """A car stands 30 m ahead in the ego's lane at 20 m/s: even 5 m/s^2 cannot stop in time,
    so a collision-free evasive lane change of the behaviour decision is driven instead; a
    decision that stays in the blocked lane still ends in maximum braking."""
    scene = make_scene([Car(1, 35.0, 0.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    swerve = make_decision(scene, target_lane=0, accel=0.0, lc_duration=1.5, include_t0=True)
    traj, kind = fallback_trajectory(scene, None, scene.time, decision=swerve)
    assert kind == "decision" and traj.meta.ref_lane == 0
    np.testing.assert_allclose(traj.x, swerve.ego.x)
    assert traj.t[0] == 0.0 and np.all(np.isfinite(traj.curvature))
    stay = make_decision(scene, accel=0.0)
    assert fallback_trajectory(scene, None, scene.time, decision=stay)[1] == "max_brake"
    # with room to stop, braking is preferred over swerving
    far = make_scene([Car(1, 60.0, 0.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    kind = fallback_trajectory(far, None, far.time, decision=make_decision(far, target_lane=0))[1]
    assert kind in ("comfort_stop", "max_brake")
