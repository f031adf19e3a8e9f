"""Runners: when to take the next simulation step.

- :class:`LockstepRunner` — after sending frame k, wait for the command that
  answers it, then integrate to k+1.  Closed-loop runs are deterministic and as
  fast as the autopilot answers.  If no answer comes within ``answer_timeout_s``
  (wall clock) the loop goes on without one, as a real board would, and the
  board's watchdog counts it.
- :class:`RealtimeRunner` — one step every 1/loop_hz s of wall time (times
  ``speed``), for people at the GCS and for hardware-in-the-loop.  A step that starts more
  than :data:`OVERRUN_S` late (a machine too busy to keep up) is an overrun: the runner does
  not catch up in a burst but goes on from now, and says so in a STATUSTEXT (WARNING) on the
  board link and the truth channel, at once and then at most once every
  :data:`rovlink.protocol.SIM_LAG_REPORT_S` wall seconds, with the worst lateness and the count
  since the last report: ``"SITL 0.3 s late (2x): machine too busy"``.  The autopilot forwards
  it to the ground stations and gives it as the reason of a "board silent" that follows.  The
  lockstep runner never falls behind: it has no schedule to be late for.

Both also serve the *truth channel* (:class:`TruthChannel`): ROV_STATE (source TRUTH) and the
thrusters' power (ROV_SIM_POWER: motor currents, bus voltage) out at ``truth_hz`` and the
board's outputs (ROV_BOARD_STATUS: lamps, relays, codes) at a fifth
of it and on every lamp or relay change, ROV_SIM_FAULT in, each answered with a STATUSTEXT.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from rovlink.endpoint import Endpoint
from rovlink.protocol import SIM_LAG_REPORT_S, mavlink, sim_lag_text, statustext_bytes
from sitl.sim import PACK_SIM_POWER, Simulation

#: A truth listener not heard for this long (wall s) is no longer sent the truth.
TRUTH_PEER_TIMEOUT_S = 5.0
#: How often a listener says hello (sends anything: a HEARTBEAT, a ROV_SIM_FAULT), s; five
#: hellos fit in the timeout, so a lost datagram or two never cuts a listener off.
TRUTH_HELLO_S = 1.0
#: A real-time step that starts later than this after its due time (wall s) is an overrun.
OVERRUN_S = 0.1


def say(endpoint: Endpoint, severity: int, text: str) -> None:
    """Send a STATUSTEXT on ``endpoint``, ``text`` cut to MAVLink's 50 bytes
    (:func:`rovlink.protocol.statustext_bytes`): the one way the SITL speaks, on the truth
    channel and on the board link alike.

    Parameters
    ----------
    endpoint : rovlink.endpoint.Endpoint
    severity : int
        MAV_SEVERITY_*.
    text : str
    """
    endpoint.send(endpoint.mav.statustext_encode(severity, statustext_bytes(text)))


@dataclass
class TruthChannel:
    """Ground truth out, fault commands in, on its own endpoint.

    With a ``udpin`` endpoint (``rov sitl``'s default) the SITL is a small server: every peer
    that has sent anything within :data:`TRUTH_PEER_TIMEOUT_S` gets each truth message, so the
    GCS, ``rov sitl-fault`` and a camera process can all listen and inject at once.  With
    ``udpout`` it streams to the one address given, as before.

    Every ROV_SIM_FAULT is acknowledged with a STATUSTEXT to every listener (so a GCS panel
    sees what the command line did): severity INFO and ``"injected leak"``,
    ``"cleared leak"``, ``"cleared all faults"``; or WARNING and why it was refused.
    """

    endpoint: Endpoint
    every: int = 2  #: send truth every n-th loop (2 = 50 Hz at a 100 Hz loop)
    refused: int = 0  #: fault commands refused so far
    acknowledged: int = 0  #: fault commands done so far
    #: The lamp and relay bits last sent; the board starts with everything off.
    _outputs_sent: tuple[int, int] = (0, 0)

    def serve(self, sim: Simulation) -> None:
        """Send truth if due, and act on fault commands that arrived.

        The board's outputs go as ROV_BOARD_STATUS every fifth truth message (10 Hz at the
        default 50 Hz) and at once when a lamp or relay changes, so a camera process lights
        its scene within a loop of the board, without a change to ROV_STATE's schema.
        """
        if sim.steps % self.every == 0:
            self.endpoint.send(sim.truth_message(self.endpoint.mav))
            self.endpoint.send_values(PACK_SIM_POWER, *sim.power_values())
        outputs = (sim.board.out.lamps, sim.board.out.relays)
        if outputs != self._outputs_sent or sim.steps % (5 * self.every) == 0:
            self._outputs_sent = outputs
            self.endpoint.send(sim.board_status_message(self.endpoint.mav))
        for msg in self.endpoint.recv():
            answer = sim.handle_control(msg)
            if answer is None:  # a hello, or anything else: the transport noted the peer
                continue
            done, text = answer
            if done:
                self.acknowledged += 1
            else:
                self.refused += 1
            self.say(mavlink.MAV_SEVERITY_INFO if done else mavlink.MAV_SEVERITY_WARNING, text)

    def say(self, severity: int, text: str) -> None:
        """Send a STATUSTEXT to every listener (``text`` cut to 50 bytes: :func:`say`)."""
        say(self.endpoint, severity, text)


class LockstepRunner:
    """Step, then wait for the autopilot's answer (see the module docstring).

    Parameters
    ----------
    sim : Simulation
    truth : TruthChannel, optional
    answer_timeout_s : float
        Wall time to wait for an answer to each frame before going on, s.
    """

    def __init__(self, sim: Simulation, truth: TruthChannel | None = None,
                 answer_timeout_s: float = 0.5) -> None:
        self.sim, self.truth, self.answer_timeout_s = sim, truth, answer_timeout_s
        self.unanswered = 0

    def run(self, duration_s: float | None = None) -> None:
        """Run for ``duration_s`` simulated seconds (None: until interrupted)."""
        sim = self.sim
        end = None if duration_s is None else sim.t_s + duration_s
        while end is None or sim.t_s < end - 1e-9:
            sim.step()
            if self.truth:
                self.truth.serve(sim)
            if not sim.board.wait_for_command(self.answer_timeout_s):
                self.unanswered += 1


class RealtimeRunner:
    """Step at the board's rate in wall time (``speed`` × real time), and say when the machine
    cannot keep up (see the module docstring).

    Parameters
    ----------
    sim : Simulation
    truth : TruthChannel, optional
    speed : float
        Simulated seconds per wall second, > 0.
    clock, sleep : callable, optional
        The wall clock (s) and the way to wait on it; ``time.monotonic`` and ``time.sleep``
        but in tests, which stall the runner on a clock of their own.
    """

    def __init__(self, sim: Simulation, truth: TruthChannel | None = None,
                 speed: float = 1.0, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.sim, self.truth, self.speed = sim, truth, speed
        self.clock, self.sleep = clock, sleep
        self.overruns = 0  #: steps that started more than OVERRUN_S late, since the start
        self.lag_reports = 0  #: STATUSTEXTs sent about them
        self._unsaid = 0  # overruns since the last report
        self._worst_s = 0.0  # the worst of them, wall s late
        self._said_at = -math.inf  # wall time of the last report

    def run(self, duration_s: float | None = None) -> None:
        """Run for ``duration_s`` simulated seconds (None: until interrupted)."""
        sim, clock = self.sim, self.clock
        period = sim.loop_dt / self.speed
        end = None if duration_s is None else sim.t_s + duration_s
        next_t = clock()  # when the coming step is due, wall s
        while end is None or sim.t_s < end - 1e-9:
            now = clock()
            if now - next_t > OVERRUN_S:  # do not try to catch up in a burst: go on from now
                self._overrun(now - next_t, now)
                next_t = now
            elif self._unsaid and now - self._said_at >= SIM_LAG_REPORT_S:
                self._report(now)  # overruns held back by the rate limit, said when it allows
            sim.step()
            if self.truth:
                self.truth.serve(sim)
            next_t += period
            delay = next_t - clock()
            if delay > 0:
                self.sleep(delay)  # pacing to the wall clock, not synchronisation

    def _overrun(self, late_s: float, now: float) -> None:
        """Count a step that starts ``late_s`` wall s late; report it unless one was said
        within SIM_LAG_REPORT_S (before the step: the autopilot reads why before the frame)."""
        self.overruns += 1
        self._unsaid += 1
        self._worst_s = max(self._worst_s, late_s)
        if now - self._said_at >= SIM_LAG_REPORT_S:
            self._report(now)

    def _report(self, now: float) -> None:
        """Say the overruns not said yet, on the board link and the truth channel."""
        text = sim_lag_text(self._worst_s, self._unsaid)
        self._unsaid, self._worst_s, self._said_at = 0, 0.0, now
        self.lag_reports += 1
        board = self.sim.board
        if board.tx_enabled:  # the link_tx_drop fault: the board sends nothing
            say(board.ep, mavlink.MAV_SEVERITY_WARNING, text)
        if self.truth:
            self.truth.say(mavlink.MAV_SEVERITY_WARNING, text)
