"""Fast path against the Radau reference, step convergence, the batch API, calibration and paper claims."""

import concurrent.futures
import math
import multiprocessing

import numpy as np
import pytest

from fishfab.designs import (
    LOWER_BOUNDS,
    NAMED_DESIGNS,
    UPPER_BOUNDS,
    Design,
    get_design,
    random_feasible_genes,
)
from fishfab.simulation import DEFAULT_PARAMETERS, evaluate_batch, fast, simulate
from fishfab.simulation.parameters import derived_parameters

#: Designs spread over Table 1 (SI genes): the stiffest corner (K_s 0.1, L 1 cm, H 0.3 cm, 5 Hz, PWR 1),
#: the softest large fin at low frequency, a mid-range fin, and the paper's best-energy design.
SPREAD = {
    "stiffest_corner": (5.0, 1.0, 0.01, 0.003, 0.1),
    "soft_large_slow": (0.5, 0.9, 0.04, 0.013, 5e-5),
    "mid_range": (2.5, 0.55, 0.025, 0.008, 0.05),
    "best_energy": tuple(get_design("best_energy").genes()),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SPREAD))
def test_fast_path_agrees_with_reference_within_one_percent(name):
    design = Design(*SPREAD[name], name=name)
    fast_speed = simulate(design).speed_m_s
    ref_speed = simulate(design, reference=True).speed_m_s
    assert ref_speed > 1e-3  # the fish actually swims (speeds of mm/s would make 1 % meaningless)
    assert fast_speed == pytest.approx(ref_speed, rel=0.01)


#: The designs the old default step (min(3.3 ms, stroke time / 8), BDF2) got most wrong in a random
#: check of 256 feasible designs (docs/model.md, section 8): narrow, stiff fins at low PWR, 3-4 % off.
#: Genes (SI): random_feasible_genes(128, seed=1)[45], (128, seed=2)[11], (128, seed=1)[28].
NARROW_STIFF_LOW_PWR = {
    "seed1_45": (4.87326, 0.253186, 0.0284134, 0.00338541, 0.00921689),
    "seed2_11": (1.55347, 0.108825, 0.034824, 0.00410368, 0.00579265),
    "seed1_28": (4.73984, 0.414446, 0.0326566, 0.00365399, 0.0166622),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(NARROW_STIFF_LOW_PWR))
def test_default_step_is_accurate_for_narrow_stiff_low_pwr_fins(name):
    from fishfab.simulation import reference
    prow = derived_parameters(np.array(NARROW_STIFF_LOW_PWR[name]), DEFAULT_PARAMETERS)
    n, h = fast.default_steps(prow, 10.0)
    s1, d1 = fast.speeds_serial(prow, h, n)
    h2, n2, k2, c2 = fast.refined_steps(prow, 10.0, 2)  # every step halved (windows' and coarse steps too)
    s2, d2 = fast.speeds_serial(prow, h2, n2, k2, coarse_m=c2)
    ref = reference.speed_m_s(prow[0], 10.0)
    assert not d1.any() and not d2.any() and ref > 1e-2  # swimmers (1.6-3.3 cm/s), not numerical residue
    assert s1[0] == pytest.approx(ref, rel=0.01)
    assert s2[0] == pytest.approx(s1[0], rel=0.01)


