"""Noisy byte streams for parser tests: random junk with valid and broken MAVLink frames."""

import random

from rovlink import fastcodec
from rovlink.protocol import mavlink


def noisy_stream(n_bytes: int, seed: int, extras: bool = True) -> tuple[bytes, list[int]]:
    """Junk with valid frames (their seqs returned), CRC failures and cut frames mixed in.

    ``extras`` adds unknown ids, bad incompat flags, MAVLink 1 and signed frames.
    """
    from pymavlink.dialects.v20 import ardupilotmega

    rng = random.Random(seed)
    tx = mavlink.MAVLink(None, 1, 158)
    other = mavlink.MAVLink(None, 1, 158)
    signer = mavlink.MAVLink(None, 1, 159)
    signer.signing.secret_key = bytes(range(32))
    signer.signing.sign_outgoing = True
    apm = ardupilotmega.MAVLink(None, 1, 1)
    stream, seqs = bytearray(), []
    while len(stream) < n_bytes:
        r = rng.random()
        if not extras and r >= 0.4:
            r = 1.0  # junk
        if r < 0.25:
            seq = len(seqs)
            tx.seq = seq % 256
            stream += fastcodec.pack(tx, tx.rov_motor_command_encode(
                seq, [rng.randrange(256) for _ in range(5)], 1, 0))
            seqs.append(seq)
        elif r < 0.35:  # a frame with one flipped byte: a CRC failure
            bad = bytearray(other.rov_motor_command_encode(60000, [1] * 5, 0, 0).pack(other))
            bad[rng.randrange(1, len(bad))] ^= 1 << rng.randrange(8)
            stream += bad
        elif r < 0.4:  # a frame cut short
            stream += other.heartbeat_encode(12, 0, 0, 0, 4).pack(other)[: rng.randrange(1, 10)]
        elif r < 0.42:  # an id this dialect does not have
            stream += apm.ahrs2_encode(0, 0, 0, 0, 0, 0).pack(apm)
        elif r < 0.44:  # unknown incompat flags
            bad = bytearray(other.heartbeat_encode(12, 0, 0, 0, 4).pack(other))
            bad[2] = rng.choice((0x02, 0x80, 0x03))
            stream += bad
        elif r < 0.47:  # (MAVLink 1 has 8-bit ids only)
            stream += other.raw_imu_encode(60001, 0, 0, 0, 0, 0, 0, 0, 0, 0).pack(
                other, force_mavlink1=True)
        elif r < 0.5:
            stream += signer.rov_motor_command_encode(60002, [3] * 5, 0, 0).pack(signer)
        else:
            junk = bytearray(rng.randrange(256) for _ in range(rng.randrange(1, 120)))
            if rng.random() < 0.4:
                junk[0] = rng.choice((0xFD, 0xFE))  # a false start claiming a long frame
            stream += junk
    return bytes(stream), seqs


def feed_chunked(parser, stream: bytes, seed: int) -> list:
    rng = random.Random(seed)
    out, i = [], 0
    while i < len(stream):  # arbitrary chunking, as from a serial port
        k = rng.randrange(1, 400)
        out += parser.feed(stream[i : i + k])
        i += k
    return out


class FrameRecorder:
    """A transport that keeps what is written, one frame a write: an endpoint's frames, for a
    tlog a test builds from them."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))

    def read(self, timeout_s: float = 0.0) -> bytes:
        return b""

    def close(self) -> None:
        pass
