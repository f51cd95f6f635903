"""Evolution: the paper's NSGA-II study (section 2.3) as replicates written into a run folder.

Three layers:

- `FinProblem`, a thin pymoo `Problem`: decode x into SI genes, evaluate the whole population in
  one call of `fishfab.dynamics.evaluate_batch`, fill F = [-speed, power] and G = 3*height - length
  (paper eq. 4; pymoo wants G <= 0). A simulation that diverged is made infeasible by adding
  `EvolutionConfig.diverged_penalty_m` to its constraint violation, so pymoo's constrained
  selection ranks it behind every feasible design without ever reading its objectives.
- `EvolutionConfig` (the paper's NSGA-II configuration, one comment per default) and
  `make_algorithm`; `advance_replicate` runs ONE generation of one replicate from a pickled pymoo
  algorithm and returns the evaluated batch plus the new pickled state. It touches no files, so it
  runs the same serially, in local processes or on a Dask worker.
- `run_study`, the driver: seeds replicates from the master seed, hands generations to a
  `fishfab.parallel.Runner`, and is the only writer of the run folder (fishfab.runs): after every
  generation it writes the history Parquet file, then the checkpoint, then the manifest, each
  atomically, so a run killed at any moment resumes from the last generation the manifest records
  and ends bit-identical to an uninterrupted run.

Units: genes SI in designs.GENE_NAMES order [Hz, -, m, m, N·m/rad]; speed [m/s]; power [W];
constraint violation [m]; durations [s].
"""

from __future__ import annotations

import fcntl
import pickle
import sys
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np
from pymoo.core.problem import Problem

from . import __version__, designs, runs
from .errors import FishfabError, RunFolderError

#: The fast simulator's largest accepted step [s] (fishfab.dynamics.fast.MAX_DT_S; checked before a run folder is made)
MAX_DT_S = 1.0e-2

MUTATION_READINGS = ("per-variable", "per-individual")
SPRING_SCALES = ("linear", "log")

#: Index of the spring-constant gene in GENE_NAMES.
SPRING_INDEX = designs.GENE_NAMES.index("spring_nm_per_rad")


#: Configuration keys newer than the first run-folder format, with the value runs without them used.
OPTIONAL_CONFIG_KEYS = {"calibration": runs.LEGACY_CALIBRATION}


