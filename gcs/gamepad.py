"""Driving with an Xbox-style gamepad through SDL's GameController API (pygame's SDL 2).

SDL's GameController layer gives every supported pad the same names (an Xbox layout: sticks
``leftx``/``lefty``/``rightx``/``righty``, triggers ``lefttrigger``/``righttrigger``, buttons
``a b x y back guide start leftstick rightstick leftshoulder rightshoulder dpup dpdown dpleft
dpright`` and, on some pads, ``misc1 paddle1-4 touchpad``), so one map fits Xbox, PlayStation
and most third-party pads.

**Sticks.**  QGroundControl's "mode 3" with pitch on the triggers, scaled by nothing here: the
pilot's gain lives on the vehicle (ArduSub's ``JS_GAIN_*``; its buttons step it), so no station
applies it twice.

**Buttons go to the vehicle.**  As QGroundControl does, the station sends SDL button *i* as bit
*i* of MANUAL_CONTROL (``buttons``; 16 and up in ``buttons2``), and the vehicle decides what
each does (``BTNn_FUNCTION``, ArduSub's numbers and default map, whose button order is this
one).  The defaults, ``rov gcs`` as with QGroundControl and ArduSub:

=================  ===  =============================  ========================================
control            bit  on this vehicle (default)      note (ArduSub's default)
=================  ===  =============================  ========================================
left stick up/dn        heave (up / down)              throttle
left stick l/r          yaw                            yaw
right stick up/dn       surge (fwd / back)             forward
right stick l/r         sway                           lateral
RT − LT                 pitch (nose up / down)         — (camera tilt on the shoulders)
a                  0    —                              —
b                  1    MANUAL                         mode_manual
x                  2    ALT_HOLD                       mode_depth_hold
y                  3    STABILIZE                      mode_stabilize
back               4    disarm                         disarm
guide (logo)       5    shift                          shift
start              6    arm                            arm
left stick click   7    —                              mount_center
right stick click  8    input hold                     input_hold_set
left shoulder      9    —                              mount_tilt_down (shift: pan left)
right shoulder     10   —                              mount_tilt_up (shift: pan right)
d-pad up           11   gain up                        gain_inc (shift: pitch trim)
d-pad down         12   gain down                      gain_dec (shift: pitch trim)
d-pad left         13   lamp 1 off (shift: lamp 2)     lights1_dimmer (shift: roll trim)
d-pad right        14   lamp 1 on (shift: lamp 2)      lights1_brighter (shift: roll trim)
=================  ===  =============================  ========================================

Remap on the vehicle: ``param set BTN3_FUNCTION 7`` (README, "Joystick buttons").

**What stays in the station** is what only a station can do.  EMERGENCY is F12 and the button
in the window.  The pad's guide button, which used to be EMERGENCY here, is ArduSub's shift now;
a pad with a spare button (``misc1``, a paddle) can have EMERGENCY back in the map file,
``misc1 = "emergency"``: a button bound to the station acts here, for the vehicle on screen,
and is not sent to the vehicle.  ``"none"`` keeps a button from being sent at all.

Dead zones: 10 % of full deflection on the sticks, 5 % on the triggers (re-scaled so the output
still reaches full scale).

**Remapping.**  ``$XDG_CONFIG_HOME/rov/gamepad.toml`` (usually ``~/.config/rov/gamepad.toml``;
``gamepad.json`` also works) or ``rov gcs --gamepad-map FILE`` is read over the default: each
key given replaces the default one and ``"none"`` removes an axis.  ``rov gcs
--print-gamepad-map`` prints :data:`DEFAULT_MAP_TOML` to start from.  A map of the old kind
(buttons bound to arm, modes, lamps or gain; a ``[gain]`` table) is refused with a note saying
which vehicle parameter does that now.

**Safety.**  Input counts only once every stick and trigger has been seen at rest and every
button let go after the pad was plugged in, so a pad plugged in with a stick or a button held
does not drive the vehicle or press anything on it.  Unplugging it
makes the station send neutral commands (and warn) instead of the last stick position: never a
stuck stick, never a held button.  Plugging a pad back in is picked up by SDL's hot-plug events.

**Sending.**  :class:`ManualControlSender` paces MANUAL_CONTROL at 25 Hz while a pad is
connected, and sends a change at once (no sooner than 20 ms after the previous message), so the
latency from the stick to the vehicle is not the 40 ms of the period; a button pressed and let
go between two messages still goes out pressed in one (the vehicle acts on presses it sees).
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from rovcore.jsbutton import PAD_BUTTONS

AXES = ("leftx", "lefty", "rightx", "righty", "lefttrigger", "righttrigger")
TRIGGERS = ("lefttrigger", "righttrigger")
BUTTONS = PAD_BUTTONS  #: SDL's buttons; button i goes to the vehicle as MANUAL_CONTROL bit i
PILOT_AXES = ("surge", "sway", "heave", "yaw", "pitch")
STATION_ACTIONS = ("emergency", "none")  #: what a button can do in the station instead
#: actions the station's map once had, and the vehicle's parameter that does it now
MOVED_TO_VEHICLE = {"arm": 3, "disarm": 4, "mode_manual": 5, "mode_alt_hold": 7,
                    "mode_stabilize": 6, "lamps_on": 32, "lamps_off": 33, "lamps_toggle": 31,
                    "gain_up": 42, "gain_down": 43}
AXIS_FULL_SCALE = 32767  #: SDL's axis range is −32768…32767 (triggers 0…32767)

DEFAULT_MAP_TOML = """\
# Gamepad map for `rov gcs` (SDL GameController names; see `pydoc gcs.gamepad`).
# Copy to ~/.config/rov/gamepad.toml and change what you like: each key replaces the default,
# "none" removes a binding.
#
# Axes: leftx lefty rightx righty lefttrigger righttrigger.  SDL's y axes are positive DOWN,
# so "-lefty" means "left stick pushed forward".  Terms can be added: "righttrigger - lefttrigger".
# The pilot's gain is the vehicle's (JS_GAIN_DEFAULT ... and its gain buttons): not here.
[axes]
surge = "-righty"                      # right stick forward: forward
sway = "rightx"                        # right stick right: to starboard
heave = "-lefty"                       # left stick forward: up
yaw = "leftx"                          # left stick right: turn to starboard
pitch = "righttrigger - lefttrigger"   # right trigger: nose up, left trigger: nose down

