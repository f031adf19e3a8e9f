"""MAVLink FTP (FILE_TRANSFER_PROTOCOL): this vehicle serves no files, and says so at once.

MAVProxy (and QGroundControl, for some pages) first try to download the parameter list as the
file ``@PARAM/param.pck`` over MAVLink FTP, and fall back to PARAM_REQUEST_LIST only when that
fails; unanswered, each attempt costs them a timeout of several seconds.  A NAK ends the
attempt: FileNotFound for an open (so the client falls back to the PARAM protocol), and
UnknownCommand for anything else.  AUTOPILOT_VERSION does not claim the FTP capability.

The FTP header inside FILE_TRANSFER_PROTOCOL.payload (MAVLink's FTP specification):
seq (uint16), session, opcode, size, req_opcode, burst_complete, padding (uint8 each),
offset (uint32), then ``size`` bytes of data.
"""

from __future__ import annotations

import struct

_HEADER = struct.Struct("<HBBBBBBI")
PAYLOAD_BYTES = 251  #: FILE_TRANSFER_PROTOCOL.payload is uint8[251]
OP_OPEN_FILE_RO, OP_OPEN_FILE_WO = 4, 11
OP_NAK = 129
ERR_UNKNOWN_COMMAND, ERR_FILE_NOT_FOUND = 7, 10


def nak_for(request_payload: bytes | list[int]) -> bytes | None:
    """The FTP payload that refuses ``request_payload``, or None if it is too short to answer.

    Parameters
    ----------
    request_payload : bytes or list of int
        FILE_TRANSFER_PROTOCOL.payload of the request.

    Returns
    -------
    bytes or None
        251 bytes: a NAK with the request's sequence number + 1, its session and opcode, and
        one byte of error code.
    """
    data = bytes(request_payload)
    if len(data) < _HEADER.size:
        return None
    seq, session, opcode, *_ = _HEADER.unpack_from(data)
    error = ERR_FILE_NOT_FOUND if opcode in (OP_OPEN_FILE_RO, OP_OPEN_FILE_WO) else \
        ERR_UNKNOWN_COMMAND
    reply = _HEADER.pack((seq + 1) & 0xFFFF, session, OP_NAK, 1, opcode, 0, 0, 0) + bytes([error])
    return reply.ljust(PAYLOAD_BYTES, b"\0")
