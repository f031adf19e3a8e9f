"""The ROV MAVLink dialect: generated bindings and the protocol's constants.

`rovlink/dialect/rov.xml` is the one protocol definition.  pymavlink's generator
turns it into a Python module on first use; the module is cached under
``$ROV_CACHE_DIR`` (default ``~/.cache/rov``) keyed on a hash of the XML and of
pymavlink's version, so editing the XML regenerates it and nothing generated is
ever committed.  The firmware's C headers come from the same XML through
:func:`generate`, with ``language="C"``.

Use::

    from rovlink.protocol import mavlink   # the generated module
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import io
import math
import os
import re
import shutil
import struct
import sys
import tempfile
import time
import zlib
from pathlib import Path
from types import ModuleType
from xml.etree import ElementTree

import numpy as np

DIALECT_NAME = "rov"
DIALECT_XML = Path(__file__).with_name("dialect") / "rov.xml"

#: Board frame layout (documented in rov.xml): motor order and counts.
MOTOR_NAMES = ("T", "yf", "yr", "zf", "zr")
MOTOR_STOP_CODE = 127
#: Which relay bit powers which motor (T, yf, yr, zf, zr): relay 1 the main thruster, relay 2
#: the laterals, relay 3 the verticals (the board's wiring; the firmware's pin map agrees).
MOTOR_RELAY = (0, 1, 1, 2, 2)
N_PRESSURE = 2
N_BATTERY = 6


def pwm_of_code(code: float) -> float:
    """The PWM pulse, µs, that stands for motor ``code`` where MAVLink speaks PWM
    (MAV_CMD_DO_MOTOR_TEST takes it exactly; SERVO_OUTPUT_RAW sends :func:`pwm_us_of_code`):
    1500 + 400 (code - 127) / 128, so code 0 is 1103 µs, 127 is 1500 and 255 is 1900."""
    return 1500.0 + 400.0 * (code - MOTOR_STOP_CODE) / 128.0


def pwm_us_of_code(code: float) -> int:
    """:func:`pwm_of_code` rounded half up to whole µs, as SERVO_OUTPUT_RAW carries it."""
    return math.floor(pwm_of_code(code) + 0.5)


def code_of_pwm(pwm_us):
    """The motor code (0–255) nearest a PWM pulse of ``pwm_us`` µs, the inverse of
    :func:`pwm_of_code`, rounded half up and clipped; so ``code_of_pwm(pwm_us_of_code(c)) == c``
    (one code is 3.125 µs).  A scalar gives an ``int``, an array an array of floats."""
    code = np.clip(np.floor(MOTOR_STOP_CODE + (np.asarray(pwm_us, dtype=float) - 1500.0)
                            * 128.0 / 400.0 + 0.5), 0, 255)
    return int(code) if code.ndim == 0 else code

#: ROV_MOTOR_COMMAND's base fields in wire order (seq, code[5], relays, lamps): the 9 bytes its
#: ``check`` covers
_MOTOR_COMMAND_BASE = struct.Struct("<H5BBB")


def motor_command_check(seq: int, codes, relays: int, lamps: int) -> int:
    """ROV_MOTOR_COMMAND's ``check``: CRC-32 (IEEE 802.3, as :func:`zlib.crc32`) of its base
    fields' 9 bytes in wire order.  The board acts on a command only when it matches, so that
    corrupted traffic which passes the frame's CRC-16 by chance cannot move a motor
    (``docs/link.md`` gives the odds)."""
    return zlib.crc32(_MOTOR_COMMAND_BASE.pack(seq, *codes, relays, lamps))


def motor_command_ok(msg, check_bits: int = 32) -> bool:
    """Whether a decoded ROV_MOTOR_COMMAND's ``check`` matches its fields
    (:func:`motor_command_check`).

    ``check_bits`` < 32 compares only that many low bits: a weakened check, for the test that
    measures the false-accept rate ``docs/link.md`` predicts for it.  The boards use all 32."""
    mask = (1 << check_bits) - 1
    return not (msg.check ^ motor_command_check(msg.seq, msg.code, msg.relays, msg.lamps)) & mask


#: What the board's checks cover, in wire order: ROV_BOARD_ANALOG's base (time_usec,
#: pressure[2], leak, battery[6]: 26 bytes), RAW_IMU's (time_usec, the nine counts, id,
#: temperature: 29 bytes) and ROV_BOARD_STATUS's base (32 bytes)
_ANALOG_CHECKED = struct.Struct("<Q2HH6H")
_IMU_CHECKED = struct.Struct("<Q9hBh")
_STATUS_CHECKED = struct.Struct("<QIIIHH5BBBB")


def board_frame_check(time_usec: int, pressure, leak: int, battery, imu_counts,
                      imu_id: int, temperature: int) -> int:
    """ROV_BOARD_ANALOG's ``check``: CRC-32 (as :func:`zlib.crc32`) of its own fields and then
    those of the RAW_IMU that closes the same board frame (``docs/link.md``).

    Parameters
    ----------
    time_usec : int
        The frame's board time, µs (both messages carry it).
    pressure, leak, battery
        ROV_BOARD_ANALOG's ADC counts (2, 1 and 6 of them).
    imu_counts : sequence of 9 int
        RAW_IMU's xacc, yacc, zacc, xgyro, ygyro, zgyro, xmag, ymag, zmag.
    imu_id : int
        RAW_IMU's ``id`` (0).
    temperature : int
        RAW_IMU's ``temperature``, cdegC.
    """
    return _frame_crc(time_usec, pressure, leak, battery, time_usec, imu_counts, imu_id,
                      temperature)


def _frame_crc(analog_us: int, pressure, leak: int, battery, imu_us: int, imu_counts,
               imu_id: int, temperature: int) -> int:
    return zlib.crc32(_IMU_CHECKED.pack(imu_us, *imu_counts, imu_id, temperature),
                      zlib.crc32(_ANALOG_CHECKED.pack(analog_us, *pressure, leak, *battery)))


def board_frame_ok(analog, imu, check_bits: int = 32) -> bool:
    """Whether a RAW_IMU and the ROV_BOARD_ANALOG before it (None: none) are one board frame
    as the board sent it: the ANALOG's ``check`` matches both (:func:`board_frame_check`).

    ``check_bits`` < 32 compares only that many low bits (a weakened check, for tests)."""
    if analog is None:
        return False
    counts = (imu.xacc, imu.yacc, imu.zacc, imu.xgyro, imu.ygyro, imu.zgyro,
              imu.xmag, imu.ymag, imu.zmag)
    try:
        want = _frame_crc(analog.time_usec, analog.pressure, analog.leak, analog.battery,
                          imu.time_usec, counts, imu.id, imu.temperature)
    except struct.error:  # a field beyond its type's range: built by hand, never the board's
        return False
    return not (analog.check ^ want) & ((1 << check_bits) - 1)


def board_status_check(time_usec: int, loop_count: int, cmd_received: int, cmd_dropped: int,
                       last_seq: int, loop_hz: int, codes, relays: int, lamps: int,
                       tripped: int) -> int:
    """ROV_BOARD_STATUS's ``check``: CRC-32 of its 32 base payload bytes in wire order
    (the arguments are its fields, in that order)."""
    return zlib.crc32(_STATUS_CHECKED.pack(time_usec, loop_count, cmd_received, cmd_dropped,
                                           last_seq, loop_hz, *codes, relays, lamps, tripped))


def board_status_ok(msg) -> bool:
    """Whether a decoded ROV_BOARD_STATUS's ``check`` matches its fields."""
    try:
        want = board_status_check(msg.time_usec, msg.loop_count, msg.cmd_received,
                                  msg.cmd_dropped, msg.last_seq, msg.loop_hz, msg.code,
                                  msg.relays, msg.lamps, msg.watchdog_tripped)
    except struct.error:
        return False
    return msg.check == want


