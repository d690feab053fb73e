"""SSC's quadratic program: piecewise degree-5 Bézier s(t) and d(t), one piece per cube, on OSQP.

Variables: per piece n and axis (s, d) the 6 scaled control points x (c_j = T_n x_j), index
12 n + 6 axis + j; s local (from the ego's start s). Cost: jerk plus seed proximity;
equalities: start state and C2 joints; inequalities on the control points (cube, dynamic and
heading bounds). One OSQP solver per piece count is reused. Details: docs/design/ssc.md.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import osqp
import scipy.sparse as sp
from osqp.interface import OSQPException

from .bezier import bernstein_basis, derivative_matrix, derivative_sq_hessian

DEG = 5
NC = DEG + 1  # control points per piece and axis
NV = 2 * NC  # variables per piece


@dataclass(frozen=True)
class QpConfig:
    """Weights, dynamic bounds (s-ddot [m/s^2], d-ddot [m/s^2]; s-dot and d-dot bounds come per
    cube from the corridor) and OSQP settings (the measurements behind them: docs/design/ssc.md)."""

    w_jerk: float = 1.0
    w_prox_s: float = 1.0
    w_prox_d: float = 1.0
    w_end: float = 2.0
    w_acc: float = 0.0
    a_min: float = -5.0
    a_max: float = 2.5
    d_acc_max: float = 2.0
    heading_ratio: float = 0.25
    shrink: float = 0.02
    accept_position: float = 0.02
    accept_dynamic: float = 0.1
    accept_equality: float = 0.05
    cost_scale: float = 1.0
    rho: float = 0.1
    sigma: float = 1e-6
    alpha: float = 1.6
    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 2000
    polish: bool = True
    scaling: int = 10
    # iterations between rho updates, fixed: 0 lets OSQP pick the interval from its own timing,
    # which makes a solution (and a seeded episode) depend on the machine's load
    adaptive_rho_interval: int = 50
    check_termination: int = 10
    check_dualgap: bool = False
    refine: bool = True
    row_scaling: bool = True


@dataclass(frozen=True)
class Pieces:
    """Per-piece data (N,): start time t_lo [s] and duration T [s], position bounds (local s,
    d) [m], s-dot upper bound and |d-dot| bound [m/s], and the bound on |d-dot| / s-dot
    (tangent of the heading offset from the lane)."""

    t_lo: np.ndarray
    T: np.ndarray
    s_lo: np.ndarray
    s_hi: np.ndarray
    d_lo: np.ndarray
    d_hi: np.ndarray
    v_max: np.ndarray
    d_dot_max: np.ndarray
    heading_ratio: np.ndarray

    @property
    def n(self) -> int:
        return len(self.T)


@dataclass(frozen=True)
class QpResult:
    """``x`` (N, 2, 6) scaled control points (local s, d), OSQP's status string and value,
    iterations, timings [ms] and the largest constraint violation [SI units]."""

    ok: bool
    x: np.ndarray | None
    status: str
    status_val: int
    iterations: int
    setup_ms: float
    solve_ms: float
    max_violation: float
    obj: float = float("nan")
    reused: bool = False


class _Entries:
    """Constraint-matrix entries (row, piece, axis, ctrl, coefficient, power of T, whether the
    coefficient is multiplied by the piece's heading ratio), in insertion order."""

    def __init__(self) -> None:
        self.cols: tuple[list, ...] = ([], [], [], [], [], [], [])

    def add(self, r: int, p: int, a: int, j: int, c: float, e: int, ratio: int = 0) -> None:
        for col, v in zip(self.cols, (r, p, a, j, c, e, ratio), strict=True):
            col.append(v)


def _start_rows(en: _Entries, r: int) -> int:
    """p = T x0, p' = 5 (x1 - x0), p'' = 20 (x2 - 2 x1 + x0) / T on both axes of piece 0."""
    for a in range(2):
        en.add(r, 0, a, 0, 1.0, 1)
        en.add(r + 1, 0, a, 0, -5.0, 0)
        en.add(r + 1, 0, a, 1, 5.0, 0)
        for j, c in enumerate((20.0, -40.0, 20.0)):
            en.add(r + 2, 0, a, j, c, -1)
        r += 3
    return r


def _continuity_rows(en: _Entries, r: int, n: int) -> int:
    """C2 continuity at the n - 1 joints."""
    for p in range(n - 1):
        for a in range(2):
            en.add(r, p, a, 5, 1.0, 1)
            en.add(r, p + 1, a, 0, -1.0, 1)
            en.add(r + 1, p, a, 4, -5.0, 0)
            en.add(r + 1, p, a, 5, 5.0, 0)
            en.add(r + 1, p + 1, a, 0, 5.0, 0)
            en.add(r + 1, p + 1, a, 1, -5.0, 0)
            for j, c in zip((3, 4, 5), (20.0, -40.0, 20.0), strict=True):
                en.add(r + 2, p, a, j, c, -1)
            for j, c in zip((0, 1, 2), (-20.0, 40.0, -20.0), strict=True):
                en.add(r + 2, p + 1, a, j, c, -1)
            r += 3
    return r


def _box_rows(en: _Entries, r: int, n: int) -> int:
    """Position, velocity and acceleration control points of every piece and axis."""
    for p in range(n):
        for a in range(2):
            for j in range(NC):  # position control points
                en.add(r, p, a, j, 1.0, 1)
                r += 1
            for j in range(DEG):  # velocity control points
                en.add(r, p, a, j, -5.0, 0)
                en.add(r, p, a, j + 1, 5.0, 0)
                r += 1
            for j in range(DEG - 1):  # acceleration control points
                for dj, c in enumerate((20.0, -40.0, 20.0)):
                    en.add(r, p, a, j + dj, c, -1)
                r += 1
    return r


def _heading_rows(en: _Entries, r: int, n: int) -> int:
    """+-d-dot_j - ratio * s-dot_j <= 0 on the velocity control points."""
    for p in range(n):
        for sign in (1.0, -1.0):
            for j in range(DEG):
                en.add(r, p, 1, j, -5.0 * sign, 0)
                en.add(r, p, 1, j + 1, 5.0 * sign, 0)
                en.add(r, p, 0, j, 5.0, 0, 1)
                en.add(r, p, 0, j + 1, -5.0, 0, 1)
                r += 1
    return r


def _pattern_entries(n: int) -> tuple[np.ndarray, ...]:
    """The entries of the constraint matrix for n pieces as arrays (row, piece, axis, ctrl,
    coefficient, power of T, ratio flag), then the equality row count and the row count."""
    en = _Entries()
    n_eq = _continuity_rows(en, _start_rows(en, 0), n)
    r = _heading_rows(en, _box_rows(en, n_eq, n), n)
    arr = [np.asarray(v) for v in en.cols]
    return (*arr, n_eq, r)


@dataclass(frozen=True)
class _Pattern:
    """Cached sparsity of one piece count: A and triu(P) in CSC order."""

    n: int
    a_rows: np.ndarray
    a_piece: np.ndarray
    a_cols: np.ndarray
    a_coef: np.ndarray
    a_pow: np.ndarray
    a_ratio: np.ndarray
    a_indices: np.ndarray
    a_indptr: np.ndarray
    n_eq: int
    n_rows: int
    p_piece: np.ndarray
    p_axis: np.ndarray
    p_a: np.ndarray
    p_b: np.ndarray
    p_indices: np.ndarray
    p_indptr: np.ndarray


def _csc_order(rows: np.ndarray, cols: np.ndarray, n_cols: int):
    order = np.lexsort((rows, cols))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=n_cols))])
    return order, rows[order], indptr


