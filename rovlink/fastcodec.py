"""Fast MAVLink 2 encoding and decoding, driven by the generated module's own metadata.

pymavlink's generated code packs a frame in ~10 µs and parses one in ~20 µs, too slow
for a lockstep simulator at hundreds of times real time and for bulk tlog reading.
This module does the same work with fewer Python steps, and nothing in it is a
hand-written message layout: each message class of ``rovlink.protocol.mavlink``
already carries its wire format (``unpacker``, a precompiled :class:`struct.Struct`
in wire order), its field order (``ordered_fieldnames``, ``orders``, ``lengths``,
``array_lengths``, ``fieldtypes``) and its ``crc_extra``; the CRC is the
``fastcrc.crc16.mcrf4xx`` that pymavlink itself uses, seeded with 0xFFFF over
header-after-magic + payload and then fed the one ``crc_extra`` byte.

pymavlink stays the reference and the fallback:

* :func:`pack` hands MAVLink 1, signed output and anything not a generated message
  class back to ``msg.pack(mav)``.
* :class:`FastParser` and :func:`decode_frame` decode unsigned MAVLink 2 frames
  themselves and give MAVLink 1 frames, signed frames and every frame for a
  ``mav`` that has a signing key to ``mav.decode``, so signature checks are
  pymavlink's own.

The messages that come out are real instances of the generated classes with exactly
the attributes pymavlink's ``decode`` gives them (the attribute template of each
class is taken from a message pymavlink itself decoded), so users cannot tell them
apart.  ``tests/rovlink/test_fastcodec.py`` checks every message class byte for byte
and attribute for attribute against pymavlink.
"""

from __future__ import annotations

import inspect
import keyword
import re
import struct
from collections import Counter
from collections.abc import Callable
from typing import Any

from fastcrc.crc16 import mcrf4xx

from rovlink.protocol import mavlink

_V1 = mavlink.PROTOCOL_MARKER_V1
_V2 = mavlink.PROTOCOL_MARKER_V2
_HEADER_V1 = mavlink.HEADER_LEN_V1
_HEADER_V2 = mavlink.HEADER_LEN_V2
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_SIG_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
_CRC_SEED = 0xFFFF
# pymavlink skips the CRC check when MAV_IGNORE_CRC is set to anything (even "0").
_IGNORE_CRC = bool(mavlink.MAVLINK_IGNORE_CRC)
# The generated module decides the wire version; in a MAVLink 1 build every pack falls back.
_WIRE_V2 = float(mavlink.WIRE_PROTOCOL_VERSION) == 2.0

_CRC = struct.Struct("<H")
_MARKER = re.compile(b"[\xfd\xfe]")  # the start bytes pymavlink's parser resynchronises on
_Header = mavlink.MAVLink_header
_HEADER_ATTRS = tuple(vars(_Header(0)))
_new = object.__new__

Message = mavlink.MAVLink_message


def bad_kind(reason: str) -> str:
    """Map a pymavlink ``MAVError``/``MAVLink_bad_data`` reason to a counter name.

    Parameters
    ----------
    reason : str
        The text pymavlink gives.

    Returns
    -------
    str
        One of ``"crc"``, ``"unknown_id"``, ``"signature"``, ``"length"``, ``"flags"``,
        ``"other"``.
    """
    if "CRC" in reason:
        return "crc"
    if "unknown MAVLink message ID" in reason:
        return "unknown_id"
    if "signature" in reason.lower():
        return "signature"
    if "length" in reason:
        return "length"
    if "incompat_flags" in reason:
        return "flags"
    return "other"


# Per-class pack and build functions are generated as Python source from the class's
# metadata and compiled once, the way collections.namedtuple and dataclasses build
# their methods.  On this interpreter a generic loop over the fields (getattr/setattr
# or dict building per field) costs 2-3 µs per message more than straight-line code:
# the pack function is the very expression pymavlink's generator writes into each
# class's pack(), and the build function stores the same attributes, in the same
# order, as pymavlink's decode + constructor do, which also lets CPython keep them
# in the class's shared-key inline layout as for pymavlink's own instances.
_UNPACK_LIMIT = 64  # wider messages index the tuple instead of unpacking it into locals
_IMMUTABLE = (type(None), bool, int, float, str, bytes, tuple)