def board_status(mav, time_usec: int, loop_count: int, cmd_received: int, cmd_dropped: int,
                 last_seq: int, loop_hz: int, codes, relays: int, lamps: int, tripped: int):
    """A ROV_BOARD_STATUS from ``mav`` with its check (:func:`board_status_check`)."""
    codes = list(codes)
    fields = (time_usec, loop_count, cmd_received, cmd_dropped, last_seq, loop_hz, codes,
              relays, lamps, tripped)
    return mav.rov_board_status_encode(*fields, board_status_check(*fields))


class BoardFrames:
    """The board's frames as the autopilot takes them: a ROV_BOARD_ANALOG, then the RAW_IMU
    that closes the frame, taken only when the ANALOG's ``check`` covers both
    (:func:`board_frame_ok`).  The node and every log reader pair them through this, so a
    replay refuses the frames the node refused.

    Parameters
    ----------
    required : bool or None
        True (the autopilot): every frame is checked.  None (a log's reader): checked from the
        first ANALOG that carries a check; a log from before the check (its checks all 0) is
        read as it was flown, each RAW_IMU with the last ANALOG.

    Attributes
    ----------
    analog : ROV_BOARD_ANALOG or None
        The last one that arrived.
    refused : int
        RAW_IMUs that closed no whole frame: damage, or an ANALOG lost on the way.
    """

    def __init__(self, required: bool | None = True) -> None:
        self.required = required
        self.analog = None
        self.refused = 0

    def take_analog(self, msg) -> None:
        """Keep an ANALOG for the RAW_IMU that should follow it."""
        self.analog = msg
        if self.required is None and msg.check:
            self.required = True

    def close(self, imu) -> bool:
        """Whether ``imu`` closes a whole frame with :attr:`analog`; a refusal is counted."""
        if self.analog is not None and (not self.required or board_frame_ok(self.analog, imu)):
            return True
        self.refused += 1
        return False


