"""parachute-sim plan: the release point against closed forms (a uniform wind, still air), and the
planned point re-flown."""

import csv
import io
import json
import math
import subprocess
import sys

import pandas as pd
import pymap3d
import pytest
import yaml

ORIGIN = {"origin_latitude": 47.37, "origin_longitude": 8.54, "origin_height": 400.0}


def _cli(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "parachute_sim.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def _plan(tmp_path, spec, *args):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    r = _cli("plan", str(path), "--out", str(tmp_path / "plan"), "--no-figures", *args)
    assert r.returncode == 0, r.stderr
    return json.loads((tmp_path / "plan" / "plan.json").read_text())


@pytest.mark.parametrize("model", ["planar", "point_mass"])
def test_in_a_uniform_wind_the_offset_is_the_wind_times_the_time_of_flight(tmp_path, model):
    """A steady start without a swing in a uniform wind W: the load moves with the air, so the
    release point is the target minus W t (t the time of flight)."""
    spec = {"cases": 2, "seed": 1, "duration": 200.0, "output_dt": 0.1,
            "parameters": {"model": model, "altitude": 300.0, "gamma0": 0.0, "wind_speed": 4.0,
                           "wind_direction": 120.0, **ORIGIN}}
    got = _plan(tmp_path, spec, "--target-east", "500", "--target-north", "-200")
    t = pd.read_parquet(tmp_path / "plan" / "cases.parquet")["touchdown_t_s"].iloc[0]
    psi = math.radians(120.0)
    assert got["release"]["east_m"] == pytest.approx(500 - 4.0 * t * math.sin(psi), abs=1e-6)
    assert got["release"]["north_m"] == pytest.approx(-200 - 4.0 * t * math.cos(psi), abs=1e-6)
    assert got["miss_m"] <= 1.0


def test_in_still_air_the_release_is_the_target_minus_the_ground_track(tmp_path):
    spec = {"cases": 2, "seed": 1, "duration": 200.0, "output_dt": 0.1,
            "parameters": {"altitude": 300.0, "gamma0": 0.3, "wind_direction": 30.0, **ORIGIN}}
    got = _plan(tmp_path, spec, "--target-east", "100", "--target-north", "100")
    r = _cli("simulate", "--duration", "200", "--output-dt", "0.1", "--method", "rk4", "-p", "altitude=300",
             "-p", "gamma0=0.3")
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    track = float(rows[-1]["y"])                     # the plane along the heading 30 deg
    psi = math.radians(30.0)
    assert got["release"]["east_m"] == pytest.approx(100 - track * math.sin(psi), abs=1e-6)
    assert got["release"]["north_m"] == pytest.approx(100 - track * math.cos(psi), abs=1e-6)


SCATTERED = {"cases": 40, "seed": 2, "duration": 200.0, "output_dt": 0.1,
             "parameters": {"altitude": 300.0, "load_mass": {"normal": {"mean": 100, "std": 10}},
                            "gamma0": {"uniform": {"low": 0.0, "high": 0.4}},
                            "wind_speed": {"truncnormal": {"mean": 6, "std": 2, "low": 0}},
                            "wind_direction": {"uniform": {"low": 40, "high": 80}},
                            "turbulence": "light", **ORIGIN}}


@pytest.mark.parametrize("aim", ["mean", "median"])
def test_the_spec_re_flown_from_the_planned_point_lands_on_the_target(tmp_path, aim):
    target = (47.3745, 8.5463)
    got = _plan(tmp_path, SCATTERED, "--target", f"{target[0]},{target[1]}", "--aim", aim,
                "--tolerance", "0.5")
    release = got["release"]
    planned = json.loads((tmp_path / "plan" / "landing.geojson").read_text())
    (marked,) = [f for f in planned["features"] if f["properties"]["kind"] == "target"]
    assert marked["geometry"]["coordinates"] == pytest.approx([target[1], target[0]], abs=1e-9)
    again = {**SCATTERED, "parameters": {**SCATTERED["parameters"], "origin_latitude": release["latitude"],
                                         "origin_longitude": release["longitude"]}}
    (tmp_path / "again.yaml").write_text(yaml.safe_dump(again))
    r = _cli("montecarlo", str(tmp_path / "again.yaml"), "--out", str(tmp_path / "again"), "--no-figures")
    assert r.returncode == 0, r.stderr
    g = json.loads((tmp_path / "again" / "landing.geojson").read_text())
    points = [f["geometry"]["coordinates"] for f in g["features"] if f["properties"]["kind"] == "landing"]
    assert len(points) == 40
    east, north, _ = pymap3d.geodetic2enu([p[1] for p in points], [p[0] for p in points], 400.0,
                                          target[0], target[1], 400.0)
    statistic = pd.Series.mean if aim == "mean" else pd.Series.median
    miss = math.hypot(statistic(pd.Series(east)), statistic(pd.Series(north)))
    assert miss <= 0.5, miss


@pytest.mark.parametrize("args,says", [
    (["--target", "95,8"], "--target"),
    (["--target", "47,8", "--target-east", "3"], "one way"),
    (["--target-east", "3"], "--target-north"),
    (["--target-east", "3", "--target-north", "4", "--release-speed", "60"], "--release-heading"),
    (["--target-east", "3", "--target-north", "4", "--release-heading", "360"], "--release-heading"),
    (["--target", "48.37,8.54"], "111 km from the SPEC's origin"),
])
def test_a_bad_target_is_refused_with_one_line_and_nothing_written(tmp_path, args, says):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(SCATTERED))
    r = _cli("plan", str(path), "--out", str(tmp_path / "plan"), *args)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and says in r.stderr, r.stderr
    assert not (tmp_path / "plan").exists()


