"""The node as its own process, driven over DDS on loopback from a separate rclpy node."""

import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from parachute_sim.physics.model import OUTPUT_NAMES
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.scenario import ScenarioError, load_scenario, start_parameters
from parachute_sim.physics.simulator import simulate
from parachute_sim.recording.reader import read_messages
from parachute_sim.recording.runs import read_run

from ros_helpers import diag_values, stamp_s

pytestmark = pytest.mark.ros
EVENTS_QOS = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                        reliability=ReliabilityPolicy.RELIABLE)
G = OUTPUT_NAMES.index("gamma")


def ready(client, states, timeout=120):
    assert client.wait_for(lambda: len(states) > 2, timeout), "no ~/state received"


def test_topics_types_frames_and_rate(start_node, ros_client):
    node = start_node("-p", "real_time_factor:=1.0", "-p", "frame_id:=earth")
    c = ros_client
    states = c.subscribe(Float64MultiArray, "/parachute_sim/state", 1000)
    poses = c.subscribe(PoseStamped, "/parachute_sim/load/pose")
    cposes = c.subscribe(PoseStamped, "/parachute_sim/canopy/pose")
    twists = c.subscribe(TwistStamped, "/parachute_sim/load/twist")
    ctwists = c.subscribe(TwistStamped, "/parachute_sim/canopy/twist")
    clock = c.subscribe(Clock, "/clock", QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    diags = c.subscribe(DiagnosticArray, "/diagnostics")
    ready(c, states)
    n0 = len(states)
    assert c.wait_for(lambda: len(states) > n0 + 100, 30)
    t = np.array([m.data[0] for m in states[n0:]])
    assert np.allclose(np.diff(t), 0.02, rtol=0, atol=1e-9)      # 50 Hz of simulation time
    for lst in (poses, cposes, twists, ctwists, clock):
        assert len(lst) > 50
    assert c.wait_for(lambda: len(diags) >= 1, 5)
    msg = states[-1]
    # the report's 15 quantities after t, then the air velocity at the canopy (w_y, w_up)
    assert msg.layout.dim[0].label == ",".join(OUTPUT_NAMES) and len(msg.data) == 18
    assert OUTPUT_NAMES[16:] == ("w_y", "w_up")
    p, cp = poses[-1], cposes[-1]
    assert p.header.frame_id == "earth"
    # canopy above the load along body +z, at distance s
    d = np.array([cp.pose.position.x - p.pose.position.x, cp.pose.position.z - p.pose.position.z])
    assert np.hypot(*d) == pytest.approx(9.1, abs=1e-6)
    q = p.pose.orientation
    gamma = 2 * math.atan2(q.y, q.w)
    assert d / 9.1 == pytest.approx([math.sin(gamma), math.cos(gamma)], abs=1e-6)
    # stamps are simulation time; /clock follows them
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in poses]
    assert np.all(np.diff(stamps) > 0)
    status = diags[-1].status[0]
    assert status.name == "/parachute_sim"
    keys = {kv.key: kv.value for kv in status.values}
    assert set(OUTPUT_NAMES) <= set(keys) and "load_mass" in keys
    assert node.proc.poll() is None


def test_published_gamma_matches_the_physics_core(start_node, ros_client):
    start_node("-p", "real_time_factor:=10.0", "-p", "load_mass:=110.0")
    states = ros_client.subscribe(Float64MultiArray, "/parachute_sim/state", 1000)
    assert ros_client.wait_for(lambda: states and states[-1].data[0] > 40.0, 60)
    data = np.array([m.data for m in states])
    ref = simulate(Parameters.create(load_mass=110.0), 40.0, 0.02)
    t = data[:, 0]
    sel = (t > 0) & (t <= 40.0)
    assert sel.sum() > 500
    gamma_ref = np.interp(t[sel], ref["t"], ref["gamma"])
    assert np.max(np.abs(data[sel, G] - gamma_ref)) < 1e-6
    assert np.allclose(t[sel] / 0.02, np.round(t[sel] / 0.02), atol=1e-6)


