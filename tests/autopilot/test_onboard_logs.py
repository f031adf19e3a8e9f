"""Onboard logs (:mod:`autopilot.onboard_logs`) over an in-memory link: the numbered tlogs
``rov autopilot --log-dir`` keeps, listed and downloaded with MAVLink's log protocol.

Numbering, LOG_ENTRY, LOG_DATA byte-exact, requests out of order and repeated, the end of a log,
bad input, erase, the budget per call.  The whole vehicle, ``rov autopilot --log-dir`` and
MAVProxy are in ``test_onboard_logs_vehicle.py``.
"""

from __future__ import annotations

import os
import random
import time
from pathlib import Path

import pytest

from autopilot.onboard_logs import (
    CHUNK_BYTES,
    LOG_DATA_PER_CALL,
    LOG_ENTRY_PER_CALL,
    MAX_QUEUED_RANGES,
    LogFolder,
    LogFolderFull,
    OnboardLogs,
)
from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.protocol import COMP_AUTOPILOT, COMP_GCS
from rovlink.tlog import TlogWriter, read_tlog

TO_THE_END = 0xFFFFFFFF  # the count downloaders send for "the rest of the log"


def write_log(folder: LogFolder, number: int, data: bytes, mtime_s: float | None = None) -> Path:
    """Put log ``number`` with ``data`` in ``folder`` (modification time ``mtime_s``)."""
    folder.path.mkdir(parents=True, exist_ok=True)
    path = folder.path_of(number)
    path.write_bytes(data)
    if mtime_s is not None:
        os.utime(path, (mtime_s, mtime_s))
    return path


class Served:
    """An :class:`OnboardLogs` and a station on the other end of an in-memory link.

    Every request goes over the wire (encoded by the station, decoded by the vehicle's
    endpoint); :attr:`refused` and :attr:`said` collect what the vehicle would say.
    """

    def __init__(self, folder: LogFolder | None, tlog: TlogWriter | None = None) -> None:
        a, b = MemoryTransport.pair("gcs")
        self.vehicle = Endpoint(a, 1, COMP_AUTOPILOT, tlog=tlog)
        self.station = Endpoint(b, 255, COMP_GCS)
        self.refused: list[str] = []
        self.said: list[str] = []
        self.logs = OnboardLogs(folder, self.vehicle, self.refused.append, self.said.append)
        self.armed = False

    def ask(self, msg) -> None:
        """Send ``msg`` from the station and let the vehicle handle it."""
        self.station.send(msg)
        for m in self.vehicle.recv():
            self.logs.handle(m, self.armed)

    def request_list(self, start: int = 0, end: int = 0xFFFF) -> None:
        self.ask(self.station.mav.log_request_list_encode(1, 1, start, end))

    def request_data(self, log_id: int, ofs: int, count: int) -> None:
        self.ask(self.station.mav.log_request_data_encode(1, 1, log_id, ofs, count))

    def serve(self, calls: int = 100_000) -> list:
        """Call ``service`` until nothing is left (or ``calls`` times); return what arrived,
        checking the budget of every call."""
        got = []
        for _ in range(calls):
            if not self.logs.busy:
                break
            self.logs.service()
            msgs = self.station.recv()
            assert sum(m.get_type() == "LOG_DATA" for m in msgs) <= LOG_DATA_PER_CALL
            assert sum(m.get_type() == "LOG_ENTRY" for m in msgs) <= LOG_ENTRY_PER_CALL
            got += msgs
        return got


def data_of(msgs, log_id: int | None = None) -> list:
    return [m for m in msgs if m.get_type() == "LOG_DATA" and (log_id is None or m.id == log_id)]


def assemble(msgs) -> bytes:
    """The bytes the LOG_DATA carry, each at its offset (holes would stay zero)."""
    buf = bytearray()
    for m in data_of(msgs):
        buf[m.ofs:m.ofs + m.count] = bytes(m.data[:m.count])
    return bytes(buf)


# ---- the folder --------------------------------------------------------------------------------


