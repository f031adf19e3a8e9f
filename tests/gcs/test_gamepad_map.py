"""The gamepad map: the documented default, remapping files, dead zones, MANUAL_CONTROL fields."""

from __future__ import annotations

import pytest

from gcs.gamepad import (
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


def test_default_map_is_ardusub_like():
    b = DEFAULT_MAP.buttons
    assert (b["start"], b["back"]) == ("arm", "disarm")
    assert (b["b"], b["x"], b["y"]) == ("mode_manual", "mode_alt_hold", "mode_stabilize")
    assert (b["dpup"], b["dpdown"]) == ("gain_up", "gain_down")
    assert b["guide"] == "emergency" and b["dpright"] == "lamps_on"
    assert str(DEFAULT_MAP.axes["heave"]) == "-lefty"
    assert str(DEFAULT_MAP.axes["pitch"]) == "righttrigger -lefttrigger"
    assert DEFAULT_MAP.gain_default == 0.5


def test_right_stick_forward_is_surge_forward_and_left_stick_forward_is_up():
    raw = {"righty": -32767, "lefty": -32767, "leftx": 16000, "righttrigger": 32767}
    cmd = read_axes(raw, DEFAULT_MAP)
    assert cmd.surge == 1.0 and cmd.heave == 1.0 and cmd.pitch == 1.0
    assert 0.4 < cmd.yaw < 0.5  # half deflection less the dead zone, re-scaled
    x, y, z, r, s = cmd.manual_control(gain=1.0)
    assert (x, z, s) == (1000, 1000, 1000) and y == 0


def test_dead_zone_and_gain():
    assert apply_deadzone(0.09, 0.1) == 0.0
    assert apply_deadzone(-1.0, 0.1) == -1.0
    assert apply_deadzone(0.55, 0.1) == pytest.approx(0.5)
    assert PilotCommand(surge=1.0, heave=-1.0).manual_control(gain=0.5) == (500, 0, 250, 0, 0)
    assert PilotCommand().manual_control() == (0, 0, 500, 0, 0)


def test_a_user_file_replaces_keys_and_none_removes(tmp_path):
    path = tmp_path / "pad.toml"
    path.write_text('[buttons]\na = "emergency"\nguide = "none"\n[axes]\npitch = "none"\n'
                    "[deadzone]\nsticks = 0.2\n")
    m = GamepadMap.load(path)
    assert m.buttons["a"] == "emergency" and "guide" not in m.buttons
    assert "pitch" not in m.axes and m.axes["surge"] == DEFAULT_MAP.axes["surge"]
    assert m.deadzone_sticks == 0.2 and m.buttons["start"] == "arm"


def test_json_maps_work_too(tmp_path):
    path = tmp_path / "pad.json"
    path.write_text('{"buttons": {"x": "lamps_toggle"}}')
    assert GamepadMap.load(path).buttons["x"] == "lamps_toggle"


@pytest.mark.parametrize("text, words", [
    ('[buttons]\nstart = "fly"\n', "actions are"),
    ('[buttons]\nturbo = "arm"\n', "unknown button"),
    ('[axes]\nsurge = "-rightz"\n', "unknown axis"),
    ('[axes]\nroll = "leftx"\n', "pilot axes are"),
    ("[deadzone]\nsticks = 2\n", "must be a number"),
    ("[axes\n", "pad.toml"),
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
