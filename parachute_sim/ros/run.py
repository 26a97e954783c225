"""The run core of the node, without ROS: one flight, its requests and its run state.

:class:`SimulationRun` flies a :class:`~parachute_sim.physics.engine.FlightEngine` one publish period
a :meth:`~SimulationRun.tick`, applies the queued requests (:class:`~parachute_sim.ros.requests.Request`)
at period boundaries through the engine's dispatcher, and sends what happened through
:class:`~parachute_sim.ros.output.RunOutput`. A failed period (a non-finite state, a state outside
the model's domain) puts the run in ERROR: paused at the last good state; a reset recovers.
"""

from __future__ import annotations

import math
import time

from parachute_sim.physics import registry
from parachute_sim.physics.drop import DROP_EVENT_KINDS
from parachute_sim.physics.drop import event_text as drop_event_text
from parachute_sim.physics.engine import FlightEngine, Occurrence
from parachute_sim.physics.scenario import ScenarioEvent
from parachute_sim.physics.stepper import GammaLimitError
from parachute_sim.ros.messages import wind_input_text
from parachute_sim.ros.output import REJECTION_WARN_S, RunOutput  # noqa: F401 (re-exported)
from parachute_sim.ros.requests import Request, RequestQueue
from parachute_sim.ros.settings import Settings

__all__ = ["Request", "SimulationRun", "REJECTION_WARN_S"]


