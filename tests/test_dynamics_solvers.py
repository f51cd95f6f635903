"""Fast path against the Radau reference, step convergence, the batch API, calibration and paper claims."""

import concurrent.futures
import multiprocessing

import numpy as np
import pytest

from fishfab.designs import (LOWER_BOUNDS, NAMED_DESIGNS, PAPER_RESULTS, UPPER_BOUNDS, Design, get_design,
                             random_feasible_genes)
from fishfab.dynamics import DEFAULT_PARAMETERS, evaluate_batch, simulate
from fishfab.dynamics import calibrate_model, fast
from fishfab.dynamics.parameters import derived_parameters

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


def test_halving_the_step_changes_speed_by_less_than_one_percent():
    genes = np.array(list(SPREAD.values()) + [d.genes() for d in NAMED_DESIGNS.values()]
                     + [(5.0, 0.5, 0.03, 0.005, 5e-5), (0.1, 0.1, 0.04, 0.013, 0.1)])
    prows = derived_parameters(genes)
    n, h = fast.default_steps(prows, 10.0)
    s1, d1 = fast.speeds_serial(prows, h, n)
    s2, d2 = fast.speeds_serial(prows, h / 2, 2 * n)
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


def test_calibrated_speeds_keep_the_papers_order():
    rows = calibrate_model.table()
    speeds = {name: model for name, _paper, model, _err, _kind in rows}
    paper = {k: v.simulated_speed_m_s for k, v in PAPER_RESULTS.items()}
    assert sorted(speeds, key=speeds.get) == sorted(paper, key=paper.get)
    # the calibrated coefficients are in their documented plausible ranges
    for k in calibrate_model.PRIOR:
        _est, lo, hi = calibrate_model.PRIOR[k]
        assert lo <= getattr(DEFAULT_PARAMETERS, k) <= hi


def test_tank_calibration_reproduces_the_measured_speeds_and_predicts_two_of_them():
    from fishfab.dynamics.parameters import TANK_PARAMETERS
    rows = calibrate_model.table(TANK_PARAMETERS, target="measured")
    for name, paper, model, err, _kind in rows:
        assert paper == pytest.approx(100 * PAPER_RESULTS[name].measured_speed_m_s)
        assert abs(err) < 6.0, (name, model, paper)  # docs/model.md 7.3: within 5 % (issue: 15 %)
    for k in calibrate_model.PRIOR:
        _est, lo, hi = calibrate_model.PRIOR[k]
        assert lo <= getattr(TANK_PARAMETERS, k) <= hi
    # the hold-out, from the *paper* calibration's coefficients (which never saw the tank speeds):
    # fitted on two designs only, the other two are predictions (docs: within 6 %; issue: 30 %)
    res = calibrate_model.fit(calibrate_model.FIT_DESIGNS, base=DEFAULT_PARAMETERS, target="measured", max_nfev=25)
    for name, _paper, _model, err, kind in calibrate_model.table(res.params, res.fitted_on, target="measured"):
        assert kind == ("fitted" if name in calibrate_model.FIT_DESIGNS else "predicted")
        assert abs(err) < (3.0 if kind == "fitted" else 8.0), (name, err)
    c = calibrate_model.claim_speeds(TANK_PARAMETERS)
    assert c[0.1] < 0.02 and c[0.1] < c[0.5] and c[0.9] < 1.10 * c[0.5]


def test_calibration_targets_are_checked():
    with pytest.raises(ValueError, match="simulated, measured"):
        calibrate_model.target_speeds(("best_speed",), "tank")


def test_paper_section3_claims_for_the_best_speed_fin():
    c = calibrate_model.claim_speeds(DEFAULT_PARAMETERS)
    assert c[0.1] < 0.02  # slower than 2 cm/s at PWR 0.1
    assert c[0.1] < c[0.5]  # speed rises with PWR from 0.1 to 0.5
    assert c[0.9] < 1.10 * c[0.5]  # less than 10 % more from 0.5 to 0.9
    g = np.tile(get_design("best_speed").genes(), (5, 1))
    g[:, 1] = [0.1, 0.2, 0.3, 0.4, 0.5]
    s = evaluate_batch(g).speed_m_s
    assert np.all(np.diff(s) > 0)


def test_power_of_the_named_designs_is_p_max_times_pwr():
    for d in NAMED_DESIGNS.values():
        assert simulate(d, duration_s=0.5).power_w == pytest.approx(0.24 * d.pwr)
    assert simulate(get_design("best_speed"), duration_s=0.5).power_w == pytest.approx(0.120, abs=0.010)


def test_calibration_limits_widens_the_model_only_where_asked():
    from fishfab.dynamics import calibration_limits as cl
    from fishfab.dynamics.parameters import I_CA, I_CJ, I_IEFF, I_IMAG, I_KJ
    g = cl.study_genes()
    base = derived_parameters(g)
    same = cl.kernel_rows(g, {})
    np.testing.assert_array_equal(same, base)
    p = cl.kernel_rows(g, {"stiffness_scale": 4.0, "inertia_scale": 2.0}, damping_exponents=(2.0, 3.0))
    dom = list(cl.NAMES).index("dominated")
    assert p[dom, I_CA] == pytest.approx(base[dom, I_CA] * 1.3 ** 2 * (3.9 / 3.8) ** 3)
    assert p[0, I_CA] == pytest.approx(base[0, I_CA])  # the reference fin keeps c_a
    np.testing.assert_allclose(p[:, I_KJ], 4 * base[:, I_KJ])
    # stiffer by 4 means omega_1 twice as high: c_j = 2 zeta / omega_1 k_j keeps the damping ratio
    np.testing.assert_allclose(p[:, I_CJ], 2 * base[:, I_CJ])
    np.testing.assert_allclose(p[:, I_IEFF] - p[:, I_IMAG], 2 * (base[:, I_IEFF] - base[:, I_IMAG]))
    # the study's shipped-model speeds are the calibration table's
    s = cl.speeds({})
    table = {row[0]: row[2] for row in calibrate_model.table()}
    np.testing.assert_allclose(100 * s[:4], [table[k] for k in cl.NAMES], rtol=1e-12)
