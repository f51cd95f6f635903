"""The set-up's warm-up compiles every kernel the commands use: after it, a fresh process's simulate,
batch (one thread and all cores) and reference runs load compiled code from numba's cache and compile
nothing; and the Makefile's install runs it."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# a fresh process after the warm-up: the commands a user types first, with designs the warm-up did not use
AFTER = r"""
import json, sys
import numpy as np
from fishfab.cli import main
from fishfab.designs import Design, random_feasible_genes
from fishfab.simulation import simulator
from fishfab.simulation.warmup import cache_counts
assert main(["simulate", "--design", "hand_chosen", "--model", "tank"]) == 0
genes = random_feasible_genes(3, seed=5)
simulator.evaluate_batch(genes, 0.5, parallel=True)
simulator.evaluate_batch(genes, 0.5, parallel=False)
simulator.simulate(Design.from_genes(genes[0]), duration_s=0.02, reference=True)
hits, misses = cache_counts()
print(json.dumps({"hits": hits, "misses": misses}), file=sys.stderr)
"""


@pytest.mark.slow
def test_after_the_warmup_nothing_is_compiled(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    warm = subprocess.run([sys.executable, "-m", "fishfab.simulation.warmup"], env=env, capture_output=True,
                          text=True, timeout=500, check=True)
    assert "compiled" in warm.stdout and "kernel signature" in warm.stdout  # the cache was empty: it compiled
    after = subprocess.run([sys.executable, "-c", AFTER], env=env, capture_output=True, text=True, timeout=300,
                           check=True)
    counts = json.loads(after.stderr.strip().splitlines()[-1])
    assert counts["misses"] == 0, counts
    assert counts["hits"] > 0, counts


def test_warmup_refuses_arguments(capsys):
    from fishfab.simulation import warmup

    assert warmup.main(["--now"]) == 2
    assert "no arguments" in capsys.readouterr().err


def test_kernel_dispatchers_cover_the_modules():
    from fishfab.simulation import chain, fast, reference, warmup

    names = {d.__name__ for d in warmup.kernel_dispatchers()}
    assert {"run", "_speeds_parallel", "assemble_fast"} <= names
    assert fast.run in warmup.kernel_dispatchers() and chain.mass_times in warmup.kernel_dispatchers()
    assert any(d.__module__ == reference.__name__ for d in warmup.kernel_dispatchers())


@pytest.mark.skipif(shutil.which("make") is None, reason="no make on this machine")
def test_every_install_ends_with_the_warmup():
    out = subprocess.run(["make", "-s", "-n", "-C", str(ROOT), "-W", "pyproject.toml", ".venv/.fishfab-installed-test"],
                         capture_output=True, text=True, check=True).stdout.splitlines()
    pip = max(i for i, line in enumerate(out) if "pip install" in line)
    warm = [i for i, line in enumerate(out) if "-m fishfab.simulation.warmup" in line]
    assert warm and warm[0] > pip, out