# Fraction of full deflection ignored around rest (output re-scaled to still reach 1).
[deadzone]
sticks = 0.10
triggers = 0.05

# Buttons go to the vehicle, SDL button i as MANUAL_CONTROL bit i, and the vehicle decides what
# they do (BTNn_FUNCTION; remap there, e.g. MAVProxy's `param set BTN3_FUNCTION 7`):
#   bit  0 a          (none)          1 b      MANUAL        2 x         ALT_HOLD
#        3 y          STABILIZE       4 back   disarm        5 guide     shift
#        6 start      arm             7 leftstick (none)     8 rightstick input hold
#        9 leftshoulder (none)       10 rightshoulder (none)
#       11 dpup       gain up        12 dpdown gain down
#       13 dpleft     lamp 1 off (shift: lamp 2 off)
#       14 dpright    lamp 1 on (shift: lamp 2 on)
#       15 misc1, 16-19 paddle1-4, 20 touchpad: (none)
# Here a button can instead be the station's: "emergency" (EMERGENCY for the vehicle on screen,
# as F12) or "none" (not sent); such a button is not sent to the vehicle.  For example:
#   misc1 = "emergency"
[buttons]
"""


class GamepadMapError(ValueError):
    """A gamepad map that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class AxisBinding:
    """A pilot axis as a sum of signed SDL axes, e.g. ``righttrigger - lefttrigger``."""

    terms: tuple[tuple[str, float], ...]  #: (SDL axis name, +1 or −1)

    @classmethod
    def parse(cls, text: str, where: str) -> AxisBinding | None:
        """Read ``"-lefty"`` or ``"righttrigger - lefttrigger"``; None for ``"none"``."""
        text = text.strip().lower()
        if text in ("", "none"):
            return None
        compact = text.replace(" ", "")
        terms = re.findall(r"([+-]?)([a-z]+)", compact)
        if not terms or "".join(s + n for s, n in terms) != compact:
            raise GamepadMapError(f"{where}: cannot read {text!r}; write e.g. \"-lefty\" or "
                                  "\"righttrigger - lefttrigger\"")
        out = []
        for sign, name in terms:
            if name not in AXES:
                raise GamepadMapError(f"{where}: unknown axis {name!r}; axes are "
                                      + ", ".join(AXES))
            out.append((name, -1.0 if sign == "-" else 1.0))
        return cls(tuple(out))

    def __str__(self) -> str:
        parts = [("-" if s < 0 else "+") + n for n, s in self.terms]
        return " ".join(parts).lstrip("+")


