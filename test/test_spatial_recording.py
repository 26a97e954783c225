"""Recordings of spatial runs: ``simulate -p model=spatial --mcap`` writes the run as the
node records it, and ``read_run``, ``rerun``, ``scenario`` and ``analyze`` read it; planar recordings
read as before; bad spatial recordings are refused with one line (exit status 2)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from parachute_sim.physics.model import OUTPUT_NAMES as PLANAR_NAMES
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.scenario import load_scenario
from parachute_sim.physics.simulator import simulate
from parachute_sim.physics.spatial import OUTPUT_NAMES as SPATIAL_NAMES
from parachute_sim.physics.spatial import SpatialModel
from parachute_sim.recording.flight import compare, recorded_flight, resimulate
from parachute_sim.recording.reader import RecordingReadError, read_messages
from parachute_sim.recording.runs import float64_multi_array, read_run

STATE = "/parachute_sim/state"
#: A spatial flight with every kind of scenario event: a kick toward 1.2 rad (off the east axis,
#: between two step boundaries), a gust, a set and a reset, in a steady wind toward north-east.
SCENARIO = """\
parameters: {model: spatial, omega0_vertical: 0.2, azimuth0: 0.4, wind_speed: 2.0, wind_direction: 45.0}
events:
  - {t: 1.01, kick: {delta_gamma: 0.2, delta_omega: 0.1, azimuth: 1.2}}
  - {t: 2.0, wind_gust: {amplitude: 3.0, duration: 1.0, direction: horizontal}}
  - {t: 3.0, set: {load_mass: 110.0}}
  - {t: 4.0, reset: {}}
"""
RK4 = ("--method", "rk4", "--output-dt", 0.02)


def error_line(r) -> str:
    """The one error line of a run that failed with exit status 2 (after any warnings)."""
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [x for x in r.stderr.strip().splitlines() if not x.startswith("parachute-sim: warning: ")]
    assert len(lines) == 1 and lines[0].startswith("parachute-sim: error: "), r.stderr
    assert r.stderr.strip().splitlines()[-1] == lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """The scenario flown by simulate at the node's fixed step: (directory, scenario, MCAP, CSV)."""
    from conftest import run_cli
    d = tmp_path_factory.mktemp("spatial_recording")
    (d / "flight.yaml").write_text(SCENARIO)
    r = run_cli("simulate", "--scenario", d / "flight.yaml", "--duration", 6, *RK4,
                "--mcap", d / "flight.mcap", "--csv", d / "flight.csv", timeout=600)
    assert r.returncode == 0, r.stderr
    return d, d / "flight.yaml", d / "flight.mcap", d / "flight.csv"


def test_simulate_mcap_of_a_spatial_run_reads_back_as_its_rows(flown):
    d, scenario_path, mcap, csv = flown
    scenario = load_scenario(scenario_path)
    params = Parameters.create(scenario.parameters)
    result = simulate(params, 6.0, 0.02, method="rk4", scenario=scenario)
    run = read_run(mcap)
    assert run.model == "spatial" and run.output_names == SPATIAL_NAMES
    assert run.table.shape == (301, 24)
    assert np.array_equal(run.table, result.table)              # float64 on the wire: exact
    table = np.loadtxt(csv, delimiter=",", skiprows=1)           # the CSV: 12 significant digits
    assert np.allclose(run.table, table, rtol=1e-11, atol=1e-12)
    # the state's label is the spatial header, the start event says model spatial
    labels = {float64_multi_array(m.data)[0] for m in read_messages(mcap, [STATE])}
    assert labels == {",".join(SPATIAL_NAMES)}
    start = next(e for e in run.events if e["kind"] == "start")
    assert start["values"]["model"] == "spatial" and start["values"]["method"] == "rk4"
    # the scenario's events as the node records them, at the step boundary they were applied at
    kinds = [(e["kind"], round(e["t_s"], 9)) for e in run.events]
    assert kinds == [("start", 0.0), ("kick", 1.02), ("wind_gust", 2.0), ("set", 3.0),
                     ("reset", 4.0), ("end", 6.0)]
    gust = next(e for e in run.events if e["kind"] == "kick")
    assert float(gust["values"]["azimuth"]) == 1.2