@dataclass(frozen=True)
class EvolutionConfig:
    """Everything that determines a study's result; stored in the manifest, compared on --resume."""

    replicates: int = 25  # paper section 3: 25 replicate trials
    generations: int = 100  # paper 2.3: 100 generations, the initial population being generation 1
    pop_size: int = 64  # paper section 3: 64 individuals (100 x 64 = 6,400 evaluations per replicate)
    seed: int = 1  # master seed; replicate seeds come from numpy SeedSequence(seed).spawn(replicates)
    duration_s: float = 10.0  # paper 2.3: 10 s simulated per individual, fitness over the last 5 s
    dt_s: float | None = None  # simulator time step [s]; None = the simulator's own default
    crossover_prob: float = 0.9  # paper 2.3: crossover probability 90 % (per mating)
    crossover_eta: float = 20.0  # paper 2.3: SBX distribution index 20 (pymoo's NSGA2 default is 15)
    mutation_prob: float = 0.2  # paper 2.3: mutation probability 20 %, read as `mutation` says
    mutation_eta: float = 20.0  # paper 2.3: polynomial-mutation distribution index 20
    mutation: str = "per-variable"  # 20 % per gene (the usual NSGA-II reading) or "per-individual"
    spring_scale: str = "linear"  # K_s gene linear in N·m/rad (paper's wording) or "log" (log10 K_s)
    diverged_penalty_m: float = 1.0  # [m] added to the constraint violation of a diverged simulation (> 0.029 m, the largest geometric one)
    calibration: str = "paper"  # model coefficients: "paper" (fitted to its simulated speeds) or "tank" (docs/model.md 7)

    def validate(self) -> "EvolutionConfig":
        """Return self if every setting is in range, else raise FishfabError naming the setting."""
        def need(ok, name, text):
            if not ok:
                raise FishfabError(f"evolution setting {name} = {getattr(self, name)!r}: {text}")

        for name in ("replicates", "generations", "pop_size"):
            need(isinstance(getattr(self, name), int) and getattr(self, name) >= 1, name, "must be an integer >= 1")
        need(self.pop_size >= 2 and self.pop_size % 2 == 0, "pop_size", "must be an even integer >= 2 "
             "(SBX makes offspring in pairs)")
        need(isinstance(self.seed, int) and self.seed >= 0, "seed", "must be an integer >= 0")
        need(np.isfinite(self.duration_s) and self.duration_s > 0, "duration_s", "must be a duration > 0 s")
        need(self.dt_s is None or (np.isfinite(self.dt_s) and 0 < self.dt_s <= min(MAX_DT_S, self.duration_s / 2)),
             "dt_s", f"must be None or a time step in 0 to {MAX_DT_S:g} s (the simulator's limit) and at most half "
             "of duration_s")
        for name in ("crossover_prob", "mutation_prob"):
            need(0.0 <= getattr(self, name) <= 1.0, name, "must be a probability in 0 to 1")
        for name in ("crossover_eta", "mutation_eta"):
            need(getattr(self, name) > 0, name, "must be a distribution index > 0")
        need(self.mutation in MUTATION_READINGS, "mutation", f"must be one of {', '.join(MUTATION_READINGS)}")
        need(self.spring_scale in SPRING_SCALES, "spring_scale", f"must be one of {', '.join(SPRING_SCALES)}")
        need(self.diverged_penalty_m > 0, "diverged_penalty_m", "must be > 0 m")
        from .dynamics.parameters import CALIBRATIONS
        need(self.calibration in CALIBRATIONS, "calibration", f"must be one of {', '.join(CALIBRATIONS)}")
        return self

    def to_dict(self) -> dict:
        """Return the configuration as a JSON-ready dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict, where: str = "config") -> "EvolutionConfig":
        """Return the configuration stored in a manifest; unknown or missing keys raise RunFolderError."""
        names = {f.name for f in fields(cls)}
        data = {**OPTIONAL_CONFIG_KEYS, **data}  # keys added later; older run folders used their defaults
        unknown = sorted(set(data) - names)
        missing = sorted(names - set(data))
        if unknown or missing:
            raise RunFolderError(f"{where}: configuration keys do not match this fishfab "
                                 f"(unknown: {unknown or 'none'}, missing: {missing or 'none'})")
        try:
            return cls(**data).validate()
        except FishfabError as exc:
            raise RunFolderError(f"{where}: {exc}") from exc

    @property
    def evaluations(self) -> int:
        """Return the number of simulations of the whole study."""
        return self.replicates * self.generations * self.pop_size


def replicate_seeds(master_seed: int, replicates: int) -> list[int]:
    """Return one 63-bit integer seed per replicate from numpy SeedSequence(master_seed).spawn(replicates)."""
    children = np.random.SeedSequence(master_seed).spawn(replicates)
    return [int(c.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)) for c in children]


# ----------------------------------------------------------------------------------------------
# The pymoo problem
# ----------------------------------------------------------------------------------------------

class FinProblem(Problem):
    """pymoo Problem over the five fin genes: F = [-speed, power], G = [3*height - length] (+ divergence penalty).

    x is the gene vector in GENE_NAMES order, SI, except that with spring_scale "log" the last
    variable is log10(K_s / (N·m/rad)). `evaluate` is the batched simulator (default
    fishfab.dynamics.evaluate_batch); it is called once per population.
    """

    #: Class default, so a problem unpickled from a checkpoint written before this attribute existed
    #: (those runs all used the paper calibration) still has it.
    calibration = runs.LEGACY_CALIBRATION

    def __init__(self, spring_scale: str = "linear", duration_s: float = 10.0, dt_s: float | None = None,
                 diverged_penalty_m: float = 1.0, evaluate=None, calibration: str = "paper"):
        xl, xu = designs.LOWER_BOUNDS.copy(), designs.UPPER_BOUNDS.copy()
        if spring_scale == "log":
            xl[SPRING_INDEX], xu[SPRING_INDEX] = np.log10(xl[SPRING_INDEX]), np.log10(xu[SPRING_INDEX])
        elif spring_scale != "linear":
            raise FishfabError(f"spring_scale must be one of {', '.join(SPRING_SCALES)}, got {spring_scale!r}")
        super().__init__(n_var=len(designs.GENE_NAMES), n_obj=2, n_ieq_constr=1, xl=xl, xu=xu)
        self.spring_scale = spring_scale
        self.duration_s = float(duration_s)
        self.dt_s = dt_s
        self.diverged_penalty_m = float(diverged_penalty_m)
        self.evaluate_fn = evaluate  # None = fishfab.dynamics.evaluate_batch, looked up at call time
        from .dynamics.parameters import calibration_parameters
        calibration_parameters(calibration)  # refuses an unknown name, naming the known ones
        if evaluate is not None and calibration != "paper":
            raise FishfabError(f"calibration {calibration!r} applies to fishfab's own simulator; a replacement "
                               "evaluate function brings its own coefficients (leave calibration at 'paper')")
        self.calibration = calibration  # the default simulator's coefficients (parameters.CALIBRATIONS)

    def decode(self, X) -> np.ndarray:
        """Return the SI genes (n, 5) of pymoo variables X (n, 5)."""
        genes = np.array(X, dtype=float, copy=True, ndmin=2)
        if self.spring_scale == "log":
            genes[:, SPRING_INDEX] = 10.0 ** genes[:, SPRING_INDEX]
            # 10**log10(b) can miss the bound b by an ulp; keep the genes inside Table 1
            genes[:, SPRING_INDEX] = np.clip(genes[:, SPRING_INDEX], designs.LOWER_BOUNDS[SPRING_INDEX],
                                             designs.UPPER_BOUNDS[SPRING_INDEX])
        return genes

    def encode(self, genes) -> np.ndarray:
        """Return pymoo variables (n, 5) of SI genes (n, 5)."""
        X = np.array(genes, dtype=float, copy=True, ndmin=2)
        if self.spring_scale == "log":
            X[:, SPRING_INDEX] = np.log10(X[:, SPRING_INDEX])
        return X

    def simulate(self, genes: np.ndarray):
        """Return (speed [m/s], power [W], diverged) arrays for SI genes (n, 5), in one batched call."""
        if self.evaluate_fn is None:
            from .dynamics import evaluate_batch
            from .dynamics.parameters import calibration_parameters
            result = evaluate_batch(genes, duration_s=self.duration_s, dt_s=self.dt_s,
                                    params=calibration_parameters(self.calibration))
        else:  # a replacement simulator (tests, research) brings its own coefficients
            result = self.evaluate_fn(genes, duration_s=self.duration_s, dt_s=self.dt_s)
        speed = np.asarray(result.speed_m_s, dtype=float).reshape(-1)
        power = np.asarray(result.power_w, dtype=float).reshape(-1)
        diverged = np.asarray(result.diverged, dtype=bool).reshape(-1)
        if not speed.shape == power.shape == diverged.shape == (len(genes),):
            raise FishfabError(f"the simulator returned {speed.shape}, {power.shape}, {diverged.shape} values "
                               f"for {len(genes)} designs")
        # a non-finite objective is as unusable as a reported divergence
        diverged = diverged | ~np.isfinite(speed) | ~np.isfinite(power)
        return speed, power, diverged

    def _evaluate(self, X, out, *args, **kwargs):
        genes = self.decode(X)
        speed, power, diverged = self.simulate(genes)
        # the same tolerance as designs.satisfies_constraint: Table 2's "dominated" fin (L = 3 H exactly, which
        # is 7e-18 m in floating point) is feasible here as everywhere else
        geometric = designs.constraint_violation(genes) - designs.CONSTRAINT_TOLERANCE_M
        out["G"] = np.where(diverged, np.maximum(geometric, 0.0) + self.diverged_penalty_m, geometric)[:, None]
        # objectives of diverged designs are never compared (they are infeasible); keep them finite for pymoo
        out["F"] = np.column_stack([-np.where(diverged, 0.0, speed), np.where(diverged, 0.0, power)])
        # extra per-individual values; pymoo stores them on the population
        out["speed_m_s"], out["power_w"], out["diverged"] = speed, power, diverged.astype(float)


def make_problem(config: EvolutionConfig, evaluate=None) -> FinProblem:
    """Return the FinProblem of a configuration (evaluate None = fishfab.dynamics.evaluate_batch)."""
    return FinProblem(spring_scale=config.spring_scale, duration_s=config.duration_s, dt_s=config.dt_s,
                      diverged_penalty_m=config.diverged_penalty_m, evaluate=evaluate,
                      calibration=config.calibration)


def make_mutation(config: EvolutionConfig):
    """Return pymoo polynomial mutation for the configuration's reading of the mutation probability.

    per-variable: every offspring passes through PM and each gene mutates with mutation_prob
    (PM(prob=1, prob_var=mutation_prob)). per-individual: an offspring is mutated with probability
    mutation_prob, and then each gene with pymoo's default 1/n_var, at least one gene
    (PM(prob=mutation_prob, at_least_once=True)).
    """
    from pymoo.operators.mutation.pm import PM

    if config.mutation == "per-variable":
        return PM(prob=1.0, prob_var=config.mutation_prob, eta=config.mutation_eta)
    return PM(prob=config.mutation_prob, eta=config.mutation_eta, at_least_once=True)


def make_algorithm(config: EvolutionConfig, seed: int):
    """Return the paper's NSGA-II (unset-up pymoo NSGA2) for one replicate seeded with `seed`."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.operators.crossover.sbx import SBX

    return NSGA2(pop_size=config.pop_size,
                 crossover=SBX(prob=config.crossover_prob, eta=config.crossover_eta),
                 mutation=make_mutation(config),
                 eliminate_duplicates=False,  # classic NSGA-II keeps duplicates; pymoo removes them by default
                 seed=int(seed))


