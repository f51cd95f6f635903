"""`fishfab bench`: throughput and accuracy of the fast simulator against the paper's 0.5 s per run."""

from __future__ import annotations

from ._common import integer

#: The paper's cost of one 10-s simulation on one 2.4 GHz core [s] (section 2.2).
PAPER_SECONDS_PER_EVAL = 0.5
#: Seed of the random designs (uniform within Table 1, constraint respected).
BENCH_SEED = 2024


def register(subparsers) -> None:
    """Add the `bench` sub-parser."""
    p = subparsers.add_parser(
        "bench", help="benchmark the fast simulator: ms per 10-s run, runs/s, error vs the reference",
        description="Evaluate random designs drawn uniformly within paper Table 1 (fixed seed, fin constraint "
                    "respected) with the fast path and report CPU milliseconds per 10-s evaluation (one core, "
                    "after JIT warm-up), evaluations per second on all cores, the ratio to the paper's 0.5 s per "
                    "evaluation, and the largest relative speed difference between fast path and the Radau "
                    "reference over the first --reference-designs of them.")
    p.add_argument("--designs", type=integer, default=64, metavar="N", help="random designs for the timing (default 64)")
    p.add_argument("--reference-designs", type=integer, default=16, metavar="N",
                   help="designs also solved with the reference for the accuracy figure (default 16; 0 skips)")
    p.add_argument("--seed", type=integer, default=BENCH_SEED, help=f"seed of the random designs (default {BENCH_SEED})")
    # (the default lives in fishfab.studies.bench.REPEATS, which loads the simulator: not at parser build)
    p.add_argument("--repeats", type=integer, default=None, metavar="R",
                   help="timed passes over the designs per model; the CPU time reported is their median "
                        "(default 5; all of them in --json's ms_per_eval_passes)")
    from ._common import add_model_argument
    add_model_argument(p, default=None,
                       role="the fast path's cost and accuracy depend on it (a ringing fin needs finer steps); "
                            "default: each built-in model in one run, the first one's figures the top-level "
                            "ones of --json, all of them under by_model")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the benchmark; return the exit status."""
    from ..errors import DesignError
    from ..studies.bench import run_bench
    from ._common import model_from_args, print_json

    if args.seed < 0:
        raise DesignError(f"--seed must be a whole number >= 0, got {args.seed}")
    if args.designs < 1:
        raise DesignError(f"--designs must be at least 1, got {args.designs}")
    if args.repeats is not None and args.repeats < 1:
        raise DesignError(f"--repeats must be at least 1, got {args.repeats}")
    if not 0 <= args.reference_designs <= args.designs:
        raise DesignError(f"--reference-designs must lie in 0 to --designs ({args.designs}), "
                          f"got {args.reference_designs}")
    models = None if args.model is None else [model_from_args(args)]
    out = run_bench(args.designs, args.reference_designs, args.seed, progress=True, models=models,
                    repeats=args.repeats)  # tqdm: stderr
    if args.json:
        print_json(out)
        return 0
    print(f"fast path, {out['designs']} random designs (seed {out['seed']}), {out['threads']} threads:")
    for name, fig in out["by_model"].items():
        print(f"model {name} (steps {fig['min_dt_s']:g} to {fig['dt_s']:g} s):")
        print(f"  {fig['ms_per_eval']:.2f} ms CPU per 10-s evaluation (one core; median of {out['repeats']} passes, "
              f"fastest {fig['ms_per_eval_min']:.2f}); runs end periodic after "
              f"{100 * fig['simulated_fraction']:.0f} % of the time on average ({fig['ms_per_eval_whole_run']:.2f} ms "
              f"integrated to the end)")
        print(f"  {fig['assemblies_per_eval']:.0f} assemblies of the equations per evaluation "
              f"({fig['us_per_assembly']:.2f} µs CPU each in this run; the cost free of the machine's load)")
        print(f"  {fig['evals_per_s']:.1f} evaluations/s on {out['threads']} threads")
        print(f"  {fig['speedup_vs_paper']:.0f}x faster than the paper's {PAPER_SECONDS_PER_EVAL:g} s per evaluation")
        if fig["max_rel_error_vs_reference"] is not None:
            print(f"  largest relative speed difference fast vs reference over {out['reference_designs']} designs: "
                  f"{fig['max_rel_error_vs_reference']:.4f} ({fig['max_rel_error_vs_reference'] * 100:.2f} %)")
    return 0
