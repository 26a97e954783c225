"""The node's run core (parachute_sim.ros.run) without DDS: every transition the process tests check.

The run's outlet collects (topic, bytes, stamp_ns); the bytes are read back with
rclpy.serialization (no context, no middleware). The wall clock of the run is a fake one.
"""

import math
import subprocess
import sys

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

from parachute_sim.physics.engine import LOOKAHEAD_PERIODS as LOOKAHEAD_TICKS
from parachute_sim.physics.model import OUTPUT_NAMES
from parachute_sim.physics.parameters import ParameterError, parameter_specs
from parachute_sim.physics.scenario import parse_scenario
from parachute_sim.physics.simulator import Simulator, simulate
from parachute_sim.ros.run import REJECTION_WARN_S, Request, SimulationRun
from parachute_sim.ros.settings import Settings

G = OUTPUT_NAMES.index("gamma")
W_Y, W_UP = OUTPUT_NAMES.index("w_y"), OUTPUT_NAMES.index("w_up")
SPECS = parameter_specs()
COEFFS_40 = """alpha_deg,C_D,C_L,C_M_C
0,0.800000,0.000000,0.000000
10,0.784627,0.073825,0.000000
20,0.764589,0.074182,0.000000
30,0.773538,0.020192,0.000000
40,0.830253,-0.053416,0.000000
"""


class Clock:
    """A wall clock the test moves (s)."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


class Out:
    """The run's outlet: every (topic, bytes, stamp_ns) and the number of outlet calls."""

    def __init__(self):
        self.sent, self.calls = [], 0

    def __call__(self, batch):
        self.calls += 1
        self.sent.extend(batch)

    def messages(self, topic, msg_type):
        return [deserialize_message(data, msg_type) for t, data, _ in self.sent if t == topic]

    def states(self):
        return [list(m.data) for m in self.messages("~/state", Float64MultiArray)]

    def events(self, kind=None):
        return [e for e in self.messages("~/events", DiagnosticStatus) if kind in (None, e.name)]

    def diagnostics(self):
        return [m.status[0] for m in self.messages("/diagnostics", DiagnosticArray)]


def values(**overrides):
    v = {name: spec.default for name, spec in SPECS.items()}
    v.update(overrides)
    return v


def make_run(scenario=None, on_parameters=None, **overrides):
    v = values(**overrides)
    out = Out()
    run = SimulationRun(Settings.from_values(v), v, out, "/parachute_sim", wall_clock=Clock(),
                        scenario=scenario, on_parameters=on_parameters)
    run.start()
    return run, out


def ask(run, kind, payload=None) -> Request:
    req = run.put(Request(kind, payload))
    run.apply_requests()
    assert req.done.is_set()
    return req


def change(run, **changes) -> Request:
    settings = Settings.from_values({**run.values, **changes})
    return ask(run, "parameters", (settings, changes))


def level(status) -> str:
    return {0: "OK", 1: "WARN", 2: "ERROR"}[int.from_bytes(status.level, "little")
                                            if isinstance(status.level, bytes) else status.level]


def event_values(e) -> dict:
    return {kv.key: kv.value for kv in e.values}


def enter_error(run):
    """omega0 = 10 rad/s at reset swings the canopy over within a few periods."""
    change(run, omega0=10.0)
    ask(run, "reset")
    for _ in range(500):
        run.tick()
        if run.error:
            return
    raise AssertionError("no error")


