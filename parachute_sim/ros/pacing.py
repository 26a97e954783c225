"""The simulation thread of a :class:`~parachute_sim.ros.run.SimulationRun`: requests, pacing and
level checks; imports no rclpy.

Pacing: at real_time_factor r > 0 a tick is due when the wall time since the time lock's anchor
(wall time, simulation time) reaches (simulation time - anchor) / r; a late tick runs at once, so
the simulation catches up. The anchor is set again after a pause, a reset, a step and a change of
real_time_factor (by a request or a scenario event). At real_time_factor 0 ticks run in bursts as
fast as possible.
"""

from __future__ import annotations

import gc
import threading
import time

from parachute_sim.ros.run import Request, SimulationRun

#: How long a request waits for the simulation thread to apply it (s).
REQUEST_TIMEOUT = 10.0
#: Longest wait of the simulation thread between looks at its request queue (s).
MAX_WAIT_S = 0.1
#: How often (wall time, s) the simulation thread checks whether the diagnostics level changed;
#: errors, refusals and ground contact publish diagnostics at once anyway.
LEVEL_CHECK_S = 0.02
#: At real_time_factor 0, ticks run in bursts of at most this many between checks of the loop
#: (requests wake the thread and end a burst at once).
BURST_TICKS = 100
#: While paused, the diagnostics go out at least this often (s of wall time).
PAUSED_DIAGNOSTICS_S = 1.0


class RunThread:
    """Runs ``run`` in a thread of its own; ``submit`` hands it requests and waits for them."""

    def __init__(self, run: SimulationRun):
        self.run = run
        self.stopping = threading.Event()
        self._thread = threading.Thread(target=self._run_guarded, name="simulation", daemon=True)

    def start(self) -> None:
        """The start event and messages of the run, then the thread."""
        self.run.start()
        self._thread.start()

    def submit(self, kind: str, payload=None, timeout: float = REQUEST_TIMEOUT) -> Request:
        """Queue a request and wait (at most ``timeout`` s) until the thread has applied it."""
        req = Request(kind, payload)
        run = self.run
        if self.stopping.is_set() or run.ended or not self._thread.is_alive():
            req.finish(False, f"refused: the run has ended ({run.ended or 'shutting down'})")
            return req
        run.put(req)
        if not req.done.wait(timeout):
            req.message = "timed out waiting for the simulation thread"
        return req

    def stop(self, timeout: float = 30.0) -> bool:
        """Stop the thread; False when it did not stop within ``timeout`` s. The first stop of a
        run that had not ended sends the run's ``end`` event (shutdown). Queued requests are
        answered."""
        already = self.stopping.is_set()
        self.stopping.set()
        self.run.wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=timeout)
        if self._thread.is_alive():
            return False
        if not already and self.run.ended is None:
            try:
                self.run.shut_down()
            except Exception:                     # noqa: BLE001 - context may be gone already
                pass
        self.run.refuse_queued("node shutting down")
        return True

    def _run_guarded(self) -> None:
        """Whatever happens, the run ends instead of hanging the node."""
        try:
            gc.freeze()     # start-up objects out of the collector's way: shorter pauses per tick
            gc.set_threshold(50_000, 20, 20)   # the ticks make few cycles: collect rarely
            self._loop()
        except BaseException as exc:               # noqa: BLE001 - reported, never a traceback
            self.run.ended = f"internal error: {exc!r}"
            try:
                self.run.log.error(f"simulation thread stopped: {exc!r}")
            except Exception:                      # noqa: BLE001
                pass

    def _loop(self) -> None:
        run, wake, stop = self.run, self.run.wake, self.stopping
        anchor = None                              # (wall time, sim time ns) of the time lock
        next_paused_diag = 0.0
        next_level_check = 0.0
        while not stop.is_set():
            try:
                if wake.is_set():
                    wake.clear()
                if run.apply_requests() or run.reanchor:
                    anchor, run.reanchor = None, False
                if run.ended:
                    break
                now = time.monotonic()
                if now >= next_level_check:        # a level change (e.g. a WARN that expires)
                    run.diagnostics_on_change()
                    next_level_check = now + LEVEL_CHECK_S
                if run.paused:
                    anchor = None
                    if now >= next_paused_diag:
                        run.publish_diagnostics()
                        next_paused_diag = now + PAUSED_DIAGNOSTICS_S
                    wake.wait(min(MAX_WAIT_S, max(0.0, next_paused_diag - now)))
                    continue
                rtf = run.settings.real_time_factor
                if rtf == 0.0:                     # as fast as possible: a burst of ticks, until
                    tick = run.tick                # a request or an end arrives
                    for _ in range(BURST_TICKS):
                        tick()
                        if wake.is_set() or stop.is_set() or run.ended or run.paused:
                            break
                    continue
                if rtf > 0.0:
                    if anchor is None:
                        anchor = (now, run.t_ns)
                    next_ns = run.t_ns + run.settings.publish_period_ns
                    deadline = anchor[0] + (next_ns - anchor[1]) * 1e-9 / rtf
                    if deadline > now:             # a late tick runs at once: it catches up
                        wake.wait(min(MAX_WAIT_S, deadline - now))
                        continue
                run.tick()
            except Exception as exc:               # noqa: BLE001 - reported, never a traceback
                if stop.is_set():
                    break
                try:
                    run.fail(f"internal error in the simulation thread: {exc!r}; the simulation "
                             "is paused (reset to recover)")
                except Exception:                  # noqa: BLE001
                    run.paused, run.error = True, f"internal error: {exc!r}"
                    time.sleep(MAX_WAIT_S)