def test_spatial_poses_and_wind_are_the_rows_in_the_world_frame(flown):
    """The load pose is the row's position (altitude + up) and quaternion; the canopy is s along
    the quaternion's body z axis from the load; ~/wind is the row's (w_east, w_north, w_up)."""
    import struct
    _, _, mcap, _ = flown
    run = read_run(mcap)
    col = {n: run.table[:, i] for i, n in enumerate(SPATIAL_NAMES)}
    poses = {}
    for m in read_messages(mcap, ["/parachute_sim/load/pose", "/parachute_sim/canopy/pose",
                                  "/parachute_sim/wind"]):
        n = 3 if m.topic.endswith("wind") else 7   # the message ends with its doubles (no padding)
        poses.setdefault(m.topic, []).append(struct.unpack_from(f"<{n}d", m.data, len(m.data) - 8 * n))
    load = np.array(poses["/parachute_sim/load/pose"])
    canopy = np.array(poses["/parachute_sim/canopy/pose"])
    wind = np.array(poses["/parachute_sim/wind"])
    p = Parameters.create({})
    assert np.allclose(load[:, 0], col["east"], atol=1e-12)
    assert np.allclose(load[:, 1], col["north"], atol=1e-12)
    assert np.allclose(load[:, 2], p.altitude + col["up"], atol=1e-9)
    q = np.column_stack([col["q_x"], col["q_y"], col["q_z"], col["q_w"]])
    assert np.array_equal(load[:, 3:], q) and np.array_equal(canopy[:, 3:], q)
    qx, qy, qz, qw = q.T                          # e3 = R(q) (0, 0, 1), written out independently
    e3 = np.column_stack([2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx ** 2 + qy ** 2)])
    distance = np.linalg.norm(canopy[:, :3] - load[:, :3], axis=1)
    assert np.allclose(distance, SpatialModel(p).s, atol=1e-9)    # C = L + s e3, a rigid system
    assert np.allclose((canopy[:, :3] - load[:, :3]) / distance[:, None], e3, atol=1e-9)
    assert np.allclose(wind, np.column_stack([col["w_east"], col["w_north"], col["w_up"]]), atol=0)
    assert np.allclose(wind[0, :2], [2.0 * math.sin(math.radians(45.0))] * 2, atol=1e-12)


def test_rerun_reproduces_the_spatial_recording_and_a_change_changes_it(flown, cli):
    _, _, mcap, _ = flown
    flight = recorded_flight(mcap)
    assert flight.values["model"] == "spatial"
    assert [e.kind for e in flight.events] == ["kick", "wind_gust", "set", "reset"]
    assert flight.events[0].values == {"delta_gamma": 0.2, "delta_omega": 0.1, "azimuth": 1.2}
    result = resimulate(flight)
    assert result.output_names == SPATIAL_NAMES
    comparison = compare(flight.run, result)
    assert comparison.reproduced and comparison.samples == 301, comparison.describe()
    r = cli("rerun", mcap, "--csv", flown[0] / "rerun.csv")
    assert r.returncode == 0 and r.stdout.startswith("reproduced: all 301"), r.stdout + r.stderr
    assert open(flown[0] / "rerun.csv").readline().strip() == ",".join(SPATIAL_NAMES)
    # the kick's azimuth is flown: without it the flight differs from the first sample after the
    # kick on (the recorded row at the kick's t = 1.02 s is before it)
    flight.events[0].values["azimuth"] = 0.0
    other = compare(flight.run, resimulate(flight))
    assert not other.reproduced and other.t == pytest.approx(1.04)
    # a changed start value changes the flight; the figures name the spatial touchdown columns
    heavier = resimulate(recorded_flight(mcap), {"load_mass": "130"})
    assert not compare(flight.run, heavier).reproduced
    assert heavier.table[50, 0] == pytest.approx(flight.run.table[50, 0]) == 1.0
    assert np.max(np.abs(heavier.table[50] - flight.run.table[50])) > 0.01
    r = cli("rerun", mcap, "-p", "load_mass=130", "--plots", flown[0] / "plots",
            "--mcap", flown[0] / "heavy.mcap")
    assert r.returncode == 0, r.stderr
    assert "touchdown north [m]" in r.stdout and "first T [s]" in r.stdout
    assert sorted(p.name for p in (flown[0] / "plots").iterdir()) == [
        "coning.png", "gamma.png", "ground_track.png", "period_damping.png"]
    again = read_run(flown[0] / "heavy.mcap")
    assert again.model == "spatial" and np.array_equal(again.table, heavier.table)


