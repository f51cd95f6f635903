"""The fast path: a fixed-step, linearly implicit BDF scheme (SBDF3/SBDF2), compiled with numba and
batched over designs with prange.

Scheme (docs/model.md, section 8). A step of γ = β h from the history q_n, q_{n−1}, … (q̂, v̂ the
BDF history terms) and the extrapolated state (q̃, ṽ):

    (M̃ + γC + γ²K) v_{n+1} = M̃ v̂ + γ (F̃ − K q̂),   q_{n+1} = q̂ + γ v_{n+1}

with θ0, θ0' prescribed by the exact actuator solution. M̃ = M(q̃) includes Lighthill's added-mass
acceleration terms, F̃ = F(q̃, ṽ) everything else that is nonlinear; K and C (joint springs and
dampers) are diagonal in joint coordinates and taken implicitly, so the stiffest fin of Table 1
(first mode ~2 kHz, top mode ~300 kHz) is stable at millisecond steps.

- Smooth stretches: BDF3 (γ = 6h/11, q̂ = (18q_n − 9q_{n−1} + 2q_{n−2})/11, cubic extrapolation),
  once two whole steps of history exist; BDF2 (γ = 2h/3) after one.
- Pulse edges (θ0'' jumps) and stop impacts (θ0' jumps, exact impulse map) split the step there.
  The fin whips after them on its own fast time scale, so the history restarts with an implicit-Euler
  sub-step of h/4, then variable-step BDF2 sub-steps growing by 1.5 back to whole steps.
- A corrector pass (F re-evaluated at the new state, same factorisation) on every step but the BDF3
  ones and those inside a ringing window.
- Ringing windows: a fin whose first mode is underdamped (ζ1 < 1) rings after every event, and the
  ringing acts on the swimming through the nonlinear fluid forces, so it is resolved in time, but only
  while it lasts: for RING_WINDOW decay times 1/(ζ1 ω1) after each event the whole steps are cut
  into k equal sub-steps (h ω_d / k <= RING_STEP_RAD), taken with BDF3, in stages of longer
  sub-steps as the ringing decays (RING_STAGES; the window ends early where a stage's sub-step reaches
  the whole step), then grow back; the window's other sub-steps take no
  corrector pass (WINDOW_CORRECTIONS).
- Settle windows: an overdamped fin (ζ1 >= 1) whips and creeps back after every event; for slow drives
  (fewer than SETTLE_MAX_PERIODS periods in the run), the same machinery resolves both (SETTLE_*).
- The linear system of a step is formed, factored and solved in O(N) without forming M̃
  (chain.step_system: the articulated inertias of the chain, in one pass with the forces).
- Coarse steps: where the root is still (actuator.calm), one step spans several whole steps, up to
  COARSE_DT_S, COARSE_AGE of the time since the last event and, for a ringing fin, COARSE_RING_RAD
  of its ringing.
- Periodic end: the drive is periodic, and once the swimming is too (the body's displacement per
  drive period settled to PERIODIC_TOL), the run ends and the rest of it is its last period repeated,
  the transient left extrapolated geometrically (periodic_tail).
The whole step (default_step_s) resolves the actuator stroke; its cost does not depend on the fin's
stiffness or damping; the windows' cost grows with ω1 / ζ1 only during the ringing.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .actuator import advance, calm
from .chain import linear_diagonal, step_system
from .parameters import (
    I_CJ,
    I_FREQ,
    I_IEFF,
    I_KJ,
    I_KS,
    I_LEN,
    I_MADD,
    I_MSTRUCT,
    I_NSEG,
    I_TAU,
    I_THMAX,
    CLAMPED_FIRST_ROOT,
    clamped_first_mode_rad_s,
)

#: numba's "numpy" error model for the kernels of this file: no ZeroDivisionError checks in the hot loops
#: (no division there can meet a zero); results are bitwise the same as with the "python" model, a few % faster
ERROR_MODEL = "numpy"

#: Split steps at pulse edges too (θ0'' jumps there; BDF2 across a jump is only first order)
SPLIT_AT_EDGES = True
#: Corrector passes (force re-evaluation with the same factorisation, see _implicit_step) on BDF2 and
#: variable-step BDF2 steps and on the implicit-Euler sub-steps right after pulse edges and stop impacts
#: (their linearly extrapolated forces lag a stiff fin by a step) ...
STEP_CORRECTIONS = 1
SPLIT_CORRECTIONS = 1
#: ... and on BDF3 steps, whose cubically extrapolated forces are already accurate enough: none (the
#: random check of docs/model.md, section 8, is as accurate without it, and it is a third of the cost)
BDF3_CORRECTIONS = 0
#: ... and on the sub-steps inside a ringing window (after its events, and where its stages change): none
#: (the window's sub-steps resolve the fin's whip already; the random check of docs/model.md, section 8,
#: item 10, is as accurate without them; a settle window's, an overdamped fin's, keep theirs)
WINDOW_CORRECTIONS = 0
#: Highest BDF order, used once the last two steps were whole steps of the same smooth stretch
#: (BDF3 is A(86°)-stable, enough for the fin's damped modes at the steps the rule below gives);
#: 2 gives the plain variable-step BDF2 scheme
MAX_ORDER = 3
#: Variable-step BDF2 keeps second order across uneven sub-steps while the step grows by at most
#: this ratio over the previous one (1 + √2: the zero-stability limit of variable-step BDF2)
MAX_STEP_RATIO = 1.0 + math.sqrt(2.0)
#: After a pulse edge or a stop impact (θ0'' or θ0' jumps, the fin whips), the next sub-step is this
#: fraction of h (implicit Euler: there is no smooth history yet) ...
EVENT_STEP_FRACTION = 0.25
#: ... and each following sub-step grows by this factor (variable-step BDF2) until it reaches h/2
EVENT_STEP_GROWTH = 1.5
#: A sub-step may stretch by this factor to land on the step grid instead of leaving a sliver
LANDING_STRETCH = 1.2

#: Largest default step of the fast path [s] (slow strokes, soft or overdamped fins) ...
DEFAULT_DT_S = 3.3e-3
#: ... reduced so that an actuator stroke (stop to stop, stroke_time_s) spans at least this many steps
#: (the fin follows the root through the stroke, and the thrust comes from how it does; 8 left the
#: narrow, stiff, quickly stroking fins 1-4 % off) ...
STEPS_PER_STROKE = 12.0
#: When the fin's first mode is underdamped (ζ1 < 1, it rings after every pulse edge and stop impact),
#: the sub-steps of the ringing windows (RING_WINDOW) span at most this many radians of the ringing,
#: h ω1 √(1 − ζ1²) <= RING_STEP_RAD: BDF's numerical damping of it (~(hω)³ per radian) then stays
#: small against ζ1 (no ringing windows for the overdamped fins of the default model, ζ1 = 1.24; see the
#: settle windows below); 0.35 rather than the earlier 0.25 with the stages below (docs/model.md, section 8,
#: item 10: 26 % fewer assemblies for the tank model, its random check within 0.38 %)
RING_STEP_RAD = 0.35
#: Most sub-steps per whole step in a window (ringing or settle): a step is at most 256 passes of the
#: sub-step loop in `run`, and a window's k sub-steps plus the growth after an event must fit
WINDOW_MAX_SUBSTEPS = 128
#: Ringing windows: after an event (which is what excites the ringing: θ0' or θ0'' jumps), equal
#: sub-steps resolve the first mode's ringing (h ω_d <= RING_STEP_RAD) for this many decay times
#: 1/(ζ1 ω1) (amplitude e^-5 < 1 % by the end), then the steps grow back to whole steps; 0 turns them off
RING_WINDOW = 5.0

#: Coarse steps: where the root moves slowly (held at a stop, at rest, or swinging gently back under the
#: centering spring; actuator.calm), a step may span several whole steps, up to this long [s] (three of
#: the largest whole step, DEFAULT_DT_S; under MAX_DT_S); the stroke rule above then holds for the root's
#: present motion (a root that moves r times more slowly than in a stroke gets steps up to r times longer)
COARSE_DT_S = 3.0 * DEFAULT_DT_S
#: ... and at most this fraction of the time since the last event (the fin's and body's response to it
#: decays as e^(-λ t) at rates λ of every size; a step H at t after the event leaves an error of order
#: (λH)³ e^(-λt), which H <= 0.2 t bounds for all λ at once); the time is counted in the whole steps
#: of coarse_m (COARSE_DT_S / coarse_m each), so that halving h with the default coarse_m halves it too
COARSE_AGE = 0.2
#: ... and, for a ringing fin (ζ1 < 1) within RING_WINDOW decay times of the last event, at most this
#: many radians of its ringing, h ω_d (a coarse step has no κ: plain BDF3 at 0.2 rad damped a soft fin's
#: ringing, which lasts its whole period, enough to move its speed by 0.24 %)
COARSE_RING_RAD = 0.1

#: ... in stages: (share of the window, sub-step multiple) each; the ringing's amplitude falls by e per
#: decay time, and the error a sub-step leaves on it grows with the sub-step, so later stages of the
#: window take longer sub-steps (κ for each, see bdf3_damping_factor); ((1, 1),): one stage of equal sub-steps;
#: a stage whose sub-step comes to the whole step (k / multiple <= 1) ends the window there
#: (one decay time each at 1x and 2x, half a one at 4x, then one at 8x and one and a half at 16x: a fin cut into
#: k <= 8 sub-steps returns to whole steps 2.5 decay times after the event, the ringing down to e^-2.5 = 8 %,
#: one with k <= 16 after 3.5; docs/model.md, section 8, item 12: 6 % fewer systems for the tank model than the
#: old stages with the same κ, its random check as accurate; before: 1, 1 and 3 at 1x, 2x and 4x, and 1.5, 1.5 and 2 with RING_STEP_RAD 0.25)
RING_STAGES = ((1.0, 1), (1.0, 2), (0.5, 4), (1.0, 8), (1.5, 16))
RING_STAGES_TOTAL = sum(s[0] for s in RING_STAGES)
#: ... a later stage only where BDF3's damping of the ringing at its sub-step needs at most this
#: correction κ (bdf3_damping_factor): beyond it (e.g. 0.8 rad per sub-step at ζ1 <= 0.15) BDF3 is close
#: to unstable for the mode, and the stage keeps the sub-step of the one before
RING_KAPPA_MAX = 1.6

#: Settle windows: a fin whose first mode is overdamped (ζ1 >= 1) does not ring after an event, it whips: the
#: root's jump (θ0' at an impact, θ0'' at a pulse edge) relaxes at the first mode's fast rate
#: λ_f = ω1 (ζ1 + √(ζ1² − 1)), then the joints creep back at λ_s = k_j / c_j (all the damped modes' slow rate).
#: At the default step both are under-resolved (h λ_f up to ~8, h λ_s up to 1.6: a surge-velocity error of
#: ~1e-5 m/s per event, of either sign), which only a fish that barely moves feels: at ~2 mm/s the body's drag
#: leaves the error in place for the rest of the run. After every event such a window takes sub-steps of at
#: most SETTLE_WHIP_STEP / λ_f for SETTLE_WHIP_TIMES / λ_f (in practice to the next whole step: stages
#: change at whole steps), then of at most SETTLE_RELAX_STEP / λ_s until SETTLE_RELAX_TIMES / λ_s (whole
#: numbers of sub-steps per whole step, BDF3) ...
SETTLE_WHIP_STEP = 0.075
SETTLE_WHIP_TIMES = 2.5
SETTLE_RELAX_STEP = 0.25
SETTLE_RELAX_TIMES = 8.0
#: ... but only for a drive of fewer than SETTLE_MAX_PERIODS periods in the run (f < 0.3 Hz in 10 s: the runs
#: that never reach the periodic end, which needs PERIODIC_MIN_HALVES half periods, whose 5-s displacement
#: is that of one or two strokes, so that every event's error counts in full, and whose events are few;
#: a speed moves by up to ~1 % where a design crosses this line) ...
#: ... and where the windows are cheap: where their sub-steps beyond the whole steps, SETTLE_EVENTS_PER_PERIOD
#: events a period, are estimated to add at most SETTLE_MAX_COST of the run's whole steps (0 turns them off;
#: a nominal figure: the stages last to whole steps and block coarse steps, and the windowed designs of the
#: random check cost 1.6-1.9x their work without windows)
SETTLE_EVENTS_PER_PERIOD = 6.0
SETTLE_MAX_COST = 0.25

#: Periodic steady state: the drive is periodic (period T = 1/f) and the swimming settles onto a limit
#: cycle; once the body's displacement over a whole period, measured every half period, has changed by
#: at most this fraction of itself twice in a row, the rest of the run is the last period repeated, and
#: the positions at n_steps/2 and n_steps are taken from it (periodic_tail); 0 turns this off
PERIODIC_TOL = 1.0e-3
#: ... not before this many half periods (three whole periods: two changes of the displacement per period)
PERIODIC_MIN_HALVES = 6
#: The settle windows' drives (above): those with fewer periods in the run than the periodic end needs
SETTLE_MAX_PERIODS = PERIODIC_MIN_HALVES / 2.0
#: ... and only when the ring buffer of one period of whole steps holds at most this many entries
PERIODIC_MAX_BUFFER = 1 << 16
#: ... and at least this many whole steps per period (fewer only through fast.* far outside Table 1,
#: where simulator._check_steps refuses the run anyway)
PERIODIC_MIN_STEPS = 8.0
#: The transient left at that point is extrapolated (its decay ratio per period from the last two changes,
#: at most PERIODIC_MAX_RATIO; Aitken's Δ² in effect) rather than ignored
PERIODIC_EXTRAPOLATE = True
PERIODIC_MAX_RATIO = 0.9


def periodic_settings() -> tuple[float, ...]:
    """Return the settings of the periodic end, the coarse steps, the ringing windows' stages, the
    settle windows and the step corrections as numbers (what a short probe run may not show of the fast path: the run-folder
    fingerprint holds them)."""
    stages = tuple(float(x) for st in RING_STAGES for x in st)
    return (PERIODIC_TOL, float(PERIODIC_MIN_HALVES), PERIODIC_MAX_RATIO, float(PERIODIC_EXTRAPOLATE),
            float(PERIODIC_MIN_STEPS), COARSE_DT_S, COARSE_AGE, COARSE_RING_RAD, RING_STEP_RAD, RING_WINDOW,
            RING_KAPPA_MAX) + stages + (SETTLE_WHIP_STEP, SETTLE_WHIP_TIMES, SETTLE_RELAX_STEP, SETTLE_RELAX_TIMES,
                                        SETTLE_MAX_PERIODS, SETTLE_EVENTS_PER_PERIOD, SETTLE_MAX_COST,
                                        float(WINDOW_MAX_SUBSTEPS), float(WINDOW_CORRECTIONS))

#: Largest step [s] a caller may ask for (coarser steps cannot follow a stroke of ~50 ms)
MAX_DT_S = 1.0e-2
#: ... but never below this [s] (only far outside Table 1, e.g. millimetre fins, would ask for less)
MIN_DT_S = 2.0e-5

#: A run is declared diverged when the body moves faster than this [m/s] (a 7 cm fish does ~0.1 m/s)
DIVERGED_SPEED_M_S = 5.0
#: ... or the body turns faster than this [rad/s]
DIVERGED_RATE_RAD_S = 1000.0


# inlined into run (numba's IR inlining): a call with its ~30 array arguments cost 13-15 % of a run, and
# inlining it adds no compilation (run is its only caller in the kernels)
@njit(cache=True, error_model=ERROR_MODEL, inline="always")
def _implicit_step(p, qt, vt, qh, vh, gam, th_new, om_new, q, v, H, B, F, K, C, rhs, P, VP, AB, chi, chid,
                   corrections, mvh, dj, W, U):
    """One linearly implicit step: (M̃ + γC + γ²K) v = M̃ v̂ + γ(F̃ − K q̂), q = q̂ + γ v, with θ0 = th_new,
    θ0' = om_new prescribed. M̃, F̃ at the predicted state (qt, vt); the system formed, factored and
    solved in O(N) without forming M̃ (chain.step_system: the factor left in H and B, M̃ v̂ in mvh). Each
    of `corrections` extra passes re-evaluates F̃ at the new state and re-solves with the same factor (a
    cheap corrector: the explicit velocity terms of a stiff, quickly following fin would otherwise lag
    by a step; chain.step_system again). P, VP, AB, chi, chid, W, U, dj are scratch. Writes q, v;
    returns ok (False if the matrix is not positive definite)."""
    n = q.shape[0]
    qt[3] = th_new
    vt[3] = om_new
    for i in range(n):
        dj[i] = gam * C[i] + gam * gam * K[i]
    # (again: a runtime bool, not the literal False / True: numba compiles a kernel once per literal value)
    ok = step_system(qt, vt, p, vh, gam, K, qh, dj, om_new, F, mvh, rhs, P, VP, AB, chi, chid, W, H, B, U, n < 0)
    if not ok:
        return False
    for it in range(corrections + 1):
        if it > 0:
            for i in range(n):
                qt[i] = q[i]
                vt[i] = v[i]
            # F at the new state, re-solved with the step's M̃ v̂ and factor
            step_system(qt, vt, p, vh, gam, K, qh, dj, om_new, F, mvh, rhs, P, VP, AB, chi, chid, W, H, B, U, n > 0)
        for i in range(n):
            v[i] = rhs[i]
            q[i] = qh[i] + gam * rhs[i]
        q[3] = th_new
        v[3] = om_new
    return ok


@njit(cache=True, error_model=ERROR_MODEL, inline="always")
def _impact(p, q, v, dv3, F, rhs, P, VP, AB, chi, chid, H, B, dj, U, W, mvh):
    """Apply the impulsive velocity jump of an actuator stop impact: θ0' changes by dv3 [rad/s] and
    the free velocities change by −M_rr⁻¹ M_r3 dv3 (generalized momentum of the free coordinates
    is conserved through the impact): chain.step_system with no joint terms and a zero right-hand side
    (γ = 0, M·0), M factored at q (into H, B; the rest scratch)."""
    n = q.shape[0]
    for i in range(n):
        dj[i] = 0.0
    ok = step_system(q, v, p, dj, 0.0, dj, dj, dj, dv3, F, mvh, rhs, P, VP, AB, chi, chid, W, H, B, U, n < 0)
    if not ok:
        return False
    for i in range(n):
        v[i] += rhs[i]
    return ok


@njit(cache=True)
def _first_mode(p):
    """Return (ω1 [rad/s], ζ1 [-]) of kernel row p (fin_first_mode for one row, compiled)."""
    length = p[I_LEN]
    mu = p[I_MADD] + p[I_MSTRUCT]
    if not (length > 0.0 and mu > 0.0 and p[I_KJ] > 0.0):
        return 0.0, np.inf
    w1 = CLAMPED_FIRST_ROOT ** 2 * math.sqrt(p[I_KS] * length / (mu * length ** 4))
    return w1, 0.5 * p[I_CJ] * w1 / p[I_KJ]


@njit(cache=True)
def _polish_cubic_root(xi, b, c, d):
    """Return the root of the monic cubic ξ³ + bξ² + cξ + d that Newton's method reaches from xi."""
    for _ in range(60):
        df = (3.0 * xi + 2.0 * b) * xi + c
        if df == 0.0:
            break
        step = (((xi + b) * xi + c) * xi + d) / df
        xi = xi - step
        if abs(step) <= 1e-15 * abs(xi):
            break
    return xi


