"""The motor test: one thruster at a chosen code for a few seconds (MAV_CMD_DO_MOTOR_TEST).

What a ground station sends (``common.xml``; QGroundControl's Motors page, MAVProxy's
``motortest MOTOR TYPE VALUE TIMEOUT [COUNT]``, ``rov gcs``'s Setup tab):

======  ===================  =====================================================================
param   meaning              accepted here
======  ===================  =====================================================================
1       motor instance       1..5 = T, yf, yr, zf, zr (ArduPilot numbers motors from 1)
2       throttle type        MOTOR_TEST_THROTTLE_PERCENT (0) or MOTOR_TEST_THROTTLE_PWM (1);
                             PILOT (2) and COMPASS_CAL (3) are refused as unsupported (there is
                             no RC transmitter; the motors' compass interference is fitted
                             offline, ``estimator.calibration.fit_motor_interference``)
3       throttle value       percent: -100..100 % of the code range from the stop (100 → code
                             255, -100 → code 0; common.xml's 0..100 is the forward half, these
                             thrusters also run backwards); PWM: 1100..1900 µs, read as
                             SERVO_OUTPUT_RAW writes codes, PWM = 1500 + 400 (code - 127) / 128,
                             so any code can be asked exactly.  A value that gives the stop code
                             (0 %, PWM 1500 or 0) stops a running test.
4       timeout, s           how long each motor runs: 0 < t ≤ :data:`MAX_RUN_S`
5       motor count          0 or 1: one motor; n > 1: motors param1 … param1 + n - 1 in turn,
                             each for the timeout
6       test order           DEFAULT (0), SEQUENCE (1) or BOARD (2): the same numbering here
======  ===================  =====================================================================

**What "confirmed by the GCS" means here.**  MAVLink has no confirmation for this command (the
COMMAND_LONG ``confirmation`` field is a retry counter), so the vehicle takes as confirmed a
MAV_CMD_DO_MOTOR_TEST that comes from a system whose GCS HEARTBEAT it has heard within
FS_GCS_TIMEOUT, while it is disarmed, not calibrating and with no failsafe active; the
station's own confirmation (``rov gcs``'s tick box, QGroundControl's slider) is the operator's
side of it.  The test stops — every motor at 127 again, said in a STATUSTEXT — when its time is
up, when that GCS's heartbeats stop for FS_GCS_TIMEOUT, when arming is asked, when any failsafe
rises, on MAV_CMD_DO_FLIGHTTERMINATION, and on a second motor-test command that gives the stop
code or is refused.  A second valid command replaces the test running (a station may repeat it
to keep a motor turning; each run is still at most :data:`MAX_RUN_S`).

While it runs, the tested motor's relay (:data:`rovlink.protocol.MOTOR_RELAY`) is powered and
every other motor gets the stop code, 127; the node's last step applies ``MOTn_DIRECTION`` to
the test's code as to every mode's (:class:`control.allocation.MotorDirections`), so "code 160"
pushes along the thruster's direction in the vehicle file whichever way it is wired.
STATUSTEXTs say "motor test: T at code 160 for 3 s" at the start of each motor and "motor test
done" at the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from autopilot.failsafe import Failsafes
from autopilot.frame import FrameStepper
from rovcore.params import ParamRegistry
from rovlink.protocol import (
    FAILSAFE_NAMES,
    MOTOR_NAMES,
    MOTOR_RELAY,
    MOTOR_STOP_CODE,
    code_of_pwm,
    mavlink,
)

MAX_RUN_S = 10.0  #: the longest one motor runs per command, s
PWM_MIN_US, PWM_MAX_US = 1100.0, 1900.0  #: the PWM range taken (code 0 is 1103 µs, 255 1900)
PERCENT_MAX = 100.0
ACCEPTED, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
_ORDERS = (mavlink.MOTOR_TEST_ORDER_DEFAULT, mavlink.MOTOR_TEST_ORDER_SEQUENCE,
           mavlink.MOTOR_TEST_ORDER_BOARD)
_UNSUPPORTED_TYPES = {mavlink.MOTOR_TEST_THROTTLE_PILOT: "PILOT",
                      mavlink.MOTOR_TEST_COMPASS_CAL: "COMPASS_CAL"}


def code_of_throttle(throttle_type: int, value: float) -> int:
    """The motor code (0–255, 127 stop) a throttle of ``throttle_type`` asks for (module
    docstring); the value must already be within its range.  A PWM is read by
    :func:`rovlink.protocol.code_of_pwm`, so a station can ask for any code exactly."""
    if throttle_type == mavlink.MOTOR_TEST_THROTTLE_PWM:
        return code_of_pwm(value)
    span = 128.0 if value >= 0 else 127.0  # codes above, below the stop
    code = MOTOR_STOP_CODE + value / PERCENT_MAX * span
    return max(0, min(255, math.floor(code + 0.5)))


class MotorTestNode(Protocol):
    """What a motor test reads and uses of the node."""

    t_s: float  #: board time of the last frame, s
    armed: bool
    failsafes: Failsafes  #: its ``active`` bits refuse a test
    stations_heard_s: dict[int, float]  #: system id → board s of its last HEARTBEAT
    params: ParamRegistry  #: FS_GCS_TIMEOUT
    stepper: FrameStepper  #: its ``directions`` wire the test's code as every other code

    @property
    def calibrating(self) -> bool: ...

    def statustext(self, text: str, severity: int = ...) -> None: ...


@dataclass
class Run:
    """The motor test running: which motor, at which code, until when."""

    motor: int  #: index, 0 = T
    code: int  #: in the vehicle file's sense (before MOTn_DIRECTION)
    run_s: float  #: how long each motor runs, s
    until_s: float  #: board time this motor stops, s
    gcs_sysid: int  #: the station that asked: its heartbeats keep the test going
    then: list[int] = field(default_factory=list)  #: motors still to run, in turn


class MotorTest:
    """MAV_CMD_DO_MOTOR_TEST for the node (module docstring).

    Parameters
    ----------
    node : MotorTestNode
        What it reads and uses of the node.
    """

    def __init__(self, node: MotorTestNode) -> None:
        self.node = node
        self.run: Run | None = None
        #: the commands it answers, for the node's COMMAND_LONG dispatch
        self.commands = {mavlink.MAV_CMD_DO_MOTOR_TEST: self.command}

    @property
    def running(self) -> bool:
        """Whether a motor is being tested now."""
        return self.run is not None

    # ---- the command ---------------------------------------------------------------------

    def command(self, msg) -> tuple[int, str]:
        """Answer one MAV_CMD_DO_MOTOR_TEST; return (MAV_RESULT, reason for a refusal)."""
        result, reason = self._command(msg)
        if result != ACCEPTED and self.run is not None:
            self.stop("a refused motor-test command")
        return result, reason

    def _command(self, msg) -> tuple[int, str]:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6)
        if not all(math.isfinite(v) for v in p):
            return DENIED, "motor test: a parameter is not finite"
        instance, kind, value, run_s, count, order = p
        if kind in _UNSUPPORTED_TYPES:
            return UNSUPPORTED, f"motor test: {_UNSUPPORTED_TYPES[kind]} throttle unsupported"
        if kind not in (mavlink.MOTOR_TEST_THROTTLE_PERCENT, mavlink.MOTOR_TEST_THROTTLE_PWM):
            return DENIED, f"motor test: no throttle type {kind:g}; 0 percent, 1 PWM"
        n = len(MOTOR_NAMES)
        if instance != int(instance) or not 1 <= instance <= n:
            return DENIED, f"motor test: no motor {instance:g}; motors are 1-{n}"
        if order not in _ORDERS:
            return DENIED, f"motor test: no test order {order:g}; 0, 1 or 2"
        first, motors = int(instance) - 1, max(1, int(count))
        if count != int(count) or count < 0 or first + motors > n:
            return DENIED, f"motor test: {count:g} motors from motor {instance:g}: past motor {n}"
        pwm = kind == mavlink.MOTOR_TEST_THROTTLE_PWM
        if pwm and value == 0.0:
            code = MOTOR_STOP_CODE  # "throttle 0" stops, whatever the type
        elif pwm and not PWM_MIN_US <= value <= PWM_MAX_US:
            return DENIED, f"motor test: PWM {value:g} not in 1100-1900 us"
        elif not pwm and not -PERCENT_MAX <= value <= PERCENT_MAX:
            return DENIED, f"motor test: {value:g} % not in -100..100 %"
        else:
            code = code_of_throttle(int(kind), value)
        if code == MOTOR_STOP_CODE:
            if self.run is not None:
                self.stop("by the GCS")
            return ACCEPTED, ""
        if not 0.0 < run_s <= MAX_RUN_S:
            return DENIED, f"motor test: timeout {run_s:g} s; give 0 < t <= {MAX_RUN_S:g} s"
        return self._start(msg.get_srcSystem(), first, motors, code, run_s)

    def _start(self, sysid: int, first: int, motors: int, code: int,
               run_s: float) -> tuple[int, str]:
        node = self.node
        if node.armed:
            return DENIED, "motor test: disarm first"
        if node.calibrating:
            return TEMPORARILY_REJECTED, "motor test: wait for the calibration to end"
        if node.failsafes.active:
            return DENIED, f"motor test refused: {_failsafe_words(node.failsafes.active)}"
        if self._gcs_age_s(sysid) > node.params["FS_GCS_TIMEOUT"]:
            return DENIED, f"motor test: no heartbeat from GCS {sysid}"
        self.run = Run(first, code, run_s, node.t_s + run_s, sysid,
                       list(range(first + 1, first + motors)))
        self._say_start()
        return ACCEPTED, ""

    # ---- every frame ---------------------------------------------------------------------

    def output(self) -> tuple[list[int], int] | None:
        """This frame's (codes, relays) while a test runs, else None (call it every frame,
        after the failsafes have been updated)."""
        run, node = self.run, self.node
        if run is None:
            return None
        if node.armed:
            self.stop("armed")
            return None
        if node.failsafes.active:
            self.stop(_failsafe_words(node.failsafes.active))
            return None
        if self._gcs_age_s(run.gcs_sysid) > node.params["FS_GCS_TIMEOUT"]:
            self.stop(f"GCS {run.gcs_sysid} went silent")
            return None
        if node.t_s >= run.until_s:
            if not run.then:
                self.run = None
                node.statustext("motor test done", mavlink.MAV_SEVERITY_INFO)
                return None
            run.motor = run.then.pop(0)
            run.until_s = node.t_s + run.run_s
            self._say_start()
        codes = [MOTOR_STOP_CODE] * len(MOTOR_NAMES)
        codes[run.motor] = run.code
        return codes, 1 << MOTOR_RELAY[run.motor]

    def stop(self, reason: str) -> None:
        """Stop a running test at once (every motor at the stop code), saying why."""
        if self.run is not None:
            self.run = None
            self.node.statustext(f"motor test stopped: {reason}"[:50],
                                 mavlink.MAV_SEVERITY_WARNING)

    # ---- helpers -------------------------------------------------------------------------

    def _gcs_age_s(self, sysid: int) -> float:
        """Board seconds since a GCS HEARTBEAT from any component of system ``sysid``."""
        node = self.node
        return node.t_s - node.stations_heard_s.get(sysid, -math.inf)

    def _say_start(self) -> None:
        run, node = self.run, self.node
        name = MOTOR_NAMES[run.motor]
        wire = node.stepper.directions.wire([run.code if i == run.motor else MOTOR_STOP_CODE
                                             for i in range(len(MOTOR_NAMES))])[run.motor]
        reversed_ = f" (reversed: {wire})" if wire != run.code else ""
        node.statustext(f"motor test: {name} at code {run.code} for {run.run_s:g} s{reversed_}",
                        mavlink.MAV_SEVERITY_NOTICE)


def _failsafe_words(active: int) -> str:
    """The names of the active failsafes, for a STATUSTEXT."""
    return ", ".join(f"FAILSAFE {name}" for flag, name in FAILSAFE_NAMES.items() if active & flag)