@dataclass
class GamepadMap:
    """Which axis drives what, which buttons the station keeps, and the dead zones."""

    axes: dict[str, AxisBinding]  #: pilot axis → binding
    buttons: dict[str, str]  #: SDL button name → station action (not sent to the vehicle)
    deadzone_sticks: float = 0.10  #: fraction of full deflection
    deadzone_triggers: float = 0.05
    source: str = field(default="default", compare=False)  #: where it was read from

    @classmethod
    def from_dict(cls, doc: dict, where: str, base: GamepadMap | None = None) -> GamepadMap:
        """Build a map from a parsed TOML/JSON document, over ``base`` (or nothing)."""
        axes = dict(base.axes) if base else {}
        buttons = dict(base.buttons) if base else {}
        if "gain" in doc:
            raise GamepadMapError(f"{where}: [gain] is the vehicle's now (ArduSub's "
                                  "JS_GAIN_DEFAULT, JS_GAIN_MIN, JS_GAIN_MAX, JS_GAIN_STEPS, "
                                  "stepped by its gain buttons): remove the table")
        unknown = set(doc) - {"axes", "deadzone", "buttons"}
        if unknown:
            raise GamepadMapError(f"{where}: unknown table(s) {', '.join(sorted(unknown))}; "
                                  "use axes, deadzone, buttons")
        for name, text in _table(doc, "axes", where).items():
            if name not in PILOT_AXES:
                raise GamepadMapError(f"{where}: [axes] {name}: pilot axes are "
                                      + ", ".join(PILOT_AXES))
            binding = AxisBinding.parse(str(text), f"{where}: [axes] {name}")
            if binding is None:
                axes.pop(name, None)
            else:
                axes[name] = binding
        for button, action in _table(doc, "buttons", where).items():
            if button not in BUTTONS:
                raise GamepadMapError(f"{where}: [buttons] unknown button {button!r}; buttons "
                                      "are " + ", ".join(BUTTONS))
            action = str(action).strip().lower()
            if action in MOVED_TO_VEHICLE:
                raise GamepadMapError(
                    f"{where}: [buttons] {button} = {action!r}: the vehicle decides what "
                    f"buttons do now: set BTN{BUTTONS.index(button)}_FUNCTION "
                    f"{MOVED_TO_VEHICLE[action]} on it; here only " + ", ".join(STATION_ACTIONS))
            if action not in STATION_ACTIONS:
                raise GamepadMapError(f"{where}: [buttons] {button} = {action!r}: the station's "
                                      "actions are " + ", ".join(STATION_ACTIONS))
            buttons[button] = action
        m = cls(axes, buttons, **({} if base is None else {
            k: getattr(base, k) for k in ("deadzone_sticks", "deadzone_triggers")}))
        dz = _table(doc, "deadzone", where)
        m.deadzone_sticks = _number(dz, "sticks", m.deadzone_sticks, 0.0, 0.9, where)
        m.deadzone_triggers = _number(dz, "triggers", m.deadzone_triggers, 0.0, 0.9, where)
        m.source = where
        return m

    def sent_buttons(self) -> int:
        """The bit mask of the buttons that go to the vehicle: all but the station's."""
        return sum(1 << i for i, name in enumerate(BUTTONS) if name not in self.buttons)

    @classmethod
    def load(cls, path: str | Path) -> GamepadMap:
        """Read a ``.toml`` or ``.json`` map file over the default map.

        Raises
        ------
        GamepadMapError
            When the file cannot be read or has a mistake; the message says where.
        """
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as e:
            raise GamepadMapError(f"{path}: cannot read it ({e.strerror})") from None
        try:
            doc = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
        except (tomllib.TOMLDecodeError, json.JSONDecodeError) as e:
            raise GamepadMapError(f"{path}: {e}") from None
        if not isinstance(doc, dict):
            raise GamepadMapError(f"{path}: expected tables axes, deadzone, buttons")
        return cls.from_dict(doc, str(path), base=DEFAULT_MAP)

    def action_buttons(self) -> dict[str, str]:
        """Station action → the button bound to it (the first one), for help texts."""
        out: dict[str, str] = {}
        for button, action in self.buttons.items():
            out.setdefault(action, button)
        return out


