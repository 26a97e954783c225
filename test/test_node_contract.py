"""The node's contract line by line: its own process, driven over DDS from a separate rclpy node."""

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped
from rcl_interfaces.msg import ParameterType
from rclpy.clock import ClockType
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from parachute_sim.physics.model import OUTPUT_NAMES
from parachute_sim.recording.reader import read_messages

from ros_helpers import REPO, diag_values, stamp_s

pytestmark = pytest.mark.ros
EVENTS_QOS = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                        reliability=ReliabilityPolicy.RELIABLE)
COL = {n: i for i, n in enumerate(OUTPUT_NAMES)}
NS = "/parachute_sim"
LEVEL = {DiagnosticStatus.OK: "OK", DiagnosticStatus.WARN: "WARN", DiagnosticStatus.ERROR: "ERROR"}


def level(arr) -> str:
    return LEVEL[arr.status[0].level]


def ready(client, states, n=2, timeout=120):
    assert client.wait_for(lambda: len(states) > n, timeout), "no ~/state received"


def pause(c, ns=NS):
    res = c.call(SetBool, f"{ns}/set_paused", SetBool.Request(data=True))
    assert res.success, res.message
    return res


def latest_after(c, states, n, timeout=5):
    """The newest message once more than ``n`` have arrived."""
    assert c.wait_for(lambda: len(states) > n, timeout), "no new message"
    return states[-1]


def test_twist_is_the_velocity_and_orientation_is_gamma_about_y(start_node, ros_client):
    start_node("-p", "real_time_factor:=2.0", "-p", "gamma0:=0.4")
    c = ros_client
    topics = {"lp": (PoseStamped, "load/pose"), "cp": (PoseStamped, "canopy/pose"),
              "lt": (TwistStamped, "load/twist"), "ct": (TwistStamped, "canopy/twist"),
              "st": (Float64MultiArray, "state")}
    got = {k: c.subscribe(t, f"{NS}/{name}", 1000) for k, (t, name) in topics.items()}
    ready(c, got["st"])
    assert c.wait_for(lambda: all(len(v) > 150 for v in got.values()), 60)   # 3 s of sim time
    by_t = {}
    for k in ("lp", "cp", "lt", "ct"):
        for m in list(got[k]):
            by_t.setdefault(round(stamp_s(m.header) * 1e9), {})[k] = m
    for m in list(got["st"]):
        by_t.setdefault(round(m.data[0] * 1e9), {})["st"] = m
    ts = sorted(t for t, d in by_t.items() if len(d) == 5)      # one stamp for all five topics
    assert len(ts) > 100
    step = 20_000_000
    checked = 0
    for t in ts:
        prev, nxt = by_t.get(t - step), by_t.get(t + step)
        if not (prev and nxt and len(prev) == 5 and len(nxt) == 5):
            continue
        d = by_t[t]
        row = dict(zip(OUTPUT_NAMES, d["st"].data))
        for pose, twist in (("lp", "lt"), ("cp", "ct")):
            p0, p1 = nxt[pose].pose.position, prev[pose].pose.position
            v = d[twist].twist
            # central difference of the published positions = the published linear velocity
            assert (p0.x - p1.x) / 0.04 == pytest.approx(v.linear.x, abs=5e-3)
            assert (p0.z - p1.z) / 0.04 == pytest.approx(v.linear.z, abs=5e-3)
            assert p0.y == 0.0 and v.linear.y == 0.0
            assert v.angular.y == row["omega"] and v.angular.x == v.angular.z == 0.0
        q = d["lp"].pose.orientation
        assert (q.x, q.z) == (0.0, 0.0) and q.w > 0
        assert q.y == pytest.approx(math.sin(row["gamma"] / 2), abs=1e-12)
        assert d["cp"].pose.orientation == q
        # rotation about +y by gamma takes body +z to (sin g, 0, cos g): load -> canopy, length s
        w, y = q.w, q.y
        body_z = (2 * w * y, 1 - 2 * y * y)          # R(q) applied to (0, 0, 1): (x, z) parts
        lp, cp = d["lp"].pose.position, d["cp"].pose.position
        assert cp.x - lp.x == pytest.approx(9.1 * body_z[0], abs=1e-9)
        assert cp.z - lp.z == pytest.approx(9.1 * body_z[1], abs=1e-9)
        # world frame: x = y', z = altitude0 - x'
        assert (lp.x, lp.z) == pytest.approx((row["y"], 1000.0 - row["x"]), abs=1e-9)
        g0, g1 = (2 * math.atan2(m["lp"].pose.orientation.y, m["lp"].pose.orientation.w)
                  for m in (nxt, prev))
        assert (g0 - g1) / 0.04 == pytest.approx(row["omega"], abs=2e-3)
        checked += 1
    assert checked > 50
    # the canopy moves differently from the load (so the check above tells them apart)
    assert any(abs(d["ct"].twist.linear.x - d["lt"].twist.linear.x) > 0.5
               for d in (by_t[t] for t in ts))