@njit(cache=True)
def _bdf3_slowest_root(z):
    """Return the largest modulus |ξ| [-] of the three roots of BDF3's characteristic polynomial
    (11/6 − z) ξ³ − 3 ξ² + 3/2 ξ − 1/3 for y' = λy, z = hλ: how much of the slowest of its numerical
    modes a step keeps: the principal root ξ ≈ e^z for light effective damping (κζ up to ~0.46 at up to
    3 rad per step), a spurious one for heavier. One root by Newton from e^z, the other two from the
    deflated quadratic, both polished by Newton on the cubic."""
    a = 11.0 / 6.0 - z
    b = -3.0 / a
    c = 1.5 / a
    d = -1.0 / (3.0 * a)
    r1 = _polish_cubic_root(np.exp(z), b, c, d)
    # ξ³ + bξ² + cξ + d = (ξ − r1)(ξ² + pξ + q)
    pp = b + r1
    disc = np.sqrt(pp * pp - 4.0 * (c + r1 * pp))
    r2 = _polish_cubic_root(0.5 * (-pp + disc), b, c, d)
    r3 = _polish_cubic_root(0.5 * (-pp - disc), b, c, d)
    return max(abs(r1), abs(r2), abs(r3))


@njit(cache=True)
def _bdf3_decay_excess(theta, zeta, kappa):
    """Return −ln|ξ|max − ζθ [-]: how much more BDF3 damps per step of theta radians an oscillator with
    the damping ratio κζ than the exact solution does one with ζ (negative: BDF3 keeps too much)."""
    ze = kappa * zeta
    z = complex(-ze, math.sqrt(max(1.0 - ze * ze, 0.0))) * theta
    return -math.log(_bdf3_slowest_root(z)) - zeta * theta


