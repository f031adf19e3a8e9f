"""The fast codec against pymavlink, the reference: byte for byte and attribute for attribute."""

import random
import struct

import pytest
from rovtest.streams import feed_chunked, noisy_stream

from rovlink import fastcodec
from rovlink.endpoint import Endpoint, FrameParser
from rovlink.fastcodec import FastParser, decode_frame
from rovlink.links import MemoryTransport
from rovlink.protocol import mavlink

CLASSES = sorted(mavlink.mavlink_map.values(), key=lambda c: c.id)
INT_RANGES = {
    "uint8_t": (0, 2**8 - 1), "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1), "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1), "int64_t": (-(2**63), 2**63 - 1),
}


def random_value(rng: random.Random, typ: str, alen: int):
    """A random value of a field as a user would give it to the generated constructor."""
    if typ == "char":
        n = rng.randrange(max(alen, 1) + 1)
        # Mostly text, sometimes embedded NULs and bytes that are not ASCII.
        return bytes(rng.choice(b"abcXYZ019 _-\x00\x80\xff" if rng.random() < 0.2 else b"abcxyz")
                     for _ in range(n))
    if alen:
        return [random_value(rng, typ, 0) for _ in range(alen)]
    if typ == "float":  # any 32-bit pattern: NaNs, infinities, subnormals included
        return struct.unpack("<f", rng.randbytes(4))[0]
    if typ == "double":
        return struct.unpack("<d", rng.randbytes(8))[0]
    lo, hi = INT_RANGES[typ]
    return rng.choice((0, lo, hi, rng.randint(lo, hi)))


def random_message(rng: random.Random, cls):
    """An instance of ``cls`` with random fields; often the last wire fields are zero."""
    alen = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    values = {n: random_value(rng, t, alen[n])
              for n, t in zip(cls.fieldnames, cls.fieldtypes, strict=True)}
    if rng.random() < 0.5:  # zero a tail (extensions and trailing fields) to exercise truncation
        for name in cls.ordered_fieldnames[rng.randrange(len(cls.ordered_fieldnames)):]:
            v = values[name]
            values[name] = (b"" if isinstance(v, bytes) else [0] * len(v) if isinstance(v, list)
                            else 0)
    return cls(*(values[n] for n in cls.fieldnames))


def same(a, b) -> bool:
    """Equal, with floats compared bit for bit (so NaN equals the same NaN)."""
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack("<d", a) == struct.pack("<d", b)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(map(same, a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, mavlink.MAVLink_header):
        return type(b) is type(a) and same(vars(a), vars(b))
    return type(a) is type(b) and a == b


def assert_same_message(fast, ref) -> None:
    assert type(fast) is type(ref)
    assert same(vars(fast), vars(ref)), f"{fast.get_type()}: {vars(fast)} != {vars(ref)}"
    assert same(fast.to_dict(), ref.to_dict())
    assert str(fast) == str(ref)
    for get in ("get_type", "get_srcSystem", "get_srcComponent", "get_seq", "get_msgId",
                "get_crc", "get_payload", "get_signed", "get_link_id", "get_fieldnames"):
        assert same(getattr(fast, get)(), getattr(ref, get)()), get


def twin_mavs(rng: random.Random) -> tuple:
    ids = rng.randrange(256), rng.randrange(256)
    a, b = mavlink.MAVLink(None, *ids), mavlink.MAVLink(None, *ids)
    a.seq = b.seq = rng.randrange(256)
    return a, b


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.msgname)
def test_every_message_packs_and_parses_as_pymavlink(cls):
    rng = random.Random(cls.id)
    for _ in range(6):
        ref_mav, fast_mav = twin_mavs(rng)
        state = rng.getstate()
        ref_msg = random_message(rng, cls)
        rng.setstate(state)
        fast_msg = random_message(rng, cls)
        frame = ref_msg.pack(ref_mav)
        assert fastcodec.pack(fast_mav, fast_msg) == frame
        assert same(vars(fast_msg), vars(ref_msg))  # get_msgbuf(), get_header() ... after pack
        assert fast_mav.seq == ref_mav.seq  # pack uses mav.seq; only mav.send advances it

        ref = mavlink.MAVLink(None).decode(bytearray(frame))
        (fast,) = FastParser(mavlink.MAVLink(None)).feed(frame)
        assert_same_message(fast, ref)
        assert fast.get_msgbuf() == frame and type(fast.get_msgbuf()) is bytearray
        # pymavlink's == compares fields with ==, so NaNs make it False; same for ours.
        assert (fast == ref) == (mavlink.MAVLink(None).decode(bytearray(frame)) == ref)
        assert_same_message(decode_frame(frame), ref)


