"""The dialect: generated bindings, free message ids, and C headers from the same XML."""

import re
import shutil
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

from rovlink import protocol
from rovlink.protocol import mavlink


def dialect_ids() -> set[int]:
    return {int(i) for i in re.findall(r'<message id="(\d+)"', protocol.DIALECT_XML.read_text())}


def test_bindings_know_the_dialect_and_common():
    assert mavlink.MAVLINK_MSG_ID_ROV_MOTOR_COMMAND in dialect_ids()
    assert mavlink.MAVLINK_MSG_ID_HEARTBEAT == 0  # common.xml came in through <include>
    assert mavlink.MAV_TYPE_SUBMARINE == 12
    assert mavlink.ROV_MODE_SURFACE == 9


def test_our_modes_have_ardusubs_numbers_as_pymavlink_names_them():
    """pymavlink (so MAVProxy, mavlogdump, MAVExplorer) names a submarine's custom_mode by
    ArduSub's table: each of our modes must be there under its own name."""
    from pymavlink import mavutil

    assert protocol.MODE_NAMES == {0: "STABILIZE", 2: "ALT_HOLD", 9: "SURFACE", 19: "MANUAL"}
    for number, name in protocol.MODE_NAMES.items():
        assert mavutil.mode_mapping_sub[number] == name
    assert protocol.DIALECT_VERSION == 4


def test_logs_of_dialect_version_3_are_read_by_the_old_table():
    old = {m: protocol.current_mode(m, 3) for m in range(4)}
    assert old == {0: (19, 0), 1: (2, 1), 2: (2, 2), 3: (9, 3)}
    assert protocol.current_mode(19, 4) == (19, None) and protocol.current_mode(1, 4) == (1, None)
    assert protocol.mode_name(2, mavlink.ROV_CONTROLLER_LQ) == "ALT_HOLD LQ"
    assert protocol.mode_name(19, mavlink.ROV_CONTROLLER_LQ) == "MANUAL"
    assert protocol.mode_name(7) == "mode 7"
    ardusub = mavlink.MAVLink_heartbeat_message(12, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0, 3)
    ours_v3 = mavlink.MAVLink_heartbeat_message(12, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0, 3)
    assert protocol.dialect_version_of(ardusub) == 4 and protocol.dialect_version_of(ours_v3) == 3


def test_the_dialect_says_which_modes_hold_and_what_each_failsafe_is_called():
    """rov.xml alone: a holding mode's description begins "Holding mode:", a failsafe's with
    its name (the words of the node's STATUSTEXTs, which the stations show too)."""
    assert protocol.HOLDING_MODES == {mavlink.ROV_MODE_STABILIZE, mavlink.ROV_MODE_ALT_HOLD}
    assert protocol.mode_name(mavlink.ROV_MODE_STABILIZE, mavlink.ROV_CONTROLLER_PID) == \
        "STABILIZE PID"
    assert protocol.mode_name(mavlink.ROV_MODE_SURFACE, mavlink.ROV_CONTROLLER_SURFACE) == \
        "SURFACE"
    assert protocol.FAILSAFE_NAMES == {
        mavlink.ROV_FS_GCS_LOST: "GCS lost", mavlink.ROV_FS_PILOT_LOST: "pilot input lost",
        mavlink.ROV_FS_LEAK: "LEAK", mavlink.ROV_FS_BATT_LOW: "battery low",
        mavlink.ROV_FS_BATT_CRIT: "battery critical",
        mavlink.ROV_FS_EST_UNHEALTHY: "estimator unhealthy",
        mavlink.ROV_FS_BOARD_SILENT: "board silent"}
    bits = [v for v, e in mavlink.enums["ROV_FAILSAFE"].items() if e.name.startswith("ROV_FS_")]
    assert list(protocol.FAILSAFE_NAMES) == bits


#: Messages of ArduPilot's dialect that this one defines as ArduPilot does (so stock ground
#: stations read them): the only ids it may share with a shipped dialect.
BORROWED = {"MAG_CAL_PROGRESS": "ardupilotmega"}


