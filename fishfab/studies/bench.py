"""Benchmark of the fast path: CPU time per 10-s evaluation, throughput, accuracy against the reference,
for each built-in model (fishfab.simulation.models.MODELS) or one of them."""

from __future__ import annotations

import time

import numba
import numpy as np
from tqdm import tqdm

from ..designs import random_feasible_genes
from ..simulation import fast, reference
from ..simulation.models import MODELS, Model
from ..simulation.parameters import derived_parameters

#: The paper's cost of one 10-s simulation [s] (section 2.2).
PAPER_SECONDS_PER_EVAL = 0.5
#: Timed passes over the designs per model: ms_per_eval is their median (one pass on the shared 2-core
#: machine swung by ±25 % with its load; five take about 1.5 s per model)
REPEATS = 5


def bench_model(model: Model, genes: np.ndarray, n_reference: int, duration_s: float = 10.0,
                dt_s: float | None = None, progress: bool = True, repeats: int = REPEATS) -> dict:
    """Return the figures of one swimming model on the gene rows [SI]: ms_per_eval [ms CPU, one core; the
    median of `repeats` timed passes, all of them in ms_per_eval_passes, the fastest ms_per_eval_min],
    evals_per_s [1/s, all cores], speedup_vs_paper [-], max_rel_error_vs_reference [-] over the first
    n_reference rows (None when 0), their rel_errors_vs_reference, diverged count and the steps [s];
    ms_per_eval_whole_run [ms CPU] the same designs integrated to the end (fast.PERIODIC_TOL off), and
    simulated_fraction [-] the mean share of duration_s the runs integrated before their periodic end;
    assemblies_per_eval [-] (and _whole_run) the mean number of times the equations of motion were
    assembled and solved per 10-s evaluation (a step, a corrector pass or an impact each: fast.speeds_serial
    with_work), the cost free of the machine's load, and us_per_assembly [µs CPU] what one cost in this run."""
    n_designs = len(genes)
    prows = derived_parameters(genes, model.params)
    if dt_s is None:
        n_steps, h = fast.default_steps(prows, duration_s)
    else:
        n_steps, h = fast.n_steps_for(duration_s, dt_s)
    # JIT warm-up (compiled code is cached on disk, so this is usually a load)
    fast.speeds_serial(prows[:1], 1e-3, 4)
    fast.speeds_parallel(prows[:2], 1e-3, 4)
    passes = []
    for _ in range(max(1, repeats)):
        t0 = time.process_time()
        speed, div, t_run, work = fast.speeds_serial(prows, h, n_steps, with_time=True, with_work=True)
        passes.append(time.process_time() - t0)
    cpu = float(np.median(passes))
    # the same designs integrated to the end (no periodic end), for the ratio measured in this run
    t0 = time.process_time()
    _s, _d, work_whole = fast.speeds_serial(prows, h, n_steps, periodic_tol=0.0, with_work=True)
    cpu_whole = time.process_time() - t0
    t0 = time.perf_counter()
    fast.speeds_parallel(prows, h, n_steps)
    wall = time.perf_counter() - t0
    ms = 1e3 * cpu / n_designs * (10.0 / duration_s)
    out = {
        "ms_per_eval": ms,
        "ms_per_eval_min": 1e3 * min(passes) / n_designs * (10.0 / duration_s),
        "ms_per_eval_passes": [1e3 * c / n_designs * (10.0 / duration_s) for c in passes],
        "evals_per_s": n_designs / wall,
        "speedup_vs_paper": PAPER_SECONDS_PER_EVAL * 1e3 / ms,
        "ms_per_eval_whole_run": 1e3 * cpu_whole / n_designs * (10.0 / duration_s),
        "simulated_fraction": float(np.mean(t_run) / duration_s),
        "assemblies_per_eval": float(np.mean(work)) * (10.0 / duration_s),
        "assemblies_per_eval_whole_run": float(np.mean(work_whole)) * (10.0 / duration_s),
        "us_per_assembly": 1e6 * cpu / max(int(np.sum(work)), 1),
        "max_rel_error_vs_reference": None,
        "diverged": int(np.count_nonzero(div)),
        "dt_s": float(np.max(h)),
        "min_dt_s": float(np.min(h)),
        "model": model.name,
    }
    if n_reference:
        errors = []
        for i in tqdm(range(n_reference), desc=f"reference solves {model.name}", unit="design",
                      disable=not progress):
            ref = reference.speed_m_s(prows[i], duration_s)
            errors.append(abs(speed[i] - ref) / ref if ref > 0 else abs(speed[i] - ref))
        out["max_rel_error_vs_reference"] = float(np.max(errors))
        out["rel_errors_vs_reference"] = [float(e) for e in errors]
    return out


def run_bench(n_designs: int = 64, n_reference: int = 16, seed: int = 2024, duration_s: float = 10.0,
              dt_s: float | None = None, progress: bool = True, models: list[Model] | None = None,
              repeats: int | None = None) -> dict:
    """Return a dict of benchmark figures for the swimming models `models` (default: every built-in
    one, simulation.models.MODELS, in its order), on the same random designs: by_model {model name:
    figures of bench_model}, and at top level the figures of the first of them (the default model
    unless `models` says otherwise), its name as "model", and the inputs."""
    models = list(MODELS.values()) if models is None else list(models)
    repeats = max(1, REPEATS if repeats is None else repeats)
    genes = random_feasible_genes(n_designs, seed=seed)
    by_model = {m.name: bench_model(m, genes, n_reference, duration_s, dt_s, progress, repeats) for m in models}
    first = by_model[models[0].name]
    return {
        **first,
        "model": models[0].name,
        "by_model": by_model,
        "designs": n_designs,
        "reference_designs": n_reference,
        "seed": seed,
        "threads": numba.get_num_threads(),
        "repeats": repeats,
        "duration_s": duration_s,
    }
