"""MAVLink 2 signing on the ground-station link: the key file and switching it on, for the
autopilot (``rov autopilot --signing-key``) and the station (``rov gcs --signing-key``) alike."""

from __future__ import annotations

import hashlib
import time

from rovlink.endpoint import Endpoint


def load_signing_key(path: str) -> bytes:
    """A 32-byte MAVLink 2 signing key from a file: 64 hex digits, or any passphrase
    (hashed with SHA-256, as MAVProxy's ``signing setup`` does)."""
    text = open(path, "rb").read().strip()
    try:
        key = bytes.fromhex(text.decode())
        if len(key) == 32:
            return key
    except ValueError:
        pass
    return hashlib.sha256(text).digest()


def enable_signing(endpoint: Endpoint, key: bytes, link_id: int = 0) -> None:
    """Sign what ``endpoint`` sends and refuse what arrives unsigned or wrongly signed."""
    s = endpoint.mav.signing
    s.secret_key, s.link_id, s.sign_outgoing = key, link_id, True
    s.allow_unsigned_callback = None
    # 10 µs units since 2015. Never backwards (a new key, a clock step): receivers refuse a
    # stream whose timestamp does not increase, even across a change of key.
    s.timestamp = max(s.timestamp, int((time.time() - 1420070400) * 100000))