def _table(doc: dict, name: str, where: str) -> dict:
    t = doc.get(name, {})
    if not isinstance(t, dict):
        raise GamepadMapError(f"{where}: [{name}] must be a table")
    return t


def _number(t: dict, key: str, default: float, lo: float, hi: float, where: str) -> float:
    if key not in t:
        return default
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
        raise GamepadMapError(f"{where}: {key} = {v!r} must be a number in [{lo:g}, {hi:g}]")
    return float(v)


DEFAULT_MAP = GamepadMap.from_dict(tomllib.loads(DEFAULT_MAP_TOML), "default")


def config_path() -> Path:
    """Where the user's map lives: ``$XDG_CONFIG_HOME/rov/gamepad.toml`` (or ``.json``)."""
    root = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config") / "rov"
    toml_path = root / "gamepad.toml"
    json_path = root / "gamepad.json"
    return json_path if json_path.exists() and not toml_path.exists() else toml_path


def load_map(path: str | Path | None = None) -> tuple[GamepadMap, str | None]:
    """The map to use and a problem to show (None if fine).

    ``path`` given: that file (its problems are reported, the default is used meanwhile).
    Otherwise the user's config file if it exists, else the default map.
    """
    if path is None:
        path = config_path()
        if not path.exists():
            return DEFAULT_MAP, None
    try:
        return GamepadMap.load(path), None
    except GamepadMapError as e:
        return DEFAULT_MAP, f"gamepad map not used: {e}"


def apply_deadzone(value: float, deadzone: float) -> float:
    """``value`` (−1…1) with ``|value| < deadzone`` set to 0 and the rest re-scaled to −1…1."""
    a = abs(value)
    if a <= deadzone:
        return 0.0
    return math.copysign(min(1.0, (a - deadzone) / (1.0 - deadzone)), value)


@dataclass(frozen=True)
class PilotCommand:
    """The operator's demand, each axis in −1…1 (the vehicle applies the pilot's gain).

    surge + forward, sway + starboard, heave + **up** (MANUAL_CONTROL's convention), yaw + to
    starboard, pitch + nose up.
    """

    surge: float = 0.0
    sway: float = 0.0
    heave: float = 0.0
    yaw: float = 0.0
    pitch: float = 0.0

    def manual_control(self) -> tuple[int, int, int, int, int]:
        """``(x, y, z, r, s)`` of MANUAL_CONTROL in ArduSub's scaling (z 500 = neutral)."""
        def scale(v: float) -> int:
            return int(round(1000 * max(-1.0, min(1.0, v))))

        z = 500 + int(round(500 * max(-1.0, min(1.0, self.heave))))
        return scale(self.surge), scale(self.sway), z, scale(self.yaw), scale(self.pitch)


