"""``rov replay``: the frames of a tlog, byte for byte, at the log's pace, past any damage."""

import socket
import threading

import pytest

from autopilot.cli import main
from logtools.replay import ProgressBar, ReplayStats, replay
from rovcore import UserError
from rovlink.links import Transport
from rovlink.tlog import TlogReader

TIMING_TOL_S = 0.0015  # a frame may go out up to SLEEP_MIN_S (1 ms) early


@pytest.fixture(scope="module")
def dive_frames(dive):
    """The shared dive (tests/offline/conftest.py), with what its GCS received as bytes."""
    path, received = dive
    return path, [bytes(m.get_msgbuf()) for m in received]


def log_records(path):
    """(t_s, frame bytes, message) of every record, and the byte offset each starts at."""
    out, offsets, offset = [], [], 0
    for t, m in TlogReader(path):
        frame = bytes(m.get_msgbuf())
        out.append((t, frame, m))
        offsets.append(offset)
        offset += 8 + len(frame)
    return out, offsets


class FakeClock:
    """A monotonic clock that moves only when the replay sleeps."""

    def __init__(self) -> None:
        self.now = 500.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        assert s > 0, f"asked to sleep {s} s"
        self.sleeps.append(s)
        self.now += s


class Recorder(Transport):
    """Keeps every write with the fake clock's time when it happened."""

    name = "recorder"

    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.writes: list[tuple[float, bytes]] = []

    def write(self, data: bytes) -> None:
        self.writes.append((self.clock.now, bytes(data)))

    def read(self, timeout_s: float = 0.0) -> bytes:
        return b""


def fake_replay(path, speed=1.0, **kw):
    clock = FakeClock()
    out = Recorder(clock)
    stats = replay(path, out, speed, clock=clock, sleep=clock.sleep, **kw)
    return stats, out.writes, clock


def test_default_sends_what_the_gcs_received_live_in_order_and_on_time(dive_frames):
    path, received = dive_frames
    stats, writes, clock = fake_replay(path)
    assert [frame for _, frame in writes] == received
    assert stats.sent == len(received) and stats.bytes_sent == sum(map(len, received))
    # Every frame leaves at its log time after the first (on the replay's clock).
    stamp = {frame: t for t, frame, _ in log_records(path)[0]}  # frames differ by seq/time
    t_log0, t_wall0 = stamp[writes[0][1]], writes[0][0]
    late = [(t_wall - t_wall0) - (stamp[frame] - t_log0) for t_wall, frame in writes]
    assert max(map(abs, late)) <= TIMING_TOL_S, f"worst timing error {max(map(abs, late))} s"
    span = stamp[writes[-1][1]] - t_log0
    assert sum(clock.sleeps) == pytest.approx(span, abs=TIMING_TOL_S)
    assert stats.replayed_s == pytest.approx(span, abs=1e-6) and span > 2.9
    assert stats.records == len(log_records(path)[0]) and not stats.damage


@pytest.mark.parametrize("speed", [4.0, 0.5])
def test_speed_divides_the_waits(dive_frames, speed):
    path, received = dive_frames
    stats, writes, clock = fake_replay(path, speed)
    assert [frame for _, frame in writes] == received
    assert sum(clock.sleeps) == pytest.approx(stats.replayed_s / speed, abs=TIMING_TOL_S)
    assert stats.wall_s == pytest.approx(stats.replayed_s / speed, abs=TIMING_TOL_S)


def test_speed_zero_never_sleeps(dive_frames):
    path, received = dive_frames
    stats, writes, clock = fake_replay(path, 0)
    assert clock.sleeps == [] and [frame for _, frame in writes] == received


def test_all_sends_every_record_of_the_file(dive_frames):
    path, _ = dive_frames
    records, _ = log_records(path)
    _, writes, _ = fake_replay(path, 0, send_all=True)
    frames = [frame for _, frame in writes]
    assert frames == [frame for _, frame, _ in records]
    # Nothing left out: the frames and their 8-byte stamps are the whole file.
    assert sum(len(f) + 8 for f in frames) == path.stat().st_size
    types = {m.get_type() for _, _, m in records}
    assert {"ROV_MOTOR_COMMAND", "ROV_BOARD_ANALOG"} <= types  # the board link is in there


def test_start_and_end_cut_a_window_of_the_log(dive_frames):
    path, _ = dive_frames
    records, _ = log_records(path)
    t0 = records[0][0]
    stats, writes, clock = fake_replay(path, 2.0, start_s=1.0, end_s=2.0, send_all=True)
    want = [(t, frame) for t, frame, _ in records if 1.0 <= t - t0 <= 2.0]
    assert [frame for _, frame in writes] == [frame for _, frame in want]
    assert sum(clock.sleeps) == pytest.approx((want[-1][0] - want[0][0]) / 2.0,
                                              abs=TIMING_TOL_S)


def test_passes_play_the_log_again_after_the_end(dive_frames):
    path, received = dive_frames
    stats, writes, clock = fake_replay(path, 1.0, passes=2)
    assert [frame for _, frame in writes] == received * 2 and stats.passes == 2
    second = writes[len(received)][0] - writes[0][0]
    assert second == pytest.approx(stats.replayed_s / 2, abs=0.05)  # not before pass 1 ended


