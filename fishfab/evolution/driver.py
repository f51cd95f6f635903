"""The evolution driver: seeds replicates from the master seed, hands generations to a
`fishfab.evolution.backends.Runner`, and is the only writer of the run folder
(fishfab.evolution.runfolder): after every generation it writes the history Parquet file, then the
checkpoint, then the manifest (which records the sha256 and row count of the one and the sha256 of
the other), each atomically, so a run killed at any moment resumes from the last generation the
manifest records and ends bit-identical to an uninterrupted run. A resume verifies every committed
history file and every checkpoint before any work starts.

Units: genes SI in designs.GENE_NAMES order [Hz, -, m, m, N·m/rad]; speed [m/s]; power [W];
constraint violation [m]; durations [s].
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .. import __version__, designs
from ..errors import FishfabError, RunFolderError
from ..fileio import read_bytes
from ..simulation import fast
from . import runfolder as runs
from .backends import SerialRunner
from .config import EvolutionConfig, replicate_seeds
from .lock import RunLock, folder_is_empty
from .problem import make_problem
from .state import decode_state
from .stepping import advance_replicate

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
    # the fast path's periodic end acts only after seconds, which the short probe does not reach (its
    # coarse steps and windows' stages are in the same settings)
    payload = np.concatenate([speed, power, diverged.astype(float), fast.periodic_settings()]).astype("<f8").tobytes()
    return runs.sha256_hex(payload)


def model_record(config: EvolutionConfig, source: str | None = None) -> dict:
    """Return the manifest's "model" entry: the model's name, the file-model's copy in the run folder
    and its sha256 (None for a built-in model), and the path it was copied from."""
    is_file = config.model_sha256 is not None
    return {"name": config.model, "file": runs.MODEL_COPY_NAME if is_file else None,
            "sha256": config.model_sha256, "copied_from": source if is_file else None}


def new_manifest(config: EvolutionConfig, fingerprint: str | None = None, model_source: str | None = None) -> dict:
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
        "model": model_record(config, model_source),
        "simulator_fingerprint": fingerprint,
        "finished": False,
        "replicates": [{"replicate": r, "seed": s, "completed_generations": 0, "finished": False,
                        "checkpoint": None, "checkpoint_sha256": None, "history_sha256": [], "history_rows": [],
                        "evaluations": 0, "diverged": 0, "compute_seconds": 0.0} for r, s in enumerate(seeds)],
        "timings": {"started_utc": now, "updated_utc": now, "finished_utc": None, "wall_seconds": 0.0,
                    "compute_seconds": 0.0, "sessions": []},
    }


def check_checkpoint(payload: bytes, entry: dict) -> None:
    """Raise RunFolderError unless checkpoint bytes decode to the state the manifest entry describes."""
    r = entry["replicate"]
    state = decode_state(payload, f"checkpoint {entry.get('checkpoint')} of replicate {r}")
    expected = (r, entry["seed"], entry["completed_generations"])
    if (state.replicate, state.seed, state.completed_generations) != expected:
        raise RunFolderError(f"checkpoint {entry.get('checkpoint')} holds replicate {state.replicate}, seed "
                             f"{state.seed} after {state.completed_generations} generations; the manifest expects "
                             f"replicate {r}, seed {entry['seed']} after {entry['completed_generations']}")


def verify_run_folder(run_dir):
    """Return the fishfab.evolution.runfolder.VerifyReport of a whole run folder, checkpoints decoded too."""
    return runs.verify_run(run_dir, check_state=check_checkpoint)


#: The settings that name the swimming model; compared as one model (check_same_model), not one by one.
MODEL_SETTINGS = ("model", "model_sha256", "model_coefficients")


def compare_configs(stored: EvolutionConfig, requested: dict) -> list[str]:
    """Return 'name: stored X, requested Y' for every explicitly requested setting that differs from the
    stored one (the model settings excepted: see check_same_model)."""
    diffs = []
    for name, value in requested.items():
        if name in MODEL_SETTINGS:
            continue
        if value is not None and getattr(stored, name) != value:
            diffs.append(f"{name}: run has {getattr(stored, name)!r}, requested {value!r}")
    return diffs


def model_text(name, sha) -> str:
    """Return a model's name for messages, with the first 12 hex digits of a file model's sha256."""
    return f"{name} (sha256 {sha[:12]}...)" if sha else str(name)


def check_same_model(out: Path, stored: EvolutionConfig, requested: dict) -> None:
    """Raise RunFolderError naming both models when `requested` asks for another model than the run's:
    a different built-in, or a file model whose sha256 differs (the same file under another name is
    the same model)."""
    name = requested.get("model")
    if name is None:
        return
    sha = requested.get("model_sha256")
    same = (sha == stored.model_sha256) if (sha or stored.model_sha256) else name == stored.model
    if not same:
        raise RunFolderError(f"cannot resume {out}: it was evolved with the model "
                             f"{model_text(stored.model, stored.model_sha256)}, and the model asked for now is "
                             f"{model_text(name, sha)}; drop --model (the run keeps its own) or start a new run folder")


@dataclass
class StudyOutcome:
    """What run_study did: the final manifest, whether it had anything to do, and its wall time [s]."""

    manifest: dict
    already_finished: bool
    wall_seconds: float


def run_study(out_dir, config: EvolutionConfig | None = None, resume: bool = False, runner=None,
              requested: dict | None = None, progress: bool = True, evaluate=None,
              stop_after: int | None = None, model_file=None) -> StudyOutcome:
    """Run (or resume) an evolution study into run folder out_dir; return a StudyOutcome.

    Fresh run: out_dir must be missing or empty, config is the configuration. Resume: the
    manifest's configuration is used; `requested` (setting -> value, None = not given) must agree
    with it, else RunFolderError. runner is a fishfab.evolution.backends.Runner (default: serial in this
    process). evaluate replaces fishfab.simulation.evaluate_batch (it must be importable by the
    workers). stop_after ends the session after that many generations in total have been written
    (for tests and for splitting a long study); the folder is left resumable. model_file is the
    path of a file model's model.json (config.model "file:..."): a new run copies it into the folder
    as model.json (its sha256 must be config.model_sha256) and uses the copy from then on. progress: True for a
    text bar on stderr, False for none, or a tqdm-compatible class (called with total, initial,
    unit, desc) for another bar, such as a notebook's.
    """
    out = Path(out_dir)
    model_raw = None
    if resume:
        if not out.exists():
            raise RunFolderError(f"cannot resume: run folder {out} does not exist (start it without --resume)")
        manifest = runs.load_manifest(out)
        if runs.format_version(manifest) < runs.RUN_FORMAT_VERSION and not runs.is_finished(manifest):
            raise runs.legacy_resume_error(out)
        stored = EvolutionConfig.from_dict(manifest["config"], where=f"{runs.manifest_path(out)} config")
        check_same_model(out, stored, dict(requested or {}))
        if config is not None:
            check_same_model(out, stored, config.to_dict())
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
        if config.model_sha256 is not None:
            runs.read_model_copy(out, manifest)  # the run uses its copy: it must be there and unchanged
        if runs.is_finished(manifest):
            runs.verify_history(out, manifest)  # "finished" is said only of a history that is intact
            return StudyOutcome(manifest, already_finished=True, wall_seconds=0.0)
    else:
        if config is None:
            raise FishfabError("run_study needs a configuration for a new run")
        config.validate()
        model_raw = _model_file_bytes(config, model_file)
        if out.exists():
            if not out.is_dir():
                raise RunFolderError(f"--out {out} exists and is not a directory")
            if not folder_is_empty(out):
                hint = " (it is a run folder: add --resume to continue it)" if runs.manifest_path(out).exists() else ""
                raise RunFolderError(f"--out {out} exists and is not empty{hint}; choose a new folder")
        created = _make_run_folder(out)
        manifest = None

    runner = runner or SerialRunner()
    task_threads = None if isinstance(runner, SerialRunner) else 1
    with RunLock(out):
        if manifest is None:
            try:
                if model_raw is not None:
                    runs.write_model_copy(out, model_raw)  # before the manifest that vouches for it
                manifest = new_manifest(config, simulator_fingerprint(config, evaluate),
                                        None if model_file is None else str(model_file))
                runs.write_manifest(out, manifest)
            except BaseException:
                _remove_unstarted(out, created)  # a new run that never started leaves nothing behind
                raise
        else:
            fingerprint = simulator_fingerprint(config, evaluate)
            manifest = runs.load_manifest(out)  # re-read under the lock
            if manifest.get("simulator_fingerprint") != fingerprint:
                raise RunFolderError(
                    f"cannot resume {out}: the simulator now gives different results for the named designs than "
                    f"when this run started (fingerprint {fingerprint[:12]}... vs "
                    f"{str(manifest.get('simulator_fingerprint'))[:12]}... in {runs.manifest_path(out)}); resuming "
                    f"would mix two models in one study, so start a new run folder")
            if runs.format_version(manifest) < runs.RUN_FORMAT_VERSION:
                raise runs.legacy_resume_error(out)
        return _drive(out, config, manifest, runner, task_threads, progress, evaluate, stop_after)


def _make_run_folder(out: Path) -> list[Path]:
    """Create out (and missing parents); return the folders created, deepest first. Errors name the folder."""
    missing = []
    p = out
    while not p.exists() and not p.is_symlink() and p != p.parent:
        missing.append(p)
        p = p.parent
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunFolderError(f"--out {out}: cannot create the run folder: {exc.strerror or exc}") from None
    probe = out / runs.LOCK_NAME
    try:
        probe.touch(exist_ok=True)
    except OSError as exc:
        _remove_unstarted(out, missing)
        raise RunFolderError(f"--out {out}: cannot write in the run folder: {exc.strerror or exc}") from None
    return missing


def _remove_unstarted(out: Path, created: list[Path]) -> None:
    """Remove the lock file and the folders a new run created, when no generation was written."""
    for name in (runs.MANIFEST_NAME, runs.MODEL_COPY_NAME, runs.LOCK_NAME):
        try:
            (out / name).unlink()
        except OSError:
            pass
    for folder in created:
        try:
            folder.rmdir()
        except OSError:
            break


def _model_file_bytes(config: EvolutionConfig, model_file) -> bytes | None:
    """Return the bytes of a new run's file model (checked against config.model_sha256), or None."""
    if config.model_sha256 is None:
        if model_file is not None:
            raise FishfabError(f"model file {model_file} given, but the configuration's model is {config.model}")
        return None
    if model_file is None:
        raise FishfabError(f"the configuration's model {config.model} is a file model: give its model_file")
    from ..fitting.modelfile import MAX_MODEL_BYTES

    raw = read_bytes(model_file, FishfabError, "no such model file", "model file", MAX_MODEL_BYTES)
    if runs.sha256_hex(raw) != config.model_sha256:
        raise FishfabError(f"model file {model_file} changed since it was read (sha256 differs); run again")
    return raw


