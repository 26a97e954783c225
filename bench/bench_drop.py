#!/usr/bin/env python3
"""What a drop costs a table's flight: ``start: release`` against ``start: steady``.

The same point-mass flight (60 s, from 5,000 m so that neither lands) by ``simulate(method="rk4")``,
the engine's table flight that the batch and Monte Carlo fly per case, alternately (A B A B ...).
The figure is the median over the pairs of (release wall time) / (steady wall time); a release
costs at most 1.3x. The node's figure is in bench_costs.py (``--only drop``).

Run: python bench/bench_drop.py [--pairs N] [--duration S]
"""

from __future__ import annotations

import argparse
import statistics
import time

from common import machine, print_table, summary

from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.simulator import simulate


def flight(params: Parameters, duration: float) -> float:
    """Wall time (s) of one table flight."""
    t0 = time.perf_counter()
    simulate(params, duration, 0.1, method="rk4")
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=9)
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args()
    steady = Parameters.create(model="point_mass", altitude=5000.0)
    release = steady.replace(start="release")
    flight(steady, 5.0), flight(release, 5.0)          # imports and caches
    pairs = [(flight(release, args.duration), flight(steady, args.duration))
             for _ in range(args.pairs)]
    ratios = [r / s for r, s in pairs]
    med = statistics.median(ratios)
    print_table(f"a drop's table flight, {args.duration:g} s, {args.pairs} pairs ({machine()})",
                ["flight", "steady", "release", "release / steady", "target", "met"],
                [["simulate rk4, point_mass", f"{statistics.median(s for _, s in pairs):.3f} s",
                  f"{statistics.median(r for r, _ in pairs):.3f} s",
                  f"{med:.3f} ({min(ratios):.3f}-{max(ratios):.3f})", "<= 1.30",
                  "yes" if med <= 1.3 else "NO"]])
    summary([["a drop's table flight against a steady one", f"{med:.2f}", "<= 1.30", med <= 1.3]])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