def test_clock_drives_a_use_sim_time_node_at_ten_times_real_time(start_node, ros_client):
    start_node("-p", "real_time_factor:=10.0")
    c = ros_client
    follower = c.add_node("follower", parameter_overrides=[Parameter("use_sim_time", value=True)])
    clock = follower.get_clock()
    assert clock.clock_type == ClockType.ROS_TIME
    assert c.wait_for(lambda: clock.now().nanoseconds > 1e9, 30), "use_sim_time node not driven"
    samples = []
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        samples.append((time.monotonic(), clock.now().nanoseconds * 1e-9))
        time.sleep(0.05)
    w, s = np.array(samples).T
    slope = np.polyfit(w, s, 1)[0]
    assert 9.0 < slope < 11.0, slope
    assert np.all(np.diff(s) >= 0)


def test_simulation_time_does_not_drift_from_the_wall_clock(start_node, ros_client):
    start_node("-p", "real_time_factor:=1.0")
    clock = ros_client.subscribe_timed(Clock, "/clock", 100)
    assert ros_client.wait_for(lambda: len(clock) > 5, 30)
    time.sleep(5.5)
    wall = np.array([w for w, _ in clock])
    sim = np.array([stamp_s(m.clock) for _, m in clock])
    offset = wall - sim                             # latency + constant start offset
    early, late = offset[5:55], offset[-50:]
    assert sim[-1] - sim[5] > 4.5
    # DDS and scheduling only ever add latency: the minima are the clean samples
    drift = late.min() - early.min()
    assert abs(drift) < 0.005, f"drift {drift * 1e3:.2f} ms over {sim[-1] - sim[5]:.1f} s"


def test_stamps_monotonic_across_ground_contact_and_auto_reset(start_node, ros_client):
    start_node("-p", "real_time_factor:=10.0", "-p", "altitude:=12.0", "-p", "auto_reset:=true")
    c = ros_client
    states = c.subscribe(Float64MultiArray, f"{NS}/state", 1000)
    poses = c.subscribe(PoseStamped, f"{NS}/load/pose", 1000)
    events = c.subscribe(DiagnosticStatus, f"{NS}/events", EVENTS_QOS)
    diags = c.subscribe(DiagnosticArray, "/diagnostics", 100)
    ready(c, states)
    t0 = states[0].data[0]

    def resets_seen():                        # the latched history may arrive after t0
        return sum(e.name == "reset" and float(e.values[0].value) > t0 for e in events)
    assert c.wait_for(lambda: resets_seen() >= 3, 30), [e.name for e in events]

    def restarts():                           # ~/state arrives on its own, after the events
        return sum(m.data[COL["x"]] == 0.0 for m in list(states)[2:])
    assert c.wait_for(lambda: restarts() >= 3, 30), restarts()
    t = np.array([m.data[0] for m in list(states)])
    assert np.all(np.diff(t) >= 0), "simulation time ran backwards"
    assert np.all(np.diff([stamp_s(m.header) for m in list(poses)]) >= 0)
    x = np.array([m.data[COL["x"]] for m in list(states)[2:]])
    assert x.max() == pytest.approx(12.0, abs=1e-6)            # down to the ground ...
    assert np.sum(x == 0.0) >= 3                                # ... and restarted at x' = 0
    contacts = [e for e in events if e.name == "ground_contact"]
    assert contacts and contacts[0].level == DiagnosticStatus.WARN
    ts = [float(e.values[0].value) for e in events]
    assert [e.values[0].key for e in events] == ["t"] * len(events)
    assert ts == sorted(ts)
    assert any(level(d) == "WARN" and "ground contact" in d.status[0].message for d in diags)