#: ROV_STATUS.thrusters: each motor's two bits, from bit 0 in MOTOR_NAMES order
THRUSTER_STATES = ("ok", "weak", "dead", "reversed")


def thrusters_field(states) -> int:
    """ROV_STATUS.thrusters from one state per motor (of :data:`THRUSTER_STATES`)."""
    return sum(THRUSTER_STATES.index(s) << (2 * i) for i, s in enumerate(states))


def thruster_states(field: int) -> tuple[str, ...]:
    """Each motor's state (of :data:`THRUSTER_STATES`) from ROV_STATUS.thrusters."""
    return tuple(THRUSTER_STATES[(field >> (2 * i)) & 3] for i in range(len(MOTOR_NAMES)))


def motor_command(mav, seq: int, codes, relays: int, lamps: int):
    """An ROV_MOTOR_COMMAND from ``mav`` (``mav.rov_motor_command_encode``) with its check."""
    codes = list(codes)
    return mav.rov_motor_command_encode(seq, codes, relays, lamps,
                                        motor_command_check(seq, codes, relays, lamps))


#: MAVLink component ids used by this stack.
COMP_AUTOPILOT = 1  # MAV_COMP_ID_AUTOPILOT1
COMP_BOARD = 158  # MAV_COMP_ID_PERIPHERAL: the APM board (or its SITL stand-in)
COMP_GCS = 190  # MAV_COMP_ID_MISSIONPLANNER, what ground stations use

#: The real-time simulator reports falling behind the wall clock at most once in this many wall
#: seconds (``sitl.runner.RealtimeRunner``); the autopilot takes a report as the reason for a
#: silent board for twice as long (``autopilot.node``), so a lag that goes on keeps explaining.
SIM_LAG_REPORT_S = 5.0
#: The report's longest text: 50 characters less the ``"board: "`` the autopilot puts before
#: the board's texts when it forwards them.
SIM_LAG_TEXT_MAX = 43
_SIM_LAG_TEXT = re.compile(r"SITL (\d+\.\d) s late \((\d+)x\): machine too busy")


def sim_lag_text(late_s: float, overruns: int) -> str:
    """The simulator's STATUSTEXT when it fell behind real time (≤ :data:`SIM_LAG_TEXT_MAX`).

    Parameters
    ----------
    late_s : float
        The worst lateness since the last report, wall s behind the step's due time.
    overruns : int
        How many times it fell behind since the last report.

    Returns
    -------
    str
        ``"SITL 0.3 s late (2x): machine too busy"``.
    """
    late_s = min(max(late_s, 0.0), 999.9)
    return f"SITL {late_s:.1f} s late ({min(max(overruns, 1), 9999)}x): machine too busy"


#: Bytes in STATUSTEXT's text (char[50], without a NUL when full).
STATUSTEXT_LEN = 50


def statustext_bytes(text: str) -> bytes:
    """``text`` as STATUSTEXT's field takes it: UTF-8, cut to :data:`STATUSTEXT_LEN` bytes at the
    end of a character (the field would cut through one, which reads as garbage at the end).

    Parameters
    ----------
    text : str

    Returns
    -------
    bytes
        At most :data:`STATUSTEXT_LEN` bytes of valid UTF-8 (unencodable characters as "?").
    """
    raw = text.encode("utf-8", "replace")
    if len(raw) <= STATUSTEXT_LEN:
        return raw
    return raw[:STATUSTEXT_LEN].decode("utf-8", "ignore").encode("utf-8")  # drops a cut tail


