"""tlog writing and reading, flushing, damage, and interoperation with pymavlink's tools."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.protocol import mavlink
from rovlink.tlog import TlogReader, TlogWriter, read_tlog

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

MAVLOGDUMP = Path(sys.executable).with_name("mavlogdump.py")


def write_dive_log(path: Path, n: int = 20) -> None:
    """A small log of both directions through an Endpoint, stamped 1000.0 s + k·0.01 s."""
    clock = iter(1000.0 + 0.01 * k for k in range(10 * n)).__next__
    a, b = MemoryTransport.pair()
    pilot = Endpoint(a, 1, 1, tlog=path, clock=clock)
    board = Endpoint(b, 1, 158)
    for k in range(n):
        board.send(board.mav.raw_imu_encode(k, 0, 0, -8192, 0, 0, 0, 0, 0, 0))
        pilot.recv()
        pilot.send(pilot.mav.rov_motor_command_encode(k, [127] * 5, 7, 0))
    pilot.close()


def test_round_trip_keeps_order_timestamps_and_both_directions(tmp_path):
    log = tmp_path / "dive.tlog"
    write_dive_log(log)
    records = list(read_tlog(log))
    assert [m.get_type() for _, m in records[:4]] == ["RAW_IMU", "ROV_MOTOR_COMMAND"] * 2
    assert len(records) == 40
    stamps = [t for t, _ in records]
    assert stamps == sorted(stamps) and abs(stamps[0] - 1000.0) < 1e-6
    assert [m.seq for _, m in records if m.get_type() == "ROV_MOTOR_COMMAND"] == list(range(20))


def test_writer_flushes_within_a_second_without_close(tmp_path):
    log = tmp_path / "live.tlog"
    w = TlogWriter(log)
    tx = mavlink.MAVLink(None, 1, 1)
    w.write(tx.heartbeat_encode(12, 0, 0, 0, 4).pack(tx))
    deadline = time.monotonic() + 1.5
    while os.path.getsize(log) == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert os.path.getsize(log) > 0, "nothing reached the file within 1.5 s"
    w.close()


def test_truncated_and_corrupted_logs_are_read_past_the_damage(tmp_path):
    log = tmp_path / "dive.tlog"
    write_dive_log(log)
    data = bytearray(log.read_bytes())
    record = 8 + 12 + 9  # MOTOR_COMMAND frames are 21 bytes; RAW_IMU frames are longer
    mid = data.index(b"\xfd", len(data) // 2 - 8) + 11  # in a payload near the middle
    data[mid : mid + 5] = b"\x00\x11\x22\x33\x44"  # scribble over it
    data = data[:-7]  # and cut the last record short
    bad = tmp_path / "bad.tlog"
    bad.write_bytes(bytes(data))
    reader = TlogReader(bad)
    records = list(reader)
    assert 34 <= len(records) < 40, len(records)
    assert len(reader.damage) == 2
    first = reader.damage[0]
    assert first.offset <= mid < first.offset + first.length + record
    assert reader.damage[-1].reason.startswith("truncated")
    assert reader.damage[-1].offset + reader.damage[-1].length == len(data)


def test_mavlogdump_reads_our_tlog(tmp_path):
    log = tmp_path / "dive.tlog"
    write_dive_log(log)
    out = subprocess.run([sys.executable, str(MAVLOGDUMP), "--types", "RAW_IMU", str(log)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stdout.splitlines() if "RAW_IMU" in ln]
    assert len(lines) == 20 and "zacc : -8192" in lines[0]


def test_we_read_a_tlog_that_pymavlink_wrote(tmp_path):
    """pymavlink logs what a serial mavfile receives; we feed it through a pty."""
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import common

    log = tmp_path / "pymavlink.tlog"
    master, slave = os.openpty()
    conn = mavutil.mavserial(os.ttyname(slave), baud=115200, source_system=7)
    conn.setup_logfile(str(log))
    enc = common.MAVLink(None, 3, 1)
    for i in range(5):
        os.write(master, enc.heartbeat_encode(12, 0, 0, 0, 4).pack(enc))
        os.write(master, enc.scaled_pressure_encode(i, 101.3, 0.0, 2000).pack(enc))
    got, deadline = 0, time.monotonic() + 5
    while got < 10 and time.monotonic() < deadline:
        got += conn.recv_match(blocking=True, timeout=0.2) is not None
    conn.logfile.close()
    conn.close()
    os.close(master)
    records = list(read_tlog(log))
    assert [m.get_type() for _, m in records] == ["HEARTBEAT", "SCALED_PRESSURE"] * 5
    assert abs(records[0][0] - time.time()) < 60


def test_unknown_ids_in_a_tlog_are_counted_and_skipped(tmp_path):
    from pymavlink.dialects.v20 import ardupilotmega

    apm = ardupilotmega.MAVLink(None, 1, 1)
    log = tmp_path / "apm.tlog"
    with TlogWriter(log) as w:
        w.write(apm.heartbeat_encode(12, 3, 0, 0, 4).pack(apm), t_s=5.0)
        w.write(apm.ahrs2_encode(0, 0, 0, 0, 0, 0).pack(apm), t_s=5.1)  # not in our dialect
        w.write(apm.heartbeat_encode(12, 3, 0, 0, 4).pack(apm), t_s=6.0)
    reader = TlogReader(log)
    assert [t for t, _ in reader] == [5.0, 6.0]
    assert (reader.unknown, reader.damage) == (1, [])


def test_a_stray_start_byte_inside_damage_does_not_end_it_as_an_unknown_message(tmp_path):
    """Garbage that holds 0xfe and a length reads as a MAVLink 1 frame of an unknown id, which
    no CRC can check: inside damage it must not swallow the good record that follows."""
    log = tmp_path / "dive.tlog"
    write_dive_log(log, n=3)
    data = log.read_bytes()
    first = 8 + data[9] + 12  # the first record (a RAW_IMU), then the rest
    # Garbage: a record's stamp and a bad frame, with a MAVLink 1 header inside whose length
    # (60) reaches over the next records' start, and whose id (3) our dialect lacks.
    garbage = (b"\x00" * 8 + b"\xfd\x05\x00\x00\x00\x01\x01\x00\x00\x00"
               + b"\xfe\x3c\x00\x01\x01\x03")
    assert 3 not in mavlink.mavlink_map
    bad = tmp_path / "bad.tlog"
    bad.write_bytes(data[:first] + garbage + data[first:])
    reader = TlogReader(bad)
    assert [bytes(m.get_msgbuf()) for _, m in reader] == [
        bytes(m.get_msgbuf()) for _, m in TlogReader(log)]
    assert reader.unknown == 0 and [d.offset for d in reader.damage] == [first]


def test_tlog_only_records_count_a_sequence_of_their_own(tmp_path):
    """Records written with TlogOnly go into the tlog with their own header sequence (0, 1, …,
    round at 256) and the writer's ids; the link's frames in the same tlog keep theirs, with no
    number skipped for a record that never went out."""
    from rovlink.tlog import TlogOnly

    path = tmp_path / "own.tlog"
    a, b = MemoryTransport.pair()
    with TlogWriter(path) as tlog:
        link = Endpoint(a, 7, 190, tlog=tlog)
        own = TlogOnly(7, 190)
        for k in range(300):
            frame = own.write(tlog, own.mav.rov_station_event_encode(
                mavlink.ROV_STATION_STALL, 0, float(k), b""))
            if k % 100 == 0:
                link.send(link.mav.heartbeat_encode(6, 8, 0, 0, 4))
        link.close()
    assert len(frame) > 12 and b.read()  # the records never went out; the heartbeats did
    records = [m for _, m in TlogReader(path)]
    events = [m for m in records if m.get_type() == "ROV_STATION_EVENT"]
    beats = [m for m in records if m.get_type() == "HEARTBEAT"]
    assert [m.get_seq() for m in events] == [k % 256 for k in range(300)]
    assert [m.value for m in events] == [float(k) for k in range(300)]
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in records} == {(7, 190)}
    assert [m.get_seq() for m in beats] == [0, 1, 2]