def test_trailing_zeros_are_cut_and_restored():
    a, b = mavlink.MAVLink(None, 1, 158), mavlink.MAVLink(None, 1, 158)
    zero = mavlink.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 0)
    frame = fastcodec.pack(b, zero)
    assert frame == zero.pack(a) and frame[1] == 1  # at least one payload byte stays
    imu = a.raw_imu_encode(1, 2, 3, 4, 5, 6, 7, 8, 9, 0)  # zmag and the extensions are zero
    frame = fastcodec.pack(b, imu)
    assert frame == imu.pack(a) and frame[1] == 8 + 2 * 8 - 1  # cut by bytes, not by fields
    msg = decode_frame(frame)
    assert (msg.zmag, msg.id, msg.temperature) == (0, 0, 0)
    assert_same_message(msg, mavlink.MAVLink(None).decode(bytearray(frame)))


def test_extension_fields_present_and_absent():
    tx = mavlink.MAVLink(None, 1, 158)
    with_ext = tx.raw_imu_encode(1, 2, 3, 4, 5, 6, 7, 8, 9, 10, id=2, temperature=-150)
    msg = decode_frame(fastcodec.pack(tx, with_ext))
    assert (msg.zmag, msg.id, msg.temperature) == (10, 2, -150)
    # A sender that predates the extensions sends the base fields only.
    base = fastcodec.pack(tx, tx.raw_imu_encode(1, 2, 3, 4, 5, 6, 7, 8, 9, 10))
    assert base[1] == 25  # zmag's high byte is zero too
    assert (decode_frame(base).id, decode_frame(base).temperature) == (0, 0)
    # A payload longer than its message is refused, as MAVLink's C parser refuses it with
    # MAVLINK_CHECK_MESSAGE_LENGTH (pymavlink cuts it): on our links only damage makes one.
    longer = bytearray(base[:10] + base[10:-2] + b"\x00\x00\x00\x07\x08")
    longer[1] = len(longer) - 10
    crc = mavlink.x25crc(longer[1:])
    crc.accumulate(bytes((mavlink.MAVLink_raw_imu_message.crc_extra,)))
    longer += struct.pack("<H", crc.crc)
    assert mavlink.MAVLink(None).decode(bytearray(longer)).zmag == 10  # pymavlink takes it
    assert decode_frame(longer) is None and fastcodec.decode_frame_kind(longer) == "length"
    assert fastcodec.frame_id_if_valid(longer) == -1
    for parser in (FastParser(mavlink.MAVLink(None)), FrameParser(mavlink.MAVLink(None))):
        assert parser.feed(bytes(longer)) == []
        assert parser.bad["length"] == 1, (type(parser).__name__, parser.bad)


def test_char_fields_as_bytes_or_str():
    a, b = mavlink.MAVLink(None, 1, 1), mavlink.MAVLink(None, 1, 1)
    msg = a.statustext_encode(4, b"depth hold\x00junk")
    frame = msg.pack(a)
    assert fastcodec.pack(b, msg) == frame
    got = decode_frame(frame)
    assert (got.text, got._text_raw) == ("depth hold", b"depth hold\x00junk")
    msg._text_raw = "depth hold\x00junk"  # pymavlink's constructor refuses a str; we encode it
    assert fastcodec.pack(b, msg) == frame


def test_seq_is_used_not_advanced_and_endpoint_wraps_it():
    a, b = mavlink.MAVLink(None, 1, 1), mavlink.MAVLink(None, 1, 1)
    a.seq = b.seq = 255
    hb = a.heartbeat_encode(12, 0, 0, 0, 4)
    assert fastcodec.pack(b, hb) == hb.pack(a) and hb.get_seq() == 255 and b.seq == 255
    tx, rx = MemoryTransport.pair()
    ep = Endpoint(tx, 1, 1)
    ep.mav.seq = 254
    frames = [ep.send(ep.mav.heartbeat_encode(12, 0, 0, 0, 4)) for _ in range(3)]
    assert [f[4] for f in frames] == [254, 255, 0]
    assert (ep.mav.seq, ep.mav.total_packets_sent) == (1, 3)
    assert [m.get_seq() for m in FastParser(mavlink.MAVLink(None)).feed(rx.read())] == [254, 255, 0]


