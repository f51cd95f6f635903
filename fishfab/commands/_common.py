"""Argument helpers shared by subcommands: design selection by name or explicit genes."""

from __future__ import annotations

import json
import sys

from ..designs import Design, get_design, validate, validate_named
from ..errors import DesignError


def add_design_arguments(parser, required: bool = True) -> None:
    """Add --design NAME or the explicit genes (--frequency HZ --pwr X --length CM --height CM --spring NM_PER_RAD)."""
    parser.add_argument("--design", metavar="NAME", help="a named design (paper Table 2): best_speed, best_energy, dominated, hand_chosen")
    parser.add_argument("--frequency", type=float, metavar="HZ", help="drive frequency [Hz], Table 1: 0.1 to 5")
    parser.add_argument("--pwr", type=float, metavar="X", help="pulse-width ratio [-], Table 1: 0.1 to 1")
    parser.add_argument("--length", type=float, metavar="CM", help="fin length [cm], Table 1: 1 to 4")
    parser.add_argument("--height", type=float, metavar="CM", help="fin height [cm], Table 1: 0.3 to 1.3")
    parser.add_argument("--spring", type=float, metavar="NM_PER_RAD", help="joint spring constant K_s [N·m/rad], Table 1: 5e-5 to 1e-1")
    parser.add_argument("--allow-out-of-range", action="store_true",
                        help="allow genes outside paper Table 1 and fins shorter than 3 x height (never non-physical values)")


GENE_ARGS = ("frequency", "pwr", "length", "height", "spring")


def design_from_args(args, require_constraint: bool = True) -> Design:
    """Return the validated Design chosen by --design or by the five explicit genes."""
    given = {k: getattr(args, k) for k in GENE_ARGS if getattr(args, k, None) is not None}
    if args.design and given:
        raise DesignError("give either --design NAME or the explicit genes, not both "
                          f"(got --design and --{', --'.join(given)})")
    if args.design:
        return validate_named(get_design(args.design))
    else:
        missing = [k for k in GENE_ARGS if k not in given]
        if len(missing) == len(GENE_ARGS):
            raise DesignError("choose a design: --design NAME, or all of --frequency --pwr --length --height --spring")
        if missing:
            raise DesignError(f"explicit genes need all five options; missing --{', --'.join(missing)}")
        design = Design.from_edge_units(given["frequency"], given["pwr"], given["length"], given["height"],
                                        given["spring"])
    return validate(design, allow_out_of_range=getattr(args, "allow_out_of_range", False),
                    require_constraint=require_constraint)


def print_json(obj) -> None:
    """Print obj as one JSON object on stdout."""
    json.dump(obj, sys.stdout, indent=2, sort_keys=False)
    sys.stdout.write("\n")
