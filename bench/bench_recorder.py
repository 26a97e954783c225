#!/usr/bin/env python3
"""Recorder micro-benchmark: µs per message for mcap's own Writer.add_message,
McapRecorder.write and McapRecorder.write_many (6 messages per call, as the
node writes them once per simulation tick).

Run:  AMENT_PREFIX_PATH=/tmp/venv /tmp/venv/bin/python bench/bench_recorder.py [N]

Payloads are real CDR blobs (rclpy.serialization) of the node's kinds of
messages: PoseStamped, TwistStamped and Float64MultiArray (16 doubles).
Files go to a temporary directory (deleted afterwards); each case writes N
messages (default 60,000), best of 3 runs, timing includes close().
"""

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mcap.writer import CompressionType, Writer  # noqa: E402

from parachute_sim.recording.definitions import (  # noqa: E402
    QosDescription,
    message_definition,
    render_qos_profiles,
    type_description_hash,
)
from parachute_sim.recording.rosbag2 import DEFAULT_CHUNK_SIZE, McapRecorder  # noqa: E402

TOPICS = [  # 6 topics per tick, like the node's state/clock/... topics
    ("/pose", "geometry_msgs/msg/PoseStamped"),
    ("/twist", "geometry_msgs/msg/TwistStamped"),
    ("/state", "std_msgs/msg/Float64MultiArray"),
    ("/pose_ref", "geometry_msgs/msg/PoseStamped"),
    ("/twist_ref", "geometry_msgs/msg/TwistStamped"),
    ("/forces", "std_msgs/msg/Float64MultiArray"),
]
TICK_NS = 20_000_000  # 50 Hz


def payloads():
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    pose = PoseStamped()
    pose.header.stamp = Time(sec=12, nanosec=340_000_000)
    pose.header.frame_id = "map"
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 12.5, -3.25, 812.0
    pose.pose.orientation.w = 0.9987
    pose.pose.orientation.y = 0.05
    twist = TwistStamped()
    twist.header.stamp = pose.header.stamp
    twist.header.frame_id = "base_link"
    twist.twist.linear.z = -54.2
    twist.twist.angular.y = 0.12
    arr = Float64MultiArray()
    arr.layout.dim = [MultiArrayDimension(label="state", size=16, stride=16)]
    arr.data = [float(i) * 1.25 for i in range(16)]
    by_type = {"geometry_msgs/msg/PoseStamped": serialize_message(pose),
               "geometry_msgs/msg/TwistStamped": serialize_message(twist),
               "std_msgs/msg/Float64MultiArray": serialize_message(arr)}
    return [by_type[ty] for _, ty in TOPICS]


def bench_mcap_writer(path, n, blobs):
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.NONE)
        w.start(profile="ros2", library="bench")
        schemas, ids = {}, []
        for topic, ty in TOPICS:
            if ty not in schemas:
                enc, text = message_definition(ty)
                schemas[ty] = w.register_schema(ty, enc, text.encode())
            ids.append(w.register_channel(topic, "cdr", schemas[ty], {
                "offered_qos_profiles": render_qos_profiles([QosDescription()]),
                "topic_type_hash": type_description_hash(ty)}))
        t1 = time.perf_counter()
        add = w.add_message
        k = len(ids)
        for i in range(n // k):
            t = i * TICK_NS
            for j in range(k):
                add(channel_id=ids[j], log_time=t, data=blobs[j], publish_time=t, sequence=i + 1)
        w.finish()
        return time.perf_counter() - t1


def _open_recorder(path):
    rec = McapRecorder(path)
    ids = [rec.add_topic(topic, ty) for topic, ty in TOPICS]
    return rec, ids


def bench_write(path, n, blobs):
    rec, ids = _open_recorder(path)
    write = rec.write
    k = len(ids)
    t1 = time.perf_counter()
    for i in range(n // k):
        t = i * TICK_NS
        for j in range(k):
            write(ids[j], blobs[j], t)
    rec.close()
    return time.perf_counter() - t1


def bench_write_many(path, n, blobs):
    rec, ids = _open_recorder(path)
    write_many = rec.write_many
    pairs = list(zip(ids, blobs))
    t1 = time.perf_counter()
    for i in range(n // len(ids)):
        t = i * TICK_NS
        # the node builds this list once per tick from its serialized messages
        write_many([(cid, data, t) for cid, data in pairs])
    rec.close()
    return time.perf_counter() - t1


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 60_000
    n -= n % len(TOPICS)
    blobs = payloads()
    print(f"payload sizes (bytes): {[len(b) for b in blobs]}; {n} messages per case, "
          "best of 3, incl. close()")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, fn in (("mcap Writer.add_message", bench_mcap_writer),
                         ("McapRecorder.write", bench_write),
                         ("McapRecorder.write_many (6/call)", bench_write_many)):
            best = min(fn(os.path.join(tmp, f"{len(results)}.mcap"), n, blobs)
                       for _ in range(3))
            results[name] = best
            size = os.path.getsize(os.path.join(tmp, f"{len(results) - 1}.mcap"))
            print(f"{name:34s} {best / n * 1e6:7.2f} us/msg  {n / best:12,.0f} msg/s  "
                  f"({size / 1e6:.1f} MB)")
    base = results["mcap Writer.add_message"]
    for name, t in results.items():
        if name != "mcap Writer.add_message":
            print(f"speed-up of {name} over mcap Writer.add_message: {base / t:.1f}x")
    per_msg = results["McapRecorder.write_many (6/call)"] / n * 1e6
    print(f"target write_many <= 3 us/msg: {'met' if per_msg <= 3 else 'MISSED'} "
          f"({per_msg:.2f} us/msg)")
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from common import summary
    summary([["recorder write_many per message [us] (mcap Writer: "
              f"{base / n * 1e6:.2f} us)", f"{per_msg:.2f}", "<= 3", per_msg <= 3]])


if __name__ == "__main__":
    main()
