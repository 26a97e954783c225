"""The point-mass model (``model=point_mass``): its steady descent against the planar model's v0
and the closed form of a drag-limited descent, the air it moves with, and every front end: simulate,
the node's run core and a node process, recordings, rerun, scenario, montecarlo, analyze and
identify (which refuses it)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from parachute_sim.physics import registry
from parachute_sim.physics.errors import InputError
from parachute_sim.physics.model import ParachuteModel
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.point_mass import OUTPUT_NAMES, PointMassModel
from parachute_sim.physics.simulator import Simulator, simulate
from parachute_sim.recording.flight import compare, recorded_flight, resimulate
from parachute_sim.recording.runs import read_run

HEADER = "t,east,north,up,v_east,v_north,v_up,w_east,w_north,w_up,phase,drag_area,line_tension"
COL = {n: i for i, n in enumerate(OUTPUT_NAMES)}
RK4 = ("--method", "rk4", "--output-dt", 0.02)


def error_line(r) -> str:
    """The one error line of a command that failed with exit status 2."""
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("parachute-sim: error: "), r.stderr
    return lines[0]


# -- the physics ------------------------------------------------------------------------------------

def test_it_is_registered_and_the_model_parameter_allows_it():
    assert "point_mass" in registry.names()
    kind = registry.kind("point_mass")
    assert kind.output_names == tuple(HEADER.split(",")) and kind.state_label == HEADER
    assert not kind.kicks and not kind.identifiable and kind.analysis.swing is None
    assert Parameters.create(model="point_mass").model == "point_mass"


@pytest.mark.parametrize("overrides", [{}, {"load_mass": 140.0, "porosity": 0.096},
                                       {"atmosphere": "isa", "altitude": 4000.0}])
def test_its_steady_descent_speed_is_the_planar_model_s_v0(overrides):
    """Same parameters, same speed: the planar model's v0, and sqrt(2 m_l g / (rho C_D0 S))
    computed here from the parameters and the table's C_D0; the flight keeps it."""
    p = Parameters.create(model="point_mass", **overrides)
    planar = ParachuteModel(p.replace(model="planar"))
    rho = planar.density(0.0)
    v0 = math.sqrt(2.0 * p.load_mass * p.gravity / (rho * planar.table.C_D0 * p.reference_area))
    model = PointMassModel(p)
    assert model.steady_descent_velocity() == pytest.approx(planar.steady_descent_velocity(), rel=1e-15)
    assert model.steady_descent_velocity() == pytest.approx(v0, rel=1e-14)
    planar_flight = simulate(p.replace(model="planar", gamma0=0.0, omega0=0.0), 2.0, 0.1,
                             method="rk4")
    flight = simulate(p, 2.0, 0.1, method="rk4")
    assert np.allclose(-flight["v_up"][:5], planar_flight["v"][:5], rtol=1e-9, atol=0)
    if p.atmosphere == "constant":
        assert np.allclose(flight["v_up"], -v0, rtol=1e-12, atol=0)


def test_an_updraft_step_relaxes_as_the_closed_form_of_quadratic_drag():
    """A wind input of W up at t = 0: the relative descent speed starts at v0 + W and follows
    (m_l + m_c) ds/dt = m_l g - rho/2 C_D0 S s^2, whose solution is s = v0 coth(k v0 t / M + c)."""
    p = Parameters.create(model="point_mass")
    sim = Simulator(p, 0.01)
    W = 4.0
    sim.set_wind_input(0.0, W)
    model = sim.model
    v0 = model.steady_descent_velocity()
    M = p.load_mass + p.apparent_mass * p.air_density / 1.225
    k = 0.5 * p.air_density * model.table.C_D0 * p.reference_area
    c = math.atanh(v0 / (v0 + W))                       # arcoth((v0 + W) / v0)
    for _ in range(10):
        sim.step(1.0)
        s = W - sim.state[5]
        want = v0 / math.tanh(k * v0 * sim.t / M + c)
        assert s == pytest.approx(want, rel=1e-9), sim.t
    assert sim.state[3] == 0.0 and sim.state[4] == 0.0


@pytest.mark.parametrize("method", ["rk4", "adaptive"])
def test_in_a_uniform_wind_it_moves_with_the_air_exactly(method):
    p = Parameters.create(model="point_mass", wind_speed=7.0, wind_direction=30.0)
    run = simulate(p, 30.0, 0.5, method=method)
    w_east, w_north = 7.0 * math.sin(math.radians(30.0)), 7.0 * math.cos(math.radians(30.0))
    assert np.all(run["w_east"] == w_east) and np.all(run["w_north"] == w_north)
    assert np.all(run["v_east"] == w_east) and np.all(run["v_north"] == w_north)
    assert np.allclose(run["east"], w_east * run["t"], rtol=1e-12, atol=1e-9)
    assert np.allclose(run["north"], w_north * run["t"], rtol=1e-12, atol=1e-9)


