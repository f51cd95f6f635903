"""Prediction intervals: coefficient samples follow the covariance (normal, or Student t with the
fit's dof), one batched simulation gives every design's interval, and the linearised band agrees
with the sampled interval where the speed is smooth in the coefficients."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from fishfab.designs import get_design
from fishfab.fitting import intervals
from fishfab.fitting.modelfile import read_model_file
from fishfab.simulation import MODELS, simulate
from fishfab.simulation.parameters import CALIBRATED
from model_helpers import write_lab_model


def _lab(tmp_path, sd_log, dof):
    return read_model_file(write_lab_model(tmp_path / "lab.json", sd_log=sd_log, dof=dof))


@pytest.mark.parametrize("dof", [None, 5.0])
def test_samples_follow_the_covariance_in_log_space(tmp_path, dof):
    m = _lab(tmp_path, 0.2, dof)
    sets = intervals.coefficient_samples(m, 4000, seed=1)
    logs = np.log([[getattr(p, k) for k in CALIBRATED] for p in sets])
    centre = np.log([getattr(m.params, k) for k in CALIBRATED])
    np.testing.assert_allclose(np.median(logs, axis=0), centre, atol=0.02)
    # the variance of a multivariate t is nu / (nu - 2) times its scale matrix
    factor = 1.0 if dof is None else dof / (dof - 2)
    np.testing.assert_allclose(np.var(logs, axis=0), 0.04 * factor, rtol=0.12)
    q = np.quantile(logs[:, 0] - centre[0], 0.95) / 0.2
    expected = stats.norm.ppf(0.95) if dof is None else stats.t.ppf(0.95, dof)
    assert q == pytest.approx(expected, rel=0.08)
    assert sets[0].fin_thickness_m == m.params.fin_thickness_m  # only the free coefficients vary


def test_interval_brackets_the_point_shrinks_with_the_covariance_and_is_one_batch(tmp_path, monkeypatch):
    calls = []
    original = intervals.evaluate_batch
    monkeypatch.setattr(intervals, "evaluate_batch", lambda *a, **k: calls.append(len(a[0])) or original(*a, **k))
    genes = np.vstack([get_design("best_energy").genes(), get_design("hand_chosen").genes()])
    wide = intervals.speed_interval(_lab(tmp_path, 0.3, 20.0), genes, duration_s=2.0, samples=48)
    assert calls == [96]  # 48 coefficient sets x 2 designs, one call
    narrow = intervals.speed_interval(_lab(tmp_path, 0.03, 20.0), genes, duration_s=2.0, samples=48)
    model = _lab(tmp_path, 0.03, 20.0)
    for i, name in enumerate(("best_energy", "hand_chosen")):
        point = simulate(get_design(name), duration_s=2.0, model=model).speed_m_s
        assert narrow.low_m_s[i] < point < narrow.high_m_s[i]
        assert (narrow.high_m_s[i] - narrow.low_m_s[i]) < 0.3 * (wide.high_m_s[i] - wide.low_m_s[i])
    none = intervals.speed_interval(MODELS["paper"], genes, duration_s=2.0)
    assert np.isnan(none.low_m_s).all() and none.samples == 0


def test_one_designs_interval_runs_on_one_thread_and_many_on_all(tmp_path, monkeypatch):
    """A first `simulate --model tank` should not compile the threaded kernel for its 128 samples."""
    from fishfab.simulation import fast

    used = []
    for name in ("speeds_serial", "speeds_parallel"):
        original = getattr(fast, name)
        monkeypatch.setattr(fast, name, lambda *a, _o=original, _n=name, **k: used.append(_n) or _o(*a, **k))
    genes = get_design("best_energy").genes()
    intervals.speed_interval(MODELS["tank"], genes, duration_s=1.0, samples=intervals.N_SAMPLES)
    assert used == ["speeds_serial"]
    many = np.tile(genes, (3, 1))
    intervals.speed_interval(MODELS["tank"], many, duration_s=1.0, samples=intervals.N_SAMPLES)
    assert used[-1] == "speeds_parallel"


def test_linear_band_agrees_with_the_sampled_interval(tmp_path):
    model = _lab(tmp_path, 0.05, None)
    genes = get_design("hand_chosen").genes()
    lo, hi = intervals.speed_band_linear(model, genes, duration_s=2.0)
    iv = intervals.speed_interval(model, genes, duration_s=2.0, samples=256)
    width = iv.high_m_s[0] - iv.low_m_s[0]
    assert lo[0] == pytest.approx(iv.low_m_s[0], abs=0.15 * width)
    assert hi[0] == pytest.approx(iv.high_m_s[0], abs=0.15 * width)
    nan_lo, _ = intervals.speed_band_linear(MODELS["paper"], genes, duration_s=2.0)
    assert np.isnan(nan_lo).all()