def test_a_target_by_latitude_needs_a_placed_spec(tmp_path):
    spec = {**SCATTERED, "parameters": {k: v for k, v in SCATTERED["parameters"].items()
                                        if not k.startswith("origin_")}}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    r = _cli("plan", str(path), "--out", str(tmp_path / "plan"), "--target", "47.37,8.54")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "origin_latitude" in r.stderr, r.stderr
    assert not (tmp_path / "plan").exists()



def test_a_drop_from_release_plans_on_its_own_aircraft_and_throw(tmp_path):
    """A SPEC that starts at release: the planned point is the target minus the release flight's
    ground track (its throw included: a flight of its own, checked here), and plan.json's
    aircraft is the SPEC's heading at its release speed (still air, level: the ground speed)."""
    release = {"model": "point_mass", "start": "release", "altitude": 800.0, "release_speed": 70.0,
               "release_heading": 250.0}
    spec = {"cases": 2, "seed": 1, "duration": 300.0, "output_dt": 0.1,
            "parameters": {**release, **ORIGIN}}
    got = _plan(tmp_path, spec, "--target-east", "300", "--target-north", "-100")
    r = _cli("simulate", "--duration", "300", "--output-dt", "0.1", "--method", "rk4",
             *(a for k, v in release.items() for a in ("-p", f"{k}={v}")))
    assert r.returncode == 0, r.stderr
    last = list(csv.DictReader(io.StringIO(r.stdout)))[-1]
    throw = (float(last["east"]), float(last["north"]))
    assert math.hypot(*throw) > 100.0                          # the throw, along 250 deg
    assert got["release"]["east_m"] == pytest.approx(300 - throw[0], abs=1e-6)
    assert got["release"]["north_m"] == pytest.approx(-100 - throw[1], abs=1e-6)
    aircraft = got["aircraft"]
    assert aircraft["heading_deg"] == 250.0 and aircraft["speed_mps"] == pytest.approx(70.0)
    assert aircraft["time_before_target_s"] == pytest.approx(aircraft["along_track_m"] / 70.0)
    path = tmp_path / "spec.yaml"
    r = _cli("plan", str(path), "--target-east", "0", "--target-north", "0", "--release-heading", "90",
             "--out", str(tmp_path / "other"))
    assert r.returncode == 2 and not (tmp_path / "other").exists()
    assert "the SPEC flies start 'release' on its own release_heading" in r.stderr
