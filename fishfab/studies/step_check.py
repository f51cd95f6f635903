"""The random check of the fast path's default step (docs/model.md, section 8): random feasible
designs of Table 1, each swum with the fast path at its default step, at half that step, and with
the Radau reference; reports the relative speed differences [-].

    python -m fishfab.studies.step_check --model tank --n 128 --seeds 1 2 3 --cache build/step_check

`--model NAME` picks a built-in model (fishfab.simulation.models.MODELS; default "paper"). The
reference solves (2-20 s each) are cached per seed in CACHE/ref_<MODEL>_seed<S>_n<N>.npz (genes
[SI], speeds [m/s]; recomputed when the genes or the parameters differ), so re-running after a
change of fast.py costs seconds. `--set NAME=VALUE` changes a ModelParameters field of the model
(e.g. fin_damping_ratio=0.05, a more lightly damped fin) for both solvers.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import io
import json
import multiprocessing
from dataclasses import fields
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..designs import random_feasible_genes
from ..fileio import atomic_write
from ..simulation import fast, reference
from ..simulation.models import DEFAULT_PARAMETERS, MODELS
from ..simulation.parameters import ModelParameters, derived_parameters

#: A speed error above this [-] counts as a failure of the default step
TOLERANCE = 0.01


def _reference_speed(args):
    genes, params, duration_s = args
    try:
        return reference.speed_m_s(derived_parameters(genes, params)[0], duration_s)
    except RuntimeError:
        return float("nan")


def reference_speeds(genes, params: ModelParameters = DEFAULT_PARAMETERS, duration_s: float = 10.0,
                     cache: Path | None = None, jobs: int = 1, progress: bool = True) -> np.ndarray:
    """Return the Radau reference speed [m/s] of every gene row [SI] (NaN where the solver failed),
    read from / written to the npz file `cache` when given (reused only for identical genes,
    parameters and duration)."""
    genes = np.atleast_2d(np.asarray(genes, dtype=float))
    key = json.dumps({"params": {f.name: getattr(params, f.name) for f in fields(params)}, "duration_s": duration_s},
                     sort_keys=True)
    if cache is not None and Path(cache).exists():
        with np.load(cache) as old:
            if np.array_equal(old["genes"], genes) and str(old["key"]) == key:
                return old["speed_m_s"].copy()
    tasks = [(g, params, duration_s) for g in genes]
    if jobs > 1:
        with cf.ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            speeds = list(tqdm(pool.map(_reference_speed, tasks), total=len(tasks), desc="reference solves",
                               unit="design", disable=not progress))
    else:
        speeds = [_reference_speed(t) for t in tqdm(tasks, desc="reference solves", unit="design",
                                                    disable=not progress)]
    speeds = np.array(speeds, dtype=float)
    if cache is not None:
        buf = io.BytesIO()
        np.savez(buf, genes=genes, speed_m_s=speeds, key=np.array(key))
        atomic_write(cache, buf.getvalue())
    return speeds


def step_errors(genes, reference_m_s, params: ModelParameters = DEFAULT_PARAMETERS, duration_s: float = 10.0,
                periodic_tol: float | None = None, with_time: bool = False):
    """Return (error, halving, step [s]) per gene row: the fast path's relative speed difference from
    the reference at its default step, and the relative change when every step (the ringing windows'
    sub-steps too) is halved [-]; periodic_tol as for fast.speeds_serial (default fast.PERIODIC_TOL,
    0 integrates every run to the end). with_time=True adds the simulated time [s] each default-step
    run integrated before its periodic end."""
    prows = derived_parameters(genes, params)
    h, n, k, m = fast.refined_steps(prows, duration_s)
    s1, d1, t_run = fast.speeds_serial(prows, h, n, k, periodic_tol, with_time=True, coarse_m=m)
    # every step halved: the windows' sub-steps and the coarse steps too
    h2, n2, k2, m2 = fast.refined_steps(prows, duration_s, 2)
    s2, d2 = fast.speeds_serial(prows, h2, n2, k2, periodic_tol, coarse_m=m2)
    s1 = np.where(d1, np.nan, s1)
    s2 = np.where(d2, np.nan, s2)
    out = (s1 / reference_m_s - 1.0, s2 / s1 - 1.0, h)
    return (*out, t_run) if with_time else out


def summary(error, halving) -> dict:
    """Return max, 95th percentile and count above TOLERANCE of |error| and max |halving| (finite rows),
    and the number of rows left out (reference failed or fast path diverged)."""
    ok = np.isfinite(error) & np.isfinite(halving)
    a = np.abs(error[ok])
    return {"designs": int(ok.sum()), "left_out": int((~ok).sum()), "max_error": float(a.max()), "p95_error": float(np.percentile(a, 95)),
            "above_tolerance": int(np.sum(a > TOLERANCE)), "max_halving": float(np.max(np.abs(halving[ok])))}


def _parse_set(items, base: ModelParameters = DEFAULT_PARAMETERS) -> ModelParameters:
    names = {f.name: f for f in fields(ModelParameters)}
    changes = {}
    for item in items or []:
        name, _, value = item.partition("=")
        if name not in names or not value:
            raise SystemExit(f"step_check: error: --set expects NAME=VALUE with NAME one of {', '.join(names)}")
        kind = type(getattr(base, name))
        changes[name] = value if kind is str else kind(float(value))
    return base.with_values(**changes)


def main(argv=None) -> int:
    """Run the random check and print one line per seed (and the worst designs)."""
    p = argparse.ArgumentParser(prog="python -m fishfab.studies.step_check", description=__doc__.split("\n\n")[0])
    p.add_argument("--model", choices=list(MODELS), default=next(iter(MODELS)),
                   help=f"built-in model whose coefficients both solvers use (default {next(iter(MODELS))})")
    p.add_argument("--n", type=int, default=128, help="designs per seed (default 128)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2], help="random_feasible_genes seeds (default 1 2)")
    p.add_argument("--cache", type=Path, default=None, help="folder for the cached reference speeds")
    p.add_argument("--jobs", type=int, default=1, help="worker processes for the reference solves (default 1)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="change a model parameter (repeatable)")
    p.add_argument("--duration", type=float, default=10.0, metavar="S", help="simulated time [s] (default 10)")
    p.add_argument("--periodic-tol", type=float, default=fast.PERIODIC_TOL, metavar="TOL",
                   help=f"the fast path's periodic end (default {fast.PERIODIC_TOL:g}; 0 integrates every run to the end)")
    args = p.parse_args(argv)
    if not args.periodic_tol >= 0.0:
        raise SystemExit(f"step_check: error: --periodic-tol must be >= 0, got {args.periodic_tol}")
    params = _parse_set(args.set, MODELS[args.model].params)
    for seed in args.seeds:
        genes = random_feasible_genes(args.n, seed=seed)
        cache = None
        if args.cache is not None:
            tag = "".join("_" + s.replace("=", "") for s in args.set or [])
            cache = args.cache / f"ref_{args.model}_seed{seed}_n{args.n}{tag}.npz"
        ref = reference_speeds(genes, params, args.duration, cache, args.jobs)
        err, half, _h, t_run = step_errors(genes, ref, params, args.duration, args.periodic_tol, with_time=True)
        s = summary(err, half)
        print(f"{args.model} seed {seed}: {s['designs']} designs, |error| max {100 * s['max_error']:.2f} % "
              f"p95 {100 * s['p95_error']:.2f} %, {s['above_tolerance']} above {100 * TOLERANCE:g} %, "
              f"halving max {100 * s['max_halving']:.2f} %, {s['left_out']} left out, "
              f"{100 * np.mean(t_run) / args.duration:.0f} % of the time integrated (periodic tol {args.periodic_tol:g})")
        for i in np.argsort(-np.nan_to_num(np.abs(err), nan=-1.0))[:3]:
            print(f"  #{i} genes {np.round(genes[i], 6).tolist()} reference {100 * ref[i]:.3f} cm/s "
                  f"error {100 * err[i]:+.2f} % halving {100 * half[i]:+.2f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