@pytest.mark.parametrize("extras", [False, True], ids=["as_test_endpoint", "with_extras"])
def test_noisy_stream_gives_what_frame_parser_gives(extras):
    stream, seqs = noisy_stream(100_000, seed=7, extras=extras)
    ref_mav, fast_mav = mavlink.MAVLink(None), mavlink.MAVLink(None)
    ref, fast = FrameParser(ref_mav), FastParser(fast_mav)
    ref_out, fast_out = feed_chunked(ref, stream, 1), feed_chunked(fast, stream, 1)
    got = [m.seq for m in fast_out if m.get_type() == "ROV_MOTOR_COMMAND" and m.seq < 60000]
    assert got == seqs, f"{len(seqs) - len(got)} of {len(seqs)} valid frames lost"
    signed = [m for m in fast_out if m.get_type() == "ROV_MOTOR_COMMAND" and m.seq == 60002]
    v1 = [m for m in fast_out if m.get_type() == "RAW_IMU" and m.time_usec == 60001]
    # Noise that happens to pass a 16-bit CRC is possible but must be rare.
    assert len(fast_out) - len(got) - len(signed) - len(v1) <= 2
    assert len(fast_out) == len(ref_out)
    for f, r in zip(fast_out, ref_out, strict=True):
        assert_same_message(f, r)
    assert fast.bad == ref.bad and fast.junk_bytes == ref.junk_bytes
    assert fast.bad_frames == ref.bad_frames
    assert fast.bad["crc"] > 100 and fast.junk_bytes > 10_000
    if extras:
        assert fast.bad["unknown_id"] > 10 and fast.bad["flags"] > 10
        # With no key pymavlink accepts signed frames without checking them.
        assert len(signed) > 10 and not any(m.get_signed() for m in signed)
        assert len(v1) > 10 and all(m.get_msgbuf()[0] == 0xFE for m in v1)
    for counter in ("total_bytes_received", "total_packets_received", "total_receive_errors"):
        assert getattr(fast_mav, counter) == getattr(ref_mav, counter), counter
    # Chunking does not matter: one piece or single bytes give the same.
    whole = FastParser(mavlink.MAVLink(None))
    assert [bytes(m.get_msgbuf()) for m in whole.feed(stream)] == [
        bytes(m.get_msgbuf()) for m in fast_out]
    assert whole.bad == fast.bad and whole.junk_bytes == fast.junk_bytes
    single = FastParser(mavlink.MAVLink(None))
    assert len([m for b in stream[:20_000] for m in single.feed(bytes((b,)))]) == len(
        FastParser(mavlink.MAVLink(None)).feed(stream[:20_000]))


def test_unknown_ids_are_counted_not_returned():
    from pymavlink.dialects.v20 import ardupilotmega

    apm = ardupilotmega.MAVLink(None, 1, 1)
    frame = apm.ahrs2_encode(0, 0, 0, 0, 0, 0).pack(apm)  # id 178: not in our dialect
    parser = FastParser(mavlink.MAVLink(None))
    tx = mavlink.MAVLink(None, 1, 1)
    out = parser.feed(frame + tx.heartbeat_encode(12, 0, 0, 0, 4).pack(tx))
    assert [m.get_type() for m in out] == ["HEARTBEAT"]
    assert parser.bad["unknown_id"] == 1 and decode_frame(frame) is None
    # Another dialect's message is not ours to pack: pymavlink does it.
    msg = apm.ahrs2_encode(1, 2, 3, 4, 5, 6)
    assert fastcodec.pack(mavlink.MAVLink(None, 1, 1), msg) == msg.pack(apm)


def signer(key: bytes, sysid: int = 1) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(None, sysid, 1)
    mav.signing.secret_key = key
    mav.signing.timestamp = 1_000_000
    mav.signing.link_id = 3
    mav.signing.sign_outgoing = True
    return mav


