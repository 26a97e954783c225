"""ROS 2 node ``parachute_sim``: the physics core in real, accelerated or maximum-speed time.

The node is wiring: its parameters become :class:`~parachute_sim.ros.settings.Settings`
(:mod:`parachute_sim.ros.parameters`), services and the kick topic become requests to the
:class:`~parachute_sim.ros.run.SimulationRun`, which a simulation thread runs
(:mod:`parachute_sim.ros.pacing`: the time lock), and the run's outlet publishes every message
and records the same bytes in the MCAP recorder. Topics (:mod:`parachute_sim.ros.topics`,
:mod:`parachute_sim.ros.visualization`), services (``~/apply_gust``, ``~/apply_wind_gust``,
``~/reset``, ``~/step``, ``~/set_paused``), subscriptions (``~/gust``, ``~/wind_input``), events
and parameters are described in docs/node.md; ``~/apply_gust`` and ``~/gust`` are kicks.
Errors and recovery: see :mod:`parachute_sim.ros.run`.
"""

from __future__ import annotations

import datetime
import functools
import os
import signal
import sys
import threading
import time

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from parachute_sim.physics.parameters import ParameterError
from parachute_sim.physics.scenario import ScenarioError
from parachute_sim.recording.rosbag2 import McapRecorder, RecordingWriteError
from parachute_sim.ros import cdr
from parachute_sim.ros.callbacks import guarded
from parachute_sim.ros.foxglove import serve_node_topics
from parachute_sim.ros.graph import ClockWatch
from parachute_sim.ros.messages import raw_publish
from parachute_sim.ros.middleware import use_fastdds_profile
from parachute_sim.ros.pacing import RunThread
from parachute_sim.ros.parameters import ParameterCallbacks
from parachute_sim.ros.run import Request, SimulationRun
from parachute_sim.ros.settings import Settings
from parachute_sim.ros.topics import (
    NODE_TOPICS,
    SERVICE_QOS,
    TOPIC_QOS,
    VISUALIZATION_TOPICS,
    create_publisher,
    qos_profile,
)