def is_sim_lag_text(text: str) -> bool:
    """Whether a STATUSTEXT's text is the simulator's report of :func:`sim_lag_text`."""
    return _SIM_LAG_TEXT.fullmatch(text) is not None


def _common_xml_dir() -> Path:
    """Folder of the common.xml that ships with the installed pymavlink."""
    import pymavlink

    return Path(pymavlink.__file__).parent / "dialects" / "v20"


def _cache_dir() -> Path:
    root = os.environ.get("ROV_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "rov"
    )
    return Path(root)


def dialect_fingerprint() -> str:
    """A hash (hex) of the dialect XML, common.xml and pymavlink's version: what the generated
    bindings are keyed on, and what AUTOPILOT_VERSION reports as the custom version."""
    import pymavlink

    h = hashlib.sha256(DIALECT_XML.read_bytes())
    h.update(getattr(pymavlink, "__version__", "0").encode())
    h.update((_common_xml_dir() / "common.xml").read_bytes())
    return h.hexdigest()[:16]


def generate(out: Path | str, language: str = "Python3") -> Path:
    """Run pymavlink's mavgen on the dialect XML.

    Parameters
    ----------
    out : path
        For Python, the ``.py`` file to write; for C, the folder that receives
        the ``rov/`` and ``common/`` header folders.
    language : str
        ``"Python3"`` or ``"C"`` (mavgen's names); wire protocol is MAVLink 2.0.

    Returns
    -------
    Path
        What was written.
    """
    from pymavlink.generator import mavgen

    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="rov-mavgen-") as tmp:
        # mavgen resolves <include> beside the dialect, so lay the dialect next to
        # the common.xml family of the pymavlink in use.
        for name in ("common.xml", "standard.xml", "minimal.xml"):
            shutil.copy(_common_xml_dir() / name, tmp)
        xml = Path(tmp) / f"{DIALECT_NAME}.xml"
        shutil.copy(DIALECT_XML, xml)
        target = out.with_suffix("") if language.startswith("Python") else out
        opts = mavgen.Opts(str(target), wire_protocol="2.0", language=language, validate=True)
        chatter = io.StringIO()  # mavgen narrates every step on stdout
        with contextlib.redirect_stdout(chatter):
            ok = mavgen.mavgen(opts, [str(xml)])
        if not ok:
            raise RuntimeError(f"mavgen failed on {DIALECT_XML}:\n{chatter.getvalue()}")
    return out


#: Bindings of other dialect versions older than this are removed when a new one is made
#: (1.8 MB each; a younger one may belong to another checkout in use).
CACHE_KEEP_S = 30 * 24 * 3600.0


def _prune_cache(keep: Path) -> None:
    """Remove old generated bindings of other dialect versions beside ``keep``."""
    now = time.time()
    for old in keep.parent.glob(f"{DIALECT_NAME}_*.py"):
        try:
            if old != keep and now - old.stat().st_mtime > CACHE_KEEP_S:
                old.unlink()
        except OSError:  # gone already, or not ours to remove: harmless
            pass