def _encode_char(v: Any) -> Any:
    # pymavlink's constructors only take bytes for char fields; a str is encoded
    # rather than refused (struct's "Ns" then pads or cuts it as for bytes).
    return v.encode() if v.__class__ is str else v


def _identifier(name: str) -> str:
    if not name.isidentifier() or keyword.iskeyword(name):
        raise ValueError(f"not usable as an attribute in generated code: {name!r}")
    return name


class _Codec:
    """What one generated message class needs for the fast path, built once from its metadata.

    ``payload`` or ``build`` is None when the class cannot take the fast path that
    way (a name not usable as an attribute, decoded attributes not all understood);
    such messages are packed or decoded by pymavlink.
    """

    __slots__ = ("cls", "msgid", "size", "unpack_from", "unpack", "extra", "fields", "payload",
                 "build")

    def __init__(self, cls: type[Message]) -> None:
        self.cls = cls
        self.msgid = cls.id
        s = cls.unpacker  # the very Struct pymavlink packs and unpacks this class with
        self.size = s.size
        self.unpack_from = s.unpack_from
        self.unpack = s.unpack
        self.extra = bytes((cls.crc_extra,))
        self.fields: list[tuple[str, str, int, int]] = []
        self.payload: Callable[[Any], bytes] | None = None
        self.build: Callable[..., Message] | None = None
        try:
            types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
            # One entry per wire-order field: (name, kind, array length, values in the
            # tuple).  ``array_lengths`` says what pack() indexes; ``lengths`` says what
            # decode() makes a list of (1 for scalars and for char arrays: one "Ns" item).
            self.fields = [
                (_identifier(name),
                 "char" if types[name] == "char" else "array" if alen else "scalar", alen, n)
                for name, alen, n in zip(
                    cls.ordered_fieldnames, cls.array_lengths, cls.lengths, strict=True
                )
            ]
            self.payload = _payload_packer(cls, self.fields)
            self.build = _builder(cls, self.fields, _template(cls, self))
        except Exception:  # noqa: BLE001 - whatever we do not understand stays pymavlink's
            pass


def _compile(name: str, src: str, env: dict[str, Any]) -> Callable[..., Any]:
    code = compile(src, f"<fastcodec {name}>", "exec")
    exec(code, env)  # noqa: S102 - source built above from the generated module's metadata
    return env[name]


def _payload_packer(cls: type[Message], fields: list) -> Callable[[Any], bytes]:
    """msg -> untruncated payload, reading exactly what the generated pack() reads."""
    args = []
    for name, kind, alen, _ in fields:
        if kind == "char":
            args.append(f"_enc(m._{name}_raw)")
        elif kind == "array":
            args.extend(f"m.{name}[{i}]" for i in range(alen))
        else:
            args.append(f"m.{name}")
    src = f"def payload(m):\n    return _pack({', '.join(args)})\n"
    return _compile("payload", src, {"_pack": cls.unpacker.pack, "_enc": _encode_char})


def _template(cls: type[Message], codec: _Codec) -> dict[str, Any]:
    """The instance dict of a message pymavlink itself decoded: the attributes to set.

    Taking it from pymavlink rather than writing the list here keeps the set and the
    order of attributes exactly pymavlink's, version to version.
    """
    head = _Header(cls.id, 0, 0, codec.size, 0, 0, 0).pack()
    payload = bytes(codec.size)
    crc = mcrf4xx(payload + codec.extra, mcrf4xx(head[1:], _CRC_SEED))
    frame = bytearray(head + payload + _CRC.pack(crc))
    msg = mavlink.MAVLink(None).decode(frame)
    if type(msg) is not cls:
        raise ValueError(f"pymavlink decoded {type(msg).__name__} for {cls.__name__}")
    return dict(vars(msg))


