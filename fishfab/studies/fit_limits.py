"""Why the paper's *simulated* Table 3 speeds are out of this model's reach (docs/model.md, section 7.2).

A research script: `python -m fishfab.studies.fit_limits` (5-10 minutes on 2 cores)
re-runs the studies behind section 7.2 and prints their tables. It widens the model in ways the
shipped kernels allow without recompiling, by editing the per-design kernel rows:

* actuator damping that grows with the fin, c_a(d, L) = c_a · (d / 1 cm)^a · (L / 3.8 cm)^b
  (a = 2, b = 3 is the fin's added-mass moment about the pivot, the "larger volume of water" of
  the paper's section 2.1);
* a multiplier on the actuator's effective inertia I_eff (the fin's added mass about the pivot);
* a multiplier on the joint springs (the fin as a whole stiffer than K_s says);
* the actuator torque.

Each study fits its free coefficients with scipy.optimize.least_squares from several random
starts (log residuals of the four Table 2 speeds, the paper's section 3 claims as penalties) and
reports the best. Speeds [m/s] inside; the printed tables are in cm/s.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from ..designs import NAMED_DESIGNS
from ..simulation import fast
from ..simulation.models import DEFAULT_PARAMETERS, PRIOR
from ..simulation.parameters import (
    CALIBRATED,
    I_CA,
    I_CJ,
    I_HEIGHT,
    I_IEFF,
    I_IMAG,
    I_KJ,
    I_LEN,
    derived_parameters,
)
from .paper_fits import claim_residuals, target_speeds

#: The four Table 2 designs, then the best-speed fin at PWR 0.1, 0.5, 0.9 (the section 3 claims).
NAMES = tuple(NAMED_DESIGNS)
#: Reference fin size [m] of the actuator-damping scaling (the best-speed fin).
REF_HEIGHT_M, REF_LENGTH_M = 0.01, 0.038

#: Coefficient -> (lower bound, upper bound) [SI or -]: the four calibrated ones within the
#: fits' own plausible ranges (simulation.models.PRIOR), then the widening knobs.
KNOBS = {
    **{k: PRIOR[k][1:] for k in CALIBRATED},
    "max_torque_nm": (3e-4, 1.5e-3),  # 'roughly 500 µN m' (paper section 2.1), ±a factor 2-3
    "inertia_scale": (0.3, 5.0),
    "stiffness_scale": (0.3, 100.0),
}
#: Knobs that edit kernel rows instead of ModelParameters fields.
ROW_KNOBS = ("inertia_scale", "stiffness_scale")


def study_genes() -> np.ndarray:
    """Return the (7, 5) SI genes: the four named designs, then best_speed at PWR 0.1, 0.5, 0.9."""
    g = np.array([NAMED_DESIGNS[k].genes() for k in NAMES])
    c = np.tile(NAMED_DESIGNS["best_speed"].genes(), (3, 1))
    c[:, 1] = (0.1, 0.5, 0.9)
    return np.vstack([g, c])


def kernel_rows(genes, values: dict, damping_exponents=(0.0, 0.0)) -> np.ndarray:
    """Return kernel rows for SI genes with the coefficients in `values` (ModelParameters fields and
    ROW_KNOBS), and actuator damping c_a · (d/d_ref)^a · (L/L_ref)^b for damping_exponents (a, b)."""
    fields = {k: v for k, v in values.items() if k not in ROW_KNOBS}
    p = derived_parameters(genes, DEFAULT_PARAMETERS.with_values(**fields))
    a, b = damping_exponents
    p[:, I_CA] *= (p[:, I_HEIGHT] / REF_HEIGHT_M) ** a * (p[:, I_LEN] / REF_LENGTH_M) ** b
    p[:, I_IEFF] = p[:, I_IMAG] + values.get("inertia_scale", 1.0) * (p[:, I_IEFF] - p[:, I_IMAG])
    k = values.get("stiffness_scale", 1.0)
    p[:, I_KJ] *= k
    p[:, I_CJ] *= math.sqrt(k)  # c_j = 2 zeta / omega_1 k_j with omega_1 ~ sqrt(k_j): keeps zeta
    return p


def speeds(values: dict, damping_exponents=(0.0, 0.0)) -> np.ndarray:
    """Return the 7 study speeds [m/s] (NaN where diverged) at the fast path's default steps, every run
    integrated to the end in whole steps (no periodic end, no coarse steps: the fit's
    difference quotients want smooth speeds; as evaluate_batch(..., periodic=False))."""
    p = kernel_rows(study_genes(), values, damping_exponents)
    n_steps, h = fast.default_steps(p, 10.0)
    s, div = fast.speeds_parallel(p, h, n_steps, periodic_tol=0.0, coarse_m=1)
    return np.where(div, np.nan, s)


def _residuals(z, free, fixed, damping_exponents, target):
    values = dict(fixed, **{k: float(math.exp(v)) for k, v in zip(free, z)})
    s = speeds(values, damping_exponents)
    s = np.where(np.isfinite(s) & (s > 0), s, 1e-6)
    r = list(np.log(s[:4] / target))
    r += [5.0 * c for c in claim_residuals(s[4], s[5], s[6])]  # the section 3 claims, weighted up
    return np.array(r)


def best_fit(free, fixed=None, damping_exponents=(0.0, 0.0), starts: int = 5, seed: int = 0,
             max_nfev: int = 50, target: str = "simulated"):
    """Fit the `free` coefficients (names of KNOBS) from `starts` random starts; return
    (values dict, speeds (7,) [m/s], cost)."""
    fixed = dict(fixed or {})
    lo = np.log([KNOBS[k][0] for k in free])
    hi = np.log([KNOBS[k][1] for k in free])
    tgt = target_speeds(NAMES, target)
    rng = np.random.default_rng(seed)
    best = None
    for _ in range(starts):
        o = least_squares(_residuals, rng.uniform(lo, hi), bounds=(lo, hi), diff_step=0.03, max_nfev=max_nfev,
                          args=(tuple(free), fixed, damping_exponents, tgt))
        if best is None or o.cost < best.cost:
            best = o
    values = dict(fixed, **{k: float(math.exp(v)) for k, v in zip(free, best.x)})
    return values, speeds(values, damping_exponents), float(best.cost)


def resonance_scan(ratios=(0.05, 0.15, 0.4), scales=(0.5, 1, 2, 4, 8, 20)):
    """Return rows (zeta_1, stiffness_scale, speeds (7,) [m/s]) over fin damping and stiffness."""
    rows = []
    for z in ratios:
        for k in scales:
            rows.append((z, k, speeds({"fin_damping_ratio": z, "stiffness_scale": k})))
    return rows


def _line(tag, s):
    tgt = target_speeds(NAMES, "simulated")
    err = " ".join(f"{100 * (a / b - 1):+5.0f}" for a, b in zip(s[:4], tgt))
    return (f"  {tag:38s} " + " ".join(f"{100 * x:5.2f}" for x in s[:4]) + f" | err % {err} | best_speed/best_energy "
            f"{s[0] / s[1]:.2f} (paper 3.91), dominated/best_speed {s[2] / s[0]:.2f} (paper 0.37)")


def main() -> None:  # pragma: no cover - a research script, exercised by hand
    base4 = list(CALIBRATED)
    print("speeds in cm/s: best_speed best_energy dominated hand_chosen (paper 8.6 2.2 3.2 2.7)")
    for tag, free, expo in (("4 coefficients, constant c_a", base4, (0.0, 0.0)),
                            ("4 coefficients, c_a ~ d^2 L^3", base4, (2.0, 3.0)),
                            ("4 coefficients, c_a ~ d L^4", base4, (1.0, 4.0)),
                            ("7 coefficients, c_a ~ d^2 L^3", list(KNOBS), (2.0, 3.0))):
        values, s, cost = best_fit(free, damping_exponents=expo)
        print(_line(tag, s) + f" | cost {cost:.3f}")
        print("    " + ", ".join(f"{k} {v:.3g}" for k, v in values.items()))
    print("fin damping ratio x joint stiffness scale (other coefficients as shipped):")
    for z, k, s in resonance_scan():
        print(_line(f"zeta_1 {z:<5g} stiffness x{k:<4g}", s))


if __name__ == "__main__":  # pragma: no cover
    main()
