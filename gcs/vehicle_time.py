"""Where a vehicle's message belongs on the station's clock: when the vehicle sent it.

A message is *read* when the station's poll takes it from the link (its arrival time), which is
the right clock for the link's liveness (NO LINK, LINK LOST) but not for what the message says:
after the station stood still for 3 s, every message that waited in the buffers is read in the
same poll.  Shown at that time, 3 s of attitude would be one vertical line in the plots and a
leak would seem to begin when the station woke.  So every message is *placed* at the vehicle's
own time of it, mapped onto the station's clock (:class:`VehicleClock`):

- the vehicle's messages carry its boot clock (:data:`TIME_FIELDS`: ``time_boot_ms`` or
  ``time_usec``); ``arrival − vehicle time`` is the clock offset plus how long the message was
  on the way.  The smallest such difference is the offset of a message that came at once, so
  the estimate is the smallest difference seen, and a message's place is its vehicle time plus
  that offset: never later than its arrival, and exactly its arrival when it came at once;
- the estimate may also rise, as a vehicle's clock that runs slow (a loaded simulator, a cheap
  crystal) needs: over every :data:`BLOCK_S` of vehicle time the estimate moves up to that
  block's smallest difference — but only if the block's messages arrived spread over at least
  half its vehicle time (what waited in a buffer arrives all at once, however long it took
  the vehicle to send it) and the rise is at most :data:`MAX_RISE_S` (a block that came late
  as a whole is a stall of the station or the link, not drift).  Blocks that arrived spread
  but rose too far, for :data:`STEP_S` of vehicle time on end, are taken after all: the
  vehicle's clock stepped, or the link holds its messages that much longer now (until then
  they are shown late, and the top bar says so);
- when the vehicle's time goes back by more than :data:`RESTART_S` its clock began again (it
  restarted): the estimate starts afresh;
- a message without a time of its own (HEARTBEAT, STATUSTEXT, BATTERY_STATUS, a command's
  answer, a camera's message) is placed where the vehicle's last timed message was, moved on by
  how much later it arrived: a STATUSTEXT that waited in a buffer behind a leak's ROV_STATUS
  is placed with it, and a vehicle that sends only heartbeats is placed at their arrival.

Everything here is a function of the messages and their arrival times alone, so a tlog (whose
records carry the arrival times) played back gives the same places as the live station did.
The times are compared in whole microseconds, the tlog's resolution, as integers: in floats,
two differences equal to the microsecond could compare one way live and the other way in a
playback (whose times count from another start), and the blocks then split elsewhere.
"""

from __future__ import annotations

import math

#: Messages whose field is the vehicle's boot clock: name → (field, seconds per unit).
#: SERVO_OUTPUT_RAW's time_usec is left out: it is 32 bits and wraps every 71.6 minutes.
TIME_FIELDS = {
    "ATTITUDE": ("time_boot_ms", 1e-3),
    "ATTITUDE_QUATERNION": ("time_boot_ms", 1e-3),
    "LOCAL_POSITION_NED": ("time_boot_ms", 1e-3),
    "GLOBAL_POSITION_INT": ("time_boot_ms", 1e-3),
    "SCALED_PRESSURE": ("time_boot_ms", 1e-3),
    "SCALED_PRESSURE2": ("time_boot_ms", 1e-3),
    "DISTANCE_SENSOR": ("time_boot_ms", 1e-3),
    "NAMED_VALUE_FLOAT": ("time_boot_ms", 1e-3),
    "SYSTEM_TIME": ("time_boot_ms", 1e-3),
    "RAW_IMU": ("time_usec", 1e-6),
    "ROV_STATE": ("time_usec", 1e-6),
    "ROV_STATUS": ("time_usec", 1e-6),
}
#: Vehicle time over which the offset estimate may rise to the smallest difference seen, s.
#: A clock that loses a fraction f of real time is placed up to 2 f × BLOCK_S late (the
#: estimate is the smallest of the last block, whose first message is the least late).
BLOCK_S = 0.25
#: A block whose smallest difference is more than this above the estimate came late as a whole
#: (a stall) and does not raise it, s.  With BLOCK_S it bounds the drift followed: a clock at
#: half of real time or faster.
MAX_RISE_S = 0.25
#: Blocks that arrived spread but rose more than MAX_RISE_S, for this much vehicle time on
#: end, are a step of the vehicle's clock (or a link that now holds every message longer),
#: taken, s.  What waited in a buffer does not count: it arrives all at once.
STEP_S = 2.0
#: The vehicle's time going back by more than this is a restart of its clock, s.
RESTART_S = 1.0


