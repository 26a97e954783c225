"""Entry point of ``parachute_sim_node``: signals are handled from the first instant.

rclpy and the message packages take about half a second to import; a SIGINT or SIGTERM in that
time ends the process quietly (exit 0) instead of printing a KeyboardInterrupt traceback. Once the
node module is loaded, its own handlers take over (see :func:`parachute_sim.ros.node.main`).
"""

import signal
import sys


def _quiet_exit(signum, frame):
    raise SystemExit(0)


def main(args=None) -> int:
    signal.signal(signal.SIGINT, _quiet_exit)
    signal.signal(signal.SIGTERM, _quiet_exit)
    from parachute_sim.ros.node import main as node_main
    return node_main(args)


if __name__ == "__main__":
    sys.exit(main())
