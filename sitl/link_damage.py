"""What a damaged serial line makes of MAVLink traffic: the corruption model of ``docs/link.md``.

:class:`LinkDamage` turns real frames into damaged bytes, one kind of damage at a time:

==============  ===============================================================================
kind            what happens to a real frame
==============  ===============================================================================
``bit_flips``   one to four bits flipped anywhere after the start byte
``length``      the length byte changed to another value
``truncate``    the frame cut short
``noise``       random bytes in its place, half of them starting with a start byte
``splice``      its head joined to the tail of another real frame
``shuffle``     two to four real frames cut into pieces, and the pieces shuffled
==============  ===============================================================================

Damage never contains a whole real frame: a frame built with a valid CRC on purpose is a
command, not damage, so a piece of damage that does is drawn again.  What passes a board's
checks from this stream is therefore a false accept by definition (``bench/fuzz.py``,
``tests/sitl/test_link_odds.py``).
"""

from __future__ import annotations

import random

KINDS = ("bit_flips", "length", "truncate", "noise", "splice", "shuffle")
START_BYTES = (0xFD, 0xFE)  #: MAVLink 2 and 1


class LinkDamage:
    """Damaged versions of real traffic.

    Parameters
    ----------
    rng : random.Random
        Seeded: a seed gives the same damage every run.
    traffic : sequence of bytes
        Real frames to damage and to splice and shuffle with (at least two).
    """

    def __init__(self, rng: random.Random, traffic) -> None:
        self.rng = rng
        self.traffic = [bytes(f) for f in traffic]
        if len(self.traffic) < 2:
            raise ValueError("LinkDamage needs at least two real frames")
        self.counts = dict.fromkeys(KINDS, 0)  #: pieces of damage made, by kind

    def damage(self, frame: bytes, kind: str | None = None) -> bytes:
        """One piece of damage made from ``frame`` (a real frame), of ``kind`` or a random kind.

        Returns
        -------
        bytes
            Never empty, never containing a whole frame of the traffic or ``frame`` itself.
        """
        kind = kind or self.rng.choice(KINDS)
        make = getattr(self, "_" + kind)
        for _ in range(100):
            out, used = make(bytes(frame))
            if out and not any(f in out for f in (frame, *used)):
                self.counts[kind] += 1
                return out
        raise RuntimeError(f"could not damage a frame by {kind} without keeping it whole")

    # ---- the kinds: each gives the damage and the other real frames it was made from -----

    def _bit_flips(self, f: bytes) -> bytes:
        b = bytearray(f)
        for _ in range(self.rng.randint(1, 4)):
            b[self.rng.randrange(1, len(b))] ^= 1 << self.rng.randrange(8)
        return bytes(b), ()

    def _length(self, f: bytes) -> bytes:
        b = bytearray(f)
        b[1] = self.rng.choice([n for n in range(256) if n != b[1]])
        return bytes(b), ()

    def _truncate(self, f: bytes) -> bytes:
        return f[:self.rng.randrange(1, len(f))], ()

    def _noise(self, f: bytes) -> bytes:
        b = bytearray(self.rng.randbytes(self.rng.randrange(1, 60)))
        if self.rng.random() < 0.5:
            b[0] = self.rng.choice(START_BYTES)
        return bytes(b), ()

    def _splice(self, f: bytes) -> bytes:
        other = self.rng.choice(self.traffic)
        return f[:self.rng.randrange(1, len(f))] + other[self.rng.randrange(1, len(other)):], (
            other,)

    def _shuffle(self, f: bytes) -> bytes:
        n = min(len(self.traffic), self.rng.randint(1, 3))
        frames = [f] + self.rng.sample(self.traffic, n)
        joined = b"".join(frames)
        cuts = sorted(self.rng.sample(range(1, len(joined)), self.rng.randint(2, 5)))
        pieces = [joined[a:b] for a, b in zip([0, *cuts], [*cuts, len(joined)], strict=True)]
        self.rng.shuffle(pieces)
        return b"".join(pieces), tuple(frames)
