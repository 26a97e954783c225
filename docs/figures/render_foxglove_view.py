#!/usr/bin/env python3
"""Render docs/figures/foxglove_view.png: what config/foxglove_layout.json shows of a run.

A screenshot-like figure drawn by the project itself (matplotlib), no Foxglove needed: the run
core (:class:`~parachute_sim.ros.run.SimulationRun`) flies 40 s with a gust at 5 s, its own
~/markers, ~/trajectory and ~/canopy/trajectory messages are decoded (rclpy) and drawn in the x-z
plane as the 3D panel follows the load, beside the layout's plots of gamma, alpha_c, omega and v
from ~/state. Usage: python docs/figures/render_foxglove_view.py [OUT.png]
"""

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))


def main(out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray
    from visualization_msgs.msg import MarkerArray

    from parachute_sim.physics.model import OUTPUT_NAMES
    from parachute_sim.physics.parameters import parameter_specs
    from parachute_sim.ros.run import Request, SimulationRun
    from parachute_sim.ros.settings import Settings
    from parachute_sim.ros.visualization import MARKERS

    values = {name: spec.default for name, spec in parameter_specs().items()}
    values.update(wind_speed=2.0)
    sent = []
    run = SimulationRun(Settings.from_values(values), values, sent.extend)
    run.start()
    for k in range(2000):
        if k == 250:
            run.put(Request("gust", (0.35, 0.0, "figure")))
            run.apply_requests()
        run.tick()

    def last(topic, mtype):
        return deserialize_message(next(d for t, d, _ in reversed(sent) if t == topic), mtype)
    array = last("~/markers", MarkerArray)
    load_path, canopy_path = last("~/trajectory", PathMsg), last("~/canopy/trajectory", PathMsg)
    rows = [list(deserialize_message(d, Float64MultiArray).data) for t, d, _ in sent if t == "~/state"]

    fig = plt.figure(figsize=(12, 6.2), facecolor="#11161d")
    grid = fig.add_gridspec(4, 2, width_ratios=(1.15, 1), hspace=0.55, wspace=0.18,
                            left=0.05, right=0.98, top=0.88, bottom=0.07)
    ax = fig.add_subplot(grid[:, 0], facecolor="#1b2430")
    ax.set_title("3D  (following load: markers, trails, frames)", color="w", loc="left", fontsize=10)

    def world(marker, p):
        """A marker point in the world frame: the pose's rotation about +y, then its position."""
        import math
        q, o = marker.pose.orientation, marker.pose.position
        g = 2 * math.atan2(q.y, q.w)
        return (o.x + p.x * math.cos(g) + p.z * math.sin(g), o.z - p.x * math.sin(g) + p.z * math.cos(g))
    colours = {(ns, i): c for ns, i, _, c in MARKERS}
    for path, colour in ((load_path, "#2f5bd0"), (canopy_path, "#ff7319")):
        ax.plot([p.pose.position.x for p in path.poses], [p.pose.position.z for p in path.poses],
                color=colour, lw=1.2, alpha=0.8)
    for m in array.markers:
        colour = colours[(m.ns, m.id)]
        pts = [world(m, p) for p in m.points]
        if m.type == 11:                                       # the dome's triangles
            for k in range(0, len(pts), 3):
                ax.fill(*zip(*pts[k:k + 3]), color=colour[:3], alpha=0.35, lw=0.4, ec=colour[:3])
        elif m.type == 5:                                      # the suspension lines
            for a, b in zip(pts[::2], pts[1::2]):
                ax.plot(*zip(a, b), color=colour[:3], lw=0.8)
        elif m.type == 1:                                      # the load
            h = m.scale.x / 2
            ax.add_patch(plt.Rectangle((m.pose.position.x - h, m.pose.position.z - h), 2 * h, 2 * h,
                                       color=colour[:3]))
        else:                                                  # arrows
            (x0, z0), (x1, z1) = [(p.x, p.z) for p in m.points]
            ax.annotate("", (x1, z1), (x0, z0), arrowprops=dict(arrowstyle="-|>", color=colour[:3], lw=1.6))
            ax.text(x1, z1, f" {m.ns}" + (" (canopy)" if (m.ns, m.id) == ("velocity", 1) else ""),
                    color=colour[:3], fontsize=7)
    load = array.markers[2].pose.position
    ax.set_xlim(load.x - 16, load.x + 16)
    ax.set_ylim(load.z - 12, load.z + 22)
    ax.set_aspect("equal")
    ax.grid(color="#7d8a99", alpha=0.25)
    ax.tick_params(colors="#9aa7b5", labelsize=7)
    ax.set_xlabel("world x (m)", color="#9aa7b5", fontsize=8)
    ax.set_ylabel("world z = altitude (m)", color="#9aa7b5", fontsize=8)
    t = [r[0] for r in rows]
    for k, (names, unit) in enumerate(((("gamma", "alpha_c"), "rad"), (("omega",), "rad/s"),
                                       (("v",), "m/s"), (("w_y", "w_up"), "m/s"))):
        p = fig.add_subplot(grid[k, 1], facecolor="#1b2430")
        for name in names:
            p.plot(t, [r[OUTPUT_NAMES.index(name)] for r in rows], lw=1.0, label=name)
        p.set_title(("wind at the canopy" if k == 3 else ", ".join(names)) + f" ({unit})", color="w",
                    loc="left", fontsize=9)
        p.tick_params(colors="#9aa7b5", labelsize=7)
        p.grid(color="#7d8a99", alpha=0.25)
        p.legend(fontsize=7, loc="upper right", facecolor="#1b2430", labelcolor="w", framealpha=0.6)
    p.set_xlabel("simulation time (s)", color="#9aa7b5", fontsize=8)
    fig.suptitle("parachute_sim in config/foxglove_layout.json (rendered by the project; gust at t = 5 s)",
                 color="w", fontsize=11)
    fig.savefig(out, dpi=100, facecolor=fig.get_facecolor())


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("foxglove_view.png"))