@njit(cache=True)
def bdf3_damping_factor(theta, zeta):
    """Return κ [-] such that BDF3 with the damping ratio κ ζ, at a step of theta = h ω radians of an
    oscillator x'' + 2ζω x' + ω² x = 0, decays per step as the exact solution with ζ does: the slowest of
    its numerical modes (_bdf3_slowest_root) loses e^{-ζ θ} per step. BDF3 is slightly anti-dissipative
    near the imaginary axis: κ > 1, e.g. 1.011 at theta 0.2, ζ 0.169, 1.66 at 0.9 rad and ζ 0.29.
    Bisection on κ in [0.01, 0.999 / ζ] (the excess damping grows with κ, except around 0.7 rad for
    ζ 0.85-0.92, where it finds one root or none); NaN where the bracket holds none (e.g. 2.8 rad at
    ζ 0.29, or any theta for ζ >= 0.99, whose κ would put κζ past 0.999)."""
    lo = 0.01
    hi = 0.999 / zeta
    if not (zeta > 0.0 and theta > 0.0) or hi <= lo:
        return np.nan
    f_lo = _bdf3_decay_excess(theta, zeta, lo)
    f_hi = _bdf3_decay_excess(theta, zeta, hi)
    if f_lo > 0.0 or f_hi < 0.0:
        return np.nan
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if _bdf3_decay_excess(theta, zeta, mid) < 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-14 * hi:
            break
    return 0.5 * (lo + hi)


@njit(cache=True)
def _ring_substeps(h, w1, zeta):
    """Return the sub-steps per whole step h [s] of a ringing window, ceil(h ω_d / RING_STEP_RAD)
    (1: no windows, the fin is overdamped or its ringing already resolved by h)."""
    wd2 = 1.0 - zeta * zeta
    if not (wd2 > 0.0 and w1 > 0.0 and zeta > 0.0):
        return 1
    return min(WINDOW_MAX_SUBSTEPS, max(1, int(math.ceil(h * w1 * math.sqrt(wd2) / RING_STEP_RAD - 1e-9))))


@njit(cache=True)
def _settle_rates(p, w1, zeta):
    """Return (λ_f, λ_s) [1/s] of kernel row p with an overdamped first mode (ω1 [rad/s], ζ1 >= 1): the
    fast relaxation rate of the first mode, ω1 (ζ1 + √(ζ1² − 1)), and the joints' creep rate k_j / c_j;
    (0, 0) where the fin has no settle windows (it rings, or has no joints or dampers)."""
    if not (zeta >= 1.0 and w1 > 0.0 and p[I_KJ] > 0.0 and p[I_CJ] > 0.0 and np.isfinite(zeta)):
        return 0.0, 0.0
    return w1 * (zeta + math.sqrt(zeta * zeta - 1.0)), p[I_KJ] / p[I_CJ]


