"""Byte transports shared by every process: serial, UDP and an in-memory pair.

A transport moves bytes and nothing else; MAVLink framing lives in
:mod:`rovlink.endpoint`.  Every transport has the same three calls::

    t.write(data)                 # never blocks for long, never raises on a lost peer
    data = t.read(timeout_s=0.0)  # whatever has arrived, b"" if nothing did in time
    t.close()

Addresses are written as pymavlink writes them, so the same strings work with
MAVProxy and QGroundControl:

``udpin:HOST:PORT`` (or ``udp:``)
    bind HOST:PORT and answer every peer that has sent something (a GCS-side
    listener, or the autopilot's board port when the SITL streams to it);
``udpout:HOST:PORT``
    send to HOST:PORT from an ephemeral port and accept the replies there;
``serial:DEVICE[:BAUD]``, ``/dev/...[:BAUD]``, or any pyserial URL (``loop://``)
    a serial port, 115200 baud unless given (the board firmware runs at 500000);
``mem``
    only through :meth:`MemoryTransport.pair`, for tests and benchmarks.
"""

from __future__ import annotations

import collections
import queue
import select
import socket
import threading
import time
from abc import ABC, abstractmethod

DEFAULT_BAUD = 115200
_UDP_MAX = 65535


class LinkError(Exception):
    """A link could not be opened; the message says which address and why."""


