"""The ground station's MAVLink side: listen, beat, route, command.  No Qt here.

One :class:`~rovlink.endpoint.Endpoint` (system id 255, component 190 as ground stations use)
over one or more transports.  The default, like QGroundControl's, is to listen on
``udpin:0.0.0.0:14550``: the autopilot sends its telemetry there and the listener replies to
every address it heard from, so several vehicles share one port and are told apart by their
system id.  Every command carries its target system id; a vehicle ignores commands for others.

:meth:`GcsLink.poll` is called from the GUI's timer (every 10 ms).  It never blocks: it takes
what has arrived, hands each message to :class:`~gcs.fleet.Fleet`, sends the 1 Hz HEARTBEAT
(a vehicle whose SYSID_MYGCS is this station's id, 255 by default, acts by FS_GCS_ENABLE when
they stop for FS_GCS_TIMEOUT: it surfaces after 2 s by default; it also obeys only that
station's sticks and sliders) and resends commands and parameter sets that went unanswered.

**No lost messages under a stall.**  Each socket or serial link is read by a thread of its own
(:class:`~rovlink.links.QueuedTransport`) into a queue, which :meth:`GcsLink.poll` drains and
parses in the GUI thread (the parser keeps state, so it stays in one thread; sends stay in the
GUI thread too).  A GUI thread busy for seconds thus loses nothing.  When the whole process
stands still (stopped, swapped out) the kernel's receive buffer holds what arrives, so the
station asks for one that holds :data:`RECEIVE_BUFFER_S` of telemetry
(:func:`receive_buffer_request`) and says so when the system gives less
(:func:`receive_buffer_notice`).  In-memory links (tests) are read in the GUI thread as before.

**The link's state** (the window's top bar): once every :data:`TIMESYNC_PERIOD_S` the station
sends a TIMESYNC request (``tc1`` 0, ``ts1`` its own time in ns), as QGroundControl and MAVProxy
do; a vehicle answers with its time in ``tc1`` and ``ts1`` echoed, and the round trip is the
answer's arrival less the request's sending (:meth:`gcs.vehicle.VehicleState.round_trip_s`).
TIMESYNC has no target, so one request reaches every vehicle on the link and each answers.

**When the station stood still** (:meth:`GcsLink.check_stall`, at the start of every timer
tick): ticks further apart than :data:`STALL_GAP_S` mean its process stopped or starved.  Every
vehicle is told (a silence over that time was the station's, not the vehicle's: no LINK LOST,
no NO VIDEO just after), its status log says it when it lasted more than STALL_NOTE_S and the
vehicle had been heard before it began (before that the station had nothing to be late with)
— unless it began within :data:`QUIET_S` of a new tab (:meth:`GcsLink.quiet`): a tab's first
paint stands the station still for a second on a busy machine, and that is no news to a
pilot — and the tlog gets a
ROV_STATION_EVENT record with what was said, so a playback knows it too
(:meth:`GcsLink.station_event`: the station's own records, never sent).

Commands follow MAVLink's command protocol: a COMMAND_LONG is answered by a COMMAND_ACK; one
without an answer after :data:`COMMAND_RETRY_S` is sent again with ``confirmation`` + 1, up to
:data:`COMMAND_TRIES` times, and the outcome is written to the vehicle's status log.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gcs.fleet import Fleet
from gcs.vehicle import VehicleState
from rovcore.params import ParamError
from rovlink.endpoint import Endpoint
from rovlink.links import (
    LinkError,
    MemoryTransport,
    MultiTransport,
    QueuedTransport,
    Transport,
    UdpTransport,
    open_transport,
)
from rovlink.protocol import (
    COMP_AUTOPILOT,
    COMP_GCS,
    MOTOR_NAMES,
    mavlink,
    mode_name,
    pwm_of_code,
    statustext_bytes,
)
from rovlink.tlog import TlogOnly, TlogWriter

DEFAULT_CONNECT = "udpin:0.0.0.0:14550"
GCS_SYSID = 255
HEARTBEAT_PERIOD_S = 1.0
COMMAND_RETRY_S = 1.0
COMMAND_TRIES = 3
#: Ask a vehicle for its parameter list again when none came within this, s.
PARAM_LIST_RETRY_S = 3.0
#: Ask for the parameters still missing, by index, when none arrived for this long, s.
PARAM_GAP_S = 1.0

COMMAND_NAMES = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "arm/disarm",
    mavlink.MAV_CMD_DO_SET_MODE: "set mode",
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: "EMERGENCY (surface)",
    mavlink.MAV_CMD_DO_FLIGHTTERMINATION: "terminate",
    mavlink.MAV_CMD_DO_SET_RELAY: "relay",
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: "message interval",
    mavlink.MAV_CMD_REQUEST_MESSAGE: "request message",
    mavlink.MAV_CMD_PREFLIGHT_CALIBRATION: "calibrate level",
    mavlink.MAV_CMD_DO_MOTOR_TEST: "motor test",
    mavlink.MAV_CMD_DO_START_MAG_CAL: "compass calibration start",
    mavlink.MAV_CMD_DO_ACCEPT_MAG_CAL: "compass calibration accept",
    mavlink.MAV_CMD_DO_CANCEL_MAG_CAL: "compass calibration cancel",
}
RESULT_NAMES = {
    mavlink.MAV_RESULT_ACCEPTED: "accepted",
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "temporarily rejected",
    mavlink.MAV_RESULT_DENIED: "denied",
    mavlink.MAV_RESULT_UNSUPPORTED: "unsupported",
    mavlink.MAV_RESULT_FAILED: "failed",
    mavlink.MAV_RESULT_IN_PROGRESS: "in progress",
}
#: Seconds of one vehicle's telemetry the UDP receive buffer should hold: a process that stands
#: still this long (stopped, swapped out, a debugger) loses nothing.
RECEIVE_BUFFER_S = 5.0
#: What one vehicle's telemetry costs a UDP receive buffer, bytes/s.  Measured with ``rov sitl``
#: and ``rov autopilot`` (default streams, SONAR on) on loopback: 316 datagrams/s carrying
#: 14.6 kB/s of MAVLink; but the kernel charges every queued datagram at its buffer's true
#: size (~820 bytes each on loopback), so the buffer fills at ~260 kB/s, not 14.6.
TELEMETRY_BUFFER_BYTES_PER_S = 260_000
#: Timer ticks further apart than this mean the station itself stood still (its process stopped
#: or starved: its timers tick every 10 to 100 ms), s.  Longer stalls than STALL_NOTE_S are said
#: in the status log; from this one on, the video and the link are given a moment after it
#: (a 0.5 s stall is enough for a NO VIDEO that nothing caused).
STALL_GAP_S = 0.3
#: A stall that begins this soon after a new tab is that tab's first paint, given its grace but
#: not said, s.
QUIET_S = 1.0
#: How often the station asks every vehicle for a TIMESYNC answer, s (QGroundControl: 1 s).
TIMESYNC_PERIOD_S = 1.0
#: A bad-frame or read-error notice is updated at most this often, s (noise must not flood
#: the status log).
PROBLEM_NOTICE_S = 1.0

#: Relay instances of MAV_CMD_DO_SET_RELAY on this vehicle.
MOTOR_RELAYS = (0, 1, 2)
LAMPS = (3, 4)


@dataclass
class PendingCommand:
    """A COMMAND_LONG waiting for its COMMAND_ACK."""

    sysid: int
    command: int
    params: tuple[float, ...]
    label: str
    sent_s: float
    tries: int = 1


def receive_buffer_request(seconds: float = RECEIVE_BUFFER_S) -> int:
    """The SO_RCVBUF to ask for so a UDP socket holds ``seconds`` of telemetry, bytes.

    Linux doubles what is asked (and reports the doubled value), so half the need is asked
    there; the result is rounded up to 64 KiB.  It is also the ``net.core.rmem_max`` the system
    must allow.
    """
    need = seconds * TELEMETRY_BUFFER_BYTES_PER_S
    if sys.platform.startswith("linux"):
        need /= 2
    return int(math.ceil(need / 65536) * 65536)


def receive_buffer_notice(got_bytes: int, seconds: float = RECEIVE_BUFFER_S) -> str | None:
    """One line for the pilot when the receive buffer holds less than ``seconds``; else None.

    Parameters
    ----------
    got_bytes : int
        The size the socket reports (``getsockopt(SO_RCVBUF)``), bytes.
    seconds : float
        What it should hold, s of telemetry.
    """
    held_s = got_bytes / TELEMETRY_BUFFER_BYTES_PER_S
    if held_s >= seconds * 0.999:
        return None
    ask = receive_buffer_request(seconds)
    return (f"UDP receive buffer {got_bytes / 1024:.0f} KiB holds ~{held_s:.1f} s of telemetry; "
            f"raise net.core.rmem_max to {ask / 1024:.0f} KiB for {seconds:g} s: "
            f"sudo sysctl -w net.core.rmem_max={ask}")


def open_links(addresses: Sequence[str]) -> tuple[list[Transport], list[str]]:
    """Open every address; return the transports that opened and one message per failure."""
    transports, problems = [], []
    for address in addresses:
        try:
            transports.append(open_transport(address))
        except LinkError as e:
            problems.append(str(e))
        except OSError as e:  # e.g. an unknown host name
            problems.append(f"cannot open {address}: {e.strerror or e}")
    return transports, problems


class GcsLink:
    """Links to every vehicle, one :class:`~gcs.fleet.Fleet` of their states, and commands.

    Parameters
    ----------
    transports : list of Transport
        Opened links (see :func:`open_links`); may be empty (then nothing is heard).
    system_id : int
        This station's MAVLink system id.
    tlog : path, optional
        Write a tlog of both directions.
    clock : callable
        Wall time, s; the session time is this minus its value at construction.
    """

    def __init__(self, transports: list[Transport], system_id: int = GCS_SYSID,
                 tlog: str | None = None, clock: Callable[[], float] = time.time) -> None:
        #: per UDP link: (its name, what its receive buffer holds, a notice if too little)
        self.buffer_reports: list[tuple[str, str, str | None]] = []
        #: called with (key, text) for a problem the pilot should see (bad frames, errors)
        self.on_problem: Callable[[str, str], None] | None = None
        self._problems_seen: dict[str, tuple[int, float]] = {}
        transports = [self._read_aside(t) for t in transports]
        self.transports = transports
        transport = transports[0] if len(transports) == 1 else MultiTransport(list(transports))
        self.clock = clock
        self.t0 = clock()  #: session start, s since the epoch
        self._poll_wall: float | None = None
        self._tick_wall: float | None = None  #: the last timer tick, s since the epoch
        self._quiet_until_wall = -math.inf  #: a stall that begins before this is not said
        #: (start, end) of every time the station stood still, session s
        self.stalls: list[tuple[float, float]] = []
        self._next_timesync_s = -math.inf
        # Received frames are stamped with the time of the poll that read them — the very
        # time the live views use — so a playback of this tlog shows the same instants.
        writer = TlogWriter(tlog, clock=self._tlog_clock) if tlog else None
        self.endpoint = Endpoint(transport, system_id, COMP_GCS, tlog=writer)
        #: packs the station's own tlog records (a sequence of their own: the wire's must not
        #: skip a number for a frame that never went out)
        self._records = TlogOnly(system_id, COMP_GCS)
        self.fleet = Fleet(system_id)
        self.pending: dict[tuple[int, int], PendingCommand] = {}
        self.heartbeats = True  #: send our HEARTBEAT (tests turn it off to provoke GCS loss)
        self._next_heartbeat_s = -math.inf
        self._param_asked_s: dict[int, float] = {}  #: sysid → when we last asked for params
        self.on_ack: Callable[[int, int, int], None] | None = None  #: (sysid, command, result)

    @property
    def names(self) -> str:
        """The addresses listened on, for the window's title bar."""
        return ", ".join(t.name for t in self.transports) or "no link"

    def now(self) -> float:
        """Session time, s."""
        return self.clock() - self.t0

    def _tlog_clock(self) -> float:
        return self._poll_wall if self._poll_wall is not None else self.clock()

    def _read_aside(self, transport: Transport) -> Transport:
        """``transport`` read by a thread of its own (module docstring), with a UDP socket's
        receive buffer asked to hold RECEIVE_BUFFER_S; an in-memory one as it is."""
        if isinstance(transport, MemoryTransport | QueuedTransport):
            return transport
        if isinstance(transport, UdpTransport):
            got = transport.set_receive_buffer(receive_buffer_request())
            held_s = got / TELEMETRY_BUFFER_BYTES_PER_S
            self.buffer_reports.append((transport.name,
                f"{transport.name}: UDP receive buffer {got / 1024:.0f} KiB, holds "
                f"~{held_s:.1f} s of telemetry", receive_buffer_notice(got)))
        return QueuedTransport(transport)

    def add_transport(self, transport: Transport) -> None:
        """Listen on one more link (the window's "Add connection…")."""
        transport = self._read_aside(transport)
        self.transports.append(transport)
        current = self.endpoint.transport
        if isinstance(current, MultiTransport):
            current.transports.append(transport)
            current.name = "+".join(t.name for t in current.transports)
        else:
            self.endpoint.transport = MultiTransport([current, transport])

    def close(self) -> None:
        """Close every transport and the tlog."""
        self.endpoint.close()

    # ---- the loop ------------------------------------------------------------------------

    def poll(self) -> list[VehicleState]:
        """Receive and route what arrived, beat, retry; return the vehicles that got messages."""
        wall = self.clock()
        # on the tlog's grid (its stamps are whole µs of the wall clock): a playback then sees
        # the very arrival times this poll gives its messages (gcs.vehicle_time)
        now = (int(wall * 1e6) - int(self.t0 * 1e6)) * 1e-6
        self._poll_wall = wall
        try:
            self.check_stall(wall)
            return self._poll(now)
        finally:
            self._poll_wall = None

    def check_stall(self, wall: float | None = None) -> float:
        """Call at the start of every timer tick (``wall``: its time, s since the epoch; now if
        None): when the last tick was more than STALL_GAP_S ago the station stood still, and
        every vehicle, the status logs and the tlog are told (module docstring).  Return how
        long it stood still (0 if it did not)."""
        wall = self.clock() if wall is None else wall
        last, self._tick_wall = self._tick_wall, wall
        if last is None or wall - last <= STALL_GAP_S:
            return 0.0
        start, end = last - self.t0, wall - self.t0
        self.stalls.append((start, end))
        say = last > self._quiet_until_wall
        said = [state.station_stood_still(start, end, say)
                for state in self.fleet.vehicles.values()]
        text = f"it stood still for {wall - last:.1f} s" if any(said) else ""
        self.station_event(mavlink.ROV_STATION_STALL, 0, wall - last, text)
        return wall - last

    def quiet(self) -> None:
        """A stall that begins within QUIET_S from now is the station's own paint (the window
        calls this when it adds a tab): given its grace, not said."""
        self._quiet_until_wall = self.clock() + QUIET_S

    def station_event(self, kind: int, sysid: int, value: float, text: str) -> None:
        """Write one ROV_STATION_EVENT into the tlog (if one is written): a fact of the
        station's own, for a playback; never sent on the link."""
        tlog = self.endpoint.tlog
        if tlog is None:
            return
        msg = self._records.mav.rov_station_event_encode(
            kind, sysid, value, statustext_bytes(text))  # 50 bytes, as STATUSTEXT's
        self._records.write(tlog, msg)

    def _poll(self, now: float) -> list[VehicleState]:
        if self.heartbeats and now >= self._next_heartbeat_s:
            self._next_heartbeat_s = now + HEARTBEAT_PERIOD_S
            self.endpoint.send(self.endpoint.mav.heartbeat_encode(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink.MAV_STATE_ACTIVE))
        if now >= self._next_timesync_s and self.fleet.vehicles:
            self._next_timesync_s = now + TIMESYNC_PERIOD_S
            request = self.endpoint.mav.timesync_encode(0, int(round(self.clock() * 1e9)))
            self.endpoint.send(request)
            self.fleet.sent(request, now)
        touched: dict[int, VehicleState] = {}
        for msg in self.endpoint.recv():
            state = self.fleet.route(msg, now)
            if state is None:
                continue
            touched[state.sysid] = state
            if msg.get_type() == "COMMAND_ACK":
                self._ack(state, msg, now)
        for state in touched.values():
            self._fetch_params(state, now)
        self._retry(now)
        self._check_problems(now)
        return list(touched.values())

    def _check_problems(self, now: float) -> None:
        """Tell :attr:`on_problem` of new bad frames and read errors (at most once a
        PROBLEM_NOTICE_S each): they are dropped and counted, never fatal."""
        if self.on_problem is None:
            return
        parser = self.endpoint.parser
        bad = parser.bad_frames
        if bad:
            kinds = ", ".join(f"{k} {n}" for k, n in sorted(parser.bad.items()))
            self._problem("link:bad-frames", bad, now, f"{bad} malformed MAVLink frame(s) "
                          f"dropped ({kinds}): a noisy link, or something else sends here")
        for t in self.transports:
            errors = getattr(t, "errors", 0)
            if errors:
                self._problem(f"link:errors:{t.name}", errors, now,
                              f"{t.name}: {errors} read error(s), the last {t.last_error}")

    def _problem(self, key: str, count: int, now: float, text: str) -> None:
        seen, said_s = self._problems_seen.get(key, (0, -math.inf))
        if count != seen and now - said_s >= PROBLEM_NOTICE_S:
            self._problems_seen[key] = (count, now)
            self.on_problem(key, text)

    def _ack(self, state: VehicleState, msg, now: float) -> None:
        pending = self.pending.pop((state.sysid, msg.command), None)
        if (pending is None and msg.result == mavlink.MAV_RESULT_ACCEPTED
                and msg.get_srcComponent() != COMP_AUTOPILOT):
            return  # the camera accepting the station's own video discovery: no news
        label = pending.label if pending else COMMAND_NAMES.get(msg.command, str(msg.command))
        word = RESULT_NAMES.get(msg.result, f"result {msg.result}")
        severity = mavlink.MAV_SEVERITY_INFO if msg.result == mavlink.MAV_RESULT_ACCEPTED \
            else mavlink.MAV_SEVERITY_WARNING
        state.note(now, f"{label}: {word}", severity)
        if self.on_ack is not None:
            self.on_ack(state.sysid, msg.command, msg.result)

    def _retry(self, now: float) -> None:
        for key, p in list(self.pending.items()):
            if now - p.sent_s < COMMAND_RETRY_S:
                continue
            state = self.fleet.add(p.sysid)
            if p.tries >= COMMAND_TRIES:
                del self.pending[key]
                state.note(now, f"{p.label}: no answer from vehicle {p.sysid} after {p.tries} "
                                "tries", mavlink.MAV_SEVERITY_WARNING)
                continue
            p.tries += 1
            p.sent_s = now
            self._send_command(p.sysid, p.command, p.params, confirmation=p.tries - 1)
        for state in self.fleet.vehicles.values():
            resend, lost = state.params.due(now)
            for name, value in resend:
                self._param_set(state, name, value, now)
            for name in lost:
                state.note(now, f"{name}: the vehicle did not answer the set",
                           mavlink.MAV_SEVERITY_WARNING)

    def _fetch_params(self, state: VehicleState, now: float) -> None:
        """Ask a vehicle that is talking for its parameters, and then for any that went missing
        (UDP may drop some of the burst), as QGroundControl does."""
        asked = self._param_asked_s.get(state.sysid)
        table = state.params
        if table.count is None:
            if asked is None or now - asked > PARAM_LIST_RETRY_S:
                self._param_asked_s[state.sysid] = now
                self.param_request_list(state.sysid)
        elif not table.complete and now - max(asked or 0.0, table.last_s) > PARAM_GAP_S:
            self._param_asked_s[state.sysid] = now
            for index in table.missing_indices()[:20]:
                self.endpoint.send(self.endpoint.mav.param_request_read_encode(
                    state.sysid, COMP_AUTOPILOT, b"", index))

    # ---- commands ------------------------------------------------------------------------

    def command(self, sysid: int, command: int, *params: float, label: str = "") -> None:
        """Send a COMMAND_LONG to ``sysid``, retried until acknowledged (module docstring)."""
        p = tuple(float(v) for v in params) + (0.0,) * (7 - len(params))
        label = label or COMMAND_NAMES.get(command, str(command))
        self.pending[(sysid, command)] = PendingCommand(sysid, command, p, label, self.now())
        self._send_command(sysid, command, p, confirmation=0)

    def _send_command(self, sysid: int, command: int, p: tuple[float, ...],
                      confirmation: int) -> None:
        self.endpoint.send(self.endpoint.mav.command_long_encode(
            sysid, COMP_AUTOPILOT, command, confirmation, *p))

    def arm(self, sysid: int, on: bool) -> None:
        """Arm (``on``) or disarm."""
        self.command(sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if on else 0.0,
                     label="arm" if on else "disarm")

    def set_mode(self, sysid: int, mode: int) -> None:
        """Ask for a ROV_CUSTOM_MODE (ArduSub's numbers: 19 MANUAL, 0 STABILIZE, 2 ALT_HOLD,
        9 SURFACE)."""
        self.command(sysid, mavlink.MAV_CMD_DO_SET_MODE,
                     mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode,
                     label=f"mode {mode_name(mode)}")

    def emergency(self, sysid: int) -> None:
        """EMERGENCY: the vehicle stops translating, levels and rises (mode SURFACE)."""
        self.command(sysid, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    def terminate(self, sysid: int) -> None:
        """Stop every motor and disarm at once (MAV_CMD_DO_FLIGHTTERMINATION)."""
        self.command(sysid, mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 1.0)

    def calibrate_level(self, sysid: int) -> None:
        """QGroundControl's "level horizon" (MAV_CMD_PREFLIGHT_CALIBRATION, param5 = 2): with
        the vehicle still and upright, the autopilot learns the accelerometer's y bias."""
        self.command(sysid, mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2,
                     label="calibrate level")

    def set_relay(self, sysid: int, instance: int, on: bool) -> None:
        """Switch relay ``instance``: 0–2 the motor relays, 3–4 the lamps."""
        what = f"lamp {instance - 2}" if instance in LAMPS else f"motor relay {instance + 1}"
        self.command(sysid, mavlink.MAV_CMD_DO_SET_RELAY, instance, 1.0 if on else 0.0,
                     label=f"{what} {'on' if on else 'off'}")

    def motor_test(self, sysid: int, motor: int, code: int, duration_s: float) -> None:
        """MAV_CMD_DO_MOTOR_TEST: motor 1..5 (T, yf, yr, zf, zr) at ``code`` for ``duration_s``
        s, disarmed (the vehicle's rules: ``autopilot/motor_test.py``).  The code goes as its
        exact PWM (:func:`rovlink.protocol.pwm_of_code`), the one throttle type that can name
        every code."""
        self.command(sysid, mavlink.MAV_CMD_DO_MOTOR_TEST, motor,
                     mavlink.MOTOR_TEST_THROTTLE_PWM, pwm_of_code(code), duration_s, 0,
                     mavlink.MOTOR_TEST_ORDER_BOARD,
                     label=f"motor test {MOTOR_NAMES[motor - 1]} at code {code}")

    def motor_test_stop(self, sysid: int, motor: int) -> None:
        """Stop a motor test now (MAV_CMD_DO_MOTOR_TEST with throttle 0)."""
        self.command(sysid, mavlink.MAV_CMD_DO_MOTOR_TEST, motor,
                     mavlink.MOTOR_TEST_THROTTLE_PWM, 0, 0, 0, mavlink.MOTOR_TEST_ORDER_BOARD,
                     label="motor test stop")

    def start_mag_cal(self, sysid: int, autosave: bool) -> None:
        """MAV_CMD_DO_START_MAG_CAL for the vehicle's compass; ``autosave``: keep a good fit
        without an accept."""
        self.command(sysid, mavlink.MAV_CMD_DO_START_MAG_CAL, 0, 0, 1.0 if autosave else 0.0)

    def accept_mag_cal(self, sysid: int) -> None:
        """MAV_CMD_DO_ACCEPT_MAG_CAL: keep the fit the vehicle reported."""
        self.command(sysid, mavlink.MAV_CMD_DO_ACCEPT_MAG_CAL, 0)

    def cancel_mag_cal(self, sysid: int) -> None:
        """MAV_CMD_DO_CANCEL_MAG_CAL: stop collecting, forget the fit."""
        self.command(sysid, mavlink.MAV_CMD_DO_CANCEL_MAG_CAL, 0)

    def manual_control(self, sysid: int, x: int, y: int, z: int, r: int, s: int,
                       buttons: int = 0) -> None:
        """One MANUAL_CONTROL, ArduSub's scaling: x surge, y sway, r yaw, s pitch in −1000…1000;
        z heave 0…1000 with 500 neutral and > 500 up; bit i of ``buttons`` holds button i
        (0–15 in ``buttons``, 16–31 in ``buttons2``)."""
        msg = self.endpoint.mav.manual_control_encode(
            sysid, x, y, z, r, buttons & 0xFFFF, buttons >> 16 & 0xFFFF, 0x01, s)
        self.endpoint.send(msg)
        self.fleet.sent(msg, self.now())  # whether the station drives it: gcs/alarms.py

    def motor_manual(self, sysid: int, thrust: Sequence[float]) -> None:
        """ROV_MOTOR_MANUAL: thrust fraction −1…1 per motor (T, yf, yr, zf, zr)."""
        values = [max(-1.0, min(1.0, float(f))) if math.isfinite(f) else 0.0 for f in thrust]
        self.endpoint.send(self.endpoint.mav.rov_motor_manual_encode(sysid, COMP_AUTOPILOT,
                                                                     values))

    def dec_ref(self, sysid: int, depth_m: float, pitch_rad: float, yaw_rad: float,
                pitch_rate_rad_s: float | None = None, yaw_rate_rad_s: float | None = None,
                n_dot_m_s: float = 0.0, e_dot_m_s: float = 0.0, d_dot_m_s: float = 0.0) -> None:
        """ROV_DEC_REF; a rate given instead of None makes that loop track the rate."""
        flags = (mavlink.ROV_DEC_REF_PITCH_IS_RATE if pitch_rate_rad_s is not None else 0) | (
            mavlink.ROV_DEC_REF_YAW_IS_RATE if yaw_rate_rad_s is not None else 0)
        self.endpoint.send(self.endpoint.mav.rov_dec_ref_encode(
            sysid, COMP_AUTOPILOT, flags, pitch_rad, yaw_rad, pitch_rate_rad_s or 0.0,
            yaw_rate_rad_s or 0.0, n_dot_m_s, e_dot_m_s, d_dot_m_s, depth_m))

    def lq_ref(self, sysid: int, depth_m: float, pitch_rad: float, yaw_rad: float,
               u_m_s: float = 0.0, v_m_s: float = 0.0) -> None:
        """ROV_LQ_REF (north and east are not estimated onboard, so they go as NaN)."""
        self.endpoint.send(self.endpoint.mav.rov_lq_ref_encode(
            sysid, COMP_AUTOPILOT, math.nan, math.nan, depth_m, pitch_rad, yaw_rad, u_m_s,
            v_m_s))

    # ---- parameters ---------------------------------------------------------------------

    def param_request_list(self, sysid: int) -> None:
        """Ask for every parameter."""
        self.endpoint.send(self.endpoint.mav.param_request_list_encode(sysid, COMP_AUTOPILOT))

    def param_read(self, sysid: int, name: str) -> None:
        """Ask for one parameter by name."""
        self.endpoint.send(self.endpoint.mav.param_request_read_encode(
            sysid, COMP_AUTOPILOT, name.encode(), -1))

    def param_set(self, sysid: int, name: str, value: float) -> float:
        """Check ``value`` against the parameter's range, then send the PARAM_SET.

        Returns
        -------
        float
            The value sent.

        Raises
        ------
        ParamError
            When the value is refused here (out of range, not finite); nothing is sent.
        """
        state = self.fleet.add(sysid)
        value = state.params.check(name, value)
        self._param_set(state, name, value, self.now())
        return value

    def _param_set(self, state: VehicleState, name: str, value: float, now: float) -> None:
        state.params.sent(name, value, now)
        self.endpoint.send(self.endpoint.mav.param_set_encode(
            state.sysid, COMP_AUTOPILOT, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))


__all__ = ["GcsLink", "open_links", "DEFAULT_CONNECT", "ParamError", "MOTOR_RELAYS", "LAMPS"]