def test_gust_service_kicks_gamma_keeping_earth_velocity(start_node, ros_client):
    start_node("-p", "real_time_factor:=1.0", "-p", "gust.delta_gamma:=0.1")
    c = ros_client
    states = c.subscribe(Float64MultiArray, "/parachute_sim/state", 100)
    events = c.subscribe(DiagnosticStatus, "/parachute_sim/events", EVENTS_QOS)
    ready(c, states)
    assert c.call(SetBool, "/parachute_sim/set_paused", SetBool.Request(data=True)).success
    time.sleep(0.2)
    before = dict(zip(OUTPUT_NAMES, states[-1].data))
    n = len(states)
    res = c.call(Trigger, "/parachute_sim/apply_gust")
    assert res.success, res.message
    assert "t = " in res.message and "gamma" in res.message
    assert c.wait_for(lambda: len(states) > n, 5)
    after = dict(zip(OUTPUT_NAMES, states[-1].data))
    assert after["t"] == before["t"]
    assert after["gamma"] == pytest.approx(before["gamma"] + 0.1, abs=1e-12)
    assert f"{after['gamma']:.9f}" in res.message
    for k in ("v", "x", "y"):
        assert after[k] == pytest.approx(before[k], abs=1e-12)
    assert after["beta"] == pytest.approx(before["beta"], abs=1e-12)   # velocity direction
    assert c.wait_for(lambda: any(e.name == "kick" for e in events), 5)


def test_gust_refused_beyond_half_pi_changes_nothing(start_node, ros_client):
    start_node("-p", "real_time_factor:=1.0")
    c = ros_client
    states = c.subscribe(Float64MultiArray, "/parachute_sim/state", 100)
    ready(c, states)
    assert c.call(SetBool, "/parachute_sim/set_paused", SetBool.Request(data=True)).success
    time.sleep(0.2)
    # gamma swings through 0: kick it to |gamma| >= 0.2 first, so that 1.5 more is beyond pi/2
    sign = 1.0 if states[-1].data[G] >= 0 else -1.0
    assert c.set_parameters("/parachute_sim", {"gust.delta_gamma": 0.2 * sign})[0].successful
    assert c.call(Trigger, "/parachute_sim/apply_gust").success
    time.sleep(0.2)
    before = states[-1].data
    assert abs(before[G]) >= 0.2
    pub = c.node.create_publisher(Float64, "/parachute_sim/gust", 10)
    assert c.set_parameters("/parachute_sim", {"gust.delta_gamma": 1.5 * sign})[0].successful
    res = c.call(Trigger, "/parachute_sim/apply_gust")
    assert not res.success and "pi/2" in res.message
    pub.publish(Float64(data=3.0 * sign))
    time.sleep(0.5)
    assert list(states[-1].data) == list(before)


def test_refused_parameters_name_the_parameter_and_change_nothing(start_node, ros_client):
    start_node("-p", "real_time_factor:=1.0")
    c = ros_client
    states = c.subscribe(Float64MultiArray, "/parachute_sim/state", 100)
    ready(c, states)
    for name, value, expect in [("load_mass", -1.0, "load_mass"),
                                ("load_mass", float("nan"), "load_mass"),
                                ("load_mass", "heavy", "load_mass"),
                                ("porosity", 0.05, "porosity"),
                                ("coefficients_file", "/no/such.csv", "coefficients_file"),
                                ("record", False, "record"),
                                ("atmosphere", "mars", "atmosphere")]:
        res = c.set_parameters("/parachute_sim", {name: value})[0]
        assert not res.successful, (name, value)
        assert expect in res.reason, res.reason
    values = c.get_parameters("/parachute_sim", ["load_mass", "porosity", "atmosphere"])
    assert values == {"load_mass": 100.0, "porosity": 0.096, "atmosphere": "constant"}


def test_live_parameter_change_keeps_state_and_is_an_event(start_node, ros_client):
    start_node("-p", "real_time_factor:=1.0")
    c = ros_client
    states = c.subscribe(Float64MultiArray, "/parachute_sim/state", 100)
    events = c.subscribe(DiagnosticStatus, "/parachute_sim/events", EVENTS_QOS)
    ready(c, states)
    res = c.set_parameters("/parachute_sim", {"load_mass": 120})[0]       # an int: accepted
    assert res.successful, res.reason
    assert c.wait_for(lambda: any(e.name == "set" for e in events), 5)
    assert c.get_parameters("/parachute_sim", ["load_mass"])["load_mass"] == 120.0