def _builder(cls: type[Message], fields: list, template: dict[str, Any]) -> Callable[..., Any]:
    """(unpacked tuple, frame, crc) -> message with the attributes pymavlink's decode sets.

    pymavlink makes a list of each array, strips trailing NULs off char fields and
    runs the constructor, which keeps those bytes as ``_name_raw`` and the text up to
    the first NUL, decoded as ASCII with replacement, as ``name``.
    """
    n_values = sum(n for *_, n in fields)
    unpacked = n_values <= _UNPACK_LIMIT
    prelude = []
    if unpacked and n_values:
        prelude.append(f"{', '.join(f'v{k}' for k in range(n_values))}, = t")
    value: dict[str, str] = {}  # attribute -> expression, for the per-frame attributes
    k = 0
    for name, kind, _, n in fields:
        if kind == "char":
            prelude.append(f"r{k} = {f'v{k}' if unpacked else f't[{k}]'}.rstrip(b'\\x00')")
            value[f"_{name}_raw"] = f"r{k}"
            value[name] = f"r{k}.split(b'\\x00', 1)[0].decode('ascii', errors='replace')"
        elif n > 1:
            items = ", ".join(f"v{j}" for j in range(k, k + n))
            value[name] = f"[{items}]" if unpacked else f"list(t[{k}:{k + n}])"
        else:
            value[name] = f"v{k}" if unpacked else f"t[{k}]"
        k += n
    header = {
        "mlen": "frame[1]",
        "seq": "frame[4]",
        "srcSystem": "frame[5]",
        "srcComponent": "frame[6]",
        "msgId": str(cls.id),
        "incompat_flags": "frame[2]",
        "compat_flags": "frame[3]",
    }
    if set(header) == set(_HEADER_ATTRS):
        # Build the header in line too, attributes in MAVLink_header.__init__'s order.
        prelude.append("h = _new(_H)")
        prelude.extend(f"h.{attr} = {header[attr]}" for attr in _HEADER_ATTRS)
        value["_header"] = "h"
    else:  # a pymavlink whose header has other attributes: let its constructor decide
        value["_header"] = (
            f"_H({cls.id}, frame[2], frame[3], frame[1], frame[4], frame[5], frame[6])"
        )
    value["_msgbuf"] = "frame"
    value["_payload"] = "frame[6:-2]"  # sic: pymavlink slices from 6 even for MAVLink 2
    value["_crc"] = "crc"
    value["_signed"] = "False"  # the fast path only sees unsigned frames
    value["_link_id"] = "None"
    missing = set(value) - set(template)
    if missing:
        raise ValueError(f"pymavlink's {cls.__name__} has no {sorted(missing)}")
    env: dict[str, Any] = {"_new": _new, "_cls": cls, "_H": _Header}
    stores = []
    for i, (attr, default) in enumerate(template.items()):
        if attr in value:
            stores.append(f"m.{_identifier(attr)} = {value[attr]}")
            continue
        # Anything else is the same for every message of the class; share it only if
        # it cannot be mutated through one message (or pymavlink shares it too).
        shared = any(default is v for v in vars(cls).values()) or any(
            default is v for v in vars(Message).values()
        )
        if not (isinstance(default, _IMMUTABLE) or shared):
            raise ValueError(f"{cls.__name__}.{attr} is per-instance and mutable")
        env[f"_c{i}"] = default
        stores.append(f"m.{_identifier(attr)} = _c{i}")
    body = "\n    ".join([*prelude, "m = _new(_cls)", *stores, "return m"])
    return _compile("build", f"def build(t, frame, crc):\n    {body}\n", env)


_BY_CLASS: dict[type, _Codec] = {}
_BY_ID: dict[int, _Codec] = {}
_GENERATED = {cls: msgid for msgid, cls in mavlink.mavlink_map.items()}


def _codec_for_class(cls: type) -> _Codec | None:
    codec = _BY_CLASS.get(cls)
    if codec is None:
        msgid = _GENERATED.get(cls)
        if msgid is None:  # a subclass, another dialect's class, BAD_DATA, ...: pymavlink's job
            return None
        codec = _BY_ID[msgid] = _BY_CLASS[cls] = _Codec(cls)
    return codec