def test_rerun_of_an_adaptive_spatial_recording_flies_its_method_again(tmp_path, cli):
    """The start event of ``simulate --mcap`` carries the method, its tolerances and output step:
    the re-flight is the same DOP853 flight, within the rerun tolerance and without a warning."""
    rec = tmp_path / "adaptive.mcap"
    r = cli("simulate", "-p", "model=spatial", "-p", "omega0_vertical=0.3", "-p", "azimuth0=2.0",
            "--duration", 5, "--output-dt", 0.1, "--mcap", rec)
    assert r.returncode == 0, r.stderr
    flight = recorded_flight(rec)
    assert flight.method == "adaptive" and flight.output_dt == 0.1 and not flight.warnings
    assert compare(flight.run, resimulate(flight)).reproduced


def test_scenario_of_a_spatial_recording_flies_the_same_rows(flown, cli):
    d, _, mcap, csv = flown
    out = d / "again.yaml"
    r = cli("scenario", mcap, "--out", out)
    assert r.returncode == 0, r.stderr
    scenario = load_scenario(out)
    assert scenario.parameters["model"] == "spatial"
    assert [(e.t, e.kind) for e in scenario.events] == [(1.02, "kick"), (2.0, "wind_gust"),
                                                        (3.0, "set"), (4.0, "reset")]
    assert scenario.events[0].values["azimuth"] == 1.2
    for extra in ((), ("-p", "model=spatial")):
        again = d / f"again{len(extra)}.csv"
        r = cli("simulate", "--scenario", out, "--duration", 6, *RK4, "--csv", again, *extra)
        assert r.returncode == 0, r.stderr
        assert again.read_text() == csv.read_text()


