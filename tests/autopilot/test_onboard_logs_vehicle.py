"""Onboard logs (:mod:`autopilot.onboard_logs`) of a whole vehicle: the numbered tlogs
``rov autopilot --log-dir`` keeps, listed and downloaded over the ground-station link.

- the whole vehicle in lockstep: a station lists the logs and downloads one byte-exact while a
  fifth of the LOG_DATA and a burst of them are lost, asking again for what is missing the way
  MAVProxy does; erase refused while armed; a missing log refused; no motor moves;
- ``rov autopilot --log-dir`` in a subprocess: one new numbered log per run;
- MAVProxy itself (skipped when it is not installed) against a real ``rov autopilot`` and
  ``rov sitl``: ``log list`` and ``log download``, compared byte for byte with the files.

The module alone, over an in-memory link, is in ``test_onboard_logs.py``.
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
from autopilot.onboard_logs import CHUNK_BYTES, LogFolder
from rovlink.protocol import mavlink

ROOT = Path(__file__).resolve().parents[2]
TO_THE_END = 0xFFFFFFFF  # the count downloaders send for "the rest of the log"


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