class ParachuteSimNode(Node):
    """The parachute simulation node (see the module docstring and README.md)."""

    def __init__(self, argv: list[str] | None = None, **kwargs):
        """``argv``: the command line (its parameters files are checked against the node's name)."""
        super().__init__("parachute_sim", **kwargs)
        self.parameters = ParameterCallbacks(self, self._note_parameter_refusal,
                                             self._queue_parameter_change, argv)
        values = self.parameters.declare()
        settings = Settings.from_values(values).warn_regime(self.get_logger())
        self.clock_watch = ClockWatch(self, values["publish_clock"])   # another /clock publisher
        self._watched: dict[str, int] = {}     # visualization topic -> its subscriptions
        self._pubs = {name: create_publisher(self, name, functools.partial(self._on_matched, name)
                                             if name in VISUALIZATION_TOPICS else None)
                      for name in NODE_TOPICS if name != "/clock" or values["publish_clock"]}
        self._foxglove = serve_node_topics(self, self._pubs, values)    # None: foxglove_port 0
        self._recorder: McapRecorder | None = None
        self._channels: dict[str, int] = {}
        self._recording_off = False
        self.record_path = self._open_recorder(values["record_path"]) if values["record"] else None
        self._routes = {name: self._route(name) for name in self._pubs}
        namespace = self.get_namespace().strip("/")           # prefix of the child frames
        outlet = self._outlet if self._foxglove is None else self._outlet_served
        self.run = SimulationRun(settings, values, outlet, self.get_fully_qualified_name(),
                                 self.get_logger(), record_path=self.record_path,
                                 scenario=self.parameters.scenario, on_parameters=self.parameters.sync,
                                 frame_prefix=f"{namespace}/" if namespace else "")
        self._thread = RunThread(self.run)

        group, service_qos = ReentrantCallbackGroup(), qos_profile(SERVICE_QOS)
        for name in ("apply_gust", "apply_wind_gust", "reset", "step", "set_paused", "deploy"):
            self.create_service(SetBool if name == "set_paused" else Trigger, f"~/{name}",
                                getattr(self, f"_srv_{name}"), qos_profile=service_qos,
                                callback_group=group)
        self.create_subscription(Float64, "~/gust", self._on_gust, 10,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self.create_subscription(Vector3Stamped, "~/wind_input", self._on_wind_input, 10,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self.parameters.guard_services()
        settings.model.compiled                    # compile the integrator before the clock runs
        cdr.load_kernels()                         # and the visualization's

    @property
    def sim(self):
        """The run's Simulator."""
        return self.run.sim

    # -- parameters (executor threads) ------------------------------------------------------------

    def _note_parameter_refusal(self, reason: str) -> None:
        self.run.note_refusal(reason, "parameters")

    def _queue_parameter_change(self, settings: Settings, changes: dict) -> None:
        self.run.put(Request("parameters", (settings, changes)))

    # -- output: publishers and the recorder -----------------------------------------------------

    def _route(self, name: str) -> tuple:
        """(raw publish, None: /tf recorded only or an unwatched visualization topic; channel)."""
        pub, channel = self._pubs[name], self._channels.get(name)
        return (raw_publish(pub) if pub is not None and self._watched.get(name, 1) else None), channel

    def _on_matched(self, name: str, count: int) -> None:
        """Topic ``name`` has ``count`` subscriptions (executor thread): published while it has one
        (volatile: sent to nobody reaches nobody), recorded always; the thread reads either route."""
        self._watched[name] = count
        if name in getattr(self, "_routes", ()):
            self._routes[name] = self._route(name)

    def _open_recorder(self, record_path: str) -> str:
        """Open the recorder (a new timestamped file for ''), one channel per published topic;
        returns the absolute path. An unwritable path raises ParameterError on record_path."""
        if not record_path:
            base = f"{self.get_name()}_{datetime.datetime.now():%Y%m%d_%H%M%S}"
            record_path, k = f"{base}.mcap", 1
            while os.path.exists(record_path):
                record_path, k = f"{base}_{k}.mcap", k + 1
        try:
            self._recorder = McapRecorder(record_path)
            for name in self._pubs:
                self._channels[name] = self._recorder.add_topic(
                    self.resolve_topic_name(name), NODE_TOPICS[name], TOPIC_QOS[name])
        except (RecordingWriteError, OSError) as exc:
            raise ParameterError("record_path", f"{exc}; expected a writable file path (or "
                                 "record:=false)") from None
        path = os.path.abspath(record_path)
        self.get_logger().info(f"recording to {path}")
        return path

    def _outlet(self, batch) -> None:
        """Publish every (topic, bytes, stamp_ns) of ``batch`` and record them in one call;
        topics without a publisher (/clock with publish_clock false) are left out, /tf without
        tf2_msgs is recorded only."""
        routes = self._routes
        if self.clock_watch.pending:               # the node's own events, in the run's thread
            batch = [*self.clock_watch.take(self.run.t_ns), *batch]
        records = []
        for topic, data, t_ns in batch:
            route = routes.get(topic)
            if route is not None:
                if route[0] is not None:
                    route[0](data)
                records.append((route[1], data, t_ns))
        rec = self._recorder
        if rec is None or self._recording_off:
            return
        try:
            rec.write_many(records)
        except Exception as exc:                # noqa: BLE001 - storage fault: report, go on
            self._recording_off = True
            self.run.recording_failed(exc)

    def _outlet_served(self, batch) -> None:
        """:meth:`_outlet`, then the batch to the live Foxglove server."""
        self._outlet(batch)
        self._foxglove.send(batch)

    # -- services and the gust topic (executor threads): requests to the run ---------------------

    def _answer(self, kind: str, payload, response):
        req = self._thread.submit(kind, payload)
        response.success, response.message = req.ok, req.message
        return response

    @guarded
    def _srv_apply_gust(self, request, response):
        return self._answer("kick", None, response)

    @guarded
    def _srv_apply_wind_gust(self, request, response):
        return self._answer("wind_gust", None, response)

    @guarded
    def _srv_reset(self, request, response):
        return self._answer("reset", None, response)

    @guarded
    def _srv_step(self, request, response):
        return self._answer("step", None, response)

    @guarded
    def _srv_set_paused(self, request, response):
        return self._answer("pause", bool(request.data), response)

    @guarded
    def _srv_deploy(self, request, response):
        return self._answer("deploy", None, response)

    @guarded
    def _on_gust(self, msg: Float64) -> None:
        self.run.put(Request("kick", (float(msg.data), 0.0, "~/gust")))

    @guarded
    def _on_wind_input(self, msg: Vector3Stamped) -> None:
        self.run.put(Request("wind_input", (float(msg.vector.x), float(msg.vector.z))))

    # -- the simulation thread -------------------------------------------------------------------

    def start(self) -> None:
        """Start the run and its thread (after the node is fully constructed)."""
        self._thread.start()

    def stop(self) -> bool:
        """Stop the simulation thread and finish the recording (idempotent). Returns False, and
        leaves the recording and the publishers alone, when the thread did not stop within 30 s
        (the recording then stays readable up to its last chunk)."""
        if not self._thread.stop(timeout=30):
            self.get_logger().error("the simulation thread did not stop within 30 s; the recording "
                                    "is left as it is (readable up to its last chunk)")
            return False
        if self._foxglove is not None:                # the thread no longer sends
            self._foxglove.stop()
        rec, self._recorder = self._recorder, None
        if rec is not None:
            try:
                rec.close()
            except Exception as exc:              # noqa: BLE001 - reported, never a traceback
                self.get_logger().error(f"recording could not be finished: {exc}")
        return True

    @property
    def ended(self) -> str | None:
        """Why the run ended (duration, ground contact), or None while it goes on."""
        return self.run.ended


def main(args=None) -> int:
    """Entry point of ``parachute_sim_node``: exit status 0 on SIGINT, SIGTERM and run end,
    2 (one line on stderr) for a bad start parameter, a bad scenario_file or an unwritable
    record_path."""
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    profile = use_fastdds_profile()               # before rclpy.init creates the participant
    node = None
    status = 0
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        try:
            node = ParachuteSimNode(sys.argv if args is None else args)
        except (ParameterError, ScenarioError, RecordingWriteError) as exc:
            print(f"parachute_sim_node: error: {exc}", file=sys.stderr)
            return 2
        if os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp").startswith("rmw_fastrtps"):
            node.get_logger().info(f"Fast DDS profile: {profile}" if profile else
                                   "Fast DDS profile: the user's own")
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        node.start()
        while not stop.is_set() and node.ended is None and rclpy.ok():
            try:
                executor.spin_once(timeout_sec=0.05)
            except (KeyboardInterrupt, ExternalShutdownException):
                raise
            except Exception as exc:              # noqa: BLE001 - reported, never a traceback
                node.get_logger().error(f"callback failed: {exc!r}")
        if node.ended and not stop.is_set():      # let subscribers take the last messages
            end = time.monotonic() + 0.3
            while time.monotonic() < end and not stop.is_set():
                executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:                      # noqa: BLE001 - e.g. bad --ros-args
        print(f"parachute_sim_node: error: {exc}", file=sys.stderr)
        status = 2 if node is None else 1
    finally:
        if node is not None and node.stop():      # publishers go only once the thread has stopped
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