def batch_rank(F: np.ndarray, CV: np.ndarray) -> np.ndarray:
    """Return the constrained non-dominated rank (0 = first front) of each row of F (n, 2) with violation CV (n,).

    Deb's constrained domination, as pymoo's NSGA-II survival applies it: feasible rows (CV <= 0)
    are sorted into non-dominated fronts 0, 1, ... by F (minimised); infeasible rows come after
    the last feasible front, one rank per distinct constraint violation in increasing order (a
    smaller violation dominates a larger one; equal violations tie).
    """
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    F = np.asarray(F, dtype=float)
    CV = np.asarray(CV, dtype=float).reshape(-1)
    rank = np.empty(len(F), dtype=np.int64)
    feasible = np.flatnonzero(CV <= 0.0)
    n_fronts = 0
    if len(feasible):
        fronts = NonDominatedSorting().do(F[feasible])
        for k, front in enumerate(fronts):
            rank[feasible[front]] = k
        n_fronts = len(fronts)
    infeasible = np.flatnonzero(CV > 0.0)
    if len(infeasible):
        _, dense = np.unique(CV[infeasible], return_inverse=True)
        rank[infeasible] = n_fronts + dense.reshape(-1)
    return rank


# ----------------------------------------------------------------------------------------------
# One generation of one replicate (runs anywhere; touches no files)
# ----------------------------------------------------------------------------------------------