def test_run_core_imports_without_rclpy():
    code = ("import sys; import parachute_sim.ros.run, parachute_sim.ros.pacing, "
            "parachute_sim.ros.settings, parachute_sim.ros.topics; "
            "assert 'rclpy' not in sys.modules, 'rclpy imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_start_sends_event_state_and_diagnostics():
    run, out = make_run()
    start = out.events("start")
    assert len(start) == 1 and event_values(start[0])["load_mass"] == "100"
    assert [t for t, _, _ in out.sent[1:8]] == ["~/load/pose", "~/canopy/pose", "~/load/twist",
                                                "~/canopy/twist", "~/state", "~/wind", "/clock"]
    assert level(out.diagnostics()[-1]) == "OK"


def test_one_outlet_call_per_tick_for_the_state_topics():
    run, out = make_run(diagnostics_rate=0.01)
    run.tick()
    calls = out.calls
    run.tick()
    assert out.calls == calls + 1
    assert [s for _, _, s in out.sent[-7:]] == [run.t_ns] * 7


def test_gust_kicks_gamma_and_is_sent_at_once():
    run, out = make_run()
    run.tick()
    gamma = run.sim.state[3]
    req = ask(run, "kick", (0.1, 0.0, "~/gust"))
    assert req.ok, req.message
    assert run.sim.state[3] == pytest.approx(gamma + 0.1, abs=1e-12)
    assert out.states()[-1][G] == pytest.approx(gamma + 0.1, abs=1e-12)
    e = out.events("kick")[-1]
    assert "~/gust" in e.message and float(event_values(e)["delta_gamma"]) == 0.1


def test_apply_gust_uses_the_gust_parameters():
    run, _ = make_run(**{"gust.delta_gamma": 0.2})
    gamma = run.sim.state[3]
    req = ask(run, "kick")
    assert req.ok and run.sim.state[3] == pytest.approx(gamma + 0.2, abs=1e-12)


@pytest.mark.parametrize("dg, dw, words", [(1.6, 0.0, "pi/2"), (math.nan, 0.0, "finite"),
                                           (0.1, math.inf, "finite")])
def test_gust_refusals_change_nothing(dg, dw, words):
    run, out = make_run()
    before = run.sim.state
    req = ask(run, "kick", (dg, dw, "~/apply_gust"))
    assert not req.ok and words in req.message
    assert run.sim.state == before
    assert run.rejected == 1
    refused = out.events("refused")
    assert refused and event_values(refused[-1])["request"] == "~/apply_gust"


def test_requests_in_error_are_refused_but_reset_recovers():
    run, out = make_run()
    enter_error(run)
    assert run.paused and run.paused_by_error
    state = run.sim.state
    assert all(math.isfinite(v) for v in state)
    for kind, payload, words in [("kick", None, "in error"), ("step", None, "in error"),
                                 ("pause", False, "reset")]:
        req = ask(run, kind, payload)
        assert not req.ok and words in req.message, req.message
    assert ask(run, "pause", True).ok
    assert run.sim.state == state
    change(run, omega0=0.0)
    run.clock.now += REJECTION_WARN_S + 0.01                         # the refusals' WARN is over
    req = ask(run, "reset")
    assert req.ok and run.error is None and not run.paused           # the error paused it
    assert "(error cleared)" in out.events("reset")[-1].message
    assert level(out.diagnostics()[-1]) == "OK"


def test_reset_after_an_error_stays_paused_when_paused_before():
    run, _ = make_run()
    change(run, omega0=10.0)
    ask(run, "reset")
    ask(run, "pause", True)
    for _ in range(500):
        ask(run, "step")
        if run.error:
            break
    assert run.error and not run.paused_by_error
    change(run, omega0=0.0)
    req = ask(run, "reset")
    assert req.ok and run.paused and "(paused)" in req.message


def test_divergence_is_an_error_at_the_last_good_state():
    run, out = make_run()
    change(run, apparent_mass=0.1, inertia_radius_sq=0.0, line_length=0.5, canopy_radius=50.0,
           load_mass=1.0)
    before = (run.sim.t, run.sim.state, run.t_ns)
    run.tick()
    assert run.error and run.paused
    assert (run.sim.t, run.sim.state, run.t_ns) == before
    assert out.events("error") and level(out.diagnostics()[-1]) == "ERROR"
    assert "paused" in out.diagnostics()[-1].message
    assert all(math.isfinite(v) for s in out.states() for v in s)


def test_pause_resume_and_step():
    run, out = make_run()
    req = ask(run, "step")
    assert not req.ok and "paused" in req.message
    n = len(out.states())
    assert ask(run, "pause", True).ok and run.paused
    assert len(out.states()) == n + 1                  # the state it is paused at
    assert out.events("pause")
    t = run.t_ns
    req = ask(run, "step")
    assert req.ok and run.t_ns == t + run.settings.publish_period_ns
    assert ask(run, "pause", False).ok and not run.paused and out.events("resume")


def test_parameter_change_keeps_the_state_and_is_an_event():
    run, out = make_run()
    run.tick()
    state, t = run.sim.state, run.sim.t
    req = change(run, load_mass=110.0, frame_id="map")
    assert req.ok and run.sim.state == state and run.sim.t == t
    assert run.sim.params.load_mass == 110.0 and run.values["load_mass"] == 110.0
    e = out.events("set")[-1]
    assert float(event_values(e)["load_mass"]) == 110.0 and event_values(e)["frame_id"] == "map"


def test_settings_refuse_a_string_for_a_number_and_convert_whole_numbers():
    assert Settings.from_values(values(load_mass=120)).physics.load_mass == 120.0
    for bad in ("100", True, [1.0]):
        with pytest.raises(ParameterError, match="'load_mass'.*expected"):
            Settings.from_values(values(load_mass=bad))
    with pytest.raises(ParameterError, match="'auto_reset'.*expected"):
        Settings.from_values(values(auto_reset="true"))


def test_refusals_are_counted_warn_for_a_second_and_are_events():
    run, out = make_run()
    run.note_refusal("parameter 'gravity': out of range", "parameters")
    run.apply_requests()
    assert run.rejected == 1
    e = out.events("refused")[-1]
    assert level(e) == "WARN" and event_values(e)["request"] == "parameters"
    run.diagnostics_on_change()
    d = out.diagnostics()[-1]
    assert level(d) == "WARN" and "refused in the last second (1 in all)" in d.message
    run.clock.now += REJECTION_WARN_S + 0.01
    run.diagnostics_on_change()
    assert level(out.diagnostics()[-1]) == "OK"


@pytest.mark.parametrize("auto_reset", [False, True])
def test_ground_contact(auto_reset):
    run, out = make_run(altitude=30.0, auto_reset=auto_reset, real_time_factor=0.0)
    for _ in range(10_000):
        run.tick()
        if run.ended or out.events("reset"):
            break
    contact = out.events("ground_contact")
    assert len(contact) == 1 and level(contact[0]) == "WARN"
    assert set(event_values(contact[0])) == {"t", "v", "v_x", "v_y", "y"}
    assert any("ground contact" in d.message for d in out.diagnostics())
    if auto_reset:
        assert run.ended is None and run.sim.ground_contact is None
        assert "auto_reset" in out.events("reset")[-1].message
    else:
        assert run.ended == "ground_contact"
        assert run.sim.altitude == pytest.approx(0.0, abs=1e-6)
        assert event_values(out.events("end")[-1])["reason"] == "ground_contact"
    t = [s[0] for s in out.states()]
    assert t == sorted(t)


@pytest.mark.parametrize("auto_reset", [False, True])
def test_a_start_on_the_ground_ends_the_run_at_once(auto_reset):
    run, out = make_run(altitude=0.0, auto_reset=auto_reset, real_time_factor=0.0)
    run.tick()
    assert len(out.events("ground_contact")) == 1 and not out.events("reset")
    assert run.ended == "ground_contact" and run.t_ns == 0   # a restart would land at once


def test_duration_ends_the_run_at_its_time():
    run, out = make_run(duration=1.01, publish_rate=50.0)
    while not run.ended:
        run.tick()
    assert run.ended == "duration" and run.t_ns == 1_010_000_000
    assert out.states()[-1][0] == pytest.approx(1.01)
    assert event_values(out.events("end")[-1])["reason"] == "duration"


def test_stamps_monotonic_across_reset():
    run, out = make_run()
    for _ in range(20):
        run.tick()
    ask(run, "reset")
    for _ in range(5):
        run.tick()
    stamps = [s for t, _, s in out.sent if t == "~/state"]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps) - 1   # reset: same t
    assert out.states()[-1][0] == pytest.approx(run.t_ns * 1e-9)


