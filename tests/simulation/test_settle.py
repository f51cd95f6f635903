"""Settle windows (docs/model.md, section 8, item 9): after every event an overdamped fin whips (its
first mode's fast rate λ_f) and then creeps back (the joints' k_j / c_j); for slow drives, whose few
events each leave their error in the speed, the fast path resolves both."""

import math

import numpy as np
import pytest

from fishfab.simulation import DEFAULT_PARAMETERS, fast
from fishfab.simulation.models import MODELS
from fishfab.simulation.parameters import I_CJ, I_KJ, derived_parameters

#: The slow drifting fish of the random check (step_check seed 2 #24): 0.16 Hz, PWR 0.90, 3.9 × 0.47 cm,
#: K_s 0.015; 1.8 mm/s, and the default step's speed moved 1.7 % when every step was halved
SLOW_FISH = (0.15764262778027002, 0.9033542889698238, 0.03869249540774887, 0.004702280834179911,
             0.015402840851829103)


def _row(genes, params=DEFAULT_PARAMETERS):
    return derived_parameters(np.array(genes), params)


def test_the_windows_follow_the_whip_then_the_creep_in_closed_form():
    prow = _row(SLOW_FISH)
    p = prow[0]
    w1, zeta = (float(x[0]) for x in fast.fin_first_mode(prow))
    assert zeta > 1.0  # the default model's fin is overdamped: it whips, it does not ring
    lam_f, lam_s = fast._settle_rates(p, w1, zeta)
    assert lam_f == pytest.approx(w1 * (zeta + math.sqrt(zeta * zeta - 1.0)), rel=1e-12)
    assert lam_s == pytest.approx(p[I_KJ] / p[I_CJ], rel=1e-12)
    h = float(fast.default_step_s(prow)[0])
    k = math.ceil(h * lam_f / fast.SETTLE_WHIP_STEP)
    k2 = math.ceil(k * (lam_s / fast.SETTLE_RELAX_STEP) / (lam_f / fast.SETTLE_WHIP_STEP))
    stages = fast.ring_stages(prow)
    assert [s[0] for s in stages] == [k, k2] and k > k2 > 1
    assert [s[1] for s in stages] == [1.0, 1.0]  # no κ: nothing rings
    # the stages' ends in creep times 1/λ_s after the event: the whip's 2.5/λ_f, then 8/λ_s
    assert stages[0][2] == pytest.approx(fast.SETTLE_WHIP_TIMES * lam_s / lam_f, rel=1e-12)
    assert stages[1][2] == pytest.approx(fast.SETTLE_RELAX_TIMES)


def test_only_slow_drives_get_them():
    h = fast.default_step_s(_row(SLOW_FISH))
    assert fast.ring_substeps(_row(SLOW_FISH), h)[0] > 1
    # the same fin at 0.5 Hz (5 periods in 10 s), or the same drive over 30 s (4.7 periods): none
    faster = (0.5,) + SLOW_FISH[1:]
    assert fast.ring_substeps(_row(faster), fast.default_step_s(_row(faster)))[0] == 1
    assert fast.ring_substeps(_row(SLOW_FISH), h, duration_s=30.0)[0] == 1
    # a ringing fin (the tank model's) keeps its ringing windows, whatever the drive
    tank = _row(SLOW_FISH, MODELS["tank"].params)
    w1, zeta = fast.fin_first_mode(tank)
    assert zeta[0] < 1.0
    ht = fast.default_step_s(tank)
    assert fast.ring_substeps(tank, ht)[0] == fast._ring_substeps(float(ht[0]), float(w1[0]), float(zeta[0]))


def test_the_slow_fish_converges_and_halving_every_step_moves_it_little():
    prow = _row(SLOW_FISH)
    speeds, work = [], []
    for divide in (1, 2, 4):
        h, n, k, c = fast.refined_steps(prow, 10.0, divide)
        s, d, w = fast.speeds_serial(prow, h, n, k, coarse_m=c, with_work=True)
        assert not d.any()
        speeds.append(s[0])
        work.append(w[0])
    # without the windows this fish's speed moved 1.7 % on halving (-1.5, -3.2, -1.9 % off the reference)
    assert abs(speeds[1] / speeds[0] - 1.0) < 0.005
    assert abs(speeds[0] / speeds[2] - 1.0) < 0.006
    # their cost: under twice the run without them (ring_k = 1: no windows)
    n, h = fast.default_steps(prow, 10.0)
    plain = fast.speeds_serial(prow, h, n, np.ones(1, dtype=np.int64), with_work=True)
    assert plain[2][0] < work[0] < 2.0 * plain[2][0]


def test_the_cost_gate_and_the_sub_step_cap():
    # the same fin at 0.25 Hz: 2.5 periods in 10 s, but 6 events a period would cost more than
    # SETTLE_MAX_COST of the run's whole steps: no windows
    dear = (0.25,) + SLOW_FISH[1:]
    assert fast.ring_substeps(_row(dear), fast.default_step_s(_row(dear)))[0] == 1
    # the stiffest fin of Table 1 at 0.15 Hz: a whip of ~2e4 /s; at a caller's 3.3-ms step its windows
    # would want ~900 sub-steps a whole step, more than one step's sub-step loop holds: capped, and the
    # run is the default-step run's to 0.5 %
    from fishfab.simulation import evaluate_batch

    stiff = (0.15, 1.0, 0.01, 0.003, 0.1)
    assert fast.ring_substeps(_row(stiff), 0.0033)[0] == fast.WINDOW_MAX_SUBSTEPS
    given = evaluate_batch(np.array([stiff]), dt_s=0.0033, parallel=False)
    default = evaluate_batch(np.array([stiff]), parallel=False)
    assert not given.diverged[0] and given.speed_m_s[0] == pytest.approx(default.speed_m_s[0], rel=5e-3)


def test_the_default_run_and_the_step_studies_choose_the_same_windows():
    # run's own choice (ring_k = 0, from n_steps·h) and refined_steps' (from the duration) agree
    prow = _row(SLOW_FISH)
    n, h = fast.default_steps(prow, 10.0)
    h1, n1, k1, c1 = fast.refined_steps(prow, 10.0)
    a = fast.speeds_serial(prow, h, n, with_work=True)
    b = fast.speeds_serial(prow, h1, n1, k1, coarse_m=c1, with_work=True)
    assert k1[0] > 1 and a[0][0] == b[0][0] and a[2][0] == b[2][0]
