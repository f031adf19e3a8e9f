"""The heartbeat sender's period."""

from rovlink.endpoint import Endpoint
from rovlink.heartbeat import HeartbeatSender
from rovlink.links import MemoryTransport
from rovlink.protocol import mavlink


def test_sender_sends_once_per_period():
    a, b = MemoryTransport.pair()
    hb = HeartbeatSender(Endpoint(a, 1, 1), mavlink.MAV_TYPE_SUBMARINE,
                         mavlink.MAV_AUTOPILOT_GENERIC)
    sent = [hb.poll(t / 10) for t in range(0, 35)]  # 0 .. 3.4 s in 0.1 s steps
    assert sum(sent) == 4  # at 0, 1, 2, 3 s
    msgs = Endpoint(b, 255, 190).recv()
    assert [m.type for m in msgs] == [mavlink.MAV_TYPE_SUBMARINE] * 4