@lru_cache(maxsize=64)
def _make_pattern(n: int) -> _Pattern:
    rows, pcs, axs, cps, coef, pw, rf, n_eq, n_rows = _pattern_entries(n)
    cols = pcs * NV + axs * NC + cps
    order, a_idx, a_ptr = _csc_order(rows, cols, n * NV)
    # triu(P): block diagonal 6x6 per (piece, axis)
    ia, ib = np.triu_indices(NC)
    pp = np.repeat(np.arange(n), 2 * len(ia))
    pa = np.tile(np.repeat(np.arange(2), len(ia)), n)
    a_ = np.tile(ia, 2 * n)
    b_ = np.tile(ib, 2 * n)
    prow = pp * NV + pa * NC + a_
    pcol = pp * NV + pa * NC + b_
    p_order, p_idx, p_ptr = _csc_order(prow, pcol, n * NV)
    return _Pattern(n=n, a_rows=rows[order], a_piece=pcs[order], a_cols=cols[order],
                    a_coef=coef[order], a_pow=pw[order], a_ratio=rf[order].astype(bool),
                    a_indices=a_idx, a_indptr=a_ptr,
                    n_eq=n_eq, n_rows=n_rows, p_piece=pp[p_order], p_axis=pa[p_order],
                    p_a=a_[p_order], p_b=b_[p_order], p_indices=p_idx, p_indptr=p_ptr)