def test_a_kick_is_refused_and_a_gust_moves_it():
    p = Parameters.create(model="point_mass")
    from parachute_sim.physics.scenario import parse_scenario
    kicked = parse_scenario("events:\n  - {t: 1.0, kick: {delta_gamma: 0.1, delta_omega: 0}}\n")
    with pytest.raises(InputError, match="point_mass.*no swing angle"):
        simulate(p, 5.0, 0.1, method="rk4", scenario=kicked)
    gust = parse_scenario("events:\n  - {t: 1.0, wind_gust: {amplitude: 5.0, duration: 2.0, "
                          "direction: horizontal}}\n")
    run = simulate(p, 10.0, 0.1, method="rk4", scenario=gust)
    assert np.max(run["v_north"]) > 1.0 and abs(run["v_north"][-1]) < np.max(run["v_north"])


# -- the command line, recordings ------------------------------------------------------------------

@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """``simulate -p model=point_mass`` to the ground from 200 m in a wind: (CSV, MCAP)."""
    from conftest import run_cli
    d = tmp_path_factory.mktemp("point_mass")
    r = run_cli("simulate", "-p", "model=point_mass", "-p", "altitude=200", "-p", "wind_speed=3",
                "-p", "wind_direction=45", "--duration", 60, *RK4, "--csv", d / "run.csv",
                "--mcap", d / "run.mcap")
    assert r.returncode == 0, r.stderr
    return d / "run.csv", d / "run.mcap"


def test_simulate_writes_the_point_columns_and_the_recording_holds_them(flown):
    csv, mcap = flown
    assert open(csv).readline().strip() == HEADER
    run = read_run(mcap)
    assert run.model == "point_mass" and run.output_names == OUTPUT_NAMES
    assert any(e["kind"] == "ground_contact" for e in run.events)
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert np.allclose(run.table, table, rtol=1e-11, atol=1e-9)
    assert run.table[-1, COL["up"]] == pytest.approx(-200.0, abs=1e-9)


def test_rerun_reproduces_the_recording_and_compares_the_landing_points(flown, cli):
    _, mcap = flown
    flight = recorded_flight(mcap)
    assert compare(flight.run, resimulate(flight)).reproduced
    r = cli("rerun", mcap)
    assert r.returncode == 0 and r.stdout.startswith("reproduced"), r.stdout + r.stderr
    r = cli("rerun", mcap, "-p", "wind_speed=4")          # a change: the landing points compared
    assert r.returncode == 0 and "touchdown east [m]" in r.stdout, r.stdout + r.stderr
    assert "gamma" not in r.stdout


def test_scenario_of_the_recording_flies_the_same_rows(flown, cli, tmp_path):
    _, mcap = flown
    out = tmp_path / "scenario.yaml"
    r = cli("scenario", mcap, "--out", out)
    assert r.returncode == 0, r.stderr
    r = cli("simulate", "--scenario", out, "--duration", 60, *RK4, "--csv", tmp_path / "again.csv")
    assert r.returncode == 0, r.stderr
    assert np.array_equal(np.loadtxt(tmp_path / "again.csv", delimiter=",", skiprows=1),
                          np.loadtxt(flown[0], delimiter=",", skiprows=1))


def test_a_turbulent_recording_reruns_exactly(cli, tmp_path):
    rec = tmp_path / "turbulent.mcap"
    r = cli("simulate", "-p", "model=point_mass", "-p", "turbulence=moderate", "-p", "wind_speed=5",
            "--duration", 5, *RK4, "--mcap", rec)
    assert r.returncode == 0, r.stderr
    run = read_run(rec)
    assert np.std(run.table[:, COL["w_north"]]) > 0.01 and np.std(run.table[:, COL["w_east"]]) > 0.01
    r = cli("rerun", rec)
    assert r.returncode == 0 and r.stdout.startswith("reproduced"), r.stdout + r.stderr


def test_analyze_gives_touchdown_and_drift_and_says_there_are_no_oscillations(flown, cli):
    csv, mcap = flown
    r = cli("analyze", mcap)
    assert r.returncode == 0, r.stderr
    assert "oscillations: none: the model has no swing angle" in r.stdout
    assert "touchdown at t = " in r.stdout
    summary = json.loads(cli("analyze", mcap, "--json").stdout)
    assert summary["model"] == "point_mass" and summary["oscillations"] == []
    w = 3.0 * math.sin(math.radians(45.0))
    assert summary["drift_east_mps"] == pytest.approx(w, rel=1e-9)
    assert summary["drift_north_mps"] == pytest.approx(w, rel=1e-9)
    td = summary["touchdown"]
    assert td["east_m"] == pytest.approx(w * td["t_s"], rel=1e-9)
    assert json.loads(cli("analyze", csv, "--json").stdout)["touchdown"] is None   # no events


