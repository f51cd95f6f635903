"""`fishfab simulate` through fishfab.cli.main: output, figure, and every kind of bad input."""

import json

import numpy as np
import pytest

from fishfab import cli
from fishfab.designs import get_design
from fishfab.simulation import simulate


def _run(capsys, *argv):
    rc = cli.main(["simulate", *argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_json_output_for_a_named_design(capsys):
    rc, out, err = _run(capsys, "--design", "best_energy", "--json")
    assert rc == 0, err
    obj = json.loads(out)
    for key in ("design", "frequency_hz", "pwr", "length_cm", "height_cm", "spring_nm_per_rad", "speed_cm_s",
                "power_mw", "duration_s"):
        assert key in obj
    assert obj["design"] == "best_energy" and obj["length_cm"] == pytest.approx(3.0)
    assert obj["power_mw"] == pytest.approx(240 * 0.12)
    assert obj["speed_cm_s"] == pytest.approx(100 * simulate(get_design("best_energy")).speed_m_s, rel=1e-12)
    assert obj["duration_s"] == 10.0 and obj["solver"] == "fast"


def test_explicit_genes_equal_the_named_design(capsys):
    rc, out, _ = _run(capsys, "--frequency", "3.8", "--pwr", "0.5", "--length", "3.8", "--height", "1.0",
                      "--spring", "5e-5", "--json", "--duration", "4")
    assert rc == 0
    obj = json.loads(out)
    named = simulate(get_design("best_speed"), duration_s=4.0)
    assert obj["design"] == "custom"
    assert obj["speed_cm_s"] == pytest.approx(100 * named.speed_m_s, rel=1e-9)


def test_human_output_gives_speed_in_cm_s_and_power_in_mw(capsys):
    rc, out, _ = _run(capsys, "--design", "hand_chosen", "--duration", "2")
    assert rc == 0
    assert "cm/s" in out and "240.0 mW" in out


def test_plot_writes_a_readable_png(capsys, tmp_path):
    import matplotlib.image as mpimg
    path = tmp_path / "fig" / "best_energy.png"
    rc, out, err = _run(capsys, "--design", "best_energy", "--duration", "3", "--plot", str(path))
    assert rc == 0, err
    img = mpimg.imread(path)  # independent reader of the file we wrote
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 600
    assert float(np.std(img[..., :3])) > 0.05  # not a blank canvas
    assert not any(p.name.startswith(".") for p in path.parent.iterdir())  # no temporary left behind


def test_reference_solver_option(capsys):
    rc, out, _ = _run(capsys, "--design", "best_energy", "--duration", "1", "--reference", "--json")
    assert rc == 0
    obj = json.loads(out)
    assert obj["solver"] == "reference" and obj["dt_s"] is None


@pytest.mark.parametrize("argv,needle", [
    (["--frequency", "6", "--pwr", "0.5", "--length", "3", "--height", "1", "--spring", "1e-3"],
     ["frequency", "0.1 to 5 Hz", "--frequency"]),
    (["--frequency", "2", "--pwr", "0.5", "--length", "3", "--height", "1", "--spring", "0.5"],
     ["spring constant", "5e-05 to 0.1"]),
    (["--frequency", "2", "--pwr", "0.5", "--length", "2", "--height", "1", "--spring", "1e-3"],
     ["3 x height"]),
    (["--design", "fastest"], ["unknown design", "best_speed", "hand_chosen"]),
    (["--frequency", "2", "--pwr", "0.5"], ["missing", "--length"]),
    (["--frequency", "2", "--pwr", "1.5", "--length", "3", "--height", "1", "--spring", "1e-3",
      "--allow-out-of-range"], ["PWR must lie in 0 to 1"]),
    (["--frequency", "2", "--pwr", "0.5", "--length", "-3", "--height", "1", "--spring", "1e-3",
      "--allow-out-of-range"], ["fin length", "greater than zero"]),
    (["--design", "best_speed", "--duration", "0"], ["--duration"]),
    (["--design", "best_speed", "--dt", "-1"], ["--dt"]),
    (["--design", "best_speed", "--dt", "0.5"], ["--dt", "0.01 s"]),
])
def test_bad_input_gives_a_clear_error(capsys, argv, needle):
    rc, out, err = _run(capsys, *argv)
    assert rc == 2 and out == ""
    assert err.startswith("fishfab simulate: error:")
    for word in needle:
        assert word in err


def test_allow_out_of_range_lets_research_designs_through(capsys):
    rc, out, err = _run(capsys, "--frequency", "6", "--pwr", "0.5", "--length", "2", "--height", "1",
                        "--spring", "1e-3", "--allow-out-of-range", "--json", "--duration", "2")
    assert rc == 0, err
    assert json.loads(out)["frequency_hz"] == 6.0


def test_a_diverging_simulation_is_an_error_not_a_number(capsys, monkeypatch):
    # make the fin's joint damping negative (a physically unstable fin): the run blows up for real and
    # the CLI must report it, not print a speed
    import fishfab.simulation.simulator as dyn
    original = dyn.derived_parameters

    def unstable(genes, params, sign=1.0):
        return original(genes, params.with_values(fin_damping_ratio=-2.0), sign)
    monkeypatch.setattr(dyn, "derived_parameters", unstable)
    rc, out, err = _run(capsys, "--design", "best_speed", "--json")
    assert rc == 2 and out == ""
    assert "diverged" in err


def test_bad_plot_path_is_refused_before_simulating(tmp_path, capsys):
    from fishfab import cli
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    assert cli.main(["simulate", "--design", "best_energy", "--plot", str(tmp_path / "fig.pdf")]) == 2
    assert ".png" in capsys.readouterr().err
    assert cli.main(["simulate", "--design", "best_energy", "--plot", str(blocker / "sub" / "fig.png")]) == 2
    assert "cannot create output folder" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_model_option_uses_the_tank_coefficients_and_prints_an_interval(capsys):
    from fishfab.fitting.intervals import speed_interval
    from fishfab.simulation import MODELS

    tank_model = MODELS["tank"]
    rc, out, err = _run(capsys, "--design", "dominated", "--model", "tank", "--json", "--duration", "2")
    assert rc == 0, err
    obj = json.loads(out)
    assert obj["model"] == "tank" and obj["model_sha256"] == tank_model.sha256
    tank = simulate(get_design("dominated"), duration_s=2.0, model=tank_model).speed_m_s
    paper = simulate(get_design("dominated"), duration_s=2.0).speed_m_s
    assert obj["speed_cm_s"] == pytest.approx(100 * tank, rel=1e-12)
    assert abs(tank / paper - 1) > 0.05  # the two models really differ
    iv = speed_interval(tank_model, get_design("dominated").genes(), duration_s=2.0)
    assert obj["speed_interval_cm_s"] == pytest.approx([100 * iv.low_m_s[0], 100 * iv.high_m_s[0]], rel=1e-12)
    assert obj["speed_interval_cm_s"][0] < obj["speed_cm_s"] < obj["speed_interval_cm_s"][1]
    rc, out, _err = _run(capsys, "--design", "dominated", "--model", "tank", "--duration", "2")
    assert f"90 % interval {obj['speed_interval_cm_s'][0]:.3f} to {obj['speed_interval_cm_s'][1]:.3f} cm/s" in out
    rc, out, _err = _run(capsys, "--design", "dominated", "--json", "--duration", "0.5")
    assert "speed_interval_cm_s" not in json.loads(out)  # the paper model has no covariance
    d = get_design("dominated")
    assert simulate(d, duration_s=0.2, model=tank_model).model == "tank"
    assert simulate(d, duration_s=0.2).model == "paper"
    assert simulate(d, duration_s=0.2, params=tank_model.params).model == "custom"  # no name is guessed
    rc, _out, err = _run(capsys, "--design", "dominated", "--model", "lab")
    assert rc == 2 and "paper or tank or a model file" in err


def test_the_help_for_dt_quotes_the_fast_paths_step_limits(capsys):
    # the help text is written out (the CLI does not import numba to build its parsers): it must follow
    # the constants it quotes
    from fishfab.simulation import fast

    try:
        cli.main(["simulate", "--help"])
    except SystemExit:
        pass
    text = " ".join(capsys.readouterr().out.split())
    for value in (fast.MAX_DT_S, fast.DEFAULT_DT_S, fast.COARSE_DT_S):
        assert f"{value:.2g}" in text
    assert f"stroke time / {fast.STEPS_PER_STROKE:g}" in text


@pytest.mark.parametrize("duration", ["3.2950041259800854e-179", "1e-5"])
def test_a_duration_shorter_than_two_smallest_steps_is_refused(capsys, duration):
    # (hypothesis once drew 3.3e-179 s: a step count of 0 and a division by zero, an internal error)
    from fishfab.simulation import fast
    from fishfab.simulation.simulator import MIN_DURATION_S

    rc, out, err = _run(capsys, "--design", "best_speed", "--duration", duration)
    assert rc == 2 and "--duration" not in out
    assert f"at least {MIN_DURATION_S:g} s" in err and MIN_DURATION_S == 2 * fast.MIN_DT_S
    # the shortest run allowed takes its two steps
    rc, out, err = _run(capsys, "--design", "best_speed", "--duration", repr(MIN_DURATION_S), "--json")
    assert rc == 0, err
    assert fast.n_steps_for(1e-12, 1e-3) == (2, 5e-13)  # never 0 steps, whatever it is asked
