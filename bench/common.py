"""Shared helpers of the benchmarks: environment, machine description, table printing."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)


def ros_env(domain: int) -> dict:
    """Environment for benchmark processes: own ROS domain, localhost discovery only."""
    return {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "PYTHONUNBUFFERED": "1"}


def node_command() -> list[str]:
    exe = Path(sys.prefix) / "lib" / "parachute_sim" / "parachute_sim_node"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "parachute_sim.ros.entry"]


def machine() -> str:
    try:
        model = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                     if line.startswith("model name"))
    except (OSError, StopIteration):
        model = platform.processor() or "unknown CPU"
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def print_table(title: str, header: list[str], rows: list[list]) -> None:
    """A plain-text table; numbers formatted by the caller."""
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    print(f"\n{title}")
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(str(x).ljust(w) for x, w in zip(r, widths)))


def git_rev() -> str:
    try:
        return subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True).stdout.strip()
    except OSError:
        return "?"


def summary(rows: list[list]) -> None:
    """Print the figures for bench/run_all.py's table: [figure, value, target, met(bool|None)]."""
    import json
    print("SUMMARY " + json.dumps([[f, v, t, None if ok is None else bool(ok)]
                                   for f, v, t, ok in rows]))