@njit(cache=True)
def _settle_second_k(k, lam_f, lam_s):
    """Return the sub-steps per whole step of a settle window's second stage when its first takes k, for
    the whip's rate λ_f and the creep's λ_s [1/s]."""
    return max(1, int(math.ceil(k * (lam_s / SETTLE_RELAX_STEP) / (lam_f / SETTLE_WHIP_STEP) - 1e-9)))


@njit(cache=True)
def _settle_substeps(p, h, w1, zeta, duration_s):
    """Return the sub-steps per whole step h [s] of the first stage of a settle window (an overdamped
    fin), ceil(h λ_f / SETTLE_WHIP_STEP); 1 (no windows) where h resolves the whip already, where the run
    of duration_s [s] spans SETTLE_MAX_PERIODS drive periods or more, or where the windows' estimated cost,
    SETTLE_EVENTS_PER_PERIOD f Σ_stages duration (k − 1), exceeds SETTLE_MAX_COST."""
    lam_f, lam_s = _settle_rates(p, w1, zeta)
    if not (lam_f > 0.0 and SETTLE_MAX_COST > 0.0 and p[I_FREQ] > 0.0
            and p[I_FREQ] * duration_s < SETTLE_MAX_PERIODS):
        return 1
    k = min(WINDOW_MAX_SUBSTEPS, max(1, int(math.ceil(h * lam_f / SETTLE_WHIP_STEP - 1e-9))))
    if k <= 1:
        return 1
    k2 = _settle_second_k(k, lam_f, lam_s)
    cost = SETTLE_EVENTS_PER_PERIOD * p[I_FREQ] * (SETTLE_WHIP_TIMES / lam_f * (k - 1)
                                                   + SETTLE_RELAX_TIMES / lam_s * (k2 - 1))
    return k if cost <= SETTLE_MAX_COST else 1


@njit(cache=True)
def _window_substeps(p, h, w1, zeta, duration_s):
    """Return the sub-steps per whole step h [s] of the first stage of kernel row p's windows after an
    event in a run of duration_s [s]: a ringing window's (ζ1 < 1, _ring_substeps) or a settle window's
    (ζ1 >= 1, _settle_substeps)."""
    if zeta < 1.0:
        return _ring_substeps(h, w1, zeta)
    return _settle_substeps(p, h, w1, zeta, duration_s)


@njit(cache=True)
def _coarse_steps(h):
    """Return how many whole steps h [s] one coarse step may span by default: COARSE_DT_S // h, at least 1."""
    return max(1, int(COARSE_DT_S / h + 1e-9))


@njit(cache=True)
def _coarse_age_steps(age_s, m_max):
    """Return how many whole steps a coarse step may span age_s [s] after the last event, where one
    may span m_max at most: COARSE_AGE · age_s in whole steps of COARSE_DT_S / m_max each (so the limit
    halves with h when m_max is kept, as in refined_steps)."""
    return int(COARSE_AGE * age_s * m_max / COARSE_DT_S + 1e-9)


@njit(cache=True)
def _coarse_ring_steps(w1, zeta, m_max):
    """Return how many whole steps a coarse step of a fin with first mode ω1 [rad/s], ζ1 [-] may span
    while it rings, where one may span m_max at most: COARSE_RING_RAD / ω_d in whole steps of
    COARSE_DT_S / m_max each (at least 1; m_max where the fin does not ring)."""
    if not (0.0 < zeta < 1.0 and w1 > 0.0 and m_max > 1):
        return m_max
    return max(1, int(COARSE_RING_RAD * m_max / (COARSE_DT_S * w1 * math.sqrt(1.0 - zeta * zeta)) + 1e-9))


@njit(cache=True)
def _ring_stage_table(h, k, w1, zeta):
    """Return the stages of a ringing window for whole steps h [s] cut into k sub-steps at first, first
    mode ω1 [rad/s], damping ratio ζ1 [-]: per stage the sub-steps per whole step, the damper factor κ
    of its BDF3 sub-steps (bdf3_damping_factor) and where it ends [decay times 1/(ζ1 ω1) after the
    event]. A stage whose κ would fall outside [1, RING_KAPPA_MAX] keeps the stage before's sub-step."""
    n_stages = len(RING_STAGES)
    stage_k = np.ones(n_stages, dtype=np.int64)
    stage_kappa = np.ones(n_stages)
    stage_end = np.zeros(n_stages)
    acc = 0.0
    for j in range(n_stages):
        acc += RING_STAGES[j][0]
        stage_end[j] = acc * RING_WINDOW / RING_STAGES_TOTAL
        stage_k[j] = max(1, int(math.ceil(k / RING_STAGES[j][1] - 1e-9)))
        # BDF3 is slightly anti-dissipative near the imaginary axis (1.1 % too little damping of the
        # first mode at 0.2 rad per step, ζ1 0.17; 4 % at ζ1 0.05): the windows' BDF3 sub-steps use
        # joint dampers scaled so that the first mode decays per step as it truly does
        if stage_k[j] > 1 and 0.0 < zeta < 1.0:
            stage_kappa[j] = bdf3_damping_factor(h / stage_k[j] * w1, zeta)  # (θ = h ω1: ω_d = ω1 √(1 − ζ1²) inside)
            if j == 0 and not math.isfinite(stage_kappa[0]):
                stage_kappa[0] = 1.0  # (no κ in bisection's bracket, e.g. ζ1 >= 0.99: the fin's own dampers)
        if j > 0 and not (1.0 <= stage_kappa[j] <= RING_KAPPA_MAX):
            # BDF3 close to its instability near the imaginary axis (a lightly damped fin at a long
            # sub-step): keep the previous stage's sub-step
            stage_k[j] = stage_k[j - 1]
            stage_kappa[j] = stage_kappa[j - 1]
    return stage_k, stage_kappa, stage_end


@njit(cache=True)
def _window_table(p, h, k, w1, zeta):
    """Return (sub-steps per whole step, κ [-], end [-], rate [1/s]) of the stages of kernel row p's windows
    after an event, whole step h [s] cut into k sub-steps in the first stage: the ringing window's stages
    (_ring_stage_table, ends in decay times 1/(ζ1 ω1), rate ζ1 ω1) for ζ1 < 1, the settle window's two
    (the whip, then the creep; ends in creep times 1/λ_s, rate λ_s, κ 1) for ζ1 >= 1 with k > 1 (also for a
    caller's ring_k, unless SETTLE_MAX_COST is 0); rate 0: no windows (the ringing table of one sub-step
    per stage)."""
    lam_f, lam_s = _settle_rates(p, w1, zeta)
    if zeta < 1.0 or not (k > 1 and lam_f > 0.0 and SETTLE_MAX_COST > 0.0):
        stage_k, stage_kappa, stage_end = _ring_stage_table(h, k, w1, zeta)
        ok = k > 1 and RING_WINDOW > 0.0 and 0.0 < zeta < 1.0
        return stage_k, stage_kappa, stage_end, (zeta * w1 if ok else 0.0)
    stage_k = np.ones(2, dtype=np.int64)
    stage_kappa = np.ones(2)
    stage_end = np.zeros(2)
    stage_k[0] = k
    stage_k[1] = min(k, _settle_second_k(k, lam_f, lam_s))
    stage_end[0] = SETTLE_WHIP_TIMES * lam_s / lam_f
    stage_end[1] = max(SETTLE_RELAX_TIMES, stage_end[0])
    return stage_k, stage_kappa, stage_end, lam_s


