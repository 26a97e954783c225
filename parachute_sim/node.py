"""ROS 2 node ``parachute_sim``: the physics core in real, accelerated or maximum-speed time.

The node translates: parameters in, one :class:`~parachute_sim.simulator.Simulator`, messages out.
A simulation thread owns the simulator; services, the gust topic and parameter changes only queue
requests, which the simulation thread applies at the next step boundary (so the state changes in one
place). Every published message is serialized once and the same bytes go to the publisher and to the
MCAP recorder.

Topics (relative to the node): ``~/load/pose``, ``~/canopy/pose`` (PoseStamped), ``~/load/twist``,
``~/canopy/twist`` (TwistStamped), ``~/state`` (Float64MultiArray, the 16 columns of the CSV contract),
``~/events`` (DiagnosticStatus, latched), ``/diagnostics``, ``/clock``. Services: ``~/apply_gust``,
``~/reset``, ``~/step`` (Trigger), ``~/set_paused`` (SetBool). Subscription: ``~/gust`` (Float64).
See README.md for the full contract.
"""

from __future__ import annotations

import datetime
import math
import os
import queue
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import (FloatingPointRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from .dynamics import OUTPUT_NAMES, ParachuteModel
from .parameters import ParameterError, Parameters, parameter_specs
from .recorder import McapRecorder, QosDescription, RecorderError
from .ros_messages import STATE_TOPICS, StateMessages, diagnostic_array, event_status
from .simulator import GammaLimitError, Simulator

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
EVENTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: How long a service waits for the simulation thread to apply its request.
REQUEST_TIMEOUT = 10.0
HALF_PI = 0.5 * math.pi


def _qos_description(qos: QoSProfile) -> QosDescription:
    return QosDescription(
        reliability="reliable" if qos.reliability == ReliabilityPolicy.RELIABLE else "best_effort",
        durability=("transient_local" if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
                    else "volatile"),
        history="keep_last" if qos.history == HistoryPolicy.KEEP_LAST else "keep_all",
        depth=qos.depth)


class _Request:
    """A request queued for the simulation thread; ``done`` is set once it has been applied."""

    __slots__ = ("kind", "payload", "done", "ok", "message")

    def __init__(self, kind: str, payload=None):
        self.kind, self.payload = kind, payload
        self.done = threading.Event()
        self.ok, self.message = False, "not applied (node shutting down)"

    def finish(self, ok: bool, message: str) -> None:
        self.ok, self.message = ok, message
        self.done.set()


@dataclass(frozen=True)
class Settings:
    """The node's validated configuration: the physics parameters and the node-only parameters."""

    physics: Parameters
    real_time_factor: float
    publish_rate: float
    integration_step: float
    duration: float
    auto_reset: bool
    frame_id: str
    diagnostics_rate: float
    delta_gamma: float
    delta_omega: float
    model: ParachuteModel = field(compare=False, repr=False)

    @property
    def publish_period_ns(self) -> int:
        return int(round(1e9 / self.publish_rate))

    @classmethod
    def from_values(cls, values: dict) -> "Settings":
        """Validate all values (by parameter name) together; raises ParameterError."""
        specs = parameter_specs()
        checked = {}
        for name, value in values.items():
            spec = specs[name]
            if spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            checked[name] = spec.coerce(value)
        physics = Parameters.create({n: v for n, v in checked.items()
                                     if specs[n].group == "physics"})
        model = ParachuteModel(physics)          # loads the coefficient table: refuses bad files
        if not math.isfinite(model.steady_descent_velocity()):
            raise ParameterError("air_density", "no finite steady descent for these parameters")
        return cls(physics=physics, real_time_factor=checked["real_time_factor"],
                   publish_rate=checked["publish_rate"],
                   integration_step=checked["integration_step"], duration=checked["duration"],
                   auto_reset=checked["auto_reset"], frame_id=checked["frame_id"],
                   diagnostics_rate=checked["diagnostics_rate"],
                   delta_gamma=checked["gust.delta_gamma"],
                   delta_omega=checked["gust.delta_omega"], model=model)


class ParachuteSimNode(Node):
    """The parachute simulation node (see the module docstring and README.md)."""

    def __init__(self, **kwargs):
        super().__init__("parachute_sim", **kwargs)
        self._specs = parameter_specs()
        self._values = self._declare_parameters()
        self.settings = Settings.from_values(self._values)
        s = self.settings
        self.sim = Simulator(s.physics, s.integration_step)
        self.sim.model = s.model
        self.sim.state = s.model.initial_state()
        self._t_ns = 0
        self._paused = False
        self._error: str | None = None
        self._ended: str | None = None
        self._rejected = 0
        self._last_rejection = -math.inf
        self._recording_error: str | None = None
        self._requests: queue.SimpleQueue[_Request] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._pending: Settings | None = None
        self._pending_changes: dict = {}
        self._param_lock = threading.Lock()
        self._next_diag_ns = 0
        self._last_row = None

        self._messages = StateMessages(s.frame_id)
        self._pubs = {name: self.create_publisher(
            Float64MultiArray if name == "~/state" else _msg_class(mtype), name, STATE_QOS)
            for name, mtype in STATE_TOPICS.items()}
        self._publish_clock = self._values["publish_clock"]
        if self._publish_clock:
            self._pubs["/clock"] = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self._pubs["/diagnostics"] = self.create_publisher(DiagnosticArray, "/diagnostics",
                                                           STATE_QOS)
        self._pubs["~/events"] = self.create_publisher(DiagnosticStatus, "~/events", EVENTS_QOS)
        self._topic_names = {n: self.resolve_topic_name(n) for n in self._pubs}

        self._recorder: McapRecorder | None = None
        self._channels: dict[str, int] = {}
        if self._values["record"]:
            self._open_recorder(self._values["record_path"])

        group = ReentrantCallbackGroup()
        self.create_service(Trigger, "~/apply_gust", self._srv_apply_gust, callback_group=group)
        self.create_service(Trigger, "~/reset", self._srv_reset, callback_group=group)
        self.create_service(Trigger, "~/step", self._srv_step, callback_group=group)
        self.create_service(SetBool, "~/set_paused", self._srv_set_paused, callback_group=group)
        self.create_subscription(Float64, "~/gust", self._on_gust, 10,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        self._thread = threading.Thread(target=self._run, name="simulation", daemon=True)

    # -- parameters -------------------------------------------------------------------------------

    def _declare_parameters(self) -> dict:
        """Declare every parameter of config/parameters.yaml with a descriptor; returns the values.

        Integer overrides of floating-point parameters (``-p load_mass:=120``) are accepted as
        floats; any other invalid override raises ParameterError naming the parameter.
        """
        overrides = self._parameter_overrides
        values = {}
        for name, spec in self._specs.items():
            if name in overrides:
                value = overrides[name].value
                try:
                    if spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
                        value = float(value)
                    value = spec.coerce(value)
                except ParameterError:
                    raise
                overrides[name] = Parameter(name, value=value)
            desc = ParameterDescriptor(
                name=name, description=f"{spec.description} [{spec.unit}]" if spec.unit
                else spec.description, read_only=spec.read_only,
                additional_constraints=f"allowed: {spec.allowed()}")
            if spec.kind is float:
                desc.type = ParameterType.PARAMETER_DOUBLE
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(spec.min), to_value=float(spec.max), step=0.0)]
            elif spec.kind is bool:
                desc.type = ParameterType.PARAMETER_BOOL
            else:
                desc.type = ParameterType.PARAMETER_STRING
            # dynamic typing: the type is checked by our callback, whose refusal names the
            # parameter and the allowed values (rclpy's own type message names neither)
            desc.dynamic_typing = True
            values[name] = self.declare_parameter(name, spec.default, desc).value
        return values

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a set of changes atomically against the current values (executor thread)."""
        changes = {}
        for p in params:
            spec = self._specs.get(p.name)
            if spec is None:
                return self._refuse_parameters(f"parameter '{p.name}': unknown parameter")
            if spec.read_only:
                return self._refuse_parameters(f"parameter '{p.name}': read-only (set it at start)")
            changes[p.name] = p.value
        with self._param_lock:
            try:
                candidate = Settings.from_values({**self._values, **changes})
            except ParameterError as exc:
                return self._refuse_parameters(str(exc))
            except Exception as exc:            # noqa: BLE001 - a refusal, never a crash
                return self._refuse_parameters(f"parameters {sorted(changes)}: {exc}")
            self._pending = candidate
            self._pending_changes = changes
        return SetParametersResult(successful=True)

    def _refuse_parameters(self, reason: str) -> SetParametersResult:
        self._note_rejection(reason)
        return SetParametersResult(successful=False, reason=reason)

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        with self._param_lock:
            candidate, changes = self._pending, self._pending_changes
            self._pending = None
            self._values.update(candidate_values(candidate, changes))
        self._requests.put(_Request("parameters", (candidate, changes)))

    # -- recording --------------------------------------------------------------------------------

    def _open_recorder(self, record_path: str) -> None:
        if not record_path:
            stamp = datetime.datetime.now().strftime("%Y%m%d_%H%M%S")
            base = f"{self.get_name()}_{stamp}"
            record_path = f"{base}.mcap"
            k = 1
            while os.path.exists(record_path):
                record_path, k = f"{base}_{k}.mcap", k + 1
        self._recorder = McapRecorder(record_path)          # raises RecorderError
        qos = {"~/events": EVENTS_QOS, "/clock": CLOCK_QOS}
        types = {**STATE_TOPICS, "/clock": "rosgraph_msgs/msg/Clock",
                 "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
                 "~/events": "diagnostic_msgs/msg/DiagnosticStatus"}
        for name in self._pubs:
            self._channels[name] = self._recorder.add_topic(
                self._topic_names[name], types[name], _qos_description(qos.get(name, STATE_QOS)))
        self.record_path = os.path.abspath(record_path)
        self.get_logger().info(f"recording to {self.record_path}")

    def _emit(self, name: str, data: bytes, t_ns: int) -> None:
        """Publish serialized ``data`` on topic ``name`` and record the same bytes."""
        self._pubs[name].publish(data)
        rec = self._recorder
        if rec is not None and self._recording_error is None:
            try:
                rec.write(self._channels[name], data, t_ns)
            except RecorderError as exc:
                self._recording_error = str(exc)
                self.get_logger().error(f"recording failed, simulation goes on: {exc}")
                self._event("recording_error", f"recording failed: {exc}", "ERROR")

    def _event(self, kind: str, message: str, level: str = "OK", **values) -> None:
        msg = event_status(self._t_ns, kind, message, level, values)
        self._emit("~/events", serialize_message(msg), self._t_ns)

    # -- services (executor threads): queue a request and wait for the simulation thread ----------

    def _submit(self, kind: str, payload=None) -> _Request:
        req = _Request(kind, payload)
        self._requests.put(req)
        if not req.done.wait(REQUEST_TIMEOUT):
            req.message = "timed out waiting for the simulation thread"
        return req

    def _srv_apply_gust(self, request, response):
        s = self.settings
        req = self._submit("gust", (s.delta_gamma, s.delta_omega))
        response.success, response.message = req.ok, req.message
        return response

    def _srv_reset(self, request, response):
        req = self._submit("reset")
        response.success, response.message = req.ok, req.message
        return response

    def _srv_step(self, request, response):
        req = self._submit("step")
        response.success, response.message = req.ok, req.message
        return response

    def _srv_set_paused(self, request, response):
        req = self._submit("pause", bool(request.data))
        response.success, response.message = req.ok, req.message
        return response

    def _on_gust(self, msg: Float64) -> None:
        req = _Request("gust", (msg.data, 0.0))
        self._requests.put(req)

    # -- the simulation thread -------------------------------------------------------------------

    def start(self) -> None:
        """Start the simulation thread (after the node is fully constructed)."""
        self._event("start", "simulation started", **self._active_parameters())
        self._publish_state()
        self._publish_diagnostics()
        self._thread.start()

    def stop(self) -> None:
        """Stop the simulation thread and finish the recording (idempotent)."""
        already = self._stop.is_set()
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=30)
        if not already and self._ended is None:
            try:
                self._event("end", "run ended: node shut down", reason="shutdown")
                self._publish_diagnostics()
            except Exception:                     # noqa: BLE001 - context may be gone already
                pass
        while True:                               # answer what is still queued
            try:
                self._requests.get_nowait().finish(False, "node shutting down")
            except queue.Empty:
                break
        if self._recorder is not None:
            try:
                self._recorder.close()
            except RecorderError as exc:
                self.get_logger().error(f"recording could not be finished: {exc}")

    @property
    def ended(self) -> str | None:
        """Why the run ended (duration, ground contact), or None while it goes on."""
        return self._ended

    def _run(self) -> None:
        anchor = None                              # (wall time, sim time ns) of the time lock
        last_paused_diag = 0.0
        try:
            while not self._stop.is_set():
                if self._drain_requests():
                    anchor = None
                if self._ended:
                    break
                if self._paused:
                    now = time.monotonic()
                    if now - last_paused_diag >= 1.0:
                        self._publish_diagnostics()
                        last_paused_diag = now
                    time.sleep(0.002)
                    anchor = None
                    continue
                self._tick()
                if self._ended:
                    break
                rtf = self.settings.real_time_factor
                if rtf > 0.0:
                    now = time.monotonic()
                    if anchor is None:
                        anchor = (now, self._t_ns)
                    deadline = anchor[0] + (self._t_ns - anchor[1]) * 1e-9 / rtf
                    delay = deadline - now
                    if delay > 0:
                        time.sleep(delay)
        except Exception as exc:                   # noqa: BLE001 - reported, never a traceback
            if not self._stop.is_set():
                self.get_logger().error(f"simulation thread stopped: {exc!r}")
                self._ended = f"internal error: {exc!r}"

    def _tick(self) -> None:
        """Advance one publish period (or to ground contact) and publish."""
        s = self.settings
        period_ns = s.publish_period_ns
        if s.duration > 0:
            remaining = int(round(s.duration * 1e9)) - self._t_ns
            period_ns = max(0, min(period_ns, remaining))
            if period_ns == 0:
                self._end("duration", f"duration of {s.duration:g} s reached")
                return
        before = (self.sim.t, self.sim.state)
        try:
            self.sim.step(period_ns * 1e-9)
            finite = all(math.isfinite(v) for v in self.sim.state)
            problem = None if finite else "the state became non-finite"
        except (ArithmeticError, ValueError) as exc:
            problem = f"the integration failed ({exc})"
        if problem is not None:
            self.sim.t, self.sim.state = before
            self._fail(f"{problem} after t = {self._t_ns * 1e-9:.6f} s; the simulation is paused "
                       "(reset to recover)")
            return
        if self.sim.ground_contact is not None:
            contact_ns = self._t_ns + int(round((self.sim.t - before[0]) * 1e9))
            self._t_ns = max(contact_ns, self._t_ns + 1)
        else:
            self._t_ns += period_ns
        self._publish_state()
        if self._t_ns >= self._next_diag_ns:
            self._publish_diagnostics()
        if self.sim.ground_contact is not None:
            row = self._last_row
            self._event("ground_contact", "the load reached the ground", "WARN",
                        v=row[1], v_x=row[2], v_y=row[3], y=row[9])
            if s.auto_reset:
                self._do_reset("auto_reset after ground contact")
            else:
                self._end("ground_contact", "ground contact")
        elif s.duration > 0 and self._t_ns >= int(round(s.duration * 1e9)):
            self._end("duration", f"duration of {s.duration:g} s reached")

    def _publish_state(self) -> None:
        row = self.sim.model.output_row(self._t_ns * 1e-9, self.sim.state)
        self._last_row = row
        data = self._messages.fill(self._t_ns, row, self.sim.model.altitude0)
        for name, payload in data.items():
            if name in self._pubs:
                self._emit(name, payload, self._t_ns)

    def _status(self) -> tuple[str, str]:
        if self._error:
            return "ERROR", self._error
        if self._recording_error:
            return "ERROR", f"recording failed (simulation goes on): {self._recording_error}"
        warnings = []
        row = self._last_row
        if row is not None and not self.sim.model.table.in_range(row[12]):
            warnings.append(f"alpha_c = {row[12]:.4f} rad is outside the coefficient table "
                            f"(|alpha_c| <= {self.sim.model.table.alpha_max:.4f} rad)")
        if self.sim.ground_contact is not None:
            warnings.append("ground contact")
        if time.monotonic() - self._last_rejection < 1.0:
            warnings.append(f"a request was refused in the last second ({self._rejected} in all)")
        if warnings:
            return "WARN", "; ".join(warnings)
        return "OK", "paused" if self._paused else "running"

    def _publish_diagnostics(self) -> None:
        level, message = self._status()
        values = dict(zip(OUTPUT_NAMES, self._last_row or ()))
        values.update({"paused": self._paused, "rejected_requests": self._rejected,
                       "altitude": self.sim.altitude})
        values.update(self._active_parameters())
        arr = diagnostic_array(self._t_ns, self.get_fully_qualified_name(), level, message, values)
        self._emit("/diagnostics", serialize_message(arr), self._t_ns)
        self._next_diag_ns = self._t_ns + int(round(1e9 / self.settings.diagnostics_rate))

    def _active_parameters(self) -> dict:
        return {k: (float(v) if isinstance(v, float) else v) for k, v in self._values.items()}

    def _note_rejection(self, reason: str) -> None:
        self._rejected += 1
        self._last_rejection = time.monotonic()
        self.get_logger().warning(f"refused: {reason}")

    def _fail(self, reason: str) -> None:
        self._error = reason
        self._paused = True
        self.get_logger().error(reason)
        self._event("error", reason, "ERROR")
        self._publish_diagnostics()

    def _end(self, kind: str, reason: str) -> None:
        self._event("end", f"run ended: {reason}", "OK", reason=kind)
        self._publish_diagnostics()
        self._ended = kind

    def _do_reset(self, why: str) -> None:
        self.sim.reset(t=self._t_ns * 1e-9)
        self._error = None
        self._event("reset", why, gamma=self.sim.state[3])
        self._publish_state()

    # -- requests, applied at a step boundary ----------------------------------------------------

    def _drain_requests(self) -> bool:
        """Apply every queued request; returns True when the time lock must be re-anchored."""
        reanchor = False
        while True:
            try:
                req = self._requests.get_nowait()
            except queue.Empty:
                return reanchor
            try:
                reanchor |= self._apply(req)
            except Exception as exc:           # noqa: BLE001 - answer, never crash the thread
                req.finish(False, f"request failed: {exc!r}")

    def _apply(self, req: _Request) -> bool:
        t = self._t_ns * 1e-9
        if req.kind == "gust":
            dg, dw = req.payload
            if self._error:
                return self._refuse(req, f"refused: the simulation is in error ({self._error})")
            if not (math.isfinite(dg) and math.isfinite(dw)):
                return self._refuse(req, f"refused: the kick must be finite (delta_gamma = {dg}, "
                                    f"delta_omega = {dw})")
            try:
                self.sim.apply_gust(dg, dw)
            except GammaLimitError as exc:
                return self._refuse(req, f"refused: {exc}")
            gamma = self.sim.state[3]
            self._event("gust", f"gamma kick of {dg:g} rad", delta_gamma=dg, delta_omega=dw,
                        gamma=gamma)
            req.finish(True, f"gust applied at t = {t:.6f} s: delta_gamma = {dg:g} rad, "
                       f"delta_omega = {dw:g} rad/s, new gamma = {gamma:.9f} rad")
            if self._paused:
                self._publish_state()
            return False
        if req.kind == "reset":
            self._do_reset("reset requested")
            req.finish(True, f"reset at t = {t:.6f} s: steady descent deflected by gamma0 = "
                       f"{self.sim.state[3]:g} rad")
            return True
        if req.kind == "pause":
            paused = req.payload
            if not paused and self._error:
                return self._refuse(req, f"refused: cannot resume, the simulation is in error "
                                    f"({self._error}); call ~/reset")
            changed = paused != self._paused
            self._paused = paused
            if changed:
                self._event("pause" if paused else "resume",
                            "paused" if paused else "resumed")
            req.finish(True, f"{'paused' if paused else 'running'} at t = {t:.6f} s")
            return True
        if req.kind == "step":
            if not self._paused:
                return self._refuse(req, "refused: ~/step works while paused (call ~/set_paused)")
            if self._error:
                return self._refuse(req, f"refused: the simulation is in error ({self._error})")
            self._tick()
            req.finish(self._error is None,
                       f"stepped to t = {self._t_ns * 1e-9:.6f} s" if self._error is None
                       else self._error)
            return True
        if req.kind == "parameters":
            settings, changes = req.payload
            old = self.settings
            self.settings = settings
            if settings.physics != old.physics:
                self.sim.set_params(settings.physics)
                self.sim.model = settings.model
            if settings.integration_step != old.integration_step:
                self.sim.integration_step = settings.integration_step
            if settings.frame_id != old.frame_id:
                self._messages.set_frame_id(settings.frame_id)
            self._event("parameter", ", ".join(f"{k} = {v}" for k, v in changes.items()),
                        **{k: v for k, v in changes.items()})
            req.finish(True, "applied")
            return True
        return self._refuse(req, f"unknown request {req.kind!r}")

    def _refuse(self, req: _Request, reason: str) -> bool:
        self._note_rejection(reason)
        req.finish(False, reason)
        return False


def candidate_values(settings: Settings, changes: dict) -> dict:
    """The accepted changes with ints of float parameters converted (as stored)."""
    specs = parameter_specs()
    return {k: (float(v) if specs[k].kind is float else v) for k, v in changes.items()}


def _msg_class(msg_type: str):
    from geometry_msgs.msg import PoseStamped, TwistStamped
    return {"geometry_msgs/msg/PoseStamped": PoseStamped,
            "geometry_msgs/msg/TwistStamped": TwistStamped}[msg_type]


def main(args=None) -> int:
    """Entry point of ``parachute_sim_node``: exit status 0 on SIGINT, SIGTERM and run end."""
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = None
    status = 0
    try:
        try:
            node = ParachuteSimNode()
        except (ParameterError, RecorderError) as exc:
            print(f"parachute_sim_node: error: {exc}", file=sys.stderr)
            return 2
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        node.start()
        while not stop.is_set() and node.ended is None and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
        if node.ended and node.ended.startswith("internal error"):
            status = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