def test_dialect_ids_clash_with_no_shipped_dialect():
    """The project's own messages (46000-46099) are unused by every dialect pymavlink ships;
    a message borrowed from ArduPilot is the same message there, byte for byte on the wire
    (its CRC extra covers the name, the field types and names)."""
    import importlib

    import pymavlink

    shipped = set()
    for xml in (Path(pymavlink.__file__).parent / "dialects" / "v20").glob("*.xml"):
        shipped |= {int(i) for i in re.findall(r'<message id="(\d+)"', xml.read_text())}
    borrowed = {getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in BORROWED}
    own = dialect_ids() - borrowed
    assert own and all(46000 <= i <= 46099 for i in own) and not own & shipped
    for name, dialect in BORROWED.items():
        theirs = importlib.import_module(f"pymavlink.dialects.v20.{dialect}")
        cls = f"MAVLink_{name.lower()}_message"
        assert getattr(mavlink, cls).crc_extra == getattr(theirs, cls).crc_extra
        assert getattr(mavlink, cls).fieldnames == getattr(theirs, cls).fieldnames
    ardupilot = importlib.import_module("pymavlink.dialects.v20.ardupilotmega")
    for command in ("MAV_CMD_DO_START_MAG_CAL", "MAV_CMD_DO_ACCEPT_MAG_CAL",
                    "MAV_CMD_DO_CANCEL_MAG_CAL"):
        assert getattr(mavlink, command) == getattr(ardupilot, command)


def test_motor_command_round_trip():
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = tx.rov_motor_command_encode(65535, [0, 127, 255, 1, 254], 0b101, 0b10).pack(tx)
    (msg,) = mavlink.MAVLink(None).parse_buffer(frame)
    assert (msg.seq, list(msg.code), msg.relays, msg.lamps) == (65535, [0, 127, 255, 1, 254], 5, 2)


def test_a_motor_command_carries_the_crc32_of_its_fields():
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    msg = protocol.motor_command(tx, 513, [0, 127, 255, 1, 254], 0b101, 0b10)
    # zlib.crc32 of the 9 base bytes in wire order: seq little-endian, codes, relays, lamps
    assert msg.check == zlib.crc32(bytes([1, 2, 0, 127, 255, 1, 254, 5, 2]))
    (back,) = mavlink.MAVLink(None).parse_buffer(msg.pack(tx))
    assert protocol.motor_command_ok(back)
    back.code[2] = 254  # what one flipped bit in the payload would do
    assert not protocol.motor_command_ok(back)


def import_protocol(cache_dir: Path) -> None:
    """Import rovlink.protocol in a fresh interpreter whose bindings cache is ``cache_dir``."""
    import os
    import sys

    root = Path(protocol.__file__).resolve().parents[1]
    env = dict(os.environ, ROV_CACHE_DIR=str(cache_dir), PYTHONPATH=str(root))
    subprocess.run([sys.executable, "-c", "import rovlink.protocol"], env=env, check=True,
                   timeout=120)


def test_cache_is_keyed_on_the_xml(tmp_path, monkeypatch):
    """The bindings are the cache's file named by the dialect's fingerprint, which any edit
    of the XML changes: editing it is enough for the next import to generate them anew."""
    import_protocol(tmp_path)
    assert [f.name for f in tmp_path.glob("rov_*.py")] == [
        f"rov_{protocol.dialect_fingerprint()}.py"]
    xml = tmp_path / "rov.xml"
    xml.write_text(protocol.DIALECT_XML.read_text())
    monkeypatch.setattr(protocol, "DIALECT_XML", xml)
    before = protocol.dialect_fingerprint()
    xml.write_text(xml.read_text().replace("ROV_LAMP_2", "ROV_LAMP_TWO"))
    assert protocol.dialect_fingerprint() != before


