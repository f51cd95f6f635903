"""The actuator: what prescribes the fin's root angle θ0(t). The kernels reach it through one
interface chosen by the ACTUATOR code in the parameter row (parameters.ACTUATOR_CODES):

    advance(p, θ, θ', pinned, t0, t1, stop_at_edges) -> (t, θ, θ'_before, θ'_after, pinned, hit)
        exact motion from t0 towards t1, stopping at the first event (hit 1: θ' jumps from before
        to after, e.g. a stop impact; hit 2: θ'' jumps, a pulse edge; hit 0: t1 reached)
    phase_start(p, t0, t1, θ, θ', pinned) -> phase     (the event-free stretch [t0, t1])
    phase_motion(p, phase, t) -> (θ, θ', θ'')          (closed form inside it; the reference's θ0(t))
    calm(p, θ, θ', pinned, t) -> (r, t_change)        (how slowly the root moves now: fast.run's coarse steps)
    electrical_power_w(pwr, params) -> W

A new variant adds its three kernels here, a branch in each dispatcher, a name in ACTUATOR_CODES
and its tests; fast.py and reference.py do not change.

Variant "coil" (code 0), the paper's electromagnetic actuator:

Drive (paper section 2.1, fig. 5): the coil sees +3.3 V, 0 or -3.3 V. With period T = 1/f and
a = PWR * T / 2:
    s(t) = +1  for 0   <= (t mod T) < a
    s(t) = -1  for T/2 <= (t mod T) < T/2 + a
    s(t) =  0  otherwise,
so the coil is energised a fraction PWR of the time (5 Hz, PWR 0.4: 40 ms pulses). Torque on the
magnet is tau_max * s(t); average electrical power is P_max * PWR (paper eq. 5).

The scalar kernels are numba-compiled so that the fast path and the reference share them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .models import DEFAULT_PARAMETERS
from .parameters import (
    I_ACTUATOR,
    I_CA,
    I_CLAMP_ACT,
    I_FREQ,
    I_IEFF,
    I_KC,
    I_PWR,
    I_SIGN,
    I_TAU,
    I_THMAX,
)

#: Codes of the variants (values of parameters.ACTUATOR_CODES)
COIL = 0
SINE = 1


@njit(cache=True)
def pulse(t, frequency_hz, pwr):
    """Return the drive sign s(t) in {-1, 0, +1} at time t [s] for frequency [Hz] and PWR [-]."""
    period = 1.0 / frequency_hz
    phase = t - math.floor(t * frequency_hz) * period
    active = pwr * 0.5 * period
    if phase < active:
        return 1.0
    if 0.5 * period <= phase < 0.5 * period + active:
        return -1.0
    return 0.0


@njit(cache=True)
def pulse_integral(t, frequency_hz, pwr):
    """Return ∫_0^t s(τ) dτ [s]: the drive sign integrated from 0 to t [s] (zero over every whole period)."""
    period = 1.0 / frequency_hz
    phase = t - math.floor(t * frequency_hz) * period
    active = pwr * 0.5 * period
    rise = min(phase, active)
    fall = min(max(phase - 0.5 * period, 0.0), active)
    return rise - fall


@njit(cache=True)
def pulse_mean(t0, t1, frequency_hz, pwr):
    """Return the mean of s(t) over [t0, t1] [s] (exact; used by the fixed-step fast path)."""
    return (pulse_integral(t1, frequency_hz, pwr) - pulse_integral(t0, frequency_hz, pwr)) / (t1 - t0)


def pulse_edges(frequency_hz: float, pwr: float, duration_s: float) -> np.ndarray:
    """Return the sorted times [s] in (0, duration) where s(t) switches (the reference restarts there)."""
    period = 1.0 / frequency_hz
    active = pwr * 0.5 * period
    n = int(math.ceil(duration_s * frequency_hz)) + 1
    starts = np.arange(n) * period
    edges = np.concatenate([starts, starts + active, starts + 0.5 * period, starts + 0.5 * period + active])
    edges = np.unique(np.round(edges, 15))
    return edges[(edges > 0.0) & (edges < duration_s)]


def duty_fraction(pwr):
    """Return the fraction of time the coil is energised [-]; equal to PWR by construction of s(t)."""
    return np.clip(np.asarray(pwr, dtype=float), 0.0, 1.0)


def torque_nm(s, params=DEFAULT_PARAMETERS):
    """Return the actuator torque [N·m] on the magnet for drive sign(s) s (tau_max * s)."""
    return params.max_torque_nm * np.asarray(s, dtype=float)


def electrical_power_w(pwr, params=DEFAULT_PARAMETERS):
    """Return the average electrical power [W] = P_max * PWR (paper eq. 5) for PWR [-] (float in,
    float out; array in, array out). The coil is energised a fraction PWR of the time; the sine
    variant is rated by the same law (its P_max is the drive's power at full stroke)."""
    value = params.max_power_w * np.asarray(pwr, dtype=float)
    return float(value) if value.ndim == 0 else value


# ---------------------------------------------------------------------------------------------
# Actuator dynamics (coupling A, docs/model.md): one rotational degree of freedom
#     I_eff θ0'' = tau_max s(t) - k_c θ0 - c_a θ0'
# with a hard, inelastic stop at ±θ_max: on reaching it the magnet stops (θ0' = 0) and stays
# pinned while the net torque pushes outward; it is released at the pulse edge where the net
# torque turns inward. Between pulse edges and stop events the equation is linear with constant
# coefficients, so it is propagated in closed form (no time-step error).
# ---------------------------------------------------------------------------------------------


#: Longest interval [s] over which the actuator is propagated in one piece when looking for stop contacts
MAX_CHUNK_S = 1.0e-3


@njit(cache=True)
def free_response(x0, v0, t, a, w02):
    """Return (x, v) at time t [s] of x'' + 2a x' + w02 x = 0 from (x0, v0) [rad, rad/s]."""
    disc = a * a - w02
    if abs(disc) < 1e-12 * max(w02, 1e-30) or (abs(disc) * t * t < 1e-14):
        # critically damped limit: sin(wt)/w -> t (series to second order)
        sn = t * (1.0 + disc * t * t / 6.0)
        cs = 1.0 + disc * t * t / 2.0
    elif disc < 0.0:
        wd = math.sqrt(-disc)
        sn = math.sin(wd * t) / wd
        cs = math.cos(wd * t)
    else:
        # overdamped: e^{-at} cosh(bt) and e^{-at} sinh(bt) as differences of decaying exponentials
        # (cosh alone overflows over a long phase, e.g. a magnet returning from the stop for seconds)
        b = math.sqrt(disc)
        slow = 0.5 * math.exp(-w02 / (a + b) * t)  # b - a, without cancellation when a >> ω0
        quick = 0.5 * math.exp(-(a + b) * t)
        cs = slow + quick
        sn = (slow - quick) / b
        x = x0 * cs + (v0 + a * x0) * sn
        v = v0 * cs - (w02 * x0 + a * v0) * sn
        return x, v
    ex = math.exp(-a * t)
    x = ex * (x0 * cs + (v0 + a * x0) * sn)
    v = ex * (v0 * cs - (w02 * x0 + a * v0) * sn)
    return x, v


@njit(cache=True)
def next_pulse_edge(t, frequency_hz, pwr):
    """Return the first time > t [s] at which s(t) switches (pwr in (0, 1])."""
    period = 1.0 / frequency_hz
    k = math.floor(t * frequency_hz)
    base = k * period
    active = pwr * 0.5 * period
    cands = (base + active, base + 0.5 * period, base + 0.5 * period + active, base + period,
             base + period + active)
    best = base + 2.0 * period
    for c in cands:
        if c > t + 1e-15 and c < best:
            best = c
    return best


@njit(cache=True)
def drive_over(t0, t1, frequency_hz, pwr, drive_sign):
    """Return the drive s (-1, 0 or +1) [-] over [t0, t1] [s], a stretch with no pulse edge inside, times
    the row's drive sign (0 for pwr = 0, no drive)."""
    return drive_sign * pulse(0.5 * (t0 + t1), frequency_hz, pwr) if pwr > 0.0 else 0.0


@njit(cache=True)
def drive_after(t, frequency_hz, pwr, drive_sign):
    """Return the drive s [-] just after time t [s] (until the next pulse edge), as drive_over."""
    te = next_pulse_edge(t, frequency_hz, pwr) if pwr > 0.0 else t + 1.0
    return drive_over(t, te, frequency_hz, pwr, drive_sign)


@njit(cache=True)
def held(theta, pinned, s, k_c, tau):
    """True while the magnet at a stop (pinned -1/+1; 0: not at one) is pressed into it: the net torque
    τ_max s − k_c θ [N·m] of drive s at angle θ [rad] points into the stop."""
    return pinned != 0 and (tau * s - k_c * theta) * pinned > 0.0


@njit(cache=True)
def actuator_phase_state(theta0, omega0, dt, drive, inertia, k_c, c_a, tau):
    """Return (θ, θ', θ'') after dt [s] of free motion from (theta0, omega0) with drive sign `drive`."""
    a = 0.5 * c_a / inertia
    w02 = k_c / inertia
    eq = tau * drive / k_c
    x, v = free_response(theta0 - eq, omega0, dt, a, w02)
    th = x + eq
    acc = (tau * drive - k_c * th - c_a * v) / inertia
    return th, v, acc


@njit(cache=True)
def actuator_advance(theta, omega, pinned, t0, t1, freq, pwr, drive_sign, inertia, k_c, c_a, tau, thmax,
                     stop_at_edges=False):
    """Advance the actuator exactly from t0 towards t1 [s], stopping at the first stop impact (and, with
    stop_at_edges, at the first pulse edge where θ0'' jumps).

    Returns (t [s], θ [rad], θ' [rad/s], pinned, hit): hit = 0 when t1 was reached, 1 at a stop impact
    (θ = ±θ_max, θ' the velocity just before it; the caller applies `actuator_impact`), 2 at a pulse
    edge. pinned is -1/+1 while held at the -/+ stop, else 0.
    """
    t = t0
    chunk = min(MAX_CHUNK_S, 0.02 * 2.0 * math.pi * math.sqrt(inertia / k_c))
    for _guard in range(10000000):
        if t >= t1 - 1e-15:
            break
        te_edge = t1
        if pwr > 0.0:
            te_edge = min(t1, next_pulse_edge(t, freq, pwr))
        # propagate in chunks short against the free period so no stop crossing hides inside one
        span = te_edge - t
        if pinned == 0 and (abs(theta) + abs(omega) * span + 0.5 * span * span * (tau + k_c * thmax + c_a * abs(omega))
                            / inertia) <= thmax:
            te = te_edge  # not even the largest acceleration reaches the stop: one piece
        else:
            te = t + chunk
            if te >= te_edge - 1e-12:  # land exactly on the edge, never a sliver before it
                te = te_edge
        s = drive_over(t, te, freq, pwr, drive_sign)
        at_edge = te == te_edge and te_edge < t1
        if pinned != 0:
            if held(theta, pinned, s, k_c, tau):
                t = te
                if at_edge and stop_at_edges:
                    return t, theta, omega, pinned, 2
                continue
            pinned = 0
            omega = 0.0
        th, om, _acc = actuator_phase_state(theta, omega, te - t, s, inertia, k_c, c_a, tau)
        if abs(th) <= thmax:
            # a grazing excursion beyond the stop inside [t, te]? impossible when even the largest
            # acceleration cannot carry θ0 that far; otherwise also check the midpoint
            dt = te - t
            reach = abs(theta) + abs(omega) * dt + 0.5 * dt * dt * (tau + k_c * thmax + c_a * abs(omega)) / inertia
            thm = 0.0
            if reach > thmax:
                thm, _om, _a = actuator_phase_state(theta, omega, 0.5 * dt, s, inertia, k_c, c_a, tau)
            if abs(thm) <= thmax:
                theta = th
                omega = om
                t = te
                if at_edge and stop_at_edges:
                    return t, theta, omega, pinned, 2
                continue
            hi = 0.5 * (te - t)
            side = 1.0 if thm > 0.0 else -1.0
        else:
            hi = te - t
            side = 1.0 if th > 0.0 else -1.0
        lo = 0.0
        for _ in range(60):  # bisection for the contact time
            mid = 0.5 * (lo + hi)
            thm, _o, _a = actuator_phase_state(theta, omega, mid, s, inertia, k_c, c_a, tau)
            if thm * side >= thmax:
                hi = mid
            else:
                lo = mid
        _th, om, _a = actuator_phase_state(theta, omega, hi, s, inertia, k_c, c_a, tau)
        return t + hi, side * thmax, om, 0, 1
    return t1, theta, omega, pinned, 0


@njit(cache=True)
def actuator_impact(theta, t, freq, pwr, drive_sign, k_c, tau):
    """Return (θ' = 0, pinned) just after an inelastic impact at the stop θ = ±θ_max at time t [s]:
    pinned when the net torque right after t pushes into the stop, else free (it swings back)."""
    s = drive_after(t, freq, pwr, drive_sign)
    side = 1 if theta > 0.0 else -1
    return 0.0, (side if held(theta, side, s, k_c, tau) else 0)


@njit(cache=True)
def coil_calm(theta, omega, pinned, t, freq, pwr, drive_sign, inertia, k_c, c_a, tau):
    """Return (r [-], t_change [s]) for the coil at (θ [rad], θ' [rad/s], pinned) at time t [s]: r how
    many times longer than a full-torque stroke the magnet's present motion takes, sqrt(τ_max / T) with
    T = |τ_max s − k_c θ| + (√(k_c I_eff) + c_a)|θ'| [N·m] the net torque of the free motion with the
    spring's and the damper's shares of its velocity counted in full (a moving magnet, even one creeping
    against its damper, counts as a stroke: steps longer than the stroke rule's there were 0.4-1 % off);
    inf while the magnet is held at a stop or at rest at its equilibrium; valid until t_change, the
    next pulse edge."""
    te = next_pulse_edge(t, freq, pwr) if pwr > 0.0 else np.inf
    s = drive_over(t, te, freq, pwr, drive_sign)
    if held(theta, pinned, s, k_c, tau):
        return np.inf, te
    torque = abs(tau * s - k_c * theta) + (math.sqrt(k_c * inertia) + c_a) * abs(omega)
    if not torque > 0.0:
        return np.inf, te
    return math.sqrt(tau / torque), te


# ---------------------------------------------------------------------------------------------
# Variant "sine" (code 1): a prescribed sinusoidal stroke θ0(t) = ±PWR θ_max sin(2π f t) (sign from
# the row's drive sign), e.g. a servo or a position-controlled motor. It starts at full stroke rate
# from rest, so t = 0 is a velocity jump (an event of kind 1); after it the motion is smooth.
# ---------------------------------------------------------------------------------------------


@njit(cache=True)
def sine_motion(p, t):
    """Return (θ0 [rad], θ0' [rad/s], θ0'' [rad/s²]) of the sinusoidal stroke at time t [s]."""
    w = 2.0 * math.pi * p[I_FREQ]
    amp = p[I_SIGN] * p[I_PWR] * p[I_THMAX]
    return amp * math.sin(w * t), amp * w * math.cos(w * t), -amp * w * w * math.sin(w * t)


@njit(cache=True)
def _sine_advance(p, theta, omega, t0, t1):
    th, om, _acc = sine_motion(p, t0)
    if abs(omega - om) > 1e-9 * (abs(om) + 1e-30):
        return t0, th, omega, om, 0, 1  # the start from rest: θ0' jumps to the stroke rate
    th, om, _acc = sine_motion(p, t1)
    return t1, th, om, om, 0, 0


# ---------------------------------------------------------------------------------------------
# The dispatchers: the only actuator calls of fast.py and reference.py.
# ---------------------------------------------------------------------------------------------


@njit(cache=True)
def advance(p, theta, omega, pinned, t0, t1, stop_at_edges):
    """Advance the actuator of kernel row p exactly from t0 towards t1 [s], stopping at its first event.

    Returns (t [s], θ [rad], θ'_before, θ'_after [rad/s], pinned, hit): hit 0 when t1 was reached,
    1 when θ0' jumps at t (a stop impact, or the sine stroke's start; the caller applies the impulse
    map for θ'_after − θ'_before), 2 at a pulse edge (θ0'' jumps; only with stop_at_edges). pinned is
    -1/+1 while held at the -/+ stop, else 0. A clamped actuator (CLAMP_ACT) holds its angle.
    """
    if p[I_CLAMP_ACT] > 0.5:
        return t1, theta, 0.0, 0.0, 0, 0
    if p[I_ACTUATOR] == SINE:
        return _sine_advance(p, theta, omega, t0, t1)
    freq = p[I_FREQ]
    pwr = p[I_PWR]
    t, th, om, pin, hit = actuator_advance(theta, omega, pinned, t0, t1, freq, pwr, p[I_SIGN], p[I_IEFF], p[I_KC],
                                           p[I_CA], p[I_TAU], p[I_THMAX], stop_at_edges)
    om_after = om
    if hit == 1:
        om_after, pin = actuator_impact(th, t, freq, pwr, p[I_SIGN], p[I_KC], p[I_TAU])
    return t, th, om, om_after, pin, hit


@njit(cache=True)
def calm(p, theta, omega, pinned, t):
    """Return (r [-], t_change [s]) for kernel row p with the root at (θ [rad], θ' [rad/s], pinned) at
    time t [s]: r how many times longer than a full-torque stroke (stroke_time_s) the root's present
    motion takes (1 for a stroke, inf while it is held still), valid until t_change (the next pulse
    edge). The fast path's coarse steps (fast.run) use it: where the root moves r times more slowly,
    a step r times longer resolves it as well. The sine stroke always moves: r = 1."""
    if p[I_CLAMP_ACT] > 0.5:
        return np.inf, np.inf
    if p[I_ACTUATOR] == SINE:
        return 1.0, np.inf
    return coil_calm(theta, omega, pinned, t, p[I_FREQ], p[I_PWR], p[I_SIGN], p[I_IEFF], p[I_KC], p[I_CA],
                     p[I_TAU])


@njit(cache=True)
def phase_start(p, t0, t1, theta, omega, pinned):
    """Return the descriptor (5,) of the event-free stretch [t0, t1] [s] that starts at (θ, θ', pinned):
    [t0, θ, θ', drive sign, held] for the coil (held = 1 while pinned at a stop), [t0, 0, 0, 0, 0] for
    the sine stroke. phase_motion reads it."""
    out = np.zeros(5)
    out[0] = t0
    out[1] = theta
    if p[I_ACTUATOR] == SINE or p[I_CLAMP_ACT] > 0.5:
        out[4] = 1.0 if p[I_CLAMP_ACT] > 0.5 else 0.0
        return out
    freq = p[I_FREQ]
    pwr = p[I_PWR]
    s = drive_over(t0, t1, freq, pwr, p[I_SIGN])
    out[2] = 0.0 if pinned != 0 else omega
    out[3] = s
    out[4] = 1.0 if held(theta, pinned, s, p[I_KC], p[I_TAU]) else 0.0
    return out


@njit(cache=True)
def phase_motion(p, phase, t):
    """Return (θ0 [rad], θ0' [rad/s], θ0'' [rad/s²]) at time t [s] inside the stretch `phase`
    (phase_start), in closed form."""
    if phase[4] != 0.0:
        return phase[1], 0.0, 0.0
    if p[I_ACTUATOR] == SINE:
        return sine_motion(p, t)
    return actuator_phase_state(phase[1], phase[2], t - phase[0], phase[3], p[I_IEFF], p[I_KC], p[I_CA], p[I_TAU])
