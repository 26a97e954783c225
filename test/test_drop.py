"""The drop flown by the flight engine (``start: release``, model 'point_mass'): phases, events and
line tension, checked against Pflanz's closed form, the infinite-mass opening, the steady descent,
the load's own momentum and the node's ``~/deploy``."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from parachute_sim.physics.errors import ParachuteSimError
from parachute_sim.physics.inflation import DEPLOYMENT, FREE_FALL, INFLATION, ON_GROUND, OPEN
from parachute_sim.physics.opening import pflanz_force_factor
from parachute_sim.physics.parameters import ParameterError, Parameters
from parachute_sim.physics.point_mass import PointMassModel
from parachute_sim.physics.scenario import Scenario, ScenarioEvent
from parachute_sim.physics.simulator import simulate

RHO = 1.225                     # the default constant density, kg/m^3
G = 9.81


def release(**values) -> Parameters:
    return Parameters.create({"model": "point_mass", "start": "release", **values})


def open_drag_area(p: Parameters) -> float:
    """(C_D S)_open = C_D0 pi R^2 of the shipped table (m^2)."""
    return PointMassModel(p).C_D0 * math.pi * p.canopy_radius ** 2


def airspeed(r) -> np.ndarray:
    return np.sqrt(sum((r[f"v_{a}"] - r[f"w_{a}"]) ** 2 for a in ("east", "north", "up")))


@pytest.mark.parametrize("exponent", [1.0, 2.0, 6.0])
@pytest.mark.parametrize("ballistic", [0.1, 1.0, 10.0, 100.0])
def test_the_opening_load_follows_pflanz_closed_form(exponent, ballistic):
    """Level flight from line stretch at release (no free fall, no deployment), drag area
    (C_D S)_open (t/t_f)^j from zero, gravity and apparent mass at their least (0.1 m/s^2, 0.1 kg):
    X1 = T_max / (q_ls (C_D S)_open) against Pflanz's 1/v - 1/v_ls solution, within 0.5 %."""
    mass, v_ls = (100.0 if ballistic < 10.0 else 2000.0), 60.0
    p = release(deploy_delay=0.0, deployment_time=0.0, pilot_drag_area=0.0, load_drag_area=0.0,
                gravity=0.1, apparent_mass=0.1, load_mass=mass, inflation_exponent=exponent,
                release_speed=v_ls)
    area = open_drag_area(p)
    fill_distance = 2.0 * mass / (RHO * area * ballistic)       # n D0 of A = 2 m / (rho CDS n D0)
    p = p.replace(fill_constant=fill_distance / p.nominal_diameter)
    t_f = fill_distance / v_ls
    r = simulate(p, 3.0 * t_f, t_f / 400, method="rk4", integration_step=t_f / 400)
    assert [e.kind for e in r.drop_events] == ["deploy", "line_stretch", "full_open"]
    assert r.drop_events[2].t == pytest.approx(t_f, rel=1e-12)
    force_factor = r["line_tension"].max() / (0.5 * RHO * v_ls ** 2 * area)
    assert force_factor == pytest.approx(pflanz_force_factor(ballistic, exponent), rel=5e-3)


def test_held_at_its_speed_the_line_tension_is_q_times_the_drag_area():
    """The infinite-mass (wind-tunnel) opening: a load of 1e12 kg keeps its speed, and the line
    tension at every instant of the fill is q (C_D S)(t), the curve written out here, to 1e-6."""
    p = release(deploy_delay=0.5, deployment_time=0.5, gravity=0.1, overinflation=1.0)
    p = dataclasses.replace(p, load_mass=1e12)                  # beyond the parameters' range
    r = simulate(p, 4.0, 0.01, method="rk4", integration_step=0.01)
    stretch = next(e for e in r.drop_events if e.kind == "line_stretch")
    v_ls = stretch.values["airspeed"]
    assert stretch.t == pytest.approx(1.0) and v_ls == pytest.approx(60.0, rel=1e-5)
    t_f = p.fill_constant * p.nominal_diameter / v_ls
    ls, area = p.pilot_drag_area, open_drag_area(p)
    inflating = r["phase"] == INFLATION
    assert inflating.sum() > 100
    tau = (r["t"][inflating] - stretch.t) / t_f
    curve = ls + (area - ls) * tau ** p.inflation_exponent
    np.testing.assert_allclose(r["drag_area"][inflating], curve, rtol=1e-12)
    q = 0.5 * RHO * airspeed(r)[inflating] ** 2
    np.testing.assert_allclose(r["line_tension"][inflating], q * curve, rtol=1e-6)