def advance_replicate(config_dict: dict, replicate: int, seed: int, state: bytes | None,
                      completed_generations: int, threads: int | None = None, evaluate=None) -> dict:
    """Run the next generation of one replicate and return its evaluated batch and new state.

    state is the pickled pymoo algorithm after `completed_generations` generations (None to start
    the replicate: generation 1 is the random initial population). Returns a dict with
    'replicate', 'generation' (1-based, just completed), 'columns' (history columns of the
    evaluated batch, SI), 'state' (pickled algorithm), 'finished' and 'compute_seconds'.
    """
    if threads is not None:
        from .parallel import limit_threads

        limit_threads(threads)
    config = EvolutionConfig(**config_dict)
    start = time.perf_counter()
    if state is None:
        if completed_generations != 0:
            raise RunFolderError(f"replicate {replicate}: no checkpoint although {completed_generations} "
                                 "generations are recorded")
        algorithm = make_algorithm(config, seed)
        algorithm.setup(make_problem(config, evaluate), termination=("n_gen", config.generations))
    else:
        algorithm = pickle.loads(state)  # bytes this run wrote (sha256-checked by the driver)
        expected = completed_generations + 1
        if (not isinstance(getattr(algorithm, "problem", None), FinProblem)
                or getattr(algorithm, "seed", None) != seed or getattr(algorithm, "n_iter", None) != expected
                or getattr(algorithm, "pop_size", None) != config.pop_size):
            raise RunFolderError(
                f"checkpoint of replicate {replicate} does not match the manifest: it holds seed "
                f"{getattr(algorithm, 'seed', None)}, next generation {getattr(algorithm, 'n_iter', None)}, "
                f"pop size {getattr(algorithm, 'pop_size', None)}; expected {seed}, {expected}, {config.pop_size}")
        if evaluate is not None:  # re-attach the simulator to the checkpoint's own problem
            algorithm.problem.evaluate_fn = evaluate
    generation = int(algorithm.n_iter) if algorithm.is_initialized else 1
    infills = algorithm.ask()
    algorithm.evaluator.eval(algorithm.problem, infills, algorithm=algorithm)
    X, F, CV = infills.get("X", "F", "CV")
    speed, power, diverged = infills.get("speed_m_s", "power_w", "diverged")
    algorithm.tell(infills=infills)
    genes = algorithm.problem.decode(X)
    cv = CV.reshape(-1).astype(float)
    columns = {
        "individual": np.arange(len(X), dtype=np.int64),
        **{name: genes[:, i] for i, name in enumerate(designs.GENE_NAMES)},
        "speed_m_s": np.asarray(speed, dtype=float).reshape(-1),
        "power_w": np.asarray(power, dtype=float).reshape(-1),
        "constraint_violation": cv,
        "feasible": cv <= 0.0,
        "diverged": np.asarray(diverged, dtype=float).reshape(-1) > 0.5,
        "rank": batch_rank(F, cv),
    }
    return {"replicate": replicate, "generation": generation, "columns": columns,
            "state": pickle.dumps(algorithm, protocol=pickle.HIGHEST_PROTOCOL),
            "finished": generation >= config.generations, "compute_seconds": time.perf_counter() - start}


