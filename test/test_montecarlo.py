"""Monte Carlo drops (issue 15): SPEC, sampling, equality with simulate, schedulers, faults, outputs."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from parachute_sim import montecarlo
from parachute_sim.analysis.montecarlo import (
    OUTPUT_COLUMNS,
    SpecError,
    case_inputs,
    case_outputs,
    case_parameters,
    case_rng,
    case_scenario,
    parse_spec,
    run_cases,
)
from parachute_sim.physics.simulator import simulate

REPO = Path(__file__).resolve().parents[1]

SPEC = {
    "seed": 1, "duration": 60.0, "output_dt": 0.1,
    "parameters": {
        "load_mass": {"normal": {"mean": 100, "std": 10}},
        "gamma0": {"uniform": {"low": 0.0, "high": 0.4}},
        "porosity": {"choice": [0.042, 0.096]},
        "wind_speed": {"truncnormal": {"mean": 5, "std": 2, "low": 0}},
        "wind_direction": {"uniform": {"low": 0, "high": 360}},
        "turbulence": "moderate",
        "line_length": 9.1,
        "altitude": 200.0,
    },
    "events": [{"wind_gust": {"t": {"uniform": {"low": 5, "high": 30}},
                              "amplitude": {"normal": {"mean": 3, "std": 1}},
                              "duration": 4.0, "direction": "horizontal"}}],
}


def frames_equal(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True), check_exact=True)


@pytest.fixture(scope="module")
def reference():
    """The in-process run of 10 cases (chunks of 4)."""
    return montecarlo.run(SPEC, cases=10, seed=1, chunk_size=4)


def test_the_table_has_a_row_per_case_with_the_issue_columns(reference):
    assert list(reference["case"]) == list(range(10))
    for col in ("load_mass", "gamma0", "porosity", "wind_speed", "wind_direction", "turbulence_seed",
                "event0.wind_gust.t", "event0.wind_gust.amplitude", *OUTPUT_COLUMNS, "status"):
        assert col in reference.columns, col
    assert set(reference["status"]) <= {"ok", "diverged", "no_touchdown"}
    ok = reference[reference["status"] == "ok"]
    assert len(ok) == 10                                  # 200 m: every load lands within 60 s
    assert np.all(ok["touchdown_t_s"] > 0) and np.all(ok["touchdown_t_s"] < 60)
    # the landing point lies along the wind's direction psi: east = y' sin psi, north = y' cos psi
    psi = np.radians(ok["wind_direction"])
    r = np.hypot(ok["touchdown_east_m"], ok["touchdown_north_m"])
    y = np.where(np.abs(np.cos(psi)) > 0.5, ok["touchdown_north_m"] / np.cos(psi),
                 ok["touchdown_east_m"] / np.sin(psi))
    assert np.allclose(np.abs(y), r, rtol=1e-12)


def test_each_case_equals_simulate_with_its_inputs(reference):
    spec = parse_spec(SPEC, cases=10)
    for i in (0, 7):
        inputs = case_inputs(spec, i)
        row = reference.iloc[i]
        for name, value in inputs.items():
            assert row[name] == value, name
        result = simulate(case_parameters(inputs), spec.duration, spec.output_dt, method="rk4",
                          scenario=case_scenario(spec, inputs))
        expected = case_outputs(result, inputs["wind_direction"])
        for name in OUTPUT_COLUMNS:
            both_nan = math.isnan(row[name]) and math.isnan(expected[name])
            assert row[name] == expected[name] or both_nan, name
        assert row["status"] == expected["status"]
        assert row["touchdown_t_s"] == result.ground_contact


def test_case_streams_are_the_spawned_children_whatever_the_count():
    children = np.random.SeedSequence(5).spawn(7)
    for i in (0, 3, 6):
        a = np.random.default_rng(children[i]).random(4)
        assert np.array_equal(a, case_rng(5, i).random(4))
    spec10, spec3 = parse_spec(SPEC, cases=10), parse_spec(SPEC, cases=3)
    assert case_inputs(spec10, 2) == case_inputs(spec3, 2)
    assert case_inputs(spec10, 2) != case_inputs(spec10, 1)


def test_results_do_not_depend_on_the_chunk_size_or_a_process_pool(reference):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    frames_equal(montecarlo.run(SPEC, cases=10, seed=1, chunk_size=10), reference)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        frames_equal(montecarlo.run(SPEC, cases=10, seed=1, client=pool, chunk_size=3), reference)


@pytest.mark.parametrize("change, expected", [
    ({"colour": 1}, "SPEC colour: unknown key"),
    ({"parameters": {"load_mas": 100}}, "SPEC parameters.load_mas: unknown parameter"),
    ({"parameters": {"load_mass": {"gauss": {"mean": 1}}}},
     "SPEC parameters.load_mass: unknown distribution"),
    ({"parameters": {"load_mass": {"normal": {"mean": 100}}}}, "missing 'std'"),
    ({"parameters": {"gamma0": {"uniform": {"low": 0, "high": 3}}}}, "parameters.gamma0: case"),
    ({"parameters": {"wind_direction": 400}}, "parameters.wind_direction: case 0: 400"),
    ({"parameters": {"porosity": {"choice": [0.05]}}}, "parameters.porosity"),
    ({"events": [{"wind_gust": {"t": 1, "amplitude": 3}}]}, "events[0].wind_gust: missing 'duration'"),
    ({"events": [{"kick": {"t": 1, "delta_gamma": 9, "delta_omega": 0}}]}, "event0.kick.delta_gamma"),
    ({"cases": 0}, "SPEC cases"),
])
def test_a_bad_spec_names_the_key_and_the_problem(change, expected):
    with pytest.raises(SpecError) as exc:
        parse_spec({**SPEC, "cases": 3, **change})
    assert expected in str(exc.value) and "\n" not in str(exc.value)


def cli(*args, **kwargs):
    env = {**os.environ, "PYTHONPATH": str(REPO), "AMENT_PREFIX_PATH": sys.prefix}
    return subprocess.run([sys.executable, "-m", "parachute_sim.cli", "montecarlo", *args],
                          env=env, capture_output=True, text=True, timeout=240, **kwargs)


def test_the_cli_refuses_a_bad_spec_with_exit_2(tmp_path):
    spec = tmp_path / "bad.yaml"
    spec.write_text(yaml.safe_dump({**SPEC, "parameters": {"load_mass": {"normal": {"mean": -5, "std": 1}}}}))
    r = cli(str(spec), "--cases", "2", "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "parameters.load_mass" in r.stderr


def test_the_cli_writes_the_table_summary_and_figures(tmp_path, reference):
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(SPEC))
    r = cli(str(spec), "--cases", "10", "--seed", "1", "--chunk-size", "4", "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out"
    frames_equal(pd.read_parquet(out / "cases.parquet"), reference)
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == {"ok": 10, "diverged": 0, "no_touchdown": 0}
    land = s["landing"]
    assert land["cep50_m"] <= land["cep95_m"] <= land["cep99_m"]
    assert math.isclose(land["mean_east_m"], reference["touchdown_east_m"].mean(), rel_tol=1e-12)
    e = land["ellipses"]
    assert e["3sigma"]["semi_major_m"] == pytest.approx(3 * e["1sigma"]["semi_major_m"])
    assert set(s["outputs"]) == set(OUTPUT_COLUMNS)
    for f in ("landing.png", "max_abs_gamma.png", "k1.png"):
        assert (out / f).stat().st_size > 1000
    assert "case/s" in r.stderr                              # the tqdm bar


def test_ctrl_c_leaves_resumable_chunks(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(SPEC))
    out = tmp_path / "out"
    args = [str(spec), "--cases", "40", "--seed", "1", "--chunk-size", "2", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(REPO), "AMENT_PREFIX_PATH": sys.prefix}
    p = subprocess.Popen([sys.executable, "-m", "parachute_sim.cli", "montecarlo", *args], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "chunks").glob("*.parquet"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130
    written = sorted((out / "chunks").glob("*.parquet"))
    assert 2 <= len(written) < 20
    done = pd.concat([pd.read_parquet(f) for f in written])
    assert not (out / "cases.parquet").exists()
    r = cli(*args, "--resume")
    assert r.returncode == 0, r.stderr
    final = pd.read_parquet(out / "cases.parquet")
    assert list(final["case"]) == list(range(40))
    for f in written:                                       # not recomputed: the same files
        assert f.exists()
    frames_equal(final[final["case"].isin(done["case"])], done.sort_values("case"))
    frames_equal(final, montecarlo.run(SPEC, cases=40, seed=1, chunk_size=40))


def test_a_worker_killed_mid_run_on_a_local_cluster(reference):
    from distributed import Client, LocalCluster
    spec = parse_spec(SPEC, cases=10, seed=1)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        pids = client.run(os.getpid)
        assert len(set(pids.values())) == 2 and os.getpid() not in pids.values()
        killed = []

        def progress(n, initial=None):
            if initial is None and not killed:                # after the first chunk: kill a worker
                victim = next(iter(pids.values()))
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)

        frame = run_cases(spec, client=client, chunk_size=1, progress=progress)
    assert killed
    frames_equal(frame, reference)
