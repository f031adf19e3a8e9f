"""The onboard-log panel (``gcs/widgets/logs.py``) and its protocol (``gcs/log_download.py``)
against the real autopilot: SITL + autopilot in lockstep (:class:`autopilot.lockstep.Lockstep`)
serving a log folder, stepped by a Qt timer, its GCS link feeding the panel.  The link loses
LOG_DATA where a test says so.  Every wait is ``qtbot.waitUntil`` on a condition."""

from __future__ import annotations

import random

import pytest

from autopilot.lockstep import Lockstep
from autopilot.onboard_logs import LogFolder
from gcs.log_download import GIVE_UP_ASKS, EndpointLogCommands, LogDownload
from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


class SteppedVehicle:
    """A lockstep vehicle serving ``folder`` (log 1 there already, log 2 being written), whose
    GCS messages go to ``panel`` except the LOG_DATA for which ``lost(k)`` (k from 1)."""

    def __init__(self, folder: LogFolder, qtbot, lost=lambda k: False) -> None:
        from PySide6 import QtCore

        from gcs.widgets.logs import LogPanel

        folder.start().close()  # log 2, which the vehicle appends to
        self.ls = Lockstep(tlog=folder.path_of(folder.current), seed=5)
        self.ls.ap.onboard_logs.folder = folder
        self.panel = LogPanel(EndpointLogCommands(self.ls.gcs, 1), sysid=1,
                              clock=lambda: self.ls.t)
        qtbot.addWidget(self.panel)
        self.lost, self.log_data, self._seen = lost, 0, 0
        self.timer = QtCore.QTimer()
        self.timer.timeout.connect(self.step)
        self.timer.start(5)

    def step(self, frames: int = 10) -> None:
        """A few frames, then the panel gets what arrived, asks again, and shows."""
        for _ in range(frames):
            self.ls.step()
        for m in self.ls.received[self._seen:]:
            if m.get_type() == "LOG_DATA":
                self.log_data += 1
                if self.lost(self.log_data):
                    continue
            self.panel.apply(m)
        self._seen = len(self.ls.received)
        self.panel.tick()
        self.panel.refresh()

    def close(self) -> None:
        self.timer.stop()
        self.ls.close()


@pytest.fixture
def onboard(tmp_path):
    """A log folder whose log 1 is 40 kB of random bytes; ``onboard.old`` holds them."""
    folder = LogFolder(tmp_path / "onboard")
    folder.path.mkdir()
    folder.old = random.Random(3).randbytes(40_000)
    folder.path_of(1).write_bytes(folder.old)
    return folder


@pytest.fixture
def stepped(onboard, qtbot):
    made = []

    def make(**kw) -> SteppedVehicle:
        v = SteppedVehicle(onboard, qtbot, **kw)
        made.append(v)
        return v

    yield make
    for v in made:
        v.close()


def rows(panel) -> list[str]:
    return [panel.table.item(r, 0).text() for r in range(panel.table.rowCount())]


def test_the_panel_lists_the_logs_and_downloads_one_through_a_lossy_link(stepped, qtbot,
                                                                          tmp_path, onboard):
    """Refresh lists both logs; the selected one downloads byte-exact into the chosen folder
    though a burst of LOG_DATA and one in six after it were lost; the bar ends at 100 %."""
    v = stepped(lost=lambda k: 50 <= k < 120 or k % 6 == 0 and k < 400)
    p = v.panel
    p.refresh_button.click()
    qtbot.waitUntil(lambda: rows(p) == ["1", "2"], timeout=5000)
    assert p.table.item(0, 2).text() == "40.0 kB" and p.table.item(0, 1).text()
    p.table.selectRow(0)
    target = tmp_path / "downloads"
    target.mkdir()
    path = p.download_to(target)
    assert path == target / "vehicle1-00000001.tlog"
    assert p.cancel_button.isEnabled()
    qtbot.waitUntil(lambda: p.model.state == "done", timeout=20000)
    assert path.read_bytes() == onboard.old and not list(target.glob("*.part"))
    assert p.progress.value() == 1000 and p.model.asks > 0
    assert "asked again" in p.message.text() and not p.cancel_button.isEnabled()


def test_a_log_the_vehicle_lacks_fails_with_a_reason(stepped, qtbot, tmp_path):
    """The vehicle says "no log 7" and sends nothing; the panel gives up after its asks, says
    so in red, and leaves no file behind."""
    v = stepped()
    p = v.panel
    assert p.download_to(tmp_path, log_id=7) == tmp_path / "vehicle1-00000007.tlog"
    qtbot.waitUntil(lambda: p.model.state == "failed", timeout=20000)
    assert "no answer" in p.message.text() and "c00" in p.message.styleSheet()
    assert any(text == "no log 7" for _, text in v.ls.statustexts)
    assert list(tmp_path.iterdir()) == [tmp_path / "onboard"]


