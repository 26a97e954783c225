"""ROS 2 node ``parachute_sim``: the physics core in real, accelerated or maximum-speed time.

The node translates: parameters in, one :class:`~parachute_sim.physics.simulator.Simulator`, messages out.
A simulation thread owns the simulator; services, the gust topic and parameter changes only queue
requests, which the simulation thread applies at the next step boundary (so the state changes in one
place). Every published message is serialized once and the same bytes go to the publisher and to the
MCAP recorder.

Topics (relative to the node): ``~/load/pose``, ``~/canopy/pose`` (PoseStamped),
``~/load/twist``, ``~/canopy/twist`` (TwistStamped), ``~/state`` (Float64MultiArray, the 16 columns
of the CSV contract), ``~/events`` (DiagnosticStatus, latched), ``/diagnostics``, ``/clock``.
Services: ``~/apply_gust``,
``~/reset``, ``~/step`` (Trigger), ``~/set_paused`` (SetBool). Subscription: ``~/gust`` (Float64).
See README.md for the full contract.

Events: ``~/events`` is diagnostic_msgs/msg/DiagnosticStatus, reliable, transient-local, depth
1000 (a late subscriber with transient-local durability gets the last 1000 events). One message per
event: ``name`` = the kind (``start``, ``gust``, ``parameter``, ``reset``, ``pause``, ``resume``,
``ground_contact``, ``refused``, ``error``, ``recording_error``, ``end``), ``message`` = what
happened, ``level`` OK, WARN (``ground_contact``, ``refused``) or ERROR (``error``,
``recording_error``), ``hardware_id`` = ``parachute_sim``, ``values[0]`` = ``t`` (simulation time
in s, 9 decimals), then details by kind (``gust``: delta_gamma, delta_omega, gamma; ``parameter``:
the changed parameters; ``refused``: request, reason; ``end``: reason; ``start``: every parameter).

Errors: the state is checked after every publish period. A non-finite state, a failed or diverged
integration (speeds beyond 1e4 m/s) or a state outside the model's domain (|gamma| >= pi/2, or the
relative wind from behind the canopy, |alpha_c| > pi/2 beyond the coefficient table) puts the node
in ERROR: the simulation goes back to the last good state and pauses itself, ``/diagnostics`` says
why, every service keeps answering and ``~/reset`` recovers (and resumes). No non-finite value is
ever published.
"""

from __future__ import annotations

import datetime
import functools
import gc
import math
import os
import queue
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from functools import cached_property

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from parachute_sim.physics.model import MAX_OMEGA, MAX_SPEED, OUTPUT_NAMES, ParachuteModel
from parachute_sim.physics.parameters import ParameterError, Parameters, parameter_specs
from parachute_sim.physics.simulator import GammaLimitError, Simulator
from parachute_sim.recording.rosbag2 import McapRecorder, QosDescription, RecorderError
from parachute_sim.ros.messages import (
    STATE_TOPICS,
    TOPIC_QOS,
    TOPIC_TYPES,
    StateMessages,
    diagnostics_message,
    event_message,
    message_class,
    raw_publish,
)
from parachute_sim.ros.middleware import use_fastdds_profile

#: How long a service waits for the simulation thread to apply its request.
REQUEST_TIMEOUT = 10.0
#: How long /diagnostics reports WARN after a refused request (s of wall time).
REJECTION_WARN_S = 1.0
#: Longest wait of the simulation thread between looks at its request queue (s).
MAX_WAIT_S = 0.1
#: How often (wall time, s) the simulation thread checks whether the diagnostics level changed;
#: errors, refusals and ground contact publish diagnostics at once anyway.
LEVEL_CHECK_S = 0.02
#: At real_time_factor 0, ticks run in bursts of at most this many between checks of the loop
#: (requests wake the thread and end a burst at once).
BURST_TICKS = 100
#: Publish periods computed ahead in one call of the compiled integrator (see _Lookahead), and
#: the most RK4 steps one call may take (~3 ms; with many substeps a period, fewer periods), so
#: that a request never waits long for the simulation thread.
LOOKAHEAD_TICKS = 50
LOOKAHEAD_STEPS = 2_000