def test_identify_refuses_it_with_one_line(flown, cli, tmp_path):
    csv, mcap = flown
    for flight in (csv, mcap):
        line = error_line(cli("identify", flight, "--out", tmp_path / "id"))
        assert "point_mass" in line and "identify fits" in line, line


def test_a_scenario_kick_is_refused_with_one_line(cli, tmp_path):
    path = tmp_path / "kick.yaml"
    path.write_text("parameters: {model: point_mass}\n"
                    "events:\n  - {t: 1, kick: {delta_gamma: 0.1, delta_omega: 0}}\n")
    line = error_line(cli("simulate", "--scenario", path, "--duration", 2, "--csv", tmp_path / "x.csv"))
    assert "no swing angle" in line
    assert not (tmp_path / "x.csv").exists()


def test_montecarlo_flies_its_cases_to_their_landing_points(cli, tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text("cases: 4\nseed: 1\nduration: 100\noutput_dt: 0.1\nparameters:\n"
                    "  model: point_mass\n  altitude: 100\n  wind_speed: {uniform: {low: 2, high: 6}}\n"
                    "  wind_direction: 90\n")
    r = cli("montecarlo", spec, "--out", tmp_path / "mc", timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    import pandas as pd
    table = pd.read_parquet(tmp_path / "mc" / "cases.parquet")
    assert list(table["status"]) == ["ok"] * 4
    # toward east with the wind: the landing point is the wind speed times the time of fall
    assert np.allclose(table["touchdown_east_m"],
                       table["wind_speed"] * table["touchdown_t_s"], rtol=1e-9)
    assert np.allclose(table["touchdown_north_m"], 0.0, atol=1e-6)
    assert table["max_abs_gamma_rad"].isna().all()


# -- the node ------------------------------------------------------------------------------------------

def test_the_run_core_sends_the_state_with_its_label_and_identity_poses():
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray
    from test_run import Clock, Out, values

    from parachute_sim.ros.run import SimulationRun
    from parachute_sim.ros.settings import Settings
    v = values(model="point_mass", wind_speed=2.0)
    out = Out()
    run = SimulationRun(Settings.from_values(v), v, out, "/parachute_sim", wall_clock=Clock())
    run.start()
    for _ in range(100):
        run.tick()
    assert out.messages("~/state", Float64MultiArray)[-1].layout.dim[0].label == HEADER
    rows = out.states()
    want = simulate(Parameters.create(model="point_mass", wind_speed=2.0), 2.0, 0.02, method="rk4")
    assert len(rows) == 101
    for got, row in zip(rows, want.table, strict=True):
        assert got == pytest.approx(list(row), abs=1e-9, rel=0)
    load = [deserialize_message(d, PoseStamped).pose for n, d, _ in out.sent if n == "~/load/pose"]
    canopy = [deserialize_message(d, PoseStamped).pose for n, d, _ in out.sent if n == "~/canopy/pose"]
    p = Parameters.create()
    for a, b, row in zip(load, canopy, rows, strict=True):
        for pose in (a, b):
            o = pose.orientation
            assert (o.x, o.y, o.z, o.w) == (0.0, 0.0, 0.0, 1.0)
        assert (a.position.x, a.position.y) == (row[COL["east"]], row[COL["north"]])
        assert a.position.z == pytest.approx(p.altitude + row[COL["up"]], abs=1e-9)
        assert (b.position.x, b.position.y) == (a.position.x, a.position.y)
        assert b.position.z - a.position.z == pytest.approx(p.line_length, abs=1e-9)


def test_a_node_process_flies_it_refuses_the_kick_and_its_recording_reruns(start_node, ros_client,
                                                                             tmp_path, cli):
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import Trigger
    rec = tmp_path / "node.mcap"
    node = start_node("-p", "model:=point_mass", "-p", "real_time_factor:=1.0", "-p", "duration:=3.0",
                      "-p", "wind_speed:=2.0", record_path=rec)
    c = ros_client
    states = c.subscribe(Float64MultiArray, "/parachute_sim/state", 1000)
    assert c.wait_for(lambda: len(states) > 5, 60), node.log
    assert states[-1].layout.dim[0].label == HEADER and len(states[-1].data) == 13
    answer = c.call(Trigger, "/parachute_sim/apply_gust")
    assert not answer.success and "no swing angle" in answer.message
    assert node.wait(60) == 0, node.log
    r = cli("rerun", rec)
    assert r.returncode == 0 and r.stdout.startswith("reproduced"), r.stdout + r.stderr