@njit(cache=True, error_model=ERROR_MODEL)
def _hermite(x0, u0, x1, u1, H, s):
    """Return (x, ẋ) at the fraction s of a step of H [s] from (x0, ẋ0 = u0) to (x1, ẋ1 = u1): cubic
    Hermite interpolation (units of x, and of x per second)."""
    h00 = (1.0 + 2.0 * s) * (1.0 - s) * (1.0 - s)
    h10 = s * (1.0 - s) * (1.0 - s)
    h01 = s * s * (3.0 - 2.0 * s)
    h11 = s * s * (s - 1.0)
    x = h00 * x0 + h10 * H * u0 + h01 * x1 + h11 * H * u1
    d00 = 6.0 * s * (s - 1.0)
    d10 = (1.0 - s) * (1.0 - 3.0 * s)
    d11 = s * (3.0 * s - 2.0)
    u = (d00 * (x0 - x1)) / H + d10 * u0 + d11 * u1
    return x, u


@njit(cache=True, error_model=ERROR_MODEL)
def _ring_position(rb, h, g_now, tau):
    """Return the body position (x, y) [m] at time tau [s] from the ring buffer rb of whole-step
    samples (x, y, ẋ, ẏ at t = g·h in row g % len(rb), the newest g = g_now): cubic Hermite
    interpolation between the two whole steps around tau."""
    L = rb.shape[0]
    g0 = int(math.floor(tau / h))
    if g0 > g_now - 1:
        g0 = g_now - 1
    if g0 < g_now - L + 1:
        g0 = g_now - L + 1
    s = tau / h - g0
    a = rb[g0 % L]
    b = rb[(g0 + 1) % L]
    x, _u = _hermite(a[0], a[2], b[0], b[2], h, s)
    y, _w = _hermite(a[1], a[3], b[1], b[3], h, s)
    return x, y


@njit(cache=True, error_model=ERROR_MODEL)
def periodic_tail(rb, h, g_now, base, period, dx, dy, cx, cy, r, tau):
    """Return the position (x, y) [m] at a time tau >= base [s] of a motion that repeats the period
    [base, base + period] [s] (held in the ring buffer rb, see _ring_position), shifted by (dx, dy) [m]
    per period, plus what is left of an exponentially decaying transient: one that shrinks by r per
    period and would add (cx, cy) [m] to the displacement of every period once gone (cx, cy = D∞ − D).
    With tau = base + (m + s)·period, 0 <= s < 1, that is (cx, cy)·(m − r^s (1 − r^m) / (1 − r))."""
    u = (tau - base) / period
    m = math.floor(u)
    s = u - m
    x, y = _ring_position(rb, h, g_now, tau - m * period)
    extra = m - r ** s * (1.0 - r ** m) / (1.0 - r)
    return x + m * dx + extra * cx, y + m * dy + extra * cy