def test_reset_pause_and_step(start_node, ros_client):
    start_node("-p", "real_time_factor:=5.0")
    c = ros_client
    states = c.subscribe(Float64MultiArray, "/parachute_sim/state", 1000)
    ready(c, states)
    assert c.wait_for(lambda: states[-1].data[0] > 2.0, 20)
    assert c.call(SetBool, "/parachute_sim/set_paused", SetBool.Request(data=True)).success
    time.sleep(0.3)
    t_paused = states[-1].data[0]
    time.sleep(0.5)
    assert states[-1].data[0] == t_paused
    res = c.call(Trigger, "/parachute_sim/step")
    assert res.success
    assert c.wait_for(lambda: states[-1].data[0] > t_paused, 5)
    assert states[-1].data[0] == pytest.approx(t_paused + 0.02, abs=1e-9)
    res = c.call(Trigger, "/parachute_sim/reset")
    assert res.success
    assert c.wait_for(lambda: states[-1].data[G] == 0.25, 5)
    after = states[-1].data
    assert after[0] >= t_paused                                # time never runs backwards
    assert after[OUTPUT_NAMES.index("x")] == 0.0
    assert c.call(SetBool, "/parachute_sim/set_paused", SetBool.Request(data=False)).success
    assert c.wait_for(lambda: states[-1].data[0] > after[0] + 0.5, 10)


def test_two_nodes_side_by_side(start_node, ros_client):
    start_node("-r", "__node:=chute_a", "-p", "publish_clock:=false")
    start_node("-r", "__node:=chute_b", "-p", "load_mass:=140.0", "-p", "publish_clock:=false")
    a = ros_client.subscribe(Float64MultiArray, "/chute_a/state")
    b = ros_client.subscribe(Float64MultiArray, "/chute_b/state")
    assert ros_client.wait_for(lambda: len(a) > 5 and len(b) > 5, 30)
    assert a[-1].data[1] != b[-1].data[1]                      # different speeds


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_clean_shutdown_on_signal(start_node, ros_client, signum, tmp_path):
    """Exit 0, no traceback, a finished recording with every topic and every message seen."""
    rec = tmp_path / "sig.mcap"
    node = start_node("-p", "real_time_factor:=1.0", record_path=rec)
    states = ros_client.subscribe(Float64MultiArray, "/parachute_sim/state", 1000)
    ready(ros_client, states)
    time.sleep(1.0)
    rc = node.signal(signum)
    assert rc == 0, node.log
    assert "Traceback" not in node.log
    recording = read_messages(rec)
    assert not recording.truncated and recording.has_footer
    messages = list(recording)
    topics = {m.topic for m in messages}
    assert topics == {f"/parachute_sim/{t}" for t in ("load/pose", "canopy/pose", "load/twist",
                                                      "canopy/twist", "state", "wind", "events",
                                                      "markers", "trajectory", "canopy/trajectory",
                                                      "load/transform", "canopy/transform", "fix")} | {
        "/clock", "/diagnostics", "/tf"}
    recorded_t = [deserialize_message(m.data, Float64MultiArray).data[0] for m in messages
                  if m.topic == "/parachute_sim/state"]
    assert set(m.data[0] for m in states) <= set(recorded_t)     # all a subscriber saw
    assert np.allclose(np.diff(recorded_t), 0.02, atol=1e-9)     # and no gap
    last_event = deserialize_message([m for m in messages if m.topic.endswith("events")][-1].data,
                                     DiagnosticStatus)
    assert last_event.name == "end" and "shut down" in last_event.message


def test_invalid_start_parameter_is_a_clear_error(start_node):
    node = start_node("-p", "porosity:=0.5")
    assert node.wait(30) == 2
    assert "porosity" in node.log and "Traceback" not in node.log