NEUTRAL = PilotCommand()
NEUTRAL_FIELDS = NEUTRAL.manual_control()


@dataclass
class PadReading:
    """What one poll of the pad gave."""

    command: PilotCommand | None = None  #: None when no pad is connected
    #: bit i set while SDL button i is held, for MANUAL_CONTROL (the station's buttons left out)
    buttons: int = 0
    actions: list[str] = field(default_factory=list)  #: station actions pressed since last poll
    events: list[str] = field(default_factory=list)  #: "connected" / "disconnected" lines


def read_axes(raw: dict[str, int], mapping: GamepadMap) -> PilotCommand:
    """A pilot command from raw SDL axis values (−32768…32767) through the map's dead zones."""
    values = {}
    for axis in PILOT_AXES:
        binding = mapping.axes.get(axis)
        total = 0.0
        if binding is not None:
            for name, sign in binding.terms:
                dz = mapping.deadzone_triggers if name in TRIGGERS else mapping.deadzone_sticks
                total += sign * apply_deadzone(raw.get(name, 0) / AXIS_FULL_SCALE, dz)
        values[axis] = max(-1.0, min(1.0, total))
    return PilotCommand(**values)


def at_rest(raw: dict[str, int], mapping: GamepadMap) -> bool:
    """Whether every bound axis reads within its dead zone."""
    return read_axes(raw, mapping) == NEUTRAL


class Gamepad:
    """The first SDL game controller, opened when plugged in and closed when unplugged.

    Parameters
    ----------
    mapping : GamepadMap

    Notes
    -----
    Call :meth:`start` once, then :meth:`poll` from a timer (every 10 ms).  SDL runs with its
    dummy video driver: the station's window is Qt's, SDL is only asked for the pad.
    """

    def __init__(self, mapping: GamepadMap = DEFAULT_MAP) -> None:
        self.map = mapping
        self.error: str | None = None  #: why there is no gamepad support, if there is none
        self.name = ""  #: the connected pad's name, "" when none
        self.at_rest_seen = False  #: sticks at rest, buttons let go, since it was plugged in
        self._controller = None
        self._instance_id: int | None = None
        self._held: set[str] = set()
        self._pg = None

    @property
    def connected(self) -> bool:
        """Whether a pad is open now."""
        return self._controller is not None

    def start(self) -> bool:
        """Start SDL's game-controller support; return False (and set :attr:`error`) if not."""
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # SDL never opens a window here
        # The station's window has the focus, not SDL's (it has none): still hear the pad.
        os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
        try:
            import pygame
            from pygame._sdl2 import controller

            pygame.display.init()  # SDL's event queue (hot-plug events) needs the video part
            controller.init()
        except Exception as e:  # no SDL, no pygame, a broken driver: drive without a pad
            self.error = f"no gamepad support: {type(e).__name__}: {e}"
            return False
        self._pg, self._sdl = pygame, controller
        for index in range(controller.get_count()):
            if self._open(index):
                break
        return True

    def _open(self, device_index: int) -> bool:
        c = self._sdl
        if self._controller is not None or not c.is_controller(device_index):
            return False
        try:
            pad = c.Controller(device_index)
        except Exception:  # unplugged again between the event and the open
            return False
        self._controller = pad
        self._instance_id = pad.as_joystick().get_instance_id()
        self.name = pad.name or "gamepad"
        self.at_rest_seen = False
        self._held = set()
        return True

    def _close(self) -> None:
        pad, self._controller, self._instance_id = self._controller, None, None
        self.name = ""
        if pad is not None:
            try:
                pad.quit()
            except Exception:
                pass

    def poll(self) -> PadReading:
        """Handle hot-plug events and read the pad (see :class:`PadReading`)."""
        out = PadReading()
        if self._pg is None:
            return out
        pg = self._pg
        for ev in pg.event.get():
            if ev.type == pg.CONTROLLERDEVICEADDED and self._open(ev.device_index):
                out.events.append(f"gamepad connected: {self.name}")
            elif ev.type == pg.CONTROLLERDEVICEREMOVED and ev.instance_id == self._instance_id:
                out.events.append(f"gamepad unplugged: {self.name}")
                self._close()
        pad = self._controller
        if pad is not None and not pad.attached():  # a removal whose event we missed
            out.events.append(f"gamepad unplugged: {self.name}")
            self._close()
            pad = None
        if pad is None:
            return out
        raw = {name: pad.get_axis(i) for i, name in enumerate(AXES)}
        held, bits = set(), 0
        for i, name in enumerate(BUTTONS):
            if self._button(pad, i):
                held.add(name)
                bits |= 1 << i
        for name in sorted(held - self._held):
            action = self.map.buttons.get(name)
            if action is not None and action != "none":
                out.actions.append(action)  # EMERGENCY acts even before the sticks centre
        self._held = held
        if not self.at_rest_seen:
            self.at_rest_seen = at_rest(raw, self.map) and not bits
        out.buttons = bits & self.map.sent_buttons() if self.at_rest_seen else 0
        out.command = read_axes(raw, self.map) if self.at_rest_seen else NEUTRAL
        return out

    @staticmethod
    def _button(pad, index: int) -> bool:
        try:
            return bool(pad.get_button(index))
        except Exception:  # an SDL older than the button (misc1 and up came in SDL 2.0.14)
            return False

    def close(self) -> None:
        """Release the pad."""
        self._close()


