"""The station's links are read off the GUI thread, its receive buffer is asked to hold 5 s of
telemetry (and it says so when the system gives less), and ``--log`` writes what the pilot is
shown.  In-process, a FakeVehicle on UDP; the stall story with real processes is in
``test_stall.py``."""

from __future__ import annotations

import socket
import time

import pytest

from gcs.link import (
    RECEIVE_BUFFER_S,
    TELEMETRY_BUFFER_BYTES_PER_S,
    GcsLink,
    receive_buffer_notice,
    receive_buffer_request,
)
from rovlink.links import MemoryTransport, QueuedTransport, UdpTransport
from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


def test_the_buffer_asked_for_holds_five_seconds():
    ask = receive_buffer_request()
    # Linux doubles what is asked: the buffer then holds at least RECEIVE_BUFFER_S
    assert 2 * ask / TELEMETRY_BUFFER_BYTES_PER_S >= RECEIVE_BUFFER_S
    assert 2 * (ask - 65536) / TELEMETRY_BUFFER_BYTES_PER_S < RECEIVE_BUFFER_S  # not much more
    assert receive_buffer_notice(2 * ask) is None


def test_a_capped_buffer_is_said_with_the_way_to_raise_it():
    """Stock Debian caps SO_RCVBUF at net.core.rmem_max = 212992, reported doubled."""
    text = receive_buffer_notice(2 * 212992)
    assert text == (f"UDP receive buffer 416 KiB holds ~1.6 s of telemetry; raise "
                    f"net.core.rmem_max to {receive_buffer_request() // 1024} KiB for 5 s: "
                    f"sudo sysctl -w net.core.rmem_max={receive_buffer_request()}")


def test_udp_links_get_a_reader_thread_and_the_buffer_memory_links_do_not():
    udp = UdpTransport("127.0.0.1", 0, listen=True)
    a, _b = MemoryTransport.pair()
    link = GcsLink([udp, a])
    try:
        queued, memory = link.transports
        assert isinstance(queued, QueuedTransport) and queued.inner is udp and queued.reading
        assert memory is a
        got = udp.sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        name, fact, short = link.buffer_reports[0]
        assert name == udp.name and f"{got // 1024} KiB" in fact
        assert (short is None) == (got / TELEMETRY_BUFFER_BYTES_PER_S >= RECEIVE_BUFFER_S)
    finally:
        link.close()
    assert not queued.reading and udp.closed


def _log_window(qtbot, tmp_path):
    from gcs.app import GcsOptions, MainWindow

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=False, log=str(tmp_path / "status.log")),
                   transports=[listener])
    w.port = listener.local_address[1]
    qtbot.addWidget(w)
    return w


@pytest.fixture
def log_window(qtbot, tmp_path):
    w = _log_window(qtbot, tmp_path)
    yield w
    w.shutdown()


def _lines(window) -> list[str]:
    return window.status_file.path.read_text().splitlines()


def test_the_status_file_has_what_the_pilot_is_shown(log_window, make_vehicle, qtbot):
    """STATUSTEXT, the mode with the vehicle's latched reason, an alarm and the station's
    notes reach the file, each a timestamped line, while the station runs (flushed)."""
    w = log_window
    v = make_vehicle(w.port)
    qtbot.waitUntil(lambda: w.tab(1) is not None, timeout=5000)
    lines = _lines(w)
    assert any("station" in line and "info" in line and "UDP receive buffer" in line
               for line in lines), lines
    v.statustext("hello from the vehicle", mavlink.MAV_SEVERITY_WARNING)
    v.mode, v.failsafes = mavlink.ROV_MODE_SURFACE, mavlink.ROV_FS_GCS_LOST
    v.ep.send(v.ep.mav.rov_status_encode(
        int(v.t_s * 1e6), v.mode, 1, v.failsafes, 0, 0, 0, 0, 0, 24.0,
        mode_since_ms=1234, mode_reason=b"FAILSAFE GCS lost"))

    def shown(*words):
        return any(all(word in line for word in words) for line in _lines(w))

    qtbot.waitUntil(lambda: shown("vehicle 1", "vehicle ", "WARNING", "hello from the vehicle"),
                    timeout=5000)
    qtbot.waitUntil(lambda: shown("vehicle 1", "gcs", "CRITICAL",
                                  "vehicle 1 in SURFACE: FAILSAFE GCS lost"), timeout=5000)
    qtbot.waitUntil(lambda: shown("ALARM FAILSAFE: GCS lost"), timeout=5000)
    stamp, session = _lines(w)[-1].split()[:2]
    assert stamp[:4].isdigit() and "T" in stamp and float(session) >= 0.0


def test_malformed_datagrams_are_counted_and_said_never_fatal(log_window, make_vehicle, qtbot):
    w = log_window
    v = make_vehicle(w.port)
    qtbot.waitUntil(lambda: w.tab(1) is not None, timeout=5000)
    frame = bytearray(v.ep.mav.statustext_encode(4, b"x").pack(v.ep.mav))
    frame[-1] ^= 0xFF  # a bad CRC
    for _ in range(3):
        v.ep.transport.write(bytes(frame))
    v.ep.transport.write(b"\xfd\x00garbage")
    qtbot.waitUntil(lambda: any("malformed MAVLink frame" in n for n in w.notices()),
                    timeout=5000)
    assert any("malformed MAVLink frame" in line for line in _lines(w))
    heard = w.link.fleet.vehicles[1].t_last_s
    qtbot.waitUntil(lambda: w.link.fleet.vehicles[1].t_last_s > heard, timeout=5000)  # still


def test_a_status_file_that_cannot_be_written_is_a_notice(qtbot, tmp_path):
    from gcs.app import GcsOptions, MainWindow

    blocker = tmp_path / "file"
    blocker.write_text("")
    w = MainWindow(GcsOptions(gamepad=False, log=str(blocker / "status.log")),
                   transports=[MemoryTransport.pair()[0]])
    qtbot.addWidget(w)
    try:
        assert w.status_file is None
        assert any("cannot write the status log" in n for n in w.notices())
    finally:
        w.shutdown()


def test_the_gui_thread_stalled_loses_nothing(log_window, make_vehicle, qtbot):
    """The GUI thread stands still for longer than the socket's buffer holds; the reader
    thread keeps the datagrams, and the station then shows every one."""
    w = log_window
    v = make_vehicle(w.port)
    qtbot.waitUntil(lambda: w.tab(1) is not None, timeout=5000)
    udp = getattr(w.link.transports[0], "inner", w.link.transports[0])
    udp.set_receive_buffer(1 << 14)  # ~30 datagrams: a stall of the GUI thread alone
    # the GUI thread is busy (this loop) while a burst arrives: 500 frames, ~400 kB in the
    # kernel's accounting, far more than the socket holds
    for i in range(500):
        v.statustext(f"burst {i}", mavlink.MAV_SEVERITY_DEBUG)
        if i % 25 == 24:
            time.sleep(0.01)
    v.statustext("burst end", mavlink.MAV_SEVERITY_DEBUG)

    def bursts() -> list[str]:
        return [line.rsplit(" ", 1)[1] for line in _lines(w) if " burst " in line]

    qtbot.waitUntil(lambda: "end" in bursts(), timeout=10000)
    assert bursts() == [str(i) for i in range(500)] + ["end"]