C_PROGRAM = r"""
#include <stdio.h>
#include "rov/mavlink.h"
int main(void) {
    uint8_t codes[5] = {10, 127, 200, 0, 255};
    mavlink_message_t msg;
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    mavlink_msg_rov_motor_command_pack(1, 1, &msg, 4242, codes, 3, 1, 0x89ABCDEF);
    uint16_t n = mavlink_msg_to_send_buffer(buf, &msg);
    for (uint16_t i = 0; i < n; i++) printf("%02x", buf[i]);
    printf("\n");
    /* and decode what Python sent us on stdin (hex) */
    unsigned int byte; mavlink_status_t st; mavlink_message_t in; mavlink_rov_board_status_t s;
    while (scanf("%2x", &byte) == 1) {
        if (mavlink_parse_char(MAVLINK_COMM_0, (uint8_t)byte, &in, &st)
            && in.msgid == MAVLINK_MSG_ID_ROV_BOARD_STATUS) {
            mavlink_msg_rov_board_status_decode(&in, &s);
            printf("%u %u %u\n", s.loop_count, s.cmd_dropped, s.code[4]);
        }
    }
    return 0;
}
"""


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_c_headers_from_the_same_xml_interoperate(tmp_path: Path):
    protocol.generate(tmp_path / "include", language="C")
    src = tmp_path / "t.c"
    src.write_text(C_PROGRAM)
    exe = tmp_path / "t"
    subprocess.run(["gcc", "-Wall", "-I", str(tmp_path / "include"), "-o", str(exe), str(src)],
                   check=True, capture_output=True)
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=158)
    status = tx.rov_board_status_encode(1, 123456, 9, 7, 4242, 100, [127, 127, 127, 127, 201],
                                        7, 0, 0)
    out = subprocess.run([str(exe)], input=status.pack(tx).hex(), capture_output=True, text=True,
                         check=True).stdout.split("\n")
    (msg,) = mavlink.MAVLink(None).parse_buffer(bytes.fromhex(out[0]))
    assert msg.get_type() == "ROV_MOTOR_COMMAND"
    assert (msg.seq, list(msg.code), msg.relays, msg.lamps) == (4242, [10, 127, 200, 0, 255], 3, 1)
    assert msg.check == 0x89ABCDEF
    assert out[1] == "123456 7 201"


def test_old_bindings_of_other_dialect_versions_are_pruned(tmp_path):
    """Making new bindings removes those of other dialect versions older than CACHE_KEEP_S,
    and nothing else."""
    import os
    import time

    old, young, other = (tmp_path / "rov_old.py", tmp_path / "rov_young.py",
                         tmp_path / "notes.py")
    for f in (old, young, other):
        f.write_text("# bindings\n")
    stale = time.time() - protocol.CACHE_KEEP_S - 60
    os.utime(old, (stale, stale))
    os.utime(other, (stale, stale))
    import_protocol(tmp_path)
    assert not old.exists()
    assert young.exists() and other.exists()
    assert (tmp_path / f"rov_{protocol.dialect_fingerprint()}.py").exists()


def test_statustext_bytes_cut_at_50_bytes_between_characters():
    from rovlink.protocol import STATUSTEXT_LEN, statustext_bytes

    assert STATUSTEXT_LEN == 50
    assert statustext_bytes("depth hold") == b"depth hold"
    assert statustext_bytes("x" * 60) == b"x" * 50
    assert statustext_bytes("x" * 49 + "é") == b"x" * 49  # not half of the é
    assert statustext_bytes("€" * 20).decode() == "€" * 16  # 48 bytes of 3-byte characters


def test_every_message_of_the_vehicles_own_is_in_the_protocol_overview():
    """docs/vehicle.md §7 lists each ROV_* message of the dialect (the tlog-only ones too), and
    says the board link carries the real-time SITL's STATUSTEXT and the stations TIMESYNC."""
    from xml.etree import ElementTree

    from rovlink.protocol import DIALECT_XML

    doc = (Path(__file__).parents[2] / "docs" / "vehicle.md").read_text()
    overview = doc[doc.index("## 7. Board protocol"):doc.index("## 8. ")]
    names = [m.get("name") for m in ElementTree.parse(DIALECT_XML).iter("message")]
    ours = [n for n in names if n.startswith("ROV_")]
    assert len(ours) >= 12
    missing = [n for n in ours if f"`{n}`" not in overview]
    assert not missing, f"not in docs/vehicle.md §7: {missing}"
    rows = {line.split("|")[1].strip(): line for line in overview.splitlines()
            if line.startswith("| `")}
    assert "real-time SITL" in rows["`STATUSTEXT`"] and "board → PC" in rows["`STATUSTEXT`"]
    assert "board time" in rows["`TIMESYNC`"]