def test_ground_contact_ends_the_run_with_exit_status_0(start_node, tmp_path):
    rec = tmp_path / "contact.mcap"
    node = start_node("-p", "real_time_factor:=0.0", "-p", "altitude:=30.0", record_path=rec)
    assert node.wait(60) == 0, node.log
    assert "Traceback" not in node.log
    recording = read_messages(rec)
    assert not recording.truncated
    events = [deserialize_message(m.data, DiagnosticStatus) for m in recording
              if m.topic == f"{NS}/events"]
    assert [e.name for e in events][-2:] == ["ground_contact", "end"]
    assert {kv.key: kv.value for kv in events[-1].values}["reason"] == "ground_contact"
    last = [m for m in read_messages(rec, [f"{NS}/state"])][-1]
    row = deserialize_message(last.data, Float64MultiArray).data
    assert row[COL["x"]] == pytest.approx(30.0, abs=1e-6)


def test_gust_topic_refusal_is_logged_counted_and_warns_for_a_second(start_node, ros_client):
    node = start_node("-p", "real_time_factor:=1.0")
    c = ros_client
    states = c.subscribe(Float64MultiArray, f"{NS}/state", 100)
    diags = c.subscribe(DiagnosticArray, "/diagnostics", 100)
    events = c.subscribe(DiagnosticStatus, f"{NS}/events", EVENTS_QOS)
    ready(c, states)
    assert c.wait_for(lambda: diags and level(diags[-1]) == "OK", 10)
    pub = c.node.create_publisher(Float64, f"{NS}/gust", 10)
    assert c.wait_for(lambda: pub.get_subscription_count() > 0, 10)
    n = len(diags)
    t_refused = time.monotonic()
    pub.publish(Float64(data=3.0))
    assert c.wait_for(lambda: any(level(d) == "WARN" for d in diags[n:]), 5)
    warn = next(d for d in diags[n:] if level(d) == "WARN")
    assert "refused" in warn.status[0].message
    assert diag_values(warn)["rejected_requests"] == "1"
    # back to OK about a second later (wall time)
    assert c.wait_for(lambda: level(diags[-1]) == "OK", 5)
    assert time.monotonic() - t_refused > 0.9
    assert diag_values(diags[-1])["rejected_requests"] == "1"
    assert "refused ~/gust" in node.log and "pi/2" in node.log
    refused = [e for e in events if e.name == "refused"]
    assert refused and refused[0].level == DiagnosticStatus.WARN
    assert {kv.key: kv.value for kv in refused[0].values}["request"] == "~/gust"
    pub.publish(Float64(data=float("nan")))
    assert c.wait_for(lambda: len([e for e in events if e.name == "refused"]) == 2, 5)
    # a good one from the topic is applied
    g = states[-1].data[COL["gamma"]]
    pub.publish(Float64(data=0.05))
    assert c.wait_for(lambda: any(e.name == "kick" for e in events), 5)
    gust = next(e for e in events if e.name == "kick")
    assert "~/gust" in gust.message and abs(g) < 1.0


COEFFS_40 = """# test table: only up to 40 deg (the node warns beyond)
alpha_deg,C_D,C_L,C_M_C
0,0.800000,0.000000,0.000000
10,0.784627,0.073825,0.000000
20,0.764589,0.074182,0.000000
30,0.773538,0.020192,0.000000
40,0.830253,-0.053416,0.000000
"""


