#!/usr/bin/env python3
"""A subscriber process for the benchmarks: subscribes to every state topic of a node and counts.

Usage: subscriber.py NODE_NAME SECONDS [--best-effort]   -> prints one JSON line when done: the
count per topic ("counts"), the (arrival monotonic time, stamp) of the first and the last ~/state
received ("first", "last") and, with --flight S, the share of the 100 equal parts of [0, S] s in
which a ~/state was received ("covered"). Reliable keep-last 10 (the ROS default) unless
--best-effort.
Also records the arrival times of /clock and ~/state (monotonic clock) when --times FILE is given.
"""

import argparse
import json
import signal
import time

import rclpy
import rclpy.signals
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("node")
    ap.add_argument("seconds", type=float)
    ap.add_argument("--times", help="write arrival times of ~/state (JSON) here")
    ap.add_argument("--best-effort", action="store_true", help="best-effort subscriptions")
    ap.add_argument("--flight", type=float, help="the flight's simulated duration (s): report the "
                    "share of its 100 equal parts in which a ~/state was received")
    args = ap.parse_args()
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = []
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    node = rclpy.create_node("bench_subscriber")
    counts, times = {}, []
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT if args.best_effort
                     else ReliabilityPolicy.RELIABLE)
    for topic, mtype in (("load/pose", PoseStamped), ("canopy/pose", PoseStamped),
                         ("load/twist", TwistStamped), ("canopy/twist", TwistStamped),
                         ("state", Float64MultiArray), ("wind", Vector3Stamped)):
        name = f"/{args.node}/{topic}"
        counts[name] = 0

        def cb(msg, name=name):
            counts[name] += 1
            if name.endswith("/state"):
                times.append((time.monotonic(), msg.data[0]))
        node.create_subscription(mtype, name, cb, qos)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    print("ready", flush=True)
    end = time.monotonic() + args.seconds
    while time.monotonic() < end and not stop:
        ex.spin_once(timeout_sec=0.1)
    if args.times:
        with open(args.times, "w") as f:
            json.dump(times, f)
    report = {"counts": counts, "first": times[0] if times else None,
              "last": times[-1] if times else None}
    if args.flight:
        parts = {min(99, int(stamp / args.flight * 100)) for _, stamp in times if stamp >= 0}
        report["covered"] = len(parts) / 100
    print(json.dumps(report), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