def test_the_phases_and_their_events_come_at_their_times():
    p = release(altitude=600.0, deploy_delay=1.5, deployment_time=0.8, release_heading=90.0)
    r = simulate(p, 200.0, 0.02, method="rk4")
    kinds = [(e.kind, e.t) for e in r.drop_events]
    assert [k for k, _ in kinds] == ["deploy", "line_stretch", "full_open"]
    deploy, stretch, full = (e.t for e in r.drop_events)
    assert (deploy, stretch) == (pytest.approx(1.5), pytest.approx(2.3))
    v_ls = r.drop_events[1].values["airspeed"]
    assert full == pytest.approx(stretch + p.fill_constant * p.nominal_diameter / v_ls, rel=1e-12)
    t, phase = r["t"], r["phase"]
    for lo, hi, want in ((0.0, deploy, FREE_FALL), (deploy, stretch, DEPLOYMENT),
                         (stretch, full, INFLATION), (full, r.ground_contact, OPEN)):
        inside = (t > lo + 1e-9) & (t < hi - 1e-9)
        assert inside.any() and np.all(phase[inside] == want), (lo, hi, want)
    assert phase[-1] == ON_GROUND and t[-1] == r.ground_contact
    # toward east at release; the load's own drag in free fall: no line force
    assert r["v_east"][0] == pytest.approx(60.0) and abs(r["v_north"][0]) < 1e-12
    falling = (t < deploy - 1e-9)
    assert np.all(np.abs(r["line_tension"][falling]) < 1e-9 * p.load_mass * G)
    # deployment: the pilot chute's drag at the lines' far end, q times its drag area
    paying_out = (t > deploy + 1e-9) & (t < stretch - 1e-9)
    q = 0.5 * RHO * airspeed(r)[paying_out] ** 2
    np.testing.assert_allclose(r["line_tension"][paying_out], q * p.pilot_drag_area, rtol=1e-9)


def test_the_line_tension_is_what_the_loads_momentum_takes():
    """T = m_l (dv/dt - g) along the line (from the load toward the canopy, against the relative
    wind), dv/dt by central differences of the output's velocity columns, through the fill and
    the open descent."""
    p = release(altitude=800.0, wind_speed=4.0, wind_direction=45.0)
    r = simulate(p, 40.0, 0.002, method="rk4", integration_step=0.002)
    t = r["t"]
    v = np.column_stack([r["v_east"], r["v_north"], r["v_up"]])
    u = v - np.column_stack([r["w_east"], r["w_north"], r["w_up"]])
    a = (v[2:] - v[:-2]) / (t[2:] - t[:-2])[:, None]
    force = p.load_mass * (a + np.array([0.0, 0.0, G]))
    e = -u[1:-1] / np.linalg.norm(u[1:-1], axis=1)[:, None]
    tension = np.einsum("ij,ij->i", force, e)
    kinks = np.array([ev.t for ev in r.drop_events])
    smooth = (np.min(np.abs(t[1:-1, None] - kinks[None, :]), axis=1) > 0.01) & (r["phase"][1:-1] >= 2)
    peak = r["line_tension"].max()
    assert peak > 3.0 * p.load_mass * G                     # an opening shock
    np.testing.assert_allclose(tension[smooth], r["line_tension"][1:-1][smooth], atol=1e-4 * peak)


def test_once_open_it_descends_as_a_steady_start_does():
    """After the opening the release flight settles at v0 = sqrt(2 m g / (rho S C_D0)), the line
    tension at m g, as a start at steady descent flies from the start."""
    p = release(altitude=3000.0)
    r = simulate(p, 60.0, 0.1, method="rk4")
    steady = simulate(p.replace(start="steady"), 60.0, 0.1, method="rk4")
    v0 = math.sqrt(2.0 * p.load_mass * G / (RHO * open_drag_area(p)))
    assert r["v_up"][-1] == pytest.approx(-v0, rel=1e-9) == steady["v_up"][-1]
    assert r["line_tension"][-1] == pytest.approx(p.load_mass * G, rel=1e-9)
    assert np.all(steady["phase"] == OPEN)
    np.testing.assert_allclose(steady["drag_area"], open_drag_area(p), rtol=1e-15)
    np.testing.assert_allclose(steady["line_tension"], p.load_mass * G, rtol=1e-12)