def _load() -> ModuleType:
    path = _cache_dir() / f"{DIALECT_NAME}_{dialect_fingerprint()}.py"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        # Generate beside the final name, then rename: two processes starting at
        # once never import a half-written module.
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.py")
        generate(tmp)
        os.replace(tmp, path)
        _prune_cache(path)
    spec = importlib.util.spec_from_file_location(f"rovlink._mavlink_{DIALECT_NAME}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


mavlink = _load()

#: The dialect's version (rov.xml's <version>).  The autopilot's HEARTBEAT carries it in
#: mavlink_version (where common.xml's own is 3), so a tool reading a log knows which mode table
#: the log's custom_mode values belong to; logs from before version 4 say 3.
DIALECT_VERSION = int(ElementTree.parse(DIALECT_XML).getroot().findtext("version"))


def _entries(enum: str) -> dict:
    """The dialect's entries of ``enum`` by value, in the order of their values (as mavgen
    sorts them), without the ``*_ENUM_END`` that pymavlink adds."""
    return {value: entry for value, entry in mavlink.enums[enum].items()
            if not entry.name.endswith("_ENUM_END")}


#: Mode names by HEARTBEAT.custom_mode, from the dialect's ROV_CUSTOM_MODE enum
#: (ROV_MODE_ALT_HOLD → "ALT_HOLD"): ArduSub's numbers and names for the modes we share.
MODE_NAMES = {value: entry.name.removeprefix("ROV_MODE_")
              for value, entry in _entries("ROV_CUSTOM_MODE").items()}

#: What begins the dialect's description of a holding mode (a controller holds the attitude).
HOLDING_MARK = "Holding mode:"
#: The modes a controller holds, by the dialect (their descriptions begin with HOLDING_MARK):
#: they need a healthy estimate, and their name is said with the controller flying them.
HOLDING_MODES = frozenset(value for value, entry in _entries("ROV_CUSTOM_MODE").items()
                          if entry.description.startswith(HOLDING_MARK))

#: Controller names by ROV_STATUS.controller.
CONTROLLER_NAMES = {value: entry.name.removeprefix("ROV_CONTROLLER_")
                    for value, entry in _entries("ROV_CONTROLLER").items()}

#: Failsafe names by ROV_FAILSAFE bit, as the vehicle says them and stations show them: each
#: entry's description up to its first colon ("GCS lost").
FAILSAFE_NAMES = {value: entry.description.split(":", 1)[0]
                  for value, entry in _entries("ROV_FAILSAFE").items()}

#: Dialect versions 1-3 numbered the modes MANUAL 0, STABILIZE_DEC 1, STABILIZE_LQ 2,
#: SURFACE 3: each old number as today's (mode, controller).
MODES_BEFORE_V4 = {0: (mavlink.ROV_MODE_MANUAL, mavlink.ROV_CONTROLLER_MANUAL),
                   1: (mavlink.ROV_MODE_ALT_HOLD, mavlink.ROV_CONTROLLER_PID),
                   2: (mavlink.ROV_MODE_ALT_HOLD, mavlink.ROV_CONTROLLER_LQ),
                   3: (mavlink.ROV_MODE_SURFACE, mavlink.ROV_CONTROLLER_SURFACE)}


def dialect_version_of(heartbeat) -> int:
    """Which dialect version a vehicle's HEARTBEAT speaks: our autopilot (MAV_AUTOPILOT_GENERIC)
    says it in mavlink_version; any other autopilot (ArduSub says 3 there too) is taken as
    today's, so its modes are never read by our old table."""
    if heartbeat.autopilot == mavlink.MAV_AUTOPILOT_GENERIC:
        return int(heartbeat.mavlink_version)
    return DIALECT_VERSION


def current_mode(custom_mode: int, dialect_version: int) -> tuple[int, int | None]:
    """A custom_mode as today's mode number, and the controller it implies if it says one.

    Parameters
    ----------
    custom_mode : int
        HEARTBEAT.custom_mode or ROV_STATUS.mode as sent.
    dialect_version : int
        What :func:`dialect_version_of` says of the vehicle's HEARTBEAT (3 and older: the old
        table).

    Returns
    -------
    (int, int or None)
        Today's ROV_CUSTOM_MODE (an unknown number is returned as it is) and, for old logs, the
        ROV_CONTROLLER the old mode named; None when the mode does not say.
    """
    if dialect_version <= 3 and custom_mode in MODES_BEFORE_V4:
        return MODES_BEFORE_V4[custom_mode]
    return int(custom_mode), None


def mode_name(mode: int, controller: int | None = None) -> str:
    """Today's name of mode ``mode`` (``"ALT_HOLD"``), or ``"mode N"`` for an unknown one; with
    the ``controller`` (ROV_CONTROLLER) in the modes a controller holds: ``"ALT_HOLD LQ"``."""
    name = MODE_NAMES.get(int(mode), f"mode {int(mode)}")
    if mode in HOLDING_MODES and controller in CONTROLLER_NAMES:
        return f"{name} {CONTROLLER_NAMES[controller]}"
    return name


if __name__ == "__main__":  # `python -m rovlink.protocol C DIR`: what the firmware's Makefile runs
    if len(sys.argv) != 3 or sys.argv[1] not in ("C", "Python3"):
        sys.exit("usage: python -m rovlink.protocol C|Python3 OUT (or: rov mavgen --help)")
    generate(sys.argv[2], sys.argv[1])