def test_diagnostics_levels_ok_warn_error_and_recovery(start_node, ros_client, tmp_path):
    table = tmp_path / "to40.csv"
    table.write_text(COEFFS_40)
    start_node("-p", "real_time_factor:=1.0", "-p", f"coefficients_file:={table}",
               "-p", "gamma0:=1.0", "-p", "diagnostics_rate:=5.0")
    c = ros_client
    states = c.subscribe(Float64MultiArray, f"{NS}/state", 100)
    diags = c.subscribe(DiagnosticArray, "/diagnostics", 100)
    ready(c, states)
    assert c.wait_for(lambda: len(diags) > 0, 10)
    assert c.call(Trigger, f"{NS}/reset").success         # diagnostics at once, alpha_c = gamma0
    # alpha_c = 1.0 rad > 40 deg: WARN, the table's end values are held
    assert c.wait_for(lambda: any("outside the coefficient table" in d.status[0].message
                                  for d in diags), 10)
    warn = next(d for d in diags if "outside the coefficient table" in d.status[0].message)
    assert level(warn) == "WARN"
    keys = diag_values(warn)
    assert float(keys["alpha_c"]) > math.radians(40)
    assert len(keys["v"].replace(".", "").lstrip("0")) >= 9                # >= 9 digits
    # small gamma0: OK
    assert c.set_parameters(NS, {"gamma0": 0.05})[0].successful
    assert c.call(Trigger, f"{NS}/reset").success
    assert c.wait_for(lambda: level(diags[-1]) == "OK", 10), [d.status[0].message
                                                             for d in diags[-3:]]
    # omega0 = 10 rad/s at reset: the state leaves the model's domain -> ERROR, paused
    assert c.set_parameters(NS, {"omega0": 10.0})[0].successful
    n = len(diags)
    assert c.call(Trigger, f"{NS}/reset").success
    assert c.wait_for(lambda: any(level(d) == "ERROR" for d in diags[n:]), 10)
    err = next(d for d in diags[n:] if level(d) == "ERROR")
    assert "paused" in err.status[0].message and ("gamma" in err.status[0].message
                                                  or "alpha_c" in err.status[0].message)
    time.sleep(0.3)
    k = len(states)
    time.sleep(0.5)
    assert len(states) == k                                    # paused itself
    assert all(math.isfinite(v) for m in states for v in m.data)
    res = c.call(Trigger, f"{NS}/apply_gust")
    assert not res.success and "in error" in res.message
    res = c.call(Trigger, f"{NS}/step")
    assert not res.success and "in error" in res.message
    res = c.call(SetBool, f"{NS}/set_paused", SetBool.Request(data=False))
    assert not res.success and "reset" in res.message
    assert diag_values(diags[-1])["paused"] == "True"
    # reset with sane parameters recovers and runs again
    assert c.set_parameters(NS, {"omega0": 0.0})[0].successful
    assert c.call(Trigger, f"{NS}/reset").success
    assert c.wait_for(lambda: level(diags[-1]) == "OK" and diags[-1].status[0].message == "running",
                      10)
    k = len(states)
    assert c.wait_for(lambda: len(states) > k + 10, 5)


def test_events_are_latched_for_a_late_subscriber(start_node, ros_client):
    # publish_clock:=false: the node then does not watch the graph for another /clock publisher,
    # whose clock_conflict event (a participant of an earlier test's node can linger in the
    # domain's discovery) would be one this test did not cause
    start_node("-p", "real_time_factor:=1.0", "-p", "gust.delta_gamma:=0.1",
               "-p", "publish_clock:=false")
    c = ros_client
    states = c.subscribe(Float64MultiArray, f"{NS}/state", 100)
    ready(c, states)
    assert c.call(Trigger, f"{NS}/apply_gust").success
    assert c.set_parameters(NS, {"load_mass": 110.0})[0].successful
    assert not c.set_parameters(NS, {"load_mass": -1.0})[0].successful
    pause(c)
    assert c.call(SetBool, f"{NS}/set_paused", SetBool.Request(data=False)).success
    assert c.call(Trigger, f"{NS}/reset").success
    time.sleep(0.5)
    late = c.subscribe(DiagnosticStatus, f"{NS}/events", EVENTS_QOS)      # subscribes now
    want = ["start", "kick", "set", "refused", "pause", "resume", "reset"]
    assert c.wait_for(lambda: [e.name for e in late] == want, 10), ", ".join(e.name for e in late)
    for e in late:
        assert e.values[0].key == "t" and e.hardware_id == "parachute_sim" and e.message
    ts = [float(e.values[0].value) for e in late]
    assert ts == sorted(ts) and ts[0] == 0.0
    values = {e.name: {kv.key: kv.value for kv in e.values} for e in late}
    assert float(values["kick"]["delta_gamma"]) == 0.1 and "gamma" in values["kick"]
    assert float(values["set"]["load_mass"]) == 110.0
    assert "load_mass" in values["refused"]["reason"]
    assert values["start"]["load_mass"] == "100"
    assert late[3].level == DiagnosticStatus.WARN


