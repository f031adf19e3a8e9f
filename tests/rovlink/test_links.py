"""Transports: memory pair, UDP in both roles, serial (pyserial's loop://), address parsing."""

import threading
import time

import pytest

from rovlink.links import LinkError, MemoryTransport, SerialTransport, UdpTransport, open_transport


def read_until(t, n: int, timeout_s: float = 2.0) -> bytes:
    """Read from ``t`` until ``n`` bytes arrived or the timeout passed."""
    data = b""
    deadline = time.monotonic() + timeout_s
    while len(data) < n and time.monotonic() < deadline:
        data += t.read(timeout_s=0.05)
    return data


def test_memory_pair_both_ways_and_preserves_order():
    a, b = MemoryTransport.pair()
    a.write(b"one")
    a.write(b"two")
    b.write(b"back")
    assert b.read() == b"onetwo"
    assert b.read() == b""
    assert a.read() == b"back"


def test_memory_read_waits_for_a_writer_thread():
    """The writer wakes the waiting reader: the read returns with the data, not at its
    timeout (a lost wake-up would sit out the full 20 s)."""
    a, b = MemoryTransport.pair()
    threading.Timer(0.05, a.write, args=(b"late",)).start()
    start = time.monotonic()
    assert b.read(timeout_s=20.0) == b"late"
    assert time.monotonic() - start < 10.0


def test_memory_closed_peer_drops_silently():
    a, b = MemoryTransport.pair()
    b.close()
    a.write(b"into the void")  # must not raise
    assert a.read() == b""


def test_udp_listener_answers_every_peer():
    server = UdpTransport("127.0.0.1", 0, listen=True)
    host, port = server.local_address
    c1 = UdpTransport(host, port, listen=False)
    c2 = UdpTransport(host, port, listen=False)
    try:
        c1.write(b"hello1")
        c2.write(b"hello2")
        got = read_until(server, 12)
        assert sorted([got[:6], got[6:]]) == [b"hello1", b"hello2"]
        server.write(b"telemetry")
        assert read_until(c1, 9) == b"telemetry"
        assert read_until(c2, 9) == b"telemetry"
    finally:
        for t in (server, c1, c2):
            t.close()


def test_udpout_to_nobody_does_not_raise():
    t = open_transport("udpout:127.0.0.1:9")  # discard port: nobody listens
    t.write(b"x")
    t.write(b"y")
    assert t.read() == b""
    t.close()


def test_a_closed_udp_socket_reads_nothing_and_never_spins():
    """A station closing its link while a read is due (Ctrl+C) gets b"" at once, with or
    without a timeout, instead of retrying recvfrom on a dead socket forever."""
    t = UdpTransport("127.0.0.1", 0, listen=True)
    t.close()
    assert t.read() == b"" and t.read(0.05) == b""


def test_serial_loopback():
    t = SerialTransport("loop://", 57600)
    t.write(b"\xfd\x01abc")
    assert read_until(t, 5) == b"\xfd\x01abc"
    t.close()


@pytest.mark.parametrize(
    "address", ["udpin:127.0.0.1", "udpout:host:notaport", "tcp:1.2.3.4:5", "udpin:127.0.0.1:70000"]
)
def test_bad_addresses_are_refused_with_a_message(address):
    with pytest.raises(LinkError, match="address"):
        open_transport(address)


def test_missing_serial_device_is_a_link_error():
    with pytest.raises(LinkError, match="cannot open"):
        open_transport("/dev/does-not-exist:115200")