def test_params_file_sections_apply_as_rcl_matches_them():
    from parachute_sim.ros.command_line import ros_arguments, section_applies
    cases = [("/**", "/parachute_sim", True), ("/**", "/team1/chute", True),
             ("/**/chute", "/chute", True), ("/**/chute", "/a/b/chute", True),
             ("/*", "/chute", True), ("/*", "/team1/chute", False), ("/team1/*", "/team1/chute", True),
             ("/parachute_sim", "/parachute_sim", True), ("/parachute_sim", "/team1/parachute_sim", False),
             ("/chute_a", "/chute_ab", False)]
    assert [section_applies(a, b) for a, b, _ in cases] == [want for *_, want in cases]
    args = ros_arguments(["node", "--ros-args", "-p", "a:=1", "--params-file", "f.yaml", "-p",
                          "parachute_sim:b:=2", "--", "--params-file", "not_ros.yaml"])
    assert args.params_files == ["f.yaml"] and args.param_names == ["a", "b"]


@pytest.mark.timeout(900)                   # six node processes
def test_unknown_start_parameters_and_unmatched_params_files_are_refused(start_node, tmp_path):
    """Exit status 2 and one line naming the parameter and the nearest known name (or the
    file's sections); nothing is flown or recorded. --help prints the usage and exits 0."""
    typo = tmp_path / "typo.yaml"
    typo.write_text("/**:\n  ros__parameters:\n    load_mass: 120.0\n    gust:\n      azimut: 0.3\n")
    other = tmp_path / "other.yaml"
    other.write_text("chute_a:\n  ros__parameters:\n    load_mass: 120.0\n"
                     "/team2/*:\n  ros__parameters:\n    load_mass: 90.0\n")
    cases = [(["-p", "load_mas:=120"], ["'load_mas'", "--ros-args -p", "did you mean 'load_mass'"]),
             (["--params-file", str(typo)], ["'gust.azimut'", f"params file {typo}",
                                             "did you mean 'gust.azimuth'"]),
             (["--params-file", str(other)], [f"params file {other}", "node /parachute_sim",
                                              "its sections: /chute_a, /team2/*"])]
    for i, (args, words) in enumerate(cases):
        record = tmp_path / f"refused{i}.mcap"
        node = start_node(*args, record_path=record)
        assert node.wait(180) == 2, node.log
        lines = node.log.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("parachute_sim_node: error: "), node.log
        assert all(w in lines[0] for w in words), (words, lines[0])
        assert not record.exists()
    record = tmp_path / "help.mcap"
    node = start_node(record_path=record, extra_args=["--help"])
    assert node.wait(180) == 0, node.log
    assert node.log.startswith("usage: parachute_sim_node") and "load_mass = 100.0 [kg]" in node.log
    assert not record.exists()
    node = start_node(extra_args=["-p", "load_mass:=120"])       # forgot --ros-args
    assert node.wait(180) == 2 and "unknown argument '-p'" in node.log and "--ros-args" in node.log
    record = tmp_path / "wildcard.mcap"            # the section /team2/* applies to /team2/chute_b
    node = start_node("--params-file", str(other), "-r", "__ns:=/team2", "-r", "__node:=chute_b",
                      "-p", "real_time_factor:=0.0", "-p", "duration:=1.0", record_path=record)
    assert node.wait(180) == 0, node.log
    start = read_run(record).events[0]
    assert start["kind"] == "start" and start["values"]["load_mass"] == "90"


def test_a_second_clock_publisher_in_the_domain_is_warned_of_once(start_node, tmp_path):
    """Two nodes publishing /clock in one domain: each logs one warning and sends one WARN event
    clock_conflict naming the other."""
    first = start_node(record_path=tmp_path / "first.mcap")
    second = start_node("-r", "__node:=second", record_path=tmp_path / "second.mcap")
    warning = "another /clock publisher in the graph: "
    assert first.wait_for_log(warning + "/second", 180), first.log
    assert second.wait_for_log(warning + "/parachute_sim", 180), second.log
    time.sleep(3.0)                                   # three more looks at the graph
    for node, other in ((first, "/second"), (second, "/parachute_sim")):
        assert node.signal(timeout=120) == 0, node.log
        assert node.log.count(warning) == 1, node.log
        record = tmp_path / ("first.mcap" if node is first else "second.mcap")
        events = [e for e in read_run(record).events if e["kind"] == "clock_conflict"]
        assert len(events) == 1 and events[0]["level"] == "WARN", events
        assert events[0]["values"]["publishers"] == other and "publish_clock:=false" in events[0]["message"]


def test_duration_ends_the_run(start_node):
    node = start_node("-p", "real_time_factor:=0.0", "-p", "duration:=30.0")
    assert node.wait(60) == 0, node.log