def _numbers_close(a, b, path="") -> None:
    """Equal structure and strings; numbers to the CSV's 12 significant digits (rel. 1e-8)."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _numbers_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _numbers_close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=1e-8, abs=1e-9), path
    else:
        assert a == b, path


def test_analyze_of_the_spatial_recording_is_the_analysis_of_its_csv(tmp_path, cli):
    mcap, csv = tmp_path / "cone.mcap", tmp_path / "cone.csv"
    r = cli("simulate", "-p", "model=spatial", "-p", "porosity=0.0", "-p", "omega0_vertical=0.4",
            "--duration", 40, "--mcap", mcap, "--csv", csv)
    assert r.returncode == 0, r.stderr
    a = cli("analyze", mcap, "--json")
    b = cli("analyze", csv, "--json")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    recording, table = json.loads(a.stdout), json.loads(b.stdout)
    assert recording["model"] == "spatial" and recording["state_topic"] == STATE
    assert [e["kind"] for e in recording["events"]] == ["start", "end"] and table["events"] == []
    for key in ("source", "format", "state_topic", "truncated", "message_counts", "events"):
        recording.pop(key, None)
        table.pop(key, None)
    assert len(recording["oscillations"]) >= 2
    for a, b in zip(recording["segments"], table["segments"]):   # a CSV has no parameters: its
        assert a["oscillation"] == b["oscillation"] == "regular"   # swing is judged against its own
        assert b["linear_period_s"] is None                        # median half-period
        for key in ("linear_period_s", "half_period_ratio", "reference_period_s"):
            a.pop(key), b.pop(key)
    _numbers_close(recording, table)
    text = cli("analyze", mcap, "--plots", tmp_path / "plots")
    assert text.returncode == 0, text.stderr
    assert "oscillations of the swing angle" in text.stdout and "ground track:" in text.stdout
    assert "coning" in text.stdout
    assert {"ground_track.png", "coning.png"} <= {p.name for p in (tmp_path / "plots").iterdir()}


def test_a_spatial_ground_contact_is_the_touchdown_of_its_analysis(tmp_path, cli):
    mcap = tmp_path / "low.mcap"
    r = cli("simulate", "-p", "model=spatial", "-p", "altitude=30", "-p", "azimuth0=1.0",
            "--duration", 60, "--mcap", mcap)
    assert r.returncode == 0 and "ground contact" in r.stderr, r.stderr
    run = read_run(mcap)
    contact = next(e for e in run.events if e["kind"] == "ground_contact")
    assert contact["t_s"] == pytest.approx(run.table[-1, 0], abs=1e-9)
    assert float(contact["values"]["north"]) == run.table[-1, SPATIAL_NAMES.index("north")]
    summary = json.loads(cli("analyze", mcap, "--json").stdout)
    assert summary["touchdown"]["t_s"] == pytest.approx(contact["t_s"], abs=1e-9)
    assert summary["touchdown"]["north_m"] == pytest.approx(run.table[-1, SPATIAL_NAMES.index("north")])
    # rerun with a change flies to its own ground contact (the recording ended at one)
    r = cli("rerun", mcap, "-p", "load_mass=120")
    assert r.returncode == 0, r.stderr
    touchdown = next(x for x in r.stdout.splitlines() if x.startswith("touchdown t [s]")).split()
    assert float(touchdown[4]) < float(touchdown[3])                # heavier: lands sooner


def test_a_planar_recording_reads_as_before(tmp_path, cli):
    (tmp_path / "kick.yaml").write_text("events:\n  - {t: 0.5, kick: {delta_gamma: 0.1, "
                                        "delta_omega: 0.0}}\n")
    mcap = tmp_path / "planar.mcap"
    r = cli("simulate", "--scenario", tmp_path / "kick.yaml", "--duration", 2, *RK4, "--mcap", mcap)
    assert r.returncode == 0, r.stderr
    run = read_run(mcap)
    assert run.model == "planar" and run.output_names == PLANAR_NAMES and run.table.shape == (101, 18)
    scenario = load_scenario(tmp_path / "kick.yaml")
    result = simulate(Parameters.create({}), 2.0, 0.02, method="rk4", scenario=scenario)
    assert np.array_equal(run.table, result.table)
    assert set(run.columns()) == set(PLANAR_NAMES)
    flight = recorded_flight(mcap)
    assert flight.events[0].values == {"delta_gamma": 0.1, "delta_omega": 0.0}   # no azimuth
    assert compare(flight.run, resimulate(flight)).reproduced
    r = cli("scenario", mcap)
    assert r.returncode == 0 and "azimuth:" not in r.stdout.replace("gust.azimuth", ""), r.stdout


def _recording(path, label: str, rows, model: str = "spatial", left_out=()):
    """A recording with a start event of ``model`` (its parameters but ``left_out``) and ``rows``
    on ~/state under ``label``."""
    from parachute_sim.recording.definitions import QosDescription
    from parachute_sim.recording.rosbag2 import McapRecorder
    from parachute_sim.ros import cdr
    from parachute_sim.ros.messages import event_message
    params = {k: v for k, v in Parameters.create({"model": model}).as_dict().items()
              if k not in left_out}
    with McapRecorder(path) as rec:
        state = rec.add_topic(STATE, "std_msgs/msg/Float64MultiArray", QosDescription())
        events = rec.add_topic("/parachute_sim/events", "diagnostic_msgs/msg/DiagnosticStatus",
                               QosDescription())
        rec.write(events, event_message(0, "start", "started", "OK", params), 0)
        for k, row in enumerate(rows):
            rec.write(state, cdr.Float64MultiArraySerializer(label, len(row))(row), k * 20_000_000)
    return path


def test_bad_spatial_recordings_are_refused_with_one_line(tmp_path, cli):
    good = read_run(simulate_spatial_mcap(tmp_path, cli)).table
    label = ",".join(SPATIAL_NAMES)
    cases = {
        "short.mcap": (label, [list(r[:23]) for r in good[:3]], "spatial", "23 values"),
        "relabelled.mcap": (label.replace("q_w", "q_x"), [list(r) for r in good[:3]], "spatial",
                            "the 24 spatial columns"),
        "mixed.mcap": (label.replace("east_c", "x_c"), [list(r) for r in good[:3]], "spatial",
                       "unknown column 'x_c'"),
        "model.mcap": (label, [list(r) for r in good[:3]], "planar", "model 'planar'"),
    }
    for name, (text, rows, model, says) in cases.items():
        path = _recording(tmp_path / name, text, rows, model)
        for command in ("rerun", "scenario", "analyze"):
            if name == "model.mcap" and command == "analyze":
                continue                          # analyze reads the rows, not the start event
            line = error_line(cli(command, path))
            assert says in line and name in line, (command, line)
    with pytest.raises(RecordingReadError, match="23 values"):
        read_run(tmp_path / "short.mcap")
    # a layout that changes within the recording
    rows = [list(good[0]), list(good[1][:18])]
    path = tmp_path / "changes.mcap"
    from parachute_sim.recording.definitions import QosDescription
    from parachute_sim.recording.rosbag2 import McapRecorder
    from parachute_sim.ros import cdr
    with McapRecorder(path) as rec:
        state = rec.add_topic(STATE, "std_msgs/msg/Float64MultiArray", QosDescription())
        rec.write(state, cdr.Float64MultiArraySerializer(label, 24)(rows[0]), 0)
        rec.write(state, cdr.Float64MultiArraySerializer(",".join(PLANAR_NAMES), 18)(rows[1]), 1)
    assert "changes from the 24 columns" in error_line(cli("analyze", path))
    # a spatial recording re-flown as planar
    line = error_line(cli("rerun", tmp_path / "spatial.mcap", "-p", "model=planar"))
    assert "model 'planar'" in line and "leave model out" in line


def simulate_spatial_mcap(tmp_path, cli):
    rec = tmp_path / "spatial.mcap"
    r = cli("simulate", "-p", "model=spatial", "--duration", 1, *RK4, "--mcap", rec)
    assert r.returncode == 0, r.stderr
    return rec


def test_rerun_mcap_keeps_the_events_so_that_it_can_be_re_flown(flown, cli, tmp_path):
    """``rerun --mcap`` writes the re-flown run with the recording's kick, gust, set and reset at
    their times: its own rerun reproduces it (without them it differed from the kick on)."""
    _, _, mcap, _ = flown
    again = tmp_path / "again.mcap"
    r = cli("rerun", mcap, "-p", "load_mass=95", "--mcap", again, timeout=600)
    assert r.returncode == 0, r.stderr
    kinds = [e["kind"] for e in read_run(again).events]
    for kind in ("kick", "wind_gust", "set", "reset"):
        assert kind in kinds, kinds
    r = cli("rerun", again, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "reproduced" in r.stdout


def test_a_planar_recording_without_the_spatial_parameters_reads_without_a_warning(tmp_path):
    """A planar recording of a build before the spatial model has no wind_direction, azimuth0, ...
    in its start event; the planar flight does not depend on them: no warning. Leaving out a
    parameter it does depend on still warns."""
    from parachute_sim.physics.registry import kind
    PLANAR_IGNORED = kind("planar").ignored_parameters  # noqa: N806 (a constant of the test)
    rows = [list(simulate(Parameters.create(), 0.1, 0.1, method="rk4").table[0])]
    label = ",".join(PLANAR_NAMES)
    old = recorded_flight(_recording(tmp_path / "old.mcap", label, rows, "planar", PLANAR_IGNORED))
    listed = {n for w in old.warnings if w.endswith(": the defaults are used")
              for n in w.removeprefix("the start event carries no ").split(":")[0].split(", ")}
    assert not listed & PLANAR_IGNORED, old.warnings
    assert old.values["wind_direction"] == 0.0
    lacking = recorded_flight(_recording(tmp_path / "lacking.mcap", label, rows, "planar",
                                         PLANAR_IGNORED | {"load_mass"}))
    assert any("carries no" in w and "load_mass" in w for w in lacking.warnings), lacking.warnings
