"""Pareto fronts of a run: each replicate's front, the pooled final front, and the front by generation.

Objectives are speed [m/s] (maximised) and electrical power [W] (minimised); pymoo's minimisation
form is F = [-speed, power]. Non-dominated sorting is pymoo's.

Definitions (what paper fig. 9a shows):
- A replicate's *Pareto-optimal individuals* are the usable individuals (feasible, not diverged) it
  evaluated up to its last generation that no other usable individual *of the same replicate*
  dominates. NSGA-II is elitist, so this is the replicate's final first front; computing it from
  the whole history does not depend on how the runner stores its final population. An individual
  evaluated twice with identical genes (a clone: no duplicate elimination) counts once.
- The *pooled* Pareto-optimal set is the union over replicates. Some of its points are dominated by
  another replicate's points (the paper's "jitter" and the local-optimum cluster): the column
  `pooled_dominated` marks them (pooled non-dominated sort).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from ..designs import GENE_NAMES
from .history import usable


def objectives_min(speed_m_s, power_w) -> np.ndarray:
    """Return the (n, 2) minimisation objectives [-speed m/s, power W]."""
    return np.column_stack([-np.asarray(speed_m_s, float), np.asarray(power_w, float)])


def non_dominated_mask(speed_m_s, power_w) -> np.ndarray:
    """Return a bool mask of the points no other point dominates (faster-or-equal and cheaper-or-equal, one strictly)."""
    F = objectives_min(speed_m_s, power_w)
    mask = np.zeros(len(F), dtype=bool)
    if len(F):
        mask[NonDominatedSorting().do(F, only_non_dominated_front=True)] = True
    return mask


def _front_of(rows: pd.DataFrame) -> pd.DataFrame:
    rows = rows.drop_duplicates(subset=list(GENE_NAMES), keep="first")
    return rows.loc[non_dominated_mask(rows["speed_m_s"], rows["power_w"])]


def replicate_front(df: pd.DataFrame, replicate: int, up_to_generation: int | None = None) -> pd.DataFrame:
    """Return the rows of one replicate's Pareto-optimal individuals found up to a generation (default: all)."""
    rows = usable(df)
    rows = rows.loc[rows["replicate"] == replicate]
    if up_to_generation is not None:
        rows = rows.loc[rows["generation"] <= up_to_generation]
    return _front_of(rows)


def pareto_optimal(df: pd.DataFrame) -> pd.DataFrame:
    """Return the pooled Pareto-optimal individuals: every replicate's final front, stacked.

    Adds the column `pooled_dominated` (bool): dominated by some point of another replicate's front.
    Sorted by replicate, then speed.
    """
    rows = usable(df)
    fronts = [_front_of(group) for _, group in rows.groupby("replicate", sort=True)]
    if not fronts:
        out = rows.iloc[0:0].copy()
        out["pooled_dominated"] = pd.Series(dtype=bool)
        return out
    out = pd.concat(fronts)
    out = out.assign(pooled_dominated=~non_dominated_mask(out["speed_m_s"], out["power_w"]))
    return out.sort_values(["replicate", "speed_m_s"], kind="stable").reset_index(drop=True)


def pooled_front(df: pd.DataFrame) -> pd.DataFrame:
    """Return the pooled non-dominated front: Pareto-optimal individuals no other replicate dominates, by speed."""
    po = pareto_optimal(df)
    return po.loc[~po["pooled_dominated"]].sort_values("speed_m_s", kind="stable").reset_index(drop=True)


def snapshot_generations(n_generations: int, count: int = 6) -> list[int]:
    """Return up to `count` distinct generations from 1 to n_generations, evenly spaced (fig. 8 panels)."""
    if n_generations < 1:
        return []
    gens = np.unique(np.round(np.linspace(1, n_generations, min(count, n_generations))).astype(int))
    return [int(g) for g in gens]


def generation_snapshots(df: pd.DataFrame, replicate: int, generations) -> list[dict]:
    """Return, per requested generation g, the replicate's individuals evaluated at g and its front up to g.

    Each item: {"generation": g, "population": rows evaluated at g (usable only),
    "front": Pareto-optimal individuals found up to g}. Paper fig. 8.
    """
    rows = usable(df)
    rows = rows.loc[rows["replicate"] == replicate]
    out = []
    for g in generations:
        out.append({"generation": int(g),
                    "population": rows.loc[rows["generation"] == g],
                    "front": _front_of(rows.loc[rows["generation"] <= g]).sort_values("speed_m_s")})
    return out