def _codec_for_id(msgid: int) -> _Codec | None:
    codec = _BY_ID.get(msgid)
    if codec is None:
        cls = mavlink.mavlink_map.get(msgid)
        if cls is None:
            return None
        codec = _codec_for_class(cls)
    return codec


def pack(mav: mavlink.MAVLink, msg: Message, force_mavlink1: bool = False) -> bytes:
    """Encode ``msg`` as pymavlink's ``msg.pack(mav)`` does, only faster.

    Like ``msg.pack``, this uses ``mav.seq``, ``mav.srcSystem`` and ``mav.srcComponent``
    but does not advance ``mav.seq`` (pymavlink's ``mav.send`` does that after packing),
    truncates trailing zero bytes of the payload (keeping at least one) and leaves
    ``msg.get_msgbuf()``, ``get_header()``, ``get_payload()`` and ``get_crc()`` as
    pymavlink would.

    Parameters
    ----------
    mav : mavlink.MAVLink
        Sender state: sequence number, ids, signing.
    msg : mavlink.MAVLink_message
        A message from one of the generated ``*_encode`` calls or classes.
    force_mavlink1 : bool
        As in ``msg.pack``; MAVLink 1 goes to pymavlink.

    Returns
    -------
    bytes
        The frame.

    Notes
    -----
    Signed output, MAVLink 1 and messages that are not exactly a generated class are
    handed to ``msg.pack(mav)``.
    """
    codec = _BY_CLASS.get(type(msg)) or _codec_for_class(type(msg))
    if (codec is None or codec.payload is None or force_mavlink1 or not _WIRE_V2
            or mav.signing.sign_outgoing):
        return msg.pack(mav, force_mavlink1=force_mavlink1)
    payload = codec.payload(msg)
    # MAVLink 2 drops trailing zero bytes but always sends at least one payload byte.
    p = payload.rstrip(b"\x00") or payload[:1]
    header = _Header(codec.msgid, 0, 0, len(p), mav.seq, mav.srcSystem, mav.srcComponent)
    head = header.pack()  # pymavlink's own header layout (and its range checks)
    # X.25 over everything after the start byte, then the class's crc_extra byte.
    crc = mcrf4xx(p + codec.extra, mcrf4xx(head[1:], _CRC_SEED))
    frame = head + p + _CRC.pack(crc)
    msg._header = header
    msg._payload = p
    msg._msgbuf = bytearray(frame)
    msg._crc = crc
    return frame


def _decode_v2(frame: bytearray) -> Message | str:
    """Decode one complete unsigned MAVLink 2 frame; a counter name if it is refused."""
    codec = _BY_ID.get(frame[7] | frame[8] << 8 | frame[9] << 16)
    if codec is None:
        codec = _codec_for_id(frame[7] | frame[8] << 8 | frame[9] << 16)
        if codec is None:
            return "unknown_id"
    size = codec.size
    if frame[1] > size:  # longer than its message: see too_long
        return "length"
    if codec.build is None:
        return _decode_pymavlink(_DEFAULT_MAV, frame)
    crc = frame[-2] | frame[-1] << 8
    if mcrf4xx(frame[1:-2] + codec.extra, _CRC_SEED) != crc:
        if not _IGNORE_CRC:
            return "crc"
    if frame[1] == size:
        t = codec.unpack_from(frame, _HEADER_V2)
    else:  # truncated trailing zeros: pad them back
        t = codec.unpack(frame[_HEADER_V2:-2].ljust(size, b"\x00"))
    return codec.build(t, frame, crc)


_SKIPPED = object()  #: what _check_v2 gives for a valid frame that was not wanted


def _check_v2(frame: bytearray, only) -> Message | str | object:
    """:func:`_decode_v2` for a reader that wants only the ids in ``only``: the same refusals,
    and for a valid frame of another id :data:`_SKIPPED` instead of its message."""
    msgid = frame[7] | frame[8] << 8 | frame[9] << 16
    if msgid in only:
        return _decode_v2(frame)
    codec = _BY_ID.get(msgid) or _codec_for_id(msgid)
    if codec is None:
        return "unknown_id"
    if frame[1] > codec.size:
        return "length"
    if codec.build is None:
        return _decode_pymavlink(_DEFAULT_MAV, frame)
    if mcrf4xx(frame[1:-2] + codec.extra, _CRC_SEED) != (frame[-2] | frame[-1] << 8):
        if not _IGNORE_CRC:
            return "crc"
    return _SKIPPED