@njit(cache=True, error_model=ERROR_MODEL)
def run(p, h, n_steps, record_every, rec_q, rec_v, q0, ring_k=0, periodic_tol=0.0, coarse_m=0):
    """Integrate one design (kernel row p) for n_steps of h [s] from rest at configuration q0.

    Returns (X, Y) [m] at n_steps/2 and at n_steps, a diverged flag, and the time [s] integrated
    (n_steps·h, or less where the periodic steady state ended the run early, see periodic_tol). When record_every > 0,
    rows of rec_q / rec_v (q [SI], q̇ [SI]) are filled every record_every steps, starting at t = 0.
    Steps are BDF3 on smooth stretches (BDF2 while the history is short). A step that contains a
    pulse edge or a stop impact is split there (the exact impulse map at an impact); after the event
    the history restarts: an implicit-Euler sub-step of EVENT_STEP_FRACTION·h, then variable-step
    BDF2 sub-steps growing by EVENT_STEP_GROWTH back to whole steps. For a fin whose first mode rings
    (ζ1 < 1), the RING_WINDOW decay times after each event are taken in ring_k equal sub-steps per
    whole step (ring_k = 0: ceil(h ω_d / RING_STEP_RAD), see ring_substeps; pass the default's ring_k
    with a halved h to halve every step); for an overdamped one (ζ1 >= 1) ring_k > 1 cuts the settle
    windows' first stage (ring_k = 0: _settle_substeps for a run of n_steps·h, none for most drives).
    periodic_tol > 0 (PERIODIC_TOL): once the run is periodic (the body's displacement over a whole
    drive period, measured every half period, changed by at most periodic_tol of itself twice in a
    row), the positions returned for n_steps/2 and n_steps are those of the last period repeated
    (periodic_tail), and the run stops there (one that records rows goes on to fill them).
    coarse_m: where the root moves slowly (actuator.calm: held at a stop, or at rest, or swinging
    gently under its centering spring) and no event or window is near, one step may span up to
    coarse_m whole steps h (coarse steps; 0: the default, COARSE_DT_S // h; 1: none), as many as the
    root's slowness allows, growing by at most 2 per step, at most COARSE_AGE of the time since the last
    event (_coarse_age_steps) and never across a pulse edge or n_steps/2;
    the whole steps they span are filled in (ring buffer, recorded rows) by cubic Hermite interpolation.
    """
    nseg = int(p[I_NSEG])
    n = nseg + 3
    q = q0.copy()
    v = np.zeros(n)
    qp = np.zeros(n)
    vp = np.zeros(n)
    qpp = np.zeros(n)
    vpp = np.zeros(n)
    qt = np.zeros(n)
    vt = np.zeros(n)
    qh = np.zeros(n)
    vh = np.zeros(n)
    F = np.zeros(n)
    K = np.zeros(n)
    C = np.zeros(n)
    rhs = np.zeros(n)
    P = np.zeros((nseg + 1, 2))
    VP = np.zeros((nseg + 1, 2))
    AB = np.zeros((nseg + 1, 2))
    chi = np.zeros((nseg, 3))
    chid = np.zeros(nseg)
    mvh = np.zeros(n)
    dj = np.zeros(n)
    W = np.zeros((nseg + 1, 4))
    U = np.zeros(nseg)
    # a step's factor (chain.step_system, kept for its corrector passes): per joint, and the body's 3 × 3
    Hf = np.zeros((nseg, 6))
    Bf = np.zeros((4, 3))
    th = q[3]
    om = 0.0
    pinned = np.int64(0)  # (int64 from the start: a literal 0 would compile the actuator kernels twice)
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
    # history: (qp, vp) at h_hist before (q, v), (qpp, vpp) one whole step before that; n_whole counts
    # the whole steps of length h since the last event or sub-step (all on one smooth stretch)
    have_history = False
    h_hist = h
    n_whole = 0
    n_ring = 0  # equal ringing-window sub-steps in a row
    # a ringing fin (underdamped first mode): after every event, sub-steps of RING_STEP_RAD / ω_d for
    # RING_WINDOW decay times 1/(ζ1 ω1), while the ringing the event excited lasts
    # (an overdamped fin: settle windows instead, sub-steps that follow its whip and then its creep, where cheap)
    w1, zeta = _first_mode(p)
    k = ring_k if ring_k > 0 else _window_substeps(p, h, w1, zeta, n_steps * h)
    h_ring = np.inf
    ring_time = 0.0
    ring_rate = 0.0
    Cw = C.copy()
    stage_k, stage_kappa, stage_end, rate = _window_table(p, h, k, w1, zeta)
    n_stages = len(stage_k)
    if rate > 0.0:
        # a whole number of equal sub-steps per whole step: they land on its grid and BDF3 runs on
        ring_rate = rate
        ring_time = stage_end[n_stages - 1] / ring_rate
        h_ring = h / k
        for i in range(n):
            Cw[i] = stage_kappa[0] * C[i]
    h_ring0 = h_ring
    ringing = 0.0 < zeta < 1.0 and ring_rate > 0.0  # (a ringing window, not a settle window)
    stage = 0
    t_event = 0.0
    floor = EVENT_STEP_FRACTION * min(h, h_ring)
    ring_until = ring_time
    cap = floor  # largest next sub-step [s]: small after an event (the pulse starts at t = 0), growing to h
    # periodic steady state: whole-step samples of the last period in a ring buffer, the body position
    # at every half period (xb, yb), and the early end once a period repeats (see PERIODIC_TOL)
    period = 1.0 / p[I_FREQ] if p[I_FREQ] > 0.0 else np.inf
    per_step = period / h  # whole steps per period (a float: far outside Table 1 it is huge)
    periodic = periodic_tol > 0.0 and PERIODIC_MIN_STEPS <= per_step <= PERIODIC_MAX_BUFFER - 4
    n_buf = int(math.ceil(per_step)) + 4 if periodic else 1
    rb = np.zeros((n_buf, 4))
    n_half = int(2.0 * n_steps * h / period) + 3 if periodic else 1
    xb = np.zeros(n_half)
    yb = np.zeros(n_half)
    rb[0, 0] = q[0]
    rb[0, 1] = q[1]
    xb[0] = q[0]
    yb[0] = q[1]
    jb = 0  # half periods passed
    xe = 0.0
    ye = 0.0
    ended = False
    t_end = 0.0
    m_max = coarse_m if coarse_m > 0 else _coarse_steps(h)
    # a ringing fin's coarse steps span at most COARSE_RING_RAD of its ringing for RING_WINDOW decay times
    # after each event
    m_ring = _coarse_ring_steps(w1, zeta, m_max)
    ring_full = RING_WINDOW / (zeta * w1) if (RING_WINDOW > 0.0 and 0.0 < zeta < 1.0 and w1 > 0.0) else 0.0
    q_a = np.zeros(n)  # the state at the start of a coarse step (for the whole steps it spans)
    v_a = np.zeros(n)
    # systems formed (one per step and corrector pass, one per impact; of F alone and a solve with the step's
    # factor in a corrector pass): the run's cost
    work = 0
    step = 0
    while step < n_steps:
        t = step * h
        if t < ring_until and stage < n_stages - 1 and (t - t_event) * ring_rate >= stage_end[stage] - 1e-12:
            # the next stage of a window: the ringing (or the whip) has decayed, the sub-steps grow
            # (variable-step BDF2 across the change, then BDF3 again)
            while stage < n_stages - 1 and (t - t_event) * ring_rate >= stage_end[stage] - 1e-12:
                stage += 1
            if stage_k[stage] > 1:
                h_new = h / stage_k[stage]
                if h_new != h_ring:  # (a stage κ refused keeps the sub-step: BDF3 goes on, no restart)
                    if cap == h_ring and h_new <= MAX_STEP_RATIO * h_ring:
                        cap = h_new  # (a longer jump, a settle window's: the sub-steps grow to it by EVENT_STEP_GROWTH)
                    h_ring = h_new
                    n_ring = 0
                for i in range(n):
                    Cw[i] = stage_kappa[stage] * C[i]
            else:
                ring_until = t  # the window is over: whole steps
        # a coarse step of m whole steps where the root moves slowly (see coarse_m)
        m = 1
        if m_max > 1 and cap >= h and have_history and t >= ring_until:
            mm = min(m_max, max(1, int(2.0 * h_hist / h + 1e-9)), n_steps - step)
            if step < half and half - step < mm:
                mm = half - step
            m_age = _coarse_age_steps(t - t_event, m_max)
            if m_age < mm:
                mm = m_age
            if t - t_event < ring_full and m_ring < mm:
                mm = m_ring
            if mm > 1:  # (the actuator's state only where the bounds above leave room for a coarse step)
                slow, t_change = calm(p, th, om, pinned, t)
                if slow < mm:
                    mm = int(slow)
                cells = (t_change - t) / h
                if cells < mm:
                    mm = int(cells + 1e-9)
            m = max(mm, 1)
        H = m * h
        if m > 1:
            for i in range(n):
                q_a[i] = q[i]
                v_a[i] = v[i]
        t_end = (step + m) * h
        ok = True
        first = True
        for _sub in range(256):
            # the next sub-step: the rest of the step, or at most `cap` without leaving a sliver behind
            t_target = t_end
            r = t_end - t
            c = max(cap, H) if (first and m > 1) else cap
            if r > LANDING_STRETCH * c:
                t_target = t + (0.5 * r if r <= 2.0 * c else c)
            t_hit, th_a, om_a, om_post, pin_a, hit = advance(p, th, om, pinned, t, t_target, SPLIT_AT_EDGES)
            dt = t_hit - t
            if dt > 0.0:
                whole = first and hit == 0 and t_target == t_end
                ring_step = not whole and h_ring < h and abs(dt - h_ring) <= 1e-9 * h_ring
                corr = STEP_CORRECTIONS
                bdf3_whole = whole and have_history and h_hist == H and n_whole >= 2
                bdf3_ring = ring_step and have_history and n_ring >= 2
                if (bdf3_whole or bdf3_ring) and MAX_ORDER >= 3:
                    # BDF3: γ = 6h/11, q̂ = (18q_n − 9q_{n−1} + 2q_{n−2})/11, cubic extrapolation (whole
                    # steps, or the equal sub-steps of a ringing window)
                    gam = 6.0 * (H if whole else dt) / 11.0
                    corr = BDF3_CORRECTIONS
                    for i in range(n):
                        qt[i] = 3.0 * (q[i] - qp[i]) + qpp[i]
                        vt[i] = 3.0 * (v[i] - vp[i]) + vpp[i]
                        qh[i] = (18.0 * q[i] - 9.0 * qp[i] + 2.0 * qpp[i]) / 11.0
                        vh[i] = (18.0 * v[i] - 9.0 * vp[i] + 2.0 * vpp[i]) / 11.0
                elif whole and have_history and h_hist == H:
                    # BDF2: γ = 2h/3, q̂ = (4q_n − q_{n−1})/3, linear extrapolation
                    gam = 2.0 * H / 3.0
                    for i in range(n):
                        qt[i] = 2.0 * q[i] - qp[i]
                        vt[i] = 2.0 * v[i] - vp[i]
                        qh[i] = (4.0 * q[i] - qp[i]) / 3.0
                        vh[i] = (4.0 * v[i] - vp[i]) / 3.0
                elif have_history and dt <= MAX_STEP_RATIO * h_hist:
                    # variable-step BDF2 with ratio w = dt / h_hist: sub-steps before an event and after one
                    hs = H if whole else dt
                    if not whole and ringing and t < ring_until:
                        corr = WINDOW_CORRECTIONS
                    w = hs / h_hist
                    c1 = (1.0 + w) * (1.0 + w) / (1.0 + 2.0 * w)
                    c2 = w * w / (1.0 + 2.0 * w)
                    gam = hs * (1.0 + w) / (1.0 + 2.0 * w)
                    for i in range(n):
                        qt[i] = q[i] + w * (q[i] - qp[i])
                        vt[i] = v[i] + w * (v[i] - vp[i])
                        qh[i] = c1 * q[i] - c2 * qp[i]
                        vh[i] = c1 * v[i] - c2 * vp[i]
                else:
                    # implicit Euler: the first sub-step after an event (no smooth history)
                    gam = dt
                    corr = WINDOW_CORRECTIONS if (ringing and t < ring_until) else SPLIT_CORRECTIONS
                    for i in range(n):
                        qt[i] = q[i]
                        vt[i] = v[i]
                        qh[i] = q[i]
                        vh[i] = v[i]
                for i in range(n):
                    qpp[i] = qp[i]
                    vpp[i] = vp[i]
                    qp[i] = q[i]
                    vp[i] = v[i]
                work += 1 + corr
                ok = _implicit_step(p, qt, vt, qh, vh, gam, th_a, om_a, q, v, Hf, Bf, F, K, Cw if bdf3_ring else C,
                                    rhs, P, VP, AB, chi, chid, corr, mvh, dj, W, U) and ok
                if whole:
                    n_whole = n_whole + 1 if (have_history and h_hist == H) else 1
                else:
                    n_whole = 0
                n_ring = n_ring + 1 if ring_step else 0
                h_hist = H if whole else dt
                have_history = True
                if cap < h:
                    cap = max(floor, EVENT_STEP_GROWTH * dt)
                    if t_hit < ring_until - 1e-15:
                        if 2.0 * dt >= h_ring:
                            cap = h_ring  # the ringing window: equal sub-steps
                    elif 2.0 * dt >= h:
                        cap = 2.0 * h  # refinement over: whole steps again (step ratio <= 2)
            th = th_a
            om = om_a
            pinned = pin_a
            t = t_hit
            first = False
            if hit == 0:
                if t_hit >= t_end:
                    break
                continue
            # an event: θ0'' jumps at a pulse edge (or the magnet is released from the stop), θ0' at an
            # impact; the history restarts and the sub-steps start small again
            have_history = False
            n_whole = 0
            n_ring = 0
            cap = floor
            ring_until = t + ring_time
            t_event = t
            if m > 1:
                # an event inside a coarse step (an impact: a coarse step never spans a pulse edge): the
                # step ends with the whole step the event falls in, in sub-steps as after any event
                g_ev = max(step + 1, int(math.ceil(t / h - 1e-9)))
                if g_ev < step + m:
                    m = g_ev - step
                    H = m * h
                    t_end = (step + m) * h
            if stage != 0:
                stage = 0
                h_ring = h_ring0
                for i in range(n):
                    Cw[i] = stage_kappa[0] * C[i]
            if hit == 2:
                continue
            work += 1
            ok = _impact(p, q, v, om_post - om, F, rhs, P, VP, AB, chi, chid, Hf, Bf, dj, U, W, mvh) and ok
            om = om_post
            v[3] = om
        # (a step the sub-step loop did not finish would skip time: flagged, never a number)
        bad = not ok or t < t_end - 1e-9 * h
        for i in range(n):
            if not (math.isfinite(q[i]) and math.isfinite(v[i])):
                bad = True
        if bad or v[0] * v[0] + v[1] * v[1] > DIVERGED_SPEED_M_S ** 2 or abs(v[2]) > DIVERGED_RATE_RAD_S:
            diverged = True
            break
        g = step + m
        if g == half and not ended:
            xh = q[0]
            yh = q[1]
        if record_every > 0:
            for gi in range(step + 1, g + 1):
                if gi % record_every == 0 and nrec < rec_q.shape[0]:
                    for i in range(n):
                        if gi == g:
                            rec_q[nrec, i] = q[i]
                            rec_v[nrec, i] = v[i]
                        else:
                            rec_q[nrec, i], rec_v[nrec, i] = _hermite(q_a[i], v_a[i], q[i], v[i], H, (gi - step) / m)
                    nrec += 1
        if periodic:
            for gi in range(step + 1, g):  # the whole steps inside a coarse step
                r = gi % n_buf
                s_gi = (gi - step) / m
                rb[r, 0], rb[r, 2] = _hermite(q_a[0], v_a[0], q[0], v[0], H, s_gi)
                rb[r, 1], rb[r, 3] = _hermite(q_a[1], v_a[1], q[1], v[1], H, s_gi)
            r = g % n_buf
            rb[r, 0] = q[0]
            rb[r, 1] = q[1]
            rb[r, 2] = v[0]
            rb[r, 3] = v[1]
            while jb + 1 < n_half and 0.5 * (jb + 1) * period <= t_end:
                jb += 1
                xb[jb], yb[jb] = _ring_position(rb, h, g, 0.5 * jb * period)
                if jb < max(PERIODIC_MIN_HALVES, 6):  # (the changes below reach back 6 half periods)
                    continue
                # displacements D0, D1, D2 over the whole periods ending at the last three half periods
                dx0 = xb[jb] - xb[jb - 2]
                dy0 = yb[jb] - yb[jb - 2]
                dx1 = xb[jb - 1] - xb[jb - 3]
                dy1 = yb[jb - 1] - yb[jb - 3]
                dx2 = xb[jb - 2] - xb[jb - 4]
                dy2 = yb[jb - 2] - yb[jb - 4]
                lim = periodic_tol * math.sqrt(dx0 * dx0 + dy0 * dy0)
                if (lim > 0.0 and math.sqrt((dx0 - dx1) ** 2 + (dy0 - dy1) ** 2) <= lim
                        and math.sqrt((dx1 - dx2) ** 2 + (dy1 - dy2) ** 2) <= lim):
                    # what is left of the transient: D0 − D2 decays by r per period (the period
                    # before, D2 − D4), so the displacement per period tends to D∞ = D0 + (D0 − D2) r/(1 − r)
                    ex = dx0 - dx2
                    ey = dy0 - dy2
                    fx = dx2 - (xb[jb - 4] - xb[jb - 6])
                    fy = dy2 - (yb[jb - 4] - yb[jb - 6])
                    ff = fx * fx + fy * fy
                    # the ratio only from a change above what the test itself lets through (below it,
                    # the transient is gone and the ratio of two noise-level changes means nothing)
                    big = ff > (2.0 * lim) ** 2
                    rr = (ex * fx + ey * fy) / ff if big else 0.0
                    rr = min(max(rr, 0.0), PERIODIC_MAX_RATIO) if PERIODIC_EXTRAPOLATE else 0.0
                    cx = ex * rr / (1.0 - rr)
                    cy = ey * rr / (1.0 - rr)
                    base = 0.5 * jb * period - period
                    if g < half:
                        xh, yh = periodic_tail(rb, h, g, base, period, dx0, dy0, cx, cy, rr, half * h)
                    xe, ye = periodic_tail(rb, h, g, base, period, dx0, dy0, cx, cy, rr, n_steps * h)
                    ended = True
                    periodic = False
                    break
            if ended and record_every == 0:
                break  # (a recording run goes on to n_steps for its rows; its speed is the same)
        step = g
    t_run = t_end if (ended or diverged) else n_steps * h
    if not ended:
        xe = q[0]
        ye = q[1]
    return xh, yh, xe, ye, diverged, t_run, work