@pytest.mark.parametrize("method", ["rk4", "adaptive"])
def test_an_altitude_trigger_deploys_at_its_altitude(method):
    p = release(altitude=1000.0, deploy_trigger="altitude", deploy_altitude=900.0)
    r = simulate(p, 30.0, 0.02, method=method)
    deploy = r.drop_events[0]
    assert deploy.kind == "deploy" and deploy.values == {"trigger": "altitude"}
    before = r.table[r["t"] <= deploy.t + 1e-12][-1]
    up = r.output_names.index("up")
    if method == "adaptive":                      # at the located crossing
        height = p.altitude + np.interp(deploy.t, r["t"], r["up"])
        assert height == pytest.approx(900.0, abs=0.05)
    else:                                         # the first step boundary at or below it
        assert p.altitude + before[up] <= 900.0 + 1e-6
        previous = r.table[r["t"] < deploy.t - 1e-9][-1]
        assert p.altitude + previous[up] > 900.0


def test_a_scenario_deploys_a_manual_trigger_and_a_second_deploy_is_refused():
    p = release(altitude=800.0, deploy_trigger="manual")
    deploy = Scenario(events=(ScenarioEvent(3.0, "deploy", {}),))
    r = simulate(p, 20.0, 0.02, method="rk4", scenario=deploy)
    assert [(e.kind, round(e.t, 9)) for e in r.drop_events][:1] == [("line_stretch", 4.0)]
    assert np.all(r["phase"][r["t"] < 3.0 - 1e-9] == FREE_FALL)
    free = simulate(p, 20.0, 0.02, method="rk4")
    assert not free.drop_events and np.all(free["phase"][:-1] == FREE_FALL)   # never deployed
    assert free["phase"][-1] == ON_GROUND
    with pytest.raises(ParachuteSimError, match="deployed already"):
        simulate(p.replace(deploy_trigger="time"), 20.0, 0.02, method="rk4", scenario=deploy)


def test_a_reset_releases_again_at_its_time():
    p = release(altitude=2000.0, deploy_delay=2.0)
    r = simulate(p, 30.0, 0.02, method="rk4",
                 scenario=Scenario(events=(ScenarioEvent(10.0, "reset", {}),)))
    deploys = [e.t for e in r.drop_events if e.kind == "deploy"]
    assert deploys == [pytest.approx(2.0), pytest.approx(12.0)]
    at_reset = r.table[np.isclose(r["t"], 10.02)][0]
    assert at_reset[r.output_names.index("phase")] == FREE_FALL


@pytest.mark.parametrize("model", ["planar", "spatial"])
def test_a_model_that_starts_at_steady_descent_refuses_a_release(model, cli):
    with pytest.raises(ParameterError, match="'release' needs model 'point_mass'"):
        Parameters.create(model=model, start="release")
    r = cli("simulate", "-p", f"model={model}", "-p", "start=release", "--duration", "1")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines() == [
        f"parachute-sim: error: parameter 'start': 'release' needs model 'point_mass' (model "
        f"'{model}' starts at steady descent: use start 'steady')"]


def test_simulate_records_the_drop_events_and_the_recording_reruns(cli, tmp_path):
    from parachute_sim.recording.runs import read_run
    scenario = tmp_path / "drop.yaml"
    scenario.write_text("parameters: {model: point_mass, start: release, deploy_trigger: manual, "
                        "altitude: 800}\nevents:\n  - {t: 3.0, deploy: {}}\n")
    mcap = tmp_path / "drop.mcap"
    r = cli("simulate", "--scenario", scenario, "--duration", "20", "--mcap", mcap)
    assert r.returncode == 0, r.stderr
    events = [(e["kind"], e["t_s"]) for e in read_run(mcap, None).events]
    kinds = [k for k, _ in events]
    assert kinds[:4] == ["start", "deploy", "line_stretch", "full_open"], events
    assert events[1][1] == pytest.approx(3.0) and events[2][1] == pytest.approx(4.0)
    r = cli("rerun", mcap)
    assert r.returncode == 0 and r.stdout.startswith("reproduced"), r.stdout + r.stderr


