"""The fast path: a fixed-step, linearly implicit BDF2 (SBDF2) scheme, compiled with numba and
batched over designs with prange.

Scheme (docs/model.md, "Numerics"). With γ = 2h/3, q̂ = (4q_n − q_{n−1})/3, v̂ = (4v_n − v_{n−1})/3
and the extrapolated state (q̃, ṽ) = (2q_n − q_{n−1}, 2v_n − v_{n−1}):

    (M̃ + γC + γ²K) v_{n+1} = M̃ v̂ + γ (F̃ + τ_max s̄ e_θ0 + f_stop − K q̂),   q_{n+1} = q̂ + γ v_{n+1}

M̃ = M(q̃) includes Lighthill's added-mass acceleration terms, F̃ = F(q̃, ṽ) everything else that is
nonlinear; K and C (joint springs and dampers, centering magnet, the stop while in contact) are
diagonal in joint coordinates and taken implicitly, so the stiffest fin of Table 1 (first mode
~2 kHz, top mode ~300 kHz) is stable at millisecond steps (BDF2 is L-stable: overdamped
high modes decay instead of ringing). s̄ is the exact mean of the pulse train over the step, so a
pulse edge inside a step keeps its impulse. The first step is implicit Euler (γ = h).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .actuator import actuator_advance, actuator_impact
from .model import _NS, FASTMATH, apply_clamps, assemble_fast, linear_diagonal, prescribe_actuator
from .parameters import (I_CA, I_CLAMP_ACT, I_CLAMP_BODY, I_FREQ, I_IEFF, I_KC, I_NSEG, I_PWR, I_SIGN, I_TAU,
                         I_THMAX)

#: Split steps at pulse edges too (θ0'' jumps there; BDF2 across a jump is only first order)
SPLIT_AT_EDGES = True
#: Corrector passes (force re-evaluation with the same factorisation, see _implicit_step) on regular
#: steps and on the implicit-Euler steps around pulse edges and stop impacts
STEP_CORRECTIONS = 1
SPLIT_CORRECTIONS = 1

#: Default (largest) fixed step of the fast path [s]; docs/model.md shows the step study behind it.
DEFAULT_DT_S = 3.3e-3
#: ... reduced so that an actuator stroke (stop to stop) spans at least this many steps
STEPS_PER_STROKE = 8.0
#: Largest step [s] a caller may ask for (coarser steps cannot follow a stroke of ~50 ms)
MAX_DT_S = 1.0e-2
#: ... but never below this [s] (only far outside Table 1, e.g. millimetre fins, would ask for less)
MIN_DT_S = 2.0e-5

#: A run is declared diverged when the body moves faster than this [m/s] (a 7 cm fish does ~0.1 m/s)
DIVERGED_SPEED_M_S = 5.0
#: ... or the body turns faster than this [rad/s]
DIVERGED_RATE_RAD_S = 1000.0


@njit(cache=True, fastmath=FASTMATH)
def _cholesky(A, n):
    """Factor symmetric positive definite A (n x n) in place into its lower Cholesky factor; False if not SPD."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        ljj = math.sqrt(s)
        A[j, j] = ljj
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / ljj
    return True


