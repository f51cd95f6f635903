"""Write tests/data/reference_speeds.json: Radau reference speeds of a few hard designs, with the genes,
the full model parameters and the duration that produced them (tests/simulation/test_accuracy.py
reads it; regenerate after a change of the equations or of a built-in model's coefficients):

    .venv/bin/python tests/data/make_reference_speeds.py
    .venv/bin/python tests/data/make_reference_speeds.py --table   # the stored table against the fast path

--table solves nothing with Radau: it prints, for each stored row, the reference speed and the fast
path's error at the default step, with every step halved and quartered (the ringing windows'
sub-steps too), the table of docs/model.md section 8.
"""

import json
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from fishfab.simulation import fast, reference
from fishfab.simulation.models import MODELS
from fishfab.simulation.parameters import derived_parameters

#: (case name, model, changed fields, genes [SI]: f [Hz], PWR, L [m], H [m], K_s [N·m/rad])
CASES = [
    ("stiffest_corner", "tank", {}, (5.0, 1.0, 0.01, 0.003, 0.1)),
    ("stiffest_corner", "paper", {}, (5.0, 1.0, 0.01, 0.003, 0.1)),
    ("ringing_narrow_stiff", "tank", {}, (2.454769, 0.103563, 0.03368, 0.003752, 0.004002)),
    ("ringing_bench8", "tank", {}, (1.69776, 0.56704, 0.027954, 0.003423, 0.024164)),
    ("ringing_narrow_stiff_zeta_0.17", "tank", {"fin_damping_ratio": 0.17},
     (2.454769, 0.103563, 0.03368, 0.003752, 0.004002)),
    ("zeta_0.05_mid", "tank", {"fin_damping_ratio": 0.05}, (2.5, 0.55, 0.025, 0.008, 0.05)),
    ("zeta_0.3_stiff", "tank", {"fin_damping_ratio": 0.3}, (3.0, 0.6, 0.015, 0.004, 0.03)),
    # slow drifting fish of the random check (step_check seed 2 #24, seed 3 #76): 0.16-0.18 Hz, under
    # 2 mm/s, where every event's error stays in the speed (the settle windows of docs/model.md section 8)
    ("slow_drifting_fish", "paper", {},
     (0.15764262778027002, 0.9033542889698238, 0.03869249540774887, 0.004702280834179911, 0.015402840851829103)),
    ("slow_fish_short_fin", "paper", {},
     (0.18234663766237494, 0.8362379347989242, 0.01967280253215034, 0.004018351005834647, 0.014971778108447116)),
]
#: the short solve a test recomputes (seconds), checking the stored table still matches the equations
SHORT_DURATION_S = 0.3


def main() -> None:
    rows = []
    for name, model, changes, genes in CASES:
        params = MODELS[model].params.with_values(**changes)
        p = derived_parameters(genes, params)[0]
        row = {"case": name, "model": model, "changes": changes, "genes_si": list(genes),
               "parameters": asdict(params), "duration_s": 10.0,
               "reference_speed_m_s": reference.speed_m_s(p, 10.0)}
        if name == "stiffest_corner" and model == "tank":
            row["short_duration_s"] = SHORT_DURATION_S
            row["short_reference_speed_m_s"] = reference.speed_m_s(p, SHORT_DURATION_S)
        print(name, model, row["reference_speed_m_s"])
        rows.append(row)
    path = Path(__file__).with_name("reference_speeds.json")
    path.write_text(json.dumps({"command": "python tests/data/make_reference_speeds.py", "rows": rows}, indent=1)
                    + "\n")


def table() -> None:
    """Print the stored reference speeds against the fast path (Markdown)."""
    from fishfab.simulation.parameters import ModelParameters

    rows = json.loads(Path(__file__).with_name("reference_speeds.json").read_text())["rows"]
    print("| case (model, ζ1) | reference (cm/s) | default step | every step / 2 | every step / 4 |")
    print("| --- | --- | --- | --- | --- |")
    for r in rows:
        prow = derived_parameters(np.array(r["genes_si"]), ModelParameters(**r["parameters"]))
        ref = r["reference_speed_m_s"]
        errs = []
        for m in (1, 2, 4):
            h, n, k, c = fast.refined_steps(prow, r["duration_s"], m)
            errs.append(100 * (fast.speeds_serial(prow, h, n, k, coarse_m=c)[0][0] / ref - 1))
        print(f"| {r['case']} ({r['model']}, {r['parameters']['fin_damping_ratio']:.3g}) | {100 * ref:.4f} | "
              + " | ".join(f"{e:+.2f} %" for e in errs) + " |")


if __name__ == "__main__":
    table() if "--table" in sys.argv[1:] else main()
