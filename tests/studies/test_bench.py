"""`fishfab bench` through fishfab.cli.main (small settings; the speed target itself is not a timed test)."""

import json

import pytest

from fishfab import cli
from fishfab.simulation import MODELS


@pytest.mark.slow
def test_bench_json_reports_the_figures_of_every_built_in_model(capsys):
    rc = cli.main(["bench", "--designs", "3", "--reference-designs", "1", "--repeats", "3", "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    obj = json.loads(out)
    assert set(obj["by_model"]) == set(MODELS) and obj["model"] == next(iter(MODELS))
    for name, fig in obj["by_model"].items():
        assert fig["ms_per_eval"] > 0 and fig["evals_per_s"] > 0, name
        # the median of the timed passes, and the fastest of them
        assert len(fig["ms_per_eval_passes"]) == 3 and fig["ms_per_eval"] == sorted(fig["ms_per_eval_passes"])[1]
        assert fig["ms_per_eval_min"] == min(fig["ms_per_eval_passes"]) <= fig["ms_per_eval"], name
        assert fig["speedup_vs_paper"] == pytest.approx(500.0 / fig["ms_per_eval"])
        assert fig["diverged"] == 0
        assert 0 <= fig["max_rel_error_vs_reference"] < 0.01, name
        assert len(fig["rel_errors_vs_reference"]) == 1
        # the periodic end: a share of the 10 s integrated, and the cost of integrating all of it beside
        assert 0 < fig["simulated_fraction"] <= 1 and fig["ms_per_eval_whole_run"] > 0, name
        # the cost in assemblies of the equations, free of the machine's load: fewer with the periodic end
        assert 0 < fig["assemblies_per_eval"] <= fig["assemblies_per_eval_whole_run"], name
        assert fig["us_per_assembly"] == pytest.approx(
            1e3 * fig["ms_per_eval"] / fig["assemblies_per_eval"], rel=1e-9), name
    for key in ("ms_per_eval", "evals_per_s", "speedup_vs_paper", "max_rel_error_vs_reference"):
        assert obj[key] == obj["by_model"][obj["model"]][key]  # the top level is the first model's
    assert obj["designs"] == 3 and obj["reference_designs"] == 1 and obj["repeats"] == 3


def test_bench_model_option_reports_that_model_only(capsys):
    name = list(MODELS)[-1]
    rc = cli.main(["bench", "--designs", "2", "--reference-designs", "0", "--model", name, "--json"])
    obj = json.loads(capsys.readouterr().out)
    assert rc == 0 and obj["model"] == name and list(obj["by_model"]) == [name]
    assert obj["max_rel_error_vs_reference"] is None


def test_bench_text_output_without_reference(capsys):
    rc = cli.main(["bench", "--designs", "2", "--reference-designs", "0"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "ms CPU per 10-s evaluation" in out and "faster than the paper" in out
    for name in MODELS:
        assert f"model {name} " in out


@pytest.mark.parametrize("argv,needle", [(["--designs", "0"], "--designs"),
                                         (["--designs", "2", "--reference-designs", "3"], "--reference-designs"),
                                         (["--repeats", "0"], "--repeats"),
                                         (["--model", "no_such_model"], "no_such_model")])
def test_bench_bad_input(capsys, argv, needle):
    rc = cli.main(["bench", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err


def test_bench_help_states_the_default_repeats(capsys):
    from fishfab.studies.bench import REPEATS

    assert cli.main(["bench", "--help"]) == 0
    help_text = " ".join(capsys.readouterr().out.split())
    assert f"(default {REPEATS};" in help_text
