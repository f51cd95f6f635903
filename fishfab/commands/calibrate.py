"""`fishfab calibrate FILE.csv`: bench CSV -> per-specimen moduli, both fits, chosen model, calibration file, figure."""

from __future__ import annotations

import sys
from pathlib import Path

from .. import units

PLOT_FORMATS = ("png", "pdf", "svg")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate", help="bench CSV (cantilever tests) -> calibration file and fig. 16",
        description="Fit Young's modulus against t_inner from cantilever bench tests (paper section 4.1, eq. 7, "
                    "fig. 16): per replicate the least-squares slope of load against displacement, per specimen "
                    "the mean and sd of E over replicates, then the paper's best-fit line and the sandwich model "
                    "E = E_out + (E_in - E_out)(t/h)^3, chosen between by cross-validation. CSV units: mm and N "
                    "(schema in calibration_data/README.md). Writes the calibration file atomically.")
    p.add_argument("csv", metavar="FILE.csv", help="bench data, columns specimen, t_inner_mm, thickness_mm, width_mm, "
                                                   "length_mm, replicate, displacement_mm, load_N")
    p.add_argument("--out", metavar="FILE.json", default="calibration.json",
                   help="calibration file to write (default: calibration.json)")
    p.add_argument("--plot", metavar="FILE.png", help="also write fig. 16 with both fits (png, pdf or svg)")
    p.add_argument("--thickness", type=float, metavar="MM", default=None,
                   help="nominal laminate thickness h [mm] (default 1.2, paper fig. 14)")
    p.set_defaults(func=run)


def _table(cal) -> str:
    rows = [f"{'specimen':<10} {'t_inner mm':>10} {'E mean MPa':>12} {'E sd MPa':>10} {'sd %':>6} {'R^2 min':>9} {'reps':>4}"]
    for s in cal.specimens:
        e, sd = s.youngs_modulus_mean_pa, s.youngs_modulus_sd_pa
        rows.append(f"{s.specimen:<10} {units.m_to_mm(s.t_inner_m):>10.3f} {units.pa_to_mpa(e):>12.4g} "
                    f"{units.pa_to_mpa(sd):>10.3g} {100 * sd / e:>6.2f} {s.r_squared_min:>9.6f} {len(s.replicates):>4}")
    return "\n".join(rows)


def run(args) -> int:
    from ..errors import FishfabError
    from ..fileio import atomic_write
    from ..materials import FIN_THICKNESS_M, calibrate, read_bench_csv

    thickness_m = FIN_THICKNESS_M if args.thickness is None else units.mm_to_m(args.thickness)
    if not thickness_m > 0:
        raise FishfabError(f"--thickness {args.thickness:g} mm is not physical: it must be greater than zero")
    plot_fmt = None
    if args.plot:
        plot_fmt = Path(args.plot).suffix.lower().lstrip(".")
        if plot_fmt not in PLOT_FORMATS:
            raise FishfabError(f"--plot {args.plot}: unknown figure format {plot_fmt!r}; use .png, .pdf or .svg")
    if Path(args.out).resolve() == Path(args.csv).resolve():
        raise FishfabError(f"--out {args.out} is the input file; choose another name")

    bench = read_bench_csv(args.csv, nominal_thickness_m=thickness_m)
    cal = calibrate(bench, thickness_m=thickness_m)
    text = cal.to_json()
    figure = None
    if args.plot:  # render before writing anything, so a failure leaves no partial output
        from ..designs import NAMED_DESIGNS
        from ..materials import modulus_from_spring
        from ..plots.calibration import calibration_figure, figure_bytes
        required = {n: modulus_from_spring(d.spring_nm_per_rad, d.length_m, d.height_m, thickness_m)
                    for n, d in NAMED_DESIGNS.items()}
        figure = figure_bytes(calibration_figure(cal, designs=required), plot_fmt)

    if cal.generated:
        print(f"fishfab calibrate: warning: {bench.path} is GENERATED sample data, not measurements", file=sys.stderr)
    print(f"bench data: {bench.path} (sha256 {bench.sha256}), {len(bench.rows)} load points, "
          f"{len(cal.specimens)} specimens")
    print(_table(cal))
    print()
    print(cal.line.describe())
    print(cal.sandwich.describe())
    print(f"cross-validation ({cal.cv_method}):")
    for name, sc in cal.cv_scores.items():
        print(f"  {name:<9} RMS relative error {100 * sc.rms_relative_error:8.3f} %   RMS error "
              f"{units.pa_to_mpa(sc.rms_error_pa):10.4g} MPa   worst {100 * sc.max_relative_error:8.3f} %")
    print(f"chosen model: {cal.chosen_model}")
    atomic_write(args.out, text)
    print(f"wrote {args.out}")
    if figure is not None:
        atomic_write(args.plot, figure)
        print(f"wrote {args.plot}")
    return 0
