"""`fishfab simulate`: swim one design (named or explicit genes) and report speed [cm/s] and power [mW]."""

from __future__ import annotations

import math

from ._common import number


def register(subparsers) -> None:
    """Add the `simulate` sub-parser."""
    p = subparsers.add_parser(
        "simulate", help="simulate one design: speed (cm/s) and electrical power (mW)",
        description="Swim one fin design from rest for --duration seconds (default 10, as in the paper) and report "
                    "the speed over the second half (|r_CM(T) - r_CM(T/2)| / (T/2)) in cm/s and the average "
                    "electrical power P_max * PWR in mW. Choose a named design (paper Table 2) or give all five "
                    "genes. Lengths in cm, spring constant in N·m/rad.")
    from ._common import add_design_arguments
    add_design_arguments(p)
    p.add_argument("--duration", type=number, default=10.0, metavar="S", help="simulated time [s] (default 10; at most 60 unless --allow-out-of-range)")
    p.add_argument("--dt", type=number, default=None, metavar="S",
                   help="fixed step of the fast solver [s], at most 0.01 (default: 0.0033, or stroke time / 12 "
                        "for small fins whose stop-to-stop stroke is shorter, or less after each pulse edge and "
                        "impact for a fin whose first mode rings and for an overdamped one at a slow drive, and up "
                        "to 0.0099 where the fin's root is still; see docs/model.md, section 8); ignored with "
                        "--reference")
    p.add_argument("--reference", action="store_true",
                   help="use the scipy Radau reference solver (seconds per run) instead of the fast path")
    from ._common import add_model_argument
    add_model_argument(p, role="a model with a covariance (tank, a fitted file) adds a 90 %% speed interval")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--plot", metavar="FILE.png",
                   help="write a figure: trajectory, fin shapes over one drive period, speed over time")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the simulation the parsed arguments ask for; return the exit status."""
    from .. import units
    from ..designs import NAMED_DESIGN_NOTES
    from ..errors import DesignError
    from ..simulation import simulate
    from ._common import check_duration, design_from_args, model_from_args, print_json

    design = design_from_args(args)
    model = model_from_args(args)
    check_duration(args.duration, args.allow_out_of_range)
    if args.dt is not None and not (math.isfinite(args.dt) and 0 < args.dt <= min(0.01, args.duration / 2)):
        raise DesignError(f"--dt must lie in 0 to 0.01 s (and at most half of --duration); got {args.dt!r}")
    if args.plot:
        from ..fileio import check_output_file
        check_output_file(args.plot, (".png",), "--plot")  # before the simulation, not after it
    result = simulate(design, duration_s=args.duration, dt_s=args.dt, reference=args.reference,
                      record=bool(args.plot), model=model)
    interval = None
    if model.has_covariance:
        from ..fitting.intervals import speed_interval

        iv = speed_interval(model, design.genes(), duration_s=args.duration, dt_s=args.dt)
        if math.isfinite(iv.low_m_s[0]) and math.isfinite(iv.high_m_s[0]):
            interval = [units.m_s_to_cm_s(float(iv.low_m_s[0])), units.m_s_to_cm_s(float(iv.high_m_s[0]))]
    if args.plot:
        from ..plots.simulation import plot_simulation
        plot_simulation(result, args.plot)
    out = design.edge_dict()
    out.update({
        "speed_cm_s": units.m_s_to_cm_s(result.speed_m_s),
        "power_mw": units.w_to_mw(result.power_w),
        "duration_s": result.duration_s,
        "solver": result.solver,
        "model": result.model,
        "model_sha256": model.sha256,
        "dt_s": result.dt_s,
    })
    if interval is not None:
        out["speed_interval_cm_s"] = interval
    if args.plot:
        out["plot"] = str(args.plot)
    if args.json:
        print_json(out)
    else:
        print(f"design {design.label}: f {design.frequency_hz:g} Hz, PWR {design.pwr:g}, "
              f"length {units.m_to_cm(design.length_m):g} cm, height {units.m_to_cm(design.height_m):g} cm, "
              f"K_s {design.spring_nm_per_rad:g} N·m/rad")
        note = NAMED_DESIGN_NOTES.get(design.name or "")
        if note:
            print(f"  note: {note}")
        solver = "reference (Radau)" if args.reference else f"fast (step {result.dt_s:g} s)"
        solver += f", {model.label()} model"
        print(f"  speed {out['speed_cm_s']:.3f} cm/s over the last {result.duration_s / 2:g} s "
              f"of {result.duration_s:g} s, {solver}")
        if interval is not None:
            print(f"  90 % interval {interval[0]:.3f} to {interval[1]:.3f} cm/s from the model's coefficient "
                  "uncertainty (fast path, docs/model.md section 10)")
        print(f"  power {out['power_mw']:.1f} mW")
        if args.plot:
            print(f"  figure written to {args.plot}")
    return 0
