"""Compiled second half of ``sim.step``: MOBIL clocks, command overrides, pure pursuit, crashed
and inactive vehicles, the kinematic bicycle and ``sim.check_collisions``, one numba kernel
looping over batch rows and vehicles. Same model as the numpy reference
(docs/design/traffic.md, "Compiled tick")."""

from __future__ import annotations

import math

import numba
import numpy as np

from . import bicycle, sim
from .neighbours import LaneFrame
from .state import Traffic


def advance_jit(tr: Traffic, frame: LaneFrame, model: sim.DriverDecision,
                dt: float) -> np.ndarray:
    """Everything ``sim.step`` does after ``driver_accelerations``: updates ``tr`` in place
    (new arrays, as the numpy path) and returns the ego's collision partner, shape ``batch``
    (-1 if none)."""
    shape = tr.x.shape
    n = shape[-1]
    lanes = frame.s.shape[-1]
    # one block for the float outputs (numba boxes returned arrays slowly)
    f = np.empty((7,) + shape)
    crashed = np.empty(shape, dtype=np.bool_)
    ego_hit = np.empty(f[0].size // n, dtype=np.int64)
    _motion_kernel(
        tr.x.reshape(-1, n), tr.y.reshape(-1, n), tr.heading.reshape(-1, n),
        tr.speed.reshape(-1, n), _rows(tr.lc_timer, n), _rows(tr.accel_cmd, n),
        _rows(tr.steer_cmd, n), _rows(tr.crashed, n), _rows(tr.active, n),
        _rows(tr.length, n), _rows(tr.width, n), _rows(tr.b_max, n),
        _rows(tr.lookahead_time, n), _rows(tr.lc_delay, n),
        model.accel.reshape(-1, n), model.target_lane.reshape(-1, n), model.fire.reshape(-1, n),
        frame.d.reshape(-1, n, lanes), frame.dpsi.reshape(-1, n, lanes),
        frame.kappa.reshape(-1, n, lanes), frame.leader.reshape(-1, n, lanes),
        frame.nearest.reshape(-1, n), frame.parallel, dt, f, crashed, ego_hit)
    tr.target_lane = model.target_lane
    tr.lane = frame.nearest
    tr.x, tr.y, tr.heading, tr.speed = f[0], f[1], f[2], f[3]
    tr.accel, tr.steer, tr.lc_timer, tr.crashed = f[4], f[5], f[6], crashed
    return ego_hit.reshape(shape[:-1])


def _rows(a, n: int) -> np.ndarray:
    """A field as (rows, N), or (1, N) where it is shared by the batch (driver parameters)."""
    return np.asarray(a).reshape(-1, n)


@numba.njit(cache=True, error_model="numpy")
def _any_nonzero(a) -> bool:
    """``np.any(a)`` of a (rows, N, L) array without a temporary (NaN counts as nonzero)."""
    for v in a.flat:
        if v != 0.0:
            return True
    return False


@numba.njit(cache=True, error_model="numpy")
def _pure_pursuit(d, cos_dpsi, sin_dpsi, kappa, speed, length, lookahead, curved):
    """``sim.pure_pursuit_steer`` for one vehicle on one lane: the world-frame front-wheel
    angle [rad] and its tangent. ``cos_dpsi``, ``sin_dpsi``: of the heading offset from the
    lane; ``curved``: the frame has a nonzero curvature somewhere. sin(alpha) and the tangent
    come from the identities, not from atan2 / sin / tan (same values to a few ulp)."""
    look = min(max(lookahead * speed, sim.MIN_LOOKAHEAD), sim.MAX_LOOKAHEAD)
    lateral = -d
    if curved:
        lateral = lateral + 0.5 * kappa * look * look
    # alpha = atan2(lateral, look) - dpsi
    sin_alpha = (lateral * cos_dpsi - look * sin_dpsi) / math.sqrt(lateral * lateral
                                                                  + look * look)
    z = 2.0 * length * sin_alpha / look
    delta_left = math.atan(z)
    if delta_left > bicycle.MAX_STEER or delta_left < -bicycle.MAX_STEER:
        steer = -min(max(delta_left, -bicycle.MAX_STEER), bicycle.MAX_STEER)
        return steer, math.tan(steer)
    return -delta_left, -z


@numba.njit(cache=True, error_model="numpy")
def _bicycle(x, y, cos_h, sin_h, heading, speed, accel, tan_steer, length, dt):
    """``bicycle.bicycle_step`` for one vehicle from cos / sin of its heading and the tangent
    of its (clipped) front-wheel angle: (x, y, heading, speed). beta = atan(tan_steer / 2)
    enters through cos(beta) = 1 / sqrt(1 + t^2), sin(beta) = t cos(beta)."""
    t = 0.5 * tan_steer
    cos_b = 1.0 / math.sqrt(1.0 + t * t)
    sin_b = t * cos_b
    x = x + speed * (cos_h * cos_b - sin_h * sin_b) * dt
    y = y + speed * (sin_h * cos_b + cos_h * sin_b) * dt
    heading = heading + speed * sin_b / (0.5 * length) * dt
    speed = min(max(speed + accel * dt, 0.0), bicycle.MAX_SPEED)
    return x, y, heading, speed


@numba.njit(cache=True, error_model="numpy")
def _overlap(xa, ya, ha, la, wa, xb, yb, hb, lb, wb) -> bool:
    """``collision.boxes_overlap`` of two boxes (no margin): no separating axis among the four
    box axes."""
    dx, dy = xb - xa, yb - ya
    ca, sa, cb, sb = math.cos(ha), math.sin(ha), math.cos(hb), math.sin(hb)
    for q in range(4):
        if q == 0:
            ux, uy = ca, sa
        elif q == 1:
            ux, uy = -sa, ca
        elif q == 2:
            ux, uy = cb, sb
        else:
            ux, uy = -sb, cb
        dist = abs(dx * ux + dy * uy)
        ra = 0.5 * la * abs(ca * ux + sa * uy) + 0.5 * wa * abs(-sa * ux + ca * uy)
        rb = 0.5 * lb * abs(cb * ux + sb * uy) + 0.5 * wb * abs(-sb * ux + cb * uy)
        if not dist < ra + rb:
            return False
    return True


@numba.njit(cache=True, error_model="numpy", inline="always")
def _hit(x, y, h, length, width, i, j) -> bool:
    """Circle pre-check (radius hypot(length, width) / 2 each), then the separating-axis test,
    of vehicles i and j of one row. Pairs farther apart along x or y than half their summed
    lengths and widths (which bound the circles' radii, plus 1 um) are rejected before the
    hypot: the same outcome for fewer libm calls."""
    dx, dy = x[i] - x[j], y[i] - y[j]
    reach = 0.5 * (length[i] + width[i] + length[j] + width[j]) + 1e-6
    if not (abs(dx) < reach and abs(dy) < reach):
        return False
    r = 0.5 * (math.hypot(length[i], width[i]) + math.hypot(length[j], width[j]))
    if not dx * dx + dy * dy < r * r:
        return False
    return _overlap(x[i], y[i], h[i], length[i], width[i], x[j], y[j], h[j], length[j], width[j])


@numba.njit(cache=True, error_model="numpy")
def _collisions_row(x, y, h, length, width, active, leader, nearest, target, crashed) -> int:
    """``sim.check_collisions`` on one row's moved vehicles (1-D views): marks ``crashed``,
    returns the ego's lowest-index partner (-1 if none)."""
    n = x.size
    first = -1
    for j in range(1, n):
        if active[j] and _hit(x, y, h, length, width, 0, j):
            crashed[0] = crashed[j] = True
            if first < 0:
                first = j
    for i in range(1, n):
        if not active[i]:
            continue
        cur = leader[i, nearest[i]]
        if cur > 0 and _hit(x, y, h, length, width, i, cur):
            crashed[i] = crashed[cur] = True
        tgt = leader[i, target[i]]
        if tgt > 0 and tgt != cur and _hit(x, y, h, length, width, i, tgt):
            crashed[i] = crashed[tgt] = True
    return first


@numba.njit(cache=True, error_model="numpy")
def _collisions(x, y, h, length, width, active, leader, nearest, target, crashed, ego_hit):
    """``sim.check_collisions`` on the moved vehicles (rows, N): marks ``crashed`` and writes
    the ego's partner per row into ``ego_hit``; length, width, active may be (1, N)."""
    rows = x.shape[0]
    for r in range(rows):
        lr = 0 if length.shape[0] == 1 else r
        wr = 0 if width.shape[0] == 1 else r
        ar = 0 if active.shape[0] == 1 else r
        ego_hit[r] = _collisions_row(x[r], y[r], h[r], length[lr], width[wr], active[ar],
                                     leader[r], nearest[r], target[r], crashed[r])


@numba.njit(cache=True, error_model="numpy")
def _motion_kernel(x, y, heading, speed, lc_timer, accel_cmd, steer_cmd, crashed, active,
                   length, width, b_max, lookahead, lc_delay, model_accel, target, fire,
                   d, dpsi, kappa, leader, nearest, parallel, dt, out, out_crashed, ego_hit):
    """(rows, N) state and (rows, N, L) frame in (fields other than the pose and speed may be
    (1, N), shared by the batch); out: the C-contiguous block (x, y, heading, speed, accel,
    steer, lc_timer) ``(7,) + batch + (N,)``, ``crashed`` (batch + (N,)) and the ego's
    partner per row (rows,)."""
    rows, n = x.shape
    curved = not parallel and _any_nonzero(kappa)
    o = out.reshape((7, rows, n))
    out_c = out_crashed.reshape((rows, n))
    for r in range(rows):
        # row of each field that may be shared by the batch
        tr_ = 0 if lc_timer.shape[0] == 1 else r
        dr = 0 if lc_delay.shape[0] == 1 else r
        cr = 0 if crashed.shape[0] == 1 else r
        ar = 0 if active.shape[0] == 1 else r
        lr = 0 if length.shape[0] == 1 else r
        br = 0 if b_max.shape[0] == 1 else r
        kr = 0 if lookahead.shape[0] == 1 else r
        acr = 0 if accel_cmd.shape[0] == 1 else r
        scr = 0 if steer_cmd.shape[0] == 1 else r
        for i in range(n):
            t = lc_timer[tr_, i]
            if fire[r, i]:
                t = t + lc_delay[dr, i]
            o[6, r, i] = t - dt
            out_c[r, i] = crashed[cr, i]
            v = speed[r, i]
            if not active[ar, i]:  # frozen
                o[0, r, i], o[1, r, i], o[2, r, i], o[3, r, i] = x[r, i], y[r, i], heading[r, i], v
                o[4, r, i] = o[5, r, i] = 0.0
                continue
            h = heading[r, i]
            cos_h, sin_h = math.cos(h), math.sin(h)
            if crashed[cr, i]:  # brakes at b_max, wheels straight
                a, st, tan_st = -b_max[br, i] * (1.0 if v > 0 else 0.0), 0.0, 0.0
            else:
                a, st = accel_cmd[acr, i], steer_cmd[scr, i]
                if np.isnan(a):
                    a = model_accel[r, i]
                if np.isnan(st):
                    k = target[r, i]
                    if parallel:  # dpsi = -heading
                        c_dpsi, s_dpsi = cos_h, -sin_h
                    else:
                        c_dpsi, s_dpsi = math.cos(dpsi[r, i, k]), math.sin(dpsi[r, i, k])
                    st, tan_st = _pure_pursuit(d[r, i, k], c_dpsi, s_dpsi, kappa[r, i, k], v,
                                               length[lr, i], lookahead[kr, i], curved)
                else:
                    tan_st = math.tan(min(max(st, -bicycle.MAX_STEER), bicycle.MAX_STEER))
            o[4, r, i], o[5, r, i] = a, st
            o[0, r, i], o[1, r, i], o[2, r, i], o[3, r, i] = _bicycle(
                x[r, i], y[r, i], cos_h, sin_h, h, v, a, tan_st, length[lr, i], dt)
    _collisions(o[0], o[1], o[2], length, width, active, leader, nearest, target, out_c,
                ego_hit)