# ----------------------------------------------------------------------------------------------
# The driver
# ----------------------------------------------------------------------------------------------

#: Simulated time [s] of the probe behind simulator_fingerprint (short: it runs at every start and resume).
FINGERPRINT_DURATION_S = 1.0


def simulator_fingerprint(config: EvolutionConfig, evaluate=None) -> str:
    """Return a sha256 of what the simulator gives for the named designs (paper Table 2) under config.

    Stored in the manifest and checked on resume: a model or parameter change since the run
    started would make the resumed generations differ from an uninterrupted run.
    """
    problem = make_problem(replace(config, duration_s=min(config.duration_s, FINGERPRINT_DURATION_S)), evaluate)
    genes = np.vstack([d.genes() for d in designs.NAMED_DESIGNS.values()])
    speed, power, diverged = problem.simulate(genes)
    payload = np.concatenate([speed, power, diverged.astype(float)]).astype("<f8").tobytes()
    return runs.sha256_hex(payload)


def new_manifest(config: EvolutionConfig, fingerprint: str | None = None) -> dict:
    """Return the manifest of a run that has not started a generation yet."""
    now = runs.utc_now()
    seeds = replicate_seeds(config.seed, config.replicates)
    return {
        "format_version": runs.RUN_FORMAT_VERSION,
        "fishfab_version": __version__,
        "kind": "fishfab evolution run (NSGA-II, pymoo)",
        "config": config.to_dict(),
        "seeds": seeds,
        "seed_derivation": f"numpy.random.SeedSequence({config.seed}).spawn({config.replicates}), "
                           "each child's generate_state(1, uint64) >> 1",
        "objectives": {"speed_m_s": "maximised (pymoo minimises -speed)", "power_w": "minimised"},
        "constraint": "3 * height_m - length_m <= 0 (paper eq. 4); diverged simulations get "
                      f"+{config.diverged_penalty_m} m of constraint violation",
        "gene_names": list(designs.GENE_NAMES),
        "simulator_fingerprint": fingerprint,
        "finished": False,
        "replicates": [{"replicate": r, "seed": s, "completed_generations": 0, "finished": False,
                        "checkpoint": None, "checkpoint_sha256": None, "evaluations": 0, "diverged": 0,
                        "compute_seconds": 0.0} for r, s in enumerate(seeds)],
        "timings": {"started_utc": now, "updated_utc": now, "finished_utc": None, "wall_seconds": 0.0,
                    "compute_seconds": 0.0, "sessions": []},
    }


