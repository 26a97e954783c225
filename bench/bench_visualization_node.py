#!/usr/bin/env python3
"""The visualisation's cost inside one real node, off and on in alternating blocks of ticks.

bench_costs.py flies whole node processes with and without the visualisation, one after the
other; on these machines two processes a few seconds apart differ by up to 2x in speed, so its
pairs scatter from 0.5 to 1.6. Here one node (rclpy, its DDS publishers, its recorder) lives in
this process and its run core is ticked here at maximum speed, the visualisation switched off and
on every ``--ticks`` ticks (the time of the next visualisation tick moved; nothing else differs);
the figure is the CPU time of this thread per tick in each mode (``time.thread_time``), over
``--blocks`` blocks. Reported: the ratio of the medians, of the 10th percentiles (the least
disturbed blocks) and the median of the ratios of neighbouring blocks, and with ``--parts`` the
time per visualisation tick of its parts. No subscriber: the visualisation topics are recorded,
not published (the node publishes them only while they have a subscriber).

``--before COMMIT`` measures that commit's tree the same way, in alternating processes, side by
side with this one; ``--per-tick`` makes each visualisation tick's messages at its tick (the
alternative to the look-ahead's made at once).

Usage: python bench/bench_visualization_node.py [--blocks N] [--ticks N] [--rounds N]
       [--before COMMIT] [--parts] [--per-tick]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import REPO, machine, print_table, ros_env, summary


def measure(blocks: int, ticks: int, record_path: str, parts: bool, per_tick: bool) -> dict:
    """In this process: the node, its run ticked in alternating blocks; per-tick CPU times."""
    from parachute_sim.ros.middleware import use_fastdds_profile
    use_fastdds_profile()
    import rclpy

    from parachute_sim.ros.node import ParachuteSimNode
    rclpy.init(args=["--ros-args", "-p", "real_time_factor:=0.0", "-p", "publish_rate:=50.0",
                     "-p", "duration:=0.0", "-p", f"record_path:={record_path}",
                     "-p", "altitude:=20000.0", "-p", "visualization_rate:=10.0",
                     "-p", "auto_reset:=true"])
    node = ParachuteSimNode()
    run = node.run
    if per_tick:                                 # the alternative: each made at its tick
        run._shown_ahead = lambda visualization, row: None
    timed: dict[str, list[int]] = {}
    if parts:
        from parachute_sim.ros import visualization
        from parachute_sim.ros.run import SimulationRun

        def timing(cls, name):
            method = getattr(cls, name)

            def timed_method(*args):
                t0 = time.perf_counter_ns()
                out = method(*args)
                entry = timed.setdefault(name, [0, 0])
                entry[0] += time.perf_counter_ns() - t0
                entry[1] += 1
                return out
            setattr(cls, name, timed_method)
        for cls, name in ((visualization.VisualizationMessages, "fill"),
                          (visualization.VisualizationMessages, "shown_block"),
                          (SimulationRun, "_shown_ahead")):
            if hasattr(cls, name):
                timing(cls, name)
    try:
        run.start()
        for _ in range(3000):
            run.tick()
        gc.collect()
        gc.freeze()                              # as the node's simulation thread does
        times: dict[str, list[float]] = {"off": [], "on": []}
        for b in range(blocks):
            mode = "on" if b % 2 else "off"
            run._next_visualization_ns = run.t_ns if mode == "on" else 1 << 62
            t0 = time.thread_time()
            for _ in range(ticks):
                run.tick()
            times[mode].append((time.thread_time() - t0) / ticks * 1e6)
    finally:
        gc.unfreeze()
        node.stop()
        node.destroy_node()
        rclpy.shutdown()
    return {"off": times["off"], "on": times["on"],
            "parts": {k: v[0] / v[1] / 1e3 for k, v in timed.items() if v[1]}}


def figures(result: dict) -> dict:
    off, on = result["off"], result["on"]
    p10 = lambda xs: sorted(xs)[len(xs) // 10]          # noqa: E731
    pairs = [a / b for a, b in zip(off, on)]
    return {"off": statistics.median(off), "on": statistics.median(on),
            "median": statistics.median(off) / statistics.median(on), "p10": p10(off) / p10(on),
            "pairs": statistics.median(pairs)}


def child(tree: Path, args, record: Path, domain: int) -> dict:
    env = {**ros_env(domain), "PYTHONPATH": str(tree)}
    env.pop("PARACHUTE_SIM_CONFIG_DIR", None)
    out = subprocess.run([sys.executable, __file__, "--child", str(record), "--blocks",
                          str(args.blocks), "--ticks", str(args.ticks)]
                         + (["--parts"] if args.parts else [])
                         + (["--per-tick"] if args.per_tick else []),
                         env=env, capture_output=True, text=True, cwd=tree)
    if out.returncode != 0:
        raise SystemExit(f"{tree}: measurement failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=200)
    ap.add_argument("--ticks", type=int, default=500)
    ap.add_argument("--rounds", type=int, default=3, help="processes per tree")
    ap.add_argument("--before", help="a commit to measure side by side")
    ap.add_argument("--parts", action="store_true", help="time the visualisation's parts too")
    ap.add_argument("--per-tick", action="store_true",
                    help="make each visualisation tick's messages at its tick, not the look-ahead's "
                         "at once (the alternative, for a side-by-side figure)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:                  # the tree of PYTHONPATH, not the one common.py put first
        tree = Path(os.environ["PYTHONPATH"]).resolve()
        sys.path[:] = [str(tree)] + [p for p in sys.path if Path(p).resolve() != REPO]
        print(json.dumps(measure(args.blocks, args.ticks, args.child, args.parts, args.per_tick)))
        return 0
    domain = os.getpid() % 40 + 140
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        trees = {"this tree": REPO}
        if args.before:
            (tmp / "before").mkdir()
            archive = subprocess.run(["git", "-C", str(REPO), "archive", args.before],
                                     capture_output=True, check=True).stdout
            subprocess.run(["tar", "-x", "-C", str(tmp / "before")], input=archive, check=True)
            trees = {args.before: tmp / "before", **trees}
        results: dict[str, list[dict]] = {name: [] for name in trees}
        for k in range(args.rounds):
            for name, tree in trees.items():
                result = child(tree, args, tmp / "r.mcap", domain)
                results[name].append(result)
                f = figures(result)
                print(f"{name}, round {k + 1}: off {f['off']:.2f} us/tick, on {f['on']:.2f} us/tick,"
                      f" ratio {f['median']:.3f} (p10 {f['p10']:.3f}, pairs {f['pairs']:.3f})"
                      + "".join(f"; {p} {v:.1f} us" for p, v in result["parts"].items()), flush=True)
    rows, summaries = [], []
    for name, runs in results.items():
        fs = [figures(r) for r in runs]
        med = lambda key: statistics.median(f[key] for f in fs)   # noqa: E731
        rows.append([name, f"{med('off'):.2f} us", f"{med('on'):.2f} us",
                     f"{5 * (med('on') - med('off')):.1f} us", f"{med('median'):.3f}",
                     f"{med('p10'):.3f}", f"{med('pairs'):.3f}"])
        summaries.append([f"node in-process, visualisation 10 Hz vs off ({name})",
                          f"{med('median'):.2f}", ">= 0.90", med("median") >= 0.9])
    print_table(f"the visualisation in one node, {args.blocks} blocks of {args.ticks} ticks, "
                f"{args.rounds} processes each ({machine()})",
                ["tree", "off per tick", "on per tick", "per visualisation tick", "off / on",
                 "p10", "pairs"], rows)
    summary(summaries)
    return 0


if __name__ == "__main__":
    sys.exit(main())
