"""Small things at the station: full parameter values, what "mag rej" means, SONAR labels that
keep off the vehicle and each other."""

from __future__ import annotations

import math

import pytest
from rovtest.tables import row_of

from gcs.vehicle import VehicleState
from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


def _param(mav, name: str, value: float, count: int, index: int):
    msg = mav.param_value_encode(name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32, count,
                                 index)
    msg.pack(mav)  # a header, as if it had come over the link
    return msg


def test_a_long_parameter_value_is_shown_whole(qtbot):
    from PySide6 import QtGui

    from gcs.widgets.params import ParamEditor

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    state = VehicleState(1)
    editor = ParamEditor(state, None)
    qtbot.addWidget(editor)
    editor.resize(900, 300)
    editor.show()
    for i, (name, value) in enumerate((("PRESS_P_FULL", 250000.0), ("DEC_PR_KP", 2.0))):
        state.apply(_param(mav, name, value, 2, i), 0.1 * i)
    editor.refresh()
    assert editor.value_text("PRESS_P_FULL") == "250000"
    item = editor.table.item(row_of(editor.table, "PRESS_P_FULL"), 1)
    needed = QtGui.QFontMetrics(item.font() if item.font() else editor.table.font()) \
        .horizontalAdvance("250000")
    assert editor.table.columnWidth(1) >= needed + 6, (editor.table.columnWidth(1), needed)


def test_mag_rej_says_what_it_counts(qtbot):
    from gcs.widgets.numbers import NumbersPanel

    panel = NumbersPanel()
    qtbot.addWidget(panel)
    tip = panel.values["mag rej"].toolTip()
    assert "Compass samples" in tip and "EKF_EPS_M" in tip and "rejected" in tip


@pytest.mark.parametrize("scale_m", [2.5, 5.0, 10.0, 20.0])
@pytest.mark.parametrize("size", [(160, 160), (240, 240), (400, 300)])
def test_sonar_labels_keep_off_the_vehicle_and_each_other(qtbot, scale_m, size):
    """Every beam sees something close (0.3-0.9 m): before, their labels lay on the vehicle
    symbol and on each other, and so did the inner ring's."""
    from gcs.sonar_beams import SONAR_BEAMS, SonarBeam
    from gcs.widgets.sonar import SonarView

    view = SonarView()
    qtbot.addWidget(view)
    view.resize(*size)
    view.scale_m = scale_m
    beams = {o: SonarBeam(0.3 + 0.1 * i, 20.0, 1.0) for i, o in enumerate(SONAR_BEAMS)}
    view.set_state(beams, 1.0)
    labels = view.label_layout()
    assert sum(kind == "beam" for _, _, kind in labels) == len(SONAR_BEAMS)
    body = view.vehicle_rect()
    for i, (rect, text, _) in enumerate(labels):
        assert not rect.intersects(body), f"{text} on the vehicle at {scale_m} m, {size}"
        for other, other_text, _ in labels[i + 1:]:
            assert not rect.intersects(other), f"{text} on {other_text} at {scale_m} m, {size}"
    view.grab()  # and it paints


def test_sonar_far_ranges_are_written_at_their_arc(qtbot):
    from gcs.sonar_beams import SONAR_BEAMS, SonarBeam
    from gcs.widgets.sonar import SonarView

    view = SonarView()
    qtbot.addWidget(view)
    view.resize(240, 240)
    view.scale_m = 10.0
    view.set_state({o: SonarBeam(6.0, 20.0, 1.0) for o in SONAR_BEAMS}, 1.0)
    labels = view.label_layout()
    centre = view.vehicle_rect().center()

    def radius_px(rect) -> float:
        return math.hypot(rect.center().x() - centre.x(), rect.center().y() - centre.y())

    # the scale as the rings show it: each ring's label sits on its ring
    rings = [radius_px(rect) / float(text) for rect, text, kind in labels if kind == "ring"]
    assert rings and max(rings) == pytest.approx(min(rings), rel=1e-6)
    px_per_m = rings[0]
    beams = [radius_px(rect) for rect, _, kind in labels if kind == "beam"]
    assert len(beams) == len(SONAR_BEAMS)
    assert beams == pytest.approx([6.0 * px_per_m + 12] * len(beams), abs=1.0)


def test_an_autopilots_own_tlog_records_are_no_link_loss():
    """An autopilot's tlog played in the station: its ROV_CHANGE records (written into the
    tlog only, with a sequence of their own: rovlink.tlog.TlogOnly) between the frames it
    sent count as neither messages nor losses."""
    from gcs.linkstats import LinkStats
    from rovlink.tlog import TlogOnly

    sent = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    records = TlogOnly(1, 1)
    stats = LinkStats()
    for k in range(40):
        msg = sent.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC,
                                    0, 0, mavlink.MAV_STATE_ACTIVE)
        msg.pack(sent)
        sent.seq = (sent.seq + 1) % 256
        stats.heard(msg, k * 0.05)
        if k % 3 == 0:
            change = records.mav.rov_change_encode(k * 50_000, 1.0, k, 0, b"SURF_DEPTH")
            change.pack(records.mav)
            records.mav.seq = (records.mav.seq + 1) % 256
            stats.heard(change, k * 0.05)
    assert stats.lost == 0 and stats.received == 40