def _drive(out: Path, config: EvolutionConfig, manifest: dict, runner, task_threads, progress, evaluate,
           stop_after) -> StudyOutcome:
    t0 = time.perf_counter()
    timings = manifest["timings"]
    wall_before = float(timings.get("wall_seconds", 0.0))
    session = {"started_utc": runs.utc_now(), "wall_seconds": 0.0, "runner": runner.description,
               "fishfab_version": __version__, "generations_written": 0}
    timings["sessions"].append(session)
    config_dict = config.to_dict()
    entries = manifest["replicates"]

    # verify the committed history and every checkpoint before any work starts, so a corrupt file fails fast
    runs.verify_history(out, manifest)
    states = {}
    for entry in entries:
        if not entry["finished"]:
            payload = None
            if entry["completed_generations"] > 0:
                payload = runs.read_checkpoint(out, entry)
                check_checkpoint(payload, entry)
            states[entry["replicate"]] = payload
    runs.remove_temporaries(out)  # half-written files of a killed session

    total = config.replicates * config.generations
    done_before = sum(e["completed_generations"] for e in entries)
    if callable(progress):  # a tqdm-compatible class, e.g. tqdm.auto.tqdm's notebook bar in Jupyter
        bar = progress(total=total, initial=done_before, unit="gen", desc=f"evolve {out.name}", smoothing=0.05)
    else:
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
                _, history_sha, rows = runs.write_generation(out, r, g, result["columns"])
                rel, digest = runs.write_checkpoint(out, r, g, result["state"])
                entry["history_sha256"].append(history_sha)
                entry["history_rows"].append(rows)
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