def test_the_node_deploys_on_its_service_and_refuses_a_second(start_node, ros_client, tmp_path,
                                                                cli):
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_srvs.srv import Trigger
    latched = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
    node = start_node("-p", "model:=point_mass", "-p", "start:=release", "-p",
                      "deploy_trigger:=manual", "-p", "altitude:=3000.0", "-p",
                      "real_time_factor:=1.0", "-p", "duration:=6.0")
    c = ros_client
    events = c.subscribe(DiagnosticStatus, "/parachute_sim/events", latched)
    assert c.wait_for(lambda: any(e.name == "start" for e in events), 60), node.log
    first = c.call(Trigger, "/parachute_sim/deploy")
    assert first.success and first.message.startswith("deployed at t = "), first.message
    second = c.call(Trigger, "/parachute_sim/deploy")
    assert not second.success and "deployed already" in second.message
    assert node.wait(60) == 0, node.log

    def at(kind):
        e = next(e for e in events if e.name == kind)
        return float(next(kv.value for kv in e.values if kv.key == "t"))
    names = [e.name for e in events]
    assert names.index("deploy") < names.index("line_stretch") < names.index("full_open"), names
    assert at("line_stretch") == pytest.approx(at("deploy") + 1.0, abs=1e-6)   # deployment_time
    # the recording flies again with the service's deploy at its recorded time
    r = cli("rerun", tmp_path / "run0.mcap")
    assert r.returncode == 0 and r.stdout.startswith("reproduced"), r.stdout + r.stderr


def test_analyze_gives_each_phase_and_the_opening_and_draws_the_drop(cli, tmp_path):
    import json
    csv = tmp_path / "drop.csv"
    r = cli("simulate", "-p", "model=point_mass", "-p", "start=release", "-p", "altitude=1000",
            "--duration", "200", "--csv", csv)
    assert r.returncode == 0, r.stderr
    r = cli("analyze", "--json", "--plots", tmp_path / "plots", csv)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    phases = summary["phases"]
    assert [p["phase"] for p in phases] == ["free fall", "deployment", "inflation", "open"]
    assert [p["start_s"] for p in phases[:3]] == pytest.approx([0.0, 1.0, 2.0])   # 0.1 s rows
    assert phases[0]["peak_line_tension_N"] == pytest.approx(0.0, abs=1e-6)
    assert sum(p["altitude_lost_m"] for p in phases) == pytest.approx(1000.0, abs=1e-6)
    # the opening: the fill's peak line tension over q_ls (C_D S)_open, q_ls at the first row
    # after line stretch (here at line stretch: t = 2.0 s is a row)
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    col = dict(zip(open(csv).readline().strip().split(","), table.T, strict=True))
    ls = int(np.argmax(col["phase"] == INFLATION))
    q_ls = 0.5 * RHO * sum((col[f"v_{a}"][ls] - col[f"w_{a}"][ls]) ** 2 for a in ("east", "north", "up"))
    force = col["line_tension"][col["phase"] == INFLATION].max()
    area = open_drag_area(Parameters.create(model="point_mass"))
    o = summary["opening"]
    assert o["opening_force_N"] == pytest.approx(force, rel=1e-9)
    assert o["opening_shock_factor"] == pytest.approx(force / (q_ls * area), rel=1e-9)
    assert summary["descent_rate_mps"] == pytest.approx(col["v_up"][-1] * -1.0, rel=1e-6)
    assert (tmp_path / "plots" / "drop.png").stat().st_size > 10_000


def test_monte_carlo_scatters_the_drop_and_gives_its_opening(tmp_path):
    from parachute_sim.analysis.montecarlo import parse_spec, run_chunk
    spec = parse_spec({"cases": 4, "seed": 2, "duration": 200.0, "parameters": {
        "model": "point_mass", "start": "release", "altitude": 800.0,
        "fill_constant": {"uniform": {"low": 6.0, "high": 10.0}},
        "deploy_delay": {"uniform": {"low": 1.0, "high": 3.0}}}})
    assert spec.output_columns()[-3:] == ["opening_force_N", "opening_shock_factor",
                                          "altitude_at_full_open_m"]
    rows = run_chunk(spec, list(range(4)))
    for row in rows:
        p = release(altitude=800.0, fill_constant=row["fill_constant"],
                    deploy_delay=row["deploy_delay"])
        alone = simulate(p, 200.0, 0.1, method="rk4")
        filling = alone["phase"] == INFLATION
        assert row["status"] == "ok" and row["touchdown_t_s"] == alone.ground_contact
        assert row["opening_force_N"] == alone["line_tension"][filling].max()
        full = int(np.argmax(alone["phase"] == OPEN))
        assert row["altitude_at_full_open_m"] == 800.0 + alone["up"][full]
    # a larger fill constant: a longer fill, a lower opening force
    by_fill = sorted(rows, key=lambda r: r["fill_constant"])
    assert by_fill[0]["opening_force_N"] > by_fill[-1]["opening_force_N"]


