"""The real-time runner says when it falls behind real time, on the board link and the truth
channel, rate-limited; it keeps pace at --speed > 1; the lockstep runner never says it.

The lag is provoked on a clock of the test's own (``RealtimeRunner(clock=, sleep=)``): the
runner's sleep is where the wall time passes, and a stall is a sleep that lasts longer, as when
a busy machine does not schedule the simulator.  Nothing here depends on the machine's load.
"""

from __future__ import annotations

import pytest

from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.protocol import (
    SIM_LAG_REPORT_S,
    SIM_LAG_TEXT_MAX,
    STATUSTEXT_LEN,
    is_sim_lag_text,
    mavlink,
    sim_lag_text,
)
from sitl.runner import OVERRUN_S, LockstepRunner, RealtimeRunner, TruthChannel

WARNING = mavlink.MAV_SEVERITY_WARNING


class Wall:
    """A wall clock that moves only in the runner's sleeps; ``stalls[k]`` more seconds pass in
    the sleep after step k (the simulator not scheduled for that long)."""

    def __init__(self, sim) -> None:
        self.sim, self.t_s, self.stalls = sim, 1000.0, {}
        self.slept_s = 0.0

    def clock(self) -> float:
        return self.t_s

    def sleep(self, seconds: float) -> None:
        assert seconds > 0
        self.slept_s += seconds
        self.t_s += seconds + self.stalls.pop(self.sim.steps, 0.0)


def _rig(harness, speed: float = 1.0):
    """(runner, wall, the autopilot's end of the board link, a truth listener)."""
    h = harness(sonar=False)
    a, b = MemoryTransport.pair("truth")
    truth = TruthChannel(Endpoint(a, 1, 158), every=2)
    listener = Endpoint(b, 255, 190)
    wall = Wall(h.sim)
    runner = RealtimeRunner(h.sim, truth, speed, clock=wall.clock, sleep=wall.sleep)
    return runner, wall, h.pilot, listener


def _texts(endpoint: Endpoint) -> list[tuple[int, str]]:
    return [(m.severity, m.text) for m in endpoint.recv() if m.get_type() == "STATUSTEXT"]


def test_a_stall_is_said_on_the_board_link_and_the_truth_channel_before_the_next_frame(harness):
    """The simulator stalls 0.36 s after step 50: before frame 51 the board link carries
    "SITL 0.4 s late (1x): machine too busy" (WARNING), and the truth channel the same; the
    runner goes on from then, without a burst of catching-up steps."""
    runner, wall, pilot, listener = _rig(harness)
    wall.stalls[50] = 0.36
    runner.run(1.0)
    said, imu_before = [], 0
    for m in pilot.recv():
        if m.get_type() == "STATUSTEXT":
            said.append((m.severity, m.text, imu_before))
        elif m.get_type() == "RAW_IMU":
            imu_before = m.time_usec
    assert said == [(WARNING, "SITL 0.4 s late (1x): machine too busy", 500_000)]
    assert _texts(listener) == [(WARNING, "SITL 0.4 s late (1x): machine too busy")]
    assert runner.overruns == 1 and runner.lag_reports == 1
    assert wall.t_s - 1000.0 == pytest.approx(1.0 + 0.36, abs=1e-9)  # paced on, no burst


def test_lag_reports_are_rate_limited_and_count_the_overruns_held_back(harness):
    """A stall every simulated second for 12 s (about 15 wall s): the first is said at once,
    then one report per SIM_LAG_REPORT_S of wall time, each with the count of the overruns
    since the last report and the worst of them, none lost; a busy machine does not flood the
    station.  (The reports fall at 0.35, 5.35, 10.35 and 15.35 wall s: the stalls after
    the first, at 1.5, 2.65, 4.45 (0.8 s) | 5.6 ... 10.2 | 11.35, 12.5, 13.65.)"""
    runner, wall, pilot, listener = _rig(harness)
    for k in range(12):  # 0.15 s, and one worse (0.8 s) among the held-back ones
        wall.stalls[100 * k + 20] = 0.8 if k == 3 else 0.15
    runner.run(13.0)
    said = [text for _, text in _texts(pilot)]
    assert said == [sim_lag_text(0.15, 1), sim_lag_text(0.8, 3), sim_lag_text(0.15, 5),
                    sim_lag_text(0.15, 3)], said
    assert [text for _, text in _texts(listener)] == said
    assert runner.overruns == 12 and runner.lag_reports == 4