class SimulationRun(RequestQueue):
    """One run of the simulation (see the module docstring).

    ``values`` are the active parameter values by name (reported in the diagnostics and the
    ``start`` event), ``outlet(batch)`` takes a list of (topic, bytes, stamp_ns), ``name`` is the
    diagnostics status name, ``wall_clock`` the monotonic wall time in s, ``scenario`` the
    :class:`~parachute_sim.physics.scenario.Scenario` to play (or None), ``on_parameters`` called
    with the values a scenario ``set`` changed (by name) once they are in force, ``frame_prefix``
    what goes before the transforms' child frames (the node's namespace and '/', or '').
    """

    def __init__(self, settings: Settings, values: dict, outlet, name: str = "parachute_sim",
                 logger=None, wall_clock=time.monotonic, record_path: str | None = None,
                 scenario=None, on_parameters=None, frame_prefix: str = ""):
        super().__init__(logger, wall_clock)
        self.settings = settings
        self.record_path = record_path
        self.engine = FlightEngine(values, scenario.events if scenario is not None else (),
                                   on_event=self._occurred, resolve=Settings.from_values,
                                   setup=settings)
        self.model_kind = registry.kind(settings.physics.model)
        self.output = RunOutput(self, outlet, name, frame_prefix)
        self.paused = False
        self.paused_by_error = False
        self.error: str | None = None
        self.ended: str | None = None
        self.recording_error: str | None = None
        self.on_parameters = on_parameters
        self.reanchor = False          # a scenario event asks the pacing to re-anchor its time lock
        self.wall_start = self.clock()

    @property
    def values(self) -> dict:
        """The active parameter values by name."""
        return self.engine.values

    @property
    def t_ns(self) -> int:
        """The simulation time of the state, ns (the stamp of what is sent)."""
        return self.engine.t_ns

    @property
    def sim(self):
        """The engine's stepper, for inspection (its state, time and model)."""
        return self.engine._sim

    def active_parameters(self) -> dict:
        """The active parameter values by name."""
        return {k: (float(v) if isinstance(v, float) else v) for k, v in self.values.items()}

    def publish_diagnostics(self) -> None:
        self.output.diagnostics()

    def diagnostics_on_change(self) -> None:
        self.output.diagnostics_on_change()

    # -- the simulation thread -------------------------------------------------------------------

    def start(self) -> None:
        """The ``start`` event, the initial state and diagnostics."""
        self.output.event("start", "simulation started", **self.active_parameters())
        self.output.state()
        self.output.diagnostics()
        self.wall_start = self.clock()

    def apply_requests(self) -> bool:
        """Apply every queued request; returns True when the time lock must be re-anchored."""
        reanchor = False
        for req in self.drain():
            try:
                reanchor |= _HANDLERS.get(req.kind, _unknown)(self, req)
            except Exception as exc:           # noqa: BLE001 - answer, never crash the thread
                self.log.error(f"request {req.kind} failed: {exc!r}")
                req.finish(False, f"request failed: {exc!r}")
        return reanchor

    def tick(self) -> None:
        """Fly one publish period (or to ground contact, or to the end of the duration) and send."""
        engine = self.engine
        row = engine.advance()
        if row is None and engine.failure is not None:
            self.fail(f"{engine.failure}; the simulation is paused at the last good state "
                      "(reset to recover)")
            return
        if row is not None:
            self.output.state(row)
            if self.t_ns >= self.output.next_diag_ns:
                self.output.diagnostics()
        if engine.contact:
            row = self.output.last_row
            self.output.event("ground_contact", "the load reached the ground", "WARN",
                              **{n: engine.value(row, n) for n in self.model_kind.contact_values})
            self.output.diagnostics()           # WARN: ground contact
        if engine.ended == "duration":
            self.end("duration", f"duration of {self.settings.duration:g} s reached")
        elif engine.ended == "ground_contact":
            self.end("ground_contact", "ground contact")

    def _occurred(self, occ: Occurrence) -> None:
        """Send what an event did (the engine calls this right after it)."""
        e, v, out = occ.event, occ.event.values, self.output
        if not occ.applied:
            self.note_refusal(_refusal(occ), occ.source)
            return
        if e.kind == "kick":
            extra = {"azimuth": v.get("azimuth", 0.0)} if self.model_kind.kick_azimuth else {}
            out.event("kick", f"gamma kick of {v['delta_gamma']:g} rad ({occ.source})",
                      delta_gamma=v["delta_gamma"], delta_omega=v["delta_omega"],
                      gamma=occ.values["gamma"], **extra)
            out.state()       # the kicked state at once, with the same stamp
        elif e.kind == "wind_gust":
            out.event("wind_gust", f"1-cosine {v['direction']} gust of {v['amplitude']:g} m/s over "
                      f"{v['duration']:g} s from t = {occ.values['t0']:.6f} s ({occ.source})",
                      t0=occ.values["t0"], amplitude=v["amplitude"], duration=v["duration"],
                      direction=v["direction"])
        elif e.kind == "wind_input":
            out.event("wind_input", wind_input_text(v["w_y"], v["w_up"]), w_y=v["w_y"], w_up=v["w_up"])
        elif e.kind == "set":
            self._settings_in_force(self.engine.setup, dict(v))
            if self.on_parameters is not None:
                self.on_parameters(dict(v))
        elif e.kind == "reset":
            self._after_reset(occ)
        elif e.kind in DROP_EVENT_KINDS:
            out.event(e.kind, drop_event_text(e.kind, occ.values, occ.source), t_ns=occ.t_ns,
                      **occ.values)

    def _settings_in_force(self, settings: Settings, changes: dict) -> None:
        old, self.settings = self.settings, settings
        self.output.settings_changed(old, settings)
        self.output.event("set", ", ".join(f"{k} = {v}" for k, v in changes.items()), **changes)
        if settings.real_time_factor != old.real_time_factor:
            self.reanchor = True

    def _after_reset(self, occ: Occurrence) -> None:
        self.output.reset()
        was_error, self.error = self.error, None
        if was_error and self.paused_by_error:
            self.paused = False
        self.paused_by_error = False
        why = {"auto_reset": "auto_reset after ground contact",
               "scenario": "scenario reset"}.get(occ.source, "reset requested")
        self.output.event("reset", why + (" (error cleared)" if was_error else ""), **occ.values)
        self.output.state()
        self.output.diagnostics()
        if occ.source == "scenario":
            self.reanchor = True

    # -- run state -------------------------------------------------------------------------------

    def fail(self, reason: str) -> None:
        """ERROR: pause (remembering the error paused it), log, event and diagnostics."""
        if not self.paused:
            self.paused_by_error = True
        self.error = reason
        self.paused = True
        self.log.error(reason)
        self.output.event("error", reason, "ERROR")
        self.output.diagnostics()

    def end(self, kind: str, reason: str) -> None:
        """End the run (``kind``: duration, ground_contact, shutdown): log the speed, event."""
        wall = self.clock() - self.wall_start
        sim_s = self.t_ns * 1e-9
        self.log.info(f"run ended ({reason}): {sim_s:.3f} s of simulation in {wall:.3f} s "
                      f"of wall time ({sim_s / wall if wall > 0 else math.inf:.1f}x real time)")
        self.output.event("end", f"run ended: {reason}", "OK", reason=kind)
        self.output.diagnostics()
        self.ended = kind

    def shut_down(self) -> None:
        """The ``end`` event of a run stopped from outside (the node shutting down)."""
        self.output.event("end", "run ended: node shut down", reason="shutdown")
        self.output.diagnostics()

    def recording_failed(self, exc: Exception) -> None:
        """The recorder failed: ERROR in the diagnostics, an event; the simulation goes on."""
        self.recording_error = str(exc)
        self.log.error(f"recording failed, the simulation goes on without it: {exc}")
        self.output.event("recording_error", f"recording failed: {exc}", "ERROR")

    def refuse(self, req: Request, source: str, reason: str) -> bool:
        """Refuse ``req`` (counted, logged, an event) with ``reason``."""
        self.note_refusal(reason, source)
        req.finish(False, reason)
        return False

    def in_error(self, req: Request, source: str) -> bool:
        """Refuse ``req`` when the run is in error (True then)."""
        if self.error:
            self.refuse(req, source, f"refused: the simulation is in error ({self.error}); call "
                        "~/reset")
        return bool(self.error)

    def event_request(self, req: Request, kind: str, values: dict, source: str, answer) -> bool:
        """Apply an event request now through the engine; ``answer(occurrence)`` is the reply."""
        if self.in_error(req, source):
            return False
        occ = self.engine.apply(ScenarioEvent(self.t_ns * 1e-9, kind, values), source)
        if occ.applied:
            req.finish(True, answer(occ))
        else:
            req.finish(False, _refusal(occ))
        return kind == "reset"


