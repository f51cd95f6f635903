"""Actuator: the pulse train of (f, PWR), its closed-form integrals, eq. 5 power, the 1-DOF actuator."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fishfab.simulation import electrical_power_w
from fishfab.simulation.actuator import (
    actuator_advance,
    actuator_impact,
    drive_after,
    drive_over,
    free_response,
    held,
    next_pulse_edge,
    pulse,
    pulse_edges,
    pulse_integral,
    pulse_mean,
)
from fishfab.simulation import DEFAULT_PARAMETERS


@pytest.mark.parametrize("freq,pwr", [(5.0, 0.4), (1.1, 0.12), (3.8, 0.5), (1.0, 1.0), (0.1, 0.1)])
def test_pulse_train_duty_and_balance(freq, pwr):
    # sample one period finely: the coil is on a fraction PWR of the time, half positive, half negative
    t = (np.arange(200000) + 0.5) / 200000 / freq
    s = np.array([pulse(x, freq, pwr) for x in t])
    assert np.mean(s != 0) == pytest.approx(pwr, abs=2e-5)
    assert np.mean(s > 0) == pytest.approx(pwr / 2, abs=2e-5)
    assert np.mean(s) == pytest.approx(0.0, abs=2e-5)


def test_pulse_width_matches_paper_example():
    # paper section 3: 5 Hz and PWR 0.4 -> the actuator is active for 40 ms at a time
    edges = pulse_edges(5.0, 0.4, 1.0)
    assert edges[0] == pytest.approx(0.040)
    assert pulse(0.039, 5.0, 0.4) == 1.0 and pulse(0.041, 5.0, 0.4) == 0.0
    assert pulse(0.101, 5.0, 0.4) == -1.0 and pulse(0.141, 5.0, 0.4) == 0.0


def test_drive_and_held_follow_the_pulse_train_and_the_net_torque():
    # 2 Hz, PWR 0.4: +1 on [0, 0.1) s, 0 on [0.1, 0.25), -1 on [0.25, 0.35), 0 to 0.5; the row's sign flips it
    f, pwr = 2.0, 0.4
    assert [drive_over(a, b, f, pwr, 1.0) for a, b in ((0.0, 0.1), (0.1, 0.25), (0.25, 0.35), (0.35, 0.5))] == \
        [1.0, 0.0, -1.0, 0.0]
    assert drive_over(0.25, 0.35, f, pwr, -1.0) == 1.0
    assert drive_over(0.0, 0.1, f, 0.0, 1.0) == 0.0  # no drive at PWR 0
    assert [drive_after(t, f, pwr, 1.0) for t in (0.0, 0.1, 0.25, 0.35)] == [1.0, 0.0, -1.0, 0.0]
    tau, k_c, thmax = 5e-4, 2e-3, 0.2  # the spring at the stop, 4e-4 N·m, is weaker than the drive
    assert held(thmax, 1, 1.0, k_c, tau)  # pushed into the + stop
    assert not held(thmax, 1, 0.0, k_c, tau)  # drive off: the spring pulls it off the stop
    assert not held(thmax, 1, -1.0, k_c, tau)
    assert held(-thmax, -1, -1.0, k_c, tau)
    assert not held(thmax, 0, 1.0, k_c, tau)  # not at a stop
    assert not held(thmax, 1, 1.0, 3e-3, tau)  # a spring stronger than the drive at the stop


def test_pulse_integral_and_mean_are_exact():
    f, pwr = 3.8, 0.5
    for t0, t1 in [(0.0, 0.01), (0.05, 0.3), (0.12, 2.71)]:
        ts = np.linspace(t0, t1, 400001)
        numeric = np.trapezoid([pulse(x, f, pwr) for x in ts], ts)
        assert pulse_integral(t1, f, pwr) - pulse_integral(t0, f, pwr) == pytest.approx(numeric, abs=2e-5)
        assert pulse_mean(t0, t1, f, pwr) == pytest.approx(numeric / (t1 - t0), abs=2e-4)


def test_next_pulse_edge_walks_every_edge():
    f, pwr = 3.0, 0.64
    t, found = 0.0, []
    while t < 1.0:
        t = next_pulse_edge(t, f, pwr)
        found.append(t)
    expected = pulse_edges(f, pwr, 1.0)
    assert np.allclose(found[:len(expected)], expected)


def test_power_is_p_max_times_pwr():
    assert electrical_power_w(0.5) == pytest.approx(0.120, abs=0.010)  # paper: 120 mW at PWR 0.5
    p = np.linspace(0, 1, 11)
    assert np.allclose(electrical_power_w(p), DEFAULT_PARAMETERS.max_power_w * p)
    assert isinstance(electrical_power_w(0.3), float)


def test_power_matches_the_papers_sweep_end_points():
    # independent of the 120 mW figure P_max was derived from: the paper's best-speed PWR sweep spans
    # "20 to 220 mW" for PWR 0.1 to 0.9 (section 3)
    assert 1e3 * electrical_power_w(0.1) == pytest.approx(20, abs=5)
    assert 1e3 * electrical_power_w(0.9) == pytest.approx(220, abs=10)


@pytest.mark.parametrize("a,w02", [(5.0, 400.0), (30.0, 400.0), (20.0, 400.0)])  # under-, over-, critically damped
def test_free_response_matches_numerical_solution(a, w02):
    x0, v0 = 0.3, -2.0
    sol = solve_ivp(lambda t, y: [y[1], -2 * a * y[1] - w02 * y[0]], (0, 0.2), [x0, v0], rtol=1e-11, atol=1e-13,
                    t_eval=[0.05, 0.2])
    for t, x, v in zip(sol.t, *sol.y):
        xa, va = free_response(x0, v0, t, a, w02)
        assert xa == pytest.approx(x, abs=1e-9) and va == pytest.approx(v, abs=1e-8)


def _actuator_ode(t_end, f, pwr, inertia, k_c, c_a, tau, thmax):
    """Independent integration of the actuator with scipy events: hard inelastic stop."""
    t, th, om, pinned, hits = 0.0, 0.0, 0.0, 0, []
    edges = list(pulse_edges(f, pwr, t_end)) + [t_end]
    for te in edges:
        while t < te - 1e-13:
            s = pulse(0.5 * (t + te), f, pwr)
            if pinned and (tau * s - k_c * th) * pinned > 0:
                t = te
                continue
            if pinned:
                pinned, om = 0, 0.0

            def hit(_t, y):
                return abs(y[0]) - thmax
            hit.terminal, hit.direction = True, 1
            sol = solve_ivp(lambda _t, y: [y[1], (tau * s - k_c * y[0] - c_a * y[1]) / inertia], (t, te), [th, om],
                            rtol=1e-11, atol=1e-13, events=hit)
            t, th, om = sol.t[-1], sol.y[0, -1], sol.y[1, -1]
            if sol.status == 1:
                th = math.copysign(thmax, th)
                hits.append(t)
                om = 0.0
                pinned = int(math.copysign(1, th)) if (tau * s - k_c * th) * th > 0 else 0
        t = te
    return th, om, hits


def test_actuator_advance_matches_independent_event_integration():
    f, pwr, inertia, k_c, c_a, tau = 3.0, 0.64, 3.0e-6, 3.5e-4, 2.0e-5, 5e-4
    thmax = math.radians(38)
    th, om, pinned, t, hits = 0.0, 0.0, 0, 0.0, []
    while t < 1.0 - 1e-12:
        t_next, th, om, pinned, hit = actuator_advance(th, om, pinned, t, min(1.0, t + 0.003), f, pwr, 1.0, inertia,
                                                       k_c, c_a, tau, thmax)
        if hit == 1:
            hits.append(t_next)
            om, pinned = actuator_impact(th, t_next, f, pwr, 1.0, k_c, tau)
        t = t_next
    th_ref, om_ref, hits_ref = _actuator_ode(1.0, f, pwr, inertia, k_c, c_a, tau, thmax)
    assert len(hits) == len(hits_ref) > 3
    assert np.allclose(hits, hits_ref, atol=1e-7)
    assert th == pytest.approx(th_ref, abs=1e-7) and om == pytest.approx(om_ref, abs=1e-5)


def test_stroke_time_reproduces_the_papers_activation_floor():
    # derived: with 500 µN·m and the rigid fin's inertia the best-speed fin needs ~50-70 ms from
    # centre to stop, the paper's evolved activation time (64 ± 10 ms, floor ~50 ms)
    from fishfab.designs import get_design
    from fishfab.simulation.parameters import I_IEFF, derived_parameters
    p = derived_parameters(get_design("best_speed").genes(), DEFAULT_PARAMETERS)[0]
    t = math.sqrt(2 * DEFAULT_PARAMETERS.stop_angle_rad * p[I_IEFF] / DEFAULT_PARAMETERS.max_torque_nm)
    assert 0.050 <= t <= 0.075


def test_overdamped_free_response_stays_finite_over_a_long_phase():
    # a light magnet returning from the stop for half a period: a t ~ 700, where cosh(bt) alone overflows
    a, w02, t = 1450.0, 5.0e4, 0.6
    x, v = free_response(0.66, 0.0, t, a, w02)
    b = math.sqrt(a * a - w02)
    slow = -(a - b)  # the slow root: x ~ x0 (a + b) / (2b) e^{-(a-b)t}
    assert math.isfinite(x) and math.isfinite(v)
    assert x == pytest.approx(0.66 * (a + b) / (2 * b) * math.exp(slow * t), rel=1e-9)
    assert v == pytest.approx(slow * x, rel=1e-9)


def _row(genes, actuator="coil"):
    from fishfab.simulation.parameters import derived_parameters
    return derived_parameters(np.array(genes), DEFAULT_PARAMETERS.with_values(actuator=actuator))[0]


def test_dispatch_gives_the_coil_kernels_for_the_coil_code():
    from fishfab.simulation.actuator import advance
    from fishfab.simulation.parameters import I_CA, I_IEFF, I_KC, I_TAU, I_THMAX
    p = _row([3.0, 0.64, 0.03, 0.01, 1e-3])
    th, om, pinned, t = 0.0, 0.0, 0, 0.0
    while True:  # to the first stop impact: the dispatcher returns the coil's event and its impact map
        t, th, om_before, om_after, pinned, hit = advance(p, th, om, pinned, t, 1.0, False)
        if hit == 1:
            break
        om = om_before
    t_c, th_c, om_c, _pin, hit_c = actuator_advance(0.0, 0.0, 0, 0.0, 1.0, 3.0, 0.64, 1.0, p[I_IEFF], p[I_KC],
                                                    p[I_CA], p[I_TAU], p[I_THMAX])
    assert hit_c == 1 and t == t_c and th == th_c == pytest.approx(p[I_THMAX]) and om_before == om_c
    assert (om_after, pinned) == actuator_impact(th_c, t_c, 3.0, 0.64, 1.0, p[I_KC], p[I_TAU])


def test_sine_variant_prescribes_a_sinusoidal_stroke_with_a_kick_at_the_start():
    from fishfab.simulation.actuator import advance, phase_motion, phase_start
    from fishfab.simulation.parameters import ACTUATOR_CODES, I_ACTUATOR
    f, pwr = 2.0, 0.5
    p = _row([f, pwr, 0.03, 0.01, 1e-3], "sine")
    assert p[I_ACTUATOR] == ACTUATOR_CODES["sine"]
    amp, w = pwr * DEFAULT_PARAMETERS.stop_angle_rad, 2 * math.pi * f
    t, th, om0, om1, pinned, hit = advance(p, 0.0, 0.0, 0, 0.0, 0.3, True)
    assert (t, th, om0, hit, pinned) == (0.0, 0.0, 0.0, 1, 0) and om1 == pytest.approx(amp * w)
    t, th, om0, om1, pinned, hit = advance(p, 0.0, om1, 0, 0.0, 0.3, True)
    assert hit == 0 and t == 0.3 and th == pytest.approx(amp * math.sin(w * 0.3)) and om0 == om1
    phase = phase_start(p, 0.0, 0.3, 0.0, amp * w, 0)
    th, om, acc = phase_motion(p, phase, 0.1)
    assert (th, om, acc) == pytest.approx((amp * math.sin(w * 0.1), amp * w * math.cos(w * 0.1),
                                           -amp * w * w * math.sin(w * 0.1)))


@pytest.mark.slow
def test_sine_variant_swims_the_same_in_the_fast_path_and_the_reference():
    # the fast path and the reference reach the actuator only through the dispatcher: a new variant
    # runs in both without touching them
    from fishfab.designs import Design
    from fishfab.simulation import simulate
    sine = DEFAULT_PARAMETERS.with_values(actuator="sine")
    design = Design(2.0, 0.8, 0.03, 0.01, 2e-3)
    fast_speed = simulate(design, duration_s=2.0, params=sine).speed_m_s
    ref_speed = simulate(design, duration_s=2.0, params=sine, reference=True).speed_m_s
    coil_speed = simulate(design, duration_s=2.0).speed_m_s
    assert ref_speed > 5e-3 and fast_speed == pytest.approx(ref_speed, rel=0.01)
    assert abs(fast_speed / coil_speed - 1) > 0.02  # a different root motion, a different fish
