"""The fast path against stored Radau reference speeds of the hard designs: ringing (lightly damped)
fins of the tank model and of ζ1 = 0.05, 0.17 and 0.3, the stiffest corner of Table 1
(K_s 0.1 N·m/rad, 1 × 0.3 cm, 5 Hz, PWR 1), and two slow drifting fish of the default model (0.16-0.18 Hz,
under 2 mm/s: the settle windows). The table (tests/data/reference_speeds.json, written by
tests/data/make_reference_speeds.py) stores the genes and every model parameter that produced each
speed; a short solve is recomputed to check that it still matches the equations."""

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from fishfab.simulation import fast, reference
from fishfab.simulation.models import MODELS
from fishfab.simulation.parameters import ModelParameters, derived_parameters

TABLE = json.loads((Path(__file__).parents[1] / "data" / "reference_speeds.json").read_text())
ROWS = {f"{r['case']}-{r['model']}": r for r in TABLE["rows"]}


def _params(row) -> ModelParameters:
    params = ModelParameters(**row["parameters"])
    # the stored table belongs to the current built-in model: regenerate it when the model moves
    assert asdict(MODELS[row["model"]].params.with_values(**row["changes"])) == row["parameters"], (
        f"{row['case']}: model {row['model']!r} changed since the table was written; run {TABLE['command']}")
    return params


@pytest.mark.parametrize("key", list(ROWS))
def test_fast_path_is_within_one_percent_of_the_stored_reference(key):
    row = ROWS[key]
    prow = derived_parameters(np.array(row["genes_si"]), _params(row))
    n, h = fast.default_steps(prow, row["duration_s"])
    s1, d1 = fast.speeds_serial(prow, h, n)
    h2, n2, k2, c2 = fast.refined_steps(prow, row["duration_s"], 2)  # every step halved, windows' and coarse too
    s2, d2 = fast.speeds_serial(prow, h2, n2, k2, coarse_m=c2)
    ref = row["reference_speed_m_s"]
    # swimmers, not numerical residue (the slow drifting fish: 1.7-1.8 mm/s)
    assert not d1.any() and not d2.any() and ref > (1.5e-3 if row["case"].startswith("slow_") else 5e-3)
    assert s1[0] == pytest.approx(ref, rel=0.01)
    assert s2[0] == pytest.approx(s1[0], rel=0.01)


def test_lightly_damped_cases_are_in_the_table():
    zetas = sorted(r["parameters"]["fin_damping_ratio"] for r in TABLE["rows"])
    assert zetas[0] <= 0.05 and any(0.15 <= z <= 0.2 for z in zetas) and zetas[-1] > 1
    corner = ROWS["stiffest_corner-tank"]["genes_si"]
    assert corner == [5.0, 1.0, 0.01, 0.003, 0.1]


def test_a_short_reference_solve_reproduces_the_table():
    row = next(r for r in TABLE["rows"] if "short_duration_s" in r)
    prow = derived_parameters(np.array(row["genes_si"]), _params(row))[0]
    assert reference.speed_m_s(prow, row["short_duration_s"]) == pytest.approx(row["short_reference_speed_m_s"],
                                                                              rel=1e-6)
