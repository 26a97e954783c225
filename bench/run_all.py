#!/usr/bin/env python3
"""Run every benchmark of bench/ in one go and print one table of the figures.

Each benchmark prints its own detailed table and a SUMMARY line; the figures are ratios or
distributions measured in this one run, on this machine (see BENCHMARKS.md for their meaning).
Usage: python bench/run_all.py [--quick]   (--quick: shorter flights and real-time run)
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from common import git_rev, machine, print_table

HERE = Path(__file__).resolve().parent


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    runs = [["bench_accuracy.py"], ["bench_recorder.py"], ["bench_batch.py"], ["bench_identify.py"],
            ["bench_montecarlo.py"], ["bench_drop.py"],
            ["bench_costs.py"] + (["--pairs", "2", "--duration", "60"] if args.quick else []),
            ["bench_visualization_parts.py"] + (["--pairs", "2", "--duration", "60"] if args.quick
                                                else []),
            ["bench_visualization_node.py"] + (["--rounds", "1", "--blocks", "40"] if args.quick
                                               else []),
            ["bench_throughput.py"] + (["--duration", "120"] if args.quick else []),
            ["bench_realtime.py"] + (["--duration", "15", "--gusts", "50"] if args.quick else [])]
    rows = []
    t0 = time.monotonic()
    for cmd in runs:
        print(f"\n=== {' '.join(cmd)}", flush=True)
        proc = subprocess.run([sys.executable, str(HERE / cmd[0]), *cmd[1:]], capture_output=True,
                              text=True)
        for line in proc.stdout.splitlines():
            if line.startswith("SUMMARY "):
                rows += [[cmd[0], f, v, t, "" if ok is None else ("yes" if ok else "NO")]
                         for f, v, t, ok in json.loads(line[8:])]
            else:
                print(line)
        if proc.returncode != 0:
            print(proc.stderr)
            rows.append([cmd[0], "FAILED", f"exit {proc.returncode}", "", "NO"])
    print_table(f"parachute_sim benchmarks ({machine()}; commit {git_rev()}; "
                f"{time.monotonic() - t0:.0f} s)", ["benchmark", "figure", "measured", "target", "met"],
                rows)


if __name__ == "__main__":
    main()
