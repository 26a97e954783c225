"""The node's Fast DDS profile (config/fastdds_profile.xml, parachute_sim/middleware.py).

The profile widens Fast DDS's NACK suppression window so that a reliable reader does not cost an
event-thread wake-up per sample at maximum speed. Checked here: the choice of profile (the user's
own wins), the file itself, and the effect in a real node process: the voluntary context switches
of its DDS event thread per published ~/state sample, read from /proc, with a subscriber in this
process (a count, not a timing).
"""

import os
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from parachute_sim.physics.parameters import config_dir
from parachute_sim.ros.middleware import PROFILE_VARIABLES, WORKING_DIRECTORY_PROFILE, use_fastdds_profile

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def test_profile_is_set_when_the_user_has_none(tmp_path):
    env = {}
    path = use_fastdds_profile(env, cwd=str(tmp_path))
    assert path == str(config_dir() / "fastdds_profile.xml") and Path(path).is_file()
    assert all(env[name] == path for name in PROFILE_VARIABLES)


@pytest.mark.parametrize("name, value", [(n, "/somewhere/my_profiles.xml") for n in PROFILE_VARIABLES]
                         + [("SKIP_DEFAULT_XML_FILE", "1")])
def test_the_users_choice_wins(tmp_path, name, value):
    env = {name: value}
    assert use_fastdds_profile(env, cwd=str(tmp_path)) is None
    assert env == {name: value}


def test_a_profile_in_the_working_directory_wins(tmp_path):
    (tmp_path / WORKING_DIRECTORY_PROFILE).write_text("<profiles/>")
    env = {}
    assert use_fastdds_profile(env, cwd=str(tmp_path)) is None and env == {}


def test_profile_file_is_a_default_writer_profile_with_a_nack_suppression_window():
    root = ET.parse(config_dir() / "fastdds_profile.xml").getroot()
    writers = root.findall(f"{NS}data_writer")
    assert len(writers) == 1 and writers[0].get("is_default_profile") == "true"
    window = writers[0].find(f"{NS}times/{NS}nackSupressionDuration")
    seconds = int(window.find(f"{NS}sec").text) + int(window.find(f"{NS}nanosec").text) * 1e-9
    assert 0.0 < seconds <= 0.02        # short against any repair time, long against a tick
    assert root.find(f"{NS}participant") is None       # nothing else of the user's setup changes


def event_thread_wakeups(pid: int) -> int:
    """Voluntary context switches of the Fast DDS event thread(s) ("dds.ev.*") of a process."""
    total, threads = 0, 0
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            status = Path(f"/proc/{pid}/task/{tid}/status").read_text()
        except OSError:
            continue
        fields = dict(line.split(":\t", 1) for line in status.splitlines() if ":\t" in line)
        if fields.get("Name", "").startswith("dds.ev"):
            total += int(fields["voluntary_ctxt_switches"])
            threads += 1
    assert threads, "no Fast DDS event thread (dds.ev.*) in the node process"
    return total


def wakeups_per_sample(start_node, ros_client, **kw) -> float:
    from std_msgs.msg import Float64MultiArray
    node = start_node("-p", "real_time_factor:=0.0", "-p", "publish_rate:=50.0", "-p",
                      "altitude:=20000.0", "-p", "auto_reset:=true", "-p", "record:=false", **kw)
    received = ros_client.subscribe(Float64MultiArray, "/parachute_sim/state")
    assert ros_client.wait_for(lambda: len(received) > 100, timeout=120), node.log
    time.sleep(0.5)
    w0, t0 = event_thread_wakeups(node.proc.pid), received[-1].data[0]
    # 50 s of simulation time: 2500 samples at 50 Hz
    assert ros_client.wait_for(lambda: received[-1].data[0] - t0 >= 50.0, timeout=120), node.log
    w1, t1 = event_thread_wakeups(node.proc.pid), received[-1].data[0]
    node.stop()
    assert f"Fast DDS profile: {config_dir() / 'fastdds_profile.xml'}" in node.log, node.log
    return (w1 - w0) / ((t1 - t0) * 50.0)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_the_node_runs_with_its_profile_and_the_event_thread_sleeps_through_the_samples(
        start_node, ros_client, tmp_path):
    """In a real node process: the shipped profile is the one in force (the node says which), and
    with it the event thread wakes far less than once a ~/state sample (a reliable reader at full
    speed; a count from /proc, which a loaded machine only lowers, as Fast DDS then batches); a
    profile of the user's in the working directory wins. How often the default profile wakes it
    is Fast DDS's timing (BENCHMARKS.md), not asserted here."""
    shipped = wakeups_per_sample(start_node, ros_client)
    assert shipped < 0.1, shipped
    users = tmp_path / "users"
    users.mkdir()
    (users / WORKING_DIRECTORY_PROFILE).write_text(
        '<?xml version="1.0" encoding="UTF-8" ?>\n'
        '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"/>\n')
    node = start_node("-p", "duration:=1.0", "-p", "real_time_factor:=0.0", "-p", "record:=false",
                      cwd=users)
    assert node.wait(60) == 0, node.log
    assert "Fast DDS profile: the user's own" in node.log, node.log
