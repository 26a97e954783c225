#!/usr/bin/env python3
"""What a feature costs the node: the same flight with and without it, alternating pairs.

* wind: moderate Dryden turbulence and a power-law wind of 5 m/s at 10 m against still
  air; target >= 0.9 of still-air throughput;
* visualisation: ``visualization_rate`` 10 Hz (the default: markers, transforms, trails)
  against 0 (off); target >= 0.9;
* the spatial model: ``model:=spatial`` against the planar model, both with the
  defaults (visualisation at 10 Hz), and both in moderate turbulence; target >= 0.5;
* the drop: ``start:=release`` against ``start:=steady`` (model point_mass); a release costs at
  most 1.3x a steady flight of the same duration: target >= 1 / 1.3.

Each figure is the median over ``--pairs`` of (with / without), the two flights of a pair flown one
after the other (the machines here are noisy: a ratio of neighbours holds when absolute speeds
drift). The flights are those of bench_commits.py: real_time_factor 0, 50 Hz, recording on.

Usage: python bench/bench_costs.py [--pairs N] [--duration S] [--only TEXT]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

from bench_commits import fly
from common import REPO, machine, print_table, summary

#: name: (the flight without, the flight with (node parameters), the target of with / without).
FEATURES = {
    "wind: moderate turbulence, power-law 5 m/s (vs still air)": (
        ("visualization_rate:=0.0",),
        ("visualization_rate:=0.0", "turbulence:=moderate", "wind_profile:=power_law",
         "wind_speed:=5.0"), 0.9),
    "visualisation at 10 Hz (vs off)": (("visualization_rate:=0.0",), ("visualization_rate:=10.0",),
                                        0.9),
    "spatial model (vs planar)": (("model:=planar",), ("model:=spatial",), 0.5),
    "spatial model in moderate turbulence (vs planar in it)": (
        ("model:=planar", "turbulence:=moderate"), ("model:=spatial", "turbulence:=moderate"), 0.5),
    "a drop from release, point_mass (vs its start at steady descent)": (
        ("model:=point_mass",), ("model:=point_mass", "start:=release"), 1 / 1.3),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--duration", type=float, default=200.0)
    ap.add_argument("--only", help="the features whose name contains this text (default: all)")
    args = ap.parse_args()
    base = os.getpid() % 40 + 60
    rows, figures = [], []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        fly(REPO, 20.0, base, tmp, False)                  # warm-up: numba's cache
        fly(REPO, 20.0, base, tmp, False, ("model:=spatial", "turbulence:=moderate"))
        for k, (name, (without, with_, target)) in enumerate(FEATURES.items()):
            if args.only and args.only not in name:
                continue
            pairs = []
            for i in range(args.pairs):
                a = fly(REPO, args.duration, base + 1 + k, tmp, False, without)
                b = fly(REPO, args.duration, base + 1 + k, tmp, False, with_)
                pairs.append((b, a))
                print(f"{name}: pair {i + 1}: without {a:.0f}x, with {b:.0f}x, ratio {b / a:.3f}",
                      flush=True)
            ratios = [b / a for b, a in pairs]
            med = statistics.median(ratios)
            rows.append([name, f"{statistics.median(a for _, a in pairs):.0f}x",
                         f"{statistics.median(b for b, _ in pairs):.0f}x",
                         f"{med:.3f} ({min(ratios):.3f}-{max(ratios):.3f})", f">= {target:.2f}",
                         "yes" if med >= target else "NO"])
            figures.append([f"node throughput, {name}", f"{med:.2f}", f">= {target:.2f}",
                            med >= target])
    print_table(f"feature costs, {args.duration:g} s flights, {args.pairs} pairs ({machine()})",
                ["feature", "without", "with", "with / without", "target", "met"], rows)
    summary(figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
