#!/usr/bin/env python3
"""A subscriber process for the benchmarks: subscribes to every state topic of a node and counts.

Usage: subscriber.py NODE_NAME SECONDS [--best-effort]   -> prints one JSON line when done: the
count per topic ("counts") and the (arrival monotonic time, stamp) of the first and the last
~/state received ("first", "last"). Reliable keep-last 10 (the ROS default) unless --best-effort.
Also records the arrival times of /clock and ~/state (monotonic clock) when --times FILE is given.
"""

import argparse
import json
import signal
import time

import rclpy
import rclpy.signals
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("node")
    ap.add_argument("seconds", type=float)
    ap.add_argument("--times", help="write arrival times of ~/state (JSON) here")
    ap.add_argument("--best-effort", action="store_true", help="best-effort subscriptions")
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
                         ("state", Float64MultiArray)):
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
    print(json.dumps({"counts": counts, "first": times[0] if times else None,
                      "last": times[-1] if times else None}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