def test_a_new_log_takes_the_number_after_the_highest_present(tmp_path):
    """Numbers run on from the highest log (gaps are not refilled, as with ArduPilot); files
    that are not 8-digit ``.tlog`` names are not logs; the folder is created if missing."""
    folder = LogFolder(tmp_path / "new" / "logs")
    with folder.start() as w:
        assert folder.current == 1 and w.path.name == "00000001.tlog"
    for name in ("00000007.tlog", "00000003.tlog", "123.tlog", "00000009.bin", "0000012.tlog",
                 "00099999.tlog", "notes.txt"):
        (folder.path / name).write_bytes(b"x")
    assert folder.numbers() == [1, 3, 7]  # 99999 is beyond MAVLink's 16-bit ids
    with folder.start() as w:
        assert folder.current == 8 and w.path == folder.path_of(8) and w.path.exists()
    assert LogFolder(tmp_path / "missing").numbers() == []


def test_log_65535_leaves_no_number(tmp_path):
    folder = LogFolder(tmp_path)
    write_log(folder, 65535, b"")
    with pytest.raises(LogFolderFull, match="65535"):
        folder.start()


# ---- listing -------------------------------------------------------------------------------------


def test_the_list_gives_each_log_its_number_size_and_time(tmp_path):
    """One LOG_ENTRY per log in [start, end]: id = its number, num_logs, last_log_num, the
    file's modification time (s) and size, the log being written included (as flushed)."""
    folder = LogFolder(tmp_path)
    write_log(folder, 2, b"a" * 1000, mtime_s=1_700_000_000)
    write_log(folder, 5, b"b" * 95, mtime_s=1_700_000_500)
    with folder.start() as current:  # log 6, being written
        current.write(b"\xfd" + b"c" * 40, t_s=1.0)
        current.flush()
        s = Served(folder)
        s.request_list()
        entries = [m for m in s.serve() if m.get_type() == "LOG_ENTRY"]
        assert [(m.id, m.num_logs, m.last_log_num, m.size) for m in entries] == [
            (2, 3, 6, 1000), (5, 3, 6, 95), (6, 3, 6, 49)]
        assert [m.time_utc for m in entries[:2]] == [1_700_000_000, 1_700_000_500]
        assert abs(entries[2].time_utc - time.time()) < 60
        s.request_list(5, 5)
        assert [m.id for m in s.serve() if m.get_type() == "LOG_ENTRY"] == [5]
    assert not s.refused


def test_many_logs_are_listed_a_few_per_call(tmp_path):
    folder = LogFolder(tmp_path)
    for n in range(1, 2 * LOG_ENTRY_PER_CALL + 4):
        write_log(folder, n, bytes(n))
    s = Served(folder)
    s.request_list()
    s.logs.service()
    assert len(s.station.recv()) == LOG_ENTRY_PER_CALL
    assert [m.id for m in s.serve()] == list(range(LOG_ENTRY_PER_CALL + 1,
                                                  2 * LOG_ENTRY_PER_CALL + 4))


def test_no_logs_is_one_entry_of_zeros(tmp_path):
    """An empty folder, or none kept: one LOG_ENTRY of zeros (ArduPilot's "no logs", which
    MAVProxy prints as such); without a folder the vehicle also says how to keep logs."""
    for folder in (LogFolder(tmp_path), None):
        s = Served(folder)
        s.request_list()
        (entry,) = s.serve()
        assert (entry.id, entry.num_logs, entry.last_log_num, entry.size) == (0, 0, 0, 0)
        assert not s.refused
    assert "--log-dir" in s.said[0]


def test_a_list_range_that_is_empty_or_backwards_is_refused(tmp_path):
    folder = LogFolder(tmp_path)
    write_log(folder, 1, b"x")
    s = Served(folder)
    s.request_list(5, 2)
    s.request_list(4, 9)
    assert s.serve() == []
    assert s.refused == ["log list refused: start 5 > end 2", "no logs in 4..9; logs 1..1"]


# ---- downloading ---------------------------------------------------------------------------------