def stroke_time_s(prows) -> np.ndarray:
    """Return the time [s] the actuator needs for a stop-to-stop stroke from rest under full torque,
    sqrt(2 · 2θ_max · I_eff / τ_max), per kernel row (centering spring and damping neglected)."""
    prows = np.atleast_2d(prows)
    return np.sqrt(4.0 * prows[:, I_THMAX] * prows[:, I_IEFF] / prows[:, I_TAU])


def fin_first_mode(prows) -> tuple[np.ndarray, np.ndarray]:
    """Return (ω1 [rad/s], ζ1 [-]) per kernel row: the fin's first clamped bending mode
    (parameters.clamped_first_mode_rad_s with the row's own added and structural mass per unit length,
    so the densities of whatever ModelParameters built the row) and its damping ratio
    ζ1 = c_j ω1 / (2 k_j), the inverse of the joint-damper mapping of derived_parameters."""
    prows = np.atleast_2d(prows)
    w1 = clamped_first_mode_rad_s(prows[:, I_LEN], prows[:, I_KS], prows[:, I_MADD] + prows[:, I_MSTRUCT])
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.where(prows[:, I_KJ] > 0, 0.5 * prows[:, I_CJ] * w1 / prows[:, I_KJ], np.inf)
    return w1, zeta


def default_step_s(prows) -> np.ndarray:
    """Return the default (whole) step [s] per kernel row: min(DEFAULT_DT_S, stroke time /
    STEPS_PER_STROKE), clipped to MIN_DT_S (docs/model.md, section 8). A ringing fin's first mode is
    resolved inside `run`, in sub-steps of RING_STEP_RAD / ω_d after each event (ring_step_s)."""
    h = np.minimum(DEFAULT_DT_S, stroke_time_s(prows) / STEPS_PER_STROKE)
    return np.maximum(h, MIN_DT_S)


def ring_substeps(prows, h, duration_s: float = 10.0) -> np.ndarray:
    """Return per kernel row the equal sub-steps per whole step h [s] (scalar or per row) that a
    ringing window takes, ceil(h ω_d / RING_STEP_RAD) with ω_d = ω1 √(1 − ζ1²) (fin_first_mode),
    1 (no windows) for one whose ringing h already resolves; for an overdamped fin the first stage of its
    settle windows in a run of duration_s [s] (_settle_substeps; 1: none)."""
    prows = np.ascontiguousarray(np.atleast_2d(prows), dtype=float)
    w1, zeta = fin_first_mode(prows)
    h = np.broadcast_to(np.asarray(h, dtype=float), w1.shape)
    return np.array([_window_substeps(p, float(a), float(b), float(c), float(duration_s))
                     for p, a, b, c in zip(prows, h, w1, zeta)], dtype=np.int64)