def test_signed_frames_are_checked_by_pymavlink():
    key = bytes(range(32))
    a, b = signer(key), signer(key)
    msg = a.rov_motor_command_encode(7, [127] * 5, 0, 0)
    frame = msg.pack(a)
    assert fastcodec.pack(b, msg) == frame and frame[2] & mavlink.MAVLINK_IFLAG_SIGNED
    frames = frame + b"".join(
        fastcodec.pack(a, a.rov_motor_command_encode(s, [1] * 5, 0, 0)) for s in (8, 9))

    rx = mavlink.MAVLink(None)
    rx.signing.secret_key = key
    (m1, m2, m3) = FastParser(rx).feed(frames)
    assert [m.seq for m in (m1, m2, m3)] == [7, 8, 9]
    assert m1.get_signed() and m1.get_link_id() == 3 and rx.signing.goodsig_count == 3
    ref = mavlink.MAVLink(None)
    ref.signing.secret_key = key
    for f, r in zip((m1, m2, m3), FrameParser(ref).feed(frames), strict=True):
        assert_same_message(f, r)

    wrong = mavlink.MAVLink(None)
    wrong.signing.secret_key = bytes(32)
    parser = FastParser(wrong)
    assert parser.feed(frames) == [] and parser.bad["signature"] == 3
    # With a key set, pymavlink refuses unsigned frames too (no allow_unsigned_callback).
    unsigned = mavlink.MAVLink(None, 1, 1)
    assert parser.feed(fastcodec.pack(unsigned, unsigned.heartbeat_encode(1, 0, 0, 0, 4))) == []
    assert parser.bad["signature"] == 4
    wrong.signing.allow_unsigned_callback = lambda mav, msgid: True
    assert len(parser.feed(fastcodec.pack(unsigned, unsigned.heartbeat_encode(1, 0, 0, 0, 4)))) == 1


def test_mavlink1_frames_go_through_pymavlink():
    a, b = mavlink.MAVLink(None, 2, 3), mavlink.MAVLink(None, 2, 3)
    msg = a.raw_imu_encode(1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 1, 2)
    frame = msg.pack(a, force_mavlink1=True)
    assert frame[0] == mavlink.PROTOCOL_MARKER_V1
    assert fastcodec.pack(b, msg, force_mavlink1=True) == frame
    (got,) = FastParser(mavlink.MAVLink(None)).feed(frame)
    assert_same_message(got, mavlink.MAVLink(None).decode(bytearray(frame)))
    # pymavlink sends the extension fields in MAVLink 1 frames too (untruncated payload).
    assert (got.zmag, got.id, got.temperature) == (10, 1, 2) and frame[1] == 29
    assert_same_message(decode_frame(frame), got)


def test_decode_frame_refuses_what_is_not_one_good_frame():
    tx = mavlink.MAVLink(None, 1, 1)
    frame = fastcodec.pack(tx, tx.heartbeat_encode(12, 0, 0, 0, 4))
    assert decode_frame(frame).type == 12 and decode_frame(bytearray(frame)).type == 12
    bad_crc = bytearray(frame)
    bad_crc[-1] ^= 1
    bad_flags = bytearray(frame)
    bad_flags[2] = 0x04
    for bad in (bytes(bad_crc), bytes(bad_flags), frame[:-1], frame + b"\x00", b"", b"\x00" * 12):
        assert decode_frame(bad) is None


def test_parser_never_raises_and_survives_odd_input():
    parser = FastParser(mavlink.MAVLink(None))
    rng = random.Random(3)
    for _ in range(300):
        assert isinstance(parser.feed(rng.randbytes(rng.randrange(0, 300))), list)
    assert parser.feed(b"") == []
    tx = mavlink.MAVLink(None, 1, 1)
    frame = fastcodec.pack(tx, tx.heartbeat_encode(12, 0, 0, 0, 4))
    # Whatever junk came before, a false start's claim is at most 280 bytes.
    assert len(parser.feed(b"\x00" * 300 + frame)) >= 1
    assert len(parser.feed(bytearray(frame) + memoryview(frame))) == 2