def test_live_parameter_changes(start_node, ros_client):
    node = start_node("-p", "real_time_factor:=1.0")
    c = ros_client
    states = c.subscribe(Float64MultiArray, f"{NS}/state", 1000)
    poses = c.subscribe(PoseStamped, f"{NS}/load/pose", 1000)
    clock = c.subscribe_timed(Clock, "/clock", 1000)
    events = c.subscribe(DiagnosticStatus, f"{NS}/events", EVENTS_QOS)
    ready(c, states)

    def lock_drift(rate, seconds=2.0):
        """How far (s of simulation time) the time lock moved against ``rate`` times the wall
        clock over ``seconds``: the least offset rate * wall - sim in the last quarter less that
        in the first (DDS and scheduling only ever add latency, and a late tick catches up: the
        minima are the clean samples)."""
        time.sleep(0.3)
        n = len(clock)
        time.sleep(seconds)
        offset = np.array([rate * w - stamp_s(m.clock) for w, m in clock[n:]])
        k = max(1, len(offset) // 4)
        return offset[-k:].min() - offset[:k].min()

    assert c.set_parameters(NS, {"real_time_factor": 4})[0].successful     # an int
    drift = lock_drift(4.0)
    assert abs(drift) < 0.06, f"{drift:.3f} s over 1.5 s: not 4 s of simulation a wall second"
    assert c.set_parameters(NS, {"real_time_factor": 1.0, "publish_rate": 10.0})[0].successful
    time.sleep(0.3)
    n = len(states)
    time.sleep(1.0)
    dt = np.diff([m.data[0] for m in states[n:]])
    assert 8 <= len(dt) + 1 <= 12 and np.allclose(dt, 0.1, atol=1e-9)
    assert c.set_parameters(NS, {"publish_rate": 50.0, "integration_step": 0.005,
                                 "frame_id": "map"}, atomically=True)[0].successful
    assert c.wait_for(lambda: poses[-1].header.frame_id == "map", 5)
    # a physical change keeps the state and applies from the next step
    pause(c)
    time.sleep(0.2)
    before = latest_after(c, states, 0).data
    assert c.set_parameters(NS, {"line_length": 8.0, "load_mass": 90.0})[0].successful
    assert c.wait_for(lambda: any("line_length" in e.message for e in events), 5)
    n = len(states)
    pause(c)                                   # publishes the state it is paused at
    after = latest_after(c, states, n).data
    for k in ("t", "v_x", "v_y", "omega", "gamma", "x", "y"):
        assert after[COL[k]] == before[COL[k]], k
    assert after[COL["x_c"]] != before[COL["x_c"]]              # computed with the new s
    assert c.get_parameters(NS, ["line_length"])["line_length"] == 8.0
    changed = {kv.key for e in events if e.name == "set" for kv in e.values}
    assert {"real_time_factor", "publish_rate", "integration_step", "frame_id", "line_length",
            "load_mass"} <= changed
    assert c.call(SetBool, f"{NS}/set_paused", SetBool.Request(data=False)).success
    # duration: a limit just ahead ends the run with exit status 0
    t_now = latest_after(c, states, len(states)).data[0]
    assert c.set_parameters(NS, {"duration": t_now + 1.0})[0].successful
    assert node.wait(20) == 0, node.log
    assert states[-1].data[0] == pytest.approx(t_now + 1.0, abs=1e-9)
    assert "Traceback" not in node.log


def test_atomic_set_with_one_bad_value_changes_nothing(start_node, ros_client):
    start_node("-p", "real_time_factor:=1.0", "-p", "load_mass:=120")       # int for a double
    c = ros_client
    events = c.subscribe(DiagnosticStatus, f"{NS}/events", EVENTS_QOS)
    states = c.subscribe(Float64MultiArray, f"{NS}/state", 100)
    ready(c, states)
    names = ["load_mass", "gravity", "frame_id"]
    assert c.get_parameters(NS, ["load_mass"], types=True)["load_mass"] == (
        120.0, ParameterType.PARAMETER_DOUBLE)
    before = c.get_parameters(NS, names)
    res = c.set_parameters(NS, {"load_mass": 150.0, "gravity": float("nan"), "frame_id": "x"},
                           atomically=True)[0]
    assert not res.successful
    assert "gravity" in res.reason and "finite number in [0.1, 100]" in res.reason
    assert c.get_parameters(NS, names) == before
    # set_parameters (not atomic) sets each on its own, as in rclpy
    r = c.set_parameters(NS, {"load_mass": 150, "gravity": "strong"})
    assert r[0].successful and not r[1].successful and "gravity" in r[1].reason
    assert c.get_parameters(NS, ["load_mass"], types=True)["load_mass"] == (
        150.0, ParameterType.PARAMETER_DOUBLE)
    # wrong type refused with the allowed values; the declared type stays double
    r = c.set_parameters(NS, {"load_mass": True})[0]
    assert not r.successful and "load_mass" in r.reason and "[1, 5000] kg" in r.reason
    # a string for a number is a type mismatch too (ROS's typed parameters), counted as a refusal
    r = c.set_parameters(NS, {"load_mass": "100"})[0]
    assert not r.successful and "'load_mass'" in r.reason and "expected" in r.reason
    said = r.reason.removeprefix("refused: ")
    assert c.wait_for(lambda: any(e.name == "refused" and e.message == said for e in events), 30)
    r = c.set_parameters(NS, {"no_such": 1.0})[0]
    assert not r.successful and "no_such" in r.reason and "load_mass" in r.reason
    r = c.set_parameters(NS, {"publish_clock": False})[0]
    assert not r.successful and "publish_clock" in r.reason and "read-only" in r.reason
    assert c.get_parameters(NS, ["load_mass"], types=True)["load_mass"][1] == \
        ParameterType.PARAMETER_DOUBLE
    def set_load_masses():
        return [kv.value for e in events if e.name == "set" for kv in e.values if kv.key == "load_mass"]
    assert c.wait_for(lambda: set_load_masses(), 30)
    assert len([e for e in events if e.name == "refused" and e.message == said]) == 1
    assert set_load_masses() == ["150"]


def test_params_file_namespace_and_node_name(start_node, ros_client, tmp_path):
    shipped = start_node("--params-file", str(REPO / "config" / "parachute_sim.yaml"),
                         "-r", "__node:=shipped", "-p", "publish_clock:=false")
    custom = tmp_path / "custom.yaml"
    text = (REPO / "config" / "parachute_sim.yaml").read_text()
    text = text.replace("load_mass: 100.0", "load_mass: 120").replace('frame_id: "world"',
                                                                       'frame_id: "map"')
    custom.write_text(text)
    node = start_node("--params-file", str(custom), "-r", "__ns:=/team1", "-r", "__node:=chute",
                      "-p", "publish_clock:=false")
    c = ros_client
    a = c.subscribe(Float64MultiArray, "/team1/chute/state")
    p = c.subscribe(PoseStamped, "/team1/chute/load/pose")
    b = c.subscribe(Float64MultiArray, "/shipped/state")
    diags = c.subscribe(DiagnosticArray, "/diagnostics", 100)
    assert c.wait_for(lambda: len(a) > 3 and len(b) > 3 and p, 30)
    assert p[-1].header.frame_id == "map"
    assert c.get_parameters("/team1/chute", ["load_mass", "frame_id"], types=True) == {
        "load_mass": (120.0, ParameterType.PARAMETER_DOUBLE),
        "frame_id": ("map", ParameterType.PARAMETER_STRING)}
    assert c.get_parameters("/shipped", ["load_mass"])["load_mass"] == 100.0
    assert c.call(Trigger, "/team1/chute/reset").success
    assert c.wait_for(lambda: {d.status[0].name for d in diags} >= {"/team1/chute", "/shipped"},
                      10)
    assert shipped.proc.poll() is None and node.proc.poll() is None
