"""Joystick buttons as ArduSub numbers them: the functions, which of them this vehicle has, the
default map, and the ``BTNn_FUNCTION`` / ``BTNn_SFUNCTION`` parameter definitions.

A ground station sends the buttons held as bits of MANUAL_CONTROL (``buttons`` for 0–15,
``buttons2`` for 16–31); the vehicle decides what each does (:mod:`autopilot.buttons`), through
``BTNn_FUNCTION`` and, while a button whose function is *shift* is held, ``BTNn_SFUNCTION``.
The function numbers are ArduSub's (``AP_JSButton``), so a parameter file, a MAVProxy
``param set BTN3_FUNCTION 7`` or an operator's memory carries over from a BlueROV2.  A number
ArduSub gives a function this vehicle lacks (a camera mount, trims, servos) is refused with its
name; a number ArduSub reserves is refused as such.

Bit i is button i of SDL's GameController, which is what QGroundControl sends for an Xbox-style
pad (:data:`PAD_BUTTONS`); ArduSub's default map assumes exactly that order.

The 64 parameters are generated here rather than written into ``parameters.toml``: they differ
only in their defaults.  :func:`rovcore.params.default_definitions` adds them to the registry,
so ``rov params``, the PARAM protocol and ``.param`` files have them like any other.
"""

from __future__ import annotations

from rovcore.params import ParamDef

N_BUTTONS = 32  #: MANUAL_CONTROL's buttons and buttons2, as ArduSub reads them
FUNCTION_MAX = 127  #: ArduSub keeps a button function in an int8

#: SDL GameController button i (QGroundControl's bit i for an Xbox-style pad); 21 and up have
#: no name.
PAD_BUTTONS = ("a", "b", "x", "y", "back", "guide", "start", "leftstick", "rightstick",
               "leftshoulder", "rightshoulder", "dpup", "dpdown", "dpleft", "dpright", "misc1",
               "paddle1", "paddle2", "paddle3", "paddle4", "touchpad")

#: Every button function ArduSub defines (AP_JSButton's ``@Values``), by number.
ARDUSUB_FUNCTIONS: dict[int, str] = {
    0: "disabled", 1: "shift", 2: "arm_toggle", 3: "arm", 4: "disarm",
    5: "mode_manual", 6: "mode_stabilize", 7: "mode_depth_hold", 8: "mode_poshold",
    9: "mode_auto", 10: "mode_circle", 11: "mode_guided", 12: "mode_acro", 13: "mode_surftrak",
    21: "mount_center", 22: "mount_tilt_up", 23: "mount_tilt_down", 24: "camera_trigger",
    25: "camera_source_toggle", 26: "mount_pan_right", 27: "mount_pan_left",
    31: "lights1_cycle", 32: "lights1_brighter", 33: "lights1_dimmer", 34: "lights2_cycle",
    35: "lights2_brighter", 36: "lights2_dimmer",
    41: "gain_toggle", 42: "gain_inc", 43: "gain_dec", 44: "trim_roll_inc", 45: "trim_roll_dec",
    46: "trim_pitch_inc", 47: "trim_pitch_dec", 48: "input_hold_set", 49: "roll_pitch_toggle",
    51: "relay_1_on", 52: "relay_1_off", 53: "relay_1_toggle", 54: "relay_2_on",
    55: "relay_2_off", 56: "relay_2_toggle", 57: "relay_3_on", 58: "relay_3_off",
    59: "relay_3_toggle",
    **{61 + 5 * k + i: f"servo_{k + 1}_{what}" for k in range(3)
       for i, what in enumerate(("inc", "dec", "min", "max", "center"))},
    **{76 + 4 * k + i: f"servo_{k + 1}_{what}" for k in range(3)
       for i, what in enumerate(("min_momentary", "max_momentary", "min_toggle", "max_toggle"))},
    **{90 + k: f"custom_{k}" for k in range(1, 7)},
    101: "relay_4_on", 102: "relay_4_off", 103: "relay_4_toggle",
    **{103 + k: f"relay_{k}_momentary" for k in range(1, 5)},
    **{107 + k: f"script_{k}" for k in range(1, 5)},
}

# The functions this vehicle has (autopilot.buttons acts on them).
DISABLED, SHIFT, ARM_TOGGLE, ARM, DISARM = 0, 1, 2, 3, 4
MODE_MANUAL, MODE_STABILIZE, MODE_DEPTH_HOLD = 5, 6, 7
LIGHTS1_CYCLE, LIGHTS1_BRIGHTER, LIGHTS1_DIMMER = 31, 32, 33
LIGHTS2_CYCLE, LIGHTS2_BRIGHTER, LIGHTS2_DIMMER = 34, 35, 36
GAIN_TOGGLE, GAIN_INC, GAIN_DEC = 41, 42, 43
INPUT_HOLD_SET = 48
#: relay n (1-3, our motor drivers' power) → its (on, off, toggle) functions
RELAY_FUNCTIONS = {n: (48 + 3 * n, 49 + 3 * n, 50 + 3 * n) for n in (1, 2, 3)}