def _events(messages) -> list:
    return [deserialize_message(m.data, DiagnosticStatus) for m in messages
            if m.topic == "/parachute_sim/events"]


def test_wind_gust_service_wind_input_wind_topic_and_diagnostics(start_node, ros_client, tmp_path):
    rec = tmp_path / "wind.mcap"
    node = start_node("-p", "real_time_factor:=2.0", "-p", "wind_speed:=2.0", "-p",
                      "wind_gust.duration:=0.4", "-p", "frame_id:=earth", record_path=rec)
    c = ros_client
    winds = c.subscribe(Vector3Stamped, "/parachute_sim/wind", 1000)
    diags = c.subscribe(DiagnosticArray, "/diagnostics")
    states = c.subscribe(Float64MultiArray, "/parachute_sim/state", 1000)
    ready(c, states)
    assert c.wait_for(lambda: len(winds) > 2, 5)
    w = winds[-1]
    assert w.header.frame_id == "earth" and (w.vector.x, w.vector.y, w.vector.z) == (2.0, 0.0, 0.0)
    res = c.call(Trigger, "/parachute_sim/apply_wind_gust")
    assert res.success and "wind gust started at t = " in res.message, res.message
    t0 = float(res.message.split("t = ")[1].split(" s")[0])
    # the 1-cosine gust of 3 m/s (the default amplitude) over 0.4 s: 3 m/s more at its middle
    assert c.wait_for(lambda: any(abs(stamp_s(m.header) - (t0 + 0.2)) < 1e-6 for m in winds), 10)
    mid = next(m for m in winds if abs(stamp_s(m.header) - (t0 + 0.2)) < 1e-6)
    assert mid.vector.x == pytest.approx(5.0, abs=1e-9)
    pub = c.node.create_publisher(Vector3Stamped, "/parachute_sim/wind_input", 10)
    msg = Vector3Stamped()
    msg.vector.x, msg.vector.z = -3.0, 1.0
    assert c.wait_for(lambda: pub.get_subscription_count() > 0, 10)
    pub.publish(msg)
    assert c.wait_for(lambda: (winds[-1].vector.x, winds[-1].vector.z) == (-3.0, 1.0), 10)
    assert c.wait_for(lambda: tuple(states[-1].data[16:]) == (-3.0, 1.0), 5)   # ~/state's w_y, w_up
    assert c.wait_for(lambda: diags and diag_values(diags[-1]).get("w_y") == "-3", 10)
    d = diag_values(diags[-1])
    assert d["w_up"] == "1" and d["wind_speed"] == "2" and d["wind_gust.duration"] == "0.4"
    assert node.signal() == 0, node.log
    messages = list(read_messages(rec))
    recorded = [deserialize_message(m.data, Vector3Stamped) for m in messages
                if m.topic == "/parachute_sim/wind"]
    assert len(recorded) == sum(m.topic == "/parachute_sim/state" for m in messages)
    assert [e.name for e in _events(messages)].count("wind_gust") == 1
    wind_input = [e for e in _events(messages) if e.name == "wind_input"]
    assert len(wind_input) == 1 and {kv.key: kv.value for kv in wind_input[0].values}["w_y"] == "-3"


SCENARIO = """parameters: {wind_speed: 3.0, load_mass: 110.0, turbulence: moderate, wind_profile: power_law}
events:
  - {t: 0.5, kick: {delta_gamma: 0.25, delta_omega: 0.0}}
  - {t: 1.03, wind_gust: {amplitude: 3.0, duration: 2.0, direction: vertical}}
  - {t: 2.0, set: {porosity: 0.042, publish_rate: 25.0}}
  - {t: 3.011, reset: {}}
"""


