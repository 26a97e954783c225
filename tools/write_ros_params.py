#!/usr/bin/env python3
"""Write config/parachute_sim.yaml, the ROS parameters file, from config/parameters.yaml.

Usage: ros2 run parachute_sim parachute_sim_node --ros-args --params-file config/parachute_sim.yaml
test/test_packaging.py checks that the file agrees with the spec.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from parachute_sim.physics.parameters import config_dir, parameter_specs  # noqa: E402


def main():
    lines = ["# ROS 2 parameters file of parachute_sim_node: every parameter with its default.",
             "# Generated from config/parameters.yaml by tools/write_ros_params.py; the units and",
             "# allowed values are in that file (and in each parameter's descriptor).",
             "/**:", "  ros__parameters:"]
    for spec in parameter_specs().values():
        v = spec.default
        text = ("true" if v else "false") if isinstance(v, bool) else (
            f'"{v}"' if isinstance(v, str) else repr(v) if isinstance(v, int) else repr(float(v)))
        unit = f"  # [{spec.unit}]" if spec.unit else ""
        lines.append(f"    {spec.name}: {text}{unit}")
    (config_dir() / "parachute_sim.yaml").write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