def test_long_pauses_are_shortened_to_max_gap(tmp_path, dive_frames):
    path, _ = dive_frames
    data = path.read_bytes()
    later = tmp_path / "two_sessions.tlog"
    later.write_bytes(data + shifted(path, 3600.0))  # the same dive again an hour later
    stats, writes, clock = fake_replay(later, 1.0, max_gap_s=5.0)
    assert stats.gaps_cut == 1
    assert sum(clock.sleeps) == pytest.approx(2 * 3.0 + 5.0, abs=0.1)


def shifted(path, dt_s: float) -> bytes:
    """The records of a tlog with every stamp moved by ``dt_s``."""
    out = bytearray()
    for t, frame, _ in log_records(path)[0]:
        out += round((t + dt_s) * 1e6).to_bytes(8, "big") + frame
    return bytes(out)


def damaged_copy(path, tmp_path):
    """The dive with garbage over one record in the middle and the last record cut short.

    Returns the path and the byte offsets where the two damaged records start.
    """
    records, offsets = log_records(path)
    data = bytearray(path.read_bytes())
    k = len(records) // 2
    while len(records[k][1]) < 20:  # a frame with a payload of 8 bytes or more
        k += 1
    # Over the payload, not the header: a scribbled message id would read as an unknown
    # message (no CRC to check it by), which the reader counts apart from damage.
    payload = offsets[k] + 8 + 10
    data[payload : payload + 6] = b"\x55" * 6
    data = data[: offsets[-1] + 8 + len(records[-1][1]) - 5]
    bad = tmp_path / "damaged.tlog"
    bad.write_bytes(bytes(data))
    return bad, offsets[k], offsets[-1], k


def test_replay_goes_on_past_damage_and_says_where_it_was(dive_frames, tmp_path, capsys):
    path, _ = dive_frames
    bad, corrupt_at, cut_at, k = damaged_copy(path, tmp_path)
    records, _ = log_records(path)
    stats, writes, _ = fake_replay(bad, 0, send_all=True)
    frames = [frame for _, frame in writes]
    assert frames == [f for i, (_, f, _) in enumerate(records) if i not in (k, len(records) - 1)]
    assert [(d.offset, d.reason.split()[0]) for d in stats.damage] == [
        (corrupt_at, "corrupt"), (cut_at, "truncated")]

    rc = main(["replay", str(bad), "--speed", "0", "--to", f"udp:127.0.0.1:{free_port()}"])
    out = capsys.readouterr().out
    assert rc == 0
    assert f"byte {corrupt_at}:" in out and f"byte {cut_at}:" in out, out


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.realtime
def test_rov_replay_over_udp_delivers_every_frame_as_a_datagram(dive_frames, capsys):
    path, received = dive_frames
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5.0)
    got: list[bytes] = []

    def listen() -> None:
        try:
            while len(got) < len(received):
                got.append(rx.recv(65535))
        except TimeoutError:
            pass

    listener = threading.Thread(target=listen)
    listener.start()
    port = rx.getsockname()[1]
    try:
        rc = main(["replay", str(path), "--to", f"udp:127.0.0.1:{port}", "--speed", "20"])
    finally:
        listener.join(10)
        rx.close()
    assert rc == 0
    assert got == received
    out = capsys.readouterr().out
    assert f"{len(received)} of" in out and f"udpout:127.0.0.1:{port}" in out, out


@pytest.mark.parametrize("argv, words", [
    (["{tmp}/nowhere.tlog"], "no such file"),
    (["{log}", "--speed", "-2"], "--speed"),
    (["{log}", "--start", "2", "--end", "1"], "--end"),
    (["{log}", "--start", "99"], "past the end"),
    (["{log}", "--to", "carrier-pigeon"], "unknown link address"),
    (["{garbage}"], "no valid MAVLink record"),
])
def test_bad_input_is_one_line_and_exit_2(dive_frames, tmp_path, capsys, argv, words):
    garbage = tmp_path / "garbage.tlog"
    garbage.write_bytes(bytes(range(256)) * 20)
    argv = [a.format(log=dive_frames[0], garbage=garbage, tmp=tmp_path) for a in argv]
    rc = main(["replay", *argv, "--to", "udp:127.0.0.1:9"] if "--to" not in argv
              else ["replay", *argv])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and words in err and "Traceback" not in err, err


def test_the_core_refuses_an_empty_log(tmp_path):
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    with pytest.raises(UserError, match="no valid MAVLink record"):
        fake_replay(empty)


def test_progress_is_reported_a_few_times_a_second_up_to_done(dive_frames):
    path, _ = dive_frames
    calls = []
    stats, _, _ = fake_replay(path, 1.0, progress=lambda f, t, s: calls.append((f, t, s.sent)))
    fractions = [f for f, _, _ in calls]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    assert 3 / 0.25 - 2 <= len(calls) <= 3 / 0.25 + 3  # every 0.25 s of a 3 s log, and the end
    assert calls[-1][2] == stats.sent


def test_progress_bar_draws_in_place_and_ends_its_line():
    import io

    stream = io.StringIO()
    bar = ProgressBar(stream, width=10)
    bar.update(0.5, 12.0, ReplayStats(sent=7))
    bar.close()
    assert stream.getvalue() == "\r[#####.....]  50%  log    12.0 s  7 frames\n"
