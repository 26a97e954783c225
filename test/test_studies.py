"""``parachute-sim study``: every study writes its tables and figures; bad input is one line."""

import csv
import time

import pytest

from parachute_sim.analysis.studies import STUDIES, compute
from parachute_sim.cli import main
from parachute_sim.physics.model import OUTPUT_NAMES


def _read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_all_studies_from_the_command_line(cli, tmp_path):
    """``study all``: one folder per study with summary.csv, oscillations.csv and PNG figures, a
    progress bar on stderr, the time taken on stdout; well under a minute."""
    t0 = time.monotonic()
    r = cli("study", "all", "--out", tmp_path / "all", timeout=120)
    elapsed = time.monotonic() - t0
    assert r.returncode == 0, r.stderr
    assert elapsed < 60
    assert "100%" in r.stderr and "[###" in r.stderr
    assert "integrated together in" in r.stdout
    for name, study in STUDIES.items():
        out = tmp_path / "all" / name
        summary = _read(out / "summary.csv")
        assert len(summary) == len(study.cases()), name
        assert {"case", "T1_s", "k1_per_s", "max_beta_c_rad", "drift_mps"} <= set(summary[0])
        osc = _read(out / "oscillations.csv")
        assert {"t_m_s", "T_s", "k_per_s", "amplitude_rad"} <= set(osc[0])
        pngs = list(out.glob("*.png"))
        assert pngs, name
        assert all(p.stat().st_size > 10_000 for p in pngs), name
    run = _read(tmp_path / "all" / "time-histories" / "run.csv")
    assert list(run[0]) == list(OUTPUT_NAMES)
    assert float(run[-1]["t"]) == pytest.approx(60.0)


def test_one_study_default_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["study", "load", "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "5 cases" in out and "s in all" in out
    rows = _read(tmp_path / "out" / "studies" / "load" / "summary.csv")
    assert [float(r["load_mass_kg"]) for r in rows] == [60, 80, 100, 120, 140]
    assert not list((tmp_path / "out" / "studies" / "load").glob("*.png"))


@pytest.mark.parametrize("args", [("study", "nonsense"), ("study",),
                                  ("study", "load", "--out", "/proc/no/such/dir")])
def test_bad_input_is_one_line(args, capsys):
    assert main(list(args)) == 2
    captured = capsys.readouterr()
    assert len(captured.err.strip().splitlines()) == 1, captured.err


def test_compute_shares_cases_between_studies():
    data = compute(["load", "trajectories"])
    # the standard case (100 kg, eta = 0.096, s = 9.1 m) is in both and integrated once
    a = data["load"].run("W_l = 100 kp")
    b = data["trajectories"].run("eta = 0.096")
    assert a is b
    # and its first period is the scalar core's
    from parachute_sim.analysis.oscillations import oscillations
    from parachute_sim.physics.parameters import Parameters
    from parachute_sim.physics.simulator import simulate
    ref = simulate(Parameters.create(), 60.0, 0.02)
    T1 = oscillations(ref["t"], ref["gamma"]).period[0]
    assert data["load"].summary(load_mass_kg=100.0)[0]["T1_s"] == pytest.approx(T1, abs=1e-3)
    with pytest.raises(ValueError, match="unknown study"):
        compute(["nope"])
