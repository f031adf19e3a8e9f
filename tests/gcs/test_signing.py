"""``rov gcs --signing-key``: the station signs what it sends and hears only vehicles that sign
with its key (MAVLink 2 signing, as ``rov autopilot --signing-key``; docs/link.md)."""

from __future__ import annotations

import pytest

from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport
from rovlink.protocol import mavlink
from rovlink.signing import enable_signing

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

KEY = bytes(range(32))


@pytest.fixture
def signed_window(qtbot):
    from gcs.app import GcsOptions, MainWindow

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=False, signing_key=KEY), transports=[listener])
    w.port = listener.local_address[1]
    qtbot.addWidget(w)
    w.show()
    yield w
    w.shutdown()


def _vehicle(port: int, sysid: int, key: bytes | None) -> Endpoint:
    ep = Endpoint(UdpTransport("127.0.0.1", port, listen=False), sysid, 1)
    if key is not None:
        enable_signing(ep, key)
    return ep


def test_a_signed_station_hears_only_the_vehicle_that_signs_with_its_key(signed_window, qtbot):
    w = signed_window
    signed = _vehicle(w.port, 1, KEY)
    unsigned = _vehicle(w.port, 2, None)
    wrong = _vehicle(w.port, 3, bytes(32))
    heard_back: list = []
    try:
        def beat() -> bool:
            for ep in (unsigned, wrong, signed):  # the signed one last: the others came first
                ep.send(ep.mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE,
                                                mavlink.MAV_AUTOPILOT_GENERIC, 0, 0,
                                                mavlink.MAV_STATE_STANDBY))
            heard_back.extend(m for m in signed.recv(0.02) if m.get_type() == "HEARTBEAT")
            tab = w.tab(1)
            return tab is not None and len(heard_back) >= 2

        qtbot.waitUntil(beat, timeout=30_000)
        assert w.tab(2) is None and w.tab(3) is None
        assert w.link.endpoint.parser.bad.get("signature", 0) > 0
        # what the station sent back was signed with the key: the vehicle checked it
        assert all(m.get_signed() for m in heard_back)
    finally:
        for ep in (signed, unsigned, wrong):
            ep.close()