def _stepped_rows(run_values, ticks, edit=None):
    """Rows of Simulator.step for ``ticks`` periods (``edit(sim, i)`` before period i)."""
    s = Settings.from_values(run_values)
    sim = Simulator(s.physics, s.integration_step)
    rows = []
    for i in range(ticks):
        if edit:
            edit(sim, i)
        sim.step(s.publish_period_ns * 1e-9)
        rows.append(sim.model.output_row(sim.t, sim.state))
    return rows


def test_lookahead_is_simulator_step_bit_for_bit():
    v = values(gamma0=0.3)
    run, out = make_run(**v)
    ticks = LOOKAHEAD_TICKS + LOOKAHEAD_TICKS // 2      # more than one look-ahead
    for _ in range(ticks):
        run.tick()
    got = out.states()[1:]
    want = _stepped_rows(v, ticks)
    assert [r[1:] for r in got] == [list(r[1:]) for r in want]


def test_lookahead_is_invalidated_by_state_model_period_and_step_changes(monkeypatch):
    computed = []
    real = Simulator.run_ahead

    def counting(sim, *args, **kw):
        computed.append(sim.state)
        return real(sim, *args, **kw)
    monkeypatch.setattr(Simulator, "run_ahead", counting)
    run, out = make_run(gamma0=0.3)
    run.tick()
    run.tick()
    assert len(computed) == 1                  # the second period came from the look-ahead
    for edit in (lambda: ask(run, "kick", (0.05, 0.0, "~/gust")),      # the state
                 lambda: change(run, load_mass=90.0),                   # the model
                 lambda: change(run, publish_rate=40.0),                # the period
                 lambda: change(run, integration_step=0.0025)):         # the step
        n = len(computed)
        edit()
        state = run.sim.state
        run.tick()
        assert len(computed) == n + 1 and computed[-1] is state
        upcoming = run.engine.upcoming()
        assert upcoming is not None and upcoming.index == 0
    n = len(computed)
    run.tick()
    assert len(computed) == n                  # nothing changed: the next period computed ahead