def _folder_is_empty(path: Path) -> bool:
    return not any(p.name != runs.LOCK_NAME for p in path.iterdir())


class _RunLock:
    """An exclusive advisory lock on run_dir/.lock, so two evolve processes never write one folder."""

    def __init__(self, run_dir: Path):
        self.path = run_dir / runs.LOCK_NAME
        self.fh = None

    def __enter__(self):
        self.fh = open(self.path, "a+", encoding="utf-8")
        try:
            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.fh.close()
            raise RunFolderError(f"run folder {self.path.parent} is in use by another fishfab evolve process "
                                 f"(lock {self.path})") from None
        return self

    def __exit__(self, *exc):
        fcntl.flock(self.fh.fileno(), fcntl.LOCK_UN)
        self.fh.close()
        return False


def compare_configs(stored: EvolutionConfig, requested: dict) -> list[str]:
    """Return 'name: stored X, requested Y' for every explicitly requested setting that differs from the stored one."""
    diffs = []
    for name, value in requested.items():
        if value is not None and getattr(stored, name) != value:
            diffs.append(f"{name}: run has {getattr(stored, name)!r}, requested {value!r}")
    return diffs


@dataclass
class StudyOutcome:
    """What run_study did: the final manifest, whether it had anything to do, and its wall time [s]."""

    manifest: dict
    already_finished: bool
    wall_seconds: float


def run_study(out_dir, config: EvolutionConfig | None = None, resume: bool = False, runner=None,
              requested: dict | None = None, progress: bool = True, evaluate=None,
              stop_after: int | None = None) -> StudyOutcome:
    """Run (or resume) an evolution study into run folder out_dir; return a StudyOutcome.

    Fresh run: out_dir must be missing or empty, config is the configuration. Resume: the
    manifest's configuration is used; `requested` (setting -> value, None = not given) must agree
    with it, else RunFolderError. runner is a fishfab.parallel.Runner (default: serial in this
    process). evaluate replaces fishfab.dynamics.evaluate_batch (it must be importable by the
    workers). stop_after ends the session after that many generations in total have been written
    (for tests and for splitting a long study); the folder is left resumable.
    """
    from .parallel import SerialRunner

    out = Path(out_dir)
    if resume:
        if not out.exists():
            raise RunFolderError(f"cannot resume: run folder {out} does not exist (start it without --resume)")
        manifest = runs.load_manifest(out)
        stored = EvolutionConfig.from_dict(manifest["config"], where=f"{runs.manifest_path(out)} config")
        diffs = compare_configs(stored, dict(requested or {}))
        if config is not None:
            diffs += compare_configs(stored, config.to_dict())
        if diffs:
            raise RunFolderError(f"cannot resume {out} with different settings ({'; '.join(diffs)}); "
                                 f"drop those options or start a new run folder")
        if manifest["seeds"] != replicate_seeds(stored.seed, stored.replicates):
            raise RunFolderError(f"{runs.manifest_path(out)}: 'seeds' do not follow from config.seed "
                                 f"{stored.seed}; the manifest was edited or is corrupt")
        config = stored
        if runs.is_finished(manifest):
            return StudyOutcome(manifest, already_finished=True, wall_seconds=0.0)
    else:
        if config is None:
            raise FishfabError("run_study needs a configuration for a new run")
        config.validate()
        if out.exists():
            if not out.is_dir():
                raise RunFolderError(f"--out {out} exists and is not a directory")
            if not _folder_is_empty(out):
                hint = " (it is a run folder: add --resume to continue it)" if runs.manifest_path(out).exists() else ""
                raise RunFolderError(f"--out {out} exists and is not empty{hint}; choose a new folder")
        out.mkdir(parents=True, exist_ok=True)
        manifest = None

    runner = runner or SerialRunner()
    task_threads = None if isinstance(runner, SerialRunner) else 1
    with _RunLock(out):
        fingerprint = simulator_fingerprint(config, evaluate)
        if manifest is None:
            manifest = new_manifest(config, fingerprint)
            runs.write_manifest(out, manifest)
        else:
            manifest = runs.load_manifest(out)  # re-read under the lock
            if manifest.get("simulator_fingerprint") != fingerprint:
                raise RunFolderError(
                    f"cannot resume {out}: the simulator now gives different results for the named designs than "
                    f"when this run started (fingerprint {fingerprint[:12]}... vs "
                    f"{str(manifest.get('simulator_fingerprint'))[:12]}... in {runs.manifest_path(out)}); resuming "
                    f"would mix two models in one study, so start a new run folder")
        return _drive(out, config, manifest, runner, task_threads, progress, evaluate, stop_after)