def qos_profile(qos: QosDescription) -> QoSProfile:
    """The rclpy QoS profile of a topic's QoS description (ros_messages.TOPIC_QOS)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST if qos.history == "keep_last" else HistoryPolicy.KEEP_ALL,
        depth=qos.depth,
        reliability=(ReliabilityPolicy.RELIABLE if qos.reliability == "reliable"
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if qos.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE))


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


class _Lookahead:
    """Publish periods computed ahead by :meth:`Simulator.run_ahead`, taken one per tick.

    They are exactly the periods :meth:`Simulator.step` would take, so they are valid for as long
    as nothing else changes the simulator: ``key`` (the state after the last period taken, the
    model, the period and the integration step) is checked before every tick, and anything that
    changes one of them (a gust, a reset, a parameter) makes the next tick compute afresh.
    """

    __slots__ = ("after", "model", "period_ns", "step", "times", "states", "rows", "index")

    def __init__(self, sim: Simulator, period_ns: int, computed):
        self.after, self.model = sim.state, sim.model
        self.period_ns, self.step = period_ns, sim.integration_step
        self.times, self.states, self.rows = computed
        self.index = 0


def _normalize(spec, value):
    """``value`` converted to ``spec``'s type (ints of float parameters become floats)."""
    if spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    return spec.coerce(value)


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

    @cached_property
    def publish_period_ns(self) -> int:
        return max(1, int(round(1e9 / self.publish_rate)))

    @cached_property
    def duration_ns(self) -> int:
        return int(round(self.duration * 1e9))

    @classmethod
    def from_values(cls, values: dict) -> Settings:
        """Validate all values (by parameter name) together; raises ParameterError."""
        specs = parameter_specs()
        checked = {name: _normalize(specs[name], value) for name, value in values.items()}
        if not checked["frame_id"].strip():
            raise ParameterError("frame_id", "must not be empty; expected a frame name such as "
                                 "'world' or 'map'")
        physics = Parameters.create({n: v for n, v in checked.items()
                                     if specs[n].group == "physics"})
        try:
            model = ParachuteModel(physics)      # loads the coefficient table: refuses bad files
        except ParameterError as exc:
            if exc.name == "coefficients_file":
                raise ParameterError("coefficients_file", f"{str(exc).split(': ', 1)[1]}; expected "
                                     "a readable table (config/coefficients/README.md) or '' for "
                                     "the shipped one") from None
            raise
        except (OSError, ValueError) as exc:
            raise ParameterError("coefficients_file", f"cannot use the table: {exc}; expected a "
                                 "readable table (config/coefficients/README.md) or '' for the "
                                 "shipped one") from None
        try:
            v0 = model.steady_descent_velocity()
        except (ArithmeticError, ValueError):
            v0 = math.nan
        if not math.isfinite(v0):
            raise ParameterError("air_density", "no finite steady descent for these parameters")
        return cls(physics=physics, real_time_factor=checked["real_time_factor"],
                   publish_rate=checked["publish_rate"],
                   integration_step=checked["integration_step"], duration=checked["duration"],
                   auto_reset=checked["auto_reset"], frame_id=checked["frame_id"],
                   diagnostics_rate=checked["diagnostics_rate"],
                   delta_gamma=checked["gust.delta_gamma"],
                   delta_omega=checked["gust.delta_omega"], model=model)


class _Refused(Exception):
    """A parameter request that is refused; the message is the reason."""


def _guarded(method):
    """Service/subscription callback wrapper: an unexpected exception is logged and answered."""
    @functools.wraps(method)
    def wrapper(self, *args):
        try:
            return method(self, *args)
        except Exception as exc:                # noqa: BLE001 - reported, never a traceback
            self.get_logger().error(f"{method.__name__} failed: {exc!r}")
            if len(args) == 2:                  # (request, response) of a service
                response = args[1]
                response.success, response.message = False, f"internal error: {exc!r}"
                return response
            return None
    return wrapper