def test_diagnostics_levels():
    run, out = make_run()
    assert (level(out.diagnostics()[-1]), out.diagnostics()[-1].message) == ("OK", "running")
    ask(run, "pause", True)
    run.publish_diagnostics()
    assert out.diagnostics()[-1].message == "paused"
    keys = {kv.key: kv.value for kv in out.diagnostics()[-1].values}
    assert keys["paused"] == "True" and keys["rejected_requests"] == "0" and "altitude" in keys
    run.recording_failed(OSError("disk full"))
    assert out.events("recording_error")
    run.publish_diagnostics()
    assert level(out.diagnostics()[-1]) == "ERROR"
    assert "recording failed" in out.diagnostics()[-1].message


def test_alpha_c_outside_the_table_warns(tmp_path):
    table = tmp_path / "to40.csv"
    table.write_text(COEFFS_40)
    run, out = make_run(coefficients_file=str(table), gamma0=1.0)
    d = out.diagnostics()[-1]
    assert level(d) == "WARN" and "outside the coefficient table" in d.message



# -- the wind ------------------------------------------------------------------------------------

def test_wind_topic_is_the_rows_air_velocity_in_the_world_frame():
    run, out = make_run(wind_speed=4.0, wind_vertical=-1.5, frame_id="earth")
    run.tick()
    wind = out.messages("~/wind", Vector3Stamped)[-1]
    row = out.states()[-1]
    assert wind.header.frame_id == "earth"
    assert wind.header.stamp.sec * 1_000_000_000 + wind.header.stamp.nanosec == run.t_ns
    assert (wind.vector.x, wind.vector.y, wind.vector.z) == (row[W_Y], 0.0, row[W_UP]) == (4.0, 0.0, -1.5)


def test_apply_wind_gust_uses_the_wind_gust_parameters_and_is_an_event():
    run, out = make_run(**{"wind_gust.amplitude": -2.0, "wind_gust.duration": 1.0,
                           "wind_gust.direction": "vertical"})
    for _ in range(5):
        run.tick()
    req = ask(run, "wind_gust")
    assert req.ok and "started at t = 0.100000 s" in req.message, req.message
    e = out.events("wind_gust")[-1]
    assert "~/apply_wind_gust" in e.message
    assert event_values(e) == {"t": "0.100000000", "t0": "0.1", "amplitude": "-2", "duration": "1",
                               "direction": "vertical"}
    for _ in range(25):                        # to the gust's middle: w_up = A
        run.tick()
    assert out.states()[-1][W_UP] == pytest.approx(-2.0, abs=1e-9)
    assert out.states()[-1][W_Y] == 0.0
    for _ in range(30):                        # over: still air again
        run.tick()
    assert out.states()[-1][W_UP] == 0.0


@pytest.mark.parametrize("wind", [{}, {"turbulence": "moderate", "wind_profile": "power_law",
                                          "wind_speed": 4.0}])
