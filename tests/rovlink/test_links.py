"""Transports: memory pair, UDP in both roles, serial (pyserial's loop://), address parsing."""

import threading
import time

import pytest

from rovlink.links import (
    LinkError,
    MemoryTransport,
    QueuedTransport,
    SerialTransport,
    Transport,
    UdpTransport,
    open_transport,
)

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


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


def test_a_bound_udp_port_is_refused_to_a_second_listener_and_free_again_once_closed():
    """Two listeners on one port would split its datagrams, one of them hearing nothing (a
    second ``rov sitl`` on a demo's truth port): the second is refused with a message."""
    first = UdpTransport("127.0.0.1", 0, listen=True)
    port = first.local_address[1]
    try:
        with pytest.raises(LinkError, match="in use"):
            UdpTransport("127.0.0.1", port, listen=True)
    finally:
        first.close()
    UdpTransport("127.0.0.1", port, listen=True).close()  # no TIME_WAIT for UDP


def test_udpout_to_nobody_does_not_raise():
    t = open_transport("udpout:127.0.0.1:9")  # discard port: nobody listens
    t.write(b"x")
    t.write(b"y")
    assert t.read() == b""
    t.close()


def test_a_closed_udp_socket_reads_nothing_and_never_spins():
    """A station closing its link while a read is due (Ctrl+C) gets b"", instead of retrying
    recvfrom on a dead socket forever; with a timeout it waits it out, so a loop of
    read(timeout) calls cannot spin either."""
    t = UdpTransport("127.0.0.1", 0, listen=True)
    t.close()
    assert t.closed
    assert t.read() == b""
    t0 = time.monotonic()
    assert t.read(0.05) == b""
    assert time.monotonic() - t0 >= 0.04  # waited (a spinning loop would return at once)


def test_receive_buffer_is_what_the_kernel_reports():
    t = UdpTransport("127.0.0.1", 0, listen=True)
    try:
        before = t.set_receive_buffer(4096)  # small: below every system's cap
        assert before >= 4096  # Linux reports twice what was asked
        assert t.set_receive_buffer(1 << 16) >= before
    finally:
        t.close()


def test_queued_transport_keeps_what_arrives_while_nobody_reads():
    """A reader thread empties the socket: datagrams sent while the caller does not read wait
    in the queue, all of them and in order, though they are more than the socket holds."""
    rx = UdpTransport("127.0.0.1", 0, listen=True)
    # ~100 datagrams' worth (the kernel charges ~1 KiB each): 2000 would not fit unread
    rx.set_receive_buffer(1 << 16)
    q = QueuedTransport(rx)
    tx = UdpTransport("127.0.0.1", rx.local_address[1], listen=False)
    try:
        sent = [b"%05d" % i + b"x" * 200 for i in range(2000)]
        for i, d in enumerate(sent):
            tx.write(d)
            if i % 20 == 19:
                time.sleep(0.005)  # a paced sender (telemetry), not a flood
        got = b""
        deadline = time.monotonic() + 5
        while len(got) < len(b"".join(sent)) and time.monotonic() < deadline:
            got += q.read(0.1)
        assert got == b"".join(sent)
        q.write(b"back")  # writes go through to the socket's peers
        assert read_until(tx, 4) == b"back"
    finally:
        q.close()
        tx.close()
    assert not q.reading and rx.closed and q.closed


def test_queued_transport_ends_its_thread_on_close_and_when_closed_under_it():
    a, b = MemoryTransport.pair()
    q = QueuedTransport(a)
    assert q.reading
    q.close()
    assert not q.reading  # close() joined it
    rx = UdpTransport("127.0.0.1", 0, listen=True)
    q = QueuedTransport(rx)
    rx.close()  # someone else closed the socket: the thread sees it and ends, no spinning
    deadline = time.monotonic() + 5
    while q.reading and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not q.reading
    q.close()


class _Failing(Transport):
    """A link whose every read fails at once (an unplugged serial port)."""

    name = "failing"

    def __init__(self) -> None:
        self.reads = 0

    def write(self, data: bytes) -> None:
        pass

    def read(self, timeout_s: float = 0.0) -> bytes:
        self.reads += 1
        raise OSError(5, "Input/output error")


def test_queued_transport_counts_read_errors_and_does_not_spin_on_them():
    inner = _Failing()
    q = QueuedTransport(inner)
    try:
        deadline = time.monotonic() + 5
        while q.errors < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert q.errors >= 3 and "Input/output error" in q.last_error
        assert q.reading and q.read() == b""
        reads = inner.reads
        time.sleep(0.2)
        # it waits POLL_S between failures: a handful in 0.2 s, where a spin makes thousands
        assert inner.reads - reads < 20
    finally:
        q.close()
    assert not q.reading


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