def test_scenario_file_is_simulate_rk4_in_the_recording(start_node, tmp_path):
    """The scenario's start values are under -p (load_mass 105 wins); the recording is simulate's
    rk4 run of the same scenario at the same step, to 1e-9."""
    path = tmp_path / "scenario.yaml"
    path.write_text(SCENARIO)
    rec = tmp_path / "scenario.mcap"
    node = start_node("-p", "real_time_factor:=0.0", "-p", "duration:=4.0", "-p",
                      f"scenario_file:={path}", "-p", "load_mass:=105.0", record_path=rec)
    assert node.wait(60) == 0, node.log
    messages = list(read_messages(rec))
    rows = {}
    for m in messages:
        if m.topic == "/parachute_sim/state":
            data = list(deserialize_message(m.data, Float64MultiArray).data)
            rows.setdefault(round(data[0], 9), data)      # a kick's row follows at the same stamp
    scenario = load_scenario(path)
    params = start_parameters(scenario, {"load_mass": 105.0})
    assert params.load_mass == 105.0 and params.wind_speed == 3.0
    want = simulate(params, 4.0, 0.04, method="rk4", integration_step=0.02, scenario=scenario).table
    assert len(want) == 101
    for row in want:
        assert rows[round(row[0], 9)] == pytest.approx(list(row), abs=1e-9, rel=0), row[0]
    events = [e for e in _events(messages) if e.name != "start"]
    assert [e.name for e in events[:4]] == ["kick", "wind_gust", "set", "reset"]
    assert "(scenario)" in events[0].message
    start = {kv.key: kv.value for kv in _events(messages)[0].values}
    assert start["load_mass"] == "105" and start["wind_speed"] == "3" and start["turbulence"] == "moderate"


