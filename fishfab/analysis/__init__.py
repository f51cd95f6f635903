"""Analysis of evolution runs: pooled Pareto fronts, clusters, variance tests, hypervolume, sweeps, picks.

SI inside (speed [m/s], power [W], genes as fishfab.designs); summary.json and report.md are the
edges and use cm, cm/s, mW. Figures are in fishfab.plots.analysis.

    from fishfab.analysis import analyze_run, write_analysis, pick_from_run, run_sweep
    a = analyze_run("runs/small"); write_analysis(a, "runs/small/analysis")
    design = pick_from_run("runs/small", "knee")   # or max-speed, min-power, cluster=energy ...
"""

from .clusters import CLUSTER_NAMES, Clusters, cluster_front
from .history import REQUIRED_COLUMNS, check_history, load_run, usable
from .hypervolume import convergence, hypervolume, hypervolume_by_generation, reference_point
from .pareto import generation_snapshots, non_dominated_mask, pareto_optimal, pooled_front, replicate_front
from .picks import PICKS, knee_index, pick_from_history, pick_from_run, pick_row
from .report import summary, write_analysis
from .stats import (brown_forsythe_pairs, control_exceeds_morphology, controls_by_cluster, morphology_convergence,
                    normalised_genes)
from .study import RunAnalysis, analyze_history, analyze_run
from .sweep import SWEEP_PARAMS, Sweep, run_sweep, run_sweeps, sweep_values

__all__ = [
    "CLUSTER_NAMES", "Clusters", "cluster_front", "REQUIRED_COLUMNS", "check_history", "load_run", "usable",
    "convergence", "hypervolume", "hypervolume_by_generation", "reference_point", "generation_snapshots",
    "non_dominated_mask", "pareto_optimal", "pooled_front", "replicate_front", "PICKS", "knee_index",
    "pick_from_history", "pick_from_run", "pick_row", "summary", "write_analysis", "brown_forsythe_pairs",
    "control_exceeds_morphology", "controls_by_cluster", "morphology_convergence", "normalised_genes",
    "RunAnalysis", "analyze_history", "analyze_run", "SWEEP_PARAMS", "Sweep", "run_sweep", "run_sweeps",
    "sweep_values",
]
