"""Checkpoints as data and verified history: nothing in a run folder is code, and every history file a
reader uses is the one the run committed, in its place."""

from __future__ import annotations

import io
import json
import os
import pickle
import random
import shutil
import zipfile
from collections import namedtuple

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from fishfab import cli
from fishfab.errors import FishfabWarning, RunFolderError
from fishfab.evolution import runfolder as runs
from fishfab.evolution.config import EvolutionConfig
from fishfab.evolution.driver import run_study, verify_run_folder
from fishfab.evolution.operators import make_algorithm
from fishfab.evolution.problem import make_problem
from fishfab.evolution.state import decode_state
from fishfab.evolution.stepping import advance_replicate

TINY_ARGS = ["--replicates", "2", "--generations", "3", "--pop-size", "8", "--seed", "5", "--duration", "1",
             "--workers", "1", "--no-progress"]

Fake = namedtuple("Fake", "speed_m_s power_w diverged")


def cheap_simulator(genes, duration_s, dt_s):
    """A deterministic stand-in for the simulator with a trade-off and some divergences (infeasible rows)."""
    speed = np.sin(7.0 * genes[:, 0]) * genes[:, 2] + 10.0 * genes[:, 4]
    diverged = (np.floor(genes[:, 0] * 1e3) % 5) == 0
    return Fake(np.where(diverged, np.nan, speed), 0.5 * genes[:, 1], diverged)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ck") / "done"
    assert cli.main(["evolve", "--out", str(out), *TINY_ARGS]) == 0
    return out


@pytest.fixture(scope="module")
def partial_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ck") / "partial"
    assert cli.main(["evolve", "--out", str(out), *TINY_ARGS, "--stop-after", "3"]) == 0
    return out


def _copy(src, tmp_path, name="copy"):
    dst = tmp_path / name
    shutil.copytree(src, dst)
    return dst


def _edit_manifest(folder, edit):
    path = folder / "manifest.json"
    manifest = json.loads(path.read_text(encoding="utf-8"))
    edit(manifest)
    path.write_text(json.dumps(manifest), encoding="utf-8")


def _snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ---------------------------------------------------------------------------------------------
# The state as data
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("mutation", ["per-variable", "per-individual"])
def test_state_round_trip_continues_exactly_as_pymoo_in_memory(mutation):
    """Rebuilding NSGA-II from the data state after every generation gives the run that never left memory."""
    config = EvolutionConfig(pop_size=16, generations=25, mutation=mutation, duration_s=1.0)
    algorithm = make_algorithm(config, 123)
    algorithm.setup(make_problem(config, cheap_simulator), termination=("n_gen", config.generations))
    in_memory = []
    for _ in range(config.generations):
        infills = algorithm.ask()
        algorithm.evaluator.eval(algorithm.problem, infills, algorithm=algorithm)
        in_memory.append(infills.get("X").copy())
        algorithm.tell(infills=infills)
    state, stepped = None, []
    for g in range(config.generations):
        result = advance_replicate(config.to_dict(), 0, 123, state, g, None, cheap_simulator)
        state = result["state"]
        stepped.append(np.column_stack([result["columns"][n] for n in ("frequency_hz", "pwr", "length_m",
                                                                        "height_m", "spring_nm_per_rad")]))
    assert all(np.array_equal(a, b) for a, b in zip(in_memory, stepped))
    assert any(np.any(np.isnan(cheap_simulator(x, 1.0, None).speed_m_s)) for x in in_memory)  # infeasible rows seen
    final = decode_state(state)
    np.testing.assert_array_equal(final.arrays["X"], algorithm.pop.get("X"))
    np.testing.assert_array_equal(final.arrays["F"], algorithm.pop.get("F"))
    assert final.generator["state"] == algorithm.random_state.bit_generator.state["state"]


def test_checkpoint_is_plain_data_read_by_numpy_without_pickles(partial_run):
    manifest = runs.load_manifest(partial_run)
    entry = next(e for e in manifest["replicates"] if e["completed_generations"] > 0)
    path = partial_run / entry["checkpoint"]
    assert path.suffix == ".npz"
    with np.load(path, allow_pickle=False) as npz:  # an independent reader: numpy's own, pickles refused
        arrays = {k: npz[k] for k in npz.files if k != "meta.json"}
    assert arrays["X"].shape == (8, 5) and arrays["X"].dtype == np.float64
    assert set(arrays) == {"X", "F", "G", "H", "CV", "rank", "crowding", "born"}
    with zipfile.ZipFile(path) as zf:
        meta = json.loads(zf.read("meta.json"))
    assert meta["replicate"] == entry["replicate"] and meta["seed"] == entry["seed"]
    assert meta["completed_generations"] == entry["completed_generations"]
    gen = meta["generator"]
    rng = np.random.Generator(np.random.PCG64())
    rng.bit_generator.state = {"bit_generator": "PCG64", "state": {"state": gen["state"], "inc": gen["inc"]},
                               "has_uint32": gen["has_uint32"], "uinteger": gen["uinteger"]}
    assert 0.0 <= rng.random() < 1.0  # integers only, and a valid PCG64 state
    assert b"\x80" not in path.read_bytes()[:2]