@njit(cache=True, fastmath=FASTMATH)
def _cholesky_backsolve(L, b, n):
    """Solve L Lᵀ x = b in place (L from _cholesky)."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@njit(cache=True, fastmath=FASTMATH)
def _cholesky_solve(A, b, n):
    """Solve A x = b in place for symmetric positive definite A (n x n); return False if not SPD."""
    if not _cholesky(A, n):
        return False
    _cholesky_backsolve(A, b, n)
    return True


@njit(cache=True)
def _implicit_step(p, qt, vt, qh, vh, gam, th_new, om_new, q, v, M, F, K, C, rhs, P, VP, AB, chi, chid, S,
                   corrections, mvh, col3):
    """One linearly implicit step: (M̃ + γC + γ²K) v = M̃ v̂ + γ(F̃ − K q̂), q = q̂ + γ v, with θ0 = th_new,
    θ0' = om_new prescribed. M̃, F̃ at the predicted state (qt, vt). Each of `corrections` extra passes
    re-evaluates F̃ at the new state and re-solves with the same factorised matrix (a cheap corrector:
    the explicit velocity terms of a stiff, quickly following fin would otherwise lag by a step).
    Writes q, v; returns ok."""
    n = q.shape[0]
    qt[3] = th_new
    vt[3] = om_new
    assemble_fast(qt, vt, p, M, F, P, VP, AB, chi, chid, S, True)
    apply_clamps(p, M, F)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * vh[j]
        mvh[i] = acc
        rhs[i] = acc + gam * (F[i] - K[i] * qh[i])
    for i in range(n):
        M[i, i] += gam * C[i] + gam * gam * K[i]
    for i in range(n):
        col3[i] = M[i, 3]
    prescribe_actuator(M, rhs, om_new, n)
    ok = _cholesky(M, n)
    if not ok:
        return False
    _cholesky_backsolve(M, rhs, n)
    clamp_body = p[I_CLAMP_BODY] > 0.5
    for it in range(corrections + 1):
        if it > 0:
            for i in range(n):
                qt[i] = q[i]
                vt[i] = v[i]
            assemble_fast(qt, vt, p, M, F, P, VP, AB, chi, chid, S, False)
            for i in range(n):
                rhs[i] = mvh[i] + gam * (F[i] - K[i] * qh[i])
            if clamp_body:
                rhs[0] = 0.0
                rhs[1] = 0.0
                rhs[2] = 0.0
            for i in range(n):
                if i != 3:
                    rhs[i] -= col3[i] * om_new
            rhs[3] = om_new
            _cholesky_backsolve(M, rhs, n)
        for i in range(n):
            v[i] = rhs[i]
            q[i] = qh[i] + gam * rhs[i]
        q[3] = th_new
        v[3] = om_new
    return ok


@njit(cache=True)
def _impact(p, q, v, dv3, M, F, rhs, P, VP, AB, chi, chid, S):
    """Apply the impulsive velocity jump of an actuator stop impact: θ0' changes by dv3 [rad/s] and
    the free velocities change by −M_rr⁻¹ M_r3 dv3 (generalized momentum of the free coordinates
    is conserved through the impact)."""
    n = q.shape[0]
    assemble_fast(q, v, p, M, F, P, VP, AB, chi, chid, S)
    apply_clamps(p, M, F)
    for i in range(n):
        rhs[i] = 0.0
    prescribe_actuator(M, rhs, dv3, n)
    ok = _cholesky_solve(M, rhs, n)
    for i in range(n):
        v[i] += rhs[i]
    return ok


@njit(cache=True)
def run(p, h, n_steps, record_every, rec_q, rec_v, q0):
    """Integrate one design (kernel row p) for n_steps of h [s] from rest at configuration q0.

    Returns (X, Y) [m] at n_steps/2 and at n_steps, and a diverged flag. When record_every > 0,
    rows of rec_q / rec_v (q [SI], q̇ [SI]) are filled every record_every steps, starting at t = 0.
    Steps that contain an actuator stop impact are split at the impact (implicit Euler on both
    parts, exact impulse map between them); the BDF2 history restarts after it.
    """
    nseg = int(p[I_NSEG])
    n = nseg + 3
    q = q0.copy()
    v = np.zeros(n)
    qp = np.zeros(n)
    vp = np.zeros(n)
    qt = np.zeros(n)
    vt = np.zeros(n)
    qh = np.zeros(n)
    vh = np.zeros(n)
    M = np.zeros((n, n))
    F = np.zeros(n)
    K = np.zeros(n)
    C = np.zeros(n)
    rhs = np.zeros(n)
    P = np.zeros((nseg + 1, 2))
    VP = np.zeros((nseg + 1, 2))
    AB = np.zeros((nseg + 1, 2))
    chi = np.zeros((nseg, 3))
    chid = np.zeros(nseg)
    S = np.zeros((nseg + 1, _NS))
    mvh = np.zeros(n)
    col3 = np.zeros(n)
    freq = p[I_FREQ]
    pwr = p[I_PWR]
    tau = p[I_TAU]
    sign = p[I_SIGN]
    thmax = p[I_THMAX]
    inertia = p[I_IEFF]
    k_c = p[I_KC]
    c_a = p[I_CA]
    clamp_act = p[I_CLAMP_ACT] > 0.5
    th = q[3]
    om = 0.0
    pinned = 0
    half = n_steps // 2
    xh = 0.0
    yh = 0.0
    diverged = False
    nrec = 0
    if record_every > 0:
        for i in range(n):
            rec_q[0, i] = q[i]
            rec_v[0, i] = v[i]
        nrec = 1
    linear_diagonal(p, K, C)
    have_history = False  # BDF2 needs one smooth previous step
    for step in range(n_steps):
        t = step * h
        t_end = (step + 1) * h
        ok = True
        first = True
        for _sub in range(64):
            if clamp_act:
                t_hit, th_a, om_a, pin_a, hit = t_end, 0.0, 0.0, 0, 0
            else:
                t_hit, th_a, om_a, pin_a, hit = actuator_advance(th, om, pinned, t, t_end, freq, pwr, sign,
                                                                 inertia, k_c, c_a, tau, thmax, SPLIT_AT_EDGES)
            dt = t_hit - t
            if dt > 0.0:
                corr = STEP_CORRECTIONS
                if first and hit == 0 and have_history:
                    gam = 2.0 * h / 3.0
                    for i in range(n):
                        qt[i] = 2.0 * q[i] - qp[i]
                        vt[i] = 2.0 * v[i] - vp[i]
                        qh[i] = (4.0 * q[i] - qp[i]) / 3.0
                        vh[i] = (4.0 * v[i] - vp[i]) / 3.0
                else:
                    gam = dt
                    corr = SPLIT_CORRECTIONS
                    for i in range(n):
                        qt[i] = q[i]
                        vt[i] = v[i]
                        qh[i] = q[i]
                        vh[i] = v[i]
                for i in range(n):
                    qp[i] = q[i]
                    vp[i] = v[i]
                ok = _implicit_step(p, qt, vt, qh, vh, gam, th_a, om_a, q, v, M, F, K, C, rhs, P, VP, AB, chi,
                                    chid, S, corr, mvh, col3) and ok
            th = th_a
            om = om_a
            pinned = pin_a
            t = t_hit
            first = False
            if hit == 0:
                break
            if hit == 2:
                continue
            om_post, pinned = actuator_impact(th, t, freq, pwr, sign, k_c, tau)
            ok = _impact(p, q, v, om_post - om, M, F, rhs, P, VP, AB, chi, chid, S) and ok
            om = om_post
            v[3] = om
        # a split step leaves no uniform history: the next step is implicit Euler
        have_history = hit == 0 and _sub == 0
        bad = not ok
        for i in range(n):
            if not (math.isfinite(q[i]) and math.isfinite(v[i])):
                bad = True
        if bad or v[0] * v[0] + v[1] * v[1] > DIVERGED_SPEED_M_S ** 2 or abs(v[2]) > DIVERGED_RATE_RAD_S:
            diverged = True
            break
        if step + 1 == half:
            xh = q[0]
            yh = q[1]
        if record_every > 0 and (step + 1) % record_every == 0 and nrec < rec_q.shape[0]:
            for i in range(n):
                rec_q[nrec, i] = q[i]
                rec_v[nrec, i] = v[i]
            nrec += 1
    return xh, yh, q[0], q[1], diverged


def stroke_time_s(prows) -> np.ndarray:
    """Return the time [s] the actuator needs for a stop-to-stop stroke from rest under full torque,
    sqrt(2 · 2θ_max · I_eff / τ_max), per kernel row (centering spring and damping neglected)."""
    prows = np.atleast_2d(prows)
    return np.sqrt(4.0 * prows[:, I_THMAX] * prows[:, I_IEFF] / prows[:, I_TAU])


def default_steps(prows, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Return per-row (n_steps, step [s]) of the default fast path: DEFAULT_DT_S, or a stroke time /
    STEPS_PER_STROKE for small, light fins whose strokes last only a few milliseconds."""
    h = np.clip(stroke_time_s(prows) / STEPS_PER_STROKE, MIN_DT_S, DEFAULT_DT_S)
    pairs = [n_steps_for(duration_s, float(x)) for x in h]
    return np.array([p[0] for p in pairs], dtype=np.int64), np.array([p[1] for p in pairs])