def test_ringing_windows_follow_the_first_mode():
    """With an underdamped first fin mode the sub-steps of the ringing windows resolve the ringing
    (h ω1 √(1 − ζ1²) <= RING_STEP_RAD, a whole number per whole step); the overdamped default model
    gets none. The compiled first-mode
    helper of the kernel and fin_first_mode agree, and both read the row's own densities."""
    genes = np.array([2.454769, 0.103563, 0.03368, 0.003752, 0.004002])
    ringing = DEFAULT_PARAMETERS.with_values(fin_damping_ratio=0.167)
    prow = derived_parameters(genes, ringing)
    w1, zeta = fast.fin_first_mode(prow)
    assert zeta[0] == pytest.approx(0.167)
    assert (w1[0], zeta[0]) == pytest.approx(fast._first_mode(prow[0]), rel=1e-12)
    h = fast.ring_step_s(prow)
    whole = fast.default_step_s(prow)
    k = fast.ring_substeps(prow, whole)
    wd = w1[0] * np.sqrt(1 - zeta[0] ** 2)
    assert k[0] > 1 and h[0] == pytest.approx(whole[0] / k[0])  # a whole number of sub-steps per step
    assert fast.RING_STEP_RAD * (k[0] - 1) / k[0] < h[0] * wd <= fast.RING_STEP_RAD
    calibrated = derived_parameters(genes, DEFAULT_PARAMETERS)
    assert fast.fin_first_mode(calibrated)[1][0] > 1 and np.isinf(fast.ring_step_s(calibrated)[0])
    heavy = derived_parameters(genes, ringing.with_values(fin_density_kg_m3=4 * 1150.0, water_density_kg_m3=2000.0))
    mu = ringing.fin_density_kg_m3 * genes[3] * ringing.fin_thickness_m + np.pi / 4 * 1000.0 * genes[3] ** 2
    mu_heavy = 4 * ringing.fin_density_kg_m3 * genes[3] * ringing.fin_thickness_m + np.pi / 4 * 2000.0 * genes[3] ** 2
    assert fast.fin_first_mode(heavy)[0][0] == pytest.approx(w1[0] * np.sqrt(mu / mu_heavy), rel=1e-12)


def test_halving_the_step_changes_speed_by_less_than_one_percent():
    genes = np.array(list(SPREAD.values()) + [d.genes() for d in NAMED_DESIGNS.values()]
                     + [(5.0, 0.5, 0.03, 0.005, 5e-5), (0.1, 0.1, 0.04, 0.013, 0.1)])
    prows = derived_parameters(genes, DEFAULT_PARAMETERS)
    n, h = fast.default_steps(prows, 10.0)
    s1, d1 = fast.speeds_serial(prows, h, n)
    h2, n2, k2, c2 = fast.refined_steps(prows, 10.0, 2)  # every step halved (windows' and coarse steps too)
    s2, d2 = fast.speeds_serial(prows, h2, n2, k2, coarse_m=c2)
    assert not d1.any() and not d2.any()
    assert np.all(np.abs(s1 / s2 - 1) < 0.01)


def test_evaluate_batch_matches_simulate_and_never_raises_inside_table_1():
    rng = np.random.default_rng(5)
    genes = rng.uniform(LOWER_BOUNDS, UPPER_BOUNDS, size=(6, 5))
    genes[0] = [5.0, 0.1, 0.01, 0.013, 0.1]  # breaks length >= 3 height: evaluated anyway
    res = evaluate_batch(genes)
    assert res.speed_m_s.shape == res.power_w.shape == res.diverged.shape == (6,)
    assert not res.diverged.any() and np.all(np.isfinite(res.speed_m_s))
    assert np.allclose(res.power_w, DEFAULT_PARAMETERS.max_power_w * genes[:, 1])
    one = simulate(Design.from_genes(genes[3]))
    assert res.speed_m_s[3] == pytest.approx(one.speed_m_s, rel=1e-12)
    serial = evaluate_batch(genes, parallel=False)
    assert np.array_equal(serial.speed_m_s, res.speed_m_s)


def test_evaluate_batch_flags_divergence_instead_of_returning_a_number():
    genes = np.array([get_design("best_speed").genes(), get_design("best_energy").genes()])
    unstable = DEFAULT_PARAMETERS.with_values(fin_damping_ratio=-2.0)  # negative damping: the fin blows up
    res = evaluate_batch(genes, params=unstable)
    assert res.diverged.all() and np.all(np.isnan(res.speed_m_s))


def test_evaluate_batch_rejects_malformed_genes():
    from fishfab.errors import DesignError
    with pytest.raises(DesignError, match="shape"):
        evaluate_batch(np.zeros((3, 4)))
    with pytest.raises(DesignError, match="greater than zero"):
        evaluate_batch([[1.0, 0.5, 0.0, 0.01, 1e-3]])


def _batch_in_worker(genes):
    return evaluate_batch(genes).speed_m_s


@pytest.mark.slow
def test_evaluate_batch_works_in_spawned_worker_processes():
    genes = random_feasible_genes(4, seed=3)
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        parts = list(pool.map(_batch_in_worker, [genes[:2], genes[2:]]))
    assert np.array_equal(np.concatenate(parts), evaluate_batch(genes).speed_m_s)