# ---- the board's checks (docs/link.md) ---------------------------------------------------------

_MAV = mavlink.MAVLink(None, 1, protocol.COMP_BOARD)


def _board_frame(t_us: int, acc_x: int = 0, check_xor: int = 0):
    """A board frame as the board sends it: (ANALOG, RAW_IMU); ``check_xor`` damages the check."""
    counts = (acc_x, 0, -8192, 1, 2, 3, 300, 30, 950)
    pressure, battery = [200, 210], [800] * 6
    check = protocol.board_frame_check(t_us, pressure, 10, battery, counts, 0, 2500)
    analog = _MAV.rov_board_analog_encode(t_us, pressure, 10, battery, check ^ check_xor)
    return analog, _MAV.raw_imu_encode(t_us, *counts, 0, 2500)


def test_a_board_frame_is_taken_only_whole_and_as_sent():
    analog, imu = _board_frame(10_000)
    assert protocol.board_frame_ok(analog, imu)
    assert not protocol.board_frame_ok(None, imu)  # its ANALOG lost
    assert not protocol.board_frame_ok(*_board_frame(10_000, check_xor=1 << 31))
    _, other = _board_frame(10_000, acc_x=1)  # one count changed in the RAW_IMU
    assert not protocol.board_frame_ok(analog, other)
    _, later = _board_frame(20_000)  # the next frame's RAW_IMU
    assert not protocol.board_frame_ok(analog, later)
    # a check cut to 8 bits (for the odds test) passes what differs above its low byte
    damaged, imu = _board_frame(10_000, check_xor=1 << 8)
    assert protocol.board_frame_ok(damaged, imu, check_bits=8)


def test_board_frames_pairs_and_counts_and_reads_old_logs_unchecked():
    live = protocol.BoardFrames()
    analog, imu = _board_frame(10_000)
    assert not live.close(imu)  # no ANALOG yet
    live.take_analog(analog)
    assert live.close(imu) and live.analog is analog
    live.take_analog(_board_frame(20_000, check_xor=5)[0])
    assert not live.close(_board_frame(20_000)[1])
    assert live.refused == 2
    old = protocol.BoardFrames(required=None)  # a log from before the check: all checks 0
    unchecked = _MAV.rov_board_analog_encode(10_000, [200, 210], 10, [800] * 6)
    old.take_analog(unchecked)
    assert old.close(_board_frame(30_000)[1]) and old.refused == 0  # as it was flown
    old.take_analog(analog)  # the first checked ANALOG: checked from here on
    assert not old.close(_board_frame(40_000)[1]) and old.refused == 1


def test_a_board_status_is_taken_only_as_sent():
    fields = (10_000, 7, 5, 1, 4, 100, [127] * 5, 0b111, 0, 0)
    status = protocol.board_status(_MAV, *fields)
    assert protocol.board_status_ok(status)
    status.watchdog_tripped = 1  # the false alarm a damaged status would raise
    assert not protocol.board_status_ok(status)


def test_every_motor_code_survives_the_whole_microsecond_pwm_and_back():
    pulses = [protocol.pwm_us_of_code(code) for code in range(256)]
    assert pulses[0] == 1103 and pulses[127] == 1500 and pulses[255] == 1900
    assert [protocol.code_of_pwm(p) for p in pulses] == list(range(256))
    # an array (a log's SERVO_OUTPUT_RAW column) reads by the same rule as one pulse
    assert protocol.code_of_pwm(np.array(pulses, dtype=float)).tolist() == list(range(256))


def test_a_pwm_half_way_between_two_codes_rounds_up_and_out_of_range_clips():
    half = (protocol.pwm_of_code(130) + protocol.pwm_of_code(131)) / 2
    assert protocol.code_of_pwm(half) == 131
    assert protocol.code_of_pwm(900) == 0 and protocol.code_of_pwm(2100) == 255
