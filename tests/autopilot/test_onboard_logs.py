"""Onboard logs (:mod:`autopilot.onboard_logs`): the numbered tlogs ``rov autopilot --log-dir``
keeps, listed and downloaded over the ground-station link with MAVLink's log protocol.

- the module alone, over an in-memory link: numbering, LOG_ENTRY, LOG_DATA byte-exact, requests
  out of order and repeated, the end of a log, bad input, erase, the budget per call;
- the whole vehicle in lockstep: a station lists the logs and downloads one byte-exact while a
  fifth of the LOG_DATA and a burst of them are lost, asking again for what is missing the way
  MAVProxy does; erase refused while armed; a missing log refused; no motor moves;
- ``rov autopilot --log-dir`` in a subprocess: one new numbered log per run;
- MAVProxy itself (skipped when it is not installed) against a real ``rov autopilot`` and
  ``rov sitl``: ``log list`` and ``log download``, compared byte for byte with the files.
"""

from __future__ import annotations

import importlib.util
import os
import queue
import random
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from rovtest.autotest import AutoTest
from rovtest.signals import default_sigint

from autopilot.lockstep import Lockstep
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
from rovlink.protocol import COMP_AUTOPILOT, COMP_GCS, mavlink
from rovlink.tlog import TlogWriter, read_tlog

ROOT = Path(__file__).resolve().parents[2]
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


# ---- the whole vehicle in lockstep ---------------------------------------------------------------


@pytest.fixture
def logged(tmp_path):
    """A lockstep vehicle writing log 2 of a folder whose log 1 is a closed lockstep run, and
    serving that folder; ``logged.old`` is log 1's bytes."""
    folder = LogFolder(tmp_path / "logs")
    first = Lockstep(tlog=folder.path_of(1), seed=4)
    first.run(1.0)
    first.close()
    folder.start().close()  # log 2, which this vehicle appends to
    t = AutoTest(tlog=folder.path_of(2), seed=4)
    t.ap.onboard_logs.folder = folder
    t.old = folder.path_of(1).read_bytes()
    t.folder = folder
    yield t
    t.close()


