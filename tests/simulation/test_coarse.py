"""Where the fast path's cost goes down: coarse steps while the root is still (actuator.calm,
fast.run's coarse_m) and ringing windows in stages (fast.RING_STAGES); docs/model.md, section 8,
items 8 and 5."""

import math

import numpy as np
import pytest

from fishfab.designs import Design
from fishfab.simulation import DEFAULT_PARAMETERS, actuator, fast, simulate
from fishfab.simulation.models import MODELS
from fishfab.simulation.parameters import I_CA, I_IEFF, I_KC, I_TAU, I_THMAX, derived_parameters

#: A small fin at a slow drive (random_feasible_genes(64, seed=2024)[48], the bench's dearest design
#: before coarse steps): 0.46 Hz, PWR 0.21, 1.05 x 0.34 cm, K_s 0.069; strokes of 5.6 ms, then the
#: magnet sits at its stop or at rest for most of the 2.2-s period
SLOW_SMALL = (0.458272, 0.210611, 0.0105095, 0.0034155, 0.0688861)


def _row(genes, params=DEFAULT_PARAMETERS):
    return derived_parameters(np.array(genes), params)


def test_calm_is_the_closed_form_ratio_of_the_full_stroke_torque_to_the_present_one():
    p = _row(SLOW_SMALL)[0]
    tau, kc, ca, inertia, thmax = p[I_TAU], p[I_KC], p[I_CA], p[I_IEFF], p[I_THMAX]
    period = 1.0 / SLOW_SMALL[0]
    t_on = 0.25 * SLOW_SMALL[1] * period  # inside the first pulse (s = +1)
    t_off = 0.3 * period  # between the pulses (s = 0)
    # a pulse starts with the magnet at rest at the centre: a full-torque stroke, r = 1
    r, t_change = actuator.calm(p, 0.0, 0.0, 0, t_on)
    assert r == pytest.approx(1.0, rel=1e-12)
    assert t_change == pytest.approx(actuator.next_pulse_edge(t_on, SLOW_SMALL[0], SLOW_SMALL[1]), rel=1e-15)
    # held at the stop by the pulse, or at rest at the centre without one: still
    assert math.isinf(actuator.calm(p, thmax, 0.0, 1, t_on)[0])
    assert math.isinf(actuator.calm(p, 0.0, 0.0, 0, t_off)[0])
    # released at the stop: the centering spring's torque; moving through the centre: its velocity's share
    assert actuator.calm(p, thmax, 0.0, 0, t_off)[0] == pytest.approx(math.sqrt(tau / (kc * thmax)), rel=1e-12)
    omega = 3.0
    want = math.sqrt(tau / ((math.sqrt(kc * inertia) + ca) * omega))
    assert actuator.calm(p, 0.0, -omega, 0, t_off)[0] == pytest.approx(want, rel=1e-12)
    # the sine stroke always moves; a clamped root never does
    sine = _row(SLOW_SMALL, DEFAULT_PARAMETERS.with_values(actuator="sine"))[0]
    assert actuator.calm(sine, 0.0, 0.0, 0, t_off)[0] == 1.0