def test_a_parachute_file_flies_the_t10_at_its_published_rate_of_descent():
    """The T-10-class canopy's file (a drag body, C_D0 from the published rate of descent) with
    163 kg at sea level: 6.7-7.3 m/s, after a release and from a steady start, in every model."""
    for model in ("point_mass", "planar", "spatial"):
        p = Parameters.create(model=model, canopy="t10", load_mass=163.0, altitude=3000.0)
        assert (p.canopy_radius, p.nominal_diameter) == (3.92, 10.7)
        r = simulate(p, 60.0, 0.1, method="rk4")
        speed = -r["v_up"][-1] if "v_up" in r.output_names else r["v"][-1]
        assert 6.7 < speed < 7.3, (model, speed)
    r = simulate(release(canopy="t10", load_mass=163.0, altitude=3000.0), 60.0, 0.1, method="rk4")
    assert 6.7 < -r["v_up"][-1] < 7.3
    assert Parameters.create(canopy="t10", canopy_radius=4.0).canopy_radius == 4.0   # given wins


def test_a_reefed_canopy_fills_stage_by_stage_at_its_disreef_times(tmp_path):
    from parachute_sim.physics.canopy import canopies_dir
    from parachute_sim.physics.inflation import REEFED
    reefed = tmp_path / "reefed.yaml"
    reefed.write_text((canopies_dir() / "guide_surface.yaml").read_text()
                      + "reefing:\n  - {drag_area_ratio: 0.2, disreef_time: 3.0}\n"
                      "  - {drag_area_ratio: 0.5, disreef_time: 6.0}\n")
    p = release(canopy=str(reefed), altitude=2000.0)
    r = simulate(p, 40.0, 0.01, method="rk4", integration_step=0.01)
    events = [(e.kind, e.t) for e in r.drop_events]
    assert [k for k, _ in events] == ["deploy", "line_stretch", "full_open", "disreef", "full_open",
                                      "disreef", "full_open"], events
    stretch, disreefs = 2.0, [e for e in r.drop_events if e.kind == "disreef"]
    assert [e.t for e in disreefs] == [pytest.approx(stretch + 3.0), pytest.approx(stretch + 6.0)]
    area, nd0 = open_drag_area(p), p.fill_constant * p.nominal_diameter
    ls = r.drop_events[1]
    assert ls.values["fill_time"] == pytest.approx(nd0 * math.sqrt(0.2) / ls.values["airspeed"],
                                                   rel=1e-12)
    for e, rise in zip(disreefs, (0.3, 0.5), strict=True):       # sqrt of the ratio's rise
        assert e.values["fill_time"] == pytest.approx(nd0 * math.sqrt(rise) / e.values["airspeed"],
                                                      rel=1e-12)
    fills_end = [e.t for e in r.drop_events if e.kind == "full_open"]
    assert fills_end[1] == pytest.approx(disreefs[0].t + disreefs[0].values["fill_time"], rel=1e-12)
    held = r["phase"] == REEFED
    first = held & (r["t"] < disreefs[0].t - 1e-9)
    second = held & (r["t"] > disreefs[0].t + 1e-9)
    np.testing.assert_allclose(r["drag_area"][first], 0.2 * area, rtol=1e-12)
    np.testing.assert_allclose(r["drag_area"][second], 0.5 * area, rtol=1e-12)
    assert first.sum() > 50 and second.sum() > 50
    assert r["phase"][-1] == OPEN and r["drag_area"][-1] == pytest.approx(area, rel=1e-12)


