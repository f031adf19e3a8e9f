"""Free local UDP ports for tests that start real processes or streams (never a fixed port: a
running demo, or another test run, may hold it)."""

from __future__ import annotations

import socket

VIDEO_DEFAULT_PORT = 5600  #: the stream's default port, never handed out (a demo may stream there)


def free_udp_port() -> int:
    """A UDP port free on 127.0.0.1 now, found by binding port 0."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_port_pair() -> int:
    """An even UDP port P with P and P + 1 free (RTP and its RTCP), never 5600."""
    for _ in range(100):
        port = free_udp_port() & ~1
        socks = []
        try:
            for p in (port, port + 1):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("0.0.0.0", p))
            if port != VIDEO_DEFAULT_PORT:
                return port
        except OSError:
            pass
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free UDP port pair")