def _fd(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """First derivative by central differences (one-sided at the ends)."""
    out = np.empty_like(v)
    out[1:-1] = (v[2:] - v[:-2]) / (t[2:] - t[:-2])
    out[0] = (v[1] - v[0]) / (t[1] - t[0])
    out[-1] = (v[-1] - v[-2]) / (t[-1] - t[-2])
    return out


def nominal_control_points(pcs: Pieces, start: np.ndarray, ref_t: np.ndarray, ref_s: np.ndarray,
                           ref_d: np.ndarray) -> np.ndarray:
    """A C2 piecewise quintic near the seed, as scaled control points (N, 2, 6): quintic Hermite
    pieces between knot states (p, p', p'') at the piece boundaries, taken from the seed
    (finite differences) and, at t = 0, from the start state. The QP solves for the deviation
    from it, which keeps the variables, the linear cost and the bounds of order metres: OSQP's
    relative tolerances then mean something (absolute positions of 100+ m made it stop early
    or stall)."""
    tk = np.concatenate([pcs.t_lo, [pcs.t_lo[-1] + pcs.T[-1]]])
    tt = np.concatenate([[0.0], ref_t])
    knots = np.empty((len(tk), 2, 3))
    for a, (r, i0) in enumerate(((ref_s, 0), (ref_d, 3))):
        pos = np.concatenate([[start[i0]], r])
        if len(tt) > 2:
            vel = _fd(pos, tt)
            vel[0] = start[i0 + 1]
            acc = _fd(vel, tt)
            acc[0] = start[i0 + 2]
        else:
            vel = np.full(len(tt), start[i0 + 1])
            acc = np.full(len(tt), start[i0 + 2])
        knots[:, a, 0] = np.interp(tk, tt, pos)
        knots[:, a, 1] = np.interp(tk, tt, vel)
        knots[:, a, 2] = np.interp(tk, tt, acc)
    knots[0, 0], knots[0, 1] = start[:3], start[3:]
    T = pcs.T[:, None]
    p0, v0, a0 = knots[:-1, :, 0], knots[:-1, :, 1], knots[:-1, :, 2]
    p1, v1, a1 = knots[1:, :, 0], knots[1:, :, 1], knots[1:, :, 2]
    T_ = T[:, :, None][..., 0]
    c = np.stack([p0, p0 + v0 * T_ / 5, p0 + 2 * v0 * T_ / 5 + a0 * T_**2 / 20,
                  p1 - 2 * v1 * T_ / 5 + a1 * T_**2 / 20, p1 - v1 * T_ / 5, p1], axis=-1)
    return c / pcs.T[:, None, None]


@lru_cache(maxsize=64)
def _row_kinds(n: int) -> np.ndarray:
    """Row type of the constraint matrix for n pieces: 0 equality, 1 position, 2 velocity or
    acceleration control point."""
    per = np.array([1] * NC + [2] * (DEG + DEG - 1))
    out = np.concatenate([np.zeros(6 + 6 * (n - 1), dtype=np.int64), np.tile(per, 2 * n),
                          np.full(2 * DEG * n, 2)])
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class QpProblem:
    """OSQP data of one solve in the deviation variables: P (triu) and A as CSC data in the
    cached ``pattern``, q, the bounds ``lower`` and ``upper`` (OSQP's l, u), the nominal
    control points ``x_nom`` (N, 2, 6) and the row scale (rows scaled to unit norm)."""

    pattern: _Pattern
    P: np.ndarray
    q: np.ndarray
    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    x_nom: np.ndarray
    row_scale: np.ndarray


class BezierQp:
    """Builds and solves SSC's QP; keeps one OSQP solver per piece count across calls."""

    def __init__(self, cfg: QpConfig = QpConfig()) -> None:
        if not (isinstance(cfg.adaptive_rho_interval, int) and cfg.adaptive_rho_interval >= 1):
            raise ValueError(f"QpConfig.adaptive_rho_interval must be an integer >= 1, got "
                             f"{cfg.adaptive_rho_interval!r} (0 lets OSQP choose the interval "
                             "from its own timing, so solutions would depend on the load)")
        self.cfg = cfg
        self._solvers: dict[int, osqp.OSQP] = {}

    def reset(self) -> None:
        """Forget cached solvers (and their warm-start state)."""
        self._solvers.clear()

    def _vectors(self, pat: _Pattern, pcs: Pieces, start: np.ndarray,
                 ref_t: np.ndarray, ref_s: np.ndarray, ref_d: np.ndarray, ref_w: np.ndarray):
        cfg, n, T = self.cfg, pcs.n, pcs.T
        a_data = pat.a_coef * T[pat.a_piece] ** pat.a_pow
        a_data = np.where(pat.a_ratio, a_data * pcs.heading_ratio[pat.a_piece], a_data)
        # cost blocks H (N, 2, 6, 6) and linear term (N, 2, 6)
        H = np.zeros((n, 2, NC, NC))
        H += (cfg.w_jerk * derivative_sq_hessian(DEG, 3))[None, None] / T[:, None, None, None] ** 3
        if cfg.w_acc:
            H += (cfg.w_acc * derivative_sq_hessian(DEG, 2))[None, None] / T[:, None, None, None]
        g = np.zeros((n, 2, NC))
        if len(ref_t):
            p = np.clip(np.searchsorted(pcs.t_lo, ref_t, side="right") - 1, 0, n - 1)
            u = np.clip((ref_t - pcs.t_lo[p]) / T[p], 0.0, 1.0)
            b = bernstein_basis(DEG, u) * T[p][:, None]  # p(t_i) = b . x
            outer = b[:, :, None] * b[:, None, :]
            for a, (w, r) in enumerate(((cfg.w_prox_s, ref_s), (cfg.w_prox_d, ref_d))):
                np.add.at(H[:, a], p, (w * ref_w)[:, None, None] * outer)
                np.add.at(g[:, a], p, -(w * ref_w * r)[:, None] * b)
        sc = 2.0 * cfg.cost_scale
        p_data = sc * H[pat.p_piece, pat.p_axis, pat.p_a, pat.p_b]
        q = (sc * g).reshape(-1)
        # bounds
        lo = np.empty(pat.n_rows)
        hi = np.empty(pat.n_rows)
        lo[:6] = hi[:6] = start
        lo[6:pat.n_eq] = hi[6:pat.n_eq] = 0.0
        k = cfg.shrink
        per = np.empty((n, 2, 2, NC + DEG + DEG - 1))  # (piece, axis, lo/hi, row)
        s_lo, s_hi = pcs.s_lo + k, pcs.s_hi - k
        d_lo, d_hi = pcs.d_lo + k, pcs.d_hi - k
        s_lo[0], s_hi[0] = min(s_lo[0], start[0]), max(s_hi[0], start[0])
        d_lo[0], d_hi[0] = min(d_lo[0], start[3]), max(d_hi[0], start[3])
        per[:, 0, 0, :NC], per[:, 0, 1, :NC] = s_lo[:, None], s_hi[:, None]
        per[:, 1, 0, :NC], per[:, 1, 1, :NC] = d_lo[:, None], d_hi[:, None]
        per[:, 0, 0, NC:NC + DEG], per[:, 0, 1, NC:NC + DEG] = 0.0, pcs.v_max[:, None]
        per[:, 1, 0, NC:NC + DEG] = -pcs.d_dot_max[:, None]
        per[:, 1, 1, NC:NC + DEG] = pcs.d_dot_max[:, None]
        per[:, 0, 0, NC + DEG:], per[:, 0, 1, NC + DEG:] = cfg.a_min, cfg.a_max
        per[:, 1, 0, NC + DEG:], per[:, 1, 1, NC + DEG:] = -cfg.d_acc_max, cfg.d_acc_max
        n_box = pat.n_eq + per[:, :, 0].size
        lo[pat.n_eq:n_box] = per[:, :, 0].reshape(-1)
        hi[pat.n_eq:n_box] = per[:, :, 1].reshape(-1)
        lo[n_box:], hi[n_box:] = -np.inf, 0.0
        return p_data, q, a_data, lo, hi, H

    def problem(self, pcs: Pieces, start: np.ndarray, ref_t: np.ndarray, ref_s: np.ndarray,
                ref_d: np.ndarray, ref_w: np.ndarray) -> QpProblem:
        """The OSQP data in the deviation variables delta = x - x_nom (see
        ``nominal_control_points``), rows scaled to unit norm."""
        cfg, n = self.cfg, pcs.n
        pat = _make_pattern(n)
        p_data, q, a_data, lo, hi, H = self._vectors(pat, pcs, start, ref_t, ref_s, ref_d, ref_w)
        x_nom = nominal_control_points(pcs, start, ref_t, ref_s, ref_d)
        q = q + (2.0 * cfg.cost_scale * np.einsum("naij,naj->nai", H, x_nom)).reshape(-1)
        xn = x_nom.reshape(-1)
        ax = np.bincount(pat.a_rows, weights=a_data * xn[pat.a_cols], minlength=pat.n_rows)
        lo, hi = lo - ax, hi - ax
        row = np.sqrt(np.bincount(pat.a_rows, weights=a_data * a_data, minlength=pat.n_rows))
        r = 1.0 / row if cfg.row_scaling else np.ones(pat.n_rows)
        return QpProblem(pattern=pat, P=p_data, q=q, A=a_data * r[pat.a_rows],
                         lower=lo * r, upper=hi * r, x_nom=x_nom, row_scale=r)

    def solve(self, pcs: Pieces, start: np.ndarray, ref_t: np.ndarray, ref_s: np.ndarray,
              ref_d: np.ndarray, ref_w: np.ndarray | None = None,
              warm_x: np.ndarray | None = None) -> QpResult:
        """Solve for the pieces ``pcs`` from ``start`` = (s, s', s'', d, d', d'') (local s),
        tracking references (t_i [s], s_i, d_i [m], weights w_i) inside the horizon.
        ``warm_x`` (N, 2, 6): primal warm start. Never raises on an infeasible problem."""
        cfg = self.cfg
        n = pcs.n
        if ref_w is None:
            ref_w = np.ones(len(ref_t))
        t0 = time.perf_counter()
        pr = self.problem(pcs, np.asarray(start, float), np.asarray(ref_t, float),
                          np.asarray(ref_s, float), np.asarray(ref_d, float),
                          np.asarray(ref_w, float))
        pat, x_nom = pr.pattern, pr.x_nom
        solver = self._solvers.get(n)
        reused = solver is not None
        try:
            if not reused:
                P = sp.csc_matrix((pr.P, pat.p_indices, pat.p_indptr), shape=(n * NV, n * NV))
                A = sp.csc_matrix((pr.A, pat.a_indices, pat.a_indptr),
                                  shape=(pat.n_rows, n * NV))
                solver = osqp.OSQP(algebra="builtin")
                solver.setup(P, pr.q, A, pr.lower, pr.upper, **self.osqp_settings())
                self._solvers[n] = solver
            else:
                solver.update(q=pr.q, l=pr.lower, u=pr.upper, Px=pr.P, Ax=pr.A)
            if warm_x is not None and np.all(np.isfinite(warm_x)):
                solver.warm_start(x=(np.asarray(warm_x, float) - x_nom).reshape(-1))
            t1 = time.perf_counter()
            res = solver.solve(raise_error=False)
            t2 = time.perf_counter()
        except (ValueError, RuntimeError, OSQPException) as exc:  # invalid data, bad setup
            self._solvers.pop(n, None)
            return QpResult(ok=False, x=None, status=f"osqp error: {exc}", status_val=-1,
                            iterations=0, setup_ms=1e3 * (time.perf_counter() - t0), solve_ms=0.0,
                            max_violation=float("inf"))
        within, viol = self._check(pr, n, res.x)
        iterations = int(res.info.iter)
        good = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
                osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
        if not within and res.info.status_val in good[:2] and cfg.refine:
            # OSQP's relative tolerance can accept a point whose physical violation is too large
            # (large deviations in short pieces): continue from it with 10x tighter tolerances.
            solver.update_settings(eps_abs=0.1 * cfg.eps_abs, eps_rel=0.1 * cfg.eps_rel)
            res = solver.solve(raise_error=False)
            solver.update_settings(eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel)
            iterations += int(res.info.iter)
            within, viol = self._check(pr, n, res.x)
            t2 = time.perf_counter()
        info = res.info
        ok = bool(info.status_val in good and within)
        if not ok:  # a failed solve leaves a poor iterate: do not warm start from it
            self._solvers.pop(n, None)
        x = res.x.reshape(n, 2, NC) + x_nom if ok else None
        return QpResult(ok=ok, x=x, status=str(info.status), status_val=int(info.status_val),
                        iterations=iterations, setup_ms=1e3 * (t1 - t0), solve_ms=1e3 * (t2 - t1),
                        max_violation=viol, obj=float(info.obj_val), reused=reused)

    def _check(self, pr: QpProblem, n: int, delta: np.ndarray | None) -> tuple[bool, float]:
        """Whether the point meets the physical tolerances per row type, and its largest
        violation [SI units]."""
        cfg = self.cfg
        if delta is None or not np.all(np.isfinite(delta)):
            return False, float("inf")
        pat = pr.pattern
        ax = np.bincount(pat.a_rows, weights=pr.A * delta[pat.a_cols], minlength=pat.n_rows)
        r = pr.row_scale
        v = np.maximum(np.maximum((pr.lower - ax) / r, (ax - pr.upper) / r), 0.0)  # SI units
        kind = _row_kinds(n)
        within = bool(v[kind == 0].max() <= cfg.accept_equality
                      and v[kind == 1].max() <= cfg.accept_position
                      and v[kind == 2].max() <= cfg.accept_dynamic)
        return within, float(v.max())

    def osqp_settings(self) -> dict:
        """Keyword settings passed to ``OSQP.setup``."""
        c = self.cfg
        return dict(verbose=False, warm_starting=True, polishing=c.polish, rho=c.rho,
                    sigma=c.sigma,
                    alpha=c.alpha, eps_abs=c.eps_abs, eps_rel=c.eps_rel, max_iter=c.max_iter,
                    scaling=c.scaling, adaptive_rho_interval=c.adaptive_rho_interval,
                    check_termination=c.check_termination, check_dualgap=c.check_dualgap,
                    polish_refine_iter=3)


def evaluate(x: np.ndarray, t_lo: np.ndarray, T: np.ndarray, t: np.ndarray,
             k_max: int = 3) -> np.ndarray:
    """Derivatives 0..k_max of the scaled pieces x (N, 2, 6) at times t (M,) [s]:
    (k_max+1, 2, M). Times outside [t_lo[0], t_lo[-1] + T[-1]] are clamped."""
    n = len(T)
    t = np.clip(np.asarray(t, float), t_lo[0], t_lo[-1] + T[-1])
    p = np.clip(np.searchsorted(t_lo, t, side="right") - 1, 0, n - 1)
    u = np.clip((t - t_lo[p]) / T[p], 0.0, 1.0)
    out = np.empty((k_max + 1, 2, len(t)))
    xp = x[p]  # (M, 2, 6)
    for k in range(k_max + 1):
        basis = bernstein_basis(DEG - k, u)  # (M, 6-k)
        dk = xp @ derivative_matrix(DEG, k).T if k else xp  # (M, 2, 6-k)
        out[k] = (np.einsum("mak,mk->am", dk, basis)) * T[p][None] ** (1 - k)
    return out