def test_coarse_steps_cut_the_cost_of_a_slow_small_fin_and_leave_its_speed():
    prows = _row(SLOW_SMALL)
    n, h = fast.default_steps(prows, 10.0)
    assert fast.coarse_steps(h)[0] == int(fast.COARSE_DT_S // h[0]) > 1
    s1, d1, w1 = fast.speeds_serial(prows, h, n, coarse_m=1, with_work=True)  # every step a whole step
    s0, d0, w0 = fast.speeds_serial(prows, h, n, with_work=True)  # the default: coarse steps where calm
    assert not d0.any() and not d1.any()
    assert w0[0] < 0.4 * w1[0]  # 21,934 assemblies -> 6,160 when written
    assert s0[0] == pytest.approx(s1[0], rel=5e-4)


def test_a_large_fin_takes_coarse_steps_of_three_whole_steps_and_keeps_its_speed():
    # a large fin at a slow drive: strokes of ~80 ms, whole steps of 3.3 ms, 0.5-s pulses
    genes = (0.5, 0.5, 0.035, 0.010, 0.02)
    prows = _row(genes)
    n, h = fast.default_steps(prows, 10.0)
    assert h[0] == pytest.approx(fast.DEFAULT_DT_S, rel=0.02) and fast.coarse_steps(h)[0] == 3
    a = fast.speeds_serial(prows, h, n, coarse_m=1, with_work=True)  # every step a whole step
    b = fast.speeds_serial(prows, h, n, with_work=True)
    assert b[2][0] < 0.8 * a[2][0]  # held at a stop or at rest most of the time
    assert b[0][0] == pytest.approx(a[0][0], rel=5e-4)
    # a step given (dt_s) means every whole step: the same run as coarse_m = 1, bitwise
    c = simulate(Design.from_genes(np.array(genes)), dt_s=float(h[0]))
    assert c.speed_m_s == a[0][0]


def test_coarse_steps_grow_with_the_time_since_the_last_event():
    m_max = 3
    cell = fast.COARSE_DT_S / m_max  # the whole step the counts are in
    # right after an event: no coarse step; a coarse step of m whole steps once COARSE_AGE · age reaches m of them
    assert fast._coarse_age_steps(0.0, m_max) == 0
    for m in (1, 2, 3):
        age = m * cell / fast.COARSE_AGE
        assert fast._coarse_age_steps(age * (1 - 1e-6), m_max) == m - 1
        assert fast._coarse_age_steps(age, m_max) == m
    # the same count for the same m_max: with h halved (refined_steps keeps m_max) the limit in time halves
    assert fast._coarse_age_steps(0.05, 6) == 2 * fast._coarse_age_steps(0.05, 3)


def test_a_soft_ringing_fin_takes_no_coarse_step_while_it_rings():
    """The tank model's best_energy fin (K_s 9.4e-5, ω1 ≈ 22 rad/s, ζ1 0.29) rings for 5 decay times
    (0.8 s) after each event, nearly its whole 0.9-s period: 9.9-ms coarse steps (h ω_d 0.2) moved its
    speed by +0.24 %; at most COARSE_RING_RAD of ringing per step leaves it whole steps, bitwise."""
    prows = _row((1.1, 0.12, 0.03, 0.01, 9.4e-5), MODELS["tank"].params)
    n, h = fast.default_steps(prows, 10.0)
    w1, zeta = fast.fin_first_mode(prows)
    m_max = fast.coarse_steps(h)[0]
    assert m_max == 3 and 0 < zeta[0] < 1
    assert 2 * h[0] * w1[0] * math.sqrt(1 - zeta[0] ** 2) > fast.COARSE_RING_RAD  # two whole steps ring too far
    a = fast.speeds_serial(prows, h, n, coarse_m=1, with_work=True)
    b = fast.speeds_serial(prows, h, n, with_work=True)
    assert a[0][0] == b[0][0] and a[2][0] == b[2][0]


def test_whole_runs_for_the_fits_take_whole_steps():
    # evaluate_batch(periodic=False) is the fits' smooth response: every run to the end, no coarse steps
    from fishfab.simulation import evaluate_batch

    genes = np.array([SLOW_SMALL, (0.5, 0.5, 0.035, 0.010, 0.02)])
    prows = _row(genes)
    n, h = fast.default_steps(prows, 10.0)
    whole = evaluate_batch(genes, periodic=False, parallel=False).speed_m_s
    plain = fast.speeds_serial(prows, h, n, periodic_tol=0.0, coarse_m=1)[0]
    coarse = fast.speeds_serial(prows, h, n, periodic_tol=0.0)[0]
    assert np.array_equal(whole, plain) and not np.array_equal(whole, coarse)


def test_a_ringing_fins_coarse_steps_span_at_most_coarse_ring_rad_of_its_ringing():
    m_max, w1, zeta = 3, 20.0, 0.3
    cell = fast.COARSE_DT_S / m_max
    m = fast._coarse_ring_steps(w1, zeta, m_max)
    wd = w1 * math.sqrt(1 - zeta ** 2)
    assert m * cell * wd <= fast.COARSE_RING_RAD < (m + 1) * cell * wd
    assert fast._coarse_ring_steps(2000.0, zeta, m_max) == 1  # a stiff fin: whole steps while it rings
    assert fast._coarse_ring_steps(w1, 1.24, m_max) == m_max  # an overdamped one does not ring
    assert fast._coarse_ring_steps(w1, zeta, 6) == 2 * m or fast._coarse_ring_steps(w1, zeta, 6) == 2 * m + 1


def test_halving_every_step_halves_the_coarse_steps_too():
    prows = _row(SLOW_SMALL)
    h1, n1, k1, c1 = fast.refined_steps(prows, 10.0)
    h2, n2, k2, c2 = fast.refined_steps(prows, 10.0, 2)
    assert np.array_equal(c1, c2) and np.array_equal(k1, k2) and np.allclose(h2, h1 / 2) and np.array_equal(n2, 2 * n1)
    s1, _d, w1 = fast.speeds_serial(prows, h1, n1, k1, coarse_m=c1, with_work=True)
    s2, _d, w2 = fast.speeds_serial(prows, h2, n2, k2, coarse_m=c2, with_work=True)
    assert 1.6 * w1[0] < w2[0] < 2.6 * w1[0]  # about twice the work: the coarse steps halved with the rest
    assert s2[0] == pytest.approx(s1[0], rel=0.01)


def test_a_recording_run_fills_the_rows_inside_coarse_steps_and_swims_the_same_speed():
    design = Design.from_genes(np.array(SLOW_SMALL))
    plain = simulate(design)
    rec = simulate(design, record=True)
    assert rec.speed_m_s == plain.speed_m_s
    # the same run with every step a whole step (dt given: no coarse steps) records every row exactly
    fine = simulate(design, record=True, dt_s=plain.dt_s)
    assert fine.speed_m_s == pytest.approx(plain.speed_m_s, rel=5e-4)
    assert rec.t_s.shape == fine.t_s.shape and np.allclose(rec.t_s, fine.t_s)
    travel = np.hypot(*(fine.com_m[-1] - fine.com_m[0]))
    assert np.max(np.abs(rec.com_m - fine.com_m)) < 2e-3 * travel
    assert np.max(np.abs(rec.base_angle_rad - fine.base_angle_rad)) < 0.02 * np.ptp(fine.base_angle_rad)


def test_ringing_windows_come_in_stages_with_longer_sub_steps_as_the_ringing_decays():
    tank = MODELS["tank"].params
    prow = _row((1.70, 0.57, 0.028, 0.0034, 0.024), tank)  # the bench's design #8
    stages = fast.ring_stages(prow)
    ks = [s[0] for s in stages]
    k0 = int(fast.ring_substeps(prow, fast.default_step_s(prow))[0])
    assert ks[0] == k0 > 1 and all(a >= b for a, b in zip(ks, ks[1:])) and ks[-1] < ks[0]
    assert stages[-1][2] == pytest.approx(fast.RING_WINDOW)
    # its 8x stage comes to the whole step: the window ends there, 2.5 decay times after the event (the
    # ringing down to e^-2.5), not after RING_WINDOW
    j = ks.index(1)
    assert fast.RING_STAGES[j][1] == 8 and stages[j - 1][2] == pytest.approx(2.5) and 2.5 < fast.RING_WINDOW
    zeta = fast.fin_first_mode(prow)[1][0]
    w1 = fast.fin_first_mode(prow)[0][0]
    h = fast.default_step_s(prow)[0]
    for k, kappa, _end in stages:
        if k == 1:
            assert kappa == 1.0  # whole steps, after the window: the fin's own dampers
            continue
        # each stage's κ makes BDF3 damp the first mode per sub-step as the exact solution does
        assert kappa == pytest.approx(fast.bdf3_damping_factor(h / k * w1, zeta), rel=1e-12)  # θ = h ω1
        assert 1.0 <= kappa <= fast.RING_KAPPA_MAX
    # a lightly damped fin: where BDF3 would need κ > RING_KAPPA_MAX the stage keeps the sub-step before
    light = _row((2.5, 0.55, 0.025, 0.008, 0.05), tank.with_values(fin_damping_ratio=0.05))
    st = fast.ring_stages(light)
    assert any(a[0] == b[0] > 1 for a, b in zip(st, st[1:])) and all(1.0 <= s[1] <= fast.RING_KAPPA_MAX for s in st)
    # the bench's design #10 (k = 10): its 8x stage (2 sub-steps, ~1.65 rad each) would need κ ≈ 2.9, so it
    # keeps the 4x stage's 5 sub-steps, and its 16x stage comes to the whole step: the window ends at 3.5
    st10 = fast.ring_stages(_row((1.170751, 0.218464, 0.026473, 0.00497, 0.075129), tank))
    assert [s[0] for s in st10] == [10, 5, 5, 5, 1] and st10[3][2] == pytest.approx(3.5)
    # the overdamped default model has no ringing windows (and at this 0.46-Hz drive no settle windows)
    assert [s[0] for s in fast.ring_stages(_row(SLOW_SMALL))] == [1] * len(fast.RING_STAGES)


def test_staged_windows_agree_with_every_step_quartered_for_ringing_fins():
    """The later stages' longer sub-steps leave the speed where every step quartered puts it (the
    quartered run's windows take 4x finer sub-steps in every stage) within 0.3 %: the bench's designs #8
    (its window ends 2.5 decay times after each event), the 4.92-Hz fin and #10 (to 3.5)."""
    tank = MODELS["tank"].params
    genes = np.array([(1.70, 0.57, 0.028, 0.0034, 0.024), (4.92, 0.31, 0.0229, 0.0038, 0.0499),
                      (1.170751, 0.218464, 0.026473, 0.00497, 0.075129)])
    prows = derived_parameters(genes, tank)
    h, n, k, c = fast.refined_steps(prows, 10.0)
    staged, d1 = fast.speeds_serial(prows, h, n, k, coarse_m=c)
    h4, n4, k4, c4 = fast.refined_steps(prows, 10.0, 4)
    fine, d4 = fast.speeds_serial(prows, h4, n4, k4, coarse_m=c4)
    assert not d1.any() and not d4.any()
    assert np.allclose(staged, fine, rtol=3e-3)