def test_a_canopy_that_cannot_be_used_is_refused_with_one_line(cli, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\n")
    for canopy, problem in (("nope", "no such file; expected a shipped canopy's name "
                                     "(guide_surface, t10) or a parachute file's path"),
                            (bad, "field 'nominal_diameter': missing; expected a number in m")):
        out = tmp_path / "out.csv"
        r = cli("simulate", "-p", f"canopy={canopy}", "--duration", "1", "--csv", out)
        assert r.returncode == 2 and not out.exists()
        assert r.stderr.strip().splitlines() == [
            f"parachute-sim: error: parameter 'canopy': canopy file {canopy}: {problem}"]


def _drogue_file(tmp_path):
    """A small drogue: the T-10 file's drag body scaled to R = 1 m, D0 = 2.5 m, 5 kg of air."""
    from parachute_sim.physics.canopy import canopies_dir
    text = (canopies_dir() / "t10.yaml").read_text()
    path = tmp_path / "drogue.yaml"
    import yaml
    data = yaml.safe_load(text)
    data.update(name="drogue", canopy_radius=1.0, nominal_diameter=2.5, apparent_mass=5.0)
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("method", ["rk4", "adaptive"])
def test_a_drogue_opens_first_and_hands_over_to_the_main(tmp_path, method):
    drogue = _drogue_file(tmp_path)
    p = release(altitude=3000.0, drogue=str(drogue), main_trigger="altitude", main_altitude=2000.0,
                release_speed=80.0)
    r = simulate(p, 400.0, 0.02, method=method)
    kinds = [e.kind for e in r.drop_events]
    assert kinds == ["deploy", "line_stretch", "full_open", "drogue_release", "deploy",
                     "line_stretch", "full_open"], kinds
    release_t = r.drop_events[3].t
    assert r.drop_events[4].t == release_t and r.drop_events[5].t == pytest.approx(release_t + 1.0)
    height = p.altitude + np.interp(release_t, r["t"], r["up"])
    assert 2000.0 - 0.6 < height <= 2000.0 + 1e-6          # at (rk4: the first step below) it
    phases = r["phase"][np.r_[True, np.diff(r["phase"]) != 0]]
    assert phases.tolist() == [FREE_FALL, DEPLOYMENT, INFLATION, OPEN, DEPLOYMENT, INFLATION, OPEN,
                               ON_GROUND]
    drogue_area = 1.10 * math.pi * 1.0 ** 2                      # the file's C_D0 on pi R^2
    under_drogue = (r["t"] > r.drop_events[2].t + 1e-9) & (r["t"] < release_t - 1e-9)
    np.testing.assert_allclose(r["drag_area"][under_drogue], drogue_area, rtol=1e-12)
    # settled under the drogue: v = sqrt(2 m g / (rho (C_D S)_drogue)) before it is released
    v_drogue = math.sqrt(2.0 * p.load_mass * G / (RHO * drogue_area))
    assert -np.interp(release_t - 0.02, r["t"], r["v_up"]) == pytest.approx(v_drogue, rel=1e-4)
    assert r["drag_area"][-1] == pytest.approx(open_drag_area(p), rel=1e-12)


def test_a_manual_main_deploys_on_the_second_deploy_event(tmp_path):
    drogue = _drogue_file(tmp_path)
    p = release(altitude=3000.0, drogue=str(drogue), main_trigger="manual")
    events = (ScenarioEvent(20.0, "deploy", {}),)
    r = simulate(p, 60.0, 0.02, method="rk4", scenario=Scenario(events=events))
    assert [(e.kind, round(e.t, 6)) for e in r.drop_events][2:5] == [
        ("full_open", pytest.approx(r.drop_events[2].t)), ("drogue_release", 20.0),
        ("line_stretch", 21.0)]
    twice = Scenario(events=events + (ScenarioEvent(30.0, "deploy", {}),))
    with pytest.raises(ParachuteSimError, match="deployed already"):
        simulate(p, 60.0, 0.02, method="rk4", scenario=twice)


def test_a_live_change_in_free_fall_keeps_the_drogue_and_takes_the_new_values(tmp_path):
    """A set event before line stretch: the canopies stay the drogue's and the main, and the
    main's new apparent mass is the one its fill grows (the line tension with it)."""
    drogue = _drogue_file(tmp_path)
    p = release(altitude=3000.0, drogue=str(drogue), main_delay=8.0)
    changed = Scenario(events=(ScenarioEvent(0.5, "set", {"apparent_mass": 300.0}),))
    r = simulate(p, 40.0, 0.02, method="rk4", scenario=changed)
    assert [e.kind for e in r.drop_events] == ["deploy", "line_stretch", "full_open",
                                               "drogue_release", "deploy", "line_stretch",
                                               "full_open"]
    heavier = simulate(p.replace(apparent_mass=300.0), 40.0, 0.02, method="rk4")
    after = r["t"] > 0.5 + 1e-9
    np.testing.assert_allclose(r["line_tension"][after], heavier["line_tension"][after],
                               rtol=1e-9, atol=1e-6)