def test_bad_scenario_file_is_refused_at_start_with_the_cli_line(start_node, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("events:\n  - {t: 2.0, reset: {}}\n  - {t: 1.0, reset: {}}\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    line = str(err.value)
    assert "events[1]" in line and "\n" not in line
    node = start_node("-p", f"scenario_file:={path}")
    assert node.wait(30) == 2
    assert node.log.strip().splitlines()[-1] == f"parachute_sim_node: error: {line}", node.log
    assert "Traceback" not in node.log
    cli = subprocess.run([sys.executable, "-m", "parachute_sim.cli", "simulate", "--scenario", str(path)],
                         capture_output=True, text=True)
    assert cli.returncode == 2 and cli.stderr.strip().endswith(f"error: {line}")


def test_visualization_topics_live_and_in_the_recording(start_node, ros_client, tmp_path):
    """In a namespace: ~/markers, the trails and the transforms over DDS (types, rates, frames with
    the namespace's prefix, ids, the markers at the poses); the recording has them and /tf, read
    with mcap (CRCs, /tf decoded with its recorded schema) and with rosbags, the same values."""
    from collections import Counter

    from geometry_msgs.msg import TransformStamped
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from nav_msgs.msg import Path as PathMsg
    from rosbags.highlevel import AnyReader
    from visualization_msgs.msg import MarkerArray
    rec = tmp_path / "viz.mcap"
    node = start_node("-p", "real_time_factor:=2.0", "-p", "frame_id:=earth", "-r", "__ns:=/drop1",
                      record_path=rec)
    c = ros_client
    base = "/drop1/parachute_sim"
    markers = c.subscribe(MarkerArray, f"{base}/markers", 100)
    paths = c.subscribe(PathMsg, f"{base}/trajectory", 100)
    cpaths = c.subscribe(PathMsg, f"{base}/canopy/trajectory", 100)
    tfs = c.subscribe(TransformStamped, f"{base}/load/transform", 100)
    ctfs = c.subscribe(TransformStamped, f"{base}/canopy/transform", 100)
    poses = c.subscribe(PoseStamped, f"{base}/load/pose", 1000)
    cposes = c.subscribe(PoseStamped, f"{base}/canopy/pose", 1000)
    assert c.wait_for(lambda: len(markers) > 3 and len(paths) > 1, 30), node.log
    time.sleep(2.0)
    # 10 Hz of simulation time, read from the stamps: the rate of arrival is this client's
    # (a loaded machine's Python executor fell to half the node's 20 Hz at 2x once)
    stamps = [stamp_s(m.markers[0].header) for m in markers]
    assert len(stamps) > 20 and all(abs(b - a - 0.1) < 1e-6 for a, b in zip(stamps, stamps[1:])), stamps
    assert tfs[-1].header.frame_id == "earth" and tfs[-1].child_frame_id == "drop1/load"
    assert ctfs[-1].child_frame_id == "drop1/canopy"
    assert paths[-1].header.frame_id == cpaths[-1].header.frame_id == "earth"
    # the topics arrive each on its own: wait for the poses of the last markers' stamps
    last, path = markers[-5:], paths[-1]
    want = {stamp_s(a.markers[0].header) for a in last} | {stamp_s(path.header)}
    assert c.wait_for(lambda: want <= {stamp_s(p.header) for p in poses}
                      and want <= {stamp_s(p.header) for p in cposes}, 30), sorted(want)
    at = {stamp_s(p.header): p.pose for p in poses}
    cat = {stamp_s(p.header): p.pose for p in cposes}
    for array in last:
        t = stamp_s(array.markers[0].header)
        assert [(m.ns, m.id) for m in array.markers] == [
            ("canopy", 0), ("lines", 0), ("load", 0), ("velocity", 0), ("velocity", 1), ("wind", 0),
            ("force", 0)]
        assert {m.header.frame_id for m in array.markers} == {"earth"}
        assert array.markers[2].pose == at[t] and array.markers[0].pose == cat[t]
    assert path.poses[-1].pose == at[stamp_s(path.header)]
    assert node.signal() == 0, node.log

    counts, tf_values = Counter(), []
    with open(rec, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic == "/tf":
                assert schema.name == "tf2_msgs/msg/TFMessage" and schema.encoding == "ros2msg"
                assert channel.metadata["topic_type_hash"].startswith("RIHS01_e369d0f0")
                tf_values.append([(t.child_frame_id, t.transform.translation.z)
                                  for t in decoded.transforms])
    n = counts[f"{base}/markers"]
    assert n > 20 and counts["/tf"] == counts[f"{base}/load/transform"] == n
    assert counts[f"{base}/trajectory"] == counts[f"{base}/canopy/trajectory"] >= n // 10
    assert {frame for pair in tf_values for frame, _ in pair} == {"drop1/load", "drop1/canopy"}
    rosbags_counts, rosbags_tf = Counter(), []
    with AnyReader([rec]) as reader:
        for conn, _, raw in reader.messages():
            rosbags_counts[conn.topic] += 1
            if conn.topic == "/tf":
                msg = reader.deserialize(raw, conn.msgtype)
                rosbags_tf.append([(t.child_frame_id, t.transform.translation.z) for t in msg.transforms])
    assert rosbags_counts == counts and rosbags_tf == tf_values


def test_visualization_is_published_while_watched_and_recorded_always(start_node, ros_client,
                                                                      tmp_path):
    """The visualization topics go out only while they have a subscription (volatile: nobody
    else could get them): a viewer gets the markers, leaves, and a new one gets them again from
    its start; the recording has every visualization tick of the run, watched or not."""
    from mcap.reader import make_reader
    from visualization_msgs.msg import MarkerArray
    rec = tmp_path / "watched.mcap"
    node = start_node("-p", "real_time_factor:=4.0", record_path=rec)
    c = ros_client
    first = c.subscribe(MarkerArray, "/parachute_sim/markers", 100)
    assert c.wait_for(lambda: len(first) > 5, 120), node.log
    c.node.destroy_subscription(list(c.node.subscriptions)[-1])
    left = stamp_s(first[-1].markers[0].header)
    states = c.subscribe(Float64MultiArray, "/parachute_sim/state", 100)
    # unwatched for 3 s of simulation time: 30 visualization ticks
    assert c.wait_for(lambda: states and states[-1].data[0] > left + 3.0, 30), node.log
    second = c.subscribe(MarkerArray, "/parachute_sim/markers", 100)
    assert c.wait_for(lambda: len(second) > 5, 30), node.log
    assert stamp_s(second[0].markers[0].header) > left + 3.0     # sim time ran on meanwhile
    stamps = [stamp_s(m.markers[0].header) for m in second]
    assert all(abs(b - a - 0.1) < 1e-6 for a, b in zip(stamps, stamps[1:])), stamps
    assert node.signal() == 0, node.log
    with open(rec, "rb") as f:
        recorded = [message.log_time for _, channel, message in make_reader(f).iter_messages()
                    if channel.topic == "/parachute_sim/markers"]
    assert recorded[0] == 0 and len(recorded) > 40
    assert all(b - a == 100_000_000 for a, b in zip(recorded, recorded[1:]))   # none missing


def test_visualization_routes_follow_the_matched_subscriptions(ros_client):
    """In this process, over DDS: the node's visualization topics have no publish route while
    nobody subscribes (the state topics have theirs), get one when a subscription matches, so that
    what the outlet sends reaches the subscriber, and lose it when the subscription goes."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from visualization_msgs.msg import MarkerArray

    from parachute_sim.ros.node import ParachuteSimNode
    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "-p", "record:=false"])
    node = ParachuteSimNode(context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin_until(predicate, timeout=10.0):
        end = time.monotonic() + timeout
        while not predicate() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        return predicate()
    try:
        routes = node._routes
        assert routes["~/load/pose"][0] is not None
        assert all(routes[name][0] is None for name in ("~/markers", "~/trajectory",
                                                        "~/load/transform", "~/canopy/transform"))
        got = ros_client.subscribe(MarkerArray, "/parachute_sim/markers", 10)
        assert spin_until(lambda: routes["~/markers"][0] is not None), node._watched
        assert routes["~/trajectory"][0] is None                  # only the watched topic
        data = node.run.output._visualization_messages().shown(0, node.run.sim.model.output_row(
            0.0, node.sim.state), node.sim.model)[0]
        assert ros_client.wait_for(lambda: node._outlet([("~/markers", data, 0)]) or got, 10)
        assert [(m.ns, m.id) for m in got[0].markers][:3] == [("canopy", 0), ("lines", 0), ("load", 0)]
        ros_client.node.destroy_subscription(list(ros_client.node.subscriptions)[-1])
        assert spin_until(lambda: routes["~/markers"][0] is None), node._watched
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_fix_is_the_loads_place_every_tenth_of_a_second(start_node, ros_client, tmp_path):
    """~/fix (NavSatFix) of the load: published to a subscriber and recorded every 0.1 s of
    simulation time, on the load frame, at the place of its recorded pose by the WGS-84 radii of
    curvature at its height (first order: the offsets are tens of metres), the planar plane along
    the wind."""
    from sensor_msgs.msg import NavSatFix
    lat0, lon0, h0 = 47.37, 8.54, 400.0
    record = tmp_path / "fix.mcap"
    node = start_node("-p", "real_time_factor:=4.0", "-p", "duration:=12.0", "-p", "wind_speed:=5.0",
                      "-p", "wind_direction:=30.0", "-p", f"origin_latitude:={lat0}",
                      "-p", f"origin_longitude:={lon0}", "-p", f"origin_height:={h0}",
                      record_path=record)
    c = ros_client
    fixes = c.subscribe(NavSatFix, "/parachute_sim/fix", 100)
    assert c.wait_for(lambda: len(fixes) >= 5, 120), "no ~/fix received"
    assert node.wait(120) == 0, node.log
    stamps = [stamp_s(m.header) for m in fixes]
    assert np.allclose(np.diff(stamps), 0.1, rtol=0, atol=1e-9)
    recorded = {}
    for topic, _, t_ns, data in read_messages(record):
        if topic in ("/parachute_sim/fix", "/parachute_sim/load/pose"):
            recorded.setdefault(topic, {})[t_ns] = data
    fix_times = sorted(recorded["/parachute_sim/fix"])
    assert fix_times == [k * 100_000_000 for k in range(121)]
    e2 = 0.00669437999014                                  # WGS-84's first eccentricity squared
    w = math.sqrt(1 - e2 * math.sin(math.radians(lat0)) ** 2)
    M, N = 6378137.0 * (1 - e2) / w**3, 6378137.0 / w
    psi = math.radians(30.0)
    for t_ns in fix_times[::10]:
        fix = deserialize_message(recorded["/parachute_sim/fix"][t_ns], NavSatFix)
        pose = deserialize_message(recorded["/parachute_sim/load/pose"][t_ns], PoseStamped).pose.position
        assert fix.header.frame_id == "load" and fix.status.status == 0
        east, north = pose.x * math.sin(psi), pose.x * math.cos(psi)
        h = h0 + pose.z                                    # arcs at the point's height
        assert fix.latitude == pytest.approx(lat0 + math.degrees(north / (M + h)), abs=2e-8)
        along = (N + h) * math.cos(math.radians(lat0))
        assert fix.longitude == pytest.approx(lon0 + math.degrees(east / along), abs=5e-8)
        assert fix.altitude == pytest.approx(h0 + pose.z, abs=0.01)