def too_long(frame: bytes | bytearray) -> bool:
    """Whether a whole frame (MAVLink 1 or 2) carries a payload longer than its message.

    pymavlink accepts such a frame and drops the excess (it could be a newer dialect's
    extensions); MAVLink's C parser, built with ``MAVLINK_CHECK_MESSAGE_LENGTH`` as our
    firmware's link is (``firmware/src/link.cpp``), refuses it, and so does every parser
    here.  On a link of ours it can only be damage: a changed length byte whose frame
    swallowed what followed it and then passed the CRC by chance.  A peer with a newer
    dialect than our pymavlink's must be met by updating pymavlink.
    """
    if len(frame) < (_HEADER_V2 if frame[0] == _V2 else _HEADER_V1):
        return False  # no whole header: not a frame to judge
    msgid = frame[7] | frame[8] << 8 | frame[9] << 16 if frame[0] == _V2 else frame[5]
    codec = _BY_ID.get(msgid) or _codec_for_id(msgid)
    return codec is not None and frame[1] > codec.size


def _decode_pymavlink(mav: mavlink.MAVLink, frame: bytearray) -> Message | str:
    """pymavlink's decode, with its refusals turned into counter names (and a payload
    longer than its message refused, which pymavlink does not: :func:`too_long`)."""
    if too_long(frame):
        return "length"
    try:
        m = mav.decode(frame)
    except mavlink.MAVError as e:
        return bad_kind(str(e.message))
    except Exception:  # pymavlink has raised other things on garbage before
        return "other"
    if isinstance(m, mavlink.MAVLink_unknown):
        return "unknown_id"
    return m


_DEFAULT_MAV = mavlink.MAVLink(None)


def _decode(frame: bytearray, mav: mavlink.MAVLink) -> Message | str:
    """A complete frame (length already consistent) to a message or a counter name."""
    if frame[0] == _V2:
        incompat = frame[2]
        if incompat & ~_SIGNED:
            return "flags"
        if not incompat and mav.signing.secret_key is None:
            return _decode_v2(frame)
    # MAVLink 1, signed frames, or a mav that checks signatures (and so refuses
    # unsigned frames unless its allow_unsigned_callback says otherwise).
    return _decode_pymavlink(mav, frame)


def decode_frame(frame: bytes | bytearray, mav: mavlink.MAVLink | None = None) -> Message | None:
    """Decode one whole MAVLink frame, for example a tlog record.

    Parameters
    ----------
    frame : bytes or bytearray
        Exactly one frame, start byte to CRC (and signature, if signed).
    mav : mavlink.MAVLink, optional
        Whose signing state judges signed frames.  Default: a private one with no
        key, which accepts signed frames unchecked, as pymavlink does.

    Returns
    -------
    MAVLink_message or None
        The message, or None for a bad CRC, an unknown id, bad incompat flags, a
        refused signature or a length that does not match the header.
    """
    if len(frame) < 3 or frame[0] not in (_V1, _V2):
        return None
    if frame[0] == _V2:
        want = frame[1] + _HEADER_V2 + 2 + (_SIG_LEN if frame[2] & _SIGNED else 0)
    else:
        want = frame[1] + _HEADER_V1 + 2
    if len(frame) != want:
        return None
    r = _decode(frame if type(frame) is bytearray else bytearray(frame), mav or _DEFAULT_MAV)
    return None if r.__class__ is str else r


def decode_frame_kind(frame: bytes | bytearray, mav: mavlink.MAVLink | None = None
                      ) -> Message | str:
    """As :func:`decode_frame`, but a refusal comes back as its kind ("crc", "unknown_id", …)."""
    if len(frame) < 3 or frame[0] not in (_V1, _V2):
        return "other"
    if frame[0] == _V2:
        want = frame[1] + _HEADER_V2 + 2 + (_SIG_LEN if frame[2] & _SIGNED else 0)
    else:
        want = frame[1] + _HEADER_V1 + 2
    if len(frame) != want:
        return "length"
    return _decode(frame if type(frame) is bytearray else bytearray(frame), mav or _DEFAULT_MAV)