def test_wind_gust_breaks_the_lookahead_and_matches_a_stepped_simulator(wind):
    v = values(gamma0=0.1, **wind)
    run, out = make_run(**v)
    for _ in range(3):
        run.tick()
    ask(run, "wind_gust", (3.0, 2.0, "horizontal", "test"))
    for _ in range(60):
        run.tick()

    def edit(sim, i):
        if i == 3:
            sim.add_wind_gust(3.0, 2.0, "horizontal")
    want = _stepped_rows(v, 63, edit)
    assert [r[1:] for r in out.states()[1:]] == [list(r[1:]) for r in want]


@pytest.mark.parametrize("payload, words", [((math.nan, 1.0, "horizontal", "t"), "finite"),
                                            ((1.0, -1.0, "horizontal", "t"), "duration > 0"),
                                            ((1.0, 1.0, "sideways", "t"), "refused: wind gust")])
def test_wind_gust_refusals_change_nothing(payload, words):
    run, out = make_run()
    req = ask(run, "wind_gust", payload)
    assert not req.ok and words in req.message, req.message
    assert run.sim.air.gusts == [] and run.rejected == 1
    assert event_values(out.events("refused")[-1])["request"] == "t"


def test_wind_input_replaces_the_steady_wind_until_the_next():
    run, out = make_run(wind_speed=5.0)
    run.tick()
    assert out.states()[-1][W_Y] == 5.0
    assert ask(run, "wind_input", (-2.0, 0.5)).ok
    run.tick()
    assert (out.states()[-1][W_Y], out.states()[-1][W_UP]) == (-2.0, 0.5)
    assert event_values(out.events("wind_input")[-1]) == {"t": "0.020000000", "w_y": "-2", "w_up": "0.5"}
    ask(run, "wind_input", (1.0, 0.0))
    run.tick()
    assert out.states()[-1][W_Y] == 1.0
    req = ask(run, "wind_input", (math.inf, 0.0))
    assert not req.ok and "finite" in req.message and run.rejected == 1
    run.tick()
    assert out.states()[-1][W_Y] == 1.0


def test_wind_requests_in_error_are_refused():
    run, out = make_run()
    enter_error(run)
    for kind, payload in (("wind_gust", None), ("wind_input", (1.0, 0.0))):
        req = ask(run, kind, payload)
        assert not req.ok and "in error" in req.message


def test_live_wind_parameters_are_followed_by_the_air():
    run, out = make_run()
    run.tick()
    assert out.states()[-1][W_Y] == 0.0
    change(run, wind_speed=3.0)
    run.tick()
    assert out.states()[-1][W_Y] == 3.0
    change(run, turbulence="moderate")
    for _ in range(5):
        run.tick()
    assert out.states()[-1][W_Y] != 3.0 and run.sim.air.turbulence is not None


def test_diagnostics_carry_the_wind():
    run, out = make_run(wind_speed=2.5, wind_profile="power_law", turbulence="light")
    run.tick()
    run.publish_diagnostics()
    d = {kv.key: kv.value for kv in out.diagnostics()[-1].values}
    assert float(d["w_y"]) == pytest.approx(out.states()[-1][W_Y], rel=1e-11)
    assert "w_up" in d and d["wind_speed"] == "2.5" and d["wind_profile"] == "power_law"
    assert d["turbulence"] == "light" and d["turbulence_seed"] == "0"


# -- the scenario timeline ----------------------------------------------------------------------

SCENARIO = """
events:
  - {t: 0.0, wind_gust: {amplitude: 1.0, duration: 2.0, direction: vertical}}
  - {t: 0.5, kick: {delta_gamma: 0.25, delta_omega: 0.0}}
  - {t: 1.03, wind_gust: {amplitude: 3.0, duration: 4.0, direction: horizontal}}
  - {t: 2.0, set: {load_mass: 120.0}}
  - {t: 3.011, reset: {}}
  - {t: 3.7, kick: {delta_gamma: -0.1, delta_omega: 0.2}}
"""


def _first_rows(states) -> dict:
    """The first ~/state row at each time (a kick's or reset's row follows at the same stamp)."""
    rows = {}
    for r in states:
        rows.setdefault(round(r[0], 9), r)
    return rows