OURS = frozenset({
    DISABLED, SHIFT, ARM_TOGGLE, ARM, DISARM, MODE_MANUAL, MODE_STABILIZE, MODE_DEPTH_HOLD,
    LIGHTS1_CYCLE, LIGHTS1_BRIGHTER, LIGHTS1_DIMMER, LIGHTS2_CYCLE, LIGHTS2_BRIGHTER,
    LIGHTS2_DIMMER, GAIN_TOGGLE, GAIN_INC, GAIN_DEC, INPUT_HOLD_SET,
    *(f for functions in RELAY_FUNCTIONS.values() for f in functions)})

#: ArduSub's default (function, shift function) of buttons 0-15 (Sub::default_js_buttons);
#: 16-31 default to disabled.
ARDUSUB_DEFAULTS: tuple[tuple[int, int], ...] = (
    (0, 0), (MODE_MANUAL, 0), (MODE_DEPTH_HOLD, 0), (MODE_STABILIZE, 0),
    (DISARM, 0), (SHIFT, 0), (ARM, 0), (21, 0),
    (INPUT_HOLD_SET, 0), (23, 27), (22, 26), (GAIN_INC, 47),
    (GAIN_DEC, 46), (LIGHTS1_DIMMER, 45), (LIGHTS1_BRIGHTER, 44), (0, 0))


def _default(button: int, shifted: bool) -> int:
    """This vehicle's default: ArduSub's where it has the function, else disabled; and lamp 2
    on shift + d-pad left/right, where ArduSub trims the roll this vehicle cannot."""
    if shifted and button in (13, 14):
        return LIGHTS2_DIMMER if button == 13 else LIGHTS2_BRIGHTER
    ardusub = ARDUSUB_DEFAULTS[button][shifted] if button < len(ARDUSUB_DEFAULTS) else 0
    return ardusub if ardusub in OURS else DISABLED


#: This vehicle's default (function, shift function) of every button.
DEFAULTS: tuple[tuple[int, int], ...] = tuple(
    (_default(b, False), _default(b, True)) for b in range(N_BUTTONS))


def function_name(number: int) -> str:
    """ArduSub's name of a button function, or ``"function N"`` for a number it reserves."""
    return ARDUSUB_FUNCTIONS.get(number, f"function {number}")


def _refusals(shifted: bool) -> dict[float, str]:
    """Why each number in range that is not ours is refused (PARAM_SET's one-line reason)."""
    out: dict[float, str] = {}
    for n in range(FUNCTION_MAX + 1):
        if n in OURS and not (shifted and n == SHIFT):
            continue
        name = ARDUSUB_FUNCTIONS.get(n)
        if n == SHIFT:
            out[float(n)] = "shift acts only as a BTNn_FUNCTION"
        elif name:
            out[float(n)] = f"{name} is not a function of this vehicle"
        else:
            out[float(n)] = f"ArduSub has no button function {n}"
    return out


_VALUES = {float(n): ARDUSUB_FUNCTIONS[n] for n in sorted(OURS)}
_VALUES_SHIFTED = {n: label for n, label in _VALUES.items() if n != SHIFT}
_REFUSALS, _REFUSALS_SHIFTED = _refusals(False), _refusals(True)


def button_definitions() -> list[ParamDef]:
    """``BTNn_FUNCTION`` and ``BTNn_SFUNCTION`` for n = 0…31, in the ``joystick`` group."""
    defs = []
    for b in range(N_BUTTONS):
        pad = f" ({PAD_BUTTONS[b]})" if b < len(PAD_BUTTONS) else ""
        for shifted, suffix in ((False, "FUNCTION"), (True, "SFUNCTION")):
            default = DEFAULTS[b][shifted]
            when = " while shift is held" if shifted else ""
            defs.append(ParamDef(
                f"BTN{b}_{suffix}", float(default), 0.0, float(FUNCTION_MAX), "",
                f"Joystick button {b}{pad}{when}: function, ArduSub's numbers "
                f"(default {default} {ARDUSUB_FUNCTIONS[default]})", "joystick", integer=True,
                values=_VALUES_SHIFTED if shifted else _VALUES,
                refusals=_REFUSALS_SHIFTED if shifted else _REFUSALS))
    return defs