def vehicle_time_s(msg) -> float | None:
    """The vehicle's boot-clock time in ``msg`` (s), or None when it carries none."""
    field = TIME_FIELDS.get(msg.get_type())
    if field is None:
        return None
    value = getattr(msg, field[0], None)
    if not isinstance(value, int) or value <= 0:  # 0: the sender has no clock to give
        return None
    return value * field[1]


def _us(t_s: float) -> int:
    """A time in whole microseconds (exact for a tlog's stamps and the vehicles' clocks)."""
    return round(t_s * 1e6)


_BLOCK_US, _MAX_RISE_US, _STEP_US, _RESTART_US = (_us(x) for x in (BLOCK_S, MAX_RISE_S, STEP_S,
                                                                    RESTART_S))


class VehicleClock:
    """One vehicle's time on the station's clock (module docstring).

    Attributes
    ----------
    restarts : int
        Times the vehicle's clock began again.
    """

    def __init__(self) -> None:
        self.reset()

    @property
    def offset_s(self) -> float | None:
        """The estimate of station time − vehicle time, s (None before the first timed
        message)."""
        return None if self._offset is None else self._offset * 1e-6

    def reset(self) -> None:
        """Forget everything (a replay from the start)."""
        self._offset: int | None = None  #: station − vehicle time, µs
        self.restarts = 0
        self._latest_vt: int | None = None  #: the newest vehicle time since the clock began, µs
        self._block_start_vt = 0
        self._block_start_arrival = 0
        self._block_min: int | None = None  #: the block's smallest difference, µs
        self._refused_since_vt: int | None = None
        self._placed: int | None = None  #: where the last timed message was placed, µs
        self._arrived: int | None = None  #: when it arrived, µs

    def place(self, vehicle_s: float | None, arrival_s: float) -> float:
        """Where a message that arrived at ``arrival_s`` (station time, s) belongs, given its
        vehicle time ``vehicle_s`` (s; None for a message without one)."""
        a = _us(arrival_s)
        if vehicle_s is None or not math.isfinite(vehicle_s):
            if self._placed is None:
                return a * 1e-6
            return min(a, self._placed + max(0, a - self._arrived)) * 1e-6
        v = _us(vehicle_s)
        d = a - v
        if self._offset is None or v < self._latest_vt - _RESTART_US:
            if self._offset is not None:
                self.restarts += 1
            self._offset, self._latest_vt = d, v
            self._new_block(v, a)
            self._refused_since_vt = None
        elif d <= self._offset:  # came at once, or the vehicle's clock runs fast: follow down
            self._offset = d
            self._new_block(v, a)
        else:
            self._block_min = d if self._block_min is None else min(self._block_min, d)
            if v - self._block_start_vt >= _BLOCK_US:
                self._end_block(v, a)
        self._latest_vt = max(self._latest_vt, v)
        placed = min(a, v + self._offset)
        self._placed, self._arrived = placed, a
        return placed * 1e-6

    def _new_block(self, vehicle_us: int, arrival_us: int) -> None:
        self._block_start_vt, self._block_start_arrival = vehicle_us, arrival_us
        self._block_min = None

    def _end_block(self, vehicle_us: int, arrival_us: int) -> None:
        spread = 2 * (arrival_us - self._block_start_arrival) >= vehicle_us - self._block_start_vt
        if not spread:
            pass  # what waited in a buffer, read at once: not the clock's doing
        elif self._block_min - self._offset <= _MAX_RISE_US:
            self._offset = self._block_min  # drift: the vehicle's clock runs slow
            self._refused_since_vt = None
        elif self._refused_since_vt is None:
            self._refused_since_vt = self._block_start_vt  # late as a whole: a stall, or...
        elif vehicle_us - self._refused_since_vt >= _STEP_US:
            self._offset = self._block_min  # ...late for STEP_S on end: a step
            self._refused_since_vt = None
        self._new_block(vehicle_us, arrival_us)
