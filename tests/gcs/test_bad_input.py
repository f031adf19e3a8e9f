"""Bad input at the station: a vehicle that vanishes in the middle of a command.  The station
retries, says in the status log that no answer came, and stays usable: the next command, to the
vehicle back again, works.  (Unparsable numbers in the reference forms: tests/gcs/test_window.py
and below.)"""

from __future__ import annotations

import pytest
from PySide6 import QtCore

from gcs.link import COMMAND_TRIES
from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

LEFT = QtCore.Qt.MouseButton.LeftButton


def arm_commands(vehicle) -> list:
    return [m for m in vehicle.of_type("COMMAND_LONG")
            if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM]


def test_a_vehicle_that_vanishes_mid_command(window, vehicle, make_vehicle, qtbot, wait_for):
    """ARM is clicked; the vehicle hears it but never answers, then its process goes away.
    After the retries the log says "arm: no answer from vehicle 1 after 3 tries", the controls
    are still enabled, and once a vehicle 1 is back, ARM arms it."""
    tab = window.tab(1)
    c = tab.controls
    vehicle.acks = False  # it hears, it does not answer
    qtbot.mouseClick(c.arm_button, LEFT)
    wait_for(lambda: arm_commands(vehicle))  # it heard the first try...
    vehicle.timer.stop()  # ...and vanished
    vehicle.close()
    expected = f"arm: no answer from vehicle 1 after {COMMAND_TRIES} tries"
    wait_for(lambda: expected in tab.log.plain_text(), 3000 * COMMAND_TRIES + 2000)
    assert not vehicle.armed
    for w in (c.arm_button, c.disarm_button, c.emergency_button, *c.mode_buttons.values()):
        assert w.isEnabled(), f"{w.text()} disabled after a lost command"

    back = make_vehicle(window.port)  # vehicle 1 again (a restarted autopilot)
    wait_for(lambda: back.of_type("HEARTBEAT"), 3000)  # it hears the station again
    qtbot.mouseClick(c.arm_button, LEFT)
    wait_for(lambda: back.armed, 3000)
    wait_for(lambda: tab.state.armed, 3000)
    wait_for(lambda: "arm: accepted" in tab.log.plain_text())
    assert len(arm_commands(back)) == 1, "the lost command was not sent again to the new one"


BAD_TEXTS = ("abc", "1e999", "nan", "-", "")  #: letters, too big, not a number, half, nothing


def test_unparsable_numbers_in_any_reference_field_send_nothing(window, vehicle, qtbot,
                                                                 wait_for):
    """In every field of both reference forms, what the pilot types that is no number in range
    — letters, "1e999", "nan", a lone "-", an emptied field — is refused with a line naming
    the field, by Enter and by Send alike, and nothing goes out (neither the old value, which a
    spin box puts back on Enter, nor the "1" left of "1e999").  Then a good value, typed
    again, goes out as typed: the only reference message the vehicle got."""
    tab = window.tab(1)
    c = tab.controls
    Key = QtCore.Qt.Key
    for form, kind in ((c.lq_form, "ROV_LQ_REF"), (c.dec_form, "ROV_DEC_REF")):
        c.pages.setCurrentWidget(form)
        for box in form.boxes:
            for text in BAD_TEXTS:
                for by_enter in (True, False):
                    box.setFocus()
                    qtbot.keyClick(box, Key.Key_A, QtCore.Qt.KeyboardModifier.ControlModifier)
                    if text:
                        qtbot.keyClicks(box, text)
                    else:
                        qtbot.keyClick(box, Key.Key_Backspace)
                    lines = tab.state.log_serial
                    if by_enter:
                        qtbot.keyClick(box, Key.Key_Return)
                    else:
                        qtbot.mouseClick(form.send_button, LEFT)
                    new = tab.state.log_serial - lines
                    said = [line.text for line in list(tab.state.log)[-new:]] if new else []
                    assert said and said[-1].startswith(
                        f"references not sent: {box.objectName()} "), (box.objectName(), text)
                    form.revert()
        form.depth.setFocus()
        qtbot.keyClick(form.depth, Key.Key_A, QtCore.Qt.KeyboardModifier.ControlModifier)
        qtbot.keyClicks(form.depth, "1.25")
        qtbot.keyClick(form.depth, Key.Key_Return)
        wait_for(lambda kind=kind: vehicle.of_type(kind))
        assert [m.d if kind == "ROV_LQ_REF" else m.depth for m in vehicle.of_type(kind)] == [
            1.25], f"{kind}: something went out before the good value"