def test_erase_all_leaves_the_log_being_written_and_is_refused_while_armed(stepped, qtbot,
                                                                         onboard):
    v = stepped()
    p = v.panel
    v.ls.run(2.0)
    v.ls.arm_now()
    p.erase_all()
    qtbot.waitUntil(lambda: rows(p) == ["1", "2"], timeout=5000)
    assert any(text == "log erase refused: disarm first" for _, text in v.ls.statustexts)
    v.ls.ap.arm(False)
    p.erase_all()
    qtbot.waitUntil(lambda: rows(p) == ["2"], timeout=5000)
    assert onboard.numbers() == [2]


def test_the_download_button_asks_for_a_selection_first(stepped, qtbot):
    v = stepped()
    p = v.panel
    p.request_list()
    qtbot.waitUntil(lambda: rows(p) == ["1", "2"], timeout=5000)
    p.table.clearSelection()
    p.download_button.click()  # no dialog: nothing is selected
    assert p.message.text() == "select a log first" and p.model.state == "idle"


# ---- the protocol alone, against a recorder ----------------------------------------------------


class Recorder:
    """LogCommands that only record what was asked."""

    def __init__(self) -> None:
        self.sent: list[tuple] = []

    def log_request_list(self, start, end):
        self.sent.append(("list", start, end))

    def log_request_data(self, log_id, ofs, count):
        self.sent.append(("data", log_id, ofs, count))

    def log_request_end(self):
        self.sent.append(("end",))

    def log_erase(self):
        self.sent.append(("erase",))


def test_silence_is_asked_again_and_then_given_up(tmp_path):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    rec = Recorder()
    d = LogDownload(rec)
    assert d.download(3, tmp_path / "x.tlog", now_s=0.0) is None
    assert rec.sent == [("data", 3, 0, 0xFFFFFFFF)]
    d.apply(mav.log_data_encode(3, 0, 90, bytes(90)), 0.1)
    d.apply(mav.log_data_encode(3, 180, 90, bytes(90)), 0.2)
    d.tick(1.0)  # 0.8 s of silence: chunk 1 is missing
    assert rec.sent[-1] == ("data", 3, 90, 90)
    d.apply(mav.log_data_encode(3, 90, 90, bytes(90)), 1.1)
    d.tick(2.0)  # nothing missing, no end seen: what lies after
    assert rec.sent[-1] == ("data", 3, 270, 0xFFFFFFFF)
    for k in range(GIVE_UP_ASKS + 1):
        d.tick(3.0 + k)
    assert d.state == "failed" and rec.sent[-1] == ("end",)
    assert not list(tmp_path.iterdir())


def test_no_logs_and_an_empty_log(tmp_path):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    d = LogDownload(Recorder())
    d.request_list(0.0)
    d.apply(mav.log_entry_encode(0, 0, 0, 0, 0), 0.1)
    assert not d.listing and d.entries == {} and d.message == "the vehicle has no logs"
    d.download(1, tmp_path / "empty.tlog", 0.0)
    d.apply(mav.log_data_encode(1, 0, 0, bytes(90)), 0.1)
    assert d.state == "done" and (tmp_path / "empty.tlog").read_bytes() == b""


def test_the_setup_tab_of_a_live_vehicle_downloads_its_logs(window, lockstep_vehicle, tmp_path,
                                                            wait_for):
    """The panel as a pilot finds it: the Setup tab of the vehicle's tab, fed by the station's
    own link (VehicleState queues the LOG_* messages, the tab hands them to the panel)."""
    folder = LogFolder(tmp_path / "onboard")
    folder.path.mkdir()
    old = random.Random(4).randbytes(9_000)
    folder.path_of(1).write_bytes(old)
    v = lockstep_vehicle(window.port)
    v.ls.ap.onboard_logs.folder = folder  # what `rov autopilot --log-dir` serves
    wait_for(lambda: window.tab(1) is not None)
    panel = window.tab(1).logs
    assert panel in window.tab(1).setup.sections
    panel.request_list()
    wait_for(lambda: rows(panel) == ["1"])
    out = panel.download_to(tmp_path, 1)
    wait_for(lambda: panel.model.state == "done", 10_000)
    assert out.read_bytes() == old