def test_power_of_the_named_designs_is_p_max_times_pwr():
    for d in NAMED_DESIGNS.values():
        assert simulate(d, duration_s=0.5).power_w == pytest.approx(0.24 * d.pwr)
    assert simulate(get_design("best_speed"), duration_s=0.5).power_w == pytest.approx(0.120, abs=0.010)


def test_bdf3_damping_factor_follows_the_slowest_of_bdf3s_roots_at_long_steps():
    """κ against an independent solve: numpy's roots of BDF3's characteristic polynomial, the slowest of
    the three (the principal root for light effective damping, a spurious one for heavier), and κ found
    by scanning and brentq; NaN exactly where no κ in [0.01, 0.999/ζ] exists."""
    from scipy.optimize import brentq

    def slowest(theta, ze):
        z = complex(-ze, math.sqrt(1.0 - ze * ze)) * theta
        return np.max(np.abs(np.roots([11.0 / 6.0 - z, -3.0, 1.5, -1.0 / 3.0])))

    checked = nan = 0
    for zeta in (0.05, 0.17, 0.29, 0.5):
        for theta in (0.2, 0.35, 0.7, 0.9, 1.0, 1.4, 1.75, 2.8, 5.6):
            f = lambda k: slowest(theta, k * zeta) - math.exp(-zeta * theta)
            ks = np.linspace(0.01, 0.999 / zeta, 400)
            vals = [f(k) for k in ks]
            roots = [brentq(f, a, b, xtol=1e-14) for a, b, fa, fb in zip(ks, ks[1:], vals, vals[1:]) if fa * fb < 0]
            kappa = fast.bdf3_damping_factor(theta, zeta)
            assert len(roots) <= 1
            if roots:
                assert kappa == pytest.approx(roots[0], rel=1e-9)
                checked += 1
            else:
                assert math.isnan(kappa)
                nan += 1
    assert checked > 20 and nan > 0
    # the fixed-point iteration on the principal root this replaced gave 1.18 here, inside [1, 1.6]
    assert fast.bdf3_damping_factor(1.4, 0.29) == pytest.approx(2.445, abs=1e-3) and 2.445 > fast.RING_KAPPA_MAX


@pytest.mark.parametrize("theta,zeta", [(0.2, 0.169), (0.2, 0.05), (0.1, 0.3), (0.3, 0.5)])
def test_bdf3_damping_factor_makes_bdf3_decay_like_the_exact_oscillator(theta, zeta):
    """BDF3 on x'' + 2κζω x' + ω² x = 0 (as a first-order system, h ω = theta) loses modal amplitude
    over six periods like the exact solution with ζ; without κ it keeps too much where the fin rings
    lightly (anti-dissipative near the imaginary axis)."""
    from scipy.linalg import expm
    kappa = fast.bdf3_damping_factor(theta, zeta)
    exact_A = np.array([[0.0, 1.0], [-1.0, -2 * zeta]])  # ω = 1, h = theta
    lam, vecs = np.linalg.eig(exact_A)
    left = np.linalg.inv(vecs)  # modal amplitudes c = V⁻¹ y: |c| decays as e^{-ζ t} exactly

    def modal_amplitude(ratio, steps):
        A = np.array([[0.0, 1.0], [-1.0, -2 * ratio * zeta]])
        inv = np.linalg.inv(np.eye(2) * 11 / 6 - theta * A)
        ys = [np.array([1.0, 0.0])]
        ys += [expm(A * theta) @ ys[0], expm(A * theta * 2) @ ys[0]]  # exact start values
        for _ in range(steps):
            ys.append(inv @ (3 * ys[-1] - 1.5 * ys[-2] + ys[-3] / 3))
        return abs((left @ ys[-1])[0]) / abs((left @ ys[0])[0])

    steps = int(round(6 * 2 * np.pi / theta))
    exact = np.exp(-zeta * theta * (steps + 2))
    assert modal_amplitude(kappa, steps) == pytest.approx(exact, rel=0.01)
    plain = modal_amplitude(1.0, steps)
    # lightly damped: BDF3 keeps too much amplitude (κ > 1); heavily damped at a coarser step, too little
    assert (plain > exact * 1.002) if kappa > 1.0 else (plain < exact)
    assert (kappa > 1.0) == (zeta < 0.4)