@pytest.mark.parametrize("publish_rate", [50.0, 10.0, 2.0])
def test_scenario_is_simulate_rk4_at_the_same_step(publish_rate, monkeypatch):
    counts = []
    real = Simulator.run_ahead

    def counting(sim, duration, count, *args, **kw):
        counts.append(count)
        return real(sim, duration, count, *args, **kw)
    monkeypatch.setattr(Simulator, "run_ahead", counting)
    scenario = parse_scenario(SCENARIO)
    v = values(publish_rate=publish_rate, wind_speed=2.0, wind_profile="power_law",
               turbulence="moderate", turbulence_seed=7)
    run, out = make_run(scenario, **v)
    while run.t_ns < 6_000_000_000:
        run.tick()
    run_counts = list(counts)               # the run's (simulate's own look-ahead comes next)
    want = simulate(Settings.from_values(v).physics, 6.0, 0.02, method="rk4", integration_step=0.02,
                    scenario=scenario).table
    got = _first_rows(out.states())
    period = 1.0 / publish_rate
    compared = 0
    for row in want:
        k = row[0] / period
        if abs(k - round(k)) < 1e-6:
            assert got[round(round(k) * period, 9)] == pytest.approx(list(row), abs=1e-9, rel=0)
            compared += 1
    assert compared >= 6.0 * publish_rate
    assert [e.name for e in out.events()][1:] == ["wind_gust", "kick", "wind_gust", "set",
                                                  "reset", "kick"]
    assert "(scenario)" in out.events("kick")[0].message
    assert [float(event_values(e)["t"]) for e in out.events()[1:]] == pytest.approx(
        [0.0, 0.5, 1.04, 2.0, 3.02, 3.7], abs=1e-9)
    assert run.engine._timeline == [] and min(run_counts) < LOOKAHEAD_TICKS   # bounded by the events
    assert len(run_counts) < 6.0 * publish_rate / 2                         # and still used


def test_scenario_refusals_are_refusals_and_set_is_reported():
    scenario = parse_scenario("""
events:
  - {t: 0.1, kick: {delta_gamma: 1.5, delta_omega: 0.0}}
  - {t: 0.2, set: {real_time_factor: 2.0, wind_gust.amplitude: 4.0}}
""")
    changed = []
    run, out = make_run(scenario, on_parameters=changed.append, gamma0=0.2)
    for _ in range(12):
        run.tick()
    run.apply_requests()                       # the refused event (sent as for a request)
    refused = out.events("refused")
    assert run.rejected == 1 and event_values(refused[-1])["request"] == "scenario"
    assert "pi/2" in refused[-1].message
    assert changed == [{"real_time_factor": 2.0, "wind_gust.amplitude": 4.0}]
    assert run.settings.wind_gust_amplitude == 4.0 and run.values["real_time_factor"] == 2.0
    assert run.reanchor and event_values(out.events("set")[-1])["wind_gust.amplitude"] == "4"


def test_scenario_is_not_played_while_paused_and_stepping_plays_it():
    run, out = make_run(parse_scenario("events: [{t: 0.03, wind_gust: {amplitude: 1.0, duration: 1.0, "
                                       "direction: horizontal}}]"))
    ask(run, "pause", True)
    assert out.events("wind_gust") == []
    ask(run, "step")
    ask(run, "step")
    assert out.events("wind_gust") == []
    ask(run, "step")                           # the boundary at t = 0.04 s
    assert float(event_values(out.events("wind_gust")[0])["t0"]) == pytest.approx(0.04)


def test_visualization_topics_ride_in_the_state_call_at_their_rate():
    """At visualization_rate (10 Hz) the tick's one outlet call carries them after /clock, with
    the state's stamp (and ~/fix, every 0.1 s); visualization_rate 0 sends none."""
    run, out = make_run(diagnostics_rate=0.01)
    for _ in range(5):
        run.tick()
    calls = out.calls
    run.tick()                                  # t = 0.12 s: no visualization
    assert out.calls == calls + 1 and out.sent[-1][0] == "/clock"
    for _ in range(4):
        run.tick()                              # t = 0.2 s: the markers, transforms and /tf
    assert [t for t, _, _ in out.sent[-12:]] == [
        "~/load/pose", "~/canopy/pose", "~/load/twist", "~/canopy/twist", "~/state", "~/wind",
        "/clock", "~/markers", "~/load/transform", "~/canopy/transform", "/tf", "~/fix"]
    assert {s for _, _, s in out.sent[-12:]} == {run.t_ns} == {200_000_000}
    off, off_out = make_run(visualization_rate=0.0)
    for _ in range(10):
        off.tick()
    assert not [t for t, _, _ in off_out.sent if t in ("~/markers", "/tf", "~/trajectory")]