class ManualControlSender:
    """When to send MANUAL_CONTROL: every 1/25 s, and at once when the sticks or buttons change.

    The steady sends keep their phase (the next one is due one period after the previous
    *due time*, not after the poll that happened to send it), so polling every 10 ms still
    gives 25 Hz on average rather than rounding each period up to the next poll.

    A button seen held since the last message goes out held in the next one even if it was let
    go meanwhile: the vehicle acts on the presses it sees, and a quick click must not fall
    between two messages.

    Parameters
    ----------
    rate_hz : float
        The steady rate while active.
    min_gap_s : float
        A change is sent at once, but never sooner than this after the previous message.
    """

    def __init__(self, rate_hz: float = 25.0, min_gap_s: float = 0.02) -> None:
        self.period_s = 1.0 / rate_hz
        self.min_gap_s = min_gap_s
        self.last_s = -math.inf
        self.next_s = -math.inf
        self.last_sent: tuple | None = None  #: (x, y, z, r, s, buttons) last sent
        self._seen_held = 0  #: buttons seen held since the last message

    def due(self, now_s: float, axes: tuple, buttons: int = 0) -> tuple | None:
        """What to send at ``now_s`` (s) for the sticks ``axes`` (x, y, z, r, s) and the
        buttons held (bit i: button i): ``(x, y, z, r, s, buttons)``, which then counts as
        sent, or None when nothing is due."""
        self._seen_held |= buttons
        fields = (*axes, buttons | self._seen_held)
        steady = now_s >= self.next_s - 1e-9
        changed = fields != self.last_sent and now_s - self.last_s >= self.min_gap_s - 1e-9
        if not (steady or changed):
            return None
        if changed and not steady:
            self.next_s = now_s + self.period_s  # a new phase from the change
        else:
            self.next_s += self.period_s
            if self.next_s <= now_s:  # after a pause (or the first send): start afresh
                self.next_s = now_s + self.period_s
        self.last_s, self.last_sent, self._seen_held = now_s, fields, 0
        return fields