def _drive(out: Path, config: EvolutionConfig, manifest: dict, runner, task_threads, progress, evaluate,
           stop_after) -> StudyOutcome:
    from tqdm import tqdm

    t0 = time.perf_counter()
    timings = manifest["timings"]
    wall_before = float(timings.get("wall_seconds", 0.0))
    session = {"started_utc": runs.utc_now(), "wall_seconds": 0.0, "runner": runner.description,
               "fishfab_version": __version__, "generations_written": 0}
    timings["sessions"].append(session)
    config_dict = config.to_dict()
    entries = manifest["replicates"]

    # verify every checkpoint before any work starts, so a corrupt one fails fast
    states = {}
    for entry in entries:
        if not entry["finished"]:
            states[entry["replicate"]] = (runs.read_checkpoint(out, entry) if entry["completed_generations"] > 0
                                          else None)
    runs.remove_temporaries(out)  # half-written files of a killed session

    total = config.replicates * config.generations
    done_before = sum(e["completed_generations"] for e in entries)
    bar = tqdm(total=total, initial=done_before, unit="gen", desc=f"evolve {out.name}",
               disable=not progress, file=sys.stderr, dynamic_ncols=True, smoothing=0.05)
    pending = {}
    written = 0

    def submit(r):
        entry = entries[r]
        fut = runner.submit(advance_replicate, config_dict, r, entry["seed"], states.pop(r),
                            entry["completed_generations"], task_threads, evaluate)
        pending[fut] = r

    try:
        for r in sorted(states):
            if stop_after is not None and len(pending) >= stop_after:
                break
            submit(r)
        while pending:
            for fut in sorted(runner.wait_first(pending), key=lambda f: pending[f]):
                r = pending.pop(fut)
                result = fut.result()
                entry = entries[r]
                g = result["generation"]
                if g != entry["completed_generations"] + 1:  # pragma: no cover - guarded by advance_replicate
                    raise RunFolderError(f"replicate {r}: got generation {g} after {entry['completed_generations']}")
                # order matters for crash safety: history, then checkpoint, then the manifest that vouches for both
                runs.write_generation(out, r, g, result["columns"])
                rel, digest = runs.write_checkpoint(out, r, g, result["state"])
                entry.update(completed_generations=g, finished=bool(result["finished"]), checkpoint=rel,
                             checkpoint_sha256=digest,
                             evaluations=entry["evaluations"] + len(result["columns"]["individual"]),
                             diverged=entry["diverged"] + int(np.count_nonzero(result["columns"]["diverged"])),
                             compute_seconds=entry["compute_seconds"] + result["compute_seconds"])
                written += 1
                session["generations_written"] = written
                session["wall_seconds"] = round(time.perf_counter() - t0, 3)
                timings["wall_seconds"] = round(wall_before + session["wall_seconds"], 3)
                timings["compute_seconds"] = round(sum(e["compute_seconds"] for e in entries), 3)
                timings["updated_utc"] = runs.utc_now()
                manifest["finished"] = runs.is_finished(manifest)
                if manifest["finished"]:
                    timings["finished_utc"] = timings["updated_utc"]
                runs.write_manifest(out, manifest)
                runs.remove_stale_checkpoints(out, r, keep=rel)
                bar.update(1)
                if not entry["finished"] and (stop_after is None or written + len(pending) < stop_after):
                    states[r] = result["state"]
                    submit(r)
    finally:
        bar.close()
    return StudyOutcome(manifest, already_finished=False, wall_seconds=time.perf_counter() - t0)