def n_steps_for(duration_s: float, dt_s: float) -> tuple[int, float]:
    """Return (even number of steps, step [s]) that divide duration_s exactly, step <= dt_s."""
    n = int(math.ceil(duration_s / dt_s - 1e-9))
    n += n % 2
    return n, duration_s / n


@njit(cache=True)
def _speed_one(p, h, n_steps):
    dummy = np.zeros((1, 1))
    xh, yh, xe, ye, div = run(p, h, n_steps, 0, dummy, dummy, np.zeros(int(p[I_NSEG]) + 3))
    t_half = 0.5 * n_steps * h
    if div:
        return np.nan, True
    return math.sqrt((xe - xh) ** 2 + (ye - yh) ** 2) / t_half, False


@njit(cache=True, parallel=True)
def _speeds_parallel(prows, h, n_steps):
    n = prows.shape[0]
    speed = np.empty(n)
    div = np.zeros(n, dtype=np.bool_)
    for i in prange(n):
        speed[i], div[i] = _speed_one(prows[i], h[i], n_steps[i])
    return speed, div


@njit(cache=True)
def _speeds_serial(prows, h, n_steps):
    n = prows.shape[0]
    speed = np.empty(n)
    div = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        speed[i], div[i] = _speed_one(prows[i], h[i], n_steps[i])
    return speed, div


def _per_row(prows, h, n_steps):
    n = len(prows)
    h = np.broadcast_to(np.asarray(h, dtype=float), (n,)).copy()
    n_steps = np.broadcast_to(np.asarray(n_steps, dtype=np.int64), (n,)).copy()
    return np.ascontiguousarray(prows, dtype=float), h, n_steps


def speeds_parallel(prows, h, n_steps):
    """Return speeds [m/s] (NaN where diverged) and diverged flags for every kernel row, on all numba
    threads; h [s] and n_steps are scalars or one per row."""
    return _speeds_parallel(*_per_row(prows, h, n_steps))


def speeds_serial(prows, h, n_steps):
    """Return speeds [m/s] (NaN where diverged) and diverged flags for every kernel row, one thread;
    h [s] and n_steps are scalars or one per row."""
    return _speeds_serial(*_per_row(prows, h, n_steps))
