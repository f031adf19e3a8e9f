"""The gamepad map: the documented default, remapping files, dead zones, MANUAL_CONTROL fields."""

from __future__ import annotations

import pytest

from gcs.gamepad import (
    BUTTONS,
    DEFAULT_MAP,
    DEFAULT_MAP_TOML,
    GamepadMap,
    GamepadMapError,
    ManualControlSender,
    PilotCommand,
    apply_deadzone,
    load_map,
    read_axes,
)

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


def test_default_map_sends_every_button_to_the_vehicle():
    assert DEFAULT_MAP.buttons == {}  # no button is the station's
    assert DEFAULT_MAP.sent_buttons() == (1 << len(BUTTONS)) - 1
    assert str(DEFAULT_MAP.axes["heave"]) == "-lefty"
    assert str(DEFAULT_MAP.axes["pitch"]) == "righttrigger -lefttrigger"


def test_button_bits_are_sdl_gamecontroller_order_as_ardusub_assumes():
    """QGroundControl sends SDL's button i as bit i; ArduSub's default map is written for
    that order (b 1 manual, x 2 depth hold, y 3 stabilize, back 4, guide 5 shift, start 6)."""
    from rovcore.jsbutton import DEFAULTS

    assert BUTTONS[:15] == ("a", "b", "x", "y", "back", "guide", "start", "leftstick",
                            "rightstick", "leftshoulder", "rightshoulder", "dpup", "dpdown",
                            "dpleft", "dpright")
    by_name = {name: DEFAULTS[i][0] for i, name in enumerate(BUTTONS)}
    assert (by_name["b"], by_name["x"], by_name["y"]) == (5, 7, 6)
    assert (by_name["back"], by_name["guide"], by_name["start"]) == (4, 1, 3)
    assert (by_name["dpup"], by_name["dpdown"], by_name["dpleft"], by_name["dpright"]) == (
        42, 43, 33, 32)


def test_right_stick_forward_is_surge_forward_and_left_stick_forward_is_up():
    raw = {"righty": -32767, "lefty": -32767, "leftx": 16000, "righttrigger": 32767}
    cmd = read_axes(raw, DEFAULT_MAP)
    assert cmd.surge == 1.0 and cmd.heave == 1.0 and cmd.pitch == 1.0
    assert 0.4 < cmd.yaw < 0.5  # half deflection less the dead zone, re-scaled
    x, y, z, r, s = cmd.manual_control()
    assert (x, z, s) == (1000, 1000, 1000) and y == 0


def test_dead_zone_and_full_scale_without_a_station_gain():
    assert apply_deadzone(0.09, 0.1) == 0.0
    assert apply_deadzone(-1.0, 0.1) == -1.0
    assert apply_deadzone(0.55, 0.1) == pytest.approx(0.5)
    assert PilotCommand(surge=1.0, heave=-1.0).manual_control() == (1000, 0, 0, 0, 0)
    assert PilotCommand(surge=0.5, heave=0.5).manual_control() == (500, 0, 750, 0, 0)
    assert PilotCommand().manual_control() == (0, 0, 500, 0, 0)


def test_a_user_file_replaces_keys_and_keeps_buttons_for_the_station(tmp_path):
    path = tmp_path / "pad.toml"
    path.write_text('[buttons]\nmisc1 = "emergency"\npaddle1 = "none"\n[axes]\npitch = "none"\n'
                    "[deadzone]\nsticks = 0.2\n")
    m = GamepadMap.load(path)
    assert m.buttons == {"misc1": "emergency", "paddle1": "none"}
    assert m.sent_buttons() == DEFAULT_MAP.sent_buttons() & ~(1 << 15 | 1 << 16)
    assert m.action_buttons() == {"emergency": "misc1", "none": "paddle1"}
    assert "pitch" not in m.axes and m.axes["surge"] == DEFAULT_MAP.axes["surge"]
    assert m.deadzone_sticks == 0.2


def test_json_maps_work_too(tmp_path):
    path = tmp_path / "pad.json"
    path.write_text('{"buttons": {"a": "emergency"}}')
    assert GamepadMap.load(path).buttons["a"] == "emergency"


@pytest.mark.parametrize("text, words", [
    ('[buttons]\nstart = "fly"\n', "the station's actions are emergency, none"),
    ('[buttons]\nturbo = "emergency"\n', "unknown button"),
    ('[axes]\nsurge = "-rightz"\n', "unknown axis"),
    ('[axes]\nroll = "leftx"\n', "pilot axes are"),
    ("[deadzone]\nsticks = 2\n", "must be a number"),
    ("[axes\n", "pad.toml"),
    # maps of the old kind: what moved to the vehicle says where it is now
    ('[buttons]\nstart = "arm"\n', "the vehicle decides what buttons do now: set BTN6_FUNCTION 3"),
    ('[buttons]\ndpup = "gain_up"\n', "set BTN11_FUNCTION 42"),
    ('[buttons]\nx = "lamps_toggle"\n', "set BTN2_FUNCTION 31"),
    ("[gain]\ndefault = 0.5\n", "JS_GAIN_DEFAULT"),
])
def test_a_bad_map_is_refused_with_a_message_naming_the_problem(tmp_path, text, words):
    path = tmp_path / "pad.toml"
    path.write_text(text)
    with pytest.raises(GamepadMapError, match=words):
        GamepadMap.load(path)
    mapping, problem = load_map(path)
    assert mapping is DEFAULT_MAP and words.split()[0] in problem


def test_the_printed_default_parses_to_the_default():
    import tomllib

    assert GamepadMap.from_dict(tomllib.loads(DEFAULT_MAP_TOML), "default") == DEFAULT_MAP


def test_manual_control_goes_at_25_hz_and_at_once_on_a_change():
    s = ManualControlSender()
    sent = [t for t in (i * 0.01 for i in range(100)) if s.due(t, (0, 0, 500, 0, 0))]
    assert len(sent) == 25  # 1 s at 25 Hz
    assert s.due(1.0 + 0.02, (300, 0, 500, 0, 0)), "a change goes at once"
    assert not s.due(1.0 + 0.03, (400, 0, 500, 0, 0)), "but not sooner than 20 ms after"
    assert s.due(1.0 + 0.04, (400, 0, 500, 0, 0), 1 << 6) == (400, 0, 500, 0, 0, 1 << 6)


def test_a_quick_click_between_two_messages_still_goes_out_pressed():
    s = ManualControlSender()
    axes = (0, 0, 500, 0, 0)
    assert s.due(0.0, axes) == (*axes, 0)
    assert s.due(0.01, axes, 1 << 6) is None  # pressed 10 ms after a message: too soon
    assert s.due(0.02, axes, 0) == (*axes, 1 << 6), "the press was lost"  # let go, sent held
    assert s.due(0.03, axes, 0) is None
    assert s.due(0.04, axes, 0) == (*axes, 0)  # then the release
    assert s.due(0.05, axes, 1 << 2 | 1 << 6) is None
    assert s.due(0.06, axes, 1 << 2) == (*axes, 1 << 2 | 1 << 6)