@pytest.mark.parametrize("size", [0, 1, 89, 90, 91, 900, 12_345])
def test_a_whole_log_comes_byte_exact_in_chunks_of_90(tmp_path, size):
    """From (0, to the end): LOG_DATA of 90 bytes at ofs 0, 90, 180, …, the last one shorter;
    a request at the end then gets count 0 (how a downloader learns the end when the size is
    a multiple of 90).  No refusal, and every call within its budget (checked by serve)."""
    folder = LogFolder(tmp_path)
    data = random.Random(size).randbytes(size)
    write_log(folder, 3, data)
    s = Served(folder)
    s.request_data(3, 0, TO_THE_END)
    got = data_of(s.serve(), 3)
    assert assemble(got) == data
    assert [m.ofs for m in got] == list(range(0, size, CHUNK_BYTES)) or (size == 0 and [
        (m.ofs, m.count) for m in got] == [(0, 0)])
    assert all(m.count == CHUNK_BYTES for m in got[:-1])
    s.request_data(3, size, TO_THE_END)
    (end,) = data_of(s.serve())
    assert (end.id, end.ofs, end.count) == (3, size, 0)
    assert not s.refused


def test_requests_out_of_order_repeated_and_unaligned_are_each_answered(tmp_path):
    """Arbitrary (ofs, count), shuffled and some repeated at once, all queued: every LOG_DATA
    holds the file's bytes at its offset, and together they cover every range asked."""
    folder = LogFolder(tmp_path)
    data = random.Random(1).randbytes(5000)
    write_log(folder, 1, data)
    rng = random.Random(2)
    ranges = [(rng.randrange(0, 5200), rng.choice([1, 7, 90, 91, 500, 4321, TO_THE_END]))
              for _ in range(30)]
    ranges += [(5000, TO_THE_END), (5100, 3)] + ranges[:5]  # the end; some asked twice
    rng.shuffle(ranges)
    s = Served(folder)
    for ofs, count in ranges:
        s.request_data(1, ofs, count)
    got = data_of(s.serve())
    covered = set()
    for m in got:
        assert 0 <= m.count <= CHUNK_BYTES
        assert bytes(m.data[:m.count]) == data[m.ofs:m.ofs + m.count]
        covered.update(range(m.ofs, m.ofs + m.count))
    for ofs, count in ranges:
        assert set(range(ofs, min(ofs + count, len(data)))) <= covered
    beyond = {ofs for ofs, _ in ranges if ofs >= len(data)}
    assert beyond and {m.ofs for m in got if m.count == 0} == beyond
    assert not s.refused


def test_an_absurd_count_stops_at_the_end_and_a_count_of_zero_gets_count_zero(tmp_path):
    folder = LogFolder(tmp_path)
    write_log(folder, 4, bytes(range(100)))
    s = Served(folder)
    s.request_data(4, 95, 4_000_000_000)
    assert [(m.ofs, m.count) for m in data_of(s.serve())] == [(95, 5)]
    s.request_data(4, 10, 0)
    assert [(m.ofs, m.count) for m in data_of(s.serve())] == [(10, 0)]
    s.request_data(4, 4_000_000_000, TO_THE_END)
    assert [(m.ofs, m.count) for m in data_of(s.serve())] == [(4_000_000_000, 0)]


def test_a_missing_log_is_refused_and_gets_no_data(tmp_path):
    """No LOG_DATA at all (a count 0 would say "empty log"): a refusal "no log N" instead,
    also when no folder is kept, and a download under way goes on."""
    folder = LogFolder(tmp_path)
    write_log(folder, 1, bytes(500))
    s = Served(folder)
    s.request_data(1, 0, TO_THE_END)
    for log_id in (9, 0, 65535):
        s.request_data(log_id, 0, TO_THE_END)
    assert assemble(s.serve()) == bytes(500)
    assert {m.id for m in data_of(s.station.recv())} <= {1}
    assert s.refused == ["no log 9", "no log 0", "no log 65535"]
    s = Served(None)
    s.request_data(1, 0, TO_THE_END)
    assert s.serve() == [] and s.refused == ["no log 1"]