class Transport(ABC):
    """Bytes in, bytes out.  Subclasses never raise on a peer that went away."""

    name: str = "?"

    @abstractmethod
    def write(self, data: bytes) -> None:
        """Send ``data`` (a whole MAVLink frame or several)."""

    @abstractmethod
    def read(self, timeout_s: float = 0.0) -> bytes:
        """Return the bytes that have arrived, waiting up to ``timeout_s`` s for the first."""

    def close(self) -> None:  # noqa: B027 - optional for subclasses
        """Release the port or socket."""

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called (nothing more will be read)."""
        return False

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name}>"


class MemoryTransport(Transport):
    """One end of an in-memory byte pipe: the same bytes as a socket, without one.

    Writes append to the peer's queue without taking a lock (a deque's append and popleft are
    atomic); the peer's condition is only used to wake a reader that is waiting, so the
    lockstep loops, which never wait, pay no locking per frame.
    """

    def __init__(self, name: str = "mem") -> None:
        self.name = name
        self._inbox: collections.deque[bytes] = collections.deque()
        self._ready = threading.Condition()
        self._waiting = False  #: a reader is (about to be) blocked in read()
        self._closed = False
        self.peer: MemoryTransport | None = None

    @classmethod
    def pair(cls, name: str = "mem") -> tuple[MemoryTransport, MemoryTransport]:
        """Two connected ends: what one writes, the other reads."""
        a, b = cls(f"{name}:a"), cls(f"{name}:b")
        a.peer, b.peer = b, a
        return a, b

    def write(self, data: bytes) -> None:
        peer = self.peer
        if peer is None or not data:
            return
        peer._inbox.append(bytes(data))
        if peer._waiting:  # set before the reader's last look at the queue: no lost wake-up
            with peer._ready:
                peer._ready.notify()

    def read(self, timeout_s: float = 0.0) -> bytes:
        inbox = self._inbox
        if not inbox and timeout_s > 0:
            with self._ready:
                self._waiting = True
                if not inbox:
                    self._ready.wait(timeout_s)
                self._waiting = False
        if not inbox:
            return b""
        parts = []
        while inbox:
            parts.append(inbox.popleft())
        return b"".join(parts)

    def close(self) -> None:
        self._closed = True
        if self.peer is not None:
            self.peer.peer = None
        self.peer = None

    @property
    def closed(self) -> bool:
        return self._closed


class UdpTransport(Transport):
    """UDP in either role (see the module docstring for ``udpin`` and ``udpout``).

    Parameters
    ----------
    host, port : str, int
        For ``listen=True`` the address to bind; otherwise the remote to send to.
    listen : bool
        Bind ``host:port`` and reply to whoever sends (``udpin``), or send to it
        from an ephemeral port (``udpout``).
    peer_timeout_s : float, optional
        ``udpin`` only: forget a peer not heard for this many (wall) seconds, so a listener
        that went away stops being sent to; None keeps every peer (the default).
    """

    def __init__(self, host: str, port: int, listen: bool,
                 peer_timeout_s: float | None = None) -> None:
        self.name = f"{'udpin' if listen else 'udpout'}:{host}:{port}"
        # No SO_REUSEADDR: on Linux it lets a second process bind the same UDP port, which
        # then takes every datagram while the first hears nothing and is not told (a second
        # `rov sitl` beside a demo).  UDP has no TIME_WAIT, so a closed port rebinds at once.
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if listen:
                self.sock.bind((host, port))
            else:
                self.sock.bind(("0.0.0.0" if host not in ("127.0.0.1", "localhost") else host, 0))
        except OSError as e:
            self.sock.close()
            raise LinkError(f"cannot open {self.name}: {e.strerror}; is the port in use?") from e
        self.sock.setblocking(False)
        self.peers: list[tuple[str, int]] = [] if listen else [(host, port)]
        self.listen = listen
        self.peer_timeout_s = peer_timeout_s if listen else None
        self._heard: dict[tuple[str, int], float] = {}  #: peer -> when last heard (monotonic s)
        self._pruned_at = 0.0

    @property
    def local_address(self) -> tuple[str, int]:
        """The (host, port) this socket is bound to."""
        return self.sock.getsockname()

    @property
    def closed(self) -> bool:
        return self.sock.fileno() < 0

    def set_receive_buffer(self, nbytes: int) -> int:
        """Ask the kernel for a receive buffer of ``nbytes`` (SO_RCVBUF); return what it gave.

        Parameters
        ----------
        nbytes : int
            Requested size, bytes.  Linux caps it at ``net.core.rmem_max`` and then doubles
            it (the other half pays for its bookkeeping of each datagram).

        Returns
        -------
        int
            The size the socket now has, bytes, as ``getsockopt`` reports it: on Linux the
            doubled value, which is what the queued datagrams' kernel sizes are counted
            against.
        """
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(nbytes))
        except OSError:
            pass  # refused: the socket keeps the size it had, reported below
        return self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)

    def write(self, data: bytes) -> None:
        if self.peer_timeout_s is not None:
            self._forget_silent_peers()
        for peer in list(self.peers):
            try:
                self.sock.sendto(data, peer)
            except (BlockingIOError, ConnectionRefusedError):
                pass  # a full buffer or nobody listening yet: a lost datagram, as UDP allows
            except OSError:
                if self.listen:  # a peer that cannot be reached any more is forgotten
                    self.peers.remove(peer)

    def read(self, timeout_s: float = 0.0) -> bytes:
        if self.sock.fileno() < 0:
            # Closed (a station shutting down): nothing more will come.  Wait out the timeout
            # all the same, so a caller that loops on read(timeout) never spins.
            if timeout_s > 0:
                time.sleep(timeout_s)
            return b""
        if timeout_s > 0:
            ready, _, _ = select.select([self.sock], [], [], timeout_s)
            if not ready:
                return b""
        chunks = []
        while True:
            try:
                data, addr = self.sock.recvfrom(_UDP_MAX)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
                continue
            except OSError:  # closed under us: never spin on it
                break
            chunks.append(data)
            if self.peer_timeout_s is not None:  # first: a write in another thread that
                self._heard[addr] = time.monotonic()  # prunes must not see it unheard
            if self.listen and addr not in self.peers:
                self.peers.append(addr)
        return b"".join(chunks)

    def _forget_silent_peers(self) -> None:
        now = time.monotonic()
        if now - self._pruned_at < 0.1:  # a few times a second is enough, and cheap per write
            return
        self._pruned_at = now
        for peer in list(self.peers):
            if now - self._heard.get(peer, 0.0) > self.peer_timeout_s:
                self.peers.remove(peer)
                self._heard.pop(peer, None)

    def close(self) -> None:
        self.sock.close()


class SerialTransport(Transport):
    """A serial port through pyserial (also accepts pyserial URLs such as ``loop://``)."""

    def __init__(self, device: str, baud: int = DEFAULT_BAUD) -> None:
        import serial

        self.name = f"serial:{device}:{baud}"
        try:
            self.port = serial.serial_for_url(device, baudrate=baud, timeout=0, write_timeout=0.02)
        except (serial.SerialException, ValueError) as e:
            raise LinkError(f"cannot open {self.name}: {e}; check the device and baud") from e

    def write(self, data: bytes) -> None:
        import serial

        try:
            self.port.write(data)
        except serial.SerialTimeoutException:
            pass  # the OS buffer stayed full for 20 ms: drop, as a UART overruns

    def read(self, timeout_s: float = 0.0) -> bytes:
        waiting = self.port.in_waiting
        if waiting:
            return self.port.read(waiting)
        if timeout_s <= 0:
            return b""
        # Setting pyserial's timeout reconfigures the port (termios, or SetCommTimeouts on
        # Windows), so it is set only when it changes, and left: the reads above never wait,
        # since they take only what is waiting.  A reader thread polling every 50 ms thus does
        # not reconfigure the port under the thread that writes it.
        if self.port.timeout != timeout_s:
            self.port.timeout = timeout_s
        first = self.port.read(1)
        return first + self.port.read(self.port.in_waiting) if first else b""

    def close(self) -> None:
        self.port.close()

    @property
    def closed(self) -> bool:
        return not self.port.is_open


class QueuedTransport(Transport):
    """Another transport, read by a thread of its own into a queue that :meth:`read` drains.

    The thread waits on the link at most :attr:`POLL_S` at a time and moves what arrives into
    a :class:`queue.SimpleQueue`, so the kernel's buffer is emptied even while the caller is
    busy (a ground station's GUI thread drawing, loading a file, or stalled): nothing is lost
    that the process could have kept.  The bytes are not parsed here — MAVLink parsing keeps
    state per endpoint, and it stays in the one thread that calls :meth:`read`.  Writes go
    straight to the wrapped transport from the caller's thread (a socket may be written by one
    thread while another reads it).

    Parameters
    ----------
    inner : Transport
        The link to read; it is closed by :meth:`close`.

    Notes
    -----
    A read error (a socket error, a serial port unplugged) is counted in :attr:`errors`, kept
    in :attr:`last_error`, and the thread waits :attr:`POLL_S` before trying again: it never
    ends the reading and never spins.  The thread ends when :meth:`close` is called or when
    the wrapped transport was closed under it.
    """

    POLL_S = 0.05  #: longest wait on the link per pass, s; :meth:`close` takes up to this

    def __init__(self, inner: Transport) -> None:
        self.inner = inner
        self.name = inner.name
        self._queue: queue.SimpleQueue[bytes] = queue.SimpleQueue()
        self._stop = threading.Event()
        self.errors = 0  #: read errors so far
        self.last_error = ""  #: the last one, as "OSError: [Errno 9] Bad file descriptor"
        self._thread = threading.Thread(target=self._run, name=f"read {inner.name}",
                                        daemon=True)
        self._thread.start()

    def _run(self) -> None:
        inner, stop, put = self.inner, self._stop, self._queue.put
        while not stop.is_set() and not inner.closed:
            try:
                data = inner.read(self.POLL_S)
            except Exception as e:  # noqa: BLE001 - whatever the link raises, keep reading
                self.errors += 1
                self.last_error = f"{type(e).__name__}: {e}"
                stop.wait(self.POLL_S)  # a link that fails at once every time must not spin
                continue
            if data:
                put(data)

    @property
    def reading(self) -> bool:
        """Whether the reader thread is still running."""
        return self._thread.is_alive()

    def write(self, data: bytes) -> None:
        self.inner.write(data)

    def read(self, timeout_s: float = 0.0) -> bytes:
        parts = []
        try:
            if timeout_s > 0:
                parts.append(self._queue.get(timeout=timeout_s))
            while True:
                parts.append(self._queue.get_nowait())
        except queue.Empty:
            pass
        return b"".join(parts)

    def close(self) -> None:
        """Stop the thread (within :attr:`POLL_S`), then close the wrapped transport.

        The thread is stopped first so that it never waits on a closed descriptor, whose
        number the system may already have given to another file.
        """
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self.inner.close()

    @property
    def closed(self) -> bool:
        return self._stop.is_set() or self.inner.closed


class MultiTransport(Transport):
    """Several transports as one: writes go to all, reads gather from all (several GCS links)."""

    def __init__(self, transports: list[Transport]) -> None:
        self.transports = transports
        self.name = "+".join(t.name for t in transports)

    def write(self, data: bytes) -> None:
        for t in self.transports:
            t.write(data)

    def read(self, timeout_s: float = 0.0) -> bytes:
        data = b"".join(t.read() for t in self.transports)
        if data or timeout_s <= 0:
            return data
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:  # a short poll: select() cannot mix serial and UDP
            data = b"".join(t.read(min(0.005, timeout_s)) for t in self.transports)
            if data:
                return data
        return b""

    def close(self) -> None:
        for t in self.transports:
            t.close()


def open_transport(address: str, peer_timeout_s: float | None = None) -> Transport:
    """Open a transport from an address string (module docstring lists the forms).

    ``peer_timeout_s`` is passed to a ``udpin`` :class:`UdpTransport` (and ignored by the
    other kinds): peers not heard for that long are no longer sent to.

    Raises
    ------
    LinkError
        With a one-line message when the address is malformed or cannot be opened.
    """
    kind, _, rest = address.partition(":")
    if kind in ("udpin", "udp", "udpout"):
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise LinkError(f"bad UDP address {address!r}; write it as {kind}:HOST:PORT")
        return UdpTransport(host, int(port), listen=kind != "udpout",
                            peer_timeout_s=peer_timeout_s)
    if kind == "serial":
        address = rest
    if address.startswith("/") or address.startswith("COM") or "://" in address:
        device, _, baud = address.rpartition(":") if "://" not in address else (address, "", "")
        if not baud.isdigit():
            device, baud = address, str(DEFAULT_BAUD)
        return SerialTransport(device, int(baud))
    raise LinkError(
        f"unknown link address {address!r}; use udpin:HOST:PORT, udpout:HOST:PORT or /dev/PORT:BAUD"
    )


def client_address(address: str) -> str:
    """The address a client opens to reach the server at ``address``.

    A server's own ``udpin:HOST:PORT`` (or ``udp:``) becomes ``udpout:HOST:PORT`` (0.0.0.0 as
    127.0.0.1), so the same string can be given to both ends; anything else is returned as it is.
    """
    kind, _, rest = address.partition(":")
    if kind in ("udpin", "udp"):
        host, _, port = rest.rpartition(":")
        return f"udpout:{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{port}"
    return address
