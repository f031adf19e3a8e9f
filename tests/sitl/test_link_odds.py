"""The odds of ``docs/link.md``: what a damaged command that passed the CRC-16 by chance must
still get past, measured on a check weakened on purpose."""

import random
import struct
from types import SimpleNamespace

import pytest
from fastcrc.crc16 import mcrf4xx

from rovlink.protocol import mavlink, motor_command, motor_command_check, motor_command_ok
from sitl.link_damage import KINDS, LinkDamage

pytestmark = pytest.mark.slow  # counts damage over a few hundred thousand frames

MSG_ID = mavlink.MAVLINK_MSG_ID_ROV_MOTOR_COMMAND
PAYLOAD_LEN = 13  # 9 base bytes (seq, code[5], relays, lamps) and the 4-byte check
CRC_EXTRA = bytes((mavlink.MAVLink_rov_motor_command_message.crc_extra,))
_FIELDS = struct.Struct("<H5BBBI")


def real_commands(rng: random.Random, n: int) -> list[bytes]:
    tx = mavlink.MAVLink(None, 1, 1)
    frames = []
    for k in range(n):
        frames.append(motor_command(tx, k, [rng.randrange(256) for _ in range(5)],
                                    rng.randrange(8), rng.randrange(4)).pack(tx))
        tx.seq = (tx.seq + 1) % 256
    return frames


def candidates(damaged: bytes, sent_bases: set[bytes]):
    """What a parser would read from ``damaged`` as a whole ROV_MOTOR_COMMAND of at most 13
    payload bytes whose 9 base bytes were never sent (docs/link.md's candidates): each start
    byte tried, as the parsers do after a refusal; its frame CRC taken as passed."""
    i = -1
    while (i := damaged.find(0xFD, i + 1)) >= 0:
        if len(damaged) < i + 10:
            break
        if damaged[i + 7] | damaged[i + 8] << 8 | damaged[i + 9] << 16 != MSG_ID:
            continue
        n = damaged[i + 1]
        if n > PAYLOAD_LEN or len(damaged) < i + 10 + n + 2:  # too long, or not all there
            continue
        payload = damaged[i + 10:i + 10 + n].ljust(PAYLOAD_LEN, b"\x00")
        if payload[:9] in sent_bases:
            continue
        seq, *rest = _FIELDS.unpack(payload)
        yield SimpleNamespace(seq=seq, code=rest[:5], relays=rest[5], lamps=rest[6],
                              check=rest[7])


def damaged_candidates(seed: int, kinds, n: int) -> list:
    rng = random.Random(seed)
    traffic = real_commands(rng, 256)
    sent = {f[10:19] for f in traffic}
    damage = LinkDamage(rng, traffic)
    out: list = []
    while len(out) < n:
        out += candidates(damage.damage(rng.choice(traffic), rng.choice(kinds)), sent)
    return out[:n]


def test_a_check_cut_to_8_bits_lets_through_what_the_analysis_predicts():
    """Damage that leaves no structure (splices, shuffles, changed lengths, noise): docs/link.md
    predicts that a candidate passes a b-bit check with probability 2^-b.  Cut to 8 bits, 1 in
    256 pass; with all 32 bits none of these 50 000 (expected 1e-5)."""
    n = 50_000
    kinds = [k for k in KINDS if k != "bit_flips"]
    found = damaged_candidates(20261224, kinds, n)
    passed_8 = sum(motor_command_ok(c, check_bits=8) for c in found)
    expected = n / 256  # 195
    assert expected - 4.5 * expected**0.5 < passed_8 < expected + 4.5 * expected**0.5, passed_8
    assert sum(motor_command_ok(c) for c in found) == 0


def test_damage_by_flipped_bits_never_passes_the_check():
    """IEEE CRC-32 detects every error of up to five bits in the command's 104 bits, whatever
    the frame's CRC-16 did (a flipped length byte does more than flip bits, and still fails)."""
    found = damaged_candidates(7, ["bit_flips"], 20_000)
    assert sum(motor_command_ok(c) for c in found) == 0


def _rank_gf2(rows: list[int]) -> int:
    rank, rows = 0, list(rows)
    for bit in range(max(rows).bit_length() - 1, -1, -1):
        pivot = next((r for r in rows if r >> bit & 1), None)
        if pivot is None:
            continue
        rows = [r ^ pivot if r >> bit & 1 else r for r in rows if r is not pivot]
        rank += 1
    return rank


def test_the_crc16_and_the_check_are_independent():
    """Both are affine in the payload's bits; the pair (frame CRC, check ⊕ CRC-32 of the base)
    maps the 104 payload bits onto all 2^48 values (rank 48), so for uniform damage the two
    match by chance independently: 2^-16 · 2^-32."""
    tx = mavlink.MAVLink(None, 1, 1)
    frame = motor_command(tx, 4242, [10, 127, 200, 0, 255], 0b111, 0b11).pack(tx)
    header, payload = frame[1:10], bytearray(frame[10:-2].ljust(PAYLOAD_LEN, b"\x00"))

    def syndromes(p: bytes) -> int:
        header_n = bytes([PAYLOAD_LEN]) + header[1:]
        crc16 = mcrf4xx(bytes(p) + CRC_EXTRA, mcrf4xx(header_n, 0xFFFF))
        seq, *rest = _FIELDS.unpack(bytes(p))
        return crc16 << 32 | (rest[7] ^ motor_command_check(seq, rest[:5], rest[5], rest[6]))

    base = syndromes(payload)
    rows = []
    for bit in range(8 * PAYLOAD_LEN):
        flipped = bytearray(payload)
        flipped[bit // 8] ^= 1 << bit % 8
        rows.append(syndromes(flipped) ^ base)  # the linear part
    assert _rank_gf2(rows) == 48


@pytest.mark.parametrize("kind", KINDS)
def test_damage_never_holds_a_whole_real_frame(kind):
    rng = random.Random(3)
    traffic = real_commands(rng, 16)
    damage = LinkDamage(rng, traffic)
    for _ in range(300):
        out = damage.damage(rng.choice(traffic), kind)
        assert out and not any(f in out for f in traffic)
    assert damage.counts[kind] == 300