def test_the_log_being_written_is_downloaded_up_to_its_size_when_asked(tmp_path):
    """A growing log has a fixed end for the whole transfer (its size when the first request
    came), whatever is written meanwhile; after LOG_REQUEST_END a new transfer sees more."""
    folder = LogFolder(tmp_path)
    with folder.start() as w:
        w.write(b"\xfd" * 1000, t_s=1.0)  # one record: 8 bytes of time stamp, then these
        w.flush()
        s = Served(folder)
        s.request_data(1, 0, TO_THE_END)
        s.logs.service()
        w.write(b"\xfe" * 5000, t_s=2.0)
        w.flush()
        first = s.station.recv() + s.serve()
        s.request_data(1, 1008, TO_THE_END)  # what a downloader asks for after the end
        first += s.serve()
        assert assemble(first) == folder.path_of(1).read_bytes()[:1008]
        assert (data_of(first)[-1].ofs, data_of(first)[-1].count) == (1008, 0)
        s.ask(s.station.mav.log_request_end_encode(1, 1))
        s.request_data(1, 1008, TO_THE_END)
        assert assemble(first + s.serve()) == folder.path_of(1).read_bytes()
    assert not s.refused


def test_a_log_removed_during_its_transfer_stops_it_with_a_reason(tmp_path):
    folder = LogFolder(tmp_path)
    write_log(folder, 2, bytes(9000))
    s = Served(folder)
    s.request_data(2, 0, TO_THE_END)
    s.logs.service()
    folder.path_of(2).unlink()
    s.serve()
    assert not s.logs.busy
    assert len(s.refused) == 1 and s.refused[0].startswith("log 2 transfer stopped")


def test_the_queue_of_ranges_is_bounded(tmp_path):
    folder = LogFolder(tmp_path)
    write_log(folder, 1, bytes(100_000))
    s = Served(folder)
    for k in range(MAX_QUEUED_RANGES + 3):
        s.request_data(1, k * 2 * CHUNK_BYTES, CHUNK_BYTES)
    assert s.refused == [f"log request refused: {MAX_QUEUED_RANGES} already queued"] * 3
    assert len(data_of(s.serve())) == MAX_QUEUED_RANGES


def test_log_request_end_stops_the_transfer_and_the_listing(tmp_path):
    folder = LogFolder(tmp_path)
    for n in range(1, 30):
        write_log(folder, n, bytes(10_000))
    s = Served(folder)
    s.request_list()
    s.request_data(1, 0, TO_THE_END)
    s.logs.service()
    s.ask(s.station.mav.log_request_end_encode(1, 1))
    assert not s.logs.busy and s.serve() == []


def test_log_data_stays_out_of_the_log_being_written(tmp_path):
    """The LOG_ENTRY and the requests are logged like any message; the LOG_DATA are not (a
    download would otherwise copy one log into the next)."""
    folder = LogFolder(tmp_path / "logs")
    write_log(folder, 1, bytes(2000))
    tlog = folder.start()
    s = Served(folder, tlog=tlog)
    s.request_list()
    s.request_data(1, 0, TO_THE_END)
    assert assemble(s.serve()) == bytes(2000)
    tlog.close()
    kinds = [m.get_type() for _, m in read_tlog(folder.path_of(2))]
    assert kinds.count("LOG_ENTRY") == 2 and "LOG_REQUEST_DATA" in kinds
    assert "LOG_DATA" not in kinds


# ---- erasing -------------------------------------------------------------------------------------


def test_erase_removes_every_log_but_the_current_and_only_while_disarmed(tmp_path):
    folder = LogFolder(tmp_path)
    for n in (1, 2, 4):
        write_log(folder, n, b"old")
    with folder.start():
        s = Served(folder)
        s.armed = True
        s.ask(s.station.mav.log_erase_encode(1, 1))
        assert s.refused == ["log erase refused: disarm first"] and folder.numbers() == [1, 2, 4, 5]
        s.armed = False
        s.ask(s.station.mav.log_erase_encode(1, 1))
        assert folder.numbers() == [5] and s.said == ["erased 3 logs; log 5 kept"]
        s.request_list()
        assert [(m.id, m.num_logs, m.last_log_num) for m in s.serve()] == [(5, 1, 5)]
    s = Served(None)
    s.ask(s.station.mav.log_erase_encode(1, 1))
    assert s.refused == ["log erase refused: no onboard logs kept"]