def _refusal(occ: Occurrence) -> str:
    """The one line of a refused event."""
    if occ.event.kind == "set" and occ.source == "scenario":
        return f"refused: scenario set at t = {occ.event.t:g} s: {occ.message}"
    if isinstance(occ.error, GammaLimitError):
        return f"refused: delta_gamma: {occ.message}"
    return f"refused: {occ.message}"


def _unknown(run: SimulationRun, req: Request) -> bool:
    return run.refuse(req, req.kind, f"unknown request {req.kind!r}")


def _refused(run: SimulationRun, req: Request) -> bool:
    request, reason = req.payload
    run.output.event("refused", reason.removeprefix("refused: "), "WARN", request=request,
                     reason=reason)
    return False


def _kick(run: SimulationRun, req: Request) -> bool:
    """payload None: the kick of the settings (~/apply_gust); else (delta_gamma rad, delta_omega
    rad/s, source). Its azimuth is the settings' gust.azimuth."""
    s = run.settings
    dg, dw, source = (s.delta_gamma, s.delta_omega, "~/apply_gust") if req.payload is None \
        else req.payload
    return run.event_request(
        req, "kick", {"delta_gamma": dg, "delta_omega": dw,
                      "azimuth": s.gust_azimuth if run.model_kind.kick_azimuth else 0.0}, source,
        lambda occ: f"gust applied at t = {run.t_ns * 1e-9:.6f} s: delta_gamma = {dg:g} rad, "
                    f"delta_omega = {dw:g} rad/s, new gamma = {occ.values['gamma']:.9f} rad")


def _wind_gust(run: SimulationRun, req: Request) -> bool:
    """payload None: the gust of the wind_gust.* settings; else (amplitude m/s, duration s,
    direction, source)."""
    s = run.settings
    amplitude, duration, direction, source = (
        s.wind_gust_amplitude, s.wind_gust_duration, s.wind_gust_direction, "~/apply_wind_gust") \
        if req.payload is None else req.payload
    return run.event_request(
        req, "wind_gust", {"amplitude": amplitude, "duration": duration, "direction": direction},
        source, lambda occ: f"wind gust started at t = {occ.values['t0']:.6f} s: {direction}, "
                            f"amplitude {amplitude:g} m/s, duration {duration:g} s")


def _wind_input(run: SimulationRun, req: Request) -> bool:
    """payload: (w_y, w_up) in m/s, the air velocity replacing the steady wind."""
    w_y, w_up = req.payload
    return run.event_request(req, "wind_input", {"w_y": w_y, "w_up": w_up}, "~/wind_input",
                             lambda occ: "applied")


def _reset(run: SimulationRun, req: Request) -> bool:
    t = run.t_ns * 1e-9
    occ = run.engine.apply(ScenarioEvent(t, "reset", {}), "~/reset")
    start = ("steady descent" if "gamma" not in occ.values
             else f"steady descent deflected by gamma0 = {occ.values['gamma']:g} rad")
    req.finish(True, f"reset at t = {t:.6f} s: {start}" + (" (paused)" if run.paused else ""))
    return True


def _deploy(run: SimulationRun, req: Request) -> bool:
    """~/deploy: the parachute of a ``start: release`` flight deploys now."""
    return run.event_request(req, "deploy", {}, "~/deploy",
                             lambda occ: f"deployed at t = {run.t_ns * 1e-9:.6f} s")


def _pause(run: SimulationRun, req: Request) -> bool:
    """payload: True to pause, False to resume."""
    paused = req.payload
    if not paused and run.error:
        return run.refuse(req, "~/set_paused", f"refused: cannot resume, the simulation is in "
                          f"error ({run.error}); call ~/reset")
    changed = paused != run.paused
    run.paused = paused
    if changed:
        run.paused_by_error = False
        run.output.event("pause" if paused else "resume", "paused" if paused else "resumed")
    if paused:
        run.output.state()             # the state it is paused at, for late comers
    req.finish(True, f"{'paused' if paused else 'running'} at t = {run.t_ns * 1e-9:.6f} s")
    return changed


def _step(run: SimulationRun, req: Request) -> bool:
    if run.in_error(req, "~/step"):
        return False
    if not run.paused:
        return run.refuse(req, "~/step", "refused: ~/step works while paused (call ~/set_paused "
                          "with data: true first)")
    if run.ended is None:
        run.tick()
    ok = run.error is None
    req.finish(ok, f"stepped to t = {run.t_ns * 1e-9:.6f} s" if ok else run.error)
    return True


def _parameters(run: SimulationRun, req: Request) -> bool:
    """payload: (validated Settings, the changed values by name)."""
    settings, changes = req.payload
    old = run.settings
    run.engine.reconfigure(settings, changes)
    run._settings_in_force(settings, changes)
    req.finish(True, "applied")
    return settings.real_time_factor != old.real_time_factor


_HANDLERS = {"refused": _refused, "kick": _kick, "reset": _reset, "pause": _pause, "step": _step,
             "parameters": _parameters, "wind_gust": _wind_gust, "wind_input": _wind_input,
             "deploy": _deploy}
