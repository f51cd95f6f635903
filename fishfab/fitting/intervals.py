"""Prediction intervals from a model's coefficient uncertainty.

A fitted model carries the covariance C of the natural logs of its free coefficients and the
residual degrees of freedom ν of its fit. A speed interval is computed by sampling: draw S
coefficient sets x_s = x̂ + L z_s / sqrt(g_s / ν) (L L^T = C, z_s standard normal, g_s ~ χ²_ν: a
multivariate Student t, or normal when the scatter was assumed and ν is None), simulate every
design under every set in ONE batched evaluate_batch call (one parameter set per row), and take
the (1 - level)/2 and (1 + level)/2 quantiles of the simulated speeds. Diverged samples are
dropped (and counted). The point prediction stays the speed at x̂.

Speeds [m/s]; genes SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..simulation import Model, evaluate_batch
from ..simulation.parameters import ModelParameters

#: Level of every interval fishfab reports.
LEVEL = 0.90
#: Coefficient samples per prediction (the 5 % and 95 % quantiles of 128 samples move by about
#: 1-2 % of the interval's width from seed to seed).
N_SAMPLES = 128
#: An interval of at most this many simulations (one design's N_SAMPLES) runs on one thread
SERIAL_ROWS = 2 * N_SAMPLES
#: Seed of the samples: a prediction is reproducible.
SEED = 20240


@dataclass(frozen=True)
class SpeedInterval:
    """Per design: the interval's ends [m/s] (NaN without a covariance) and how many samples diverged."""

    low_m_s: np.ndarray
    high_m_s: np.ndarray
    diverged: np.ndarray
    samples: int
    level: float


def coefficient_samples(model: Model, n: int = N_SAMPLES, seed: int = SEED) -> list[ModelParameters]:
    """Return n ModelParameters drawn from the model's coefficient distribution (log-space
    multivariate t with the fit's dof, or normal when dof is None)."""
    if not model.has_covariance:
        raise ValueError(f"model {model.name} has no covariance, so no interval")
    rng = np.random.default_rng(seed)
    cov = model.covariance_matrix()
    vals, vecs = np.linalg.eigh(cov)
    root = vecs * np.sqrt(np.clip(vals, 0.0, None))
    z = rng.standard_normal((n, len(model.free))) @ root.T
    if model.dof is not None:
        z = z / np.sqrt(rng.chisquare(model.dof, size=(n, 1)) / model.dof)
    x0 = np.log([getattr(model.params, k) for k in model.free])
    return [model.params.with_values(**{k: float(math.exp(v)) for k, v in zip(model.free, x0 + dz)}) for dz in z]


def speed_interval(model: Model, genes, level: float = LEVEL, samples: int = N_SAMPLES, seed: int = SEED,
                   duration_s: float = 10.0, dt_s: float | None = None) -> SpeedInterval:
    """Return the level interval of the simulated speed of each design (genes (n, 5) [SI]) under the
    model's coefficient uncertainty, from `samples` coefficient sets in one batched simulation."""
    g = np.atleast_2d(np.asarray(genes, dtype=float))
    n = len(g)
    if not model.has_covariance:
        nan = np.full(n, np.nan)
        return SpeedInterval(nan, nan.copy(), np.zeros(n, dtype=int), 0, level)
    sets = coefficient_samples(model, samples, seed)
    rows = samples * n
    # one design's samples on one thread: the threaded kernel's first compilation (~5-9 s) would cost a
    # first `fishfab simulate --model tank` more than the threads save it (~0.3 s)
    res = evaluate_batch(np.tile(g, (samples, 1)), duration_s=duration_s, dt_s=dt_s,
                         params=[p for p in sets for _ in range(n)], parallel=None if rows > SERIAL_ROWS else False)
    s = np.asarray(res.speed_m_s, dtype=float).reshape(samples, n)
    q = [(1 - level) / 2, (1 + level) / 2]
    lo, hi = np.full(n, np.nan), np.full(n, np.nan)
    for i in range(n):
        ok = s[np.isfinite(s[:, i]), i]
        if len(ok) >= 2:
            lo[i], hi[i] = np.quantile(ok, q)
    return SpeedInterval(lo, hi, np.sum(~np.isfinite(s), axis=0), samples, level)


def speed_band_linear(model: Model, genes, speeds_m_s=None, level: float = LEVEL, duration_s: float = 10.0,
                      dt_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Return (low, high) [m/s] of the level band of each design's speed by linearisation (for
    sweeps, where sampling every grid point would cost S simulations each): the gradient g of log
    speed in the logs of the free coefficients by forward differences (fitting.fit.DIFF_STEP), all
    k + 1 parameter sets of all designs in one batched call; sd = sqrt(g C g^T); band =
    s exp(± q sd), q from Student's t with the model's dof (normal for None). NaN without a covariance."""
    from scipy import stats

    from .fit import DIFF_STEP

    g = np.atleast_2d(np.asarray(genes, dtype=float))
    n = len(g)
    if not model.has_covariance:
        return np.full(n, np.nan), np.full(n, np.nan)
    free = model.free
    x0 = np.log([getattr(model.params, k) for k in free])
    sets = [model.params] + [model.params.with_values(**{k: float(math.exp(x0[j] + DIFF_STEP))})
                             for j, k in enumerate(free)]
    # integrated to the end (periodic=False), as the fits' difference quotients are
    res = evaluate_batch(np.tile(g, (len(sets), 1)), duration_s=duration_s, dt_s=dt_s,
                         params=[p for p in sets for _ in range(n)], periodic=False)
    s = np.asarray(res.speed_m_s, dtype=float).reshape(len(sets), n)
    base = s[0] if speeds_m_s is None else np.asarray(speeds_m_s, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        grad = (np.log(s[1:]) - np.log(s[0])) / DIFF_STEP  # (k, n)
        sd = np.sqrt(np.einsum("in,ij,jn->n", grad, model.covariance_matrix(), grad))
    p = (1 + level) / 2
    q = stats.norm.ppf(p) if model.dof is None else stats.t.ppf(p, model.dof)
    return base * np.exp(-q * sd), base * np.exp(q * sd)