class ParachuteSimNode(Node):
    """The parachute simulation node (see the module docstring and README.md)."""

    def __init__(self, **kwargs):
        super().__init__("parachute_sim", **kwargs)
        self._specs = parameter_specs()
        self._param_lock = threading.RLock()
        self._pending: tuple | None = None
        self._values = self._declare_parameters()
        self.settings = Settings.from_values(self._values)
        s = self.settings
        self.sim = Simulator(s.physics, s.integration_step)
        self.sim.model = s.model
        self.sim.state = s.model.initial_state()
        self._t_ns = 0
        self._paused = False
        self._paused_by_error = False
        self._error: str | None = None
        self._ended: str | None = None
        self._rejected = 0
        self._count_lock = threading.Lock()
        self._last_rejection = -math.inf
        self._recording_error: str | None = None
        self._requests: queue.SimpleQueue[_Request] = queue.SimpleQueue()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._next_diag_ns = 0
        self._diag_key = None
        self._last_row = None
        self._ahead: _Lookahead | None = None
        self.record_path: str | None = None

        self._messages = StateMessages(s.frame_id)
        self._publish_clock = self._values["publish_clock"]
        self._pubs = {name: self.create_publisher(message_class(mtype), name,
                                                  qos_profile(TOPIC_QOS[name]))
                      for name, mtype in TOPIC_TYPES.items()
                      if name != "/clock" or self._publish_clock}
        self._topic_names = {n: self.resolve_topic_name(n) for n in self._pubs}

        self._recorder: McapRecorder | None = None
        self._channels: dict[str, int] = {}
        if self._values["record"]:
            self._open_recorder(self._values["record_path"])
        # per state message, in the order StateMessages.fill returns them: (publish, channel)
        self._state_routes = [
            (raw_publish(self._pubs[name]) if name in self._pubs else None,
             self._channels.get(name)) for name in (*STATE_TOPICS, "/clock")]

        group = ReentrantCallbackGroup()
        self.create_service(Trigger, "~/apply_gust", self._srv_apply_gust, callback_group=group)
        self.create_service(Trigger, "~/reset", self._srv_reset, callback_group=group)
        self.create_service(Trigger, "~/step", self._srv_step, callback_group=group)
        self.create_service(SetBool, "~/set_paused", self._srv_set_paused, callback_group=group)
        self.create_subscription(Float64, "~/gust", self._on_gust, 10,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self._guard_parameter_services()

        self._thread = threading.Thread(target=self._run_guarded, name="simulation", daemon=True)
        self.sim.model.compiled                    # compile the integrator before the clock runs
        self._diag_params = (None, {})
        self._wall_start = time.monotonic()

    # -- parameters -------------------------------------------------------------------------------

    def _declare_parameters(self) -> dict:
        """Declare every parameter of config/parameters.yaml with a descriptor; returns the values.

        Integer overrides of floating-point parameters (``-p load_mass:=120``) are accepted as
        floats; any other invalid override raises ParameterError naming the parameter. Overrides of
        parameters the node does not have are ignored with a warning.
        """
        overrides = self._parameter_overrides
        values = {}
        for name, spec in self._specs.items():
            if name in overrides:
                overrides[name] = Parameter(name, value=_normalize(spec, overrides[name].value))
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
            # dynamic typing: the type is checked by set_parameters_atomically below, whose refusal
            # names the parameter and the allowed values (rclpy's own type message does not)
            desc.dynamic_typing = True
            values[name] = self.declare_parameter(name, spec.default, desc).value
        for name in overrides:
            if not self.has_parameter(name):
                self.get_logger().warning(f"ignoring parameter '{name}': parachute_sim has no "
                                          "such parameter")
        return values

    def _check_parameters(self, params) -> tuple[list[Parameter], Settings | None, dict]:
        """Validate a list of changes together; returns (normalized list, candidate, our changes).

        Raises _Refused with a reason naming the parameter and what is allowed.
        """
        changes, out = {}, []
        for p in params:
            spec = self._specs.get(p.name)
            if spec is None:
                if self.has_parameter(p.name):          # rclpy's own (use_sim_time, ...)
                    out.append(p)
                    continue
                known = ", ".join(self._specs)
                raise _Refused(f"parameter '{p.name}': unknown parameter; known parameters: "
                               f"{known}")
            if spec.read_only:
                raise _Refused(f"parameter '{p.name}': read-only, cannot change while running; set "
                               f"it at start (--ros-args -p {p.name}:=VALUE), {spec.allowed()}")
            if p.type_ == Parameter.Type.NOT_SET:
                raise _Refused(f"parameter '{p.name}': cannot be undeclared; expected "
                               f"{spec.allowed()}")
            try:
                value = _normalize(spec, p.value)
            except ParameterError as exc:
                raise _Refused(str(exc)) from None
            changes[p.name] = value
            out.append(Parameter(p.name, value=value))
        if not changes:
            return out, None, {}
        try:
            candidate = Settings.from_values({**self._values, **changes})
        except ParameterError as exc:
            raise _Refused(str(exc)) from None
        except Exception as exc:                         # noqa: BLE001 - a refusal, never a crash
            raise _Refused(f"parameters {', '.join(sorted(changes))}: {exc}") from None
        return out, candidate, changes

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """All of ``parameter_list`` or nothing; our validation runs before rclpy's descriptors.

        The standard parameter services call this for every request (``set_parameters`` once per
        parameter), so every refusal is counted, logged and recorded as a ``refused`` event.
        """
        with self._param_lock:
            try:
                params, candidate, changes = self._check_parameters(parameter_list)
            except _Refused as exc:
                return self._refuse_parameters(str(exc))
            self._pending = (candidate, changes)
            try:
                result = super().set_parameters_atomically(params)
            finally:
                self._pending = None
            if not result.successful:
                self._note_rejection(result.reason, "parameters")
            return result

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        """Each parameter on its own (rclpy's semantics), validated as above."""
        return [self.set_parameters_atomically([p]) for p in parameter_list]

    def _guard_parameter_services(self) -> None:
        """Answer malformed requests to the standard parameter services (rclpy raises on a
        ParameterValue of unknown type and leaves the caller without an answer)."""
        for srv in self.services:
            name = srv.srv_name.rsplit("/", 1)[-1]
            if name == "set_parameters":
                srv.callback = self._srv_set_parameters
            elif name == "set_parameters_atomically":
                srv.callback = self._srv_set_parameters_atomically

    def _from_msg(self, msg) -> Parameter:
        try:
            return Parameter.from_parameter_msg(msg)
        except Exception as exc:                # noqa: BLE001 - a refusal, never a crash
            spec = self._specs.get(msg.name)
            allowed = f"expected {spec.allowed()}" if spec else "unknown parameter"
            raise _Refused(f"parameter '{msg.name}': malformed value ({exc}); {allowed}") from None

    def _srv_set_parameters(self, request, response):
        for msg in request.parameters:
            try:
                result = self.set_parameters_atomically([self._from_msg(msg)])
            except _Refused as exc:
                result = self._refuse_parameters(str(exc))
            except Exception as exc:            # noqa: BLE001
                result = self._refuse_parameters(f"parameter '{msg.name}': {exc}")
            response.results.append(result)
        return response

    def _srv_set_parameters_atomically(self, request, response):
        try:
            response.result = self.set_parameters_atomically(
                [self._from_msg(m) for m in request.parameters])
        except _Refused as exc:
            response.result = self._refuse_parameters(str(exc))
        except Exception as exc:                # noqa: BLE001
            names = ", ".join(f"'{m.name}'" for m in request.parameters)
            response.result = self._refuse_parameters(f"parameters {names}: {exc}")
        return response

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Second line of defence (rclpy callback): the changes must have been validated above."""
        with self._param_lock:
            if self._pending is None:
                try:
                    _, candidate, changes = self._check_parameters(params)
                except _Refused as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
                self._pending = (candidate, changes)
        return SetParametersResult(successful=True)

    def _refuse_parameters(self, reason: str) -> SetParametersResult:
        self._note_rejection(reason, "parameters")
        return SetParametersResult(successful=False, reason=reason)

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        with self._param_lock:
            pending, self._pending = self._pending, None
        if pending is None or pending[1] == {}:
            return
        candidate, changes = pending
        self._values.update(changes)
        self._put(_Request("parameters", (candidate, changes)))

    # -- recording --------------------------------------------------------------------------------

    def _open_recorder(self, record_path: str) -> None:
        if not record_path:
            stamp = datetime.datetime.now().strftime("%Y%m%d_%H%M%S")
            base = f"{self.get_name()}_{stamp}"
            record_path = f"{base}.mcap"
            k = 1
            while os.path.exists(record_path):
                record_path, k = f"{base}_{k}.mcap", k + 1
        try:
            self._recorder = McapRecorder(record_path)
            for name in self._pubs:
                self._channels[name] = self._recorder.add_topic(
                    self._topic_names[name], TOPIC_TYPES[name], TOPIC_QOS[name])
        except (RecorderError, OSError) as exc:
            raise ParameterError("record_path", f"{exc}; expected a writable file path (or "
                                 "record:=false)") from None
        self.record_path = os.path.abspath(record_path)
        self.get_logger().info(f"recording to {self.record_path}")

    def _emit(self, name: str, data: bytes, t_ns: int) -> None:
        """Publish serialized ``data`` on topic ``name`` and record the same bytes."""
        self._pubs[name].publish(data)
        self._record([(self._channels.get(name), data, t_ns)])

    def _recording_failed(self, exc: Exception) -> None:
        self._recording_error = str(exc)
        self.get_logger().error(f"recording failed, the simulation goes on without it: {exc}")
        self._event("recording_error", f"recording failed: {exc}", "ERROR")

    def _event(self, kind: str, message: str, level: str = "OK", **values) -> None:
        self._emit("~/events", event_message(self._t_ns, kind, message, level, values), self._t_ns)

    # -- services (executor threads): queue a request and wait for the simulation thread ----------

    def _put(self, req: _Request) -> None:
        self._requests.put(req)
        self._wake.set()

    def _submit(self, kind: str, payload=None) -> _Request:
        req = _Request(kind, payload)
        if self._stop.is_set() or self._ended or not self._thread.is_alive():
            req.finish(False, f"refused: the run has ended ({self._ended or 'shutting down'})")
            return req
        self._put(req)
        if not req.done.wait(REQUEST_TIMEOUT):
            req.message = "timed out waiting for the simulation thread"
        return req

    def _answer(self, kind: str, payload, response):
        req = self._submit(kind, payload)
        response.success, response.message = req.ok, req.message
        return response

    @_guarded
    def _srv_apply_gust(self, request, response):
        return self._answer("gust", None, response)

    @_guarded
    def _srv_reset(self, request, response):
        return self._answer("reset", None, response)

    @_guarded
    def _srv_step(self, request, response):
        return self._answer("step", None, response)

    @_guarded
    def _srv_set_paused(self, request, response):
        return self._answer("pause", bool(request.data), response)

    @_guarded
    def _on_gust(self, msg: Float64) -> None:
        self._put(_Request("gust", (float(msg.data), 0.0, "~/gust")))

    # -- the simulation thread -------------------------------------------------------------------

    def start(self) -> None:
        """Start the simulation thread (after the node is fully constructed)."""
        self._event("start", "simulation started", **self._active_parameters())
        self._publish_state()
        self._publish_diagnostics()
        self._wall_start = time.monotonic()
        self._thread.start()

    def stop(self) -> bool:
        """Stop the simulation thread and finish the recording (idempotent). Returns False, and
        leaves the recording and the publishers alone, when the thread did not stop within 30 s
        (the recording then stays readable up to its last chunk)."""
        already = self._stop.is_set()
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=30)
        if self._thread.is_alive():
            self.get_logger().error("the simulation thread did not stop within 30 s; the recording "
                                    "is left as it is (readable up to its last chunk)")
            return False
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
        if self._recorder is not None and not already:
            try:
                self._recorder.close()
            except Exception as exc:              # noqa: BLE001 - reported, never a traceback
                self.get_logger().error(f"recording could not be finished: {exc}")
        return True

    @property
    def ended(self) -> str | None:
        """Why the run ended (duration, ground contact), or None while it goes on."""
        return self._ended

    def _run_guarded(self) -> None:
        """The simulation thread: whatever happens, the run ends instead of hanging the node."""
        try:
            gc.freeze()     # start-up objects out of the collector's way: shorter pauses per tick
            gc.set_threshold(50_000, 20, 20)   # the ticks make few cycles: collect rarely
            self._run()
        except BaseException as exc:               # noqa: BLE001 - reported, never a traceback
            self._ended = f"internal error: {exc!r}"
            try:
                self.get_logger().error(f"simulation thread stopped: {exc!r}")
            except Exception:                      # noqa: BLE001
                pass

    def _run(self) -> None:
        anchor = None                              # (wall time, sim time ns) of the time lock
        next_paused_diag = 0.0
        next_level_check = 0.0
        while not self._stop.is_set():
            try:
                if self._wake.is_set():
                    self._wake.clear()
                if self._drain_requests():
                    anchor = None
                if self._ended:
                    break
                now = time.monotonic()
                if now >= next_level_check:        # a level change (e.g. a WARN that expires)
                    self._diagnostics_on_change()
                    next_level_check = now + LEVEL_CHECK_S
                if self._paused:
                    anchor = None
                    if now >= next_paused_diag:
                        self._publish_diagnostics()
                        next_paused_diag = now + 1.0
                    self._wake.wait(min(MAX_WAIT_S, max(0.0, next_paused_diag - now)))
                    continue
                rtf = self.settings.real_time_factor
                if rtf == 0.0:                     # as fast as possible: a burst of ticks, until
                    wake, stop, tick = self._wake, self._stop, self._tick     # a request or
                    for _ in range(BURST_TICKS):                              # an end arrives
                        tick()
                        if wake.is_set() or stop.is_set() or self._ended or self._paused:
                            break
                    continue
                if rtf > 0.0:
                    if anchor is None:
                        anchor = (now, self._t_ns)
                    next_ns = self._t_ns + self.settings.publish_period_ns
                    deadline = anchor[0] + (next_ns - anchor[1]) * 1e-9 / rtf
                    if deadline > now:             # a late tick runs at once: it catches up
                        self._wake.wait(min(MAX_WAIT_S, deadline - now))
                        continue
                self._tick()
            except Exception as exc:               # noqa: BLE001 - reported, never a traceback
                if self._stop.is_set():
                    break
                try:
                    self._fail(f"internal error in the simulation thread: {exc!r}; the simulation "
                               "is paused (reset to recover)")
                except Exception:                  # noqa: BLE001
                    self._paused, self._error = True, f"internal error: {exc!r}"
                    time.sleep(MAX_WAIT_S)

    def _tick(self) -> None:
        """Advance one publish period (or to ground contact) and publish."""
        s = self.settings
        period_ns = s.publish_period_ns
        if s.duration > 0:
            remaining = s.duration_ns - self._t_ns
            period_ns = max(0, min(period_ns, remaining))
            if period_ns == 0:
                self._end("duration", f"duration of {s.duration:g} s reached")
                return
        row = self._from_lookahead(period_ns)
        if row is not None:                    # the usual case: a period computed ahead
            self._t_ns += period_ns
            row[0] = self._t_ns * 1e-9
        else:                                  # the period taken (and checked) here
            before = (self.sim.t, self.sim.state, self.sim.ground_contact)
            try:
                self.sim.step(period_ns * 1e-9)
                problem = self.sim.model.domain_problem(self.sim.state)
            except Exception as exc:           # noqa: BLE001 - e.g. a NaN in the table lookup
                problem = f"the integration failed ({exc!r})"
            if problem is not None:
                self.sim.t, self.sim.state, self.sim.ground_contact = before
                self._fail(f"{problem} in the step after t = {self._t_ns * 1e-9:.6f} s; the "
                           "simulation is paused at the last good state (reset to recover)")
                return
            if self.sim.ground_contact is not None:
                contact_ns = self._t_ns + int(round((self.sim.t - before[0]) * 1e9))
                self._t_ns = max(contact_ns, self._t_ns + 1)
            else:
                self._t_ns += period_ns
        self._publish_state(row)
        if self._t_ns >= self._next_diag_ns:
            self._publish_diagnostics()
        if self.sim.ground_contact is not None:
            row = self._last_row
            self._event("ground_contact", "the load reached the ground", "WARN",
                        v=row[1], v_x=row[2], v_y=row[3], y=row[9])
            self._publish_diagnostics()           # WARN: ground contact
            if s.auto_reset:
                self._do_reset("auto_reset after ground contact")
            else:
                self._end("ground_contact", "ground contact")
        elif s.duration > 0 and self._t_ns >= s.duration_ns:
            self._end("duration", f"duration of {s.duration:g} s reached")

    def _from_lookahead(self, period_ns: int) -> list | None:
        """Advance the simulator by the next period computed ahead and return its output row
        (time not set), computing periods ahead first when there are none valid; None when the
        period must be taken by Simulator.step (no compiled integrator, ground contact or the
        edge of the limits next, or a period shortened by the end of the run)."""
        sim, ahead = self.sim, self._ahead
        if (ahead is None or ahead.index >= len(ahead.rows) or ahead.after is not sim.state
                or ahead.model is not sim.model or ahead.period_ns != period_ns
                or ahead.step != sim.integration_step):
            if period_ns != self.settings.publish_period_ns:
                return None
            computed = sim.run_ahead(period_ns * 1e-9, LOOKAHEAD_TICKS, MAX_SPEED, MAX_OMEGA,
                                     LOOKAHEAD_STEPS)
            if not computed or not computed[0]:
                self._ahead = None
                return None
            ahead = self._ahead = _Lookahead(sim, period_ns, computed)
        i = ahead.index
        ahead.index = i + 1
        sim.t = ahead.times[i]
        sim.state = ahead.after = tuple(ahead.states[i])
        return ahead.rows[i]

    def _publish_state(self, row=None) -> None:
        """Publish (and record) the state topics and /clock for the current state; ``row`` is its
        output row when already computed (finite)."""
        if row is None:
            row = self.sim.model.output_row(self._t_ns * 1e-9, self.sim.state)
            total = sum(row)
            if total - total != 0.0:                    # never publish a non-finite value
                raise ArithmeticError(f"non-finite output at t = {self._t_ns * 1e-9:.6f} s")
        self._last_row = row
        t_ns = self._t_ns
        batch = []
        for (publish, channel), (_, payload) in zip(
                self._state_routes, self._messages.fill(t_ns, row, self.sim.model)):
            if publish is not None:
                publish(payload)
                batch.append((channel, payload, t_ns))
        self._record(batch)

    def _record(self, batch) -> None:
        """Record the (channel, bytes, t_ns) of messages just published, in one call."""
        rec = self._recorder
        if rec is None or self._recording_error is not None:
            return
        try:
            rec.write_many(batch)
        except Exception as exc:                # noqa: BLE001 - storage fault: report, go on
            self._recording_failed(exc)

    def _level_key(self) -> tuple:
        """What decides the level of /diagnostics (cheap; published again when it changes)."""
        row = self._last_row
        return (bool(self._error), bool(self._recording_error),
                time.monotonic() - self._last_rejection < REJECTION_WARN_S,
                self.sim.ground_contact is not None,
                row is not None and not self.sim.model.table.in_range(row[12]), self._paused)

    def _diagnostics_on_change(self) -> None:
        if self._level_key() != self._diag_key:
            self._publish_diagnostics()

    def _status(self) -> tuple[str, str]:
        if self._error:
            return "ERROR", self._error
        if self._recording_error:
            return "ERROR", f"recording failed (the simulation goes on): {self._recording_error}"
        warnings = []
        row = self._last_row
        if row is not None and not self.sim.model.table.in_range(row[12]):
            warnings.append(f"alpha_c = {row[12]:.4f} rad is outside the coefficient table "
                            f"(|alpha_c| <= {self.sim.model.table.alpha_max:.4f} rad; its end "
                            "values are held)")
        if self.sim.ground_contact is not None:
            warnings.append("ground contact")
        if time.monotonic() - self._last_rejection < REJECTION_WARN_S:
            warnings.append(f"a request was refused in the last second ({self._rejected} in all)")
        if warnings:
            return "WARN", "; ".join(warnings)
        return "OK", "paused" if self._paused else "running"

    def _publish_diagnostics(self) -> None:
        self._diag_key = self._level_key()
        level, message = self._status()
        values = dict(zip(OUTPUT_NAMES, self._last_row or ()))
        values.update({"paused": self._paused, "rejected_requests": self._rejected,
                       "altitude": self.sim.altitude})
        values.update(self._parameter_values())
        self._emit("/diagnostics", diagnostics_message(
            self._t_ns, self.get_fully_qualified_name(), level, message, values), self._t_ns)
        self._next_diag_ns = self._t_ns + int(round(1e9 / self.settings.diagnostics_rate))

    def _parameter_values(self) -> dict:
        """The active parameters (and record_path) for /diagnostics, built again only when the
        settings change (every accepted change replaces them)."""
        if self._diag_params[0] is not self.settings:
            values = self._active_parameters()
            if self.record_path:
                values["record_path"] = self.record_path
            self._diag_params = (self.settings, values)
        return self._diag_params[1]

    def _active_parameters(self) -> dict:
        return {k: (float(v) if isinstance(v, float) else v) for k, v in self._values.items()}

    def _note_rejection(self, reason: str, request: str) -> None:
        """Count and log a refusal (any thread); the simulation thread records the event."""
        with self._count_lock:
            self._rejected += 1
            self._last_rejection = time.monotonic()
        self.get_logger().warning(f"refused {request}: {reason}")
        self._put(_Request("refused", (request, reason)))

    def _fail(self, reason: str) -> None:
        if not self._paused:
            self._paused_by_error = True
        self._error = reason
        self._paused = True
        self.get_logger().error(reason)
        self._event("error", reason, "ERROR")
        self._publish_diagnostics()

    def _end(self, kind: str, reason: str) -> None:
        wall = time.monotonic() - self._wall_start
        sim_s = self._t_ns * 1e-9
        self.get_logger().info(f"run ended ({reason}): {sim_s:.3f} s of simulation in {wall:.3f} s "
                               f"of wall time ({sim_s / wall if wall > 0 else math.inf:.1f}x real time)")
        self._event("end", f"run ended: {reason}", "OK", reason=kind)
        self._publish_diagnostics()
        self._ended = kind

    def _do_reset(self, why: str) -> None:
        self.sim.reset(t=self._t_ns * 1e-9)
        was_error = self._error
        self._error = None
        if was_error and self._paused_by_error:
            self._paused = False
        self._paused_by_error = False
        self._event("reset", why + (" (error cleared)" if was_error else ""),
                    gamma=self.sim.state[3])
        self._publish_state()
        self._publish_diagnostics()

    # -- requests, applied at a step boundary ----------------------------------------------------

    def _drain_requests(self) -> bool:
        """Apply every queued request; returns True when the time lock must be re-anchored."""
        if self._requests.empty():
            return False
        reanchor = False
        while True:
            try:
                req = self._requests.get_nowait()
            except queue.Empty:
                return reanchor
            try:
                reanchor |= self._apply(req)
            except Exception as exc:           # noqa: BLE001 - answer, never crash the thread
                self.get_logger().error(f"request {req.kind} failed: {exc!r}")
                req.finish(False, f"request failed: {exc!r}")

    def _apply(self, req: _Request) -> bool:
        t = self._t_ns * 1e-9
        if req.kind == "refused":
            request, reason = req.payload
            self._event("refused", reason, "WARN", request=request, reason=reason)
            return False
        if req.kind == "gust":
            if req.payload is None:
                s = self.settings
                dg, dw, source = s.delta_gamma, s.delta_omega, "~/apply_gust"
            else:
                dg, dw, source = req.payload
            if self._error:
                return self._refuse(req, source, f"refused: the simulation is in error "
                                    f"({self._error}); call ~/reset")
            if not (math.isfinite(dg) and math.isfinite(dw)):
                return self._refuse(req, source, f"refused: delta_gamma = {dg} and delta_omega = "
                                    f"{dw}: the kick must be finite, with |gamma + delta_gamma| "
                                    "< pi/2")
            try:
                self.sim.apply_gust(dg, dw)
            except GammaLimitError as exc:
                return self._refuse(req, source, f"refused: delta_gamma: {exc}")
            gamma = self.sim.state[3]
            self._event("gust", f"gamma kick of {dg:g} rad ({source})", delta_gamma=dg,
                        delta_omega=dw, gamma=gamma)
            # the kicked state goes out at once, stamped with the same time (as reset and pause
            # do), so the kick is on ~/state within the delivery latency, not a publish period
            self._publish_state()
            req.finish(True, f"gust applied at t = {t:.6f} s: delta_gamma = {dg:g} rad, "
                       f"delta_omega = {dw:g} rad/s, new gamma = {gamma:.9f} rad")
            return False
        if req.kind == "reset":
            self._do_reset("reset requested")
            req.finish(True, f"reset at t = {t:.6f} s: steady descent deflected by gamma0 = "
                       f"{self.sim.state[3]:g} rad" + (" (paused)" if self._paused else ""))
            return True
        if req.kind == "pause":
            paused = req.payload
            if not paused and self._error:
                return self._refuse(req, "~/set_paused", f"refused: cannot resume, the simulation "
                                    f"is in error ({self._error}); call ~/reset")
            changed = paused != self._paused
            self._paused = paused
            if changed:
                self._paused_by_error = False
                self._event("pause" if paused else "resume", "paused" if paused else "resumed")
            if paused:
                self._publish_state()             # the state it is paused at, for late comers
            req.finish(True, f"{'paused' if paused else 'running'} at t = {t:.6f} s")
            return changed
        if req.kind == "step":
            if self._error:
                return self._refuse(req, "~/step", f"refused: the simulation is in error "
                                    f"({self._error}); call ~/reset")
            if not self._paused:
                return self._refuse(req, "~/step", "refused: ~/step works while paused (call "
                                    "~/set_paused with data: true first)")
            if self._ended is None:
                self._tick()
            ok = self._error is None
            req.finish(ok, f"stepped to t = {self._t_ns * 1e-9:.6f} s" if ok else self._error)
            return True
        if req.kind == "parameters":
            settings, changes = req.payload
            old = self.settings
            self.settings = settings
            if settings.physics != old.physics:
                self.sim.params = settings.physics
                self.sim.model = settings.model
            if settings.integration_step != old.integration_step:
                self.sim.integration_step = settings.integration_step
            if settings.frame_id != old.frame_id:
                self._messages.set_frame_id(settings.frame_id)
            if settings.diagnostics_rate != old.diagnostics_rate:
                self._next_diag_ns = self._t_ns
            self._event("parameter", ", ".join(f"{k} = {v}" for k, v in changes.items()),
                        **dict(changes))
            req.finish(True, "applied")
            return settings.real_time_factor != old.real_time_factor
        return self._refuse(req, req.kind, f"unknown request {req.kind!r}")

    def _refuse(self, req: _Request, source: str, reason: str) -> bool:
        self._note_rejection(reason, source)
        req.finish(False, reason)
        return False


def main(args=None) -> int:
    """Entry point of ``parachute_sim_node``: exit status 0 on SIGINT, SIGTERM and run end,
    2 (one line on stderr) for a bad start parameter or an unwritable record_path."""
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    use_fastdds_profile()                         # before rclpy.init creates the participant
    node = None
    status = 0
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        try:
            node = ParachuteSimNode()
        except (ParameterError, RecorderError) as exc:
            print(f"parachute_sim_node: error: {exc}", file=sys.stderr)
            return 2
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