def download(t: AutoTest, log_id: int, lost, gap_s: float = 0.7,
             timeout_s: float = 120.0) -> tuple[bytes, int]:
    """Download log ``log_id`` as MAVProxy does, losing the LOG_DATA for which ``lost(k)`` (k
    counts them from 1); return (the bytes, how many times it asked again).

    One request for everything; then, whenever nothing came for ``gap_s`` simulated seconds,
    a request for each missing stretch (sent in a shuffled order, the first one twice), or
    for what lies after the highest chunk when nothing is missing; done on a short chunk (or
    count 0) with nothing missing before it.
    """
    rng = random.Random(log_id)
    chunks: dict[int, bytes] = {}
    end = None

    def ask(ofs: int, count: int) -> None:
        t.gcs.send(t.gcs.mav.log_request_data_encode(1, 1, log_id, ofs, count))

    ask(0, TO_THE_END)
    seen, k, heard, retries, start = len(t.received), 0, t.t, 0, t.t
    while True:
        t.step()
        for m in t.received[seen:]:
            if m.get_type() != "LOG_DATA" or m.id != log_id:
                continue
            k += 1
            if lost(k):
                continue
            heard = t.t
            if m.count:
                chunks[m.ofs // CHUNK_BYTES] = bytes(m.data[:m.count])
            if m.count < CHUNK_BYTES:
                end = m.ofs // CHUNK_BYTES
        seen = len(t.received)
        highest = max(chunks, default=-1)
        missing = sorted(set(range(end if end is not None else highest)) - set(chunks))
        if end is not None and not missing:
            return b"".join(chunks[i] for i in range(end + (end in chunks))), retries
        assert t.t - start < timeout_s, f"log {log_id}: {len(missing)} chunks still missing"
        if t.t - heard <= gap_s:
            continue
        heard = t.t
        if not missing:
            ask((highest + 1) * CHUNK_BYTES, TO_THE_END)
            retries += 1
            continue
        stretches, first = [], missing[0]
        for a, b in zip(missing, missing[1:] + [None], strict=True):
            if b != a + 1:
                stretches.append((first, a + 1))
                first = b
        stretches = stretches[:20]
        rng.shuffle(stretches)
        for a, b in stretches[:1] + stretches:
            ask(a * CHUNK_BYTES, (b - a) * CHUNK_BYTES)
            retries += 1


def test_a_station_lists_the_logs_and_downloads_one_through_a_lossy_link(logged):
    """Over the GCS link of the whole vehicle: the list names both logs (the one being
    written with its size so far); log 1 arrives byte-exact though a fifth of the LOG_DATA
    and a burst of 100 of them were lost, by asking again for what was missing."""
    t = logged
    t.run(1.0)
    t.gcs.send(t.gcs.mav.log_request_list_encode(1, 1, 0, 0xFFFF))
    t.wait(lambda: len([m for m in t.received if m.get_type() == "LOG_ENTRY"]) == 2, 1.0,
           "two LOG_ENTRY")
    one, two = (m for m in t.received if m.get_type() == "LOG_ENTRY")
    assert (one.id, one.num_logs, one.last_log_num, one.size) == (1, 2, 2, len(t.old))
    assert (two.id, two.num_logs, two.last_log_num) == (2, 2, 2)
    assert 0 <= two.size <= t.folder.path_of(2).stat().st_size
    assert len(t.old) > 50 * CHUNK_BYTES  # enough to lose some in the middle

    got, retries = download(t, 1, lost=lambda k: k % 5 == 2 or 150 <= k < 250)
    assert got == t.old and retries > 0
    assert t.ap.counters.commands_refused == 0 and not t.ap.armed


def test_the_log_being_written_downloads_as_a_prefix_of_itself(logged):
    t = logged
    t.run(2.0)
    got, _ = download(t, 2, lost=lambda k: k % 7 == 3)
    t.close()
    assert len(got) > 0 and t.folder.path_of(2).read_bytes()[:len(got)] == got


def test_erase_is_refused_while_armed_and_bad_requests_move_no_motor(logged):
    """Armed (MANUAL, sticks neutral): an erase is refused with a STATUSTEXT and removes
    nothing; requests for a missing log, a backwards list and more ranges than the queue
    holds are refused, said at most once a board second and counted, and the motors stay at
    stop every frame; the list still works.  Disarmed, the erase goes through."""
    t = logged
    t.run(2.0)
    t.arm()
    refused = t.ap.counters.commands_refused
    t.gcs.send(t.gcs.mav.log_erase_encode(1, 1))
    t.wait(lambda: any("log erase refused" in s for _, s in t.statustexts), 1.0,
           "the erase refused")
    assert t.folder.numbers() == [1, 2]
    t.run(1.1)  # the node says one refusal a board second
    said_before = len(t.statustexts)
    for k in range(100):
        t.gcs.send(t.gcs.mav.log_request_data_encode(1, 1, 9, k, 90))
        t.gcs.send(t.gcs.mav.log_request_list_encode(1, 1, 7, 3))
        t.step()
        assert t.ap.out.codes == [127] * 5 and t.sim.board.out.codes == [127] * 5
    texts = [s for _, s in t.statustexts[said_before:]]
    assert "no log 9" in texts and len(texts) <= 3
    assert t.ap.counters.commands_refused - refused == 1 + 200
    assert not any(m.get_type() == "LOG_DATA" and m.id == 9 for m in t.received)
    t.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    t.gcs.send(t.gcs.mav.log_erase_encode(1, 1))
    t.wait(lambda: t.folder.numbers() == [2], 1.0, "log 1 erased")
    assert any(s == "erased 1 logs; log 2 kept" for _, s in t.statustexts)


# ---- rov autopilot --log-dir ---------------------------------------------------------------------


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rov(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "autopilot.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60, **kw)


@pytest.mark.realtime
def test_rov_autopilot_keeps_each_run_as_the_next_numbered_log(tmp_path, capsys):
    """Two runs, two logs numbered 1 and 2; ``--help`` says how logs are kept and served;
    ``--tlog`` (one file, not served) and ``--log-dir`` exclude each other."""
    from autopilot.cli import main

    logs = tmp_path / "logs"
    out = rov("autopilot", "--log-dir", str(logs), "--duration", "0.3",
              "--board", f"udpin:127.0.0.1:{free_udp_port()}",
              "--gcs", f"udpout:127.0.0.1:{free_udp_port()}")
    assert out.returncode == 0, out.stderr
    assert "log 1 is " in out.stdout and (logs / "00000001.tlog").stat().st_size > 0
    (logs / "00000004.tlog").write_bytes(b"")  # a gap is not refilled: the next is 5
    out = rov("autopilot", "--log-dir", str(logs), "--duration", "0.3",
              "--board", f"udpin:127.0.0.1:{free_udp_port()}",
              "--gcs", f"udpout:127.0.0.1:{free_udp_port()}")
    assert out.returncode == 0 and "log 5 is " in out.stdout, out.stderr
    assert sorted(p.name for p in logs.iterdir()) == [
        "00000001.tlog", "00000004.tlog", "00000005.tlog"]
    with pytest.raises(SystemExit) as done:
        main(["autopilot", "--help"])
    help_text = capsys.readouterr().out
    assert done.value.code == 0
    assert "--log-dir DIR" in help_text and "log download N FILE" in help_text
    with pytest.raises(SystemExit) as done:
        main(["autopilot", "--log-dir", str(logs), "--tlog", str(tmp_path / "x.tlog")])
    assert done.value.code == 2 and "not allowed with" in capsys.readouterr().err


# ---- MAVProxy ------------------------------------------------------------------------------------


def _mavproxy() -> str | None:
    """MAVProxy's script beside this interpreter (or on the PATH), if MAVProxy is installed."""
    if importlib.util.find_spec("MAVProxy") is None:
        return None
    beside = Path(sys.executable).parent / "mavproxy.py"
    return str(beside) if beside.exists() else shutil.which("mavproxy.py")


class Console:
    """A process whose stdout lines are read by a thread; :meth:`expect` waits for one."""

    def __init__(self, args: list[str], **kw) -> None:
        self.args = args
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1, **kw)
        self.lines: list[str] = []
        self._queue: queue.Queue[str] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self._queue.put(line.rstrip("\n"))

    def send(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float) -> re.Match:
        """The first line from now on that matches ``pattern``, within ``timeout_s`` s."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not self._reader.is_alive() and self._queue.empty():
                raise AssertionError(f"no line matching {pattern!r} within {timeout_s} s; "
                                     f"{' '.join(Path(a).name for a in self.args[1:4])} "
                                     "said:\n"
                                     + "\n".join(self.lines[-40:]))
            try:
                line = self._queue.get(timeout=min(left, 0.2))
            except queue.Empty:
                continue
            self.lines.append(line)
            if m := re.search(pattern, line):
                return m

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def wait_until(condition, timeout_s: float, what: str) -> None:
    """Poll ``condition`` every 50 ms until it holds; fail after ``timeout_s`` s."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"expected {what} within {timeout_s} s"
        time.sleep(0.05)


def _vehicle(logs: Path, gcs: int, sim_s: float | None = None) -> list[Console]:
    """``rov autopilot --log-dir`` and, once it listens, ``rov sitl`` in real time for
    ``sim_s`` simulated s (or until stopped)."""
    board = free_udp_port()
    rov_ = [sys.executable, "-m", "autopilot.cli"]
    # (SIGINT at its default: the test ends the first run by Ctrl+C, also from a background job)
    ap = Console([*rov_, "autopilot", "--log-dir", str(logs), "--board",
                  f"udpin:127.0.0.1:{board}", "--gcs", f"udpout:127.0.0.1:{gcs}"], cwd=ROOT,
                 preexec_fn=default_sigint)
    ap.expect(r"rov autopilot: system 1", 60)  # its sockets are open: the board may start
    sitl = Console([*rov_, "sitl", "--board-link", f"udpout:127.0.0.1:{board}", "--truth",
                    "none", *(["--duration", str(sim_s)] if sim_s else [])], cwd=ROOT)
    return [ap, sitl]


class LossyRelay:
    """UDP between the autopilot (which sends to :attr:`port`) and a station listening on
    ``station_port``, losing the LOG_DATA datagrams for which ``lost(k)`` (k from 1)."""

    def __init__(self, station_port: int, lost) -> None:
        self.vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle_side.bind(("127.0.0.1", 0))
        self.port = self.vehicle_side.getsockname()[1]
        self.station_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.station_side.bind(("127.0.0.1", 0))
        self.station = ("127.0.0.1", station_port)
        self.lost, self.log_data, self.dropped = lost, 0, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import select

        vehicle = None
        while not self._stop.is_set():
            ready, _, _ = select.select([self.vehicle_side, self.station_side], [], [], 0.1)
            for sock in ready:
                data, addr = sock.recvfrom(65535)
                if sock is self.station_side:
                    if vehicle is not None:
                        self.vehicle_side.sendto(data, vehicle)
                    continue
                vehicle = addr
                # One frame a datagram; a MAVLink 2 frame's message id is in bytes 7-9.
                if data[:1] == b"\xfd" and int.from_bytes(data[7:10], "little") == \
                        mavlink.MAVLINK_MSG_ID_LOG_DATA:
                    self.log_data += 1
                    if self.lost(self.log_data):
                        self.dropped += 1
                        continue
                self.station_side.sendto(data, self.station)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.vehicle_side.close()
        self.station_side.close()


MAVPROXY = _mavproxy()


@pytest.mark.realtime
@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (pip install MAVProxy)")
def test_mavproxy_lists_and_downloads_the_logs_of_a_running_autopilot(tmp_path):
    """A real ``rov autopilot --log-dir`` + ``rov sitl`` pair, run once for 3 s (log 1, closed)
    and then again (log 2, being written), with MAVProxy on the GCS port behind a relay that
    loses LOG_DATA: ``log list`` names both logs with their sizes; ``log download 1`` gives
    log 1's bytes exactly although the relay lost 100 LOG_DATA in a row and then one in ten
    (MAVProxy asks again); ``log download 2`` gives a prefix of log 2, at least as long as
    listed."""
    import signal

    logs = tmp_path / "logs"
    first = _vehicle(logs, free_udp_port(), sim_s=3.0)
    try:
        assert first[1].proc.wait(timeout=60) == 0, "\n".join(first[1].lines)
        first[0].proc.send_signal(signal.SIGINT)  # the autopilot closes its log and exits
        assert first[0].proc.wait(timeout=20) == 130, "\n".join(first[0].lines)
    finally:
        for process in first:
            process.stop()
    old = (logs / "00000001.tlog").read_bytes()
    station = free_udp_port()
    relay = LossyRelay(station, lost=lambda k: 100 <= k < 200 or 200 <= k < 600 and k % 10 == 0)
    vehicle = _vehicle(logs, relay.port)
    env = dict(os.environ, HOME=str(tmp_path))  # MAVProxy's state and init scripts stay here
    mavproxy = Console([sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{station}",
                        "--no-state", "--default-modules=log"], cwd=tmp_path, env=env)
    try:
        mavproxy.expect(r"online system 1", 60)
        current = logs / "00000002.tlog"
        wait_until(lambda: current.stat().st_size > 20_000, 30, "log 2 to hold 20 kB")
        mavproxy.send("log list")
        one = mavproxy.expect(r"Log 1 +numLogs 2 lastLog 2 size (\d+)", 20)
        two = mavproxy.expect(r"Log 2 +numLogs 2 lastLog 2 size (\d+)", 20)
        assert int(one.group(1)) == len(old) > 600 * 90 and int(two.group(1)) > 20_000
        mavproxy.send(f"log download 1 {tmp_path / 'one.tlog'}")
        done = mavproxy.expect(r"Finished downloading .*one\.tlog .* (\d+) retries", 60)
        assert (tmp_path / "one.tlog").read_bytes() == old
        assert relay.dropped == 140 and int(done.group(1)) > 0
        mavproxy.send(f"log download 2 {tmp_path / 'two.tlog'}")
        mavproxy.expect(r"Finished downloading .*two\.tlog", 60)
        got = (tmp_path / "two.tlog").read_bytes()
        assert len(got) >= int(two.group(1))
        assert current.read_bytes()[:len(got)] == got
        mavproxy.send("exit")
    finally:
        for process in (mavproxy, *vehicle):
            process.stop()
        relay.close()
    print("\n".join(mavproxy.lines))  # the transcript, for pytest -s
