"""ArduSub's joystick button functions and the BTNn_FUNCTION / BTNn_SFUNCTION parameters."""

import pytest

from rovcore import jsbutton
from rovcore.params import ParamError, ParamRegistry, load_definitions
from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.param_server import ParamServer
from rovlink.protocol import mavlink

#: The documented default map (README "Joystick buttons"): button → (function, shift function).
DOCUMENTED = {1: (5, 0), 2: (7, 0), 3: (6, 0), 4: (4, 0), 5: (1, 0), 6: (3, 0), 8: (48, 0),
              11: (42, 0), 12: (43, 0), 13: (33, 36), 14: (32, 35)}


def test_function_numbers_are_ardusubs():
    """Spot checks against AP_JSButton.h, across every block of its table."""
    f = jsbutton.ARDUSUB_FUNCTIONS
    assert (f[1], f[2], f[5], f[7], f[13]) == ("shift", "arm_toggle", "mode_manual",
                                              "mode_depth_hold", "mode_surftrak")
    assert (f[22], f[27], f[31], f[36], f[41], f[48]) == (
        "mount_tilt_up", "mount_pan_left", "lights1_cycle", "lights2_dimmer", "gain_toggle",
        "input_hold_set")
    assert (f[51], f[56], f[59], f[65], f[75], f[76], f[87]) == (
        "relay_1_on", "relay_2_toggle", "relay_3_toggle", "servo_1_center", "servo_3_center",
        "servo_1_min_momentary", "servo_3_max_toggle")
    assert (f[91], f[96], f[101], f[104], f[107], f[111]) == (
        "custom_1", "custom_6", "relay_4_on", "relay_1_momentary", "relay_4_momentary",
        "script_4")
    assert not {14, 20, 28, 30, 37, 40, 50, 60, 88, 90, 97, 100, 112} & set(f)  # reserved
    assert jsbutton.RELAY_FUNCTIONS[2] == (54, 55, 56)


def test_the_default_map_is_ardusubs_for_the_functions_this_vehicle_has():
    for b in range(jsbutton.N_BUTTONS):
        assert jsbutton.DEFAULTS[b] == DOCUMENTED.get(b, (0, 0)), f"button {b}"
    for b, (ardusub, _) in enumerate(jsbutton.ARDUSUB_DEFAULTS):
        if ardusub in jsbutton.OURS:
            assert jsbutton.DEFAULTS[b][0] == ardusub


def test_the_registry_lists_every_button_parameter_after_the_file():
    reg = ParamRegistry()
    names = [f"BTN{b}_{s}" for b in range(32) for s in ("FUNCTION", "SFUNCTION")]
    assert reg.names[-64:] == names and len(reg) == len(load_definitions()) + 64
    assert (reg["BTN6_FUNCTION"], reg["BTN14_SFUNCTION"], reg["BTN31_SFUNCTION"]) == (3, 35, 0)
    d = reg.defs["BTN6_FUNCTION"]
    assert d.group == "joystick" and d.integer and "start" in d.description


@pytest.mark.parametrize("name, value, words", [
    ("BTN3_FUNCTION", 22, "BTN3_FUNCTION=22: mount_tilt_up is not a function of this vehicle"),
    ("BTN3_FUNCTION", 104, "BTN3_FUNCTION=104: relay_1_momentary is not a function of"),
    ("BTN3_FUNCTION", 50, "BTN3_FUNCTION=50: ArduSub has no button function 50"),
    ("BTN3_FUNCTION", 128, "BTN3_FUNCTION=128 out of range [0, 127]"),
    ("BTN3_FUNCTION", -1, "out of range"),
    ("BTN3_FUNCTION", 7.5, "must be a whole number"),
    ("BTN9_SFUNCTION", 1, "BTN9_SFUNCTION=1: shift acts only as a BTNn_FUNCTION"),
])
def test_functions_this_vehicle_lacks_are_refused_by_name(name, value, words):
    reg = ParamRegistry()
    before = reg[name]
    with pytest.raises(ParamError) as e:
        reg.set(name, value)
    assert words in str(e.value) and reg[name] == before


def test_every_function_of_this_vehicle_can_be_set():
    reg = ParamRegistry()
    for f in sorted(jsbutton.OURS):
        assert reg.set("BTN0_FUNCTION", f) == f
        if f != jsbutton.SHIFT:
            assert reg.set("BTN0_SFUNCTION", f) == f


def test_a_refused_param_set_says_why_and_keeps_the_value():
    a, b = MemoryTransport.pair()
    reg = ParamRegistry()
    server = ParamServer(reg, Endpoint(a, 1, 1))
    gcs = Endpoint(b, 255, 190)
    gcs.send(gcs.mav.param_set_encode(1, 1, b"BTN3_FUNCTION", 22, mavlink.MAV_PARAM_TYPE_REAL32))
    for m in server.endpoint.recv():
        server.handle(m)
    text, value = gcs.recv()
    assert text.text.startswith("refused: BTN3_FUNCTION=22: mount_tilt_up")
    assert (value.param_id, value.param_value) == ("BTN3_FUNCTION", 6.0)
    assert server.refused == 1