def coarse_steps(h) -> np.ndarray:
    """Return the default coarse_m of run for whole steps h [s] (scalar or per row): how many whole
    steps one coarse step may span, COARSE_DT_S // h (at least 1). Pass it with a halved h to halve
    the coarse steps too."""
    h = np.asarray(h, dtype=float)
    return np.array([_coarse_steps(float(x)) for x in h.ravel()], dtype=np.int64).reshape(h.shape)


def ring_stages(prow, h=None) -> list[tuple[int, float, float]]:
    """Return the stages of kernel row prow's ringing windows at whole step h [s] (default
    default_step_s): per stage (sub-steps per whole step, κ [-], end [decay times after the event]);
    one stage of 1 sub-step where the fin does not ring (no windows)."""
    prow = np.atleast_2d(prow)
    h = float(default_step_s(prow)[0] if h is None else h)
    k = int(ring_substeps(prow, h)[0])
    w1, zeta = fin_first_mode(prow)
    ks, kappa, ends, _rate = _window_table(np.ascontiguousarray(prow[0], dtype=float), h, k, float(w1[0]),
                                           float(zeta[0]))
    return [(int(a), float(b), float(c)) for a, b, c in zip(ks, kappa, ends)]


def ring_step_s(prows) -> np.ndarray:
    """Return the first sub-step [s] of the windows (ringing, or settle for an overdamped fin) per kernel
    row at the default step of a 10-s run (default_step_s / ring_substeps); inf where there are none."""
    h = default_step_s(prows)
    k = ring_substeps(prows, h)
    return np.where(k > 1, h / k, np.inf)


def default_steps(prows, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Return per-row (n_steps, step [s]) of the default fast path (default_step_s, shortened so that
    a whole number of steps fills duration_s)."""
    pairs = [n_steps_for(duration_s, float(x)) for x in default_step_s(prows)]
    return np.array([p[0] for p in pairs], dtype=np.int64), np.array([p[1] for p in pairs])


def refined_steps(prows, duration_s: float, divide: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return per row (step h [s], n_steps, ring_k, coarse_m) of the default fast path with every step
    divided by `divide`: the whole steps, the ringing windows' sub-steps and the coarse steps alike
    (the step studies; divide=1 is the default path). Pass them as speeds_serial(prows, h, n_steps,
    ring_k, coarse_m=coarse_m)."""
    n, h = default_steps(prows, duration_s)
    return h / divide, n * divide, ring_substeps(prows, h, duration_s), coarse_steps(h)


def n_steps_for(duration_s: float, dt_s: float) -> tuple[int, float]:
    """Return (even number of steps, at least 2, step [s]) that divide duration_s exactly, step <= dt_s."""
    n = max(1, int(math.ceil(duration_s / dt_s - 1e-9)))
    n += n % 2
    return n, duration_s / n


@njit(cache=True, error_model=ERROR_MODEL)
def _speed_one(p, h, n_steps, ring_k, periodic_tol, coarse_m):
    dummy = np.zeros((1, 1))
    # record_every as int64, not the literal 0: a literal would make numba compile `run` a second time
    # (Literal[int](0) is its own type), next to the one `simulate` calls from Python (about 4 s cold)
    xh, yh, xe, ye, div, t_run, work = run(p, h, n_steps, np.int64(0), dummy, dummy, np.zeros(int(p[I_NSEG]) + 3),
                                     ring_k, periodic_tol, coarse_m)
    t_half = 0.5 * n_steps * h
    if div:
        return np.nan, True, t_run, work
    return math.sqrt((xe - xh) ** 2 + (ye - yh) ** 2) / t_half, False, t_run, work


@njit(cache=True, parallel=True, error_model=ERROR_MODEL)
def _speeds_parallel(prows, h, n_steps, ring_k, periodic_tol, coarse_m):
    n = prows.shape[0]
    speed = np.empty(n)
    div = np.zeros(n, dtype=np.bool_)
    t_run = np.empty(n)
    work = np.zeros(n, dtype=np.int64)
    for i in prange(n):
        speed[i], div[i], t_run[i], work[i] = _speed_one(prows[i], h[i], n_steps[i], ring_k[i], periodic_tol,
                                                         coarse_m[i])
    return speed, div, t_run, work


def _speeds_serial(prows, h, n_steps, ring_k, periodic_tol, coarse_m):
    """The rows one after the other on this thread, each through `run` itself: the entry `simulate`
    compiles, so a first batch after a first `simulate` (a tank model's interval) compiles nothing
    more (a compiled loop over the rows took another 3-5 s of compilation); the call costs ~10 µs a row."""
    n = prows.shape[0]
    speed = np.empty(n)
    div = np.zeros(n, dtype=np.bool_)
    t_run = np.empty(n)
    work = np.zeros(n, dtype=np.int64)
    dummy = np.zeros((1, 1))
    for i in range(n):
        p = prows[i]
        hi, ni = float(h[i]), int(n_steps[i])
        xh, yh, xe, ye, d, t_run[i], work[i] = run(p, hi, ni, 0, dummy, dummy, np.zeros(int(p[I_NSEG]) + 3),
                                                   int(ring_k[i]), periodic_tol, int(coarse_m[i]))
        div[i] = d
        speed[i] = np.nan if d else math.sqrt((xe - xh) ** 2 + (ye - yh) ** 2) / (0.5 * ni * hi)
    return speed, div, t_run, work


def _per_row(prows, h, n_steps, ring_k=None, periodic_tol=None, coarse_m=None):
    n = len(prows)
    h = np.broadcast_to(np.asarray(h, dtype=float), (n,)).copy()
    n_steps = np.broadcast_to(np.asarray(n_steps, dtype=np.int64), (n,)).copy()
    ring_k = np.broadcast_to(np.asarray(0 if ring_k is None else ring_k, dtype=np.int64), (n,)).copy()
    tol = PERIODIC_TOL if periodic_tol is None else float(periodic_tol)
    coarse_m = np.broadcast_to(np.asarray(0 if coarse_m is None else coarse_m, dtype=np.int64), (n,)).copy()
    return np.ascontiguousarray(prows, dtype=float), h, n_steps, ring_k, tol, coarse_m


def _out(speed, div, t_run, work, with_time, with_work):
    return (speed, div) + ((t_run,) if with_time else ()) + ((work,) if with_work else ())


def speeds_parallel(prows, h, n_steps, ring_k=None, periodic_tol=None, with_time=False, coarse_m=None,
                    with_work=False):
    """Return speeds [m/s] (NaN where diverged) and diverged flags for every kernel row, on all numba
    threads; h [s], n_steps, ring_k and coarse_m (see run; default from h) are scalars or one per row;
    periodic_tol (see run) defaults to PERIODIC_TOL, 0 integrates every step. with_time=True adds the
    simulated time [s] each run integrated (less than n_steps·h where it ended periodic), with_work=True
    (after it) the systems each run formed (steps, corrector passes and impacts: its cost in units of about
    1 µs, free of the machine's load)."""
    speed, div, t_run, work = _speeds_parallel(*_per_row(prows, h, n_steps, ring_k, periodic_tol, coarse_m))
    return _out(speed, div, t_run, work, with_time, with_work)


def speeds_serial(prows, h, n_steps, ring_k=None, periodic_tol=None, with_time=False, coarse_m=None,
                  with_work=False):
    """Return speeds [m/s] (NaN where diverged) and diverged flags for every kernel row, one thread;
    h [s], n_steps, ring_k, periodic_tol, with_time, coarse_m and with_work as for speeds_parallel."""
    speed, div, t_run, work = _speeds_serial(*_per_row(prows, h, n_steps, ring_k, periodic_tol, coarse_m))
    return _out(speed, div, t_run, work, with_time, with_work)