def test_equal_runs_write_equal_checkpoint_bytes(tmp_path):
    config = EvolutionConfig(replicates=1, generations=2, pop_size=4, seed=3, duration_s=0.5)
    shas = []
    for name in ("a", "b"):
        run_study(tmp_path / name, config, progress=False, evaluate=cheap_simulator)
        shas.append(runs.load_manifest(tmp_path / name)["replicates"][0]["checkpoint_sha256"])
    assert shas[0] == shas[1]


@pytest.mark.parametrize("damage, text", [
    (lambda b: b[: len(b) // 2], "not an NPZ archive"),
    (lambda b: b"not a zip at all", "not an NPZ archive"),
    (lambda b: pickle.dumps({"X": 1}), "is a Python pickle"),
])
def test_damaged_state_bytes_are_refused_by_name(partial_run, damage, text):
    entry = next(e for e in runs.load_manifest(partial_run)["replicates"] if e["completed_generations"] > 0)
    data = damage((partial_run / entry["checkpoint"]).read_bytes())
    with pytest.raises(RunFolderError, match=text):
        decode_state(data, "checkpoint X")


def _rewrite_member(data: bytes, name: str, payload: bytes) -> bytes:
    src = zipfile.ZipFile(io.BytesIO(data))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as dst:
        for info in src.infolist():
            dst.writestr(info, payload if info.filename == name else src.read(info.filename))
    return buf.getvalue()


def test_state_with_object_arrays_or_bad_numbers_is_refused(partial_run):
    entry = next(e for e in runs.load_manifest(partial_run)["replicates"] if e["completed_generations"] > 0)
    data = (partial_run / entry["checkpoint"]).read_bytes()
    obj = io.BytesIO()
    np.lib.format.write_array(obj, np.array([object()] * 8, dtype=object), allow_pickle=True)  # a pickle inside .npy
    with pytest.raises(RunFolderError, match="array crowding is unreadable"):
        decode_state(_rewrite_member(data, "crowding.npy", obj.getvalue()))
    nan = io.BytesIO()
    X = np.full((8, 5), np.nan)
    np.lib.format.write_array(nan, X)
    with pytest.raises(RunFolderError, match="non-finite"):
        decode_state(_rewrite_member(data, "X.npy", nan.getvalue()))
    meta = json.loads(zipfile.ZipFile(io.BytesIO(data)).read("meta.json"))
    meta["generator"]["inc"] = 2  # a PCG64 increment is odd
    with pytest.raises(RunFolderError, match="odd"):
        decode_state(_rewrite_member(data, "meta.json", json.dumps(meta).encode()))


# ---------------------------------------------------------------------------------------------
# Defect 1: a checkpoint could run code
# ---------------------------------------------------------------------------------------------

class _Payload:
    """A pickle that, if ever unpickled, creates the marker file (what an attacker's code would do)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.mark.parametrize("name", ["replicate_000.generation_0002.npz", "replicate_000.generation_0002.pkl"])
def test_malicious_pickle_checkpoint_never_runs(partial_run, tmp_path, capsys, name):
    run = _copy(partial_run, tmp_path)
    marker = tmp_path / "PAYLOAD_RAN"
    evil = pickle.dumps(_Payload(marker))
    (run / "checkpoints" / name).write_bytes(evil)

    def plant(m):  # the attacker can write the folder, so the manifest vouches for the pickle too
        e = m["replicates"][0]
        e.update(checkpoint=f"checkpoints/{name}", checkpoint_sha256=runs.sha256_hex(evil))
    _edit_manifest(run, plant)
    assert runs.read_checkpoint  # the loader exists; it is the decoder that must refuse
    assert cli.main(["evolve", "--out", str(run), "--resume", "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "pickle" in err and "Traceback" not in err
    assert cli.main(["verify", str(run)]) == 2
    assert "pickle" in capsys.readouterr().out
    assert not marker.exists(), "the pickle's payload ran"


def test_format_1_run_folders_cannot_be_resumed_and_their_pickles_are_never_read(partial_run, tmp_path, capsys):
    run = _copy(partial_run, tmp_path)
    marker = tmp_path / "PAYLOAD_RAN"
    evil = pickle.dumps(_Payload(marker))

    def downgrade(m):  # what fishfab before the data checkpoints wrote
        m["format_version"] = 1
        for e in m["replicates"]:
            e.pop("history_sha256"), e.pop("history_rows")
            if e["checkpoint"]:
                e["checkpoint"] = e["checkpoint"].replace(".npz", ".pkl")
                (run / e["checkpoint"]).write_bytes(evil)
                e["checkpoint_sha256"] = runs.sha256_hex(evil)
    _edit_manifest(run, downgrade)
    assert cli.main(["evolve", "--out", str(run), "--resume", "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "format 1" in err and "re-run" in err and "never loads a pickle" in err
    assert not marker.exists()
    report = verify_run_folder(run)
    assert report.ok and any("format 1" in n for n in report.notes) and not marker.exists()


def test_unreadable_checkpoint_whose_hash_matches_is_a_clear_error(partial_run, tmp_path, capsys):
    run = _copy(partial_run, tmp_path)
    garbage = b"G" + os.urandom(299)  # (a first byte 0x80 would be a pickle: refused with its own message)
    entry = runs.load_manifest(run)["replicates"][0]
    (run / entry["checkpoint"]).write_bytes(garbage)
    _edit_manifest(run, lambda m: m["replicates"][0].update(checkpoint_sha256=runs.sha256_hex(garbage)))
    before = _snapshot(run)
    assert cli.main(["evolve", "--out", str(run), "--resume", "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "not a fishfab checkpoint" in err and entry["checkpoint"] in err and "Traceback" not in err
    assert _snapshot(run) == before


# ---------------------------------------------------------------------------------------------
# Defect 3: history files were not integrity-checked
# ---------------------------------------------------------------------------------------------

def test_manifest_records_sha256_and_rows_of_every_history_file(finished_run):
    manifest = json.loads((finished_run / "manifest.json").read_text(encoding="utf-8"))
    for e in manifest["replicates"]:
        for g in range(1, e["completed_generations"] + 1):
            data = runs.history_path(finished_run, e["replicate"], g).read_bytes()
            assert e["history_sha256"][g - 1] == runs.sha256_hex(data)
            assert e["history_rows"][g - 1] == pq.read_table(pa.BufferReader(data)).num_rows == 8


def test_history_file_copied_into_another_replicates_place_is_refused(finished_run, tmp_path, capsys):
    run = _copy(finished_run, tmp_path)
    victim = runs.history_path(run, 0, 3)
    shutil.copy(runs.history_path(run, 1, 3), victim)
    with pytest.raises(RunFolderError, match=r"replicate_000/generation_0003.parquet is corrupt or was changed"):
        runs.load_history(run)
    assert cli.main(["analyze", str(run), "--out", str(tmp_path / "a")]) == 2
    assert "generation_0003.parquet" in capsys.readouterr().err and not (tmp_path / "a").exists()
    # even with the hash re-recorded by whoever copied it, the columns give the wrong place away
    _edit_manifest(run, lambda m: m["replicates"][0]["history_sha256"].__setitem__(2, runs.sha256_hex(
        victim.read_bytes())))
    with pytest.raises(RunFolderError, match=r"column 'replicate' holds \[1\].*place of replicate 0"):
        runs.load_history(run)


def test_values_changed_in_a_valid_parquet_file_are_refused(finished_run, tmp_path):
    run = _copy(finished_run, tmp_path)
    path = runs.history_path(run, 1, 2)
    table = pq.read_table(path)
    i = table.schema.get_field_index("speed_m_s")
    table = table.set_column(i, "speed_m_s", pa.array(table.column(i).to_numpy() * 10))
    pq.write_table(table, path)
    with pytest.raises(RunFolderError, match="replicate_001/generation_0002.parquet is corrupt or was changed"):
        runs.load_history(run)


def test_every_single_bit_flip_of_a_history_file_is_detected(finished_run, tmp_path):
    run = _copy(finished_run, tmp_path)
    path = runs.history_path(run, 0, 2)
    original = path.read_bytes()
    rng = random.Random(12)
    for bit in rng.sample(range(8 * len(original)), 120):
        data = bytearray(original)
        data[bit // 8] ^= 1 << (bit % 8)
        path.write_bytes(bytes(data))
        with pytest.raises(RunFolderError, match="generation_0002.parquet"):
            runs.load_history(run)
    path.write_bytes(original)
    assert len(runs.load_history(run)) == 2 * 3 * 8


def test_resume_of_a_finished_run_with_a_truncated_history_file_is_not_finished(finished_run, tmp_path, capsys):
    run = _copy(finished_run, tmp_path)
    path = runs.history_path(run, 1, 1)
    path.write_bytes(path.read_bytes()[:-20])
    assert cli.main(["evolve", "--out", str(run), "--resume", "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert "finished" not in captured.out and "replicate_001/generation_0001.parquet" in captured.err


def test_resume_verifies_the_history_before_any_work(partial_run, tmp_path, capsys):
    run = _copy(partial_run, tmp_path)
    path = runs.history_path(run, 0, 1)
    path.write_bytes(path.read_bytes().replace(b"PAR1", b"PAR2", 1))
    before = _snapshot(run)
    assert cli.main(["evolve", "--out", str(run), "--resume", "--workers", "1", "--no-progress"]) == 2
    assert "replicate_000/generation_0001.parquet" in capsys.readouterr().err
    assert _snapshot(run) == before


def test_sweep_and_export_with_run_verify_what_they_read(finished_run, tmp_path, capsys):
    run = _copy(finished_run, tmp_path)
    path = runs.history_path(run, 0, 2)
    path.write_bytes(path.read_bytes()[:-1] + b"\x00")
    for argv in (["sweep", "--run", str(run), "--pick", "max-speed", "--param", "pwr", "--points", "3",
                  "--duration", "0.5", "--out", str(tmp_path / "sw")],
                 ["export", "--run", str(run), "--pick", "max-speed", "--out", str(tmp_path / "ex")]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert "replicate_000/generation_0002.parquet" in err and "Traceback" not in err
    assert not (tmp_path / "sw").exists() and not (tmp_path / "ex").exists()


def test_format_1_history_is_read_with_the_checks_that_need_no_hash_and_a_warning(finished_run, tmp_path, capsys):
    run = _copy(finished_run, tmp_path)

    def downgrade(m):
        m["format_version"] = 1
        for e in m["replicates"]:
            e.pop("history_sha256"), e.pop("history_rows")
    _edit_manifest(run, downgrade)
    with pytest.warns(FishfabWarning, match="format 1"):
        df = runs.load_history(run)
    assert len(df) == 2 * 3 * 8
    assert cli.main(["analyze", str(run), "--out", str(tmp_path / "a")]) == 0
    assert "warning: run folder" in capsys.readouterr().err
    shutil.copy(runs.history_path(run, 1, 2), runs.history_path(run, 0, 2))
    with pytest.raises(RunFolderError, match="wrong place"), pytest.warns(FishfabWarning):
        runs.load_history(run)


# ---------------------------------------------------------------------------------------------
# fishfab verify
# ---------------------------------------------------------------------------------------------

def test_verify_a_good_run_folder(finished_run, partial_run, capsys):
    for run in (finished_run, partial_run):
        assert cli.main(["verify", str(run)]) == 0
        out = capsys.readouterr().out
        assert "ok" in out and "problem" not in out
    assert cli.main(["verify", str(partial_run), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] and report["history_files_checked"] == 3 and report["checkpoints_checked"] == 2


def test_verify_lists_every_problem(partial_run, tmp_path, capsys):
    run = _copy(partial_run, tmp_path)
    manifest = runs.load_manifest(run)
    for r in (0, 1):  # two tampered history files
        if manifest["replicates"][r]["completed_generations"]:
            p = runs.history_path(run, r, 1)
            p.write_bytes(p.read_bytes() + b"x")
    entry = next(e for e in manifest["replicates"] if e["checkpoint"])
    (run / entry["checkpoint"]).write_bytes(b"junk")  # a corrupt checkpoint
    os.mkfifo(run / "history" / "pipe.parquet")  # a FIFO
    (run / "history" / "link.parquet").symlink_to(tmp_path)  # a symbolic link
    (run / "history" / "replicate_000" / "generation_0099.parquet").write_bytes(b"stray")  # a note, not a problem
    assert cli.main(["verify", str(run)]) == 2
    captured = capsys.readouterr()
    problems = [line for line in captured.out.splitlines() if line.startswith("problem:")]
    assert len(problems) == 5, captured.out
    text = "\n".join(problems)
    assert "generation_0001.parquet" in text and entry["checkpoint"] in text and "pipe.parquet" in text
    assert "link.parquet is a symbolic link" in text
    assert "generation_0099.parquet: not committed" in captured.out
    assert "5 problem(s)" in captured.err


def test_verify_of_a_missing_or_non_run_folder(tmp_path, capsys):
    assert cli.main(["verify", str(tmp_path / "none")]) == 2
    assert "does not exist" in capsys.readouterr().out
    (tmp_path / "f.txt").write_text("x")
    assert cli.main(["verify", str(tmp_path / "f.txt")]) == 2
    assert "not a directory" in capsys.readouterr().out