def frame_packer(cls: type[Message]) -> Callable[..., bytes]:
    """A function ``(mav, *values) -> frame`` for one message type, for the hottest senders.

    ``values`` go in the order of the generated ``*_encode`` call (arrays as sequences).  The
    frame is byte for byte what :func:`pack` makes of the encoded message, but no message object
    is built, which halves the cost; a sender that sends a message type every frame (the board's
    RAW_IMU, the autopilot's motor command) uses this.  Like :func:`pack` it does not advance
    ``mav.seq``.  Signed output and MAVLink 1 take the ordinary path, through the class.

    Parameters
    ----------
    cls : type
        A generated message class, e.g. ``mavlink.MAVLink_raw_imu_message``.

    Returns
    -------
    callable
    """
    codec = _codec_for_class(cls)
    if codec is None or codec.payload is None or not _WIRE_V2:
        def slow(mav, *values):
            return pack(mav, cls(*values))
        return slow
    names = [_identifier(n) for n in cls.fieldnames]
    # Extension fields have defaults in the class's constructor: keep them.
    defaults = {k: p.default for k, p in inspect.signature(cls.__init__).parameters.items()
                if p.default is not inspect.Parameter.empty}
    params = [f"{n}={defaults[n]!r}" if n in defaults else n for n in names]
    wire = []
    for name, kind, alen, _ in codec.fields:
        if kind == "char":
            wire.append(f"_enc({name})")
        elif kind == "array":
            wire.extend(f"{name}[{i}]" for i in range(alen))
        else:
            wire.append(name)
    msgid = codec.msgid
    # Locals and helpers carry a leading underscore: field names (``len``, ``payload``, ...)
    # are the parameters and must not shadow them.
    src = (
        f"def packer(_mav, {', '.join(params)}):\n"
        f"    if _mav.signing.sign_outgoing:\n"
        f"        return _slow(_mav, _cls({', '.join(names)}))\n"
        f"    _full = _pack({', '.join(wire)})\n"
        f"    _p = _full.rstrip(b'\\x00') or _full[:1]\n"
        f"    _h = _head(253, _len(_p), 0, 0, _mav.seq, _mav.srcSystem, _mav.srcComponent, "
        f"{msgid & 0xFFFF}, {msgid >> 16})\n"
        f"    return _h + _p + _crc_pack(_crc(_p + _extra, _crc(_h[1:], 0xFFFF)))\n"
    )
    env = {"_pack": cls.unpacker.pack, "_enc": _encode_char, "_head": _HEAD_V2.pack,
           "_crc": mcrf4xx, "_crc_pack": _CRC.pack, "_extra": codec.extra, "_cls": cls,
           "_slow": pack, "_len": len}
    return _compile("packer", src, env)


_HEAD_V2 = struct.Struct("<BBBBBBBHB")


def frame_id_if_valid(frame: bytes | bytearray) -> int:
    """The message id of a complete MAVLink 2 frame whose CRC checks, without decoding it.

    For readers that want only some messages (a tlog tool skipping telemetry): checking a CRC
    costs a fraction of building a message.  Returns -1 for a frame that is not MAVLink 2,
    not unsigned, of an unknown id, longer than its message (:func:`too_long`) or whose CRC
    fails; decode those the normal way.
    """
    if frame[0] != _V2 or frame[2]:
        return -1
    msgid = frame[7] | frame[8] << 8 | frame[9] << 16
    codec = _BY_ID.get(msgid) or _codec_for_id(msgid)
    if codec is None or frame[1] > codec.size or mcrf4xx(frame[1:-2] + codec.extra, _CRC_SEED) != (
            frame[-2] | frame[-1] << 8):
        return -1
    return msgid