def test_the_held_back_overruns_are_said_when_the_interval_is_up(harness):
    """Two stalls, 1 s apart, then the machine keeps up: the second is said SIM_LAG_REPORT_S
    after the first report, without waiting for a third."""
    runner, wall, pilot, _ = _rig(harness)
    wall.stalls[10] = 0.2
    wall.stalls[110] = 0.3
    runner.run(SIM_LAG_REPORT_S + 2.0)
    assert [text for _, text in _texts(pilot)] == [sim_lag_text(0.2, 1), sim_lag_text(0.3, 1)]


def test_a_step_late_by_no_more_than_overrun_s_is_no_overrun(harness):
    """Late by OVERRUN_S (0.1 s) or less the runner catches up quietly."""
    runner, wall, pilot, listener = _rig(harness)
    wall.stalls[10] = OVERRUN_S - 0.005
    runner.run(1.0)
    assert runner.overruns == 0 and _texts(pilot) == [] and _texts(listener) == []


def test_with_link_tx_drop_the_report_goes_on_the_truth_channel_only(harness):
    """The board sends nothing (the link_tx_drop fault): not even its lag report."""
    runner, wall, pilot, listener = _rig(harness)
    runner.sim.faults.inject("link_tx_drop")
    runner.sim.step()  # the fault takes effect from the next loop on
    wall.stalls[20] = 0.5
    runner.run(0.5)
    assert _texts(pilot) == [] and [t for _, t in _texts(listener)] == [sim_lag_text(0.5, 1)]


@pytest.mark.parametrize("speed", [1.0, 10.0, 50.0])
def test_faster_than_real_time_keeps_pace_and_reports_nothing(harness, speed):
    """--speed N: N simulated seconds per wall second, steps due every 10/N ms, no overrun."""
    runner, wall, pilot, listener = _rig(harness, speed)
    runner.run(2.0)
    assert runner.sim.t_s == pytest.approx(2.0)
    assert wall.t_s - 1000.0 == pytest.approx(2.0 / speed)
    assert runner.overruns == 0 and _texts(pilot) == [] and _texts(listener) == []


def test_at_speed_10_a_stall_is_late_in_wall_seconds(harness):
    """At ×10 a 0.2 s stall is 0.2 s late (wall), the lateness the machine is behind."""
    runner, wall, pilot, _ = _rig(harness, 10.0)
    wall.stalls[100] = 0.2
    runner.run(2.0)
    assert [t for _, t in _texts(pilot)] == [sim_lag_text(0.2, 1)]


def test_the_lockstep_runner_never_says_it_is_late(harness):
    """Lockstep has no schedule: with no autopilot, each frame waits 0.15 s of wall time for
    its answer (15 times slower than real time) and no lag is reported on either channel."""
    h = harness(sonar=False)
    a, b = MemoryTransport.pair("truth")
    truth = TruthChannel(Endpoint(a, 1, 158), every=2)
    listener = Endpoint(b, 255, 190)
    runner = LockstepRunner(h.sim, truth, answer_timeout_s=0.15)
    runner.run(0.1)
    assert runner.unanswered == 10
    assert not any(is_sim_lag_text(t) for _, t in _texts(h.pilot) + _texts(listener))