def test_endpoints_use_the_fast_codec():
    a, b = MemoryTransport.pair()
    board, pilot = Endpoint(a, 1, 158), Endpoint(b, 1, 1)
    assert isinstance(pilot.parser, FastParser)
    sent = board.send(board.mav.rov_board_analog_encode(5, [100, 200], 3, [1, 2, 3, 4, 5, 6]))
    (msg,) = pilot.recv()
    assert (msg.pressure, msg.battery, msg.get_srcComponent()) == ([100, 200], [1, 2, 3, 4, 5, 6],
                                                                   158)
    assert bytes(msg.get_msgbuf()) == sent


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.msgname)
def test_frame_packer_makes_the_same_frame_as_packing_the_message(cls):
    """``frame_packer(cls)(mav, *values)`` is byte for byte ``pack(mav, cls(*values))``, for
    every message of the dialect: arrays, chars, extensions, zero tails included."""
    rng = random.Random(cls.id)
    packer = fastcodec.frame_packer(cls)
    mav = mavlink.MAVLink(None, srcSystem=7, srcComponent=158)
    for _ in range(20):
        msg = random_message(rng, cls)
        values = [getattr(msg, "_" + n + "_raw", None) if t == "char" else getattr(msg, n)
                  for n, t in zip(cls.fieldnames, cls.fieldtypes, strict=True)]
        mav.seq = rng.randrange(256)
        try:
            expected = fastcodec.pack(mav, cls(*values))
        except Exception as e:  # out-of-range values: the packer must refuse them too
            with pytest.raises(type(e)):
                packer(mav, *values)
            continue
        assert packer(mav, *values) == expected


def test_frame_packer_signs_like_the_ordinary_path():
    a = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    b = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    for mav in (a, b):
        mav.signing.secret_key = bytes(range(32))
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = 1000
    frame = fastcodec.frame_packer(mavlink.MAVLink_attitude_message)(a, 1, 0.1, 0.2, 0.3, 0, 0, 0)
    assert frame == fastcodec.pack(b, mavlink.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0))
    assert frame[2] & mavlink.MAVLINK_IFLAG_SIGNED


@pytest.mark.parametrize(("extras", "wanted"), [
    (False, set()), (True, {mavlink.MAVLINK_MSG_ID_RAW_IMU}),
    (True, {mavlink.MAVLINK_MSG_ID_ROV_MOTOR_COMMAND})], ids=["none", "v1_raw_imu", "command"])
def test_only_returns_those_ids_and_counts_as_without(extras, wanted):
    stream, _ = noisy_stream(60_000, seed=11, extras=extras)
    all_mav, only_mav = mavlink.MAVLink(None), mavlink.MAVLink(None)
    every, some = FastParser(all_mav), FastParser(only_mav)
    rng = random.Random(3)
    i, got_all, got_some = 0, [], []
    while i < len(stream):  # the same chunks for both
        k = rng.randrange(1, 400)
        got_all += every.feed(stream[i : i + k])
        got_some += some.feed(stream[i : i + k], only=wanted)
        i += k
    assert all(m.get_msgId() in wanted for m in got_some)
    assert bool(got_some) == bool(wanted)
    assert [bytes(m.get_msgbuf()) for m in got_some] == [
        bytes(m.get_msgbuf()) for m in got_all if m.get_msgId() in wanted]
    assert some.skipped == len(got_all) - len(got_some) > 0
    assert some.bad == every.bad and some.junk_bytes == every.junk_bytes
    for counter in ("total_bytes_received", "total_packets_received", "total_receive_errors"):
        assert getattr(only_mav, counter) == getattr(all_mav, counter), counter


def test_endpoint_recv_only_counts_every_message():
    tx, rx = MemoryTransport.pair()
    sender, receiver = Endpoint(tx, 1, 1), Endpoint(rx, 255, 190)
    sender.send(sender.mav.heartbeat_encode(12, 0, 0, 0, 4))
    sender.send(sender.mav.statustext_encode(6, b"hello"))
    sender.send(sender.mav.heartbeat_encode(12, 0, 0, 0, 4))
    out = receiver.recv(only={mavlink.MAVLINK_MSG_ID_STATUSTEXT})
    assert [m.text for m in out] == ["hello"] and receiver.received == 3