class FastParser:
    """Bytes in, valid messages out; everything else counted in :attr:`bad`.

    A drop-in for :class:`rovlink.endpoint.FrameParser` with the same framing rules
    as pymavlink's robust parser: bytes that start no frame are skipped (and counted
    in :attr:`junk_bytes`), a start byte claims the length its header gives, and when
    the claimed frame is refused (bad CRC, unknown id, bad incompat flags, refused
    signature) scanning resumes at the byte after its start byte, so every valid frame
    in a noisy stream still comes out.

    Parameters
    ----------
    mav : mavlink.MAVLink
        The generated protocol object: its signing state judges signed frames, and
        its receive counters are kept up to date.
    """

    def __init__(self, mav: mavlink.MAVLink) -> None:
        self.mav = mav
        mav.robust_parsing = True  # if anyone parses with mav itself, garbage must not raise
        self.bad: Counter[str] = Counter()  #: counts by kind: crc, unknown_id, length, …
        self.junk_bytes = 0  #: bytes between frames that started no frame at all
        self.skipped = 0  #: valid frames not returned because ``feed``'s ``only`` left them out
        self._buf = bytearray()
        # Only our own generated module's objects can take the fast path.
        self._fast_ok = isinstance(mav, mavlink.MAVLink)

    @property
    def bad_frames(self) -> int:
        """Frames refused so far (all kinds but junk bytes)."""
        bad = self.bad
        return sum(bad.values()) if bad else 0  # asked several times a frame; mostly none

    def feed(self, data: bytes, only=None) -> list:
        """Parse ``data`` (any chunking) and return the valid messages completed by it.

        Parameters
        ----------
        data : bytes
            The next bytes of the stream.
        only : container of int, optional
            Return only the messages of these ids.  Every frame is still checked and
            counted as without it (CRC, bad frames, ``mav``'s receive counters); the others
            are just not built, which costs a fraction of building them: for a reader that
            wants a few kinds out of a stream (the lockstep's ground station, which looks
            only for STATUSTEXT).

        Returns
        -------
        list of MAVLink_message
            In stream order.  Never raises.
        """
        out: list = []
        try:
            self._feed(data, out, only)
        except Exception as e:  # a bug here must not take the link down; count it, resync
            self.bad["exception:" + type(e).__name__] += 1
            self._buf = bytearray()
        return out

    def _feed(self, data: bytes, out: list, only=None) -> None:
        mav = self.mav
        buf = self._buf
        buf += data
        n = len(buf)
        i = 0
        bad = self.bad
        signing = mav.signing
        fast_ok = self._fast_ok
        decode_v2 = _decode_v2
        packets = errors = skipped = 0
        while i < n:
            b0 = buf[i]
            if b0 != _V2 and b0 != _V1:
                mo = _MARKER.search(buf, i + 1)
                j = mo.start() if mo else n
                self.junk_bytes += j - i
                packets += 1  # pymavlink reports each run as one BAD_DATA
                errors += 1
                i = j
                continue
            if n - i < 3:
                break
            if b0 == _V2:
                incompat = buf[i + 2]
                end = i + buf[i + 1] + _HEADER_V2 + 2 + (_SIG_LEN if incompat & _SIGNED else 0)
            else:
                incompat = 0
                end = i + buf[i + 1] + _HEADER_V1 + 2
            if end > n:
                break  # wait for the rest, as pymavlink does, even if the flags are already bad
            frame = buf[i:end]
            if b0 == _V2 and incompat & ~_SIGNED:
                r = "flags"
            elif b0 == _V2 and not incompat and fast_ok and signing.secret_key is None:
                r = decode_v2(frame) if only is None else _check_v2(frame, only)
            else:  # MAVLink 1, signed, or a mav that checks signatures: pymavlink decides
                r = _decode_pymavlink(mav, frame)
            packets += 1
            if r.__class__ is str:
                bad[r] += 1
                if r != "unknown_id":  # pymavlink counts an unknown id as a packet, not an error
                    errors += 1
                i += 1  # rescan from the byte after the false start
            else:
                if only is None or r is not _SKIPPED and r.get_msgId() in only:
                    out.append(r)
                else:
                    skipped += 1
                i = end
        del buf[:i]
        mav.total_bytes_received += len(data)
        mav.total_packets_received += packets
        mav.total_receive_errors += errors
        self.skipped += skipped