def test_the_lag_text_fits_behind_the_autopilots_prefix_and_is_recognised():
    """The longest report fits in 50 characters after "board: "; other texts are not
    taken for it."""
    for late_s, n in ((0.1, 1), (3.25, 17), (1e6, 10**6)):
        text = sim_lag_text(late_s, n)
        assert len(text) <= SIM_LAG_TEXT_MAX == 50 - len("board: ") and is_sim_lag_text(text)
    assert not is_sim_lag_text("injected leak")
    assert not is_sim_lag_text("board: " + sim_lag_text(0.2, 1))


@pytest.mark.realtime
def test_rov_sitl_speed_runs_faster_than_real_time():
    """`rov sitl --speed 20` runs 2 simulated seconds and ends (its pacing is checked on a clock
    of the test's own above; a busy machine may only make it late, and say so)."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "autopilot.cli", "sitl", "--speed", "20",
                          "--duration", "2", "--board-link", "udpout:127.0.0.1:9", "--truth",
                          "none"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "real time x20" in out.stdout and "Traceback" not in out.stderr


# ---- the autopilot: what the station is told ------------------------------------------------


class RealtimeVehicle:
    """`rov sitl` and `rov autopilot` in real time, on one wall clock of the test's own: the
    runner's sleeps are where wall time passes, and the autopilot runs its loop (board, GCS,
    the board-silent watch) every 5 ms of them.  A stall makes the simulator's sleep longer
    while the autopilot goes on, as when a busy machine does not schedule the simulator."""

    def __init__(self, harness) -> None:
        from autopilot.node import Autopilot
        from rovlink.protocol import COMP_AUTOPILOT, COMP_GCS

        h = harness(sonar=False)
        self.sim = h.sim
        self.t_s, self.stalls = 1000.0, {}
        gcs_a, gcs_b = MemoryTransport.pair("gcs")
        self.ap = Autopilot(h.pilot, Endpoint(gcs_a, 1, COMP_AUTOPILOT), wall_clock=self.clock)
        self.station = Endpoint(gcs_b, 255, COMP_GCS)
        self.said: list[tuple[float, int, str]] = []  #: (wall s, severity, text) at the station
        self.runner = RealtimeRunner(h.sim, None, clock=self.clock, sleep=self.sleep)

    def clock(self) -> float:
        return self.t_s

    def sleep(self, seconds: float) -> None:
        end = self.t_s + seconds + self.stalls.pop(self.sim.steps, 0.0)
        while self.t_s < end - 1e-12:
            self.t_s = min(end, self.t_s + 0.005)
            self.ap.process_board()
            self.ap.process_gcs()
            self.ap.check_board_silence()
            self.said += [(self.t_s, m.severity, m.text) for m in self.station.recv()
                          if m.get_type() == "STATUSTEXT"]

    def board_lines(self) -> list[tuple[int, str]]:
        return [(sev, text) for _, sev, text in self.said if text.startswith("board")]


def test_the_autopilot_passes_the_lag_on_and_says_why_the_board_went_silent(harness):
    """Stalls of the simulator (0.36 s: longer than FS_BOARD_TIMEOUT, 0.2 s) while the autopilot
    runs on.  The first: "board silent" before the simulator can say anything, then its report
    passed on as the board's, then the end with the reason.  3 s later: the reason at once,
    the report held back by the simulator's rate limit (and said 5 s after the first).  Over
    10 s after that report: the start knows no reason yet (the report is too old to count),
    the end does.  A silence never takes a lag for its reason without a report."""
    v = RealtimeVehicle(harness)
    v.stalls.update({100: 0.36, 400: 0.36, 1700: 0.36})
    v.runner.run(18.0)
    CRIT, INFO = mavlink.MAV_SEVERITY_CRITICAL, mavlink.MAV_SEVERITY_INFO
    reason = ": SITL behind real time"
    assert v.board_lines() == [
        (CRIT, "board silent for 0.2 s"),
        (WARNING, "board: SITL 0.4 s late (1x): machine too busy"),
        (INFO, "board silent cleared" + reason),
        (CRIT, "board silent for 0.2 s" + reason),
        (INFO, "board silent cleared" + reason),
        (WARNING, "board: SITL 0.4 s late (1x): machine too busy"),  # the held-back one
        (CRIT, "board silent for 0.2 s"),
        (WARNING, "board: SITL 0.4 s late (1x): machine too busy"),
        (INFO, "board silent cleared" + reason),
    ], v.board_lines()
    assert v.runner.overruns == 3 and v.ap.counters.board_texts == 3
    assert not v.ap.failsafes.active & mavlink.ROV_FS_BOARD_SILENT


def test_without_lag_reports_a_silent_board_gets_no_reason(harness):
    """A board that never reports lag (the real firmware, a SITL that kept up, a cable pulled:
    link_tx_drop for 0.5 s): "board silent" and its end say nothing about the simulator (its
    watchdog tripped meanwhile: no command came for 20 of its loops); the board's clock says
    how long the gap was."""
    v = RealtimeVehicle(harness)
    v.runner.run(1.0)
    v.sim.faults.inject("link_tx_drop", duration_s=0.5)
    v.runner.run(2.0)
    assert v.board_lines() == [
        (mavlink.MAV_SEVERITY_CRITICAL, "board silent for 0.2 s"),
        (mavlink.MAV_SEVERITY_CRITICAL, "board watchdog tripped: motors, relays, lamps off"),
        (mavlink.MAV_SEVERITY_WARNING, "board frames resumed after a 0.5 s gap"),  # its clock
        (mavlink.MAV_SEVERITY_INFO, "board silent cleared")]
    assert v.runner.overruns == 0


def test_any_board_text_is_passed_on_marked_as_the_boards(harness):
    """A board's STATUSTEXT of any other kind goes to the stations with its severity, after
    "board: ", cut to 50 characters, and is no lag report."""
    v = RealtimeVehicle(harness)
    board = v.sim.board.ep
    board.send(board.mav.statustext_encode(mavlink.MAV_SEVERITY_NOTICE, b"x" * 50))
    board.send(board.mav.statustext_encode(200, b"odd severity"))
    v.runner.run(0.1)
    assert v.board_lines() == [(mavlink.MAV_SEVERITY_NOTICE, "board: " + "x" * 43),
                               (mavlink.MAV_SEVERITY_DEBUG, "board: odd severity")]
    assert v.ap.silence_reason() == ""


def _raw_texts(endpoint: Endpoint) -> list[bytes]:
    """The text fields of the STATUSTEXTs that arrived, as bytes on the wire (pymavlink reads
    them as ASCII: a character beyond it shows as U+FFFD, one per byte)."""
    frames = [bytes(m.get_msgbuf()) for m in endpoint.recv() if m.get_type() == "STATUSTEXT"]
    # MAVLink 2: a 10-byte header, the payload (its length in byte 1, trailing NULs dropped),
    # whose first byte is the severity
    return [f[10:10 + f[1]][1:1 + STATUSTEXT_LEN].rstrip(b"\0") for f in frames]


def test_the_board_link_and_the_truth_channel_cut_a_long_text_alike(harness, monkeypatch):
    """Both of the SITL's STATUSTEXTs go one way: UTF-8 cut to MAVLink's 50 bytes at a
    character's end, never through one (a reader that takes UTF-8, as a station may, would show
    garbage at the end)."""
    long = "SITL " + "é" * 40  # 85 bytes
    monkeypatch.setattr("sitl.runner.sim_lag_text", lambda late_s, overruns: long)
    runner, wall, pilot, listener = _rig(harness)
    wall.stalls[10] = 0.2
    runner.run(0.2)
    cut = ("SITL " + "é" * 22).encode()  # 49 bytes: the 23rd é would end at byte 51
    assert _raw_texts(pilot) == [cut]
    assert _raw_texts(listener) == [cut]
